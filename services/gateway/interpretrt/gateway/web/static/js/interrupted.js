// After a drive was cut off (the connection dropped before Stop), the next page load says what
// was kept. The server marks such demonstrations `interrupted`; which ones this person has
// already been told about is only a hint for the page, so it lives in localStorage.

import { el } from "./chrome.js";

function seenKey(participantId) {
  return `interpret.interrupted-seen.${participantId}`;
}

function seen(participantId) {
  try {
    return new Set(JSON.parse(localStorage.getItem(seenKey(participantId)) || "[]"));
  } catch {
    return new Set();
  }
}

function describe(demo) {
  const kept = demo.used ? "It was kept and is used in training." :
    "It was kept, but not used in training: move it to “used in training” on the home page if you want the agent to learn from it.";
  return `A drive was cut off before you pressed Stop (demonstration ${demo.id}, ${demo.length} steps). ${kept}`;
}

// Shows one notice for the interrupted drives not yet acknowledged; returns it (or null).
export function showInterrupted(demonstrations, participantId) {
  const known = seen(participantId);
  const fresh = demonstrations.filter((d) => d.interrupted && !known.has(d.id));
  document.getElementById("interrupted-notice")?.remove();
  if (!fresh.length) return null;
  const ok = el("button", { type: "button", text: "OK, got it", title: "Hide this message; it will not come back" });
  const notice = el("div", { id: "interrupted-notice", class: "notice", role: "status" },
    el("h2", { text: fresh.length === 1 ? "A drive was cut off" : `${fresh.length} drives were cut off` }),
    el("ul", {}, ...fresh.map((demo) => el("li", { text: describe(demo) }))), ok);
  ok.addEventListener("click", () => {
    for (const demo of fresh) known.add(demo.id);
    localStorage.setItem(seenKey(participantId), JSON.stringify([...known]));
    notice.remove();
  });
  document.getElementById("main").prepend(notice);
  return notice;
}
