// The home page: demonstrations and instructions in "used" / "not used" boxes (drag or button),
// train-and-test with a live bar per stage, the performance history and its chart, and submit
// (any trial; final). Read-only once teaching is closed.

import { ApiFailure, chainSteps, followJob, request } from "../api.js";
import { el, fmt, say, showFatal } from "../chrome.js";
import { lossChart } from "../charts.js";
import { showInterrupted } from "../interrupted.js";
import { loadHistory, showHistory } from "../history.js";
import { readNpz } from "../npz.js";
import { enterPage, loadProtocol, trialLabel } from "../protocol.js";
import { announceStageChange, apply as applyStage, teachingOpen, watchTeaching } from "../teaching.js";
import { demonstrationTrajectory, drawThumbnail, loadTrack, poseOfStart } from "../track.js";

const JOB_KEY = "interpret.active-job";
const status = document.getElementById("status");
let me = null;
let track = null;
const paths = new Map(); // thumbnail paths by "demo:<id>" / "rollout:<id>", loaded once

async function main() {
  const entered = await enterPage("/home");
  if (!entered) return;
  me = entered.me;
  const instructing = me.condition === "interpret";
  document.getElementById("instruction-panel").hidden = !instructing;
  document.getElementById("show-strategy").hidden = !instructing;
  document.getElementById("bar-restructure-label").textContent = instructing ? "Structure" : "Network";
  document.getElementById("condition-note").textContent = instructing
    ? "Teach with instructions and demonstrations, then train and test. Repeat until you are happy."
    : "Teach with demonstrations, then train and test. Repeat until you are happy.";
  document.body.dataset.condition = me.condition;
  setUpBoxes();
  setUpInstructions(instructing);
  document.getElementById("train").addEventListener("click", trainAndTest);
  document.getElementById("submit").addEventListener("click", submit);
  await Promise.all([refreshDemonstrations(), instructing ? refreshInstructions() : null, refreshHistory()]);
  watchTeaching("/home", entered.status, () => updateSubmit());
  updateSubmit();
  showInterrupted(demonstrations, me.participant_id);
  const active = sessionStorage.getItem(JOB_KEY);
  if (active) follow(active);
  loadTrack().then((loaded) => {
    track = loaded;
    drawAllThumbnails();
  }).catch((error) => say(status, `The track could not be loaded for the thumbnails: ${error.message}`, "error"));
}

// --- the two kinds of items, in two boxes each ---------------------------------------------------
function setUpBoxes() {
  for (const box of document.querySelectorAll("[data-box]")) {
    box.addEventListener("dragover", (event) => {
      if (event.dataTransfer.types.includes(`application/x-interpret-${box.dataset.box}`)) {
        event.preventDefault();
        box.classList.add("drop");
      }
    });
    box.addEventListener("dragleave", () => box.classList.remove("drop"));
    box.addEventListener("drop", (event) => {
      box.classList.remove("drop");
      const id = event.dataTransfer.getData(`application/x-interpret-${box.dataset.box}`);
      if (id) {
        event.preventDefault();
        move(box.dataset.box, Number(id), box.dataset.used === "true");
      }
    });
  }
}

async function move(kind, id, used) {
  const path = kind === "demo" ? `/demonstrations/${id}` : `/instructions/${id}`;
  try {
    await request(path, { method: "PATCH", json: { used } });
    await (kind === "demo" ? refreshDemonstrations() : refreshInstructions());
    // the button that was pressed is gone with its list: keep the keyboard on the moved item
    document.querySelector(`[data-list="${kind}-${used ? "used" : "unused"}"] li[data-id="${id}"] button.move`)?.focus();
    say(status, `Moved to “${used ? "used in training" : "not used in training"}”. Train again to apply it.`, "ok");
  } catch (error) {
    say(status, `Could not move it: ${error.message}`, "error");
  }
}

function item(kind, id, used, content, label, extra = []) {
  const open = teachingOpen();
  const word = used ? "Don’t use" : "Use";
  const button = el("button", {
    type: "button", class: "move", disabled: !open, "data-teaching": true,
    title: used ? "Move to “not used in training”" : "Move to “used in training”",
    // the accessible name starts with the visible word, so speech control finds it by it
    "aria-label": `${word} ${label} in training`,
    onclick: () => move(kind, id, !used),
    text: word,
  });
  const node = el("li", { draggable: String(open), dataset: { id: String(id) }, "aria-label": label }, content, button, ...extra);
  node.addEventListener("dragstart", (event) => {
    event.dataTransfer.setData(`application/x-interpret-${kind}`, String(id));
    event.dataTransfer.effectAllowed = "move";
  });
  return node;
}

