"""The performance history as the home page reads it: the store's entries, each with what
fine-tuning in the simulator (InterPReT+) changed in that trial's agent.

The sentences are the trainer's (`policy/finetune.py`), stored in the policy artefact's
`sections["finetune"]`, the same ones the strategy page shows for the current agent. Only a
fine-tuning that found something faster writes them (otherwise the artefact is the trained one),
so an entry without them was either not fine-tuned or kept as it learned. A stored artefact never
changes, so each policy's sentences are read once and kept (`FinetuneNotes`).
"""

from __future__ import annotations

import logging
from collections.abc import Awaitable, Callable

from pydantic import Field

from interpretrt.policy.artifact_header import artifact_header
from interpretrt.store_api import schemas as store

log = logging.getLogger(__name__)

#: At most this many sentences per trial (the overall one and the largest changes).
MAX_SENTENCES = 8
#: Policies whose sentences are kept in memory (oldest dropped first).
CACHE_SIZE = 4096


class HistoryView(store.HistoryEntry):
    finetune: list[str] = Field(
        default_factory=list, description="What practising in the simulator after training "
        "changed in this trial's agent (InterPReT+), in plain words; empty when it was not "
        "fine-tuned or found nothing faster.")


def finetune_sentences(artifact: bytes) -> list[str]:
    """The fine-tuning's sentences in a policy artefact's header ([] if it has none)."""
    try:
        sections = artifact_header(artifact)["sections"]
    except ValueError:
        return []
    found = sections.get("finetune") if isinstance(sections, dict) else None
    messages = found.get("messages") if isinstance(found, dict) else None
    if not isinstance(messages, list):
        return []
    return [str(text) for text in messages[:MAX_SENTENCES]]


class FinetuneNotes:
    """Each policy's fine-tuning sentences, read from its artefact once."""

    def __init__(self, size: int = CACHE_SIZE) -> None:
        self._size = size
        self._known: dict[int, list[str]] = {}

    async def of(self, policy_id: int, weights: Callable[[int], Awaitable[bytes]]) -> list[str]:
        known = self._known.get(policy_id)
        if known is None:
            known = finetune_sentences(await weights(policy_id))
            if len(self._known) >= self._size:
                self._known.pop(next(iter(self._known)))
            self._known[policy_id] = known
        return known


async def history_view(entries: list[store.HistoryEntry], condition: str,
                       notes: FinetuneNotes,
                       weights: Callable[[int], Awaitable[bytes]]) -> list[HistoryView]:
    """The entries with their sentences; a baseline participant's agents (an MLP) are never
    fine-tuned, so their artefacts are not read."""
    out = []
    for entry in entries:
        sentences: list[str] = []
        if condition == "interpret":
            try:
                sentences = await notes.of(entry.policy_id, weights)
            except Exception as error:  # the history must show even if one artefact cannot
                log.warning("policy %s: no fine-tuning sentences (%s)", entry.policy_id, error)
        out.append(HistoryView(**entry.model_dump(), finetune=sentences))
    return out
