"""Keeping a structure's intent while it learns: the prior anchor and held-out segments.

Behaviour cloning alone pulls every parameter towards whatever the demonstrations show; when the
restructured initial values are already a better driver than the person demonstrating (#13: the
offline structures are an expert, a participant often is not), the demonstrations can only pull
them down. Two remedies, both options of `training.BCConfig`:

* **Prior anchor** (`anchor` > 0): the objective adds
  ``anchor * mean_i ((p_i - p0_i) / s_i)^2`` over the structure's parameter values, p0 the
  restructured initial values and ``s_i = max(|p0_i|, ANCHOR_FLOOR)`` so a gain of 10 and a
  speed of 0.5 are held alike, in their own scale. Its gradient is added to the actions' gradient
  by `Anchor.added`, the same tensor operations in the compiled and the eager step, so the two
  stay bit-identical (the recorded step itself is still MSE only: nothing new to record).
  `anchor_strength(instructions)` sets it from how sure the instructions sound.
* **Held-out segments** (`holdout` > 0): the demonstrations are cut into segments of
  `segment_steps` consecutive steps; a seeded share of them is never trained on, and the weights
  whose loss on those segments is lowest (the untrained prior included, as "batch 0") are kept.

Pure torch, no I/O: it runs inside the training sandbox child.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import TypedDict

import numpy as np
import torch
from torch import nn

#: Below this magnitude a parameter is held on an absolute scale (a weight that starts at 0).
ANCHOR_FLOOR = 0.05
#: The anchor strength of a plain instruction. Chosen from the learn bench (docs/benchmarks.md,
#: "Training that keeps intent"): 10 is the weakest of 1, 3, 5 and 10 that left the structure no
#: worse than its prior in any condition with both demonstrator families; 1 was worse than none.
BASE_ANCHOR = 10.0
#: Sure words make the anchor firmer, hedges weaker (multipliers on `BASE_ANCHOR`).
_FIRM = re.compile(r"\b(always|never|must|definitely|absolutely|at all times|under no "
                   r"circumstances|no matter what|every time|whatever happens|do not|don't)\b",
                   re.IGNORECASE)
_HEDGE = re.compile(r"\b(maybe|perhaps|probably|might|try to|try and|a bit|a little|slightly|"
                    r"somewhat|if possible|if you can|could|i think|kind of|sort of|not sure|"
                    r"possibly)\b", re.IGNORECASE)
FIRM_FACTOR, HEDGE_FACTOR = 2.0, 0.5


def instruction_certainty(text: str) -> float:
    """How sure one instruction sounds: 2 (firm), 0.5 (hedged), 1 (plain), by its words."""
    firm, hedge = bool(_FIRM.search(text)), bool(_HEDGE.search(text))
    if firm and not hedge:
        return FIRM_FACTOR
    if hedge and not firm:
        return HEDGE_FACTOR
    return 1.0


def anchor_strength(instructions: Sequence[str], base: float = BASE_ANCHOR) -> float:
    """The anchor for a structure restructured from `instructions`: `base` times their mean
    certainty (a structure built from no instruction is held at `base` x 0.5: its values are the
    library's defaults, nobody asked for them)."""
    texts = [t for t in instructions if t and t.strip()]
    if not texts:
        return base * HEDGE_FACTOR
    return base * float(np.mean([instruction_certainty(t) for t in texts]))


#: The structure's training recipes: the paper's, and the options of this module alone or both.
RECIPES = ("paper", "anchor", "holdout", "intent")
#: Share of segments held out by the `holdout` and `intent` recipes.
HOLDOUT_SHARE = 0.2


class RecipeOptions(TypedDict):
    """The `BCConfig` fields a recipe sets."""

    anchor: float
    holdout: float


def recipe_options(recipe: str, instructions: Sequence[str], base: float = BASE_ANCHOR
                   ) -> RecipeOptions:
    """The `BCConfig` fields a recipe sets for a structure built from `instructions`."""
    if recipe not in RECIPES:
        raise ValueError(f"recipe must be one of {', '.join(RECIPES)}, not {recipe!r}")
    anchor = anchor_strength(instructions, base) if recipe in ("anchor", "intent") else 0.0
    holdout = HOLDOUT_SHARE if recipe in ("holdout", "intent") else 0.0
    return {"anchor": anchor, "holdout": holdout}


class Anchor:
    """The prior anchor's gradient for the parameters an optimizer trains."""

    def __init__(self, params: Sequence[nn.Parameter], strength: float) -> None:
        self.prior = [p.detach().clone() for p in params]
        total = sum(p.numel() for p in params)
        # d/dp of strength * mean(((p - p0) / s)^2) = 2 strength (p - p0) / (s^2 n)
        self.coef = [2.0 * strength / (torch.clamp(p0.abs(), min=ANCHOR_FLOOR) ** 2 * total)
                     for p0 in self.prior]

    def added(self, params: Sequence[nn.Parameter],
              grads: Sequence[torch.Tensor | None]) -> list[torch.Tensor | None]:
        """`grads` with the anchor's gradient added (None stays None: such a parameter does not
        reach the loss, and the anchor alone would only hold it where it is)."""
        with torch.no_grad():
            return [None if g is None else g + (p.detach() - p0) * c
                    for p, g, p0, c in zip(params, grads, self.prior, self.coef, strict=True)]

    def penalty(self, params: Sequence[nn.Parameter]) -> float:
        with torch.no_grad():
            return float(sum((((p.detach() - p0) ** 2) * c).sum() / 2.0
                             for p, p0, c in zip(params, self.prior, self.coef, strict=True)))


def holdout_split(n: int, share: float, segment_steps: int, seed: int
                  ) -> tuple[torch.Tensor, torch.Tensor] | None:
    """(train rows, held-out rows) of `n` steps cut into segments of `segment_steps`, a seeded
    `share` of the segments held out; None when there are fewer than 4 segments (too little
    data to spare any)."""
    n_segments = -(-n // segment_steps)
    if share <= 0 or n_segments < 4:
        return None
    generator = torch.Generator().manual_seed(seed + 7)
    order = torch.randperm(n_segments, generator=generator)
    held = set(order[:max(1, round(share * n_segments))].tolist())
    segment = torch.arange(n) // segment_steps
    mask = torch.tensor([int(s) in held for s in segment.tolist()])
    return torch.nonzero(~mask).flatten(), torch.nonzero(mask).flatten()
