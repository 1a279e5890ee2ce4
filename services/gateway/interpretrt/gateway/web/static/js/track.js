// The track and the car on a canvas, drawn from the simulator's geometry (world units) and the
// car's pose: a whole-track map (thumbnails, the start picker, the minimap) and a chase view
// that follows the car. Also where the track comes from, and start configurations on it.

import { driveSocketUrl } from "./api.js";

const GRASS = "#5f9e48";
const GRASS_DARK = "#578f42";
const ROAD = ["#6b6b6b", "#707070", "#676767"];
const KERB = ["#d8261c", "#f4f4f4"];
const CAR = "#d11f1f";
// CarRacing's hull is about 2.4 × 4.6 world units.
const CAR_W = 2.4;
const CAR_L = 4.6;

// --- the geometry -------------------------------------------------------------------------
// v2: the geometry gained `default_start` (the suggested start), so older copies are not used.
const trackCacheKey = (seed) => `interpret.track.v2.${seed}`;
const STUDY_TRACK_KEY = "interpret.track.study-seed";

// The track with seed `seed` (null: the study's own track). The gateway hands geometry out only
// on the drive socket's `ready`, so this opens a session, reads the track and stops it at once
// (nothing is recorded, so nothing is stored). Cached per seed in localStorage.
// The study's seed is remembered for this tab only (a redeployed gateway may use another track);
// a seed's geometry never changes, so that is kept across sessions.
export async function loadTrack(seed = null) {
  const known = seed === null ? sessionStorage.getItem(STUDY_TRACK_KEY) : String(seed);
  if (known !== null) {
    const cached = localStorage.getItem(trackCacheKey(known));
    if (cached) return JSON.parse(cached);
  }
  const ready = await openOnce(seed);
  const track = ready.track;
  try {
    localStorage.setItem(trackCacheKey(ready.track_seed), JSON.stringify(track));
    if (seed === null) sessionStorage.setItem(STUDY_TRACK_KEY, String(ready.track_seed));
  } catch {
    /* storage full: the next page asks again */
  }
  return track;
}

function openOnce(seed) {
  return new Promise((resolve, reject) => {
    const socket = new WebSocket(driveSocketUrl());
    const timer = setTimeout(() => {
      socket.close();
      reject(new Error("the simulator did not send the track within 20 s"));
    }, 20000);
    socket.onopen = () => {
      const open = { type: "open" };
      if (seed !== null) open.track_seed = seed;
      socket.send(JSON.stringify(open));
    };
    socket.onmessage = (event) => {
      const message = JSON.parse(event.data);
      if (message.type === "ready") {
        clearTimeout(timer);
        socket.send(JSON.stringify({ type: "stop" }));
        resolve(message);
      } else if (message.type === "error") {
        clearTimeout(timer);
        socket.close();
        reject(new Error(message.message));
      }
    };
    socket.onerror = () => {
      clearTimeout(timer);
      reject(new Error("could not open the live-driving connection"));
    };
  });
}

// --- start configurations -----------------------------------------------------------------
// Half the road's width in track units, and how far from the centre line a start may be while
// the whole car (2.4 world units wide) stays on the road.
export const ROAD_HALF_WIDTH = 0.2;
export const ON_ROAD_OFFSET = 0.16;

// The start a map click means: the tile nearest to the world point, and the point's signed
// offset from that tile's centre line in track units (positive = left of centre, as
// StartConfig.lateral_offset). A click on the road keeps its offset (rounded to 0.02 and pulled
// in so the car is wholly on the road); a click beside the road, easy to make on a small map,
// snaps to the centre line. Starting on the grass is for the number field, on purpose.
export function startAt(track, wx, wy) {
  const { tile, offset } = nearestOnTrack(track, wx, wy);
  const snapped = Math.abs(offset) > ROAD_HALF_WIDTH ? 0
    : Math.max(-ON_ROAD_OFFSET, Math.min(ON_ROAD_OFFSET, Math.round(offset / 0.02) * 0.02));
  return { tile, lateral_offset: Math.round(snapped * 100) / 100 || 0 };
}

