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
const trackCacheKey = (seed) => `interpret.track.${seed}`;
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
// The tile nearest to the world point, and the point's signed offset from that tile's centre
// line in track units (positive = left of centre, as StartConfig.lateral_offset).
export function startAt(track, wx, wy) {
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
  const offset = Math.max(-0.4, Math.min(0.4, left / track.world_per_track_unit));
  return { tile: best, lateral_offset: Math.round(offset * 1000) / 1000 };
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

// An approximate path of a demonstration from its recorded speed and heading (the arrays hold
// no positions): dead reckoning from the start pose, one step every 1/25 s. Good enough for a
// thumbnail; it drifts on long skids.
export function pathOfDemonstration(track, start, indicators, steps) {
  const pose = poseOfStart(track, start);
  let { x, y } = pose;
  const xs = [x];
  const ys = [y];
  const stride = indicators.length / steps;
  for (let t = 0; t < steps; t++) {
    const speed = indicators[t * stride] * 100;
    const angle = indicators[t * stride + 1] * Math.PI;
    x += -Math.sin(angle) * speed / 25;
    y += Math.cos(angle) * speed / 25;
    xs.push(x);
    ys.push(y);
  }
  return { x: xs, y: ys };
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