function fill(name, nodes) {
  document.querySelector(`[data-list="${name}"]`).replaceChildren(...nodes);
  document.querySelector(`[data-empty="${name}"]`).hidden = nodes.length > 0;
  document.querySelector(`[data-count="${name}"]`).textContent = nodes.length ? `(${nodes.length})` : "";
}

// --- demonstrations --------------------------------------------------------------------------
let demonstrations = [];

async function refreshDemonstrations() {
  demonstrations = await request("/demonstrations");
  const node = (demo) => {
    const canvas = el("canvas", { width: "150", height: "100", class: "thumb", role: "img",
      "aria-label": `Map of demonstration ${demo.id}` });
    canvas.dataset.demo = String(demo.id);
    const eas = demo.metrics ? `avg speed ${fmt(demo.metrics.eas)}` : "unfinished";
    const caption = el("span", { class: "caption", text: `#${demo.id} · ${demo.length} steps · ${eas}` });
    // Why the server kept it as not used (too short, no input, cut off), while it still is.
    const note = demo.note && !demo.used ? el("span", { class: "caption note", text: demo.note }) : null;
    // Replayed on the watching page, like the agent's test drives.
    const replay = el("a", { href: `/watch?demonstration=${demo.id}`, class: "replay-link",
      title: "Watch this drive again", "aria-label": `Replay demonstration ${demo.id}`, text: "Replay" });
    return item("demo", demo.id, demo.used, el("div", { class: "thumb-wrap" }, canvas, caption, note),
      `demonstration ${demo.id}`, [replay]);
  };
  fill("demo-used", demonstrations.filter((d) => d.used).map(node));
  fill("demo-unused", demonstrations.filter((d) => !d.used).map(node));
  drawAllThumbnails();
}

async function demoPath(demo, own) {
  const key = `demo:${demo.id}`;
  if (!paths.has(key)) {
    // The sha256 names the bytes: the browser keeps them for good (recording_cache.py).
    paths.set(key, request(`/demonstrations/${demo.id}/npz?v=${demo.sha256}`, { as: "bytes" }).then(readNpz).then((arrays) =>
      demonstrationTrajectory(own, demo.start, arrays)));
  }
  return paths.get(key);
}

// Demonstrations uploaded through the API may be on another track than the study's.
const otherTracks = new Map();
function trackOf(seed) {
  if (seed === track.track_seed) return Promise.resolve(track);
  if (!otherTracks.has(seed)) otherTracks.set(seed, loadTrack(seed));
  return otherTracks.get(seed);
}

function drawAllThumbnails() {
  if (!track) return;
  for (const canvas of document.querySelectorAll("canvas[data-demo]")) {
    const demo = demonstrations.find((d) => d.id === Number(canvas.dataset.demo));
    if (!demo) continue;
    trackOf(demo.track_seed).then((own) => {
      drawThumbnail(canvas, own, { pose: poseOfStart(own, demo.start) });
      return demoPath(demo, own).then((path) => drawThumbnail(canvas, own, { path, pose: poseOfStart(own, demo.start) }));
    }).catch(() => {});
  }
  for (const canvas of document.querySelectorAll("canvas[data-rollout]")) {
    const id = canvas.dataset.rollout;
    drawThumbnail(canvas, track);
    rolloutPath(id).then((path) => drawThumbnail(canvas, track, {
      path, color: "#29b6f6",
      pose: { x: path.x[path.x.length - 1], y: path.y[path.y.length - 1], angle: path.angle[path.angle.length - 1] },
    })).catch(() => {});
  }
}

function rolloutPath(id) {
  const key = `rollout:${id}`;
  if (!paths.has(key)) {
    paths.set(key, request(`/rollouts/${id}/trajectory`, { as: "bytes" }).then(readNpz).then((a) => ({
      x: Array.from(a.x.data), y: Array.from(a.y.data), angle: Array.from(a.angle.data) })));
  }
  return paths.get(key);
}

