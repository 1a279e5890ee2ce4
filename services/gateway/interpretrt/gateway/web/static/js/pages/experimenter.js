// The experimenter page: sign in with the deployment's key, create a study (with the paper's
// protocol unless it is teaching only), enrol participants and print their join codes, watch
// every participant's stage and live state and the job queue (both refreshed every 5 s), open a
// participant's whole record, start evaluations and follow those jobs, export the study's tables
// (CSV or Parquet), its demonstrations (a Minari dataset), the analysis input and its report.

import { asExperimenter, experimenterKey, forgetExperimenterKey, saveExperimenterKey } from "../api.js";
import { el, fmt, say, showFatal } from "../chrome.js";
import { openDetail, STAGE_WORDS } from "./experimenter-detail.js";

const status = document.getElementById("status");
const REFRESH_MS = 5000;
let studies = [];
let participants = [];
let timer = null;
const jobs = new Map();
const summaries = new Map(); // policy id → a line of mean EAS per evaluation condition

async function summaryOf(policyId) {
  if (!summaries.has(policyId)) {
    summaries.set(policyId, asExperimenter(`/admin/policies/${policyId}/evaluations`).then((list) => {
      const latest = list[list.length - 1];
      if (!latest) return "";
      return Object.entries(latest.summary || {}).map(([where, m]) =>
        `${where.replace(/_/g, " ")} ${Number.isFinite(m?.mean_eas) ? m.mean_eas.toFixed(1) : "–"}`).join(" · ");
    }).catch(() => ""));
  }
  return summaries.get(policyId);
}

async function signIn(key) {
  saveExperimenterKey(key);
  try {
    studies = await asExperimenter("/studies");
  } catch (error) {
    forgetExperimenterKey();
    say(status, error.status === 401 || error.status === 403
      ? "That key is not the experimenter key of this deployment." : `Could not sign in: ${error.message}`, "error");
    return;
  }
  document.getElementById("key-panel").hidden = true;
  document.getElementById("forget").hidden = false;
  document.getElementById("studies-panel").hidden = false;
  say(status, "");
  showStudies();
}

function showStudies(selected = null) {
  const select = document.getElementById("study");
  select.replaceChildren(...studies.map((s) => el("option", { value: String(s.id), text: s.name })));
  document.getElementById("study-picker").hidden = !studies.length;
  document.getElementById("no-studies").hidden = studies.length > 0;
  if (!studies.length) {
    document.getElementById("new-study").open = true;
    document.getElementById("participants-panel").hidden = true;
    return;
  }
  select.value = String(selected ?? studies[studies.length - 1].id);
  refresh();
}

function study() {
  return studies.find((s) => s.id === Number(document.getElementById("study").value));
}

function when(stamp) {
  return stamp ? new Date(stamp).toLocaleTimeString() : "–";
}

function jobText(job) {
  if (!job) return "–";
  return `${job.kind.replace(/_/g, " ")} ${job.state}` + (job.stage ? ` · ${job.stage}` : "") +
    ` · ${Math.round((job.progress || 0) * 100)}%`;
}

function countText(used, total, steps) {
  if (used === null || used === undefined) return "–";
  return `${used} / ${total}` + (steps === undefined ? "" : ` (${steps} steps)`);
}

// The stage as the store keeps it, with what matters about it right now.
function stageText(p) {
  if (!p.joined && !p.withdrawn) return `${STAGE_WORDS[p.stage] || p.stage} · not joined yet`;
  let text = STAGE_WORDS[p.stage] || p.stage;
  if (p.stage === "practice" && p.practice) {
    text += ` (${p.practice.passes_in_row}/${p.practice.passes_needed} passes, ${p.practice.attempts}/${p.practice.max_attempts} attempts)`;
  } else if (p.stage === "teaching") {
    text += p.trained ? ` (${p.trials} trial${p.trials === 1 ? "" : "s"})` : " (not trained yet)";
  }
  return text;
}

function submissionText(p) {
  const s = p.submission;
  if (!s) return "–";
  const bonus = s.bonus === null ? "bonus pending" : `bonus ${fmt(s.bonus, 2)}`;
  const pay = s.base_payment === null ? "" : ` · ${bonus}`;  // a study without a protocol pays no bonus
  return `submitted trial ${s.trial ?? "?"} · ${fmt(s.nominal_eas)}${pay}`;
}

