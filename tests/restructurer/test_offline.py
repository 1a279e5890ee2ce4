"""The offline restructurer: the paper's instruction styles, numbers, unmapped, valid code."""

from __future__ import annotations

import re

import pytest

from interpretrt.policy.validation import validate_code
from interpretrt.restructurer.concepts import CONCEPTS
from interpretrt.restructurer.matching import match_instructions, match_rules
from interpretrt.restructurer.offline import OfflineRestructurer

VERBOSE = ("when turning prioritize the middle of the road rather than the inside of the bend. "
           "this will limit your chances of hitting grass. in general, try to stay in the middle "
           "of the road since you are surrounded by grass")

STYLES = [
    ("Stay within the grey track", {"centre_line", "grass_recovery"}),
    ("Desired speed is 70.", {"target_speed"}),
    (VERBOSE, {"centre_line", "grass_recovery"}),
    ("speed up to go as fast as you can", {"go_fast"}),
    ("Keep the car straight on a straight road", {"align_heading"}),
    ("Turn a corner", {"align_heading"}),
    ("slow down before turns", {"corner_speed"}),
    ("Slow down at turns", {"corner_speed"}),
    # both typos corrected: the same concepts as "stay in the middle of the road"
    ("stay in the midle of the raod", {"centre_line", "grass_recovery"}),
    ("never leave the road", {"centre_line", "grass_recovery"}),
    ("If on the edge of the track, move over so as to not go off the track",
     {"centre_line", "grass_recovery"}),
    ("Brake proportional to speed when a curve with red and white barrier is ahead",
     {"corner_speed", "brake_before_corners"}),
    ("At the corners try to slow down and deccelerate then drive at the previous speed",
     {"corner_speed"}),
    ("never go faster than 50", {"speed_cap"}),
    ("steer smoothly, no zigzagging", {"smooth_steering"}),
    ("look further ahead when you are fast", {"look_ahead"}),
    # second and third person, missing apostrophes, a homophone typo
    ("You should slow down at corners", {"corner_speed"}),
    ("The car must stay on the road", {"centre_line", "grass_recovery"}),
    ("I want you to go fast", {"go_fast"}),
    ("dont go off the track", {"centre_line", "grass_recovery"}),
    ("break before the sharp turns", {"corner_speed", "brake_before_corners"}),
]


@pytest.mark.parametrize(("instruction", "concepts"), STYLES)
def test_instruction_styles_map_by_rule(instruction: str, concepts: set[str]) -> None:
    match = match_rules(instruction)
    assert set(match.concepts) == concepts and match.method == "rule"


@pytest.mark.parametrize(("instruction", "numbers"), [
    ("Desired speed is 70.", {"v_target": 0.70}),
    ("never go faster than 50", {"v_cap": 0.50}),
    ("slow down to 30 in corners and drive at 80 on straights",
     {"v_corner": 0.30, "v_straight": 0.80}),
    ("keep the speed under 65", {"v_cap": 0.65}),
    ("look 3 tiles ahead", {}),
])
def test_numbers_are_read_exactly(instruction: str, numbers: dict[str, float]) -> None:
    assert match_rules(instruction).numbers == numbers


def test_desired_speed_sets_the_initial_target() -> None:
    structure = OfflineRestructurer(use_embedding=False).restructure(["Desired speed is 70."])
    assert re.search(r"self\.v_target = nn\.Parameter\(torch\.tensor\(0\.7\)\)", structure.code)
    assert "{{v_target|speed}}" in structure.description


def test_corner_numbers_reach_their_parameters() -> None:
    structure = OfflineRestructurer(use_embedding=False).restructure(
        ["slow down to 30 in corners and drive at 80 on straights", "never faster than 90"])
    assert "self.v_corner = nn.Parameter(torch.tensor(0.3))" in structure.code
    assert "self.v_straight = nn.Parameter(torch.tensor(0.8))" in structure.code
    assert "self.v_cap = nn.Parameter(torch.tensor(0.9), requires_grad=False)" in structure.code


def test_unmapped_instruction_is_reported_by_name() -> None:
    structure = OfflineRestructurer(use_embedding=False).restructure(
        ["slow down before turns", "play some jazz on the radio"])
    assert structure.unmapped == ["play some jazz on the radio"]
    assert any("play some jazz" in note and "matched no" in note for note in structure.notes)


def test_no_instructions_give_the_fixed_structure() -> None:
    restructurer = OfflineRestructurer(use_embedding=False)
    fixed = restructurer.restructure([])
    assert fixed.instructions == [] and fixed.unmapped == []
    assert "fixed structure" in " ".join(fixed.notes)
    for name in ("w_offset", "w_heading", "w_grass", "v_corner", "v_straight"):
        assert f"self.{name} = " in fixed.code
    assert restructurer.restructure(["  "]).code == fixed.code


def test_structures_follow_the_instructions_not_one_template() -> None:
    r = OfflineRestructurer(use_embedding=False)
    codes = {r.restructure(i).code for i in (["Desired speed is 70."], ["steer smoothly"],
                                                ["brake before sharp corners"], [])}
    assert len(codes) == 4


def test_fill_ins_are_noted() -> None:
    structure = OfflineRestructurer(use_embedding=False).restructure(["slow down before turns"])
    assert any("Added so the car can drive: follow the centre line" in n for n in structure.notes)


ALL_COMBINATIONS = [[], *[[c.examples[0]] for c in CONCEPTS],
                    [c.examples[0] for c in CONCEPTS], [s for s, _ in STYLES]]


@pytest.mark.parametrize("instructions", ALL_COMBINATIONS)
def test_every_offline_output_passes_the_validator(instructions: list[str]) -> None:
    structure = OfflineRestructurer(use_embedding=False).restructure(instructions)
    validate_code(structure.code)
    for section in (structure.variables, structure.description, structure.connections):
        assert section.strip()
    # every placeholder names a parameter of the module
    params = set(re.findall(r"self\.(\w+) = nn\.Parameter", structure.code))
    for name in re.findall(r"\{\{(\w+)(?:\|\w+)?\}\}", structure.description):
        assert name in params, name


def test_concept_examples_map_to_their_own_concept() -> None:
    for concept in CONCEPTS:
        match = match_rules(concept.examples[0])
        assert concept.key in match.concepts, (concept.key, concept.examples[0])


@pytest.mark.slow
def test_embedding_fallback_maps_paraphrases_and_refuses_noise() -> None:
    matches = match_instructions([
        "position yourself halfway between the two edges of the asphalt",  # no rule fires
        "ease up ahead of the bends",
        "I had pizza for lunch",
    ])
    assert matches[0].method == "embedding" and "centre_line" in matches[0].concepts
    assert matches[1].mapped
    assert not matches[2].mapped and matches[2].method == "none"


def test_a_run_together_keyword_is_split_before_the_rules() -> None:
    match = match_rules("hug the centreline of the asphalt")
    assert match.normalised == "hug the center line of the asphalt"
    assert match.method == "rule" and match.concepts == ["centre_line"]


def test_the_offline_structures_use_no_abs_on_a_weight() -> None:
    from interpretrt.policy.param_forms import parameter_forms

    restructurer = OfflineRestructurer(use_embedding=False)
    for instructions in ([], [c.examples[0] for c in CONCEPTS]):
        forms = parameter_forms(restructurer.restructure(instructions).code)
        assert "abs" not in forms.values() and "mixed" not in forms.values(), forms
        for name in ("w_offset", "w_heading", "w_damp", "look_width", "v_grass", "w_reach",
                     "gas_gap", "brake_gap"):
            assert forms[name] == "softplus", name
