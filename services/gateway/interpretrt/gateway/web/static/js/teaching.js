// Teaching is open only while the server says the stage is `teaching`. Teaching controls carry
// `data-teaching` and start disabled in the HTML, so nothing can be pressed before the server
// answered; once the stage moves on (the agent was submitted here or in another tab, or a
// teaching request was refused with `teaching_closed`), every one of them turns off and a banner
// says what comes next. The page stays readable.

import { renderBar } from "./bar.js";
import { el } from "./chrome.js";
import { loadProtocol, pageOf, trialLabel, withdraw } from "./protocol.js";

// Written by the page that changed the stage; other tabs hear it as a `storage` event.
const SIGNAL_KEY = "interpret.stage-signal";

let open = false;
let path = "/home";
const listeners = [];

export function teachingOpen() {
  return open;
}

// Call after `enterPage` on a teaching page; `onChange(open, status)` lets the page redo what it
// drew (lists with their move buttons).
export function watchTeaching(pagePath, status, onChange = null) {
  path = pagePath;
  if (onChange) listeners.push(onChange);
  apply(status);
  window.addEventListener("interpret:stage", () => recheck());
  window.addEventListener("storage", (event) => {
    if (event.key === SIGNAL_KEY) recheck();
  });
  document.addEventListener("visibilitychange", () => {
    if (!document.hidden) recheck();
  });
}

// Tell the other tabs that the stage changed (after a submission).
export function announceStageChange() {
  localStorage.setItem(SIGNAL_KEY, String(Date.now()));
}

export async function recheck() {
  try {
    apply(await loadProtocol());
  } catch {
    /* a voided token sends the next request's page to the join page; nothing to do here */
  }
}

export function apply(status) {
  const wasOpen = open;
  open = status.stage === "teaching";
  setControls(open);
  if (!open) {
    renderBar(path, status, { onWithdraw: withdraw });
    showBanner(status);
  }
  if (wasOpen !== open) for (const listener of listeners) listener(open, status);
}

// Disables (or enables) every teaching control; links lose their href while closed.
export function setControls(enabled) {
  for (const node of document.querySelectorAll("[data-teaching]")) {
    if (node.tagName === "A") {
      if (!enabled && node.hasAttribute("href")) {
        node.dataset.href = node.getAttribute("href");
        node.removeAttribute("href");
      } else if (enabled && node.dataset.href) {
        node.setAttribute("href", node.dataset.href);
      }
      node.setAttribute("aria-disabled", String(!enabled));
    } else if (!enabled) {
      node.disabled = true;
    } else if (node.dataset.teaching !== "later") {
      // "later": the page enables it itself when it has something to do (e.g. after a drive).
      node.disabled = false;
    }
  }
  for (const node of document.querySelectorAll(".items button")) node.disabled = !enabled;
  for (const node of document.querySelectorAll(".items [draggable]")) node.draggable = enabled;
  document.body.dataset.teaching = enabled ? "open" : "closed";
}

function bannerText(status) {
  const handedIn = status.submission
    ? `You have handed in your agent (${trialLabel(status.submission.trial, status.submission.nominal_eas)}).`
    : "You have handed in your agent.";
  switch (status.stage) {
    case "questionnaire":
      return [`${handedIn} Teaching is over, so this page is read-only. Next comes a short questionnaire.`,
        "Continue to the questionnaire"];
    case "debrief":
      return [`${handedIn} Teaching is over, so this page is read-only.`, "Continue to the end of the study"];
    case "done":
      return [`${handedIn} Teaching is over, so this page is read-only.`, "See what comes next"];
    default:
      return ["Teaching has not started yet, so this page is read-only.", "Go to the current step"];
  }
}

function showBanner(status) {
  const [text, next] = bannerText(status);
  let banner = document.getElementById("closed-banner");
  if (!banner) {
    banner = el("div", { id: "closed-banner", class: "banner", role: "status" });
    document.getElementById("main").prepend(banner);
  }
  banner.replaceChildren(el("p", { text }),
    el("a", { class: "button primary", href: pageOf(status), id: "continue", text: `${next} →` }));
}
