// The join page: trade the join code for a participant token, then go wherever the study's
// protocol says this person stands (consent for a new participant of a study with a protocol,
// practice in a teaching-only study, or back to where they left off).

import { forgetWithdrawal, request, saveSession, session } from "../api.js";
import { say as show } from "../chrome.js";
import { firstPageOf } from "../protocol.js";

const status = document.getElementById("status");
if (session()) document.getElementById("resume").hidden = false;
if (new URLSearchParams(location.search).has("expired")) {
  show(status, "Your sign-in is no longer valid (perhaps you joined in another browser). Enter your join code again.", "error");
}

document.getElementById("join-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const code = document.getElementById("code").value.trim().toUpperCase();
  if (!code) {
    show(status, "Type the join code from your card.", "error");
    return;
  }
  try {
    const joined = await request("/join", { method: "POST", json: { join_code: code }, secret: null });
    saveSession(joined);
    forgetWithdrawal();
    location.href = firstPageOf(await request("/protocol"));
  } catch (error) {
    show(status, error.status === 404
      ? "That code is not known. Check it with the experimenter (letters and digits, no spaces)."
      : `Could not join: ${error.message}`, "error");
  }
});
