// The closing page (`/done`): what was handed in, the payment once the agent's evaluation has
// set the bonus, and what comes next. In a teaching-only study this is the page right after the
// submission; with a protocol it follows the debrief. The bonus is asked for again now and then
// while the evaluation runs.

import { request } from "../api.js";
import { el, showFatal } from "../chrome.js";
import { enterPage, trialLabel } from "../protocol.js";

const POLL_MS = 15_000;
const POLL_FOR_MS = 15 * 60_000;

function money(amount, currency) {
  return `${currency}${Number(amount).toFixed(2)}`;
}

function showPayment(submission, currency) {
  const payment = document.getElementById("payment");
  if (!submission || submission.base_payment === null) {
    payment.hidden = true;
    return true;
  }
  const rows = [["For taking part", money(submission.base_payment, currency)]];
  const evaluated = submission.bonus !== null;
  rows.push(["Bonus for how well your agent drives", evaluated ? money(submission.bonus, currency)
    : "being worked out: your agent is being tested from new starting places"]);
  if (evaluated) rows.push(["In all", money(submission.base_payment + submission.bonus, currency)]);
  payment.replaceChildren(...rows.flatMap(([term, value]) => [el("dt", { text: term }), el("dd", { text: value })]));
  payment.hidden = false;
  return evaluated;
}

async function main() {
  const entered = await enterPage("/done");
  if (!entered) return;
  const { status } = entered;
  const submission = status.submission;
  const handedIn = submission
    ? `You handed in ${trialLabel(submission.trial, submission.nominal_eas)} as your final agent.` : "";
  document.getElementById("closing-text").replaceChildren(
    el("p", { text: status.has_protocol ? "You have finished the study. Thank you for taking part!"
      : "Your agent is handed in and teaching is over. Thank you for taking part!" }),
    handedIn ? el("p", { text: handedIn }) : null);
  const next = [
    "Please tell the experimenter that you have finished.",
    status.has_protocol && submission && submission.bonus === null
      ? "Your bonus is shown here as soon as your agent's test drives are done; the experimenter can also tell you."
      : null,
    "You can close this window.",
  ].filter(Boolean);
  document.getElementById("next-steps").replaceChildren(...next.map((text) => el("li", { text })));
  const currency = status.settings?.bonus?.currency ?? "$";
  if (showPayment(submission, currency)) return;
  const started = Date.now();
  const timer = setInterval(async () => {
    try {
      if (showPayment(await request("/submission"), currency) || Date.now() - started > POLL_FOR_MS) clearInterval(timer);
    } catch {
      clearInterval(timer);
    }
  }, POLL_MS);
}

main().catch(showFatal);
