"""The prompt templates and their rendering."""

from __future__ import annotations

from interpretrt.carracing import observation
from interpretrt.restructurer.prompts import (
    NO_INSTRUCTIONS,
    build_messages,
    load_template,
    render_repair,
    render_task,
)


def test_task_lists_each_instruction_once_as_a_bullet() -> None:
    text = render_task(["slow down before turns", "  stay in\nthe middle  "])
    head = text.split("[Features]")[0]
    assert "* slow down before turns\n" in head
    assert "* stay in the middle" in head
    assert head.count("* ") == 2


def test_no_instructions_asks_for_a_sensible_policy() -> None:
    assert NO_INSTRUCTIONS in render_task([])


def test_features_come_from_the_observation_table() -> None:
    text = render_task(["x"])
    features = text.split("[Features]")[1].split("[Output Space]")[0]
    for slot in (*observation.TILE_SLOTS, *observation.INDICATOR_SLOTS):
        first_words = " ".join(slot.description.rstrip(".").split()[:6])
        assert first_words in " ".join(features.split()), slot.name
    assert f"(B, {observation.N_TILES_AHEAD}, {len(observation.TILE_SLOTS)})" in features
    assert f"(B, {len(observation.INDICATOR_SLOTS)})" in features
    assert f"{observation.TRACK_HALF_WIDTH:g}" in text


def test_no_template_placeholder_is_left_unfilled() -> None:
    text = render_task(["go fast"])
    assert "${" not in text and "$" not in text


def test_messages_are_system_example_pair_then_task() -> None:
    messages = build_messages(["stay on the road"])
    assert [m["role"] for m in messages] == ["system", "user", "assistant", "user"]
    assert "[Variables]" in messages[0]["content"] and "[Code]" in messages[0]["content"]
    assert "LanderPolicy" in messages[2]["content"]
    assert "* stay on the road" in messages[3]["content"]


def test_system_prompt_states_the_modelling_rules() -> None:
    system = load_template("system.md")
    for rule in ("nn.Parameter", "[-0.5, 0.5]", "magic numbers", "torch.sigmoid", "in-place",
                 "{{v_corner|speed}}", "bias"):
        assert rule in system, rule


def test_the_example_model_is_runnable_batched_code() -> None:
    import torch

    from interpretrt.policy.structure import parse_reply

    structure = parse_reply(load_template("example_lander_model.md"))
    namespace: dict = {}
    exec(structure.code, namespace)  # our own template, not LLM output
    model = namespace["LanderPolicy"]()
    out = model(torch.zeros(4, 8))
    assert out.shape == (4, 2)
    out.sum().backward()
    assert all(p.grad is not None for p in model.parameters())


def test_repair_turn_carries_the_error() -> None:
    text = render_repair("Line 3 imports `os`.")
    assert "Line 3 imports `os`." in text and "[Code]" in text


def test_package_exports_what_it_means_to() -> None:
    import subprocess
    import sys

    import interpretrt.restructurer as package

    assert package.__all__ == sorted(["restructure", "RestructureResult", "OfflineRestructurer",
                                      "OpenAIChatProvider", "LLMSettings", "RestructureFailed",
                                      "ProviderError"])
    for name in package.__all__:
        assert getattr(package, name).__name__ == name
    # importing the package alone pulls in neither torch nor the embedding model
    probe = ("import sys, interpretrt.restructurer; "
             "print('torch' in sys.modules, 'sentence_transformers' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]
