// The driving page, in two modes from its path: `/drive` records a demonstration over the live
// socket (the person drives), `/watch` shows the agent's test drive as the simulator computes
// it (test-drive.js), then replays it, or replays a stored one with `?rollout=<id>`. Same view,
// same readouts, same start picker. Both are
// teaching pages: closed (read-only) once the agent is submitted.

import { driveSocketUrl, request } from "../api.js";
import { el, fmt, say, showFatal } from "../chrome.js";
import { Controls, drivingHint, padStatus, renderLegend } from "../controls.js";
import { CHOICES, chooseFate, summary } from "../drive-choice.js";
import { DriveView, readoutElements } from "../drive-view.js";
import { markCutOff, showInterrupted } from "../interrupted.js";
import { readNpz } from "../npz.js";
import { HiddenTabPause } from "../pause.js";
import { SimRate } from "../sim-rate.js";
import { enterPage } from "../protocol.js";
import { START_PICKER_HTML, StartPicker, describeStart } from "../start-picker.js";
import { teachingOpen, watchTeaching } from "../teaching.js";
import { DriveProgress, streamTestDrive } from "../test-drive.js";
import { demonstrationTrajectory, loadTrack, poseOfStart } from "../track.js";

const STEP_MS = 40; // the simulator's decision step: 25 actions a second
// The gateway's refusal of a drive while the same participant drives in another tab.
const CLOSE_DRIVING_ELSEWHERE = 4409;
const DRIVING_ELSEWHERE = "You are already driving in another tab or window; finish or stop that drive first.";
const WATCH = location.pathname.startsWith("/watch");
// one page, two uses: its (visually hidden) main heading says which
document.getElementById("page-h1").textContent = WATCH ? "Watch the agent drive" : "Give a demonstration";

const status = document.getElementById("status");
const view = new DriveView({
  canvas: document.getElementById("scene"),
  minimap: document.getElementById("minimap"),
  readouts: readoutElements(),
  rate: WATCH ? null : new SimRate(status), // a live drive slower than 25 Hz is said so
});
window.interpretDriveView = view; // read by the end-to-end tests (frames drawn)

async function main() {
  const path = WATCH ? "/watch" : "/drive";
  const entered = await enterPage(path);
  if (!entered) return;
  const { me, status: protocol } = entered;
  document.getElementById("picker").innerHTML = START_PICKER_HTML;
  say(status, "Loading the track…");
  const track = await loadTrack();
  view.setTrack(track);
  // Until a drive starts, the view shows the car where it would start.
  const picker = new StartPicker(document.getElementById("picker"), track, (start) => {
    view.ghost = poseOfStart(track, start);
  });
  renderLegend(document.getElementById("legend"));
  if (WATCH) await setUpWatching(track, picker, me);
  else {
    setUpDriving(picker);
    request("/demonstrations").then((demos) => showInterrupted(demos, me.participant_id)).catch(() => {});
  }
  // Closed teaching turns every control off; the start button is this page's to turn on.
  watchTeaching(path, protocol);
  document.getElementById("go").disabled = !teachingOpen() || (WATCH && me.current_policy_id === null);
}

let activeDrive = null; // the live drive in progress, if any

// --- a person drives -----------------------------------------------------------------------
function setUpDriving(picker) {
  const indicator = document.getElementById("pad-status");
  indicator.hidden = false;
  const controls = new Controls(window, { onChange: (state) => {
    indicator.textContent = padStatus(state.pad);
    indicator.dataset.pad = state.pad ? "connected" : "none";
    activeDrive?.controlsChanged(state);
  } });
  const start = document.getElementById("go");
  const reset = document.getElementById("reset");
  const discard = document.getElementById("discard");
  const stop = document.getElementById("stop");
  say(status, "Choose where to start, then press “Start driving”. When you stop, you choose whether to keep the drive.");
  start.addEventListener("click", () => {
    if (!teachingOpen()) return;
    activeDrive = new LiveDrive(picker.value(), controls);
    start.disabled = true;
    for (const button of [reset, discard, stop]) button.disabled = false;
    document.getElementById("scene").focus();
  });
  reset.addEventListener("click", () => activeDrive?.command("reset"));
  discard.addEventListener("click", () => activeDrive?.command("discard"));
  stop.addEventListener("click", () => activeDrive?.command("stop"));
  window.addEventListener("interpret:drive-ended", () => {
    activeDrive = null;
    start.disabled = !teachingOpen();
    start.textContent = "Drive again";
    for (const button of [reset, discard, stop]) button.disabled = true;
  });
}

