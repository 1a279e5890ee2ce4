// A survey form drawn from the study's question list: a choice is a group of radio buttons, a
// number an input, text a text area, a Likert scale a row of radio buttons between its two end
// labels. The rules (what is required, ranges, options) are the server's: the form sends what was
// typed and shows the server's 422 next to the question it names (`error.details.field`), so the
// page and the API can never disagree about what is a valid answer.

import { el } from "./chrome.js";

function requiredMark(question) {
  return question.required
    ? [el("span", { class: "req", "aria-hidden": "true", text: " *" }), el("span", { class: "visually-hidden", text: " (required)" })]
    : [el("span", { class: "optional", text: " (optional)" })];
}

function radios(question, values, labelOf) {
  return values.map((value, index) => {
    const id = `q-${question.id}-${index}`;
    return el("span", { class: "radio" },
      el("input", { type: "radio", id, name: question.id, value: String(value) }),
      el("label", { for: id }, ...labelOf(value, index)));
  });
}

function choiceField(question, error) {
  return el("fieldset", { role: "radiogroup", "aria-required": String(question.required), "aria-describedby": error.id },
    el("legend", { text: question.text }, ...requiredMark(question)),
    el("div", { class: "choices" }, ...radios(question, question.options, (option) => [option])));
}

function likertField(question, error) {
  const values = [];
  for (let v = question.minimum; v <= question.maximum; v++) values.push(v);
  const [low = "", high = ""] = question.labels;
  const endsId = `q-${question.id}-ends`;
  const last = values.length - 1;
  // The end labels are read with the first and last point, so each button names what it means.
  const row = radios(question, values, (value, index) => [String(value),
    index === 0 && low ? el("span", { class: "visually-hidden", text: ` (${low})` }) : null,
    index === last && high ? el("span", { class: "visually-hidden", text: ` (${high})` }) : null]);
  return el("fieldset", { role: "radiogroup", "aria-required": String(question.required),
    "aria-describedby": `${endsId} ${error.id}` },
  el("legend", { text: question.text }, ...requiredMark(question)),
  el("div", { class: "likert" },
    el("span", { class: "end", "aria-hidden": "true", text: low }),
    el("span", { class: "points" }, ...row),
    el("span", { class: "end", "aria-hidden": "true", text: high })),
  el("span", { id: endsId, class: "visually-hidden", text: `From ${question.minimum} (${low}) to ${question.maximum} (${high}).` }));
}

function inputField(question, error) {
  const id = `q-${question.id}`;
  const input = question.kind === "text"
    ? el("textarea", { id, name: question.id, rows: "3", maxlength: "2000", "aria-describedby": error.id,
      "aria-required": String(question.required) })
    : el("input", { id, name: question.id, type: "number", step: "any", inputmode: "decimal",
      min: question.minimum ?? null, max: question.maximum ?? null, "aria-describedby": error.id,
      "aria-required": String(question.required) });
  const range = question.kind === "number" && question.minimum !== null && question.maximum !== null
    ? el("span", { class: "hint", text: ` (${question.minimum} to ${question.maximum})` }) : null;
  return el("div", { class: "field" }, el("label", { for: id, text: question.text }, ...requiredMark(question), range), input);
}

export class SurveyForm {
  // `container`: where the questions go; `draft`: answers typed earlier (restored).
  constructor(container, questions, draft = {}) {
    this.questions = questions;
    this.blocks = new Map();
    container.replaceChildren(...questions.map((question, index) => {
      const error = el("p", { id: `q-${question.id}-error`, class: "field-error", hidden: true });
      const field = question.kind === "choice" ? choiceField(question, error)
        : question.kind === "likert" ? likertField(question, error) : inputField(question, error);
      const block = el("div", { class: `question kind-${question.kind}`, dataset: { question: question.id } },
        el("span", { class: "number", "aria-hidden": "true", text: `${index + 1}.` }), field, error);
      this.blocks.set(question.id, block);
      return block;
    }));
    this.restore(draft);
  }

  inputs(id) {
    return [...this.blocks.get(id).querySelectorAll("input, textarea")];
  }

  restore(draft) {
    for (const [id, value] of Object.entries(draft || {})) {
      if (!this.blocks.has(id) || value === null || value === undefined) continue;
      for (const input of this.inputs(id)) {
        if (input.type === "radio") input.checked = input.value === String(value);
        else input.value = String(value);
      }
    }
  }

  // `{question_id: answer}`: a Likert point as a whole number, a number as a number when it reads
  // as one (else as typed, for the server to refuse with its reason), nothing chosen as null.
  answers() {
    const answers = {};
    for (const question of this.questions) {
      const inputs = this.inputs(question.id);
      let value = null;
      if (question.kind === "choice" || question.kind === "likert") {
        const checked = inputs.find((input) => input.checked);
        if (checked) value = question.kind === "likert" ? Number(checked.value) : checked.value;
      } else {
        const typed = inputs[0].value.trim();
        if (typed) value = question.kind === "number" && Number.isFinite(Number(typed)) ? Number(typed) : typed;
      }
      answers[question.id] = value;
    }
    return answers;
  }

  clearErrors() {
    for (const [id, block] of this.blocks) {
      block.classList.remove("invalid");
      block.querySelector(".field-error").hidden = true;
      for (const input of this.inputs(id)) input.removeAttribute("aria-invalid");
    }
  }

  // Shows `message` at question `id` and moves the focus there; false when no such question.
  showError(id, message) {
    const block = this.blocks.get(id);
    if (!block) return false;
    block.classList.add("invalid");
    const error = block.querySelector(".field-error");
    error.textContent = message;
    error.hidden = false;
    const inputs = this.inputs(id);
    for (const input of inputs) input.setAttribute("aria-invalid", "true");
    (inputs.find((input) => input.checked) || inputs[0]).focus();
    block.scrollIntoView({ block: "center" });
    return true;
  }
}
