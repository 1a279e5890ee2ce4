// A small SVG line chart (average speed over trials): points, a line, the axes and their range.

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