// The list under the view: one line per drive saved on this page, kept up to date with the
// choice made after Stop.
const savedItems = new Map();
function listSaved(record, fate = null) {
  let item = savedItems.get(record.id);
  if (!item) {
    item = el("li", { dataset: { demo: String(record.id) } });
    savedItems.set(record.id, item);
    document.getElementById("saved").append(item);
  }
  const where = fate === "discard" ? "discarded" : (fate ? fate === "use" : record.used)
    ? "used in training" : "kept, not used in training";
  const note = record.note && fate !== "use" && fate !== "discard";
  item.replaceChildren(el("span", { text: `${summary(record)} — ${where}` }),
    ...(note ? [el("span", { class: "note", text: ` ${record.note}` })] : []));
}

class LiveDrive {
  constructor(startConfig, controls) {
    this.controls = controls;
    this.waiting = false;
    this.done = false;
    this.saved = [];
    this.socket = new WebSocket(driveSocketUrl());
    this.socket.onopen = () => this.send({ type: "open", start: startConfig });
    this.socket.onmessage = (event) => this.receive(JSON.parse(event.data));
    this.socket.onclose = (event) => this.closed(event);
    this.timer = null;
    this.step = 0;
    this.pause = new HiddenTabPause({
      detail: () => ({ step: this.step, page: "drive" }),
      onChange: (paused, seconds) => this.paused(paused, seconds),
    });
    say(status, "Connecting to the simulator…");
  }

  paused(paused, seconds) {
    view.rate?.reset();
    document.getElementById("paused").hidden = !paused;
    say(status, paused ? "Paused: the drive waits while this tab is hidden. Nothing is recorded meanwhile."
      : `Driving again after a pause of ${fmt(seconds)} s.`);
  }

  send(message) {
    if (this.socket.readyState === WebSocket.OPEN) this.socket.send(JSON.stringify(message));
  }

  receive(message) {
    if (message.type === "ready") {
      view.dt = message.dt || 0.04;
      view.clearPath();
      this.done = false;
      this.showState(message.state);
      this.controls.enabled = true;
      say(status, drivingHint(this.controls.state()));
      if (!this.timer) this.timer = setInterval(() => this.tick(), STEP_MS);
      this.pause.start();
    } else if (message.type === "state") {
      this.waiting = false;
      this.step = message.step ?? this.step + 1;
      this.showState(message);
      if (message.done) {
        this.done = true;
        const e = message.episode || {};
        say(status, `Episode over: ${Math.round((e.progress ?? 0) / 10)}% of the lap, average speed ${fmt(e.eas)}. ` +
          "Press Stop to save it, or Reset to save it and start again.", "ok");
      }
    } else if (message.type === "saved") {
      this.noteSaved(message);
    } else if (message.type === "stopped") {
      const record = this.noteSaved(message);
      this.finish();
      if (record) this.choose(record);
    } else if (message.type === "error" && message.code === "driving_elsewhere") {
      this.elsewhere = true;
      say(status, DRIVING_ELSEWHERE, "error");
    } else if (message.type === "error") {
      this.waiting = false;
      say(status, `The simulator refused that: ${message.message}`, "error");
    }
  }

  showState(state) {
    if (!state || !state.car) return;
    view.push(state.car, state.readouts);
  }

