// The study protocol as the pages follow it. The server owns the stages (GET /protocol): every
// participant page asks on load where the person stands and goes to that stage's page when it is
// not this one, so a reload, a bookmark or a second tab always lands on the right page.

import { markWithdrawn, request, requireParticipant } from "./api.js";
import { renderBar } from "./bar.js";
import { openDialog } from "./dialog.js";
import { el } from "./chrome.js";

// The page of each stage.
export const STAGE_PAGE = {
  consent: "/consent",
  background: "/background",
  practice: "/practice",
  teaching: "/home",
  questionnaire: "/questionnaire",
  debrief: "/debrief",
  done: "/done",
  withdrawn: "/withdrawn",
};

// The stages each page serves. Practice stays open while teaching as a warm-up whose drives are
// not counted (and it is where a teaching-only study used to start).
const PAGE_STAGES = {
  "/consent": ["consent"],
  "/background": ["background"],
  "/practice": ["practice", "teaching"],
  "/home": ["teaching"],
  "/drive": ["teaching"],
  "/watch": ["teaching"],
  "/strategy": ["teaching"],
  "/questionnaire": ["questionnaire"],
  "/debrief": ["debrief"],
  "/done": ["done"],
};

// What each stage is called where the person sees it (the steps in the bar).
export const STAGE_NAMES = {
  consent: "Consent",
  background: "About you",
  practice: "Practice",
  teaching: "Teach the agent",
  questionnaire: "Questionnaire",
  debrief: "About the study",
  done: "Finished",
};

export function pageOf(status) {
  return STAGE_PAGE[status.stage] || "/home";
}

export function loadProtocol() {
  return request("/protocol");
}

// Where a page goes right after joining. A teaching-only study (no protocol) starts with the
// optional practice, as it always did; a study with a protocol starts where the server says.
export function firstPageOf(status) {
  return !status.has_protocol && status.stage === "teaching" ? "/practice" : pageOf(status);
}

// The entry of every participant page at `path`: `{me, status}`, or null when the page is on
// its way elsewhere (not signed in, or this page is not the one for the current stage).
export async function enterPage(path) {
  const me = await requireParticipant();
  if (!me) return null;
  const status = await loadProtocol();
  if (!(PAGE_STAGES[path] || []).includes(status.stage)) {
    location.replace(pageOf(status));
    return null;
  }
  renderBar(path, status, { onWithdraw: withdraw });
  return { me, status };
}

// "Trial 3, average speed 47.2", as the server words it in the submit reply.
export function trialLabel(trial, nominalEas) {
  const name = Number.isInteger(trial) ? `Trial ${trial}` : "Your latest agent";
  return Number.isFinite(nominalEas) ? `${name}, average speed ${nominalEas.toFixed(1)}` : name;
}

// The "Withdraw from the study" flow: a confirm dialog (staying is the default), an optional
// reason, then the server marks the data as withdrawn, this browser forgets the token, and the
// withdrawn page says so.
export async function withdraw() {
  const choice = await openDialog({
    name: "withdraw",
    title: "Withdraw from the study?",
    body: [
      el("p", { text: "You can stop at any time, and you do not have to say why." }),
      el("p", { text: "If you withdraw, the study ends for you now and you cannot come back to it. " +
        "Nothing is deleted: what you did so far stays stored under your code, marked as withdrawn." }),
    ],
    field: { label: "Why are you leaving? (optional)", placeholder: "You can leave this empty" },
    actions: [
      { value: "stay", label: "No, stay in the study", focus: true },
      { value: "withdraw", label: "Yes, withdraw", kind: "stop", title: "Leave the study now; this cannot be undone" },
    ],
  });
  if (!choice || choice.action !== "withdraw") return false;
  await request("/withdraw", { method: "POST", json: { reason: choice.text } });
  markWithdrawn(false);
  location.replace("/withdrawn");
  return true;
}
