// The performance history on the home page: every test of the agent, the drive after each
// train-and-test and every drive on "Watch the agent", numbered as the store counts them toward
// the tests needed to hand in (rollouts of purpose train_and_test or test, oldest first), each
// under the trial whose agent drove; the chart (history-chart.js) and, in words, whether the
// newest trial went up or down since the one before. A trial whose agent practised in the
// simulator after training (InterPReT+) says so under its drive, and what it changed in the
// list below the chart (the trainer's sentences, the ones the strategy page shows). A trial
// whose training broke something the untrained structure could do (the trainer's learned-values
// check: it stalls from standing, spins, leaves the road) says so too, and why, in a note below.

import { request } from "./api.js";
import { el, fmt } from "./chrome.js";
import { historyChart } from "./history-chart.js";

// The store's TESTED_PURPOSES: what counts toward the minimum number of tests.
const TESTED = new Set(["train_and_test", "test"]);

// {trials: the /history entries, tests: [{test, trial, watched, rollout}]} of the participant.
// A test of an agent not in the history yet (its test drive after training failed) has trial null.
export async function loadHistory(me) {
  const trials = await request("/history");
  const policies = [...new Set([...trials.map((t) => t.policy_id), me.current_policy_id])]
    .filter(Number.isInteger);
  const drives = await Promise.all(policies.map((id) => request(`/rollouts?policy_id=${id}`)));
  const trialOf = new Map(trials.map((entry, index) => [entry.policy_id, index + 1]));
  const tests = drives.flat().filter((r) => TESTED.has(r.purpose)).sort((a, b) => a.id - b.id)
    .map((rollout, index) => ({ test: index + 1, trial: trialOf.get(rollout.policy_id) ?? null,
      watched: rollout.purpose === "test", rollout }));
  return { trials, tests };
}

const PRACTISED = "practised in the simulator";
const FLAGGED = "training broke something";

// Per trial that has them, the trainer's sentences of one kind (`key` of the /history entry)
// in the box `id`; the box is hidden when no trial has any.
function showNotes(trials, key, id) {
  const box = document.getElementById(id);
  if (!box) return;
  const noted = trials.map((t, i) => ({ trial: i + 1, sentences: t[key] || [] }))
    .filter((t) => t.sentences.length > 0);
  box.hidden = noted.length === 0;
  document.getElementById(`${id}-body`).replaceChildren(...noted.map(({ trial, sentences }) =>
    el("div", { class: "notes-trial", dataset: { trial: String(trial) } },
      el("strong", { text: `Trial ${trial}` }),
      el("ul", {}, ...sentences.map((text) => el("li", { text }))))));
}

const side = (v, left, right) => (v > 0 ? left : right);

// Where a watched drive started, in the words of the start picker.
export function describeStart(start = {}) {
  const parts = [];
  if (Number.isInteger(start.tile)) parts.push(`tile ${start.tile}`);
  else if (Number.isFinite(start.fraction)) parts.push(`${Math.round(start.fraction * 100)}% round the lap`);
  else parts.push("the start line");
  if (Math.abs(start.lateral_offset || 0) >= 0.005) {
    parts.push(`${Math.abs(start.lateral_offset).toFixed(2)} ${side(start.lateral_offset, "left", "right")} of the middle`);
  }
  if (Math.abs(start.heading_offset || 0) >= 0.005) {
    const degrees = Math.round((Math.abs(start.heading_offset) * 180) / Math.PI);
    parts.push(`turned ${degrees}° ${side(start.heading_offset, "left", "right")}`);
  }
  if (Number.isFinite(start.speed)) parts.push(`speed ${Math.round(start.speed)}`);
  return parts.join(", ");
}

// "up 3.1 since trial 4" / "down 0.4 since trial 4" / "the same as trial 4", or "" for the first.
export function changeSince(trials, index) {
  const now = trials[index]?.nominal_eas;
  let before = index - 1;
  while (before >= 0 && !Number.isFinite(trials[before].nominal_eas)) before -= 1;
  if (!Number.isFinite(now) || before < 0) return "";
  const delta = now - trials[before].nominal_eas;
  const word = Math.abs(delta) < 0.05 ? "the same as" : `${delta > 0 ? "up" : "down"} ${Math.abs(delta).toFixed(1)} since`;
  return `${word} trial ${before + 1}`;
}

function summary(trials) {
  const last = trials.length - 1;
  if (last < 0) return "";
  const head = `Trial ${last + 1}: average speed ${fmt(trials[last].nominal_eas)}`;
  const change = changeSince(trials, last);
  return change ? `${head}, ${change}.` : `${head}${last === 0 ? " (your first trial)" : ""}.`;
}

