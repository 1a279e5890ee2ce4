// The start-configuration picker: click a point on the track map (or type the numbers) to choose
// where the car starts, then set its heading and speed. Produces a StartConfig dict.
//
// It opens on the track's suggested start (a tile with a straight ahead, chosen by the
// simulator), not on tile 0, which on most tracks has a sharp corner within 3 s. A click snaps to
// the road (track.js `startAt`). Left and right are the driver's, facing the way the road goes:
// the map marks them beside the car, with an arrow for the direction of travel.

import {
  ROAD_HALF_WIDTH, defaultStart, drawCar, drawTrack, fitTransform, poseOfStart, sizeCanvas, startAt,
  toCanvas, toWorld,
} from "./track.js";

const NOMINAL = { tile: 0, lateral_offset: 0, heading_offset: 0, speed: 40 };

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
    this.suggested = defaultStart(track);
    for (const input of [this.tile, this.offset, this.heading, this.speed]) {
      input.addEventListener("input", () => this.changed());
    }
    root.querySelector("[data-action=suggested]").addEventListener("click", () => this.set(this.suggested));
    root.querySelector("[data-action=nominal]").addEventListener("click", () => this.set(NOMINAL));
    this.map.addEventListener("click", (event) => this.clicked(event));
    new ResizeObserver(() => this.draw()).observe(this.map);
    this.set(this.suggested);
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
    this.offset.value = (start.lateral_offset ?? 0).toFixed(2);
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
    this.root.querySelector("[data-show=where]").textContent = describeStart(this.track, v, this.suggested);
    this.draw();
    this.onChange(v);
  }

  draw() {
    const ratio = sizeCanvas(this.map);
    const ctx = this.map.getContext("2d");
    const t = fitTransform(this.track, this.map.width, this.map.height);
    drawTrack(ctx, this.track, t, { detail: false });
    const pose = poseOfStart(this.track, this.value());
    drawCar(ctx, t, pose, { minPixels: 14 * ratio });
    drawSides(ctx, t, this.track, this.value(), ratio);
    ctx.setTransform(1, 0, 0, 1, 0, 0);
  }
}

// The start in words: where on the lap, and which side of the centre line as the driver sees it.
export function describeStart(track, v, suggested = null) {
  const tile = v.tile ?? Math.floor((v.fraction ?? 0) * track.n_tiles);
  const lap = `tile ${tile} of ${track.n_tiles} (${Math.round((100 * tile) / track.n_tiles)}% of the lap)`;
  const size = Math.abs(v.lateral_offset ?? 0);
  const side = v.lateral_offset > 0 ? "left" : "right";
  let where = size < 0.005 ? "on the centre line"
    : `${size.toFixed(2)} to the ${side} of the centre line (the driver's ${side}, facing along the road)`;
  if (size > ROAD_HALF_WIDTH) where += ", on the grass";
  const isSuggested = suggested && tile === suggested.tile && size < 0.005;
  return `Start: ${lap}, ${where}.${isSuggested ? " This is the suggested start, with a straight ahead." : ""}`;
}

// An arrow for the direction of travel and "L" / "R" beside the start, in screen pixels so they
// stay readable on a small map.
function drawSides(ctx, t, track, start, ratio) {
  const n = track.n_tiles;
  const tile = ((start.tile % n) + n) % n;
  const h = track.headings[tile];
  const [cx, cy] = track.centre_line[tile];
  const reach = track.road_width * 1.6;
  const at = (forward, left) => toCanvas(t, cx + Math.cos(h) * forward - Math.sin(h) * left,
    cy + Math.sin(h) * forward + Math.cos(h) * left);
  const base = at(0, 0);
  let tip = at(track.tile_spacing * 6, 0);
  // At least ~26 px long, whatever the map's scale.
  const len = Math.hypot(tip.x - base.x, tip.y - base.y) || 1;
  const minLen = 26 * ratio;
  if (len < minLen) tip = { x: base.x + ((tip.x - base.x) * minLen) / len, y: base.y + ((tip.y - base.y) * minLen) / len };
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.lineWidth = 2.5 * ratio;
  ctx.strokeStyle = "#ffffff";
  ctx.fillStyle = "#ffffff";
  ctx.beginPath();
  ctx.moveTo(base.x, base.y);
  ctx.lineTo(tip.x, tip.y);
  ctx.stroke();
  const ang = Math.atan2(tip.y - base.y, tip.x - base.x);
  const head = 7 * ratio;
  ctx.beginPath();
  ctx.moveTo(tip.x, tip.y);
  ctx.lineTo(tip.x - head * Math.cos(ang - 0.5), tip.y - head * Math.sin(ang - 0.5));
  ctx.lineTo(tip.x - head * Math.cos(ang + 0.5), tip.y - head * Math.sin(ang + 0.5));
  ctx.closePath();
  ctx.fill();
  // The labels sit at least 14 px from the car, on its left and right.
  const side = (sign) => {
    const p = at(0, sign * reach);
    const d = Math.hypot(p.x - base.x, p.y - base.y) || 1;
    const min = 14 * ratio;
    return d >= min ? p : { x: base.x + ((p.x - base.x) * min) / d, y: base.y + ((p.y - base.y) * min) / d };
  };
  ctx.font = `bold ${Math.round(12 * ratio)}px system-ui, sans-serif`;
  ctx.textAlign = "center";
  ctx.textBaseline = "middle";
  ctx.lineWidth = 3 * ratio;
  ctx.strokeStyle = "#111111";
  for (const [label, sign] of [["L", 1], ["R", -1]]) {
    const p = side(sign);
    ctx.strokeText(label, p.x, p.y);
    ctx.fillText(label, p.x, p.y);
  }
}

// The picker's markup (the same on the driving, watching and practice pages).
export const START_PICKER_HTML = `
  <h2 id="start-title">Where to start</h2>
  <p class="hint">Click a point on the road on the map, or type the numbers. The red car shows the start,
    the arrow the way it drives; L and R mark the driver's left and right.</p>
  <canvas class="map" role="img" aria-label="Track map: click a point on the road to start there" title="Click a point on the road to start there"></canvas>
  <p class="where" data-show="where" aria-live="polite"></p>
  <div class="fields">
    <label>Tile <input name="tile" type="number" min="0" step="1" value="0" title="Tile index along the lap (0 = the start line)"></label>
    <label>Offset from centre <input name="offset" type="number" min="-0.4" max="0.4" step="0.02" value="0" title="Track units: positive = to the driver's left of the centre line, negative = to the right; the road edge is at ±0.20, beyond is grass"></label>
    <label>Heading <input name="heading" type="range" min="-180" max="180" step="5" value="0" title="Degrees between the car and the road; positive = turned to the driver's left"> <span data-show="heading"></span></label>
    <label>Speed <input name="speed" type="range" min="0" max="100" step="5" value="40" title="Speed at the start (the speed readout's scale)"> <span data-show="speed"></span></label>
  </div>
  <p class="picker-buttons">
    <button type="button" data-action="suggested" title="A start with a straight road ahead, centred, facing the road, speed 40">Use the suggested start</button>
    <button type="button" data-action="nominal" title="Start line (tile 0), centred, facing the road, speed 40: the start the agent is tested from">Use the standard start</button>
  </p>
`;
