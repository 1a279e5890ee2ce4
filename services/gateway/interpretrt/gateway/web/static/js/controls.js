// What the driver does, read once per decision step: a gamepad through the Gamepad API (left
// stick steers, right trigger gas, left trigger brake, A reset, B stop) or the keyboard (arrows or
// WASD; R reset; Enter or Q stop). Keys ramp the steering so a tap is not a full lock.
//
// Gamepads: with `pad.mapping === "standard"` the browser has put every control where the W3C
// layout says (triggers are buttons 6 and 7, with an analogue `value`). Any other mapping is the
// pad's raw report, and many pads (Xbox-style pads on Linux and Firefox among them) give their
// triggers as axes 2 and 5, resting at −1 and reaching +1 when pulled; that is what is read then.
// Dead zones are rescaled, so a stick or trigger just past one starts from 0, not with a jump.

const GAS_KEYS = ["ArrowUp", "KeyW"];
const BRAKE_KEYS = ["ArrowDown", "KeyS", "Space"];
const LEFT_KEYS = ["ArrowLeft", "KeyA"];
const RIGHT_KEYS = ["ArrowRight", "KeyD"];
const RESET_KEYS = ["KeyR"];
const STOP_KEYS = ["Enter", "KeyQ"];
const DRIVING_KEYS = new Set([...GAS_KEYS, ...BRAKE_KEYS, ...LEFT_KEYS, ...RIGHT_KEYS]);

const BUTTON_A = 0;
const BUTTON_B = 1;
// Standard mapping: the triggers are buttons.
const LEFT_TRIGGER_BUTTON = 6;
const RIGHT_TRIGGER_BUTTON = 7;
// Non-standard mapping, the common raw layout: the triggers are axes 2 (left) and 5 (right).
const LEFT_TRIGGER_AXIS = 2;
const RIGHT_TRIGGER_AXIS = 5;
const STICK_DEAD_ZONE = 0.1;
const TRIGGER_DEAD_ZONE = 0.05;

// |v| below `zone` reads 0; above it the rest of the travel is stretched back onto 0…1.
export function rescaleDeadZone(value, zone) {
  const v = Number.isFinite(value) ? value : 0;
  const size = Math.abs(v);
  if (size <= zone) return 0;
  return Math.sign(v) * Math.min(1, (size - zone) / (1 - zone));
}

// How each control is read from one pad: the layout's name for the hint, and the readers.
export function padLayout(pad) {
  const buttonValue = (index) => {
    const b = pad.buttons[index];
    return b ? (typeof b === "object" ? b.value : Number(b)) : 0;
  };
  const axisCount = pad.axes ? pad.axes.length : 0;
  if (pad.mapping !== "standard" && axisCount > RIGHT_TRIGGER_AXIS) {
    return { standard: false, triggers: "axes", gas: (s) => s.triggerAxis(pad, RIGHT_TRIGGER_AXIS),
      brake: (s) => s.triggerAxis(pad, LEFT_TRIGGER_AXIS) };
  }
  return { standard: pad.mapping === "standard", triggers: "buttons",
    gas: () => buttonValue(RIGHT_TRIGGER_BUTTON), brake: () => buttonValue(LEFT_TRIGGER_BUTTON) };
}

export class Controls {
  // `onChange(state)` is called when the pad connects or disconnects and when the driver
  // switches between keyboard and gamepad: state = {pad: {id, standard, triggers} | null, source}.
  constructor(target = window, { onChange = () => {} } = {}) {
    this.down = new Set();
    this.steer = 0;
    this.pending = [];
    this.padButtons = [false, false];
    this.source = "keyboard";
    this.enabled = false;
    this.onChange = onChange;
    this.padKey = null; // which pad the last report was about, to report changes only
    this.pad = null;
    // Raw trigger axes that have not moved yet: some browsers report 0 (not −1) until the first
    // pull, which would read as a half-pressed trigger.
    this.movedAxes = new Map();
    this._onKeyDown = (event) => this.keyDown(event);
    this._onKeyUp = (event) => this.down.delete(event.code);
    this._onBlur = () => this.down.clear();
    target.addEventListener("keydown", this._onKeyDown);
    target.addEventListener("keyup", this._onKeyUp);
    window.addEventListener("blur", this._onBlur);
    const check = () => this.gamepad();
    window.addEventListener("gamepadconnected", check);
    window.addEventListener("gamepaddisconnected", check);
    // Between drives nothing reads the pad: look now and then so the indicator stays true.
    this._poll = setInterval(() => { if (!this.enabled) check(); }, 500);
    this.padKey = undefined; // so that the first look reports, pad or none
    check();
  }

