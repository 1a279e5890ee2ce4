"""The strategy summary: learned constants filled in, sign flips reported in plain words."""

from __future__ import annotations

import math

import pytest

from interpretrt.policy.summary import find_sign_flips, intended_signs, summarize

CONNECTIONS = """
 * raw_steer (B,)
    - depends on mean_tile_x (positively correlated), mean_tile_theta (negatively correlated)
    - computed as w_x * mean_tile_x + w_theta * mean_tile_theta + w_head * current_heading
    - no bias (zero inputs -> zero steer)
    - w_head negative (-0.2)
 * damping (B,)
    - w_damp initialized negative (-0.3)
"""


def test_placeholders_are_filled() -> None:
    summary = summarize(
        "A desired speed of {{v_corner|speed}} near sharp corners and {{v_straight|speed}} "
        "otherwise; steering gain {{w_x}} ({{w_x|raw}}).",
        {"v_corner": 0.312, "v_straight": [0.776], "w_x": 0.4567},
    )
    assert summary.text == ("A desired speed of 31 near sharp corners and 78 otherwise; "
                            "steering gain 0.46 (0.46).")
    assert summary.notes == [] and summary.constants["v_straight"] == 0.776


def test_unknown_names_and_filters_are_noted() -> None:
    summary = summarize("{{nothing}} and {{w|loud}}", {"w": 1.0})
    assert summary.text == "nothing(?) and 1.00"
    assert len(summary.notes) == 2


def test_without_placeholders_a_constants_list_is_appended() -> None:
    summary = summarize("It keeps to the middle.", {"w_x": 0.5, "target_speed": 0.62,
                                                    "gains": [[0.1, 0.2]]})
    assert summary.text.startswith("It keeps to the middle.\n\nLearned constants:")
    assert "  - target_speed = 0.62 (speed 62)" in summary.text
    assert "  - gains = [0.10, 0.20]" in summary.text


def test_intents_from_connections() -> None:
    intents = intended_signs(CONNECTIONS, ["w_x", "w_theta", "w_head", "w_damp", "other"])
    assert {name: sign for name, (sign, _) in intents.items()} == {
        "w_x": 1, "w_theta": -1, "w_head": -1, "w_damp": -1}


def test_a_flipped_weight_is_reported_in_plain_words() -> None:
    learned = {"w_x": 0.4, "w_theta": -0.1, "w_head": -0.2, "w_damp": 0.12}
    flips = find_sign_flips(learned, CONNECTIONS)
    assert [flip.name for flip in flips] == ["w_damp"]
    message = flips[0].message
    assert "`w_damp` was meant to be negative" in message and "+0.12" in message
    assert "wobble" in message


def test_without_intent_the_starting_sign_is_the_intent() -> None:
    flips = find_sign_flips({"k": -0.3, "j": 0.2, "tiny": -0.0001}, "",
                            {"k": 0.5, "j": 0.1, "tiny": 0.2})
    assert [flip.name for flip in flips] == ["k"]
    assert "it started at +0.50" in flips[0].message


def test_summary_carries_the_flips() -> None:
    summary = summarize("Steers.", {"w_x": -0.2}, CONNECTIONS)
    assert [flip.name for flip in summary.sign_flips] == ["w_x"]


def test_a_feature_mlp_summary_speaks_of_its_feature_layer_only() -> None:
    from types import SimpleNamespace

    from interpretrt.policy.summary import summarize_artifact

    artifact = SimpleNamespace(
        kind="feature_mlp",
        sections={"description": "Corners start {{corner_distance}} ahead.", "connections": ""},
        learned_params={"features.corner_distance": 0.42, "mlp.0.weight": [[0.1, 0.2]]},
        initial_params={"features.corner_distance": 0.3, "mlp.0.weight": [[0.0, 0.0]]},
    )
    summary = summarize_artifact(artifact)
    assert summary.text == "Corners start 0.42 ahead."
    assert set(summary.constants) == {"corner_distance"}


def test_a_weight_trained_to_nothing_is_named_with_its_sentence() -> None:
    description = ("It keeps to the road. On top of that it steers back to the centre line "
                   "({{w_offset}} per unit of offset). It looks ahead ({{w_aim}}).")
    summary = summarize(description, {"w_offset": 0.0004, "w_aim": 0.39, "tiny": 0.0},
                        "", {"w_offset": 0.1, "w_aim": 0.4, "tiny": 0.01})
    assert len(summary.notes) == 1
    note = summary.notes[0]
    assert note.startswith("`w_offset` shrank from 0.10 to 0.00 in training")
    assert "“On top of that it steers back to the centre line (0.00 per unit of offset).”" in note
    assert "It looks ahead" not in note  # only the sentence that weight belongs to


