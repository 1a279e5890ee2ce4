"""Every structure the offline restructurer writes trains on the compiled step, bit for bit."""

from __future__ import annotations

from typing import Any

import pytest

from interpretrt.policy.sandbox import run_sandboxed
from interpretrt.restructurer.concepts import CONCEPTS
from interpretrt.restructurer.offline import OfflineRestructurer
from tests.policy import tasks
from tests.policy.data import synthetic_arrays

INSTRUCTION_SETS = {
    "fixed structure": [],
    **{concept.key: [concept.examples[0]] for concept in CONCEPTS},
    "everything": [concept.examples[0] for concept in CONCEPTS],
}


@pytest.mark.parametrize("label", list(INSTRUCTION_SETS))
def test_offline_structures_compile_and_train_like_autograd(label: str) -> None:
    code = OfflineRestructurer().restructure(INSTRUCTION_SETS[label]).code
    runs = run_sandboxed(tasks.fit_both_ways, code, synthetic_arrays(n=1200), 25, result=Any)
    compiled, eager = runs["compiled"], runs["eager"]
    assert compiled["step_mode"] == "compiled", compiled["step_note"]
    assert compiled["curve"] == eager["curve"]
    assert compiled["params"] == eager["params"]
