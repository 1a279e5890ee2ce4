// A modal dialog on the native <dialog> element, which already traps focus, closes on Escape and
// makes the page behind it inert. `openDialog` resolves with `{action, text}` (the value of the
// button pressed and the optional text field), or null when the dialog was cancelled; focus goes
// back to where it was.

import { el } from "./chrome.js";

let opened = 0;

// `actions`: [{value, label, kind ("primary" | "stop" | ""), title, focus}], in the order shown.
// `field`: {label, placeholder} adds an optional text area (e.g. a reason).
export function openDialog({ title, body = [], actions, field = null, name = "dialog" }) {
  return new Promise((resolve) => {
    opened += 1;
    const id = `dialog-${opened}`;
    const opener = document.activeElement;
    const buttons = actions.map((action) => el("button", {
      type: "submit", value: action.value, class: action.kind || null, title: action.title,
      dataset: { focus: action.focus ? "1" : "0" }, text: action.label,
    }));
    let text = null;
    if (field) {
      text = el("textarea", { id: `${id}-text`, rows: "3", maxlength: "2000", placeholder: field.placeholder });
    }
    const form = el("form", { method: "dialog" },
      field ? el("label", { for: `${id}-text`, text: field.label }) : null, text,
      el("div", { class: "dialog-actions" }, ...buttons));
    const dialog = el("dialog", { class: "dialog", "aria-labelledby": `${id}-title`, dataset: { dialog: name } },
      el("h2", { id: `${id}-title`, text: title }), ...body, form);
    dialog.addEventListener("close", () => {
      const action = dialog.returnValue;
      dialog.remove();
      if (opener && typeof opener.focus === "function" && document.contains(opener)) opener.focus();
      resolve(action ? { action, text: text ? text.value.trim() : "" } : null);
    });
    document.body.append(dialog);
    dialog.returnValue = "";
    dialog.showModal();
    (buttons.find((b) => b.dataset.focus === "1") || buttons[0]).focus();
  });
}
