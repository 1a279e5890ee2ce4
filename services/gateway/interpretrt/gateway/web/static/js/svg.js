// One SVG element with its attributes (and text), for the charts and the strategy diagram.

const NS = "http://www.w3.org/2000/svg";

export function svgEl(tag, attributes, text) {
  const node = document.createElementNS(NS, tag);
  for (const [key, value] of Object.entries(attributes)) node.setAttribute(key, String(value));
  if (text !== undefined) node.textContent = text;
  return node;
}
