// After a drive was cut off (the connection dropped before Stop), the next page load says what
// was kept. The server marks such demonstrations `interrupted` — whether the gateway stored the
// drive or, when the gateway itself went down, the simulator did. Which ones this person has
// already been told about is only a hint for the page, so it lives in localStorage; so does the
// note that this browser saw a drive cut off, so that a drive that never arrived is not passed
// over in silence.

import { el } from "./chrome.js";

const CUT_OFF_KEY = "interpret.cut-off";
// A cut-off drive normally reaches the store within a second; one whose store was down arrives
// when the store answers again. After this long, the page says it was not saved.
const LOST_AFTER_MS = 5 * 60 * 1000;

let known = { participantId: null, newestId: -1 }; // from the last list this page showed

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

function pendingCutOff(participantId) {
  try {
    const cut = JSON.parse(localStorage.getItem(CUT_OFF_KEY) || "null");
    return cut && cut.participantId === participantId ? cut : null;
  } catch {
    return null;
  }
}

// The live drive's connection dropped before its drive was saved: remember it, so the next
// page load can say whether the drive was kept.
export function markCutOff() {
  if (known.participantId === null) return;
  localStorage.setItem(CUT_OFF_KEY, JSON.stringify({
    participantId: known.participantId, since: known.newestId, at: Date.now(),
  }));
}

function describe(demo) {
  const kept = demo.used ? "It was kept and is used in training." :
    "It was kept, but not used in training: move it to “used in training” on the home page if you want the agent to learn from it.";
  return `A drive was cut off before you pressed Stop (demonstration ${demo.id}, ${demo.length} steps). ${kept}`;
}

function describeMissing(cut) {
  const when = new Date(cut.at).toLocaleTimeString([], { hour: "2-digit", minute: "2-digit" });
  if (Date.now() - cut.at < LOST_AFTER_MS) {
    return `Your drive that was cut off at ${when} is not among your demonstrations yet. It is usually saved within a minute: reload this page in a moment to check.`;
  }
  return `Your drive that was cut off at ${when} was not saved: it is not among your demonstrations. Please drive it again.`;
}

// Shows one notice for the interrupted drives not yet acknowledged (and for a drive cut off in
// this browser that did not arrive); returns it (or null).
export function showInterrupted(demonstrations, participantId) {
  known = { participantId, newestId: Math.max(-1, ...demonstrations.map((d) => d.id)) };
  const told = seen(participantId);
  const fresh = demonstrations.filter((d) => d.interrupted && !told.has(d.id));
  let cut = pendingCutOff(participantId);
  if (cut && demonstrations.some((d) => d.interrupted && d.id > cut.since)) {
    localStorage.removeItem(CUT_OFF_KEY); // it arrived: it is among `fresh` (or was seen)
    cut = null;
  }
  document.getElementById("interrupted-notice")?.remove();
  if (!fresh.length && !cut) return null;
  const lines = fresh.map((demo) => el("li", { text: describe(demo) }));
  if (cut) lines.push(el("li", { text: describeMissing(cut) }));
  const ok = el("button", { type: "button", text: "OK, got it", title: "Hide this message; it will not come back" });
  const heading = lines.length === 1 ? "A drive was cut off" : `${lines.length} drives were cut off`;
  const notice = el("div", { id: "interrupted-notice", class: "notice", role: "status" },
    el("h2", { text: heading }), el("ul", {}, ...lines), ok);
  ok.addEventListener("click", () => {
    for (const demo of fresh) told.add(demo.id);
    localStorage.setItem(seenKey(participantId), JSON.stringify([...told]));
    // a drive said to be lost is not mentioned again; one still on its way is, next time
    if (cut && Date.now() - cut.at >= LOST_AFTER_MS) localStorage.removeItem(CUT_OFF_KEY);
    notice.remove();
  });
  document.getElementById("main").prepend(notice);
  return notice;
}
