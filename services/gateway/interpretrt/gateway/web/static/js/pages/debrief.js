// The debrief: the study's own text about what it was for, then "Finish", which ends the study.

import { request } from "../api.js";
import { paragraphs, say, showFatal } from "../chrome.js";
import { enterPage, pageOf } from "../protocol.js";

const status = document.getElementById("status");

async function main() {
  const entered = await enterPage("/debrief");
  if (!entered) return;
  document.getElementById("debrief-text").replaceChildren(...paragraphs(entered.status.settings.debrief_text));
  const finish = document.getElementById("finish");
  finish.addEventListener("click", async () => {
    finish.disabled = true;
    try {
      location.assign(pageOf(await request("/finish", { method: "POST" })));
    } catch (error) {
      finish.disabled = false;
      say(status, `Could not finish: ${error.message}`, "error");
    }
  });
  finish.disabled = false;
}

main().catch(showFatal);
