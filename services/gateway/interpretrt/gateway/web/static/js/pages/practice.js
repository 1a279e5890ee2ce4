// Practice: laps on random tracks, never demonstrations. In the practice stage of a study with a
// protocol the server keeps the tally: the relay measures each practice drive from its own
// recording, answers the drive's `stop` with the gate (`practice` in the `stopped` reply), and
// moves the person on to teaching once the gate is met; this page only shows what it says, so a
// reload loses nothing. Otherwise (while teaching, or in a teaching-only study, whose practice is
// an optional warm-up) attempts are judged here against the same rule and counted for this visit
// only.

import { driveSocketUrl, request } from "../api.js";
import { renderBar } from "../bar.js";
import { el, fmt, say, showFatal } from "../chrome.js";
import { Controls, renderLegend } from "../controls.js";
import { DriveView, readoutElements } from "../drive-view.js";
import { HiddenTabPause } from "../pause.js";
import { SimRate } from "../sim-rate.js";
import { enterPage, loadProtocol, withdraw } from "../protocol.js";

const STEP_MS = 40;
// The paper's gate, for a study without a protocol: 90% of the lap at 42, 3 in a row or 20 tries.
const PAPER_RULE = { pass_progress: 0.9, pass_speed: 42, passes_needed: 3, max_attempts: 20 };
// An attempt ends a hair past the line (progress is on the 1000-per-lap scale), so the server's
// measurement of the same recording cannot fall just short of it.
const PAST_THE_LINE = 1;

const status = document.getElementById("status");
const view = new DriveView({ canvas: document.getElementById("scene"), minimap: document.getElementById("minimap"),
  readouts: readoutElements(), rate: new SimRate(status) }); // says when the simulation is slower than 25 Hz
const controls = new Controls();

let protocol = null; // GET /protocol
let counted = false; // the server keeps the tally (the practice stage)
let rule = PAPER_RULE;
let gate = null; // the server's PracticeStatus, while counted
const visit = []; // attempts on this visit: {passed, progress, average}
let attempt = null;

const percent = (share) => Math.round(share * 100);

function ruleNodes() {
  const parts = [`An attempt passes when you cover `, el("strong", { text: `${percent(rule.pass_progress)}%` }), " of the lap"];
  if (rule.pass_speed > 0) parts.push(" at an average speed of at least ", el("strong", { text: String(rule.pass_speed) }));
  parts.push(". Pass ", el("strong", { text: `${rule.passes_needed} in a row` }),
    ` (or make ${rule.max_attempts} attempts) ${counted ? "to move on" : "before you teach"}.`);
  return parts;
}

function streakOfVisit() {
  let streak = 0;
  for (let i = visit.length - 1; i >= 0 && visit[i].passed; i--) streak += 1;
  return streak;
}

function describe(passed, progress, average) {
  return `${passed ? "passed" : "not passed"} — ${Math.round(progress / 10)}% of the lap at an average speed of ${fmt(average)}`;
}

// The server's tally while it counts, and after the gate until a warm-up attempt is made here.
function fromServer() {
  return counted || (protocol.has_protocol && !!gate && visit.length === 0);
}

function showTally() {
  const server = fromServer();
  const attempts = server ? gate.attempts : visit.length;
  const streak = server ? gate.passes_in_row : streakOfVisit();
  document.getElementById("rule").replaceChildren(...ruleNodes());
  document.getElementById("attempts-label").textContent = server ? "Attempts" : "Attempts on this visit";
  document.getElementById("attempts").textContent = `${attempts} of ${rule.max_attempts}`;
  document.getElementById("streak").textContent = `${streak} of ${rule.passes_needed}`;
  document.getElementById("tally-line").textContent =
    `Pass ${streak} of ${rule.passes_needed} in a row, attempt ${attempts} of ${rule.max_attempts}.`;
  const last = document.getElementById("last-attempt");
  last.hidden = !(server && gate.last);
  if (server && gate.last) {
    last.textContent = `Last attempt: ${describe(gate.last.passed, gate.last.progress * 1000, gate.last.average_speed)}.`;
  }
  document.getElementById("attempt-list").replaceChildren(...visit.map((a, i) =>
    el("li", { class: a.passed ? "pass" : "fail", text: `Attempt ${i + 1}: ${describe(a.passed, a.progress, a.average)}` })));
  showMode();
}

