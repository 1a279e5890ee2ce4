// One participant's whole record in the experimenter page's dialog: where they stand and how
// they got there, their instructions, the strategy of their current and submitted agents, their
// demonstrations (each with its replay as a download), their trials, survey answers, practice,
// submission and bonus, and the event log. Read from GET /admin/participants/{id}/detail.

import { asExperimenter } from "../api.js";
import { el, fmt } from "../chrome.js";

export const STAGE_WORDS = { consent: "consent form", background: "background survey", practice: "practising",
  teaching: "teaching", questionnaire: "questionnaire", debrief: "debrief", done: "done", withdrawn: "withdrawn" };

function when(stamp) {
  return stamp ? new Date(stamp).toLocaleString() : "–";
}

function duration(seconds) {
  if (seconds === null || seconds === undefined) return "–";
  return seconds < 90 ? `${Math.round(seconds)} s` : `${(seconds / 60).toFixed(1)} min`;
}

function table(caption, headers, rows, empty) {
  if (!rows.length) return el("p", { class: "empty", text: empty });
  return el("div", { class: "table-wrap" }, el("table", { class: "data" },
    el("caption", { class: "visually-hidden", text: caption }),
    el("thead", {}, el("tr", {}, ...headers.map((h) => el("th", { scope: "col", text: h })))),
    el("tbody", {}, ...rows)));
}

function row(...cells) {
  return el("tr", {}, ...cells.map((cell) => (cell instanceof Node ? el("td", {}, cell) : el("td", { text: cell ?? "–" }))));
}

// The replays need the experimenter key (a header), so the bytes are fetched, then handed over.
async function downloadBytes(path, name, onDone) {
  const bytes = await asExperimenter(path.replace(/^\/api\/v1/, ""), { as: "bytes" });
  const link = el("a", { href: URL.createObjectURL(new Blob([bytes])), download: name });
  document.body.append(link);
  link.click();
  link.remove();
  onDone(`Downloaded ${name} (${bytes.length} bytes).`);
}

function replayButton(url, name, label, report) {
  return el("button", { type: "button", class: "small", title: `Download ${name} (npz) to replay it`,
    "aria-label": label, text: "Replay (npz)",
    onclick: () => downloadBytes(url, name, report).catch((error) => report(`Could not download ${name}: ${error.message}`)) });
}

function strategyBlock(title, strategy) {
  if (!strategy) return [el("h4", { text: title }), el("p", { class: "empty", text: "No agent yet." })];
  const trial = strategy.trial ? `trial ${strategy.trial}` : "no trial";
  return [
    el("h4", { text: `${title}: agent ${strategy.policy_id} (${trial}, average speed ${fmt(strategy.nominal_eas)})` }),
    el("p", { class: "strategy-text", text: strategy.summary || "(no summary)" }),
    strategy.warnings.length ? el("ul", { class: "warnings" }, ...strategy.warnings.map((w) => el("li", { text: w }))) : null,
    el("p", { class: "hint", text: `Trained on ${strategy.demonstration_ids.length} demonstration(s)` +
      (strategy.instructions.length ? ` and the instructions: ${strategy.instructions.map((t) => `“${t}”`).join(", ")}` : "") }),
  ];
}

function surveyBlock(survey) {
  const scores = Object.entries(survey.scores || {}).map(([k, v]) => `${k.replace(/_/g, " ")} ${fmt(v)}`).join(" · ");
  return [
    el("h4", { text: `${survey.form === "background" ? "Background survey" : "Post-study questionnaire"} (${when(survey.created_at)})` }),
    scores ? el("p", { dataset: { scores: survey.form }, text: `Scores: ${scores}` }) : null,
    table(`${survey.form} answers`, ["Question", "Answer"], survey.answers.map((a) =>
      row(a.question || a.question_id, a.answer === null ? "(not answered)" : String(a.answer))), "No answers."),
  ];
}

function demoState(d) {
  if (d.discarded) return "discarded";
  return (d.used ? "used" : "not used") + (d.interrupted ? ", interrupted" : "");
}