// --- instructions ----------------------------------------------------------------------------
function setUpInstructions(instructing) {
  if (!instructing) return;
  const form = document.getElementById("instruction-form");
  const input = document.getElementById("instruction-text");
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    const text = input.value.trim();
    if (!text) {
      say(status, "Type an instruction first, e.g. “stay in the middle of the road”.", "error");
      input.focus();
      return;
    }
    fieldError(input, null);
    try {
      await request("/instructions", { method: "POST", json: { text } });
      input.value = "";
      await refreshInstructions();
      say(status, "Instruction added. Train and test the agent to restructure it.", "ok");
    } catch (error) {
      if (error.details?.field === "text") fieldError(input, `Not added: ${error.message}.`);
      else say(status, `Could not add the instruction: ${error.message}`, "error");
    }
  });
}

// A refusal about the text (a duplicate, too long) is shown under its field, which is marked
// invalid and keeps the focus, so the person can fix what they typed.
function fieldError(input, message) {
  const id = `${input.id}-error`;
  let box = document.getElementById(id);
  if (!box) {
    box = el("p", { id, class: "field-error", role: "alert", hidden: true });
    (input.closest("form") || input).after(box);
  }
  box.hidden = !message;
  box.textContent = message || "";
  if (message) {
    input.setAttribute("aria-invalid", "true");
    input.setAttribute("aria-describedby", id);
    input.focus();
  } else {
    input.removeAttribute("aria-invalid");
    input.removeAttribute("aria-describedby");
  }
}

function editInstruction(ins, node) {
  const input = el("input", { id: `edit-${ins.id}`, type: "text", maxlength: "300", value: ins.text,
    "aria-label": `New wording of instruction “${ins.text}”` });
  const form = el("form", { class: "edit-row" }, input,
    el("button", { type: "submit", text: "Save" }),
    el("button", { type: "button", text: "Cancel", onclick: () => refreshInstructions() }));
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    fieldError(input, null);
    try {
      await request(`/instructions/${ins.id}/text`, { method: "PATCH", json: { text: input.value } });
      await refreshInstructions();
      document.querySelector(`[data-list^="instruction-"] li[data-id="${ins.id}"] button.edit`)?.focus();
      say(status, "Instruction changed (the old wording stays in the study's log). Train again to apply it.", "ok");
    } catch (error) {
      if (error.details?.field === "text") fieldError(input, `Not changed: ${error.message}.`);
      else say(status, `Could not change the instruction: ${error.message}`, "error");
    }
  });
  node.replaceChildren(form);
  node.draggable = false;
  input.focus();
  input.select();
}

async function deleteInstruction(ins) {
  if (!window.confirm(`Delete the instruction “${ins.text}”? It leaves your lists; the study's log keeps a record of it.`)) return;
  try {
    await request(`/instructions/${ins.id}?permanently=true`, { method: "DELETE" });
    await refreshInstructions();
    document.getElementById("instruction-text").focus();
    say(status, `Deleted “${ins.text}”. Train again to apply it.`, "ok");
  } catch (error) {
    say(status, `Could not delete the instruction: ${error.message}`, "error");
  }
}

async function refreshInstructions() {
  const [instructions, statuses] = await Promise.all([request("/instructions"),
    request("/instructions/status").catch(() => [])]);
  const statusOf = new Map(statuses.map((entry) => [entry.instruction_id, entry]));
  const node = (ins) => {
    const label = `instruction “${ins.text}”`;
    const open = teachingOpen();
    const known = statusOf.get(ins.id);
    // an instruction the agent could not use says so, with what to try instead
    const note = known?.status === "unusable"
      ? el("span", { class: "caption unusable-note", text: `${known.reason} ${known.hint}` }) : null;
    const content = el("div", { class: "ins-text" }, el("span", { class: "text", text: ins.text }), note);
    const buttons = [
      el("button", { type: "button", class: "edit", disabled: !open, "data-teaching": true,
        "aria-label": `Edit ${label}`, title: "Change the wording", text: "Edit" }),
      el("button", { type: "button", class: "delete", disabled: !open, "data-teaching": true,
        "aria-label": `Delete ${label}`, title: "Delete it (the study's log keeps a record)", text: "Delete" }),
    ];
    const li = item("instruction", ins.id, ins.used, content, label, buttons);
    buttons[0].addEventListener("click", () => editInstruction(ins, li));
    buttons[1].addEventListener("click", () => deleteInstruction(ins));
    if (note) li.classList.add("unusable");
    return li;
  };
  const ordered = [...instructions].sort((a, b) => a.position - b.position);
  fill("instruction-used", ordered.filter((i) => i.used).map(node));
  fill("instruction-unused", ordered.filter((i) => !i.used).map(node));
}