function showMode() {
  // A gate this study requires (and the server keeps); otherwise practice is a warm-up.
  const gated = protocol.has_protocol && !!gate?.required;
  const note = document.getElementById("mode-note");
  if (counted) {
    note.textContent = "Your attempts are saved as you go: you can reload this page without losing them.";
  } else if (gated) {
    note.textContent = "You have finished the practice. You can keep warming up here: these attempts are not counted.";
  } else {
    note.textContent = "Practice is optional in this study: these attempts are not counted.";
  }
  const complete = gated ? !counted || gate.done
    : streakOfVisit() >= rule.passes_needed || visit.length >= rule.max_attempts;
  document.getElementById("done").hidden = !complete;
  if (complete) {
    const passed = gated && gate.passes_in_row >= gate.passes_needed;
    document.getElementById("done-text").textContent = !gated
      ? "Practice complete. Go and teach your agent when you are ready."
      : passed ? `Practice complete: you passed ${gate.passes_in_row} in a row. You can now teach your agent.`
        : `Practice complete: you have made all ${gate.max_attempts} attempts. You can now teach your agent.`;
  }
  document.getElementById("skip").hidden = counted;
}

// The server's answer to a counted attempt: the tally, and whether the practice is over.
function takeGate(next) {
  const before = gate ? gate.attempts : 0;
  gate = next;
  if (gate.done) {
    counted = false; // the server moved the stage on to teaching
    protocol = { ...protocol, stage: "teaching" };
  }
  showTally();
  return gate.attempts > before ? gate.last : null;
}

class Attempt {
  constructor(seed) {
    this.seed = seed;
    this.counted = counted;
    this.socket = new WebSocket(driveSocketUrl());
    this.waiting = false;
    this.over = false;
    this.answered = false;
    this.step = 0;
    this.best = { progress: 0, average: 0 };
    this.socket.onopen = () => this.socket.send(JSON.stringify({ type: "open", track_seed: this.seed }));
    this.socket.onmessage = (event) => this.receive(JSON.parse(event.data));
    this.socket.onclose = () => (this.over ? this.answer(null) : this.end("the connection closed"));
    this.timer = null;
    this.pause = new HiddenTabPause({
      detail: () => ({ step: this.step, page: "practice", track_seed: this.seed }),
      onChange: (paused, seconds) => {
        view.rate.reset();
        document.getElementById("paused").hidden = !paused;
        say(status, paused ? "Paused: the attempt waits while this tab is hidden."
          : `Driving again after a pause of ${fmt(seconds)} s.`);
      },
    });
    say(status, "Building a new random track…");
  }

  receive(message) {
    if (message.type === "stopped") return this.answer(message);
    if (this.over) return;
    if (message.type === "ready") {
      view.setTrack(message.track);
      document.getElementById("overlay").hidden = true;
      document.getElementById("minimap").hidden = false;
      view.dt = message.dt || 0.04;
      view.clearPath();
      view.push(message.state.car, message.state.readouts);
      controls.enabled = true;
      say(status, `Go! Cover ${percent(rule.pass_progress)}% of the lap` +
        (rule.pass_speed > 0 ? ` at an average speed of ${rule.pass_speed} or more.` : "."));
      this.timer = setInterval(() => this.tick(), STEP_MS);
      this.pause.start();
    } else if (message.type === "state") {
      this.waiting = false;
      this.step = message.step;
      view.push(message.car, message.readouts);
      const average = message.readouts.average_speed;
      const progress = average * message.step * view.dt;
      this.best = { progress, average };
      document.getElementById("lap").value = Math.min(1000, progress);
      document.getElementById("lap-text").textContent = `${Math.min(100, Math.round(progress / 10))}%`;
      if (progress >= rule.pass_progress * 1000 + PAST_THE_LINE) this.end(average >= rule.pass_speed ? "" : "too slow");
      else if (message.done) this.end(`the run ended before ${percent(rule.pass_progress)}% of the lap`);
    } else if (message.type === "error" && message.code === "driving_elsewhere") {
      this.elsewhere = true; // the gateway closes this socket: the sentence stays, no verdict
      say(status, message.message, "error");
    } else if (message.type === "error") {
      say(status, `The simulator refused that: ${message.message}`, "error");
    }
  }

