// The strategy diagram: a box per quantity the agent observes, works out or does, in plain words
// (diagram-words.js) with a hover text, arrows for "depends on" coloured by the sign the structure
// meant, and the boxes grouped in bands by the instruction that made them. What feeds what comes
// from the structure's code (diagram-graph.js); the signs, and the fallback for code that cannot be
// read, from its `[Connections]` section: each ` * name (...)` entry is a variable, each "depends
// on a, b (positively correlated)" line gives its inputs and the sign meant.
//
// Layout: columns by how many steps a box is from what the car observes; bands top to bottom in
// the library's order (steering parts, speed parts, pedals). Each band gets its own copy of the
// observations it reads, so no arrow runs from one band's input across another band; within a
// column boxes are ordered by the position of what they connect to, and the boxes every agent has
// (the summed steering, the wheel) sit level with what feeds them.

import { contract, dataflow } from "./diagram-graph.js";
import { ORIGIN_TITLE, PART_ORDER, PART_TITLE, WORDS, wordsOf } from "./diagram-words.js";
import { svgEl } from "./svg.js";

const ACTIONS = new Set(["action", "steer", "gas", "brake"]);

function signOf(text, allSign) {
  if (/negatively/i.test(text)) return -1;
  if (/positively/i.test(text)) return 1;
  if (allSign) return allSign[1].toLowerCase() === "negatively" ? -1 : 1;
  return 0;
}

// The variable a phrase names: the longest run of its words that, joined by "_", is a known
// variable ("the target speed" → target_speed, "border of tiles 0-7" → border).
function sourceOf(phrase, known) {
  const words = identifiers(phrase);
  for (let length = words.length; length >= 1; length--) {
    for (let start = 0; start + length <= words.length; start++) {
      const joined = words.slice(start, start + length).join("_");
      if (known.has(joined)) return joined;
    }
  }
  return null;
}

function identifiers(text) {
  return text.match(/[A-Za-z_][A-Za-z0-9_]*/g) || [];
}

