// The page after leaving the study (declining consent, or withdrawing later). The browser forgets
// the token on leaving, so this page needs none; if a signed-in person is in fact still in the
// study (this page opened by hand), it sends them to their stage instead.

import { request, session, withdrawnHere } from "../api.js";
import { el } from "../chrome.js";
import { pageOf } from "../protocol.js";

async function main() {
  if (session()) {
    try {
      const status = await request("/protocol");
      if (status.stage !== "withdrawn") {
        location.replace(pageOf(status));
        return;
      }
    } catch {
      /* a token no longer valid (joined elsewhere): nothing to send them to */
    }
  }
  if (withdrawnHere() === "declined") {
    document.getElementById("withdrawn-title").textContent = "You chose not to take part";
    document.title = "You chose not to take part — InterPReT";
    document.getElementById("withdrawn-text").replaceChildren(
      el("p", { text: "That is completely fine. Thank you for considering it." }),
      el("p", { text: "We have recorded only that you chose not to take part." }));
  } else {
    document.getElementById("withdrawn-text").replaceChildren(
      el("p", { text: "You have withdrawn from the study. Thank you for your time." }),
      el("p", { text: "What you did so far stays stored under your code, marked as withdrawn." }));
  }
}

main();
