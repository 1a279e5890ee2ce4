// What the driver does, read once per decision step: a gamepad through the Gamepad API (left
// stick steers, right trigger gas, left trigger brake, A reset, B stop) or the keyboard (arrows or
// WASD; R reset; Enter or Q stop). Keys ramp the steering so a tap is not a full lock.

const GAS_KEYS = ["ArrowUp", "KeyW"];
const BRAKE_KEYS = ["ArrowDown", "KeyS", "Space"];
const LEFT_KEYS = ["ArrowLeft", "KeyA"];
const RIGHT_KEYS = ["ArrowRight", "KeyD"];
const RESET_KEYS = ["KeyR"];
const STOP_KEYS = ["Enter", "KeyQ"];
const DRIVING_KEYS = new Set([...GAS_KEYS, ...BRAKE_KEYS, ...LEFT_KEYS, ...RIGHT_KEYS]);

// Standard-mapping gamepad buttons.
const BUTTON_A = 0;
const BUTTON_B = 1;
const LEFT_TRIGGER = 6;
const RIGHT_TRIGGER = 7;
const STICK_DEAD_ZONE = 0.08;

export class Controls {
  constructor(target = window) {
    this.down = new Set();
    this.steer = 0;
    this.pending = [];
    this.padButtons = [false, false];
    this.source = "keyboard";
    this.enabled = false;
    this._onKeyDown = (event) => this.keyDown(event);
    this._onKeyUp = (event) => this.down.delete(event.code);
    this._onBlur = () => this.down.clear();
    target.addEventListener("keydown", this._onKeyDown);
    target.addEventListener("keyup", this._onKeyUp);
    window.addEventListener("blur", this._onBlur);
  }

  keyDown(event) {
    if (!this.enabled) return;
    const tag = event.target && event.target.tagName;
    // Typing into a field (the start picker's numbers) is not driving.
    if (tag === "INPUT" || tag === "TEXTAREA" || tag === "SELECT") return;
    if (DRIVING_KEYS.has(event.code)) {
      event.preventDefault();
      this.down.add(event.code);
      this.source = "keyboard";
    } else if (!event.repeat && RESET_KEYS.includes(event.code)) {
      event.preventDefault();
      this.pending.push("reset");
    } else if (!event.repeat && STOP_KEYS.includes(event.code) && tag !== "BUTTON") {
      event.preventDefault();
      this.pending.push("stop");
    }
  }

  any(codes) {
    return codes.some((code) => this.down.has(code));
  }

  gamepad() {
    const pads = navigator.getGamepads ? navigator.getGamepads() : [];
    for (const pad of pads) if (pad && pad.connected) return pad;
    return null;
  }

  // The action for the next step, [steer, gas, brake], and any reset/stop the driver asked for.
  read() {
    const pad = this.gamepad();
    let steer;
    let gas;
    let brake;
    const keySteer = (this.any(RIGHT_KEYS) ? 1 : 0) - (this.any(LEFT_KEYS) ? 1 : 0);
    if (pad && this.down.size === 0) {
      const x = pad.axes[0] || 0;
      steer = Math.abs(x) < STICK_DEAD_ZONE ? 0 : x;
      gas = pad.buttons[RIGHT_TRIGGER] ? pad.buttons[RIGHT_TRIGGER].value : 0;
      brake = pad.buttons[LEFT_TRIGGER] ? pad.buttons[LEFT_TRIGGER].value : 0;
      if (steer || gas || brake) this.source = "gamepad";
      this.padEdges(pad);
      this.steer = steer;
    } else {
      // Ramp towards full lock over ~0.3 s, and back to straight a little faster.
      const rate = keySteer === 0 ? 0.25 : 0.14;
      this.steer += Math.max(-rate, Math.min(rate, keySteer - this.steer));
      steer = this.steer;
      gas = this.any(GAS_KEYS) ? 1 : 0;
      brake = this.any(BRAKE_KEYS) ? 0.8 : 0;
      if (pad) this.padEdges(pad);
    }
    const commands = this.pending.splice(0);
    const clip = (v, lo, hi) => Math.max(lo, Math.min(hi, Number.isFinite(v) ? v : 0));
    return {
      action: [clip(steer, -1, 1), clip(gas, 0, 1), clip(brake, 0, 1)].map((v) => Math.round(v * 1000) / 1000),
      commands,
    };
  }

  padEdges(pad) {
    const a = !!(pad.buttons[BUTTON_A] && pad.buttons[BUTTON_A].pressed);
    const b = !!(pad.buttons[BUTTON_B] && pad.buttons[BUTTON_B].pressed);
    if (a && !this.padButtons[0]) this.pending.push("reset");
    if (b && !this.padButtons[1]) this.pending.push("stop");
    this.padButtons = [a, b];
  }
}

// The controls legend, shared by the driving and practice pages.
export const LEGEND = [
  ["Steer", "left stick", "← → or A D"],
  ["Gas", "right trigger", "↑ or W"],
  ["Brake", "left trigger", "↓ S or Space"],
  ["Reset", "A", "R"],
  ["Stop and save", "B", "Enter or Q"],
];

// `renames` changes what a row does on a page, e.g. {"Stop and save": "Give up"} in practice.
export function renderLegend(table, renames = {}) {
  table.innerHTML = "<caption>Controls</caption><thead><tr><th scope=\"col\">To</th>" +
    "<th scope=\"col\">Gamepad</th><th scope=\"col\">Keyboard</th></tr></thead>";
  const body = document.createElement("tbody");
  for (const [what, pad, keys] of LEGEND) {
    const row = body.insertRow();
    const th = document.createElement("th");
    th.scope = "row";
    th.textContent = renames[what] || what;
    row.append(th);
    row.insertCell().textContent = pad;
    row.insertCell().textContent = keys;
  }
  table.append(body);
}
