// How fast the live drive's states really arrive. The simulator steps once per action and the page
// sends one action at a time, so on a loaded server the drive runs slower than its 25 steps a
// second: the car then moves in slow motion. The notice says so in plain words while it lasts.

import { el } from "./chrome.js";

export const TARGET_HZ = 25;
const WINDOW_MS = 2000; // the rate is measured over the last two seconds of states
const MIN_SPAN_MS = 1500; // no verdict on less
const GAP_MS = 1000; // a longer silence (a pause, a reset) starts the measurement again
const SLOW_BELOW = 22; // steps a second; clearly under 25, not a timer's jitter
const FAST_AGAIN = 23.5;

export function slowNotice(rate) {
  const n = Math.max(1, Math.round(rate));
  return `The simulation is running slower than real time (${n} step${n === 1 ? "" : "s"} a second ` +
    `instead of ${TARGET_HZ}): your drive still counts, but the car moves in slow motion.`;
}

export class SimRate {
  // `before`: the element the notice goes in front of.
  constructor(before) {
    this.node = el("p", { class: "sim-rate", id: "sim-rate", role: "status", hidden: true });
    before.before(this.node);
    this.times = [];
    this.slow = false;
    this.rate = null;
  }

  // One state arrived (drive-view.js calls this from `push`).
  tick(now = performance.now()) {
    const times = this.times;
    if (times.length && now - times[times.length - 1] > GAP_MS) times.length = 0;
    times.push(now);
    while (times.length > 2 && now - times[0] > WINDOW_MS) times.shift();
    const span = now - times[0];
    if (span < MIN_SPAN_MS) return;
    this.rate = ((times.length - 1) * 1000) / span;
    if (!this.slow && this.rate < SLOW_BELOW) this.slow = true;
    else if (this.slow && this.rate >= FAST_AGAIN) this.slow = false;
    this.show();
  }

  // The drive stopped (or restarts): forget the measurement; the notice goes.
  reset() {
    this.times.length = 0;
    this.slow = false;
    this.rate = null;
    this.show();
  }

  show() {
    const text = this.slow ? slowNotice(this.rate) : "";
    // Rewritten only when the number changes, so a screen reader is not told every step.
    if (this.node.textContent !== text) this.node.textContent = text;
    this.node.hidden = !this.slow;
    document.body.dataset.simRate = this.rate === null ? "" : this.rate.toFixed(1);
  }
}
