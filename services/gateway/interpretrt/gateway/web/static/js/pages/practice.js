// Practice: attempts on random tracks, never stored. An attempt passes once the car has covered
// 90% of the lap with an average speed of at least 42 (progress = average speed × time, on the
// 1000-per-lap scale). Three passes in a row, or 20 attempts, complete the practice. The tally is
// kept in this browser per participant.

import { driveSocketUrl, requireParticipant } from "../api.js";
import { el, fmt, renderBar, say, showFatal } from "../chrome.js";
import { Controls, renderLegend } from "../controls.js";
import { DriveView, readoutElements } from "../drive-view.js";

export const PASS_PROGRESS = 900;
export const PASS_SPEED = 42;
const STREAK_NEEDED = 3;
const MAX_ATTEMPTS = 20;
const STEP_MS = 40;

const status = document.getElementById("status");
const view = new DriveView({ canvas: document.getElementById("scene"), minimap: document.getElementById("minimap"),
  readouts: readoutElements() });
const controls = new Controls();
let tally = null;
let tallyKey = "";
let attempt = null;

function loadTally(participantId) {
  tallyKey = `interpret.practice.${participantId}`;
  try {
    return JSON.parse(localStorage.getItem(tallyKey)) || { attempts: [], streak: 0 };
  } catch {
    return { attempts: [], streak: 0 };
  }
}

function showTally() {
  document.getElementById("attempts").textContent = `${tally.attempts.length} of ${MAX_ATTEMPTS}`;
  document.getElementById("streak").textContent = `${tally.streak} of ${STREAK_NEEDED}`;
  document.getElementById("attempt-list").replaceChildren(...tally.attempts.map((a, i) =>
    el("li", { class: a.passed ? "pass" : "fail",
      text: `Attempt ${i + 1}: ${a.passed ? "passed" : "not passed"} — ${Math.round(a.progress / 10)}% at ${fmt(a.average)}` })));
  const complete = tally.streak >= STREAK_NEEDED || tally.attempts.length >= MAX_ATTEMPTS;
  document.getElementById("done").hidden = !complete;
  return complete;
}

function record(result) {
  tally.attempts.push(result);
  tally.streak = result.passed ? tally.streak + 1 : 0;
  localStorage.setItem(tallyKey, JSON.stringify(tally));
  showTally();
}

class Attempt {
  constructor() {
    this.seed = 1000 + Math.floor(Math.random() * 1_000_000);
    this.socket = new WebSocket(driveSocketUrl());
    this.waiting = false;
    this.over = false;
    this.best = { progress: 0, average: 0 };
    this.socket.onopen = () => this.socket.send(JSON.stringify({ type: "open", track_seed: this.seed }));
    this.socket.onmessage = (event) => this.receive(JSON.parse(event.data));
    this.socket.onclose = () => this.end(false, "the connection closed");
    this.timer = null;
    say(status, "Building a new random track…");
  }

  receive(message) {
    if (this.over) return; // the discarding reset's `ready` must not start a new run
    if (message.type === "ready") {
      view.setTrack(message.track);
      document.getElementById("overlay").hidden = true;
      document.getElementById("minimap").hidden = false;
      view.dt = message.dt || 0.04;
      view.clearPath();
      view.push(message.state.car, message.state.readouts);
      controls.enabled = true;
      say(status, "Go! Cover 90% of the lap at an average speed of 42 or more.");
      this.timer = setInterval(() => this.tick(), STEP_MS);
    } else if (message.type === "state") {
      this.waiting = false;
      view.push(message.car, message.readouts);
      const average = message.readouts.average_speed;
      const progress = average * message.step * view.dt;
      this.best = { progress, average };
      document.getElementById("lap").value = Math.min(1000, progress);
      document.getElementById("lap-text").textContent = `${Math.min(100, Math.round(progress / 10))}%`;
      if (progress >= PASS_PROGRESS) this.end(average >= PASS_SPEED, average >= PASS_SPEED ? "" : "too slow");
      else if (message.done) this.end(false, "the run ended before 90% of the lap");
    } else if (message.type === "error") {
      say(status, `The simulator refused that: ${message.message}`, "error");
    }
  }

  tick() {
    const { action, commands } = controls.read();
    if (commands.includes("stop")) return this.end(false, "given up");
    if (commands.includes("reset")) return this.end(false, "restarted");
    if (this.waiting || this.over || this.socket.readyState !== WebSocket.OPEN) return;
    this.waiting = true;
    this.socket.send(JSON.stringify({ type: "action", action }));
  }

  end(passed, why) {
    if (this.over) return;
    this.over = true;
    clearInterval(this.timer);
    controls.enabled = false;
    if (this.socket.readyState === WebSocket.OPEN) {
      // Practice is never a demonstration: throw the recording away, then close the session.
      this.socket.send(JSON.stringify({ type: "reset", discard: true }));
      this.socket.send(JSON.stringify({ type: "stop" }));
    }
    record({ passed, progress: this.best.progress, average: this.best.average, seed: this.seed });
    say(status, passed
      ? `Passed! ${Math.round(this.best.progress / 10)}% of the lap at an average speed of ${fmt(this.best.average)}.`
      : `Not passed (${why}): ${Math.round(this.best.progress / 10)}% of the lap at ${fmt(this.best.average)}.`,
    passed ? "ok" : "error");
    document.getElementById("go").disabled = false;
    document.getElementById("giveup").disabled = true;
    attempt = null;
  }
}

async function main() {
  renderBar("/practice");
  const me = await requireParticipant();
  if (!me) return;
  tally = loadTally(me.participant_id);
  showTally();
  renderLegend(document.getElementById("legend"), { Reset: "Give up", "Stop and save": "Give up" });
  const go = document.getElementById("go");
  go.disabled = false;
  go.addEventListener("click", () => {
    go.disabled = true;
    document.getElementById("giveup").disabled = false;
    attempt = new Attempt();
    document.getElementById("scene").focus();
  });
  document.getElementById("giveup").addEventListener("click", () => attempt?.end(false, "given up"));
  window.addEventListener("pagehide", () => attempt?.end(false, "left the page"));
  say(status, "Press “Start an attempt” when you are ready.");
}

main().catch(showFatal);
