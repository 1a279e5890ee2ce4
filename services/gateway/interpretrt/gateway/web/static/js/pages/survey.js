// The background survey (`/background`, before practice) and the post-study questionnaire
// (`/questionnaire`, after the submission): the study's questions, sent as one answer. What was
// typed is kept in this tab as a draft until it is sent, so a reload loses nothing.

import { ApiFailure, request, session } from "../api.js";
import { say, showFatal } from "../chrome.js";
import { enterPage, loadProtocol, pageOf } from "../protocol.js";
import { SurveyForm } from "../survey-form.js";

const FORM = location.pathname === "/questionnaire" ? "post_study" : "background";
const TEXT = {
  background: {
    title: "About you",
    intro: "A few questions about you before you start. They help us compare the people who take part; " +
      "your answers are stored under your code, not your name.",
  },
  post_study: {
    title: "Questionnaire",
    intro: "Your agent is handed in. Please tell us how teaching it went: there are no right or wrong answers, " +
      "and your first impression is what we are after.",
  },
}[FORM];

const status = document.getElementById("status");
const draftKey = () => `interpret.draft.${FORM}.${session()?.participant_id}`;

// The server words a refusal as "'<question>': send <what>"; next to the question, the question
// itself is not repeated, and a person enters an answer rather than sending it.
function fieldMessage(message) {
  const text = message.replace(/^(['"]).*?\1:\s*/, "").replace(/^send /, "enter ");
  return text.charAt(0).toUpperCase() + text.slice(1);
}

async function send(form, button) {
  form.clearErrors();
  button.disabled = true;
  say(status, "Sending…");
  try {
    await request(`/surveys/${FORM}`, { method: "POST", json: { answers: form.answers() } });
    sessionStorage.removeItem(draftKey());
    location.assign(pageOf(await loadProtocol()));
    return;
  } catch (error) {
    const field = error instanceof ApiFailure && typeof error.details?.field === "string" ? error.details.field : null;
    if (error.status === 422 && field && form.showError(field, fieldMessage(error.message))) {
      say(status, "One answer needs another look: see the message under the question.", "error");
    } else if (error.code === "already_answered" || error.code === "wrong_stage") {
      location.assign(pageOf(await loadProtocol()));
      return;
    } else {
      say(status, `Could not send your answers: ${error.message}`, "error");
    }
  }
  button.disabled = false;
}

async function main() {
  const entered = await enterPage(location.pathname);
  if (!entered) return;
  document.title = `${TEXT.title} — InterPReT`;
  document.getElementById("survey-title").textContent = TEXT.title;
  document.getElementById("survey-intro").textContent = TEXT.intro;
  const settings = entered.status.settings;
  const questions = FORM === "background" ? settings.background_questions : settings.post_study_questions;
  let draft = {};
  try {
    draft = JSON.parse(sessionStorage.getItem(draftKey()) || "{}");
  } catch {
    /* an unreadable draft is an empty one */
  }
  const form = new SurveyForm(document.getElementById("questions"), questions, draft);
  const element = document.getElementById("survey-form");
  const button = document.getElementById("send");
  element.addEventListener("input", () => sessionStorage.setItem(draftKey(), JSON.stringify(form.answers())));
  element.addEventListener("submit", (event) => {
    event.preventDefault();
    send(form, button);
  });
  button.disabled = false;
}

main().catch(showFatal);
