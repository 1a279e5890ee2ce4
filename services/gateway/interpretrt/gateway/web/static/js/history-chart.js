// The performance-history chart: the average speed of each trial's test drive after training
// (filled dots on a line) and of every drive watched on "Watch the agent" (hollow dots at the
// trial they tested), trial numbers under the axis, a speed scale that fits the values, and the
// current and the handed-in agent marked with a word, not a colour alone.

import { svgEl } from "./svg.js";

// A round top for the scale, a little above the highest score, and the finest round step that
// needs at most 6 lines: scores up to 46 get 0, 10, ... 50; up to 92, 0, 20, ... 100; never
// less than 0-10.
export function niceScale(max) {
  const top = Math.max(10, max * 1.08);
  const power = 10 ** Math.floor(Math.log10(top / 6));
  const step = [1, 2, 5, 10, 20].map((f) => f * power).find((s) => Math.ceil(top / s) <= 6);
  return { top: Math.ceil(top / step) * step, step };
}

// Which trial numbers get a label: all of them up to 12, then every 2nd, 5th, ... and the last.
function labelEvery(count) {
  return [1, 2, 5, 10, 20, 50, 100].find((n) => count / n <= 12) || Math.ceil(count / 12);
}

// `trials`: [{trial, eas, policyId}], in order; `watched`: [{trial, eas, test}];
// `current`/`submitted`: the trial numbers to mark (or null).
export function historyChart(svg, { trials, watched = [], current = null, submitted = null }) {
  const [, , width, height] = svg.getAttribute("viewBox").split(" ").map(Number);
  const left = 34;
  const right = width - 10;
  const top = 16;
  const bottom = height - 28;
  svg.replaceChildren();
  const values = [...trials, ...watched].map((t) => t.eas).filter(Number.isFinite);
  const scale = niceScale(values.length ? Math.max(...values) : 0);
  const count = trials.length;
  const x = (trial) => (count < 2 ? (left + right) / 2 : left + ((right - left) * (trial - 1)) / (count - 1));
  const y = (v) => bottom - ((bottom - top) * v) / scale.top;
  for (let tick = 0; tick <= scale.top + 1e-9; tick += scale.step) {
    svg.append(svgEl("line", { x1: left, x2: right, y1: y(tick), y2: y(tick), class: "grid" }));
    svg.append(svgEl("text", { x: left - 4, y: y(tick) + 3, "text-anchor": "end", class: "tick" }, String(Math.round(tick))));
  }
  svg.append(svgEl("text", { x: 9, y: (top + bottom) / 2, "text-anchor": "middle", class: "axis",
    transform: `rotate(-90 9 ${(top + bottom) / 2})` }, "average speed"));
  svg.append(svgEl("text", { x: (left + right) / 2, y: height - 3, "text-anchor": "middle", class: "axis" }, "trial"));
  if (!count) {
    svg.append(svgEl("text", { x: (left + right) / 2, y: (top + bottom) / 2, "text-anchor": "middle", class: "tick" }, "no trials yet"));
    return;
  }
  const every = labelEvery(count);
  for (const t of trials) {
    if ((t.trial - 1) % every === 0 || t.trial === count) {
      svg.append(svgEl("text", { x: x(t.trial), y: bottom + 11, "text-anchor": "middle", class: "tick trial-number" }, String(t.trial)));
    }
  }
  const points = trials.filter((t) => Number.isFinite(t.eas)).map((t) => `${x(t.trial)},${y(t.eas)}`);
  svg.append(svgEl("polyline", { points: points.join(" "), class: "line" }));
  // Watched drives of one trial spread a little sideways so that none hides another.
  const perTrial = new Map();
  for (const w of watched) {
    if (!Number.isFinite(w.eas)) continue;
    const n = perTrial.get(w.trial) || 0;
    perTrial.set(w.trial, n + 1);
    const dx = count < 2 ? 8 + 5 * n : Math.min(5, (right - left) / (count - 1) / 4) * (n % 2 ? -1 : 1) * Math.ceil((n + 1) / 2);
    const dot = svgEl("circle", { cx: x(w.trial) + dx, cy: y(w.eas), r: 2.6, class: "dot watched" });
    dot.append(svgEl("title", {}, `Test ${w.test} (trial ${w.trial}, watched): average speed ${w.eas.toFixed(1)}`));
    svg.append(dot);
  }
  for (const t of trials) {
    if (!Number.isFinite(t.eas)) continue;
    const dot = svgEl("circle", { cx: x(t.trial), cy: y(t.eas), r: 3.2, class: "dot" });
    dot.append(svgEl("title", {}, `Trial ${t.trial}: average speed ${t.eas.toFixed(1)}`));
    svg.append(dot);
  }
  const marks = [];
  if (submitted !== null) marks.push([submitted, "handed in", "mark submitted"]);
  if (current !== null && current !== submitted) marks.push([current, "current", "mark current"]);
  for (const [trial, word, cls] of marks) {
    const entry = trials.find((t) => t.trial === trial);
    if (!entry) continue;
    const cy = Number.isFinite(entry.eas) ? y(entry.eas) : bottom;
    svg.append(svgEl("circle", { cx: x(trial), cy, r: 6, class: `ring ${cls}` }));
    const anchor = x(trial) > right - 30 ? "end" : x(trial) < left + 30 ? "start" : "middle";
    svg.append(svgEl("text", { x: x(trial), y: Math.max(top - 4, cy - 9), "text-anchor": anchor, class: cls }, word));
  }
}