function testItem(entry, trials, me) {
  const { rollout, trial, watched } = entry;
  const policyTrial = trial === null ? "your newest agent" : `trial ${trial}`;
  const how = watched ? `watched from ${describeStart(rollout.start)}` : "after training";
  const change = !watched && trial !== null ? changeSince(trials, trial - 1) : "";
  const noted = (key) => !watched && trial !== null && (trials[trial - 1][key] || []).length > 0;
  const practised = noted("finetune");
  const flagged = noted("learned_check");
  const label = `Test ${entry.test}: ${policyTrial}, ${how}` + (practised ? ` and ${PRACTISED}` : "") +
    `, average speed ${fmt(rollout.eas)}` + (change ? `, ${change}` : "") +
    (flagged ? ` (${FLAGGED}: see the note below)` : "");
  const thumb = rollout.has_trajectory
    ? el("canvas", { width: "150", height: "100", class: "thumb", role: "img", "aria-label": `Map of test ${entry.test}`,
      dataset: { rollout: String(rollout.id) } })
    : el("div", { class: "thumb none", text: "no replay" });
  const body = el("div", { class: "thumb-wrap" }, thumb,
    el("span", { class: "caption" }, el("strong", { text: `Test ${entry.test}` }), ` · ${trial === null ? "newest agent" : `Trial ${trial}`}`),
    el("span", { class: "caption how", text: how }),
    practised ? el("span", { class: "caption practised", text: PRACTISED }) : null,
    flagged ? el("span", { class: "caption flagged", text: FLAGGED }) : null,
    el("span", { class: "caption" }, `avg speed ${fmt(rollout.eas)}`,
      change ? el("span", { class: `change ${change.startsWith("up") ? "up" : change.startsWith("down") ? "down" : "same"}`, text: ` · ${change}` }) : null));
  const handedIn = !watched && rollout.policy_id === me.submitted_policy_id;
  const current = !watched && rollout.policy_id === me.current_policy_id && me.submitted_policy_id == null;
  if (handedIn) body.append(el("span", { class: "caption handed-in", text: "handed in" }));
  if (current) body.append(el("span", { class: "caption current-agent", text: "current agent" }));
  const content = rollout.has_trajectory
    ? el("a", { href: `/watch?rollout=${rollout.id}`, title: `${label}: watch this drive again` }, body)
    : body;
  const marks = [handedIn ? "handed in" : null, current ? "current agent" : null].filter(Boolean);
  return el("li", { "aria-label": marks.length ? `${label} (${marks.join(", ")})` : label,
    class: [watched ? "watched" : "trained", handedIn || current ? "current" : null].filter(Boolean).join(" ") }, content);
}

// Fill the history panel's list, count, chart and change line from `loadHistory`'s result.
export function showHistory(me, { trials, tests }) {
  const list = document.getElementById("history");
  list.replaceChildren(...tests.map((entry) => testItem(entry, trials, me)));
  list.hidden = tests.length === 0;
  list.scrollLeft = list.scrollWidth;
  document.getElementById("history-empty").hidden = tests.length > 0;
  const watched = tests.filter((t) => t.watched).length;
  document.getElementById("history-count").textContent = tests.length
    ? `${tests.length} test${tests.length === 1 ? "" : "s"}: ${trials.length} after training, ${watched} watched`
    : "";
  document.getElementById("history-change").textContent = summary(trials);
  showNotes(trials, "finetune", "history-finetune");
  showNotes(trials, "learned_check", "history-checks");
  const trialOfPolicy = (id) => {
    const index = trials.findIndex((t) => t.policy_id === id);
    return index < 0 ? null : index + 1;
  };
  const svg = document.getElementById("history-chart");
  historyChart(svg, {
    trials: trials.map((t, i) => ({ trial: i + 1, eas: t.nominal_eas, policyId: t.policy_id })),
    watched: tests.filter((t) => t.watched && t.trial !== null).map((t) => ({ trial: t.trial, eas: t.rollout.eas, test: t.test })),
    current: me.submitted_policy_id == null ? trialOfPolicy(me.current_policy_id) : null,
    submitted: me.submitted_policy_id == null ? null : trialOfPolicy(me.submitted_policy_id),
  });
  svg.setAttribute("aria-label", trials.length
    ? `Average speed over ${trials.length} trial${trials.length === 1 ? "" : "s"}, with ${watched} watched drive${watched === 1 ? "" : "s"}. ${summary(trials)}`
    : "Average speed over trials: no trials yet");
}
