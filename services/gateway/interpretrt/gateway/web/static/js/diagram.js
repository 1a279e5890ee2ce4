// The structure's variables and how they connect, drawn from its `[Connections]` section: each
// ` * name (...)` entry is a variable, each "depends on a, b (positively correlated)" line gives
// its inputs and the sign the structure meant. Inputs are placed left, actions right, every other
// variable one column after the furthest variable it depends on.

const NS = "http://www.w3.org/2000/svg";
const ACTIONS = new Set(["action", "steer", "gas", "brake", "raw_steer"]);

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
  return { nodes, edges, defined: new Set(defined) };
}

function layout(graph) {
  const depth = {};
  const inputs = (n) => graph.edges.filter((e) => e.to === n).map((e) => e.from);
  const visit = (n, seen = new Set()) => {
    if (depth[n] !== undefined) return depth[n];
    if (seen.has(n)) return 0;
    seen.add(n);
    const from = inputs(n);
    depth[n] = from.length ? 1 + Math.max(...from.map((f) => visit(f, seen))) : 0;
    return depth[n];
  };
  graph.nodes.forEach((n) => visit(n));
  // Variables nothing depends on and that are not actions are dropped (tiles, indicators).
  const used = graph.nodes.filter((n) => graph.edges.some((e) => e.from === n || e.to === n));
  const columns = [];
  for (const n of used) (columns[depth[n]] ||= []).push(n);
  return { columns: columns.filter(Boolean), used };
}

function svgEl(tag, attributes, text) {
  const node = document.createElementNS(NS, tag);
  for (const [key, value] of Object.entries(attributes)) node.setAttribute(key, String(value));
  if (text !== undefined) node.textContent = text;
  return node;
}

export function drawDiagram(svg, connections, variablesText) {
  const graph = parseConnections(connections, variablesText);
  const { columns } = layout(graph);
  svg.replaceChildren();
  if (!graph.edges.length) return graph;
  const boxW = 118;
  const boxH = 26;
  const gapX = 46;
  const gapY = 12;
  const rows = Math.max(...columns.map((c) => c.length));
  const width = columns.length * (boxW + gapX) - gapX + 20;
  const height = rows * (boxH + gapY) - gapY + 20;
  svg.setAttribute("viewBox", `0 0 ${width} ${height}`);
  const at = {};
  columns.forEach((column, ci) => {
    const offset = (height - (column.length * (boxH + gapY) - gapY)) / 2;
    column.forEach((name, ri) => {
      at[name] = { x: 10 + ci * (boxW + gapX), y: offset + ri * (boxH + gapY) };
    });
  });
  const defs = svgEl("defs", {});
  for (const [id, cls] of [["arrow-pos", "pos"], ["arrow-neg", "neg"], ["arrow-any", "any"]]) {
    const marker = svgEl("marker", { id, viewBox: "0 0 10 10", refX: 9, refY: 5, markerWidth: 6, markerHeight: 6, orient: "auto-start-reverse" });
    marker.append(svgEl("path", { d: "M0,0 L10,5 L0,10 z", class: `head ${cls}` }));
    defs.append(marker);
  }
  svg.append(defs);
  for (const edge of graph.edges) {
    const a = at[edge.from];
    const b = at[edge.to];
    if (!a || !b) continue;
    const x1 = a.x + boxW;
    const y1 = a.y + boxH / 2;
    const x2 = b.x;
    const y2 = b.y + boxH / 2;
    const cls = edge.sign > 0 ? "pos" : edge.sign < 0 ? "neg" : "any";
    const path = svgEl("path", { d: `M${x1},${y1} C${x1 + gapX / 2},${y1} ${x2 - gapX / 2},${y2} ${x2},${y2}`,
      class: `edge ${cls}`, "marker-end": `url(#arrow-${cls})` });
    path.append(svgEl("title", {}, `${edge.to} depends on ${edge.from}` +
      (edge.sign > 0 ? " (more → more)" : edge.sign < 0 ? " (more → less)" : "")));
    svg.append(path);
  }
  for (const [name, p] of Object.entries(at)) {
    const kind = ACTIONS.has(name) ? "action" : graph.defined.has(name) ? "latent" : "input";
    const g = svgEl("g", { class: `node ${kind}`, transform: `translate(${p.x},${p.y})` });
    g.append(svgEl("rect", { width: boxW, height: boxH, rx: 5 }));
    g.append(svgEl("text", { x: boxW / 2, y: boxH / 2 + 4, "text-anchor": "middle" },
      name.length > 17 ? `${name.slice(0, 16)}…` : name));
    g.append(svgEl("title", {}, `${name}: ${kind === "input" ? "something the agent observes" : kind === "action" ? "what the agent does" : "an idea the agent computes"}`));
    svg.append(g);
  }
  return graph;
}
