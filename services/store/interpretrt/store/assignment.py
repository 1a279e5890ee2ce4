"""The paper's between-subject assignment: which condition the n-th participant of a study gets.

Both schemes keep the two groups equal:

- `alternate`: interpret, baseline, interpret, baseline, ... (starting condition from the seed).
- `blocked`: participants come in blocks of `block_size`; each block holds half of each condition
  in a random order drawn from the study's seed and the block number. The groups are equal after
  every full block and never differ by more than `block_size / 2` in between, while the next
  participant's condition cannot be guessed from the previous ones.

The function is pure: the store hands out the index `n` with one atomic counter update, so two
participants joining at once never get the same slot.
"""

from __future__ import annotations

import random

from interpretrt.store_api.schemas import CONDITIONS, Condition


def condition_for(index: int, scheme: str, block_size: int, seed: int) -> Condition:
    """The condition of the participant with enrolment `index` (0-based)."""
    if index < 0:
        raise ValueError(f"enrolment index must be >= 0, got {index}")
    if scheme == "alternate":
        return CONDITIONS[(index + seed) % 2]
    if scheme == "blocked":
        if block_size < 2 or block_size % 2:
            raise ValueError(f"block_size must be an even number >= 2, got {block_size}")
        block, slot = divmod(index, block_size)
        order = [CONDITIONS[0], CONDITIONS[1]] * (block_size // 2)
        # A private generator per block: the order does not depend on any other block.
        random.Random(f"{seed}:{block}").shuffle(order)
        return order[slot]
    raise ValueError(f"unknown assignment scheme {scheme!r}; use 'alternate' or 'blocked'")