function participantRow(p) {
  const name = p.label || `participant ${p.id}`;
  const evaluate = el("button", { type: "button", class: "small",
    title: `Run the quick evaluation suite on ${name}'s submitted (or current) agent`,
    "aria-label": `Evaluate ${name}`,
    onclick: () => evaluateParticipant(p), text: "Evaluate", disabled: p.tests_done === 0 });
  const open = el("button", { type: "button", class: "small open", text: p.label || `#${p.id}`,
    title: `Open ${name}'s record: instructions, strategy, demonstrations, history, surveys, event log`,
    "aria-label": `Open ${name}`, onclick: () => openDetail(p.id, (text) => say(status, text, "info")) });
  return el("tr", { dataset: { participant: String(p.id), stage: p.stage } },
    el("th", { scope: "row" }, open),
    el("td", { class: "code", text: p.join_code }),
    el("td", { text: p.condition === "interpret" ? "InterPReT" : "baseline" }),
    el("td", { dataset: { col: "stage" }, text: stageText(p),
      title: p.stage_entered_at ? `since ${new Date(p.stage_entered_at).toLocaleString()}` : "" }),
    el("td", { dataset: { col: "demonstrations" },
      text: countText(p.demonstrations_used, p.demonstrations_total, p.demonstration_steps_used) }),
    el("td", { dataset: { col: "instructions" }, text: countText(p.instructions_used, p.instructions_total) }),
    el("td", { dataset: { col: "tests" }, text: `${p.tests_done} / ${p.min_tests}` }),
    el("td", { dataset: { col: "speed" }, text: fmt(p.last_nominal_eas) }),
    el("td", { text: when(p.last_activity_at), title: p.last_activity_at || "no activity yet" }),
    el("td", { dataset: { col: "job" }, text: jobText(p.current_job) }),
    el("td", { dataset: { col: "submission" }, text: submissionText(p) }),
    el("td", { class: "evaluation" }, evaluate, el("span", { class: "hint", dataset: { summary: String(p.id) } })));
}

function protocolText(s) {
  const protocol = s.protocol;
  if (!protocol) return "teaching only";
  const bonus = protocol.bonus;
  return `protocol: ${protocol.practice.required ? "practice" : "no practice"}, ` +
    `bonus up to ${bonus.currency}${bonus.maximum} on ${bonus.currency}${bonus.base}, ${protocol.evaluation_profile} evaluation, ` +
    (protocol.finetune ? "InterPReT+ on (practice in the simulator after training)" : "InterPReT+ off (the paper's training)");
}

async function refresh() {
  clearTimeout(timer);
  const s = study();
  if (!s) return;
  try {
    const overview = await asExperimenter(`/admin/studies/${s.id}/overview`);
    participants = overview.participants;
  } catch (error) {
    say(status, `Could not read the participants: ${error.message}`, "error");
    timer = setTimeout(refresh, REFRESH_MS);
    return;
  }
  document.getElementById("participants-panel").hidden = false;
  document.getElementById("queue-panel").hidden = false;
  const counts = Object.entries(s.participants_per_condition || {}).map(([k, v]) => `${k} ${v}`).join(", ");
  document.getElementById("study-meta").textContent =
    `— ${s.name}: ${participants.length} enrolled${counts ? ` (${counts})` : ""}, ${s.min_tests} tests before submitting, ${s.assignment} assignment, ${protocolText(s)}`;
  document.querySelector("#participants tbody").replaceChildren(...participants.map(participantRow));
  for (const p of participants) {
    const policy = p.submitted_policy_id;
    if (policy === null) continue;
    summaryOf(policy).then((text) => {
      const cell = document.querySelector(`[data-summary="${p.id}"]`);
      if (cell) cell.textContent = text ? ` mean EAS: ${text}` : "";
    });
  }
  document.getElementById("refreshed").textContent = `Updated ${new Date().toLocaleTimeString()}`;
  renderCards(s);
  await refreshQueue();
  timer = setTimeout(refresh, REFRESH_MS);
}

async function refreshQueue() {
  const state = document.getElementById("queue-state").value;
  const query = new URLSearchParams({ limit: "30" });
  if (state) query.set("state", state);
  let queue;
  try {
    queue = await asExperimenter(`/admin/jobs?${query}`);
  } catch (error) {
    say(status, `Could not read the job queue: ${error.message}`, "error");
    return;
  }
  const labels = new Map(participants.map((p) => [p.id, p.label || `#${p.id}`]));
  document.querySelector("#queue tbody").replaceChildren(...queue.map((job) => el("tr", { dataset: { job: job.id } },
    el("td", { class: "code", text: job.id.slice(0, 8), title: job.id }),
    el("td", { text: job.kind.replace(/_/g, " ") + (job.parent_id ? " (step)" : "") }),
    el("td", { text: job.state }),
    el("td", { text: job.participant_id === null ? "–"
      : labels.get(job.participant_id) || `#${job.participant_id} (other study)` }),
    el("td", { text: `${job.stage || "–"} · ${Math.round((job.progress || 0) * 100)}%` }),
    el("td", { text: when(job.created_at) }),
    el("td", { text: `${fmt(job.wait_seconds)} s` }),
    el("td", { text: job.run_seconds === null ? "–" : `${fmt(job.run_seconds)} s` }),
    el("td", { text: job.error || "" }))));
  document.getElementById("queue-empty").hidden = queue.length > 0;
}

