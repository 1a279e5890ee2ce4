"""The strategy summary of a stored policy, read from its artefact's header without torch.

A policy artefact is a safetensors file whose JSON header carries the structure's sections and the
learned and initial parameters; `interpretrt.policy.summary.summarize` fills the description's
placeholders from them and names any weight whose learned sign contradicts the structure's
intent. Only the header is parsed here (never the tensors, never the code), so the gateway neither
imports torch nor runs anything from the artefact.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from interpretrt.gateway.strategy_plain import PlainStrategy, plain_strategy, without_code
from interpretrt.policy.artifact_header import artifact_header
from interpretrt.policy.summary import summarize


@dataclass(frozen=True)
class StrategyText:
    text: str
    warnings: list[str]
    #: The same in plain language, part by part (None for an agent with no readable strategy).
    plain: PlainStrategy | None = None


def strategy_of(artifact: bytes, notes: Sequence[str] = (),
                instructions: Sequence[str] = ()) -> StrategyText:
    """The filled-in description, its warnings (sign flips, faded weights, unknown
    placeholders) and the plain-language form; `notes` are the structure's restructurer notes
    (they say which instruction made which part)."""
    header = artifact_header(artifact)
    if header.get("kind") == "mlp":
        return StrategyText("This agent is a plain neural network with no readable strategy.", [])
    sections = header["sections"]
    code = str(header.get("code") or "") or None
    summary = summarize(str(sections.get("description", "")), header["learned_params"],
                        str(sections.get("connections", "")), header["initial_params"],
                        code=code)
    # the technical form is one click away on the page: readable, but never raw markdown
    warnings = [without_code(text) for text in
                [flip.message for flip in summary.sign_flips] + list(summary.notes)]
    warnings += finetune_notes(sections)
    return StrategyText(summary.text, warnings, plain_strategy(header, notes, instructions))


def finetune_notes(sections: dict[str, Any]) -> list[str]:
    """The technical form of what fine-tuning in the simulator changed (InterPReT+): each
    number before and after, as the structure uses it."""
    found = sections.get("finetune") or {}
    changes = [c for c in found.get("changes") or [] if isinstance(c, dict)][:24]
    if not changes:
        return []
    try:
        lines = [f"{c['label']} ({c['name']}): {float(c['before']):.3f} \u2192 "
                 f"{float(c['after']):.3f}" for c in changes]
        before, after = float(found["score_before"]), float(found["score_after"])
    except (KeyError, TypeError, ValueError):
        return ["The fine-tuning's record in this policy file is malformed."]
    return [f"Fine-tuned in the simulator after training (average speed on the practice "
            f"drives {before:.1f} \u2192 {after:.1f}): " + "; ".join(lines) + "."]