// {nodes: [name], edges: [{from, to, sign}]} from the section's text.
export function parseConnections(connections, variablesText = "") {
  const defined = [];
  const lines = {};
  let current = null;
  for (const raw of connections.split("\n")) {
    const head = /^\s*\*\s*([A-Za-z_][A-Za-z0-9_]*)/.exec(raw);
    if (head) {
      current = head[1];
      defined.push(current);
      lines[current] = [];
    } else if (current && raw.trim().startsWith("-")) {
      lines[current].push(raw.trim().slice(1).trim());
    }
  }
  const known = new Set(defined);
  for (const line of variablesText.split("\n")) {
    const head = /^\s*\*\s*([^(]+)\(/.exec(line);
    if (head) head[1].split(",").map((s) => s.trim()).filter(Boolean).forEach((n) => known.add(n));
  }
  const edges = [];
  const add = (from, to, sign) => {
    if (from !== to && !edges.some((e) => e.from === from && e.to === to)) edges.push({ from, to, sign });
  };
  for (const name of defined) {
    const depends = lines[name].find((l) => /^depends on/i.test(l));
    if (depends) {
      const allSign = /\(all (positively|negatively)/i.exec(depends);
      const body = depends.replace(/^depends on\s*/i, "");
      // Split on commas and "and" outside parentheses.
      const parts = [];
      let depth = 0;
      let piece = "";
      for (const ch of body) {
        depth += ch === "(" ? 1 : ch === ")" ? -1 : 0;
        if (ch === "," && depth === 0) {
          parts.push(piece);
          piece = "";
        } else piece += ch;
      }
      parts.push(piece);
      for (const chunk of parts) {
        // "a and b (positively correlated)": the sign after the last part holds for all of them.
        const pieces = chunk.split(/\s+and\s+(?![^(]*\))/);
        const chunkSign = signOf(chunk, allSign);
        for (const part of pieces) {
          const sign = signOf(part, null) || chunkSign;
          const source = sourceOf(part.replace(/\([^)]*\)/g, " "), known);
          if (source) add(source, name, sign);
        }
      }
    } else {
      // Lines such as "torch.where(off_road > 0, ...)": any variable named is an input.
      for (const word of identifiers(lines[name].join(" "))) if (known.has(word) && word !== name) add(word, name, 0);
    }
  }
  const nodes = [...new Set([...edges.map((e) => e.from), ...defined])];
  return { nodes, edges, defined: new Set(defined), known };
}



// The graph to draw: from the code when it can be read, else from [Connections].
export function structureGraph(policy) {
  const parsed = parseConnections(policy.connections || "", policy.variables || "");
  const signs = new Map(parsed.edges.map((e) => [`${e.from}>${e.to}`, e.sign]));
  const flow = dataflow(policy.code || "");
  if (flow) {
    const known = new Set([...parsed.known, ...Object.keys(WORDS).filter((n) => WORDS[n][0])]);
    const graph = contract(flow, known, signs);
    if (graph.edges.length) return { ...graph, actions: new Set(flow.actions) };
  }
  return { nodes: parsed.nodes, edges: parsed.edges, actions: ACTIONS };
}

// Bands: [{key, title, parts}] from the strategy's points, parts asked by the same instructions
// together, in PART_ORDER; plus "car" (no band: what every agent has) and "other".
export function bandsOf(points) {
  const bands = [];
  const byPart = new Map();
  const sorted = [...points].filter((p) => p.part)
    .sort((a, b) => PART_ORDER.indexOf(a.part) - PART_ORDER.indexOf(b.part));
  for (const point of sorted) {
    const title = point.instructions.length
      ? `From ${point.instructions.map((t) => `“${t}”`).join(", ")}`
      : `${PART_TITLE[point.part] || point.part.replace(/_/g, " ")} (${ORIGIN_TITLE[point.origin] || ORIGIN_TITLE.default})`;
    let band = bands.find((b) => b.title === title);
    if (!band) bands.push((band = { key: `band-${bands.length}`, title, parts: [] }));
    band.parts.push(point.part);
    byPart.set(point.part, band);
  }
  // the two speed plans compute the same quantities under one name
  if (!byPart.has("corner_speed") && byPart.has("target_speed")) byPart.set("corner_speed", byPart.get("target_speed"));
  if (!byPart.has("target_speed") && byPart.has("corner_speed")) byPart.set("target_speed", byPart.get("corner_speed"));
  return { bands, byPart };
}

const BOX_W = 118;
const BOX_H = 38;
const GAP_X = 26;
const GAP_Y = 10;
const BAND_HEAD = 22;
const BAND_GAP = 12;
const PAD = 8;

// Two lines of at most 17 characters, cut at spaces (12 px text in a 118 px box).
function lines(label) {
  const words = label.split(" ");
  const out = [""];
  for (const word of words) {
    const last = out[out.length - 1];
    if (!last || (last + " " + word).length <= 17 || out.length === 2) out[out.length - 1] = last ? `${last} ${word}` : word;
    else out.push(word);
  }
  return out.map((l) => (l.length > 19 ? `${l.slice(0, 18)}…` : l));
}

// Where every box goes: {boxes: [{id, name, kind, band, x, y}], bands: [{title, y, height}],
// width, height, edges: [{from, to, sign}] between box ids}.
export function layout(graph, points, bandOrder = null) {
  const { bands, byPart } = bandsOf(points);
  const bandOf = (name) => {
    const part = wordsOf(name).part;
    if (part === "input") return "input";
    if (byPart.has(part)) return byPart.get(part).key;
    return part === "car" || graph.actions.has(name) ? "car" : "other";
  };
  const home = new Map(graph.nodes.map((n) => [n, bandOf(n)]));
  const hasInputs = new Set(graph.edges.map((e) => e.to));
  // an observation gets one box in each band that reads it; a box without inputs is an observation
  const idOf = (from, to) => {
    const band = home.get(from);
    const input = band === "input" || (!hasInputs.has(from) && !graph.actions.has(from));
    return input ? `${from}@${home.get(to) === "car" ? "car" : home.get(to)}` : from;
  };
  const boxes = new Map();
  const edges = [];
  for (const name of graph.nodes) {
    if (home.get(name) !== "input" && hasInputs.has(name)) {
      boxes.set(name, { id: name, name, kind: graph.actions.has(name) ? "action" : "latent", band: home.get(name) });
    }
  }
  for (const e of graph.edges) {
    const from = idOf(e.from, e.to);
    if (!boxes.has(from)) boxes.set(from, { id: from, name: e.from, kind: "input", band: home.get(e.to) === "car" ? "car" : home.get(e.to) });
    if (!boxes.has(e.to)) boxes.set(e.to, { id: e.to, name: e.to, kind: "latent", band: home.get(e.to) });
    if (!edges.some((d) => d.from === from && d.to === e.to)) edges.push({ from, to: e.to, sign: e.sign });
  }
  const into = new Map();
  const outOf = new Map();
  for (const e of edges) {
    (into.get(e.to) || into.set(e.to, []).get(e.to)).push(e.from);
    (outOf.get(e.from) || outOf.set(e.from, []).get(e.from)).push(e.to);
  }
  const preds = (id) => into.get(id) || [];
  const succs = (id) => outOf.get(id) || [];
  const depth = new Map();
  const depthOf = (id, seen = new Set()) => {
    if (depth.has(id)) return depth.get(id);
    if (seen.has(id)) return 0;
    seen.add(id);
    const from = preds(id);
    const d = from.length ? 1 + Math.max(...from.map((f) => depthOf(f, seen))) : 0;
    depth.set(id, d);
    return d;
  };
  for (const id of boxes.keys()) depthOf(id);
  const columns = Math.max(0, ...depth.values()) + 1;
  const x = (id) => PAD + depth.get(id) * (BOX_W + GAP_X);
  const y = new Map();
  // bands in order; "other" last; "car" boxes float level with their inputs
  const order = [...(bandOrder || bands.map((b) => b.key)), "other"]
    .filter((key) => [...boxes.values()].some((b) => b.band === key));
  const placed = [];
  let top = PAD;
  const rowY = (band, row) => band.y + BAND_HEAD + row * (BOX_H + GAP_Y);
  for (const key of order) {
    const members = [...boxes.values()].filter((b) => b.band === key);
    const band = { key, title: key === "other" ? "Other parts" : bands.find((b) => b.key === key).title, y: top };
    const perColumn = Array.from({ length: columns }, (_, c) => members.filter((b) => depth.get(b.id) === c));
    // order: by the mean row of what feeds a box, right, then of what it feeds, left; twice
    const rank = new Map(members.map((b, i) => [b.id, i]));
    const mean = (ids) => {
      const known = ids.filter((i) => rank.has(i)).map((i) => rank.get(i));
      return known.length ? known.reduce((a, b) => a + b, 0) / known.length : null;
    };
    for (let pass = 0; pass < 2; pass++) {
      for (const sweep of [[...perColumn.keys()], [...perColumn.keys()].reverse()]) {
        for (const c of sweep) {
          const column = perColumn[c];
          const key2 = (b) => mean(sweep[0] === 0 ? preds(b.id) : succs(b.id)) ?? rank.get(b.id);
          column.sort((a, b) => key2(a) - key2(b));
          column.forEach((b, i) => rank.set(b.id, i));
        }
      }
    }
    const rows = Math.max(1, ...perColumn.map((c) => c.length));
    perColumn.forEach((column) => column.forEach((b, i) => y.set(b.id, rowY(band, i))));
    band.height = BAND_HEAD + rows * (BOX_H + GAP_Y);
    placed.push(band);
    top += band.height + BAND_GAP;
  }
  // the boxes every agent has, level with the mean of what feeds them, then pushed apart
  const car = [...boxes.values()].filter((b) => b.band === "car").sort((a, b) => depth.get(a.id) - depth.get(b.id));
  for (const b of car) {
    const from = preds(b.id).filter((p) => y.has(p)).map((p) => y.get(p));
    y.set(b.id, from.length ? from.reduce((s, v) => s + v, 0) / from.length : PAD);
  }
  for (let c = 0; c < columns; c++) {
    const column = car.filter((b) => depth.get(b.id) === c).sort((a, b) => y.get(a.id) - y.get(b.id));
    const taken = [...boxes.values()].filter((b) => b.band !== "car" && depth.get(b.id) === c).map((b) => y.get(b.id));
    for (const b of column) {
      let at = Math.max(PAD, y.get(b.id));
      while (taken.some((t) => Math.abs(t - at) < BOX_H + GAP_Y)) at += 4;
      y.set(b.id, at);
      taken.push(at);
    }
  }
  const all = [...boxes.values()].map((b) => ({ ...b, x: x(b.id), y: y.get(b.id) }));
  const height = Math.max(top, ...all.map((b) => b.y + BOX_H + PAD));
  return { boxes: all, bands: placed, edges, width: PAD * 2 + columns * (BOX_W + GAP_X) - GAP_X, height,
    order: order.filter((key) => key !== "other") };
}

// The layout with the fewest crossing arrows: the library's band order, then each band tried at
// every other place while that removes crossings (a handful of bands: at most a few hundred tries).
export function bestLayout(graph, points) {
  let best = layout(graph, points);
  best.crossings = crossings(best);
  for (let improved = true, rounds = 0; improved && best.crossings > 0 && rounds < 4; rounds++) {
    improved = false;
    for (const key of [...best.order]) {
      for (let at = 0; at < best.order.length; at++) {
        const order = best.order.filter((k) => k !== key);
        order.splice(at, 0, key);
        const tried = layout(graph, points, order);
        tried.crossings = crossings(tried);
        if (tried.crossings < best.crossings) {
          best = tried;
          improved = true;
        }
      }
    }
  }
  return untangle(best);
}

// Swap neighbouring boxes of a band's column while that removes crossings.
function untangle(placed) {
  const columns = new Map();
  for (const box of placed.boxes) {
    if (box.band === "car") continue;
    const key = `${box.band}|${box.x}`;
    (columns.get(key) || columns.set(key, []).get(key)).push(box);
  }
  for (let improved = true, rounds = 0; improved && placed.crossings > 0 && rounds < 6; rounds++) {
    improved = false;
    for (const column of columns.values()) {
      column.sort((a, b) => a.y - b.y);
      for (let i = 0; i + 1 < column.length; i++) {
        const [a, b] = [column[i], column[i + 1]];
        [a.y, b.y] = [b.y, a.y];
        const count = crossings(placed);
        if (count < placed.crossings) {
          placed.crossings = count;
          column.sort((p, q) => p.y - q.y);
          improved = true;
        } else [a.y, b.y] = [b.y, a.y];
      }
    }
  }
  return placed;
}

// Pairs of arrows that cross (each arrow as the straight line between its ends).
export function crossings(placed) {
  const at = new Map(placed.boxes.map((b) => [b.id, b]));
  const segments = placed.edges.map((e) => {
    const a = at.get(e.from);
    const b = at.get(e.to);
    return { e, x1: a.x + BOX_W, y1: a.y + BOX_H / 2, x2: b.x, y2: b.y + BOX_H / 2 };
  });
  const side = (ax, ay, bx, by, cx, cy) => Math.sign((bx - ax) * (cy - ay) - (by - ay) * (cx - ax));
  let count = 0;
  for (let i = 0; i < segments.length; i++) {
    for (let j = i + 1; j < segments.length; j++) {
      const p = segments[i];
      const q = segments[j];
      if (p.e.from === q.e.from || p.e.to === q.e.to) continue;
      const d1 = side(p.x1, p.y1, p.x2, p.y2, q.x1, q.y1);
      const d2 = side(p.x1, p.y1, p.x2, p.y2, q.x2, q.y2);
      const d3 = side(q.x1, q.y1, q.x2, q.y2, p.x1, p.y1);
      const d4 = side(q.x1, q.y1, q.x2, q.y2, p.x2, p.y2);
      if (d1 * d2 < 0 && d3 * d4 < 0) count += 1;
    }
  }
  return count;
}

const KIND_WORDS = { input: "something the car observes", latent: "something it works out", action: "what it does" };

// Draw `policy`'s structure into `svg`, grouped by the strategy's `points`; returns the graph
// and the layout (with `crossings`), or null when the structure names no connections.
export function drawDiagram(svg, policy, points = []) {
  svg.replaceChildren();
  const graph = structureGraph(policy);
  if (!graph.edges.length) return null;
  const placed = bestLayout(graph, points);
  svg.setAttribute("viewBox", `0 0 ${placed.width} ${placed.height}`);
  svg.setAttribute("width", String(placed.width));
  svg.dataset.crossings = String(placed.crossings);
  for (const band of placed.bands) {
    const g = svgEl("g", { class: "band", "data-band": band.title });
    g.append(svgEl("rect", { x: 2, y: band.y, width: placed.width - 4, height: band.height, rx: 6 }));
    g.append(svgEl("text", { x: PAD + 2, y: band.y + 15, class: "band-title" }, band.title));
    svg.append(g);
  }
  const defs = svgEl("defs", {});
  for (const [id, cls] of [["arrow-pos", "pos"], ["arrow-neg", "neg"], ["arrow-any", "any"]]) {
    const marker = svgEl("marker", { id, viewBox: "0 0 10 10", refX: 9, refY: 5, markerWidth: 6, markerHeight: 6, orient: "auto-start-reverse" });
    marker.append(svgEl("path", { d: "M0,0 L10,5 L0,10 z", class: `head ${cls}` }));
    defs.append(marker);
  }
  svg.append(defs);
  const at = new Map(placed.boxes.map((b) => [b.id, b]));
  for (const edge of placed.edges) {
    const a = at.get(edge.from);
    const b = at.get(edge.to);
    const x1 = a.x + BOX_W;
    const y1 = a.y + BOX_H / 2;
    const x2 = b.x;
    const y2 = b.y + BOX_H / 2;
    const bend = Math.min(GAP_X, (x2 - x1) / 2);
    const cls = edge.sign > 0 ? "pos" : edge.sign < 0 ? "neg" : "any";
    const path = svgEl("path", { d: `M${x1},${y1} C${x1 + bend},${y1} ${x2 - bend},${y2} ${x2},${y2}`,
      class: `edge ${cls}`, "marker-end": `url(#arrow-${cls})` });
    path.append(svgEl("title", {}, `“${wordsOf(b.name).label}” depends on “${wordsOf(a.name).label}”` +
      (edge.sign > 0 ? ": more gives more" : edge.sign < 0 ? ": more gives less" : "")));
    svg.append(path);
  }
  for (const box of placed.boxes) {
    const words = wordsOf(box.name);
    const g = svgEl("g", { class: `node ${box.kind}`, transform: `translate(${box.x},${box.y})`, "data-name": box.name });
    g.append(svgEl("rect", { width: BOX_W, height: BOX_H, rx: 5 }));
    const text = lines(words.label);
    text.forEach((line, i) => g.append(svgEl("text", { x: BOX_W / 2, y: BOX_H / 2 + 4 + (i - (text.length - 1) / 2) * 14, "text-anchor": "middle" }, line)));
    g.append(svgEl("title", {}, `${words.label[0].toUpperCase()}${words.label.slice(1)} (${KIND_WORDS[box.kind]}): ${words.hover}. In the code: ${box.name}`));
    svg.append(g);
  }
  return { graph, placed };
}

// In words, for a screen reader: each band and what its boxes depend on.
export function describeDiagram(result) {
  if (!result) return "This structure lists no connections.";
  const { placed } = result;
  const at = new Map(placed.boxes.map((b) => [b.id, b]));
  const said = (id) => wordsOf(at.get(id).name).label;
  const into = new Map();
  for (const e of placed.edges) (into.get(e.to) || into.set(e.to, []).get(e.to)).push(said(e.from));
  return [...into.entries()].map(([to, from]) => `${said(to)} depends on ${from.join(", ")}`).join("; ") + ".";
}