  noteSaved(message) {
    const record = message.stored_demonstration;
    if (record) {
      this.saved.push(record);
      listSaved(record);
      say(status, `Saved demonstration ${record.id} (${record.length} steps), ` +
        (record.used ? "used in training." : "not used in training.") + (record.note ? ` ${record.note}` : ""),
      record.note ? "info" : "ok");
    } else if (message.store_error) {
      say(status, `The drive was recorded but could not be stored: ${message.store_error}`, "error");
    }
    return record || null;
  }

  async choose(record) {
    try {
      const fate = await chooseFate(record);
      listSaved(record, fate);
      if (fate === "discard") say(status, `Demonstration ${record.id} was discarded.`, "ok");
      else if (fate) {
        say(status, `${CHOICES[fate]}: demonstration ${record.id} is ` +
          (fate === "use" ? "used in training." : "kept, not used in training. You can move it on the home page."), "ok");
      } else {
        say(status, `Demonstration ${record.id} stays ${record.used ? "used in training" : "not used in training"}.`);
      }
    } catch (error) {
      say(status, `Could not change demonstration ${record.id}: ${error.message}`, "error");
    }
  }

  tick() {
    const { action, commands } = this.controls.read();
    for (const command of commands) this.command(command);
    // Nothing may follow a stop: the session is closing and its reply is on the way. A hidden
    // tab sends nothing, so the simulator holds the car still.
    if (this.pause.paused || this.stopping || this.waiting || this.done ||
        this.socket.readyState !== WebSocket.OPEN) return;
    this.waiting = true; // one action in flight: the simulator paces the drive
    this.send({ type: "action", action });
  }

  command(name) {
    if (this.stopping) return;
    if (name === "reset" || name === "discard") {
      this.waiting = false;
      this.send({ type: "reset", discard: name === "discard" });
      say(status, name === "discard" ? "Restarting without keeping that drive…" : "Saving and restarting…");
    } else if (name === "stop") {
      if (this.stopping) return;
      this.stopping = true;
      this.controls.enabled = false;
      this.send({ type: "stop" });
      say(status, "Saving your drive…");
    }
  }

  finish() {
    if (this.finished) return;
    this.finished = true;
    clearInterval(this.timer);
    this.timer = null;
    this.controls.enabled = false;
    view.rate?.reset();
    this.pause.stop();
    document.getElementById("paused").hidden = true;
    window.dispatchEvent(new CustomEvent("interpret:drive-ended", { detail: this.saved }));
  }

  // The driver switched between keyboard and gamepad (or plugged one in): the hint follows.
  controlsChanged(state) {
    if (this.timer && !this.stopping && !this.done && status.textContent.startsWith("Drive!")) {
      say(status, drivingHint(state));
    }
  }

  closed(event) {
    if (this.finished) return;
    const driving = this.timer !== null;
    this.finish();
    if (this.elsewhere || event?.code === CLOSE_DRIVING_ELSEWHERE) {
      say(status, DRIVING_ELSEWHERE, "error");
    } else if (!driving) {
      // Closed before the simulator was ready: the refusal (if any) is already on screen.
      if (status.dataset.kind !== "error") say(status, "Could not reach the simulator. Try again in a moment.", "error");
    } else {
      // Lost mid-drive: the drive is normally stored as cut off (by the gateway, or by the
      // simulator if the gateway went down); the next page load says whether it was.
      markCutOff();
      say(status, "The connection to the server was lost before this drive was saved. Such a drive is normally kept as a cut-off drive: reload this page in a minute to see whether it was.", "error");
    }
  }
}

