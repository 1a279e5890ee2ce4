"""Misspelt instructions still match their concept; sentences that are not instructions never do.

The lists are in `tests/restructurer/misspellings.py`. Issue #12: a misspelt "slow down before
the curves" was dropped as unusable.
"""

from __future__ import annotations

import pytest

from interpretrt.restructurer.matching import edit_distance, match_instructions, normalise
from interpretrt.restructurer.offline import OfflineRestructurer
from tests.restructurer.misspellings import MISSPELT, NOT_INSTRUCTIONS


@pytest.mark.parametrize(("instruction", "concepts"), MISSPELT)
def test_a_misspelt_instruction_maps_by_rule(instruction: str, concepts: set[str]) -> None:
    (match,) = match_instructions([instruction], use_embedding=False)
    assert concepts <= set(match.concepts), (match.normalised, match.concepts)
    assert match.method == "rule"


@pytest.mark.parametrize("text", NOT_INSTRUCTIONS)
def test_a_sentence_that_is_no_instruction_stays_unmapped(text: str) -> None:
    (match,) = match_instructions([text], use_embedding=False)
    assert not match.mapped, (match.normalised, match.concepts)


@pytest.mark.slow
def test_with_the_embedding_fallback_too() -> None:
    """The default offline restructurer (embedding on) keeps the misspelt ones and refuses the
    rest: the fallback must not take back what the spelling layer refused."""
    structure = OfflineRestructurer().restructure(
        [text for text, _ in MISSPELT[:6]] + NOT_INSTRUCTIONS)
    assert sorted(structure.unmapped) == sorted(NOT_INSTRUCTIONS)


def test_real_words_are_never_corrected_into_keywords() -> None:
    # each is one edit from a keyword (slow, faster, green, curve, side, road, brake)
    assert normalise("show slot master greet cure ride read brave") == (
        "show slot master greet cure ride read brave")
    # ... while the typos next to them are
    assert normalise("slwo fsat grene cuvre") == "slow fast green curve"


def test_homophones_and_run_together_words() -> None:
    assert normalise("break before turns") == "brake before turns"
    assert normalise("slowdown at the bends") == "slow down at the bends"
    assert normalise("never faster then 50") == "never faster than 50"
    assert normalise("slow down then speed up") == "slow down then speed up"


@pytest.mark.parametrize(("a", "b", "distance"), [
    ("slow", "slow", 0), ("slwo", "slow", 1), ("slo", "slow", 1), ("sloww", "slow", 1),
    ("cruves", "curves", 1), ("spead", "speed", 1), ("acclerate", "accelerate", 1),
    ("ca", "abc", 3), ("road", "curves", 5),
])
def test_edit_distance_counts_a_swap_as_one_edit(a: str, b: str, distance: int) -> None:
    assert edit_distance(a, b, limit=5) == distance
    assert edit_distance(a, b, limit=0) == min(distance, 1)
