// The start-configuration picker: click a point on the track map (or type the numbers) to choose
// where the car starts, then set its heading and speed. Produces a StartConfig dict.

import { drawCar, drawTrack, fitTransform, poseOfStart, sizeCanvas, startAt, toWorld } from "./track.js";

export class StartPicker {
  constructor(root, track, onChange = () => {}) {
    this.root = root;
    this.track = track;
    this.onChange = onChange;
    this.map = root.querySelector("canvas");
    this.tile = root.querySelector("[name=tile]");
    this.offset = root.querySelector("[name=offset]");
    this.heading = root.querySelector("[name=heading]");
    this.speed = root.querySelector("[name=speed]");
    this.tile.max = String(track.n_tiles - 1);
    for (const input of [this.tile, this.offset, this.heading, this.speed]) {
      input.addEventListener("input", () => this.changed());
    }
    root.querySelector("[data-action=nominal]").addEventListener("click", () => this.set({
      tile: 0, lateral_offset: 0, heading_offset: 0, speed: 40 }));
    this.map.addEventListener("click", (event) => this.clicked(event));
    new ResizeObserver(() => this.draw()).observe(this.map);
    this.changed();
  }

  clicked(event) {
    const rect = this.map.getBoundingClientRect();
    const ratio = this.map.width / rect.width;
    const t = fitTransform(this.track, this.map.width, this.map.height);
    const world = toWorld(t, (event.clientX - rect.left) * ratio, (event.clientY - rect.top) * ratio);
    const at = startAt(this.track, world.x, world.y);
    this.tile.value = String(at.tile);
    this.offset.value = at.lateral_offset.toFixed(2);
    this.changed();
  }

  set(start) {
    this.tile.value = String(start.tile ?? 0);
    this.offset.value = String(start.lateral_offset ?? 0);
    this.heading.value = String(Math.round(((start.heading_offset ?? 0) * 180) / Math.PI));
    this.speed.value = String(start.speed ?? 40);
    this.changed();
  }

  value() {
    const num = (input, lo, hi, fallback) => {
      const v = Number(input.value);
      return Number.isFinite(v) ? Math.max(lo, Math.min(hi, v)) : fallback;
    };
    return {
      tile: Math.round(num(this.tile, 0, this.track.n_tiles - 1, 0)),
      lateral_offset: num(this.offset, -0.4, 0.4, 0),
      heading_offset: (num(this.heading, -180, 180, 0) * Math.PI) / 180,
      speed: num(this.speed, 0, 100, 40),
    };
  }

  changed() {
    const v = this.value();
    this.root.querySelector("[data-show=heading]").textContent = `${Math.round((v.heading_offset * 180) / Math.PI)}°`;
    this.root.querySelector("[data-show=speed]").textContent = String(Math.round(v.speed));
    this.root.querySelector("[data-show=where]").textContent =
      `tile ${v.tile} of ${this.track.n_tiles} (${Math.round((100 * v.tile) / this.track.n_tiles)}% of the lap), ` +
      `${Math.abs(v.lateral_offset).toFixed(2)} ${v.lateral_offset > 0 ? "left of" : v.lateral_offset < 0 ? "right of" : "on"} the centre line`;
    this.draw();
    this.onChange(v);
  }

  draw() {
    const ratio = sizeCanvas(this.map);
    const ctx = this.map.getContext("2d");
    const t = fitTransform(this.track, this.map.width, this.map.height);
    drawTrack(ctx, this.track, t, { detail: false });
    drawCar(ctx, t, poseOfStart(this.track, this.value()), { minPixels: 14 * ratio });
    ctx.setTransform(1, 0, 0, 1, 0, 0);
  }
}

// The picker's markup (the same on the driving, watching and practice pages).
export const START_PICKER_HTML = `
  <h2 id="start-title">Where to start</h2>
  <p class="hint">Click a point on the map, or type the numbers. The red car shows the start.</p>
  <canvas class="map" role="img" aria-label="Track map: click a point to start there" title="Click a point on the track to start there"></canvas>
  <p class="where" data-show="where" aria-live="polite"></p>
  <div class="fields">
    <label>Tile <input name="tile" type="number" min="0" step="1" value="0" title="Tile index along the lap (0 = the start line)"></label>
    <label>Offset from centre <input name="offset" type="number" min="-0.4" max="0.4" step="0.02" value="0" title="Track units; positive = left of centre, the road edge is at ±0.2"></label>
    <label>Heading <input name="heading" type="range" min="-180" max="180" step="5" value="0" title="Degrees between the car and the road; positive = turned left"> <span data-show="heading"></span></label>
    <label>Speed <input name="speed" type="range" min="0" max="100" step="5" value="40" title="Speed at the start (the speed readout's scale)"> <span data-show="speed"></span></label>
  </div>
  <button type="button" data-action="nominal" title="Start line, centred, facing the road, speed 40">Use the standard start</button>
`;