// --- the agent drives (a replay) -------------------------------------------------------------
async function setUpWatching(track, picker, me) {
  const go = document.getElementById("go");
  const replay = new Replay();
  go.textContent = "Let the agent drive from here";
  go.title = "The agent drives from this start; this counts as one test";
  for (const id of ["reset", "discard", "stop", "legend"]) document.getElementById(id).hidden = true;
  document.getElementById("watch-hint").hidden = false;
  document.getElementById("replay-controls").hidden = false;
  const demonstration = new URLSearchParams(location.search).get("demonstration");
  if (demonstration) {
    await replayDemonstration(demonstration, replay, track);
    return;
  }
  if (me.current_policy_id === null) {
    say(status, "The agent has not been trained yet: train and test it on the home page first.", "error");
  } else {
    say(status, "Choose a start, then let the agent drive. Each drive counts as one test.");
  }
  const progress = new DriveProgress(status);
  go.addEventListener("click", async () => {
    if (!teachingOpen()) return;
    go.disabled = true;
    say(status, "The agent is driving: you see the drive as the simulator computes it.");
    try {
      // The car moves as the states arrive; the replay holds them at real speed when the
      // simulator is faster than that, and the bar shows how far the computation got.
      const rollout = await streamTestDrive({ start: picker.value() }, {
        onStart: (line) => {
          progress.begin(line.max_steps);
          replay.begin(line.dt);
        },
        onStep: (state) => {
          progress.step(state.step);
          replay.append(state);
        },
      });
      progress.finish(rollout.metrics.steps ?? rollout.trajectory.steps, rollout.metrics.ended_early);
      replay.finish(fromTrajectoryJson(rollout.trajectory));
      say(status, `Test ${rollout.tested_count}: average speed ${fmt(rollout.eas)} ` +
        `(${Math.round((rollout.metrics.progress ?? 0) / 10)}% of the lap).`, "ok");
    } catch (error) {
      progress.fail();
      replay.finish(null);
      say(status, error.code === "interrupted"
        ? "The server stopped answering during the test drive, so it was not counted. Try again when it answers."
        : `The test drive failed: ${error.message}`, "error");
    } finally {
      go.disabled = !teachingOpen();
    }
  });
  const wanted = new URLSearchParams(location.search).get("rollout");
  if (wanted) {
    try {
      const bytes = await request(`/rollouts/${encodeURIComponent(wanted)}/trajectory`, { as: "bytes" });
      replay.play(fromTrajectoryNpz(await readNpz(bytes)));
      say(status, `Replaying test drive ${wanted}.`, "ok");
    } catch (error) {
      say(status, `Could not load test drive ${wanted}: ${error.message}`, "error");
    }
  }
}

// One of the participant's own demonstrations (`/watch?demonstration=<id>`, linked from the
// home page), replayed in the same view with the same controls as the agent's test drives.
async function replayDemonstration(id, replay, studyTrack) {
  const heading = `Replay of your demonstration ${id}`;
  document.getElementById("page-h1").textContent = heading;
  document.title = `${heading} — InterPReT`;
  document.getElementById("go").hidden = true;
  document.getElementById("watch-hint").textContent = "Your drive, replayed at real speed from " +
    "what was recorded: pause it, or drag the time slider to look closer.";
  say(status, `Loading demonstration ${id}…`);
  try {
    const path = `/demonstrations/${encodeURIComponent(id)}`;
    const [record, bytes] = await Promise.all([request(path), request(`${path}/npz`, { as: "bytes" })]);
    const track = record.track_seed === studyTrack.track_seed ? studyTrack : await loadTrack(record.track_seed);
    view.setTrack(track);
    view.ghost = null;
    // Where the start picker was: what this drive was, and the way to give another one.
    document.getElementById("picker").replaceChildren(
      el("h2", { id: "start-title", text: "Your demonstration" }),
      el("p", { text: `${summary(record)}; ${record.used ? "used in training" : "not used in training"}.` }),
      el("p", { class: "where", text: describeStart(track, record.start) }),
      el("p", {}, el("a", { href: "/drive", text: "Give another demonstration",
        title: "Drive again, from any start" })));
    replay.play(demonstrationTrajectory(track, record.start, await readNpz(bytes)));
    say(status, `Replaying your ${summary(record).replace(/^Demonstration/, "demonstration")}.`, "ok");
  } catch (error) {
    say(status, `Could not load demonstration ${id}: ${error.message}`, "error");
  }
}

