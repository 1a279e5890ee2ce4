"""parse_reply: the four sections in every shape LLM replies come in."""

from __future__ import annotations

import pytest

from interpretrt.policy.errors import StructureParseError
from interpretrt.policy.structure import Structure, parse_reply, parse_source
from tests.policy.sample_code import LANE_KEEPER

FULL = f"""Sure! Here is the structure.

[Variables]
 * tiles (float32, shape=(B, 8, 7)) - input
 * steer (float32, shape=(B,))

[Structure Description]
It steers toward the centre and keeps {{{{v_straight|speed}}}} on straights.

[Connections]
 * steer (B,)
    - depends on near_x (positively correlated)
    - computed as w_x * near_x

[Code]
```py
{LANE_KEEPER}```

Let me know if you want changes.
"""


def test_full_reply_gives_all_sections() -> None:
    structure = parse_reply(FULL)
    assert structure.variables.startswith("* tiles")
    assert "{{v_straight|speed}}" in structure.description
    assert "positively correlated" in structure.connections
    assert structure.code.strip() == LANE_KEEPER.strip()
    assert structure.notes == []
    assert "Let me know" not in structure.code


@pytest.mark.parametrize("heading", ["**[Code]**", "### [Code]", "## **[Code]**", "[Code]:",
                                     "### Code", "**Code:**", "[ code ]"])
def test_decorated_code_headings(heading: str) -> None:
    text = FULL.replace("[Code]", heading)
    assert parse_reply(text).code.strip() == LANE_KEEPER.strip()


@pytest.mark.parametrize("fence", ["```", "```python", "``` py", "~~~python", "```Python3"])
def test_fences_with_or_without_a_language(fence: str) -> None:
    closing = "~~~" if fence.startswith("~") else "```"
    text = f"[Variables]\n* x\n\n[Code]\n{fence}\n{LANE_KEEPER}{closing}\n"
    assert parse_reply(text).code.strip() == LANE_KEEPER.strip()


def test_reordered_sections() -> None:
    text = (f"[Code]\n```python\n{LANE_KEEPER}```\n[Connections]\n* c\n[Variables]\n* v\n"
            "[Structure Description]\nd\n")
    structure = parse_reply(text)
    assert (structure.variables, structure.description, structure.connections) == ("* v", "d",
                                                                                   "* c")
    assert "class RacecarPolicy" in structure.code


def test_missing_sections_are_tolerated_with_notes() -> None:
    structure = parse_reply(f"[Code]\n```py\n{LANE_KEEPER}```")
    assert structure.variables == structure.description == structure.connections == ""
    assert len(structure.notes) == 3
    assert any("[Connections]" in note for note in structure.notes)


def test_code_without_a_code_heading_is_found_in_fences() -> None:
    text = f"[Variables]\n* x\nHere it is:\n```python\n{LANE_KEEPER}```\n"
    structure = parse_reply(text)
    assert "class RacecarPolicy" in structure.code
    assert any("no [Code] section" in note for note in structure.notes)


def test_unfenced_code_under_the_heading() -> None:
    structure = parse_reply(f"[Structure Description]\nd\n[Code]\n{LANE_KEEPER}")
    assert structure.code.strip() == LANE_KEEPER.strip()


def test_headings_inside_code_are_not_sections() -> None:
    code = LANE_KEEPER + "\n# [Variables] is a comment, not a heading\n"
    structure = parse_reply(f"[Variables]\n* v\n[Code]\n```py\n{code}```\n")
    assert structure.variables == "* v"
    assert "[Variables] is a comment" in structure.code


def test_whole_reply_in_a_markdown_fence() -> None:
    inner = FULL.replace("```py", "~~~py").replace("```\n", "~~~\n")
    structure = parse_reply(f"```markdown\n{inner}```")
    assert "class RacecarPolicy" in structure.code
    assert "positively correlated" in structure.connections


def test_text_after_the_heading_on_the_same_line() -> None:
    structure = parse_reply(f"[Structure Description] Keeps to the middle.\n[Code]\n{LANE_KEEPER}")
    assert structure.description == "Keeps to the middle."


@pytest.mark.parametrize("text", ["", "   ", "[Variables]\n* x\n[Structure Description]\nd",
                                  "just prose, no code at all", "[Code]\n\n"])
def test_no_code_is_a_readable_error(text: str) -> None:
    with pytest.raises(StructureParseError, match=r"\[Code\]"):
        parse_reply(text)


def test_round_trip_through_to_reply() -> None:
    structure = parse_reply(FULL)
    again = parse_reply(structure.to_reply())
    assert again.sections() == structure.sections()


def test_dict_round_trip_keeps_provenance() -> None:
    structure = Structure(code="x = 1\n", provider="offline", instructions=["stay centred"],
                          unmapped=["sing"], notes=["n"])
    assert Structure.from_dict(structure.to_dict()) == structure


def test_parse_source_takes_bare_code_or_a_reply() -> None:
    assert parse_source(LANE_KEEPER).code.strip() == LANE_KEEPER.strip()
    assert parse_source(FULL).connections
