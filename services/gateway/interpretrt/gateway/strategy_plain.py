"""The strategy in plain language: one point per part of the structure, in the instructions' words.

`interpretrt.policy.summary` fills the structure's own description with its learned constants;
that text is exact but written for engineers ("pure pursuit", "0.67 of squared speed shed per
track unit"). This module says the same for a layperson, part by part, next to the instruction
each part came from, and says in words when training made a part fade away or point against
what it was meant to do. The technical form stays available (`technical` on each point).
What the trainer found after training (the learned-values check's flags, and what fine-tuning in
the simulator changed: "it learned to take bends faster: corner speed 35 -> 48") are general
notes, in the words the trainer stored in the artefact.

The parts are those of the offline restructurer's concept library, recognised by their parameter
names (an LLM structure written to the same prompt uses them too); a structure whose parameters
are unknown gets its description's sentences with code names and markdown taken out. Pure text
work on the artefact's header: no torch, nothing is run.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from interpretrt.policy.param_forms import is_sign_free
from interpretrt.policy.summary import (
    FADED_MIN_START,
    FADED_SHARE,
    effective_params,
    fill_placeholders,
    find_sign_flips,
    sign_forms,
)

ROAD_WIDTH = 0.4  # track units: distances are said in road widths, which a driver can picture
_PLACEHOLDER = re.compile(r"\{\{\s*([A-Za-z_]\w*)")
Values = Mapping[str, float]


@dataclass(frozen=True)
class Part:
    """One concept of the library: what it is called in the restructurer's notes, its parameters
    (the first one identifies it), how it reads, and how each of its weights is named."""

    key: str
    title: str  # concept_title in interpretrt.restructurer.concepts, as the notes write it
    params: tuple[str, ...]
    says: Callable[[Values], str]
    asked: str  # what the instruction asked for, to start a warning: "stay in the middle"
    weights: Mapping[str, str] = field(default_factory=dict)  # name -> what it does, in words


def speed(value: float) -> str:
    """A speed on the 0-100 readout; a target above 100 is "full speed" (the reading stops)."""
    return "full speed" if value > 1.0 else f"{max(0, round(value * 100))}"


def number(value: float) -> str:
    """Two decimals, never "-0.00"."""
    return f"{0.0 if abs(value) < 0.005 else value:.2f}"


def _widths(distance: float) -> str:
    widths = max(0.0, distance) / ROAD_WIDTH
    return f"{widths:.1f} road width{'' if round(widths, 1) == 1.0 else 's'}"


def _looks(v: Values) -> str:
    base, per = v.get("look_base", 0.3), v.get("look_per_speed", 0.0)
    return (f"How far ahead it looks: about {_widths(base)} ahead when standing still and "
            f"{_widths(base + per)} at full speed. It steers towards that point on the road, "
            "turns with the direction of the road just in front of it and calms its own "
            "turning so it does not wobble.")


def _braking(v: Values, straight: float) -> str:
    corner, reach = v.get("v_corner", 0.45), v.get("w_reach", 0.0)
    top = min(straight, 1.0)
    text = (f"How much it slows before bends: down to {speed(corner)} in the sharpest bend, "
            "less in gentler ones")
    if reach > 1e-6 and top > corner:
        text += f", and it starts braking about {_widths((top ** 2 - corner ** 2) / reach)} "
        text += "before a sharp bend"
    return text + "."


def _corner_plan(v: Values) -> str:
    straight = v.get("v_straight", 0.8)
    return f"It aims for {speed(straight)} on straights. " + _braking(v, straight)


def _target_plan(v: Values) -> str:
    target = v.get("v_target", 0.7)
    return f"It aims for a speed of {speed(target)}. " + _braking(v, target)


def _grass(v: Values) -> str:
    slow = speed(v.get("v_grass", 0.3))
    return ("When its wheels leave the road it steers back harder. On the grass, or turned far "
            f"away from the road, it slows to {slow} until it is back; it never aims slower than "
            f"{slow}, so it never stands still.")


def _smooth(v: Values) -> str:
    share = round(100 * v.get("steer_limit", 0.32) / 0.4)
    return (f"It steers smoothly: it never turns the wheels more than {share}% of the way to "
            "full lock.")


def _throttle(v: Values) -> str:
    return ("It presses the gas when it is slower than the speed it aims for (fully when "
            f"{speed(v.get('gas_gap', 0.1))} below it) and brakes when it is faster; it eases off "
            "the gas while steering.")


PARTS: tuple[Part, ...] = (
    Part("centre_line", "follow the centre line", ("w_offset",),
         lambda v: "It steers back towards the middle of the road when it drifts to one side.",
         "stay in the middle", {"w_offset": "steering back towards the middle"}),
    Part("align_heading", "align with the road ahead",
         ("w_aim", "look_base", "look_per_speed", "look_width", "w_heading", "w_damp"), _looks,
         "follow the road ahead",
         {"w_aim": "steering towards the point it looks at",
          "look_per_speed": "looking further ahead when it goes faster",
          "w_heading": "turning with the direction of the road",
          "w_damp": "calming its own turning"}),
    Part("look_ahead", "look further ahead at speed", ("w_lookahead",),
         lambda v: "The faster it goes, the more it also steers towards where the road goes "
                   "further ahead.",
         "look further ahead when fast",
         {"w_lookahead": "steering towards the road further ahead"}),
    Part("grass_recovery", "recover from the grass", ("w_grass", "v_grass", "turn_tol"), _grass,
         "get back onto the road", {"w_grass": "steering back harder on the grass"}),
    Part("smooth_steering", "steer smoothly", ("steer_limit",), _smooth, "steer smoothly"),
    Part("corner_speed", "a target speed on straights and another near corners",
         ("v_straight", "v_corner", "w_reach"), _corner_plan, "slow down before bends",
         {"w_reach": "braking early enough for bends"}),
    Part("target_speed", "hold a target speed", ("v_target", "v_corner", "w_reach"),
         _target_plan, "hold a speed", {"w_reach": "braking early enough for bends"}),
    Part("speed_cap", "cap the speed", ("v_cap",),
         lambda v: f"It never goes faster than {speed(v.get('v_cap', 0.6))}, the limit you gave.",
         "keep under a speed limit"),
    Part("brake_before_corners", "brake before sharp corners", ("w_corner_brake",),
         lambda v: "Before a sharp corner (a red-and-white kerb ahead) it brakes extra when it "
                   f"is faster than {speed(v.get('v_corner', 0.45))}.",
         "brake before sharp corners",
         {"w_corner_brake": "braking extra before sharp corners"}),
    Part("throttle", "", ("gas_gap", "w_traction", "brake_gap", "brake_limit"), _throttle,
         "use the pedals", {"w_traction": "easing off the gas while steering"}),
)
_BY_TITLE = {part.title: part.key for part in PARTS if part.title}
#: Concepts that add no part of their own but set the numbers of the speed plan (the straight
#: speed of "a target speed on straights and another near corners", or the held target).
_SPEED_PLAN_TITLES = {"go as fast as it can": "go_fast"}


@dataclass(frozen=True)
class PlainPoint:
    """One part of the strategy: the plain sentence, its technical form, where it came from."""

    text: str
    technical: str
    instructions: list[str]
    origin: str  # "instruction", "added" (so the car can drive) or "default"
    warnings: list[str]
    #: The library part it describes ("centre_line", ...; "" for a structure this page does not
    #: know): the strategy page groups the diagram's boxes by it.
    part: str = ""


@dataclass(frozen=True)
class PlainStrategy:
    points: list[PlainPoint]
    warnings: list[str]  # plain words, not tied to one part


def parse_origins(notes: Sequence[str]) -> tuple[dict[str, list[str]], set[str]]:
    """(concept key -> the instructions that asked for it, keys added so the car can drive),
    read from the offline restructurer's notes ('"stay in the middle" -> follow the centre
    line (by keyword rules).', 'Added so the car can drive: recover from the grass.')."""
    asked: dict[str, list[str]] = {}
    added: set[str] = set()
    for note in notes:
        match = re.match(r'^"(?P<text>.*)" -> (?P<titles>.*) \(by [^()]*(?:\([^()]*\))?\)\.$',
                         note)
        if match:
            for title in match.group("titles").split(", "):
                key = _BY_TITLE.get(title.strip()) or _SPEED_PLAN_TITLES.get(title.strip())
                if key:
                    asked.setdefault(key, []).append(match.group("text"))
            continue
        added_match = re.match(r"^Added so the car can drive: (?P<title>.*)\.$", note)
        if added_match and added_match.group("title") in _BY_TITLE:
            added.add(_BY_TITLE[added_match.group("title")])
    return asked, added