export function fromTrajectoryJson(t) {
  return {
    x: t.pose.x, y: t.pose.y, angle: t.pose.angle, steps: t.steps ?? t.pose.x.length,
    dt: t.dt || 0.04, readouts: t.readouts || {}, speed: t.speed || [],
  };
}

function fromTrajectoryNpz(arrays) {
  const readouts = {};
  for (const [name, array] of Object.entries(arrays)) {
    if (name.startsWith("readout_")) readouts[name.slice(8)] = Array.from(array.data);
  }
  const x = Array.from(arrays.x.data);
  return { x, y: Array.from(arrays.y.data), angle: Array.from(arrays.angle.data), steps: x.length,
    dt: 0.04, readouts, speed: Array.from(arrays.speed.data) };
}

class Replay {
  constructor() {
    this.data = null;
    this.index = 0;
    this.playing = false;
    this.slider = document.getElementById("scrub");
    this.toggle = document.getElementById("play");
    this.toggle.addEventListener("click", () => this.setPlaying(!this.playing));
    this.slider.addEventListener("input", () => this.seek(Number(this.slider.value)));
    setInterval(() => this.tick(), STEP_MS);
  }

  play(data) {
    this.live = false;
    this.data = data;
    view.dt = data.dt;
    this.slider.max = String(Math.max(0, data.steps - 1));
    this.seek(0);
    this.setPlaying(true);
  }

  // A drive that is still being computed: states come with `append`, `finish` ends it.
  begin(dt) {
    this.live = true;
    this.data = { x: [], y: [], angle: [], speed: [], steps: 0, dt,
      readouts: { speed: [], average_speed: [], distance_to_centre: [], angle: [] } };
    this.index = -1;
    view.dt = dt;
    view.clearPath();
    this.setPlaying(true);
  }

  append(state) {
    const d = this.data;
    d.x.push(state.pose.x);
    d.y.push(state.pose.y);
    d.angle.push(state.pose.angle);
    d.speed.push(state.pose.speed);
    for (const [name, values] of Object.entries(d.readouts)) values.push(state.readouts[name]);
    d.steps = d.x.length;
    this.slider.max = String(d.steps - 1);
    if (this.index < 0) {
      this.index = 0;
      this.show();
    }
  }

  // The stored drive replaces the streamed states (the same numbers), where the replay is.
  finish(data) {
    this.live = false;
    if (!data) return;
    const at = Math.max(0, this.index);
    this.data = data;
    this.slider.max = String(Math.max(0, data.steps - 1));
    if (at >= data.steps) this.seek(data.steps - 1);
  }

  setPlaying(on) {
    this.playing = on && !!this.data;
    this.toggle.textContent = this.playing ? "Pause" : "Play";
    this.toggle.setAttribute("aria-pressed", String(this.playing));
  }

  seek(index) {
    if (!this.data) return;
    view.clearPath();
    for (let i = 0; i <= index; i++) view.path.x.push(this.data.x[i]), view.path.y.push(this.data.y[i]);
    view.path.x.pop();
    view.path.y.pop();
    this.index = index;
    this.show();
  }

  show() {
    const d = this.data;
    const i = this.index;
    const r = d.readouts;
    const at = (name) => (r[name] ? r[name][i] : undefined);
    view.push({ x: d.x[i], y: d.y[i], angle: d.angle[i] },
      { speed: at("speed") ?? d.speed[i], average_speed: at("average_speed"),
        distance_to_centre: at("distance_to_centre"), angle: at("angle") });
    this.slider.value = String(i);
    document.getElementById("replay-time").textContent = `${(i * d.dt).toFixed(1)} s / ${((d.steps - 1) * d.dt).toFixed(1)} s${this.live ? " so far" : ""}`;
  }

  tick() {
    if (!this.playing || !this.data) return;
    if (this.index >= this.data.steps - 1) {
      if (!this.live) this.setPlaying(false); // a drive still computed: wait for its next state
      return;
    }
    this.index += 1;
    this.show();
  }
}

main().catch(showFatal);
