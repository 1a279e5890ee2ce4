// The driving view: a chase camera that follows the car, a minimap of the whole track with the
// path so far, and the four readouts. Fed poses by live driving (25 states a second) or by a
// replay. It eases the car between two states, so motion looks smooth at the screen's rate, and
// draws only when something changed: a new state (and the frames easing towards it), the track,
// the start shown before a drive, or the canvas's size. A page left open costs no drawing.

import { chaseTransform, drawCar, drawPath, drawTrack, fitTransform, sizeCanvas } from "./track.js";

// Pixels per world unit of the chase view (CSS pixels): the road (13.3 units) is ~110 px wide.
const ZOOM = 8.5;

export class DriveView {
  // `rate` (optional, sim-rate.js): told of every state, to notice a simulation slower than 25 Hz.
  constructor({ canvas, minimap, readouts, rate = null }) {
    this.rate = rate;
    this.canvas = canvas;
    this.minimap = minimap;
    this.readouts = readouts;
    this.track = null;
    this.previous = null;
    this.current = null;
    this.arrivedAt = 0;
    this.dt = 0.04;
    this.path = { x: [], y: [] };
    this._ghost = null;
    this.frames = 0; // frames drawn (read by the end-to-end tests)
    this.dirty = true;
    this.running = true;
    const resized = new ResizeObserver(() => this.changed());
    for (const c of [canvas, minimap]) if (c) resized.observe(c);
    const loop = () => {
      if (!this.running) return;
      if (this.dirty) this.draw();
      requestAnimationFrame(loop);
    };
    requestAnimationFrame(loop);
  }

  // Something on screen changed: draw at the next animation frame.
  changed() {
    this.dirty = true;
  }

  // The car where a drive would start (drawn until the first state arrives).
  get ghost() {
    return this._ghost;
  }

  set ghost(pose) {
    this._ghost = pose;
    this.changed();
  }

  setTrack(track) {
    if (track) this.track = track;
    this.changed();
  }

  // A new state: `pose` {x, y, angle, speed}, `values` the readouts.
  push(pose, values) {
    this.previous = this.current;
    this.current = pose;
    this.arrivedAt = performance.now();
    this.rate?.tick(this.arrivedAt);
    this.path.x.push(pose.x);
    this.path.y.push(pose.y);
    if (values) this.showReadouts(values);
    this.changed();
  }

  clearPath() {
    this.path = { x: [], y: [] };
    this.previous = null;
    this.changed();
  }

  showReadouts(values) {
    const r = this.readouts;
    if (!r) return;
    const fmt = (v, digits = 1) => (Number.isFinite(v) ? v.toFixed(digits) : "–");
    r.speed.textContent = fmt(values.speed);
    r.average.textContent = fmt(values.average_speed);
    const d = values.distance_to_centre;
    r.centre.textContent = Number.isFinite(d)
      ? `${Math.abs(d).toFixed(2)} ${Math.abs(d) < 0.005 ? "" : d > 0 ? "left" : "right"}`.trim()
      : "–";
    r.centre.closest("[data-readout]").classList.toggle("warn", Number.isFinite(d) && Math.abs(d) > 0.2);
    const a = values.angle;
    r.angle.textContent = Number.isFinite(a)
      ? `${Math.abs(a * 180 / Math.PI).toFixed(0)}° ${Math.abs(a) < 0.01 ? "" : a > 0 ? "left" : "right"}`.trim()
      : "–";
  }

  // Where the car is drawn now; `this.easing` says whether later frames will differ.
  pose() {
    this.easing = false;
    if (!this.current) return null;
    if (!this.previous) return this.current;
    const k = Math.min(1, (performance.now() - this.arrivedAt) / (this.dt * 1000));
    this.easing = k < 1;
    const p = this.previous;
    const c = this.current;
    let da = c.angle - p.angle;
    da = Math.atan2(Math.sin(da), Math.cos(da));
    return { x: p.x + (c.x - p.x) * k, y: p.y + (c.y - p.y) * k, angle: p.angle + da * k };
  }

  draw() {
    this.dirty = false;
    if (!this.track) return;
    const ratio = sizeCanvas(this.canvas);
    const ctx = this.canvas.getContext("2d");
    const pose = this.pose() || this.ghost;
    if (pose) {
      const t = chaseTransform(pose, this.canvas.width, this.canvas.height, ZOOM * ratio);
      drawTrack(ctx, this.track, t);
      drawPath(ctx, t, this.path, { color: "rgba(255, 212, 0, 0.55)", width: 3 * ratio });
      drawCar(ctx, t, pose, { color: this.current ? undefined : "rgba(209, 31, 31, 0.55)" });
    } else {
      drawTrack(ctx, this.track, fitTransform(this.track, this.canvas.width, this.canvas.height));
    }
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    this.frames += 1;
    if (this.easing) this.dirty = true; // the car is still on its way to the latest state
    if (this.minimap) this.drawMinimap(pose);
  }

  drawMinimap(pose) {
    const ratio = sizeCanvas(this.minimap);
    const ctx = this.minimap.getContext("2d");
    const t = fitTransform(this.track, this.minimap.width, this.minimap.height, 4 * ratio);
    drawTrack(ctx, this.track, t, { detail: false });
    drawPath(ctx, t, this.path, { color: "#ffd400", width: 2 * ratio });
    if (pose) drawCar(ctx, t, pose, { minPixels: 10 * ratio });
    ctx.setTransform(1, 0, 0, 1, 0, 0);
  }

  stop() {
    this.running = false;
  }
}

// The readout elements of a page: `<output>`s named by data-readout.
export function readoutElements(root = document) {
  const get = (name) => root.querySelector(`[data-readout="${name}"] output`);
  return { speed: get("speed"), average: get("average"), centre: get("centre"), angle: get("angle") };
}
