"""The strategy in plain language, on real structures of the offline restructurer trained for a
few batches: every part said in the instructions' words, with its origin, and learned values that
faded or turned against the structure's intent said next to the instruction they came from."""

from __future__ import annotations

import copy
import json
import math
import re
import struct
from typing import Any

import pytest

from interpretrt.gateway.instruction_status import same_text, statuses
from interpretrt.gateway.strategy_plain import (
    PlainStrategy,
    origins_by_part,
    plain_strategy,
    speed,
)
from interpretrt.gateway.strategy_text import artifact_header, strategy_of
from interpretrt.policy.training import BCConfig, train
from interpretrt.restructurer.offline import OfflineRestructurer
from tests.policy.data import synthetic_arrays

INSTRUCTIONS = ["stay in the middle", "slow down before the curves", "fly to the moon"]
#: What a layperson should never read: code names, markdown, section names, negative zero.
CODE_WORDS = re.compile(r"`|\[Connections\]|\b[a-z]+_[a-z_]+\b|-0\.00|\{\{|pure pursuit|yaw")


@pytest.fixture(scope="module")
def trained() -> tuple[bytes, Any]:
    structure = OfflineRestructurer(use_embedding=False).restructure(INSTRUCTIONS)
    result = train("structured", synthetic_arrays(n=1200), BCConfig(n_batches=12, batch_size=64),
                   code=structure.code, sections={"description": structure.description,
                                                  "connections": structure.connections,
                                                  "variables": structure.variables})
    return result.artifact, structure


def _plain_words(plain: PlainStrategy) -> list[str]:
    return ([p.text for p in plain.points] + [w for p in plain.points for w in p.warnings]
            + plain.warnings)


def _softplus_inverse(value: float) -> float:
    return math.log(math.expm1(value))


def test_every_part_reads_in_plain_words_with_its_instruction(trained: tuple) -> None:
    artifact, structure = trained
    strategy = strategy_of(artifact, structure.notes, structure.instructions)
    assert strategy.plain is not None
    points = strategy.plain.points
    for text in _plain_words(strategy.plain):
        assert not CODE_WORDS.search(text), text
    by_instruction = {p.instructions[0]: p for p in points if p.instructions}
    assert "middle of the road" in by_instruction["stay in the middle"].text
    slows = by_instruction["slow down before the curves"].text
    assert "How much it slows before bends" in slows and "road widths before a sharp bend" in slows
    assert any("How far ahead it looks" in p.text and p.origin == "added" for p in points)
    assert any(p.origin == "default" and "gas" in p.text for p in points)
    # each point names its part of the library: the strategy diagram groups its boxes by it
    assert by_instruction["stay in the middle"].part == "centre_line"
    assert by_instruction["slow down before the curves"].part == "corner_speed"
    assert len({p.part for p in points}) == len(points)
    # the technical form is one click away: the structure's own sentence, filled in
    assert "pure pursuit" in next(p.technical for p in points if "looks" in p.text)
    assert not any("`" in w for w in strategy.warnings)
    # a few batches leave every weight near its start: nothing to warn about yet
    assert not any(p.warnings for p in points), [p.warnings for p in points]


def test_faded_and_turned_weights_are_said_next_to_their_instruction(trained: tuple) -> None:
    artifact, structure = trained
    header = copy.deepcopy(artifact_header(artifact))
    learned = header["learned_params"]
    learned["w_offset"] = _softplus_inverse(1e-4)  # stay in the middle: collapsed to nothing
    learned["w_grass"] = -0.3                       # steering back on the grass: turned around
    learned["v_corner"] = learned["v_straight"] + 0.1  # faster in bends than on straights
    plain = plain_strategy(header, structure.notes, structure.instructions)
    warnings = {p.instructions[0] if p.instructions else p.text: p.warnings for p in plain.points}
    (middle,) = warnings["stay in the middle"]
    assert middle.startswith("You asked “stay in the middle”, but from your drives it learned to "
                             "ignore steering back towards the middle (weight 0.00"), middle
    (curves,) = warnings["slow down before the curves"]
    assert "aim faster in sharp bends" in curves
    grass = next(w for p in plain.points for w in p.warnings if "grass" in p.text)
    assert grass.startswith("It was given this part so the car can drive") and \
        "opposite of steering back harder on the grass (weight -0.30)" in grass, grass
    for text in _plain_words(plain):
        assert not CODE_WORDS.search(text), text


def test_speeds_read_on_the_readout_and_above_100_as_full_speed(trained: tuple) -> None:
    artifact, structure = trained
    header = copy.deepcopy(artifact_header(artifact))
    header["learned_params"]["v_straight"] = 1.01
    plain = plain_strategy(header, structure.notes, structure.instructions)
    assert any(p.text.startswith("It aims for full speed on straights") for p in plain.points)
    assert speed(1.01) == "full speed" and speed(0.746) == "75" and speed(-0.001) == "0"


def test_an_unknown_structure_keeps_its_sentences_without_code_names() -> None:
    header = {"sections": {"description": "It keeps `w_mid` at {{w_mid}} (see [Connections])."},
              "learned_params": {"w_mid": -0.001}, "initial_params": {"w_mid": 0.3}}
    (point,) = plain_strategy(header).points
    assert point.text == "It keeps w mid at 0.00 (see the structure's plan).", point.text
    assert point.part == ""


def test_unusable_instructions_are_marked_with_a_reason_and_a_hint(trained: tuple) -> None:
    _, structure = trained
    record = {"instructions": structure.instructions, "unmapped": structure.unmapped}
    result = statuses([(1, "Stay in the  middle"), (2, "fly to the moon"), (3, "go faster")],
                      record)
    assert [item.status for item in result] == ["used", "unusable", "waiting"]
    assert result[1].reason.startswith("I could not use this one") and "steering" in result[1].hint
    assert same_text(" Fly to THE moon", "fly to the moon")


def test_the_header_reader_is_the_one_the_gateway_uses(trained: tuple) -> None:
    artifact, _ = trained
    (length,) = struct.unpack("<Q", artifact[:8])
    metadata = json.loads(artifact[8:8 + length])["__metadata__"]
    assert artifact_header(artifact)["kind"] == metadata["kind"] == "structured"


def test_instructions_that_only_set_the_speed_plan_are_said_next_to_it() -> None:
    notes = ['"slow down before turns" -> a target speed on straights and another near corners '
             '(by keyword rules).',
             '"go as fast as you can" -> go as fast as it can (by keyword rules).',
             '"desired speed is 70" -> hold a target speed, v_target = 0.7 (by keyword rules).']
    asked, _ = origins_by_part(notes, {"corner_speed", "throttle"})
    assert asked == {"corner_speed": ["slow down before turns", "go as fast as you can",
                                      "desired speed is 70"]}
    alone, _ = origins_by_part(notes[1:], {"target_speed", "throttle"})
    assert alone == {"target_speed": ["desired speed is 70", "go as fast as you can"]}