function renderCards(s) {
  document.getElementById("cards").replaceChildren(...participants.map((p) => el("article", { class: "card" },
    el("p", { class: "card-study", text: s.name }),
    el("p", { class: "card-label", text: p.label || `Participant ${p.id}` }),
    el("p", { class: "card-code", text: p.join_code }),
    el("p", { class: "card-how", text: `Open ${location.origin}/ and enter this code.` }))));
}

async function evaluateParticipant(p) {
  try {
    const job = await asExperimenter(`/admin/participants/${p.id}/evaluations`, { method: "POST", json: { profile: "quick" } });
    jobs.set(job.id, { job, label: p.label || `#${p.id}` });
    showJobs();
    pollJob(job.id);
  } catch (error) {
    say(status, `Could not start the evaluation: ${error.message}`, "error");
  }
}

async function pollJob(id) {
  const entry = jobs.get(id);
  try {
    entry.job = await asExperimenter(`/admin/jobs/${encodeURIComponent(id)}`);
  } catch (error) {
    entry.error = error.message;
  }
  showJobs();
  if (entry.job.state === "queued" || entry.job.state === "running") setTimeout(() => pollJob(id), 2000);
  else if (entry.job.state === "succeeded") {
    summaries.clear();
    refresh();
  }
}

function showJobs() {
  document.getElementById("jobs").replaceChildren(...[...jobs.values()].map(({ job, label, error }) => el("li", {
    text: `${label}: ${job.kind} ${job.state}` + (job.stage ? ` · ${job.stage}` : "") +
      ` · ${Math.round((job.progress || 0) * 100)}%` + (job.error ? ` · ${job.error}` : "") + (error ? ` · ${error}` : "") +
      (job.result?.evaluation_id ? ` · evaluation ${job.result.evaluation_id}` : "") })));
}

