// The graph the strategy diagram draws: which quantity feeds which, read from the structure's
// `forward` code (exact: every assignment names what it reads), with the sign each input was meant
// to have from `[Connections]`. Plumbing (intermediate sums, clamps, helper values) is contracted:
// its arrows pass through to what it feeds. A structure whose code cannot be read this way falls
// back to the "depends on" lines of `[Connections]` alone (parseConnections in diagram.js).

import { isPlumbing } from "./diagram-words.js";

const ROOTS = ["tiles", "indicators"];
const ASSIGN = /^\s*([A-Za-z_]\w*)\s*([-+*/]?)=(?!=)\s*(.+)$/;
const IDENT = /[A-Za-z_]\w*/g;

// {reads: Map(name -> Set of the data names its value is computed from), in order of assignment,
// actions: the names returned (steer, gas, brake)}. Names computed from parameters only are not
// data and are skipped.
export function dataflow(code) {
  const start = code.indexOf("def forward");
  if (start < 0) return null;
  const data = new Set(ROOTS);
  const reads = new Map();
  let returned = null;
  for (const raw of code.slice(start).split("\n").slice(1)) {
    const line = raw.replace(/#.*$/, "").replace(/\bself\.\w+/g, " ");
    const back = /^\s*return\s+(.+)$/.exec(line);
    if (back) {
      returned = (back[1].match(IDENT) || []).filter((n) => data.has(n));
      break;
    }
    const assign = ASSIGN.exec(line);
    if (!assign) continue;
    const [, name, augmented, expression] = assign;
    const used = (expression.match(IDENT) || []).filter((n) => data.has(n) && n !== name);
    if (!used.length && !augmented && !reads.has(name)) continue;
    const sources = reads.get(name) || new Set();
    if (!augmented && !(expression.match(IDENT) || []).includes(name)) sources.clear();
    used.forEach((n) => sources.add(n));
    reads.set(name, sources);
    data.add(name);
  }
  if (!returned || !returned.length) return null;
  return { reads, actions: returned };
}

// {nodes: [name], edges: [{from, to, sign}]} of the names worth a box: those the structure
// describes (`known`) and the actions, with every other name contracted.
export function contract({ reads, actions }, known, signs) {
  const shown = (n) => actions.includes(n) || (known.has(n) && !isPlumbing(n) && !ROOTS.includes(n));
  const memo = new Map();
  const shownSources = (name, seen = new Set()) => {
    if (memo.has(name)) return memo.get(name);
    const out = new Set();
    for (const source of reads.get(name) || []) {
      if (seen.has(source)) continue;
      seen.add(source);
      if (shown(source)) out.add(source);
      else shownSources(source, seen).forEach((n) => out.add(n));
    }
    memo.set(name, out);
    return out;
  };
  const edges = [];
  const nodes = [];
  for (const name of reads.keys()) {
    if (!shown(name)) continue;
    nodes.push(name);
    for (const from of shownSources(name, new Set([name]))) {
      edges.push({ from, to: name, sign: signs.get(`${from}>${name}`) || 0 });
    }
  }
  // what feeds nothing shown (a helper the structure lists but never uses) is left out
  const used = new Set(edges.flatMap((e) => [e.from, e.to]));
  for (const e of edges) if (!nodes.includes(e.from)) nodes.unshift(e.from);
  return { nodes: nodes.filter((n) => used.has(n)), edges };
}
