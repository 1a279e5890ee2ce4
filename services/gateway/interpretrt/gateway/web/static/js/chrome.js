// The parts every page shares: the top bar with its navigation, status messages, small
// formatting helpers.

import { session, signOut } from "./api.js";

const LINKS = [
  ["/home", "Home", "Your agent: demonstrations, instructions, training and history", null],
  ["/practice", "Practice", "Practise driving on random tracks before you teach", null],
  ["/drive", "Give a demonstration", "Drive the car yourself; the drive becomes a demonstration", null],
  ["/watch", "Watch the agent", "Let the agent drive from a start you choose (counts as a test)", null],
  ["/strategy", "Agent strategy", "Read what the agent pays attention to", "interpret"],
];

export function renderBar(current) {
  const bar = document.getElementById("bar");
  const who = session();
  const nav = document.createElement("nav");
  nav.setAttribute("aria-label", "Pages");
  const list = document.createElement("ul");
  for (const [href, label, title, condition] of LINKS) {
    if (condition && who?.condition !== condition) continue;
    const item = document.createElement("li");
    const link = document.createElement("a");
    link.href = href;
    link.textContent = label;
    link.title = title;
    if (href === current) link.setAttribute("aria-current", "page");
    item.append(link);
    list.append(item);
  }
  nav.append(list);
  const brand = document.createElement("span");
  brand.className = "brand";
  brand.textContent = "InterPReT";
  const out = document.createElement("button");
  out.type = "button";
  out.className = "quiet";
  out.textContent = "Sign out";
  out.title = "Forget the token in this browser (join again with your code to come back)";
  out.addEventListener("click", () => {
    signOut();
    location.href = "/";
  });
  bar.replaceChildren(brand, nav, out);
}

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