def origins_by_part(notes: Sequence[str], present: set[str]) -> tuple[dict[str, list[str]],
                                                                   set[str]]:
    """`parse_origins`, with the instructions that only set the speed plan's numbers ("go as fast
    as you can", "desired speed is 70" next to a corner plan) given to the speed plan present,
    so each instruction is said next to the part it changed."""
    asked, added = parse_origins(notes)
    plan = "corner_speed" if "corner_speed" in present else "target_speed"
    for key in ("go_fast", "target_speed" if plan == "corner_speed" else "corner_speed"):
        if key in present and key != "go_fast":
            continue
        for text in asked.pop(key, []):
            if text not in asked.setdefault(plan, []):
                asked[plan].append(text)
    return asked, added


def without_code(text: str) -> str:
    """A sentence with markdown and section names taken out (for structures we do not know)."""
    text = re.sub(r"`([^`]*)`", lambda m: m.group(1).replace("_", " "), text)
    text = text.replace("[Connections]", "the structure's plan")
    return re.sub(r"\*\*|__", "", text)


def _scalars(params: Mapping[str, Any]) -> dict[str, float]:
    out: dict[str, float] = {}
    for name, value in params.items():
        while isinstance(value, list) and len(value) == 1:
            value = value[0]
        if isinstance(value, int | float):
            out[name] = float(value)
    return out


