// The strategy page: the strategy in plain words part by part (with the instruction each part came
// from and, next to it, any learned value that faded or turned against what was asked), the
// technical version one click away, the instructions it could not use, and the diagram of what it
// observes, works out and does, grouped by the instruction that made each part (diagram.js). Panels stay hidden until there is a strategy to show, so a
// baseline participant or an untrained agent never sees empty boxes.

import { request } from "../api.js";
import { el, say, showFatal } from "../chrome.js";
import { describeDiagram, drawDiagram } from "../diagram.js";
import { enterPage } from "../protocol.js";
import { watchTeaching } from "../teaching.js";

const status = document.getElementById("status");

const ORIGIN = {
  added: "Added so the car can drive",
  default: "Part of every agent",
};

function origin(point) {
  if (point.instructions.length) {
    return `From your instruction${point.instructions.length > 1 ? "s" : ""} ` +
      point.instructions.map((text) => `“${text}”`).join(", ");
  }
  return ORIGIN[point.origin] || ORIGIN.default;
}

function renderPoint(point) {
  const item = el("li", { class: "point" },
    el("p", { text: point.text }),
    el("p", { class: "origin", text: origin(point) }));
  for (const warning of point.warnings) {
    item.append(el("p", { class: "point-warning", text: warning }));
  }
  return item;
}

function showTechnical(toggle, panel) {
  toggle.addEventListener("click", () => {
    const open = panel.hidden;
    panel.hidden = !open;
    toggle.setAttribute("aria-expanded", String(open));
    toggle.textContent = open ? "Hide the technical version" : "Show the technical version";
  });
}

function noStrategy(message) {
  say(status, message, "info");
  for (const node of document.querySelectorAll("[data-no-strategy]")) node.hidden = false;
}

async function main() {
  const entered = await enterPage("/strategy");
  if (!entered) return;
  const { me } = entered;
  watchTeaching("/strategy", entered.status); // nothing to turn off here; the banner says why
  if (me.condition !== "interpret") {
    noStrategy("In your version of the study the agent learns from demonstrations only, so it has no written strategy.");
    return;
  }
  if (me.current_policy_id === null) {
    noStrategy("The agent has not been trained yet: add instructions and a demonstration, then train and test it on the home page.");
    return;
  }
  const [strategy, policy] = await Promise.all([request("/strategy"), request(`/policies/${me.current_policy_id}`)]);
  for (const node of document.querySelectorAll("[data-needs-strategy]")) node.hidden = false;
  document.getElementById("points").replaceChildren(...(strategy.points || []).map(renderPoint));
  const general = strategy.general_warnings || [];
  const generalList = document.getElementById("general-warnings");
  generalList.hidden = general.length === 0;
  generalList.replaceChildren(...general.map((text) => el("li", { text })));
  showTechnical(document.getElementById("technical-toggle"), document.getElementById("technical"));
  const unusable = strategy.unusable_instructions || [];
  document.getElementById("unusable").hidden = unusable.length === 0;
  document.getElementById("unusable-list").replaceChildren(...unusable.map((item) => el("li", {},
    el("p", { text: `“${item.text}”: ${item.reason}` }),
    el("p", { class: "hint", text: item.hint }))));
  const summary = document.getElementById("summary");
  summary.replaceChildren(...strategy.summary.split(/\n+/).filter((s) => s.trim())
    .map((line) => el("p", { text: line.replace(/^\s*[-*]\s*/, "") })));
  if (strategy.warnings.length) {
    document.getElementById("warnings").hidden = false;
    document.getElementById("warning-list").replaceChildren(...strategy.warnings.map((w) => el("li", { text: w })));
  }
  const list = document.getElementById("instructions");
  list.replaceChildren(...strategy.instructions.map((text) => el("li", { text })));
  document.getElementById("instructions-empty").hidden = strategy.instructions.length > 0;
  const drawn = drawDiagram(document.getElementById("diagram"), policy, strategy.points || []);
  document.getElementById("diagram-text").textContent = describeDiagram(drawn);
}

main().catch(showFatal);
