// What happens to a drive after Stop: the person keeps it for training, keeps it without using
// it, or discards it. The server has already stored it (as used, or as not used with a `note`
// saying why: too short, no input, cut off); the choice is then a PATCH or a discard.

import { request } from "./api.js";
import { el, fmt } from "./chrome.js";
import { openDialog } from "./dialog.js";

export const CHOICES = {
  use: "Keep and use for training",
  keep: "Keep but don’t use",
  discard: "Discard",
};

export function summary(record) {
  return `Demonstration ${record.id}: ${record.length} steps` +
    (record.metrics ? `, average speed ${fmt(record.metrics.eas)}` : "");
}

// Asks, applies the choice; resolves with "use", "keep", "discard" or null (left as stored).
export async function chooseFate(record) {
  const body = [el("p", { text: `${summary(record)}.` })];
  if (record.note) body.push(el("p", { class: "note", text: record.note }));
  body.push(el("p", { class: "hint", text: "You can move a kept drive between “used” and “not used” later on the home page." }));
  const choice = await openDialog({
    name: "drive-choice",
    title: "What should happen to this drive?",
    body,
    actions: [
      { value: "use", label: CHOICES.use, kind: "primary", focus: !record.note,
        title: "The agent learns from this drive the next time it is trained" },
      { value: "keep", label: CHOICES.keep, focus: !!record.note,
        title: "Keep the drive in “not used in training”; you can still move it later" },
      { value: "discard", label: CHOICES.discard, kind: "stop",
        title: "Throw this drive away: it is never used and no longer listed" },
    ],
  });
  if (!choice) return null;
  if (choice.action === "discard") {
    await request(`/demonstrations/${record.id}/discard`, { method: "POST" });
  } else if ((choice.action === "use") !== record.used) {
    await request(`/demonstrations/${record.id}`, { method: "PATCH", json: { used: choice.action === "use" } });
  }
  return choice.action;
}
