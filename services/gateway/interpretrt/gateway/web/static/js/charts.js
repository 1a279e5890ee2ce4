import { svgEl } from "./svg.js";

// The training loss so far as a small chart with its scale: the highest and lowest loss on the
// left, the first and last batch below. `points`: [batch, loss] pairs in order; `batches`: the
// run's total (the x axis ends there, so the line grows from the left as training goes).
export function lossChart(svg, points, { batches = null } = {}) {
  const width = Math.max(160, Math.round(svg.clientWidth || 200));
  const height = Math.max(48, Math.round(svg.clientHeight || 60));
  svg.setAttribute("viewBox", `0 0 ${width} ${height}`);
  svg.setAttribute("preserveAspectRatio", "xMidYMid meet");
  svg.replaceChildren();
  const finite = points.filter(([b, v]) => Number.isFinite(b) && Number.isFinite(v));
  if (!finite.length) return;
  const left = 40;
  const right = width - 6;
  const top = 6;
  const bottom = height - 14;
  const lastBatch = Math.max(batches || 0, finite[finite.length - 1][0], 2);
  const values = finite.map(([, v]) => v);
  const max = Math.max(...values);
  const min = Math.min(...values);
  const span = max - min || Math.abs(max) || 1;
  const x = (b) => left + ((right - left) * (b - 1)) / (lastBatch - 1);
  const y = (v) => bottom - ((bottom - top) * (v - min)) / span;
  const label = (value) => (value >= 0.01 && value < 1000 ? value.toPrecision(2) : value.toExponential(1));
  for (const [value, at] of [[max, top], [min, bottom]]) {
    svg.append(svgEl("line", { x1: left, x2: right, y1: at, y2: at, class: "grid" }));
    svg.append(svgEl("text", { x: left - 4, y: at + 3, "text-anchor": "end", class: "tick" }, label(value)));
  }
  svg.append(svgEl("text", { x: left, y: height - 3, "text-anchor": "start", class: "tick" }, "batch 1"));
  svg.append(svgEl("text", { x: right, y: height - 3, "text-anchor": "end", class: "tick" },
    `${lastBatch}`));
  svg.append(svgEl("text", { x: (left + right) / 2, y: height - 3, "text-anchor": "middle", class: "axis" }, "batches"));
  if (finite.length === 1) {
    svg.append(svgEl("circle", { cx: x(finite[0][0]), cy: y(finite[0][1]), r: 2.5, class: "dot" }));
  } else {
    svg.append(svgEl("polyline", { points: finite.map(([b, v]) => `${x(b)},${y(v)}`).join(" "), class: "line" }));
  }
  const [batch, value] = finite[finite.length - 1];
  svg.setAttribute("aria-label", `Training loss so far: ${label(value)} at batch ${batch}` +
    `${batches ? ` of ${batches}` : ""} (from ${label(max)} at most; lower is closer to your demonstrations)`);
}