// The tile nearest to a world point and the point's signed offset from its centre line.
export function nearestOnTrack(track, wx, wy) {
  let best = 0;
  let bestD = Infinity;
  track.centre_line.forEach(([x, y], i) => {
    const d = (x - wx) ** 2 + (y - wy) ** 2;
    if (d < bestD) {
      bestD = d;
      best = i;
    }
  });
  const [cx, cy] = track.centre_line[best];
  const h = track.headings[best];
  const left = (wx - cx) * -Math.sin(h) + (wy - cy) * Math.cos(h);
  return { tile: best, offset: left / track.world_per_track_unit };
}

// The suggested start the simulator sends with the track, or the start line for a track
// without one.
export function defaultStart(track) {
  const start = track.default_start || {};
  return { tile: start.tile ?? 0, lateral_offset: start.lateral_offset ?? 0,
    heading_offset: start.heading_offset ?? 0, speed: start.speed ?? 40 };
}

// The world pose of a start configuration (for drawing the car where it will start).
export function poseOfStart(track, start) {
  const n = track.n_tiles;
  const tile = start.tile ?? Math.floor((start.fraction ?? 0) * n);
  const [cx, cy] = track.centre_line[((tile % n) + n) % n];
  const h = track.headings[((tile % n) + n) % n];
  const off = (start.lateral_offset || 0) * track.world_per_track_unit;
  const heading = h + (start.heading_offset || 0);
  // Box2D angle: 0 faces +y, so a road heading h (math angle) is angle h − π/2.
  return { x: cx - Math.sin(h) * off, y: cy + Math.cos(h) * off, angle: heading - Math.PI / 2 };
}

// Where the car was at each step of a recorded demonstration, and what its readouts showed,
// from the npz arrays (`readNpz`): the replay of one's own drive. The recording holds no
// positions, but each observation gives the nearest tile's centre in the car's frame (tile slots
// 0 and 1) and the car's heading: the car is that far from that tile. Which tile it is follows
// from where the car's velocity (speed, heading and sideways slip) would have taken it since the
// step before: the tile whose candidate position is nearest to that (the others are whole tiles
// off). A step whose offsets are clipped (the car over a track unit, 33 world units, from the
// road) is dead-reckoned only, and drifts: speeds over 100 and slips over 20 read as those.
export function demonstrationTrajectory(track, start, arrays, dt = 0.04) {
  const tiles = arrays.tiles.data;
  const ind = arrays.indicators.data;
  const steps = arrays.indicators.shape[0];
  const tileStride = tiles.length / steps;
  const indStride = ind.length / steps;
  const w = track.world_per_track_unit;
  const out = { x: [], y: [], angle: [], speed: [], steps, dt,
    readouts: { speed: [], distance_to_centre: [], angle: [] } };
  let { x, y } = poseOfStart(track, start);
  let velocity = null;
  for (let t = 0; t < steps; t++) {
    const speed = ind[t * indStride] * 100;
    const angle = ind[t * indStride + 1] * Math.PI;
    // world velocity: forward (Box2D angle 0 faces +y) plus the sideways slip, positive = left
    const slip = ind[t * indStride + 3] * 20;
    const along = Math.sqrt(Math.max(0, speed * speed - slip * slip));
    const now = { x: -Math.sin(angle) * along - Math.cos(angle) * slip,
      y: Math.cos(angle) * along - Math.sin(angle) * slip };
    if (velocity) { // dead reckoning from the step before, at the mean of the two velocities
      x += ((velocity.x + now.x) / 2) * dt;
      y += ((velocity.y + now.y) / 2) * dt;
    }
    velocity = now;
    const h = angle + Math.PI / 2; // the car's heading as a math angle
    const lateral = tiles[t * tileStride];
    const ahead = tiles[t * tileStride + 1];
    if (Math.abs(lateral) < 0.999 && Math.abs(ahead) < 0.999) {
      const dx = w * (lateral * Math.sin(h) + ahead * Math.cos(h));
      const dy = w * (-lateral * Math.cos(h) + ahead * Math.sin(h));
      // Every tile is a candidate: after a stretch off the road the nearest may be far along.
      let best = null;
      for (const [cx, cy] of track.centre_line) {
        const d = (cx - dx - x) ** 2 + (cy - dy - y) ** 2;
        if (!best || d < best.d) best = { d, x: cx - dx, y: cy - dy };
      }
      ({ x, y } = best);
    }
    out.x.push(x);
    out.y.push(y);
    out.angle.push(angle);
    out.speed.push(speed);
    out.readouts.speed.push(speed);
    out.readouts.distance_to_centre.push(tiles[t * tileStride + 2]);
    // theta (slot 4) is the road relative to the car; the readout is the car relative to the road
    out.readouts.angle.push(-tiles[t * tileStride + 4] * Math.PI);
  }
  return out;
}

