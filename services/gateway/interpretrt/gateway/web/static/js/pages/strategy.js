// The strategy page: the structure's description with its learned constants, the instructions it
// came from, warnings (weights that ended up pushing the other way), and the diagram of its
// variables drawn from `[Connections]`.

import { request } from "../api.js";
import { el, say, showFatal } from "../chrome.js";
import { drawDiagram } from "../diagram.js";
import { enterPage } from "../protocol.js";
import { watchTeaching } from "../teaching.js";

const status = document.getElementById("status");

async function main() {
  const entered = await enterPage("/strategy");
  if (!entered) return;
  const { me } = entered;
  watchTeaching("/strategy", entered.status); // nothing to turn off here; the banner says why
  if (me.condition !== "interpret") {
    say(status, "In your version of the study the agent learns from demonstrations only, so it has no written strategy.", "info");
    return;
  }
  if (me.current_policy_id === null) {
    say(status, "The agent has not been trained yet: add instructions and a demonstration, then train and test it on the home page.", "info");
    return;
  }
  const [strategy, policy] = await Promise.all([request("/strategy"), request(`/policies/${me.current_policy_id}`)]);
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
  const graph = drawDiagram(document.getElementById("diagram"), policy.connections || "", policy.variables || "");
  document.getElementById("diagram-text").textContent = graph.edges.length
    ? graph.edges.map((e) => `${e.to} depends on ${e.from}`).join("; ")
    : "This structure lists no connections.";
}

main().catch(showFatal);
