// Small SVG line charts: the average speed over trials (points, a line, the axes and their
// range) and the training loss so far (with its scale).

const NS = "http://www.w3.org/2000/svg";

function svgEl(tag, attributes, text) {
  const node = document.createElementNS(NS, tag);
  for (const [key, value] of Object.entries(attributes)) node.setAttribute(key, String(value));
  if (text !== undefined) node.textContent = text;
  return node;
}

export function lineChart(svg, values, { xLabel = "", yLabel = "" } = {}) {
  const [, , width, height] = svg.getAttribute("viewBox").split(" ").map(Number);
  const left = 30;
  const bottom = height - 18;
  const top = 8;
  const right = width - 8;
  svg.replaceChildren();
  const finite = values.filter(Number.isFinite);
  const max = Math.max(60, ...finite);
  const x = (i) => (values.length < 2 ? (left + right) / 2 : left + ((right - left) * i) / (values.length - 1));
  const y = (v) => bottom - ((bottom - top) * v) / max;
  for (const tick of [0, Math.round(max / 2), Math.round(max)]) {
    svg.append(svgEl("line", { x1: left, x2: right, y1: y(tick), y2: y(tick), class: "grid" }));
    svg.append(svgEl("text", { x: left - 4, y: y(tick) + 3, "text-anchor": "end", class: "tick" }, String(tick)));
  }
  svg.append(svgEl("text", { x: (left + right) / 2, y: height - 3, "text-anchor": "middle", class: "axis" }, xLabel));
  svg.append(svgEl("text", { x: 8, y: (top + bottom) / 2, "text-anchor": "middle", class: "axis",
    transform: `rotate(-90 8 ${(top + bottom) / 2})` }, yLabel));
  if (!finite.length) {
    svg.append(svgEl("text", { x: (left + right) / 2, y: (top + bottom) / 2, "text-anchor": "middle", class: "tick" }, "no trials yet"));
    return;
  }
  const points = values.map((v, i) => (Number.isFinite(v) ? `${x(i)},${y(v)}` : null)).filter(Boolean);
  svg.append(svgEl("polyline", { points: points.join(" "), class: "line" }));
  values.forEach((v, i) => {
    if (!Number.isFinite(v)) return;
    const dot = svgEl("circle", { cx: x(i), cy: y(v), r: 3, class: "dot" });
    dot.append(svgEl("title", {}, `trial ${i + 1}: ${v.toFixed(1)}`));
    svg.append(dot);
  });
}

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
