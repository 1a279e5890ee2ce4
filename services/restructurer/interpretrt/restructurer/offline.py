"""The offline restructurer: instructions to a structured policy with no network and no LLM.

Each instruction is matched to concepts of the driving library (`matching`), the concepts pick
their blocks (`components`), and the blocks are composed into the four sections with real code.
What the person did not ask for but a car needs to drive (steering towards the road, a speed to
hold) is filled in and said so in `notes`. An instruction that maps to nothing is listed by its
text in `Structure.unmapped`, never dropped silently. With no instructions at all the result is
the fixed structure (the paper's "no instruction" ablation).
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from interpretrt.policy.structure import Structure
from interpretrt.restructurer import components as comp
from interpretrt.restructurer.matching import Match, concept_title, match_instructions

PROVIDER = "offline"
MODEL = "concept-library-1"
#: The concepts of the fixed structure, used when there are no instructions.
FIXED_CONCEPTS = ("centre_line", "align_heading", "grass_recovery", "corner_speed")
_STEER_ORDER = ("align_heading", "centre_line", "look_ahead", "grass_recovery")
_INDENT = " " * 8


@dataclass
class Plan:
    """The concepts a structure is built from, the numbers that set them, and the fill-ins."""

    concepts: list[str]
    numbers: dict[str, float]
    filled_in: list[str]
    notes: list[str] = field(default_factory=list)


def plan(matches: Sequence[Match], fixed: bool) -> Plan:
    """Which concepts to compose: the matched ones plus what a car needs to drive at all."""
    if fixed:
        return Plan(concepts=list(FIXED_CONCEPTS), numbers={}, filled_in=[])
    asked: list[str] = []
    numbers: dict[str, float] = {}
    for match in matches:
        for key in match.concepts:
            if key not in asked:
                asked.append(key)
        for name, value in match.numbers.items():
            numbers.setdefault(name, value)
    chosen = list(asked)
    filled: list[str] = []
    # Steering towards and along the road, and getting back onto it, is what every structure
    # needs to stay on it: trained on imperfect demonstrations, a structure without the grass
    # recovery left the road two to three times as long (see docs/restructuring.md).
    for key in ("centre_line", "align_heading", "grass_recovery"):
        if key not in chosen:
            chosen.append(key)
            filled.append(key)
    # Braking before corners needs a corner speed to brake towards.
    corner_needed = "brake_before_corners" in chosen or "v_corner" in numbers or (
        "v_straight" in numbers)
    if corner_needed and "corner_speed" not in chosen:
        chosen.append("corner_speed")
        filled.append("corner_speed")
    if "corner_speed" not in chosen and "target_speed" not in chosen:
        chosen.append("corner_speed")
        filled.append("corner_speed")
    return Plan(concepts=chosen, numbers=numbers, filled_in=filled, notes=_conflicts(numbers))


def _conflicts(numbers: dict[str, float]) -> list[str]:
    """Notes on stated speeds that contradict each other (the cap wins)."""
    cap = numbers.get("v_cap")
    if cap is None:
        return []
    return [f"A stated speed of {round(value * 100)} is above the stated limit of "
            f"{round(cap * 100)}; the limit wins." for name, value in numbers.items()
            if name != "v_cap" and value > cap]


def build_blocks(p: Plan) -> list[comp.Block]:
    """The blocks of a plan, steering first, then the speed target, then the pedals."""
    keys = set(p.concepts)
    fast = "go_fast" in keys
    smooth = "smooth_steering" in keys
    blocks = []
    for key in _STEER_ORDER:
        if key == "align_heading" and key in keys:
            blocks.append(comp.align_heading(comp.W_DAMP_SMOOTH if smooth else comp.W_DAMP))
        elif key in keys:
            blocks.append(getattr(comp, key)())
    if smooth:
        blocks.append(comp.smooth_steering())
    blocks.append(comp.wheel_lock())
    default_straight = comp.V_STRAIGHT_FAST if fast else comp.V_STRAIGHT
    cap = p.numbers.get("v_cap", comp.V_CAP) if "speed_cap" in keys else 1.0
    # Under a cap the targets start at or below it (a stated "70" under "never above 50" becomes
    # 50, see `plan`), so they still learn from the demonstrations instead of hiding behind it.
    if "corner_speed" in keys:
        v_straight = min(p.numbers.get("v_straight", p.numbers.get("v_target", default_straight)),
                         cap)
        v_corner = min(p.numbers.get("v_corner", comp.V_CORNER), v_straight)
        blocks.append(comp.corner_speed(v_straight, v_corner))
    else:
        default_target = comp.V_STRAIGHT_FAST if fast else comp.V_TARGET
        blocks.append(comp.target_speed(min(p.numbers.get("v_target", default_target), cap)))
    if fast:
        blocks.append(comp.go_fast())
    if "speed_cap" in keys:
        blocks.append(comp.speed_cap(p.numbers.get("v_cap", comp.V_CAP)))
    blocks.append(comp.throttle("brake_before_corners" in keys))
    return blocks


def _uses_border(blocks: Sequence[comp.Block]) -> bool:
    """Whether any block reads the tiles' corner flags (only the braking before corners does)."""
    return any("border" in line for block in blocks for line in block.lines)


