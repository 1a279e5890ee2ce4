// A test drive watched while the simulator computes it (`POST /rollouts/stream`): each state is
// handed to the page as it arrives, and a bar shows real progress ("step 340 of 1000"), so the
// person never waits in front of a still picture. The last line is the stored rollout, exactly
// what `POST /rollouts` answers.

import { streamLines } from "./api.js";
import { el } from "./chrome.js";

// `body`: the request ({start, max_steps?, policy_id?}); `onStart({max_steps, dt})`,
// `onStep(state)` with state {step, pose {x, y, angle}, readouts {...}}. Resolves to the rollout.
export async function streamTestDrive(body, { onStart = () => {}, onStep = () => {} } = {}) {
  const last = await streamLines("/rollouts/stream", { json: body }, (line) => {
    if (line.type === "start") onStart(line);
    else if (line.type === "step") onStep(stateOf(line));
  });
  return last.rollout;
}

function stateOf(line) {
  return {
    step: line.step,
    pose: { x: line.x, y: line.y, angle: line.angle, speed: line.speed },
    readouts: { speed: line.speed, average_speed: line.average_speed,
      distance_to_centre: line.distance_to_centre, angle: line.road_angle },
  };
}

// The progress of the drive being computed, under the driving view.
export class DriveProgress {
  constructor(before) {
    this.label = el("span", { id: "drive-progress-label", text: "Computing the agent's drive" });
    this.bar = el("progress", { id: "drive-progress-bar", max: "1000", value: "0",
      "aria-labelledby": "drive-progress-label drive-progress-count" });
    this.count = el("span", { id: "drive-progress-count", class: "count" });
    this.node = el("div", { class: "drive-progress", id: "drive-progress", hidden: true },
      this.label, this.bar, this.count);
    before.before(this.node);
    this.max = 1000;
  }

  begin(max) {
    this.max = max;
    this.bar.max = max;
    this.bar.value = 0;
    this.label.textContent = "Computing the agent's drive";
    this.count.textContent = `step 0 of ${max}`;
    this.node.hidden = false;
  }

  step(step) {
    this.bar.value = step + 1;
    this.count.textContent = `step ${step + 1} of ${this.max}`;
  }

  finish(steps, endedEarly) {
    this.bar.value = this.max;
    this.label.textContent = "Drive computed";
    this.count.textContent = endedEarly || steps < this.max
      ? `${steps} steps (the drive ended before step ${this.max})`
      : `all ${steps} steps`;
  }

  fail() {
    this.label.textContent = "Drive not finished";
  }
}