def _technical_lines(description: str, learned: Mapping[str, Any]) -> dict[str, str]:
    """Concept key -> its sentences of the description, filled in (the one-click form)."""
    out: dict[str, str] = {}
    for line in description.splitlines():
        names = set(_PLACEHOLDER.findall(line))
        for part in PARTS:
            if names & set(part.params) and part.key not in out:
                out[part.key] = fill_placeholders(line.strip(), dict(learned))[0]
                break
    return out


def _lead(part: Part, instructions: list[str]) -> str:
    if instructions:
        return f"You asked “{instructions[0].rstrip('.!')}”"
    return f"It was given this part so the car can drive ({part.asked})"


def plain_strategy(header: Mapping[str, Any], notes: Sequence[str] = (),
                   instructions: Sequence[str] = ()) -> PlainStrategy:
    """The plain-language strategy of an artefact header (`strategy_text.artifact_header`)."""
    sections = header.get("sections") or {}
    description = str(sections.get("description", ""))
    connections = str(sections.get("connections", ""))
    raw_learned, raw_initial = header.get("learned_params") or {}, header.get("initial_params")
    forms = sign_forms({**(raw_initial or {}), **raw_learned}, connections,
                       str(header.get("code") or "") or None)
    # the values the structure computes with: softplus(-3.2) is 0.04, not -3.2
    learned = effective_params(raw_learned, forms)
    initial = effective_params(raw_initial, forms) if raw_initial else {}
    values, starts = _scalars(learned), _scalars(initial)
    present = {part.key for part in PARTS if part.params[0] in values}
    asked, added = origins_by_part(notes, present)
    used = set(instructions)
    asked = {key: [t for t in texts if not used or t in used] for key, texts in asked.items()}
    technical = _technical_lines(description, learned)
    sign_free = frozenset(name for name, form in forms.items() if is_sign_free(form))
    flips = {flip.name: flip for flip in find_sign_flips(learned, connections, initial, sign_free)}
    points: list[PlainPoint] = []
    known: set[str] = set()
    for part in PARTS:
        if part.params[0] not in values:
            continue
        known.update(part.params)
        mine = asked.get(part.key, [])
        origin = "instruction" if mine else "added" if part.key in added else "default"
        points.append(PlainPoint(
            text=part.says(values), technical=without_code(technical.get(part.key, "")),
            instructions=mine, origin=origin,
            warnings=_part_warnings(part, mine, values, starts, flips), part=part.key))
    # what the trainer's drives found training broke (policy/learned_check.py), in its words
    checked = [str(text) for text in
               (sections.get("learned_check") or {}).get("messages", [])[:8]]
    # what fine-tuning in the simulator changed (InterPReT+, policy/finetune.py), in its words
    checked += [str(text) for text in (sections.get("finetune") or {}).get("messages", [])[:8]]
    if not points:
        return PlainStrategy(_unknown_points(description, learned), checked)
    unknown = sorted(set(values) - known - {"steer_lock"})
    general = [f"It also has {len(unknown)} learned number"
               f"{'s' if len(unknown) > 1 else ''} this page cannot put into words."] if (
        unknown) else []
    return PlainStrategy(points, checked + general)


def _part_warnings(part: Part, mine: list[str], values: Values, starts: Values,
                   flips: Mapping[str, Any]) -> list[str]:
    """Weights of one part that faded to about nothing or turned against their intent."""
    out: list[str] = []
    for name, what in part.weights.items():
        if name not in values:
            continue
        after, before = values[name], starts.get(name)
        if name in flips:
            out.append(f"{_lead(part, mine)}, but from your drives it learned the opposite of "
                       f"{what} (weight {number(after)}): this part now pushes the wrong way, "
                       "which can make the car wobble or drift.")
        elif before is not None and abs(before) >= FADED_MIN_START and (
                abs(after) < FADED_SHARE * abs(before)):
            out.append(f"{_lead(part, mine)}, but from your drives it learned to ignore "
                       f"{what} (weight {number(after)}, it started at {number(before)}).")
    straight = values.get("v_straight", values.get("v_target"))
    corner = values.get("v_corner")
    if part.params[0] in ("v_straight", "v_target") and straight is not None and (
            corner is not None and corner > straight + 0.005):
        out.append(f"{_lead(part, mine)}, but from your drives it learned to aim faster in "
                   f"sharp bends ({speed(corner)}) than on straights ({speed(straight)}).")
    return out


def _unknown_points(description: str, learned: Mapping[str, Any]) -> list[PlainPoint]:
    """A structure this page does not know: its own sentences, without code names."""
    text = fill_placeholders(description, dict(learned))[0]
    return [PlainPoint(text=without_code(line.strip()), technical=without_code(line.strip()),
                       instructions=[], origin="default", warnings=[])
            for line in text.splitlines() if line.strip()]
