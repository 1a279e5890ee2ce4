"""The performance history as the home page reads it: the store's entries, each with what the
trainer said about that trial's agent in its policy artefact.

Two things, each in the trainer's own words, the same ones the strategy page shows for the
current agent:

- `finetune`: what practising in the simulator after training (InterPReT+, `policy/finetune.py`)
  changed (`sections["finetune"]`). Only a fine-tuning that found something faster writes them
  (otherwise the artefact is the trained one), so an entry without them was either not
  fine-tuned or kept as it learned;
- `learned_check`: what the learned-values check (`policy/learned_check.py`) found training broke
  where the untrained structure did not, e.g. "after this training the car no longer starts from
  standing" (`sections["learned_check"]`); empty when the trained agent passed.

A stored artefact never changes, so each policy's notes are read once and kept (`TrialNotes`).
"""

from __future__ import annotations

import logging
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any

from pydantic import Field

from interpretrt.policy.artifact_header import artifact_header
from interpretrt.store_api import schemas as store

log = logging.getLogger(__name__)

#: At most this many sentences of each kind per trial (the overall one and the largest changes).
MAX_SENTENCES = 8
#: Policies whose notes are kept in memory (oldest dropped first).
CACHE_SIZE = 4096


class HistoryView(store.HistoryEntry):
    finetune: list[str] = Field(
        default_factory=list, description="What practising in the simulator after training "
        "changed in this trial's agent (InterPReT+), in plain words; empty when it was not "
        "fine-tuned or found nothing faster.")
    learned_check: list[str] = Field(
        default_factory=list, description="What the trainer's short drives found this "
        "training broke that the untrained structure did (stalling, spinning, leaving the "
        "road), in plain words; empty when the trained agent passed the check.")


@dataclass(frozen=True)
class PolicyNotes:
    """What the trainer wrote in one policy's artefact, as sentences."""

    finetune: list[str] = field(default_factory=list)
    learned_check: list[str] = field(default_factory=list)


def _messages(sections: dict[str, Any], key: str) -> list[str]:
    found = sections.get(key)
    messages = found.get("messages") if isinstance(found, dict) else None
    if not isinstance(messages, list):
        return []
    return [str(text) for text in messages[:MAX_SENTENCES]]


def policy_notes(artifact: bytes) -> PolicyNotes:
    """The trainer's sentences in a policy artefact's header (none if it has none)."""
    try:
        sections = artifact_header(artifact)["sections"]
    except ValueError:
        return PolicyNotes()
    if not isinstance(sections, dict):
        return PolicyNotes()
    return PolicyNotes(_messages(sections, "finetune"), _messages(sections, "learned_check"))


class TrialNotes:
    """Each policy's notes, read from its artefact once."""

    def __init__(self, size: int = CACHE_SIZE) -> None:
        self._size = size
        self._known: dict[int, PolicyNotes] = {}

    async def of(self, policy_id: int,
                 weights: Callable[[int], Awaitable[bytes]]) -> PolicyNotes:
        known = self._known.get(policy_id)
        if known is None:
            known = policy_notes(await weights(policy_id))
            if len(self._known) >= self._size:
                self._known.pop(next(iter(self._known)))
            self._known[policy_id] = known
        return known


async def history_view(entries: list[store.HistoryEntry], condition: str, notes: TrialNotes,
                       weights: Callable[[int], Awaitable[bytes]]) -> list[HistoryView]:
    """The entries with their notes; a baseline participant's agents (an MLP) are neither
    fine-tuned nor checked, so their artefacts are not read."""
    out = []
    for entry in entries:
        found = PolicyNotes()
        if condition == "interpret":
            try:
                found = await notes.of(entry.policy_id, weights)
            except Exception as error:  # the history must show even if one artefact cannot
                log.warning("policy %s: no notes from its artefact (%s)", entry.policy_id, error)
        out.append(HistoryView(**entry.model_dump(), finetune=found.finetune,
                               learned_check=found.learned_check))
    return out