export function renderDetail(body, detail, report) {
  const p = detail.participant;
  const name = p.label || `participant ${p.id}`;
  const interpret = p.condition === "interpret";
  const sub = detail.submission;
  const parts = [
    el("p", { dataset: { field: "summary" }, text: `${p.condition === "interpret" ? "InterPReT" : "baseline"} · join code ${p.join_code} · ` +
      `stage: ${STAGE_WORDS[detail.stage] || detail.stage}` + (detail.withdrawn_at ? ` (withdrew ${when(detail.withdrawn_at)})` : "") +
      ` · ${detail.tested_count} / ${detail.min_tests} tests` }),
    el("h3", { text: "Stages" }),
    table("Stage visits", ["Stage", "Entered", "Time there"], detail.stages.map((v) =>
      row(STAGE_WORDS[v.stage] || v.stage, when(v.entered_at), v.left_at ? duration(v.seconds) : "still there")), "No stage yet."),
    el("h3", { text: "Submission" }),
    sub ? el("p", { dataset: { field: "submission" }, text: `Trial ${sub.trial ?? "?"} (agent ${sub.policy_id}), average speed ${fmt(sub.nominal_eas)}, ` +
      `submitted ${when(sub.submitted_at)}. ` + (sub.evaluated_at
      ? `Bonus: ${fmt(sub.bonus, 2)} on ${fmt(sub.base_payment, 2)} (average speed from rest at unseen positions ${fmt(sub.bonus_eas)}).`
      : "Its evaluation (and bonus) is not done yet.") })
      : el("p", { class: "empty", text: "Not submitted." }),
  ];
  if (interpret) {
    parts.push(el("h3", { text: "Instructions" }),
      table("Instructions", ["#", "Instruction", "Used"], (detail.instructions || []).map((i) =>
        row(String(i.position + 1), i.text, i.used ? "used" : "not used")), "No instructions."));
  }
  parts.push(el("h3", { text: "Strategy" }),
    ...strategyBlock("Current agent", detail.strategy.current));
  if (detail.strategy.submitted && detail.strategy.submitted.policy_id !== detail.strategy.current?.policy_id) {
    parts.push(...strategyBlock("Submitted agent", detail.strategy.submitted));
  }
  parts.push(el("h3", { text: "Demonstrations" }),
    table("Demonstrations", ["#", "Steps", "State", "Note", "Recorded", "Replay"], detail.demonstrations.map((d) =>
      el("tr", { dataset: { demo: String(d.id) } }, el("td", { text: String(d.id) }), el("td", { text: String(d.length) }),
        el("td", { text: demoState(d) }), el("td", { text: d.note || "" }), el("td", { text: when(d.created_at) }),
        el("td", {}, replayButton(d.replay_url, `demonstration-${d.id}.npz`, `Replay demonstration ${d.id}`, report)))),
    "No demonstrations."));
  parts.push(el("h3", { text: "History" }),
    table("Trials", ["Trial", "Average speed", "Submitted", "When", "Test drive"], detail.history.map((t) =>
      row(`Trial ${t.trial}`, fmt(t.nominal_eas), t.submitted ? "submitted" : "", when(t.created_at),
        t.replay_url ? replayButton(t.replay_url, `trial-${t.trial}.npz`, `Replay trial ${t.trial}`, report) : "–")),
    "No trials yet."));
  parts.push(el("h3", { text: "Surveys" }), ...(detail.surveys.length ? detail.surveys.flatMap(surveyBlock)
    : [el("p", { class: "empty", text: "No survey answered yet." })]));
  if (detail.practice?.required) {
    parts.push(el("h3", { text: "Practice" }),
      el("p", { text: `${detail.practice.attempts} attempt(s), ${detail.practice.passes_in_row} of ${detail.practice.passes_needed} passes in a row` +
        (detail.practice.done ? " — done." : ".") }),
      table("Practice attempts", ["#", "Lap covered", "Average speed", "Passed", "When"], detail.practice_attempts.map((a, i) =>
        row(String(i + 1), `${Math.round(a.progress * 100)} %`, fmt(a.average_speed), a.passed ? "pass" : "no", when(a.created_at))), "No attempts yet."));
  }
  parts.push(el("h3", { text: `Event log (${detail.events.length})` }),
    // a scrolling box: focusable, so the keyboard can scroll it too (axe: scrollable-region-focusable)
    el("div", { class: "events", tabindex: "0", role: "region", "aria-label": "Event log (scrolls)" }, table("Event log", ["When", "Event", "Detail"], detail.events.map((e) =>
      el("tr", { dataset: { event: e.kind } }, el("td", { text: when(e.created_at) }), el("td", { text: e.kind.replace(/_/g, " ") }),
        el("td", { class: "detail-json", text: Object.keys(e.detail || {}).length ? JSON.stringify(e.detail) : "" }))), "No events.")));
  document.getElementById("detail-title").textContent = `${name}`;
  body.replaceChildren(...parts.filter(Boolean));
}

export async function openDetail(participantId, report) {
  const dialog = document.getElementById("detail");
  const body = document.getElementById("detail-body");
  dialog.dataset.participant = String(participantId);
  if (!dialog.open) dialog.showModal();
  body.replaceChildren(el("p", { class: "hint", text: "Reading the participant's record…" }));
  try {
    renderDetail(body, await asExperimenter(`/admin/participants/${participantId}/detail`), report);
  } catch (error) {
    body.replaceChildren(el("p", { class: "status", "data-kind": "error", text: `Could not read the record: ${error.message}` }));
  }
}