// --- train and test --------------------------------------------------------------------------
// Each step of the chain has a bar, `.stage-bar[data-step=<step>]`; the steps and which stage
// belongs to which come from the server (chainSteps), so a new step needs no edit here.
let chain = null;
let losses = [];

async function trainAndTest() {
  const button = document.getElementById("train");
  button.disabled = true;
  try {
    const job = await request("/train-and-test", { method: "POST", json: {} });
    follow(job.id);
  } catch (error) {
    if (error instanceof ApiFailure && error.code === "job_active" && error.details?.job_id) {
      follow(error.details.job_id);
      return;
    }
    button.disabled = !teachingOpen();
    say(status, error.code === "no_demonstrations"
      ? "Give at least one demonstration (and keep it in “used in training”) before training."
      : `Could not start training: ${error.message}`, "error");
  }
}

function resetBars() {
  losses = [];
  document.getElementById("loss-chart").replaceChildren();
  for (const bar of document.querySelectorAll(".stage-bar")) {
    bar.querySelector("progress").value = 0;
    bar.querySelector(".note").textContent = "waiting";
    bar.dataset.state = "waiting";
  }
}

// The bar of a step, made (after the last one, labelled with its name) if the page has none.
function barOf(step) {
  const found = document.querySelector(`.stage-bar[data-step="${step}"]`);
  if (found) return found;
  const bars = document.querySelectorAll(".stage-bar");
  const bar = bars[bars.length - 1].cloneNode(true);
  bar.dataset.step = step;
  const label = bar.querySelector(".label");
  label.id = `bar-${step}-label`;
  label.textContent = step[0].toUpperCase() + step.slice(1);
  bar.querySelector("progress").setAttribute("aria-labelledby", label.id);
  bars[bars.length - 1].after(bar);
  return bar;
}

function setBar(step, fraction, note, state = "running") {
  const bar = barOf(step);
  bar.querySelector("progress").value = fraction;
  if (note !== undefined) bar.querySelector(".note").textContent = note;
  bar.dataset.state = state;
}

async function follow(jobId) {
  sessionStorage.setItem(JOB_KEY, jobId);
  document.getElementById("train").disabled = true;
  document.getElementById("progress").hidden = false;
  resetBars();
  say(status, "Training has started. You can keep working; the bars show each stage.");
  let final = null;
  try {
    chain = await chainSteps();
    await followJob(jobId, (name, data) => {
      if (name === "snapshot" || name === "end") showRow(data);
      else if (name === "progress") showEvent(data);
      if (name === "end") final = data;
    });
  } catch (error) {
    say(status, `Lost the progress stream: ${error.message}. Reload the page to see the result.`, "error");
  }
  sessionStorage.removeItem(JOB_KEY);
  document.getElementById("train").disabled = !teachingOpen();
  if (!final) return;
  if (final.state === "succeeded") {
    for (const step of chain.steps) {
      if (barOf(step).dataset.state !== "skipped") setBar(step, 1, "done", "done");
    }
    me = await request("/me");
    await refreshHistory();
    updateSubmit();
    const eas = final.result?.nominal_eas ?? final.result?.eas;
    say(status, `Trained and tested${Number.isFinite(eas) ? `: average speed ${fmt(eas)}` : ""}. ` +
      "See the history below" + (me.condition === "interpret" ? ", or read the agent's strategy." : "."), "ok");
  } else {
    say(status, `Training failed: ${final.error || "no reason given"}`, "error");
  }
}

function showRow(job) {
  const timings = job.stage_timings || {};
  for (const step of chain.steps) {
    if (step in timings) setBar(step, 1, `done in ${fmt(timings[step])} s`, "done");
  }
  if (job.stage) showEvent({ stage: job.stage, stage_fraction: job.progress, message: job.message });
}