// --- drawing -------------------------------------------------------------------------------
// A world→canvas transform: scale `s` pixels per world unit, world point (cx, cy) at the canvas
// point (ox, oy), rotated by `rot` (radians) so that a chase view can keep the car pointing up.
export function fitTransform(track, width, height, margin = 8) {
  const b = track.bounds;
  const pad = track.road_width;
  const s = Math.min((width - 2 * margin) / (b.max_x - b.min_x + 2 * pad),
    (height - 2 * margin) / (b.max_y - b.min_y + 2 * pad));
  return { s, cx: (b.min_x + b.max_x) / 2, cy: (b.min_y + b.max_y) / 2, ox: width / 2, oy: height / 2, rot: 0 };
}

export function chaseTransform(pose, width, height, pixelsPerUnit) {
  // Car angle 0 faces +y (up on screen when rot = 0): rotate the world by −angle.
  return { s: pixelsPerUnit, cx: pose.x, cy: pose.y, ox: width / 2, oy: height * 0.62, rot: -pose.angle };
}

function apply(ctx, t) {
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.translate(t.ox, t.oy);
  ctx.scale(t.s, -t.s); // world +y is up
  ctx.rotate(t.rot);
  ctx.translate(-t.cx, -t.cy);
}

// World point (x, y) → canvas pixel under the transform `t` (the inverse of toWorld).
export function toCanvas(t, x, y) {
  const dx = x - t.cx;
  const dy = y - t.cy;
  const c = Math.cos(t.rot);
  const s = Math.sin(t.rot);
  return { x: t.ox + (dx * c - dy * s) * t.s, y: t.oy - (dx * s + dy * c) * t.s };
}

// Canvas pixel (px, py) → world point under the transform `t`.
export function toWorld(t, px, py) {
  const x = (px - t.ox) / t.s;
  const y = -(py - t.oy) / t.s;
  const c = Math.cos(-t.rot);
  const s = Math.sin(-t.rot);
  return { x: x * c - y * s + t.cx, y: x * s + y * c + t.cy };
}

export function drawTrack(ctx, track, t, { detail = true } = {}) {
  const { width, height } = ctx.canvas;
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.fillStyle = GRASS;
  ctx.fillRect(0, 0, width, height);
  apply(ctx, t);
  if (detail && t.s > 2) drawGrassPattern(ctx, track);
  track.tiles.forEach((quad, i) => {
    ctx.beginPath();
    quad.forEach(([x, y], k) => (k ? ctx.lineTo(x, y) : ctx.moveTo(x, y)));
    ctx.closePath();
    ctx.fillStyle = ROAD[i % 3];
    ctx.fill();
    // Fill the hairline gaps between quads at small scales.
    ctx.strokeStyle = ROAD[i % 3];
    ctx.lineWidth = 1 / t.s;
    ctx.stroke();
  });
  drawKerbs(ctx, track, t);
  // The start/finish line across tile 0.
  const [a, b, c, d] = track.tiles[track.start_tile || 0];
  ctx.strokeStyle = "#ffffff";
  ctx.lineWidth = Math.max(0.6, 2 / t.s);
  ctx.beginPath();
  ctx.moveTo((a[0] + d[0]) / 2, (a[1] + d[1]) / 2);
  ctx.lineTo((b[0] + c[0]) / 2, (b[1] + c[1]) / 2);
  ctx.stroke();
}

function drawGrassPattern(ctx, track) {
  const b = track.bounds;
  const step = 20;
  ctx.fillStyle = GRASS_DARK;
  for (let x = Math.floor(b.min_x / step) * step - 60; x < b.max_x + 60; x += step) {
    for (let y = Math.floor(b.min_y / step) * step - 60; y < b.max_y + 60; y += step) {
      if (((x + y) / step) % 2 === 0) ctx.fillRect(x, y, step, step);
    }
  }
}