  keyDown(event) {
    if (!this.enabled) return;
    const tag = event.target && event.target.tagName;
    // Typing into a field (the start picker's numbers) is not driving.
    if (tag === "INPUT" || tag === "TEXTAREA" || tag === "SELECT") return;
    if (DRIVING_KEYS.has(event.code)) {
      event.preventDefault();
      this.down.add(event.code);
      this.setSource("keyboard");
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

  // The first connected pad (or null); a change of pad is reported to `onChange`.
  gamepad() {
    let pads = [];
    try {
      pads = navigator.getGamepads ? Array.from(navigator.getGamepads() || []) : [];
    } catch {
      pads = []; // a page without the permission (an iframe) has no pads
    }
    const pad = pads.find((p) => p && p.connected) || null;
    const layout = pad ? padLayout(pad) : null;
    const key = pad ? `${pad.index}|${pad.id}|${pad.mapping}|${layout.triggers}` : null;
    if (key !== this.padKey) {
      this.padKey = key;
      this.pad = pad && { id: String(pad.id || "gamepad"), standard: layout.standard, triggers: layout.triggers };
      this.movedAxes.clear();
      if (!pad) this.source = "keyboard";
      this.report();
    }
    return pad;
  }

  // What the driver has now: {pad: {id, standard, triggers} | null, source}.
  state() {
    return { pad: this.pad || null, source: this.source };
  }

  report() {
    this.onChange(this.state());
  }

  setSource(source) {
    if (source === this.source) return;
    this.source = source;
    this.report();
  }

  // A raw trigger axis (−1 released … +1 pulled) as 0…1.
  triggerAxis(pad, index) {
    const raw = pad.axes[index];
    if (!Number.isFinite(raw)) return 0;
    if (!this.movedAxes.get(index)) {
      if (raw === 0) return 0; // not reported yet
      this.movedAxes.set(index, true);
    }
    return (raw + 1) / 2;
  }

  // The action for the next step, [steer, gas, brake], and any reset/stop the driver asked for.
  read() {
    const pad = this.gamepad();
    let steer;
    let gas;
    let brake;
    const keySteer = (this.any(RIGHT_KEYS) ? 1 : 0) - (this.any(LEFT_KEYS) ? 1 : 0);
    if (pad && this.down.size === 0) {
      const layout = padLayout(pad);
      steer = rescaleDeadZone(pad.axes[0] || 0, STICK_DEAD_ZONE);
      gas = rescaleDeadZone(layout.gas(this), TRIGGER_DEAD_ZONE);
      brake = rescaleDeadZone(layout.brake(this), TRIGGER_DEAD_ZONE);
      if (steer || gas || brake) this.setSource("gamepad");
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
    const pressed = (index) => {
      const b = pad.buttons[index];
      return !!(b && (typeof b === "object" ? b.pressed : b > 0.5));
    };
    const a = pressed(BUTTON_A);
    const b = pressed(BUTTON_B);
    if (a && !this.padButtons[0]) this.pending.push("reset");
    if (b && !this.padButtons[1]) this.pending.push("stop");
    if (a || b) this.setSource("gamepad");
    this.padButtons = [a, b];
  }
}

// The line that tells the driver how to drive, naming the controls they are using.
export function drivingHint({ pad, source }) {
  if (pad && source === "gamepad") {
    return "Drive! Gas with the right trigger, steer with the left stick, brake with the left " +
      "trigger. Press B to stop and save the drive (A saves it and starts again).";
  }
  if (pad) {
    return "Drive! Gas with the right trigger (or ↑), steer with the left stick (or ← →). " +
      "Press B (or Enter) to stop and save the drive.";
  }
  return "Drive! Gas with ↑ or W, steer with ← → or A D, brake with ↓ or Space. " +
    "Press Enter to stop and save the drive (R saves it and starts again).";
}

// The gamepad indicator's sentence.
export function padStatus(pad) {
  if (!pad) return "No gamepad: connect one and press any of its buttons, or drive with the keyboard.";
  const layout = pad.standard ? "standard layout" : `its own layout, triggers read as ${pad.triggers}`;
  return `Gamepad connected: ${pad.id.slice(0, 60)} (${layout}).`;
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
