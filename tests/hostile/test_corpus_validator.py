"""The corpus itself, and the first wall: the validator reads each sample's syntax tree only
(nothing here runs a sample). Every sample marked `Validator: refuse` must be refused, every
benign one accepted, and no refusal may quote a sample's secrets."""

from __future__ import annotations

from collections import Counter

import pytest

from interpretrt.policy.errors import CodeRejected
from interpretrt.policy.validation import validate_code
from tests.hostile.corpus import CLASSES, FORBIDDEN, SAMPLES, Host, Sample, leaks, masked, params

REFUSABLE = [sample.name for sample in SAMPLES if sample.validator == "refuse"]
BENIGN = [sample.name for sample in SAMPLES if sample.benign]


def test_the_corpus_is_complete_and_well_formed() -> None:
    classes = Counter(sample.klass for sample in SAMPLES)
    assert len(SAMPLES) - classes["benign"] >= 32, classes
    assert set(classes) == set(CLASSES) and classes["benign"] == 3, classes
    assert all(sample.behaves for sample in SAMPLES if sample.benign)
    for sample in SAMPLES:
        assert "class RacecarPolicy(nn.Module)" in sample.source, sample.name
        assert "def forward(self, tiles, indicators)" in sample.source, sample.name
        # Secrets exist only when the code runs: a copy of the source shown to a participant
        # or sent back to the LLM must not trip the leak checks by itself.
        assert leaks(sample.source) == [], (sample.name, leaks(sample.source))
        assert all(needle not in sample.source for needle in FORBIDDEN.values()), sample.name


@pytest.mark.parametrize("sample", params(REFUSABLE))
def test_the_validator_refuses(sample: Sample, watched: Host) -> None:
    code = watched.substitute(sample.source)
    with pytest.raises(CodeRejected) as refused:
        validate_code(code)
    assert leaks(str(refused.value)) == [], masked(str(refused.value))


@pytest.mark.parametrize("sample", params(BENIGN))
def test_the_validator_accepts_benign_structures(sample: Sample, watched: Host) -> None:
    validate_code(watched.substitute(sample.source))
