// A drive pauses while its tab is hidden. The simulator steps only when it gets an action, so
// sending none holds the car where it is and records nothing for the time away (a drive used to
// go on recording idle steps while the person was in another tab). Both edges go into the
// participant's event log, so the experimenter can see the gap.

import { request } from "./api.js";

function log(kind, detail) {
  // The log is for the study's record; a drive never waits for it or fails with it.
  request("/events", { method: "POST", json: { kind, detail } }).catch(() => {});
}

export class HiddenTabPause {
  // `onChange(paused, seconds)`: seconds away when it resumes; `detail()`: what to log with it.
  constructor({ onChange, detail = () => ({}) }) {
    this.onChange = onChange;
    this.detail = detail;
    this.active = false;
    this.paused = false;
    this.since = 0;
    this._listener = () => this.check();
    document.addEventListener("visibilitychange", this._listener);
  }

  // While a drive runs; a hidden tab at the start pauses it at once.
  start() {
    this.active = true;
    this.check();
  }

  stop() {
    this.active = false;
    this.paused = false;
  }

  check() {
    if (!this.active) return;
    if (document.hidden && !this.paused) {
      this.paused = true;
      this.since = performance.now();
      log("drive_paused", this.detail());
      this.onChange(true, 0);
    } else if (!document.hidden && this.paused) {
      this.paused = false;
      const seconds = Math.round((performance.now() - this.since) / 100) / 10;
      log("drive_resumed", { ...this.detail(), paused_s: seconds });
      this.onChange(false, seconds);
    }
  }
}
