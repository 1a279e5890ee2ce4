// Consent: the study's own text, then "I agree" (on to the background survey, or wherever the
// protocol goes next) or "I do not want to take part", which, once confirmed, ends the study for
// this person with a plain closing message.

import { markWithdrawn, request } from "../api.js";
import { el, paragraphs, say, showFatal } from "../chrome.js";
import { openDialog } from "../dialog.js";
import { enterPage, pageOf } from "../protocol.js";

const status = document.getElementById("status");

async function answer(agree) {
  const reply = await request("/consent", { method: "POST", json: { agree } });
  if (!agree) {
    markWithdrawn(true);
    location.replace("/withdrawn");
    return;
  }
  location.assign(pageOf(reply));
}

async function decline() {
  const choice = await openDialog({
    name: "decline",
    title: "Not take part?",
    body: [el("p", { text: "That is fine: taking part is your choice, and you do not have to say why. " +
      "If you leave now, nothing more is asked of you and you cannot join this study again." })],
    actions: [
      { value: "back", label: "Go back to the form", focus: true },
      { value: "leave", label: "I do not want to take part", kind: "stop", title: "Leave the study now" },
    ],
  });
  if (choice?.action === "leave") await answer(false);
}

async function main() {
  const entered = await enterPage("/consent");
  if (!entered) return;
  document.getElementById("consent-text").replaceChildren(...paragraphs(entered.status.settings.consent_text));
  const agree = document.getElementById("agree");
  const no = document.getElementById("decline");
  const guard = (action) => async () => {
    agree.disabled = no.disabled = true;
    try {
      await action();
    } catch (error) {
      say(status, `Could not send your answer: ${error.message}`, "error");
    }
    agree.disabled = no.disabled = false;
  };
  agree.addEventListener("click", guard(() => answer(true)));
  no.addEventListener("click", guard(decline));
  agree.disabled = no.disabled = false;
}

main().catch(showFatal);