  tick() {
    const { action, commands } = controls.read();
    if (commands.includes("stop")) return this.end("given up");
    if (commands.includes("reset")) return this.end("restarted");
    if (this.pause.paused || this.waiting || this.over || this.socket.readyState !== WebSocket.OPEN) return;
    this.waiting = true;
    this.socket.send(JSON.stringify({ type: "action", action }));
  }

  // The attempt is over: the drive stops (its recording is what the server measures).
  end(why) {
    if (this.over) return;
    this.over = true;
    this.why = why;
    clearInterval(this.timer);
    controls.enabled = false;
    this.pause.stop();
    view.rate.reset();
    document.getElementById("paused").hidden = true;
    document.getElementById("giveup").disabled = true;
    if (this.socket.readyState === WebSocket.OPEN) {
      this.socket.send(JSON.stringify({ type: "stop" }));
      if (this.counted) say(status, "Checking your attempt…");
    }
    if (!this.counted || this.socket.readyState !== WebSocket.OPEN) this.answer(null);
  }

  // The verdict: the server's for a counted attempt (`stopped` carries the gate), this page's
  // for a warm-up.
  async answer(stopped) {
    if (this.answered || (this.counted && !stopped && this.socket.readyState === WebSocket.OPEN)) return;
    this.answered = true;
    if (this.elsewhere) { // refused (another tab drives): nothing was recorded, nothing to judge
      document.getElementById("go").disabled = false;
      attempt = null;
      return;
    }
    const { progress, average } = this.best;
    if (this.counted) {
      let last = null;
      try {
        last = takeGate(stopped?.practice ?? (await request("/practice")));
      } catch (error) {
        say(status, `Could not read your practice tally: ${error.message}`, "error");
      }
      if (!last) say(status, "This attempt was not counted: nothing was recorded. Try again.", "error");
      else {
        say(status, last.passed ? `Passed! ${Math.round(last.progress * 100)}% of the lap at an average speed of ${fmt(last.average_speed)}.`
          : `Not passed${this.why ? ` (${this.why})` : ""}: ${Math.round(last.progress * 100)}% of the lap at ${fmt(last.average_speed)}.`,
        last.passed ? "ok" : "error");
      }
      if (gate?.done) {
        // The stage is teaching now: the bar gets the teaching pages' links.
        loadProtocol().then((fresh) => renderBar("/practice", fresh, { onWithdraw: withdraw })).catch(() => {});
        document.getElementById("start-teaching").focus();
      }
    } else {
      const passed = this.why === "";
      visit.push({ passed, progress, average });
      showTally();
      say(status, passed
        ? `Passed! ${Math.round(progress / 10)}% of the lap at an average speed of ${fmt(average)}.`
        : `Not passed (${this.why}): ${Math.round(progress / 10)}% of the lap at ${fmt(average)}.`,
      passed ? "ok" : "error");
    }
    document.getElementById("go").disabled = false;
    attempt = null;
  }
}

async function startAttempt() {
  const go = document.getElementById("go");
  go.disabled = true;
  try {
    const next = await request("/practice"); // a fresh random track, and the tally as it stands
    if (counted) takeGate(next);
    attempt = new Attempt(next.next_track_seed);
    document.getElementById("giveup").disabled = false;
    document.getElementById("scene").focus();
  } catch (error) {
    go.disabled = false;
    say(status, `Could not start an attempt: ${error.message}`, "error");
  }
}

async function main() {
  const entered = await enterPage("/practice");
  if (!entered) return;
  protocol = entered.status;
  // Earlier versions kept the tally here; the server's is the only one now.
  localStorage.removeItem(`interpret.practice.${entered.me.participant_id}`);
  counted = protocol.stage === "practice";
  const settings = protocol.settings?.practice;
  if (settings) {
    rule = { pass_progress: settings.pass_progress, pass_speed: settings.pass_speed,
      passes_needed: settings.passes_in_row, max_attempts: settings.max_attempts };
  }
  gate = protocol.practice;
  showTally();
  renderLegend(document.getElementById("legend"), { Reset: "Restart the attempt", "Stop and save": "Give up" });
  const go = document.getElementById("go");
  go.disabled = false;
  go.addEventListener("click", startAttempt);
  document.getElementById("giveup").addEventListener("click", () => attempt?.end("given up"));
  window.addEventListener("pagehide", () => attempt?.end("left the page"));
  say(status, "Press “Start an attempt” when you are ready.");
}

main().catch(showFatal);
