// The participant's top bar. While teaching it holds the page links; in the other stages of a
// study with a protocol it shows the study's steps with the current one marked instead (the
// teaching pages are closed then). "Withdraw from the study" is on it in every stage a person
// can still leave from.

import { session, signOut } from "./api.js";
import { el } from "./chrome.js";

const LINKS = [
  ["/home", "Home", "Your agent: demonstrations, instructions, training and history", null],
  ["/practice", "Practice", "Practise driving on random tracks before you teach", null],
  ["/drive", "Give a demonstration", "Drive the car yourself; the drive becomes a demonstration", null],
  ["/watch", "Watch the agent", "Let the agent drive from a start you choose (counts as a test)", null],
  ["/strategy", "Agent strategy", "Read what the agent pays attention to", "interpret"],
];

const STEPS = [
  ["consent", "Consent"],
  ["background", "About you"],
  ["practice", "Practice"],
  ["teaching", "Teach the agent"],
  ["questionnaire", "Questionnaire"],
  ["debrief", "About the study"],
];

// Stages a person can withdraw from with the bar's button (consent has its own "no" button).
const CAN_WITHDRAW = new Set(["background", "practice", "teaching", "questionnaire", "debrief"]);

function pageLinks(current) {
  const who = session();
  const list = el("ul");
  for (const [href, label, title, condition] of LINKS) {
    if (condition && who?.condition !== condition) continue;
    const link = el("a", { href, title, text: label, "aria-current": href === current ? "page" : null });
    list.append(el("li", {}, link));
  }
  return el("nav", { "aria-label": "Pages" }, list);
}

function steps(status) {
  const shown = STEPS.filter(([stage]) => stage !== "practice" || status.settings?.practice?.required);
  const at = shown.findIndex(([stage]) => stage === status.stage);
  const list = el("ol", { class: "steps" }, ...shown.map(([stage, label], index) => el("li", {
    "aria-current": stage === status.stage ? "step" : null,
    class: at >= 0 && index < at ? "past" : null,
    text: label,
  })));
  return el("nav", { "aria-label": "Steps of the study" }, list);
}

// `current`: this page's path; `status`: GET /protocol (null before it is known).
export function renderBar(current, status = null, { onWithdraw = null } = {}) {
  const bar = document.getElementById("bar");
  if (!bar) return;
  const brand = el("span", { class: "brand", text: "InterPReT" });
  const teaching = !status || status.stage === "teaching";
  const middle = teaching || !status.has_protocol ? pageLinks(current) : steps(status);
  if (!teaching && !status.has_protocol) middle.hidden = true; // after the submission: nothing to open
  const actions = el("div", { class: "bar-actions" });
  if (status && onWithdraw && CAN_WITHDRAW.has(status.stage)) {
    actions.append(el("button", {
      type: "button", class: "quiet", id: "withdraw", text: "Withdraw from the study",
      title: "Leave the study now (you will be asked to confirm)", onclick: onWithdraw,
    }));
  }
  actions.append(el("button", {
    type: "button", class: "quiet", text: "Sign out",
    title: "Forget the token in this browser (join again with your code to come back)",
    onclick: () => {
      signOut();
      location.href = "/";
    },
  }));
  bar.replaceChildren(brand, middle, actions);
}
