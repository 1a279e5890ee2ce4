// The experimenter page: sign in with the deployment's key, create a study, enrol participants
// and print their join codes, watch every participant's state (refreshed every 5 s), start
// evaluations and follow those jobs, export the table as CSV.

import { asExperimenter, experimenterKey, forgetExperimenterKey, saveExperimenterKey } from "../api.js";
import { el, say, showFatal } from "../chrome.js";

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

function stageOf(p, s) {
  if (p.submitted_policy_id !== null) return "submitted";
  if (!p.joined_at) return "not joined yet";
  if (p.tested_count >= s.min_tests) return "ready to submit";
  if (p.tested_count > 0) return "teaching (tested)";
  return "teaching";
}

async function refresh() {
  clearTimeout(timer);
  const s = study();
  if (!s) return;
  try {
    participants = await asExperimenter(`/studies/${s.id}/participants`);
  } catch (error) {
    say(status, `Could not read the participants: ${error.message}`, "error");
    timer = setTimeout(refresh, REFRESH_MS);
    return;
  }
  document.getElementById("participants-panel").hidden = false;
  const counts = Object.entries(s.participants_per_condition || {}).map(([k, v]) => `${k} ${v}`).join(", ");
  document.getElementById("study-meta").textContent =
    `— ${s.name}: ${participants.length} enrolled${counts ? ` (${counts})` : ""}, ${s.min_tests} tests before submitting, ${s.assignment} assignment`;
  const body = document.querySelector("#participants tbody");
  body.replaceChildren(...participants.map((p) => {
    const evaluate = el("button", { type: "button", class: "small",
      title: `Run the quick evaluation suite on ${p.label || `participant ${p.id}`}'s submitted (or current) agent`,
      onclick: () => evaluateParticipant(p), text: "Evaluate", disabled: p.tested_count === 0 });
    return el("tr", { dataset: { participant: String(p.id) } },
      el("th", { scope: "row", text: p.label || `#${p.id}` }),
      el("td", { class: "code", text: p.join_code }),
      el("td", { text: p.condition === "interpret" ? "InterPReT" : "baseline" }),
      el("td", { text: stageOf(p, s) }),
      el("td", { text: `${p.tested_count} / ${s.min_tests}` }),
      el("td", { text: p.submitted_policy_id !== null ? `agent ${p.submitted_policy_id}` : "–" }),
      el("td", { class: "evaluation" }, evaluate, el("span", { class: "hint", dataset: { summary: String(p.id) } })));
  }));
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
  timer = setTimeout(refresh, REFRESH_MS);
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

// One row per (participant, evaluation, condition, measure) of every submitted agent.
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
  download(`study-${s.id}-evaluations.csv`, rows);
  say(status, rows.length > 1 ? `Exported ${rows.length - 1} evaluation rows.`
    : "No submitted agent has been evaluated yet: the file has only its header.", rows.length > 1 ? "ok" : "info");
}

function exportCsv() {
  const s = study();
  const columns = ["id", "label", "join_code", "condition", "enrolment_index", "tested_count", "submitted_policy_id",
    "submitted_at", "joined_at", "created_at"];
  const rows = [["study_id", "study_name", ...columns], ...participants.map((p) => [s.id, s.name, ...columns.map((c) => p[c])])];
  download(`study-${s.id}-participants.csv`, rows);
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
      const created = await asExperimenter("/studies", { method: "POST", json: {
        name: form.get("name"), description: form.get("description") || "",
        min_tests: Number(form.get("min_tests")), assignment: form.get("assignment") } });
      studies = await asExperimenter("/studies");
      event.target.reset();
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
  document.getElementById("export").addEventListener("click", exportCsv);
  document.getElementById("export-evaluations").addEventListener("click", () => exportEvaluations()
    .catch((error) => say(status, `Could not export the evaluations: ${error.message}`, "error")));
  const key = experimenterKey();
  if (key) signIn(key);
}

try {
  setUp();
} catch (error) {
  showFatal(error);
}