function csvCell(value) {
  const text = value === null || value === undefined ? "" : String(value);
  return /[",\n]/.test(text) ? `"${text.replace(/"/g, '""')}"` : text;
}

function download(name, rows) {
  const blob = new Blob([rows.map((r) => r.map(csvCell).join(",")).join("\n") + "\n"], { type: "text/csv" });
  const link = el("a", { href: URL.createObjectURL(blob), download: name });
  document.body.append(link);
  link.click();
  link.remove();
}

// One row per (participant, evaluation, condition, measure) of every submitted agent: the
// summaries, side by side (the per-run rows are the server's evaluations table).
async function exportEvaluations() {
  const s = study();
  const rows = [["study_id", "participant_id", "label", "condition", "policy_id", "evaluation_id", "suite",
    "created_at", "evaluation_condition", "measure", "value"]];
  for (const p of participants) {
    if (p.submitted_policy_id === null) continue;
    const evaluations = await asExperimenter(`/admin/policies/${p.submitted_policy_id}/evaluations`);
    for (const evaluation of evaluations) {
      for (const [where, measures] of Object.entries(evaluation.summary || {})) {
        const flat = measures && typeof measures === "object" ? measures : { value: measures };
        for (const [measure, value] of Object.entries(flat)) {
          rows.push([s.id, p.id, p.label, p.condition, p.submitted_policy_id, evaluation.id, evaluation.suite,
            evaluation.created_at, where, measure, typeof value === "object" ? JSON.stringify(value) : value]);
        }
      }
    }
  }
  download(`study-${s.id}-evaluation-summaries.csv`, rows);
  say(status, rows.length > 1 ? `Exported ${rows.length - 1} evaluation rows.`
    : "No submitted agent has been evaluated yet: the file has only its header.", rows.length > 1 ? "ok" : "info");
}

// The study's tables and its demonstrations come from the gateway's export routes; the key
// travels as a header, so the file is fetched and then handed to the browser as a download.
async function exportFile(name) {
  const s = study();
  const path = `/admin/studies/${s.id}/export/${name}`;
  say(status, `Preparing ${name}…`, "info");
  const bytes = await asExperimenter(path, { as: "bytes" });
  const link = el("a", { href: URL.createObjectURL(new Blob([bytes])), download: `study-${s.id}-${name}` });
  document.body.append(link);
  link.click();
  link.remove();
  say(status, `Downloaded study-${s.id}-${name} (${bytes.length} bytes).`, "ok");
}

// What the study form says, as the protocol the store keeps: only the fields filled in are
// sent, so the paper's defaults (the store's) stand for the rest.
function protocolOf(form) {
  if (form.get("teaching_only")) return undefined;
  const protocol = { practice: { required: form.get("practice_required") === "on" },
    evaluation_profile: form.get("evaluation_profile"), finetune: form.get("finetune") === "on" };
  const number = (name) => (form.get(name) === "" || form.get(name) === null ? undefined : Number(form.get(name)));
  if (number("min_demonstration_steps") !== undefined) protocol.min_demonstration_steps = number("min_demonstration_steps");
  const bonus = {};
  for (const key of ["base", "maximum", "speed_for_zero", "speed_for_maximum", "starts"]) {
    if (number(`bonus_${key}`) !== undefined) bonus[key] = number(`bonus_${key}`);
  }
  if (form.get("bonus_currency")) bonus.currency = form.get("bonus_currency");
  if (Object.keys(bonus).length) protocol.bonus = bonus;
  for (const key of ["consent_text", "debrief_text"]) {
    if (String(form.get(key) || "").trim()) protocol[key] = form.get(key);
  }
  return protocol;
}

async function downloadReport() {
  const s = study();
  say(status, "Running the analysis of the study's data (this takes a few seconds)…", "info");
  const bytes = await asExperimenter(`/admin/studies/${s.id}/report.html`, { as: "bytes" });
  const link = el("a", { href: URL.createObjectURL(new Blob([bytes], { type: "text/html" })), download: `study-${s.id}-report.html` });
  document.body.append(link);
  link.click();
  link.remove();
  say(status, `Downloaded study-${s.id}-report.html (${bytes.length} bytes).`, "ok");
}

function setUp() {
  document.getElementById("key-form").addEventListener("submit", (event) => {
    event.preventDefault();
    signIn(document.getElementById("key").value.trim());
  });
  document.getElementById("forget").addEventListener("click", () => {
    forgetExperimenterKey();
    location.reload();
  });
  document.getElementById("study").addEventListener("change", () => refresh());
  document.getElementById("study-form").addEventListener("submit", async (event) => {
    event.preventDefault();
    const form = new FormData(event.target);
    try {
      const body = { name: form.get("name"), description: form.get("description") || "",
        min_tests: Number(form.get("min_tests")), assignment: form.get("assignment") };
      const protocol = protocolOf(form);
      if (protocol) body.protocol = protocol;
      const created = await asExperimenter("/studies", { method: "POST", json: body });
      studies = await asExperimenter("/studies");
      event.target.reset();
      document.getElementById("protocol-fields").disabled = false;
      document.getElementById("new-study").open = false;
      showStudies(created.id);
      say(status, `Created study “${created.name}”. Add participants below.`, "ok");
    } catch (error) {
      say(status, `Could not create the study: ${error.message}`, "error");
    }
  });
  document.getElementById("participant-form").addEventListener("submit", async (event) => {
    event.preventDefault();
    const form = new FormData(event.target);
    const body = {};
    if (form.get("label")) body.label = form.get("label");
    if (form.get("condition")) body.condition = form.get("condition");
    try {
      const p = await asExperimenter(`/studies/${study().id}/participants`, { method: "POST", json: body });
      event.target.reset();
      studies = await asExperimenter("/studies");
      showStudies(study().id);
      say(status, `Enrolled ${p.label || `participant ${p.id}`} (${p.condition}): join code ${p.join_code}.`, "ok");
    } catch (error) {
      say(status, `Could not add the participant: ${error.message}`, "error");
    }
  });
  document.getElementById("print").addEventListener("click", () => window.print());
  for (const button of document.querySelectorAll("[data-export]")) {
    button.addEventListener("click", () => exportFile(button.dataset.export)
      .catch((error) => say(status, `Could not export ${button.dataset.export}: ${error.message}`, "error")));
  }
  for (const format of ["csv", "parquet"]) {
    document.getElementById(`export-${format}`).addEventListener("click", () => {
      const name = `${document.getElementById("export-table").value}.${format}`;
      exportFile(name).catch((error) => say(status, `Could not export ${name}: ${error.message}`, "error"));
    });
  }
  document.getElementById("export-evaluations").addEventListener("click", () => exportEvaluations()
    .catch((error) => say(status, `Could not export the evaluations: ${error.message}`, "error")));
  document.getElementById("report").addEventListener("click", () => downloadReport()
    .catch((error) => say(status, `Could not make the report: ${error.message}`, "error")));
  document.getElementById("teaching-only").addEventListener("change", (event) => {
    document.getElementById("protocol-fields").disabled = event.target.checked;
  });
  const dialog = document.getElementById("detail");
  document.getElementById("detail-close").addEventListener("click", () => dialog.close());
  document.getElementById("detail-refresh").addEventListener("click", () =>
    openDetail(Number(dialog.dataset.participant), (text) => say(status, text, "info")));
  document.getElementById("queue-state").addEventListener("change", () => refreshQueue());
  const key = experimenterKey();
  if (key) signIn(key);
}

try {
  setUp();
} catch (error) {
  showFatal(error);
}
