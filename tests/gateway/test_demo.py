"""`interpret demo` against the running test system: one round of the loop, end to end."""

from __future__ import annotations

import io

import pytest
from rich.console import Console

from interpretrt.demo.runner import DemoOptions, run_demo
from tests.gateway.conftest import EXPERIMENTER_KEY, System
from tests.support.services import Service


@pytest.mark.slow
def test_one_round_of_the_demo(system: System, workers: Service, simulator: str) -> None:
    out = io.StringIO()
    console = Console(file=out, width=140, force_terminal=False)
    options = DemoOptions(url=system.gateway_url, experimenter_key=EXPERIMENTER_KEY, rounds=1,
                          profile="quick", start_system=False, test_max_steps=200)
    code = run_demo(options, console)
    text = out.getvalue()
    assert code == 0, text
    assert "InterPReT — round 1: EAS" in text and "MLP baseline — round 1: EAS" in text
    assert "{{" not in text  # the strategy's placeholders are filled in
    assert "Mean EAS on the evaluation suite (quick profile)" in text
    assert text.count("submitted") == 2