function showEvent(event) {
  const step = chain.stepOf[event.stage];
  if (!step) return;
  // The steps before this one are over: one that never reported was left out of the plan
  // (restructure, when the instructions did not change); one that did has finished.
  for (const earlier of chain.steps.slice(0, chain.steps.indexOf(step))) {
    const state = barOf(earlier).dataset.state;
    if (state === "waiting") {
      setBar(earlier, 1, me.condition === "interpret" ? "unchanged (same instructions)" : "not needed", "skipped");
    } else if (state === "running") setBar(earlier, 1, "done", "done");
  }
  const fraction = Number.isFinite(event.stage_fraction) ? event.stage_fraction : 0;
  const [start, end] = chain.span[event.stage];
  const shown = start + (end - start) * fraction;
  let note = event.message || `${Math.round(shown * 100)}%`;
  if (Number.isFinite(event.loss)) {
    losses.push([event.batch ?? losses.length + 1, event.loss]);
    note = `loss ${event.loss.toPrecision(3)}` + (event.message ? ` · ${event.message}` : "");
    lossChart(document.getElementById("loss-chart"), losses, { batches: event.batches });
  }
  setBar(step, shown, note);
}

// --- history and submit ----------------------------------------------------------------------
let trials = [];

async function refreshHistory() {
  const history = await loadHistory(me);
  trials = history.trials;
  showHistory(me, history);
  fillTrialChoice();
  drawAllThumbnails();
}

// The trials to hand in, newest first and chosen by default; a choice made stays chosen.
function fillTrialChoice() {
  const select = document.getElementById("submit-trial");
  const chosen = select.value;
  select.replaceChildren(...trials.map((entry, index) => {
    const label = trialLabel(index + 1, entry.nominal_eas);
    return el("option", { value: String(entry.id), dataset: { label },
      text: index === trials.length - 1 ? `${label} (latest)` : label });
  }).reverse());
  if (chosen && trials.some((entry) => String(entry.id) === chosen)) select.value = chosen;
}

const times = (n) => `${n} time${n === 1 ? "" : "s"}`;

function updateSubmit() {
  const button = document.getElementById("submit");
  const select = document.getElementById("submit-trial");
  const reason = document.getElementById("submit-reason");
  const hold = (text) => {
    button.disabled = true;
    select.disabled = true;
    reason.textContent = text;
  };
  if (me.submitted_policy_id !== null && me.submitted_policy_id !== undefined) {
    button.textContent = "Submitted";
    return hold("Your agent is handed in. Thank you!");
  }
  if (!teachingOpen()) return hold("Teaching is closed, so nothing can be handed in from here.");
  const missing = Math.max(0, me.min_tests - me.tested_count);
  if (!trials.length) {
    return hold(`Train and test the agent first. Please test it at least ${times(me.min_tests)} before submitting.`);
  }
  if (missing > 0) {
    return hold(`Please test the agent at least ${times(me.min_tests)} and evaluate it thoroughly before ` +
      `submitting: ${me.tested_count} so far, ${missing} to go. Each train-and-test and each drive on “Watch the agent” counts.`);
  }
  button.disabled = false;
  select.disabled = false;
  reason.textContent = `Tested ${times(me.tested_count)}. Pick the trial you want to hand in (the latest unless you ` +
    "choose another): submitting is final.";
}

async function submit() {
  const select = document.getElementById("submit-trial");
  const option = select.selectedOptions[0];
  if (!option) return;
  // The browser's own confirm: named, keyboard-operable, and read out by screen readers.
  if (!confirm(`Hand in ${option.dataset.label} as your final agent?\n\n` +
    "This is final: afterwards you cannot teach, train or test the agent any more.")) return;
  try {
    const reply = await request("/submit", { method: "POST", json: { history_entry_id: Number(select.value) } });
    me = await request("/me");
    say(status, `Submitted. Thank you! You handed in ${reply.label}.`, "ok");
    announceStageChange();
    applyStage(await loadProtocol());
    updateSubmit();
    await refreshHistory(); // marks the trial handed in
    document.getElementById("continue")?.focus();
  } catch (error) {
    say(status, `Could not submit: ${error.message}`, "error");
  }
}

main().catch(showFatal);