def compose_code(blocks: Sequence[comp.Block]) -> str:
    """The RacecarPolicy source for a list of blocks."""
    keys = {b.concept for b in blocks}
    init = ["        super().__init__()"]
    for block in blocks:
        for param in block.params:
            intent = f" ({param.correlation} correlated)" if param.correlation else ""
            init.append(f"{_INDENT}# {param.meaning}{intent}")
            grad = ", requires_grad=False" if param.fixed else ""
            if param.magnitude:
                init.append(f"{_INDENT}# a magnitude: forward uses softplus(self.{param.name}), "
                            f"{param.init:g} at the start")
            init.append(f"{_INDENT}self.{param.name} = "
                        f"nn.Parameter(torch.tensor({round(param.stored, 6)!r}){grad})")
    body = ["x = tiles[:, :, 0]", "y = tiles[:, :, 1]", "kappa = tiles[:, :, 3]",
            "theta = tiles[:, :, 4]", "dist = tiles[:, :, 5]"]
    if _uses_border(blocks):
        body.append("border = tiles[:, :, 6]")
    body += ["speed = indicators[:, 0]", "yaw_rate = indicators[:, 2]",
             "off_road = indicators[:, 5]", "turn_ahead = indicators[:, 6]", "near_x = x[:, 0]"]
    magnitudes = [param.name for block in blocks for param in block.params if param.magnitude]
    if magnitudes:
        # softplus, not abs: positive whatever the stored value, with a gradient everywhere, so
        # a weight trained towards 0 can still come back
        body += ["", "# magnitudes (softplus keeps each positive and learning)"]
        body += [f"{name} = nn.functional.softplus(self.{name})" for name in magnitudes]
    body.append("")
    body.append("# steering")
    steer_terms = []
    for block in blocks:
        if block.stage == "steer":
            body.extend(block.lines)
            if block.steer_term:
                steer_terms.append(block.steer_term)
    body.append("raw_steer = " + " + ".join(steer_terms))
    if "smooth_steering" in keys:
        body.append("upper_steer = torch.minimum(raw_steer, self.steer_limit)")
        body.append("raw_steer_limited = torch.maximum(upper_steer, -self.steer_limit)")
        raw = "raw_steer_limited"
    else:
        raw = "raw_steer"
    # the steer action is a wheel angle in radians: nothing beyond the lock turns the wheels
    body.append(f"steer = torch.maximum(torch.minimum({raw}, self.steer_lock), -self.steer_lock)")
    body.append("")
    body.append("# speed")
    current = "target_speed"
    for block in blocks:
        if block.stage == "target":
            body.extend(block.lines)
    if "speed_cap" in keys:
        current = "capped_speed"
    if "grass_recovery" in keys:
        body.extend(comp.recovery_target(current))
    else:
        body.append(f"goal_speed = {current}")
    for block in blocks:
        if block.stage == "throttle":
            body.extend(block.lines)
    body.append("gas = torch.clamp(gas_raw, 0.0, 1.0)")
    body.append("brake = torch.clamp(brake_raw, 0.0, 1.0)")
    body.append("return torch.stack([steer, gas, brake], dim=1)")
    forward = [f"{_INDENT}{line}" if line else "" for line in body]
    return "\n".join([
        "import torch",
        "from torch import nn",
        "",
        "",
        "class RacecarPolicy(nn.Module):",
        "    def __init__(self):",
        *init,
        "",
        "    def forward(self, tiles, indicators):",
        "        # tiles: (B, 8, 7), indicators: (B, 7) -> actions (B, 3) [steer, gas, brake]",
        *forward,
    ]) + "\n"


