"""Rendering the restructuring prompt from the text templates in ``prompts/``.

The prompt is a chat: the system prompt, then a worked example from another task (Lunar Lander)
as one user and one assistant turn, then the racecar task with the person's instructions. The
``[Features]`` section is rendered from the simulator's observation table
(``interpretrt.carracing.observation``) so the description is never typed twice. The
``feature_layer`` variant appends ``feature_layer.md`` to the task turn (only a feature layer for
the feature-engineered MLP is asked for). This module only renders text; it does not talk to any
LLM.
"""

from __future__ import annotations

import string
import textwrap
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

#: What the LLM is asked to write: the whole policy (`structure`) or only a feature layer for the
#: feature-engineered MLP (`feature_layer`, the paper's third variant).
VARIANTS = ("structure", "feature_layer")
#: The addendum appended to the task for each variant that has one.
VARIANT_ADDENDA = {"feature_layer": "feature_layer.md"}
NO_INSTRUCTIONS = "* (none given: design a sensible driving policy on your own)"

Message = dict[str, str]


def prompts_dir(override: Path | None = None) -> Path:
    """The folder holding the templates: ``override``, else the checkout's ``prompts/``."""
    if override is not None:
        return Path(override)
    # services/restructurer/interpretrt/restructurer/prompts.py -> the checkout root
    return Path(__file__).resolve().parents[4] / "prompts"


@lru_cache(maxsize=16)
def load_template(name: str, folder: Path | None = None) -> str:
    """The text of one template file; raises FileNotFoundError naming the folder searched."""
    path = prompts_dir(folder) / name
    if not path.is_file():
        raise FileNotFoundError(
            f"prompt template {name!r} not found in {path.parent}; set INTERPRET_LLM_PROMPTS_DIR "
            "to the folder holding the project's prompts/")
    return path.read_text(encoding="utf-8")


def render_instructions(instructions: Sequence[str]) -> str:
    """The bullet list for ``[High-Level Instruction]`` (one line per instruction)."""
    lines = [" ".join(text.split()) for text in instructions if text.strip()]
    if not lines:
        return NO_INSTRUCTIONS
    return "\n".join(f"* {line}" for line in lines)


def render_slot(slot: Any, indent: str = "   ") -> str:
    """One observation slot as a line of ``[Features]``: index, symbol, name, meaning, scale."""
    head = f"{indent}{slot.index}. {slot.symbol} ({slot.name})"
    parts = [slot.description.strip().rstrip(".")]
    if slot.unit:
        parts.append(f"unit: {slot.unit}")
    if slot.normalisation:
        parts.append(f"scale: {slot.normalisation}")
    line = f"{head}: " + "; ".join(p for p in parts if p) + "."
    return textwrap.fill(line, width=100, subsequent_indent=indent + "   ")


def feature_values() -> dict[str, str]:
    """The template values that come from the observation table."""
    from interpretrt.carracing import observation as obs

    tiles, indicators = list(obs.TILE_SLOTS), list(obs.INDICATOR_SLOTS)
    half = float(obs.TRACK_HALF_WIDTH)
    return {
        "n_tiles": str(_n_tiles(obs)),
        "n_tile_slots": str(len(tiles)),
        "n_indicator_slots": str(len(indicators)),
        "tile_slots": "\n".join(render_slot(s, indent="     ") for s in tiles),
        "indicator_slots": "\n".join(render_slot(s, indent="     ") for s in indicators),
        "track_half_width": f"{half:g}",
        "track_width": f"{2 * half:g}",
        "tile_spacing": f"{float(obs.TILE_SPACING):.3g}",
        "steer_lock": f"{float(obs.WHEEL_ANGLE_LIMIT):g}",
    }


def _n_tiles(obs: Any) -> int:
    # The table module may name the tile count; the contract fixes it at 8 otherwise.
    for name in ("N_TILES_AHEAD", "N_TILES"):
        if hasattr(obs, name):
            return int(getattr(obs, name))
    return 8


def render_task(instructions: Sequence[str], folder: Path | None = None) -> str:
    """The racecar task prompt with the instructions and the features filled in."""
    template = string.Template(load_template("racecar_task.md", folder))
    return template.substitute(instructions=render_instructions(instructions), **feature_values())


def render_addendum(variant: str, folder: Path | None = None) -> str:
    """The variant's addendum to the task ("" for the whole-policy `structure` variant)."""
    check_variant(variant)
    name = VARIANT_ADDENDA.get(variant)
    if name is None:
        return ""
    return string.Template(load_template(name, folder)).substitute(**feature_values())


def check_variant(variant: str) -> None:
    """Raise ValueError naming the allowed variants when ``variant`` is not one of them."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}; use one of {', '.join(VARIANTS)}")


def render_repair(error: str, folder: Path | None = None) -> str:
    """The user turn that asks the LLM to fix its previous reply."""
    return string.Template(load_template("repair.md", folder)).substitute(error=error.strip())


def build_messages(instructions: Sequence[str], folder: Path | None = None,
                   variant: str = "structure") -> list[Message]:
    """The whole chat for one restructure request, ready for a chat-completions endpoint.

    ``variant="feature_layer"`` appends the feature-layer addendum to the task turn; the system
    prompt and the worked example stay the same.
    """
    task = render_task(instructions, folder)
    addendum = render_addendum(variant, folder)
    if addendum:
        task = task.rstrip("\n") + "\n\n" + addendum
    return [
        {"role": "system", "content": load_template("system.md", folder)},
        {"role": "user", "content": load_template("example_lander_task.md", folder)},
        {"role": "assistant", "content": load_template("example_lander_model.md", folder)},
        {"role": "user", "content": task},
    ]
