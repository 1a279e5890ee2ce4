// The small parts every page shares: status messages, formatting, building elements, and the
// report of an unexpected failure. The participant's top bar is in bar.js.

// A status line (role=status) for what just happened; `kind` is "info", "ok" or "error".
export function say(element, text, kind = "info") {
  element.textContent = text;
  element.dataset.kind = kind;
  element.hidden = !text;
}

export function fmt(value, digits = 1) {
  return Number.isFinite(value) ? value.toFixed(digits) : "–";
}

export function el(tag, attributes = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attributes)) {
    if (value === undefined || value === null || value === false) continue;
    if (key === "text") node.textContent = value;
    else if (key.startsWith("on")) node.addEventListener(key.slice(2), value);
    else if (key === "dataset") Object.assign(node.dataset, value);
    else node.setAttribute(key, value === true ? "" : value);
  }
  node.append(...children.filter((child) => child !== null && child !== undefined));
  return node;
}

// Report an unexpected failure where the user looks, rather than only in the console.
export function showFatal(error) {
  const main = document.getElementById("main");
  const box = el("p", { class: "status", role: "alert", "data-kind": "error",
    text: `Something went wrong: ${error.message}. Reload the page to try again.` });
  main.prepend(box);
}

// A study's text (consent, debrief) as paragraphs: blank lines separate them.
export function paragraphs(text) {
  return String(text || "").split(/\n\s*\n/).map((part) => part.trim()).filter(Boolean)
    .map((part) => el("p", { text: part }));
}