def test_a_flipped_weight_is_not_also_called_faded() -> None:
    summary = summarize("Damps ({{w_damp}}).", {"w_damp": 0.005}, CONNECTIONS, {"w_damp": -0.3})
    assert [flip.name for flip in summary.sign_flips] == ["w_damp"] and summary.notes == []


def test_a_target_above_the_speed_reading_reads_full_speed() -> None:
    summary = summarize("It aims for {{v_straight|speed}} on the straight, {{v_corner|speed}} "
                        "in bends.", {"v_straight": 1.28, "v_corner": 0.52})
    assert summary.text == ("It aims for full speed (target 128; the speed reading stops at 100) "
                            "on the straight, 52 in bends.")
    assert summarize("{{w}}", {"w": -0.001}).text == "0.00"


def test_the_quoted_sentence_shows_a_flipped_neighbour_by_its_value() -> None:
    summary = summarize("It damps ({{w_damp}}) and centres ({{w_offset}}).",
                        {"w_damp": 0.12, "w_offset": 0.001}, CONNECTIONS,
                        {"w_damp": -0.3, "w_offset": 0.1})
    assert [flip.name for flip in summary.sign_flips] == ["w_damp"]
    assert len(summary.notes) == 1 and "“It damps (0.12) and centres (0.00).”" in summary.notes[0]


# A structure whose heading weight and aim width enter only through abs() and whose damping
# enters only through softplus: their stored signs do nothing, so none of them can be "flipped".
SIGN_FREE_CODE = """
import torch
from torch import nn


class RacecarPolicy(nn.Module):
    def __init__(self):
        super().__init__()
        self.w_heading = nn.Parameter(torch.tensor(-0.1))
        self.look_width = nn.Parameter(torch.tensor(0.05))
        self.w_damp = nn.Parameter(torch.tensor(-3.0))
        self.w_x = nn.Parameter(torch.tensor(0.4))

    def forward(self, tiles, indicators):
        width = torch.abs(self.look_width)
        closeness = -torch.abs(tiles[:, :, 5] - 0.3) / width
        aim = (torch.softmax(closeness, dim=1) * tiles[:, :, 0]).sum(dim=1)
        steer = (self.w_x * aim - torch.abs(self.w_heading) * tiles[:, 0, 4]
                 + nn.functional.softplus(self.w_damp) * indicators[:, 2])
        return torch.stack([steer, steer * 0.0, steer * 0.0], dim=1)
"""
SIGN_FREE_CONNECTIONS = """
 * closeness (B, 8)
    - computed as -|dist - 0.3| / |look_width|
 * steer (B,)
    - depends on aim (positively correlated), theta (negatively correlated)
    - computed as w_x * aim - |w_heading| * theta + softplus(w_damp) * yaw_rate
    - w_heading initialised negative (-0.1), w_damp so that softplus(w_damp) is 0.05
"""


def test_weights_inside_abs_or_softplus_are_never_reported_as_flipped() -> None:
    initial = {"w_heading": -0.1, "look_width": 0.05, "w_damp": -3.0, "w_x": 0.4}
    # training moved the stored values of the sign-free weights across zero, and w_x too
    learned = {"w_heading": 0.25, "look_width": -0.12, "w_damp": 0.4, "w_x": -0.3}
    for code in (SIGN_FREE_CODE, None):  # from the code, and from the [Connections] text alone
        summary = summarize("Heading {{w_heading}}, width {{look_width}}, damping {{w_damp}}.",
                            learned, SIGN_FREE_CONNECTIONS, initial, code=code)
        assert [flip.name for flip in summary.sign_flips] == ["w_x"], code
    # with the code, every weight read through abs() is shown by the size it acts with
    summary = summarize("Heading {{w_heading}}, width {{look_width}}, damping {{w_damp}}.",
                        learned, "", initial, code=SIGN_FREE_CODE)
    assert summary.text == "Heading 0.25, width 0.12, damping 0.91."
    assert summary.constants["w_damp"] == pytest.approx(math.log1p(math.exp(0.4)))


def test_a_softplus_weight_that_faded_is_named_by_the_value_it_acts_with() -> None:
    # stored -3.2 -> -6.0 is softplus 0.040 -> 0.0025: switched off, although the stored value
    # grew in size
    summary = summarize("It centres ({{w_offset}} per unit of offset).", {"w_offset": -6.0},
                        " - computed as softplus(w_offset) * near_x", {"w_offset": -3.2})
    assert summary.sign_flips == [] and len(summary.notes) == 1
    assert summary.notes[0].startswith("`w_offset` shrank from 0.04 to 0.00 in training")
    assert summary.text == "It centres (0.00 per unit of offset)."