def compose_sections(blocks: Sequence[comp.Block]) -> dict[str, str]:
    """The four sections for a list of blocks."""
    variables = [" * tiles (float32, shape=(B, 8, 7)): input, the 8 tiles ahead",
                 " * indicators (float32, shape=(B, 7)): input, the car's own state",
                 " * x, y, kappa, theta, dist (float32, shape=(B, 8)): each tile centre's "
                 "position in the car's frame (x positive: to the right; y positive: ahead), "
                 "road curvature, relative heading and distance"]
    if _uses_border(blocks):
        variables.append(" * border (float32, shape=(B, 8)): 1 where a tile is a sharp corner")
    variables += [" * speed (float32, shape=(B,)): speed / 100",
                  " * yaw_rate (float32, shape=(B,)): the car's angular velocity (positive: "
                  "turning left)",
                  " * off_road (float32, shape=(B,)): share of the wheels on the grass",
                  " * turn_ahead (float32, shape=(B,)): heading change of the road beyond "
                  "the 8 tiles (positive: left)",
                  " * near_x (float32, shape=(B,)): lateral offset from the nearest tile's "
                  "centre (positive: the car is left of the centre line)"]
    for block in blocks:
        variables.extend(block.variables)
    variables += [" * raw_steer (float32, shape=(B,)): the sum of the steering terms",
                  " * goal_speed (float32, shape=(B,)): the speed the pedals work towards",
                  " * action (float32, shape=(B, 3)): [steer, gas, brake], clipped to range "
                  "(steer in radians of wheel angle, at most the lock)"]
    steer = [b.description for b in blocks if b.stage == "steer" and b.description]
    speed = [b.description for b in blocks if b.stage != "steer" and b.description]
    description = "\n".join([
        "The policy reads where the tiles ahead lie, how they bend and the car's speed and "
        "turning.",
        *steer,
        *speed,
    ])
    steer_terms = [t for b in blocks if b.steer_term for t in b.steer_term.split(" + ")]
    # the blocks that add terms come before their sum, the limits on the sum after it
    connections = [c for b in blocks if b.stage == "steer" and b.steer_term
                   for c in b.connections]
    limits = [c for b in blocks if b.stage == "steer" and not b.steer_term for c in b.connections]
    connections.append(" * raw_steer (float32, shape=(B,))\n"
                       f"    - depends on {', '.join(steer_terms)} (all positively correlated)\n"
                       f"    - computed as their sum ({' + '.join(steer_terms)}), no bias "
                       "(nothing to correct means no steering)")
    connections += limits
    connections += [c for b in blocks if b.stage != "steer" for c in b.connections]
    connections.append(" * action (float32, shape=(B, 3))\n"
                       "    - torch.stack of [steer (a wheel angle in radians, within the lock), "
                       "gas and brake clipped to [0, 1]]")
    return {"variables": "\n".join(variables), "description": description,
            "connections": "\n".join(connections)}


class OfflineRestructurer:
    """Instructions to a `Structure` from the built-in concept library (no network)."""

    provider = PROVIDER
    model = MODEL

    def __init__(self, use_embedding: bool = True) -> None:
        self.use_embedding = use_embedding

    def match(self, instructions: Sequence[str]) -> list[Match]:
        return match_instructions(instructions, use_embedding=self.use_embedding)

    def restructure(self, instructions: Sequence[str]) -> Structure:
        texts = [t for t in instructions if t.strip()]
        matches = self.match(texts)
        p = plan(matches, fixed=not texts)
        blocks = build_blocks(p)
        sections = compose_sections(blocks)
        notes = [_match_note(m) for m in matches]
        if not texts:
            notes.append("No instructions: this is the fixed structure ("
                         + ", ".join(concept_title(k) for k in FIXED_CONCEPTS) + ").")
        for key in p.filled_in:
            notes.append(f"Added so the car can drive: {concept_title(key)}.")
        notes.extend(p.notes)
        return Structure(
            variables=sections["variables"],
            description=sections["description"],
            connections=sections["connections"],
            code=compose_code(blocks),
            provider=PROVIDER,
            model=MODEL,
            instructions=list(texts),
            unmapped=[m.instruction for m in matches if not m.mapped],
            notes=notes,
        )


@lru_cache(maxsize=1)
def library_version() -> str:
    """A fingerprint of the library's source: cached offline results die with a library change."""
    digest = hashlib.sha256()
    for name in ("concepts.py", "matching.py", "components.py", "offline.py"):
        digest.update((Path(__file__).parent / name).read_bytes())
    return digest.hexdigest()[:16]


def _match_note(match: Match) -> str:
    if not match.mapped:
        return (f'"{match.instruction}" matched no driving concept, so it does not change the '
                "structure; try rephrasing it in terms of steering, speed, corners or the road.")
    titles = ", ".join(concept_title(k) for k in match.concepts)
    numbers = "".join(f", {name} = {value:g}" for name, value in match.numbers.items())
    how = "keyword rules" if match.method == "rule" else f"similar phrasing ({match.score})"
    return f'"{match.instruction}" -> {titles}{numbers} (by {how}).'