function drawKerbs(ctx, track, t) {
  const w = track.road_width / 2;
  const kerb = Math.max(1.0, 2 / t.s);
  track.border.forEach((isBorder, i) => {
    if (!isBorder) return;
    const [x, y] = track.centre_line[i];
    const h = track.headings[i];
    const side = track.curvature[i] >= 0 ? 1 : -1; // kerb on the inside of the bend
    const nx = -Math.sin(h) * side;
    const ny = Math.cos(h) * side;
    const len = track.tile_spacing / 2 + 0.2;
    const dx = Math.cos(h) * len;
    const dy = Math.sin(h) * len;
    ctx.beginPath();
    ctx.moveTo(x + nx * w - dx, y + ny * w - dy);
    ctx.lineTo(x + nx * w + dx, y + ny * w + dy);
    ctx.lineTo(x + nx * (w + kerb) + dx, y + ny * (w + kerb) + dy);
    ctx.lineTo(x + nx * (w + kerb) - dx, y + ny * (w + kerb) - dy);
    ctx.closePath();
    ctx.fillStyle = KERB[i % 2];
    ctx.fill();
  });
}

export function drawPath(ctx, t, path, { color = "#ffd400", width = 2, upto = null } = {}) {
  const n = upto === null ? path.x.length : Math.min(upto + 1, path.x.length);
  if (n < 2) return;
  apply(ctx, t);
  ctx.strokeStyle = color;
  ctx.lineWidth = width / t.s;
  ctx.lineJoin = "round";
  ctx.beginPath();
  ctx.moveTo(path.x[0], path.y[0]);
  for (let i = 1; i < n; i++) ctx.lineTo(path.x[i], path.y[i]);
  ctx.stroke();
}

// The car at `pose` ({x, y, angle}); `minPixels` keeps it visible on a small map.
export function drawCar(ctx, t, pose, { minPixels = 0, color = CAR } = {}) {
  apply(ctx, t);
  const grow = Math.max(1, minPixels / (CAR_L * t.s));
  ctx.translate(pose.x, pose.y);
  ctx.rotate(pose.angle);
  ctx.scale(grow, grow);
  ctx.fillStyle = "#111";
  for (const [wx, wy] of [[-1.3, 1.5], [1.3, 1.5], [-1.3, -1.4], [1.3, -1.4]]) {
    ctx.fillRect(wx - 0.3, wy - 0.55, 0.6, 1.1);
  }
  ctx.fillStyle = color;
  ctx.beginPath();
  ctx.moveTo(-0.7, CAR_L / 2);
  ctx.lineTo(0.7, CAR_L / 2);
  ctx.lineTo(CAR_W / 2, 0.6);
  ctx.lineTo(CAR_W / 2, -CAR_L / 2);
  ctx.lineTo(-CAR_W / 2, -CAR_L / 2);
  ctx.lineTo(-CAR_W / 2, 0.6);
  ctx.closePath();
  ctx.fill();
  ctx.strokeStyle = "#fff";
  ctx.lineWidth = Math.max(0.15, 1 / (t.s * grow));
  ctx.stroke();
}

// A whole-track picture with an optional path and car: the thumbnails.
export function drawThumbnail(canvas, track, { path = null, pose = null, color } = {}) {
  const ctx = canvas.getContext("2d");
  const t = fitTransform(track, canvas.width, canvas.height, 4);
  drawTrack(ctx, track, t, { detail: false });
  if (path) drawPath(ctx, t, path, { color: color || "#ffd400", width: 2 });
  if (pose) drawCar(ctx, t, pose, { minPixels: 9 });
  ctx.setTransform(1, 0, 0, 1, 0, 0);
}

// Canvas backing store at the device's pixel ratio, so lines stay sharp.
export function sizeCanvas(canvas) {
  const ratio = window.devicePixelRatio || 1;
  const rect = canvas.getBoundingClientRect();
  const w = Math.max(1, Math.round(rect.width * ratio));
  const h = Math.max(1, Math.round(rect.height * ratio));
  if (canvas.width !== w || canvas.height !== h) {
    canvas.width = w;
    canvas.height = h;
  }
  return ratio;
}
