"""The offline feature-layer generator: instructions to a `RacecarFeatures` module, no LLM.

This is the paper's third variant, the *feature-engineered MLP*: the instructions shape only a
feature layer, and an MLP (F -> 80 -> 3, `interpretrt.policy.models.FeatureMLPPolicy`) on top of
it learns every action from the demonstrations. Instructions are mapped to driving concepts
exactly as the offline restructurer maps them (`matching.match_instructions`, `offline.plan`);
each asked-for concept contributes a small block of named features. The car's speed and the
nearest tile's offset and heading are always features. An instruction that maps to nothing is
listed in `Structure.unmapped`; with no instructions the features of the fixed structure's
concepts are used.

`feature_layer_problem` is the check an LLM-written feature layer gets on top of
`check_structure(code, kind="feature_mlp")`: a layer that computes the actions itself leaves the
MLP nothing to decide, so it is sent back.

This module writes text only; it never runs the code it builds (that is `interpretrt.policy`).
"""

from __future__ import annotations

import ast
import hashlib
import re
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

from interpretrt.policy import parsing
from interpretrt.policy.structure import Structure
from interpretrt.policy.validation import FEATURES_CLASS
from interpretrt.restructurer.matching import Match, concept_title, match_instructions
from interpretrt.restructurer.offline import FIXED_CONCEPTS, library_version, plan

PROVIDER = "offline"
MODEL = "feature-library-1"
_INDENT = " " * 8
#: The per-tile slots a feature may read by name: (local name, slot of the tile).
_TILE_SLICES = (("x", 0), ("kappa", 3), ("theta", 4), ("dist", 5), ("border", 6))

# Initial values (speeds are speed/100, distances track units: the road is 0.4 wide, tiles are
# about 0.105 apart, so the 8 tiles ahead reach about 0.85).
CORNER_DIST = 0.5  # a kerb nearer than this counts as "a corner is coming"
BRAKE_DIST = 0.6  # a kerb nearer than this is one to brake for
HALF_WIDTH = 0.2  # the road's half-width: beyond it the wheels are on the grass
V_CORNER = 0.45  # speed for the sharpest bends
V_STRAIGHT = 0.80  # speed on the straight
V_TARGET = 0.70  # a single desired speed
V_CAP = 0.60  # a speed limit when the person gave none


@dataclass(frozen=True)
class FeatureParam:
    """A learned constant of the feature layer (``self.<name>``)."""

    name: str
    init: float
    meaning: str
    #: A limit the person stated ("never faster than 50"): kept as given, training never moves it.
    fixed: bool = False


@dataclass(frozen=True)
class Feature:
    """One output column: its name, the line of `forward` that computes it, and its meaning."""

    name: str
    line: str
    meaning: str
    depends: str
    operation: str
    #: Lines computing intermediate values the feature line uses.
    before: tuple[str, ...] = ()


@dataclass
class FeatureBlock:
    """One concept's features and the parameters they use."""

    concept: str
    features: list[Feature]
    params: list[FeatureParam] = field(default_factory=list)
    description: str = ""


def _f(name: str, line: str, meaning: str, depends: str, operation: str,
       before: tuple[str, ...] = ()) -> Feature:
    return Feature(name, f"{name} = {line}", meaning, depends, operation, before)


def base_block() -> FeatureBlock:
    """The features every layer has: speed and where the car sits on the nearest tile."""
    return FeatureBlock("base", [
        _f("speed", "indicators[:, 0]", "the car's speed / 100", "indicators slot 0",
           "read directly"),
        _f("near_x", "x[:, 0]", "lateral offset from the nearest tile's centre (positive: the "
           "car is left of it)", "tiles[:, 0, 0]", "read directly"),
        _f("near_theta", "theta[:, 0]", "heading of the nearest tile relative to the car "
           "(positive: the road points left)", "tiles[:, 0, 4]", "read directly"),
    ], description="It always passes on the car's speed and where the car sits on the nearest "
                   "tile: its offset from the centre line and the tile's relative heading.")


def centre_line(_: dict[str, float]) -> FeatureBlock:
    return FeatureBlock("centre_line", [
        _f("centre_offset", "tiles[:, 0, 2]", "true cross-track offset from the centre line, "
           "independent of the car's heading (positive: left of centre)", "tiles[:, 0, 2]",
           "read directly"),
        _f("ahead_x", "x[:, 1:5].mean(dim=1)", "mean lateral offset of tiles 1-4: where the "
           "centre line lies a little ahead", "x of tiles 1-4 (positively correlated)", "mean"),
    ], description="To follow the centre line it adds the car's true offset from it and where "
                   "the centre line lies a few tiles ahead.")


def align_heading(_: dict[str, float]) -> FeatureBlock:
    return FeatureBlock("align_heading", [
        _f("ahead_theta", "theta[:, 1:5].mean(dim=1)", "mean relative heading of tiles 1-4: "
           "which way the road points ahead", "theta of tiles 1-4 (positively correlated)",
           "mean"),
        _f("yaw_rate", "indicators[:, 2]", "the car's turning rate (positive: turning left)",
           "indicators slot 2", "read directly"),
    ], description="To line up with the road it adds which way the road points a few tiles "
                   "ahead and how fast the car is turning.")


def look_ahead(_: dict[str, float]) -> FeatureBlock:
    return FeatureBlock("look_ahead", [
        _f("far_x", "x[:, 4:8].mean(dim=1)", "mean lateral offset of tiles 4-7: where the road "
           "goes further ahead", "x of tiles 4-7 (positively correlated)", "mean"),
        _f("far_x_at_speed", "speed * far_x", "the far offset weighted by speed: the faster, "
           "the more the far road matters", "speed (positively correlated), far_x (positively "
           "correlated)", "product"),
    ], description="To look further ahead at speed it adds where the road lies 4-7 tiles "
                   "ahead, alone and multiplied by the speed.")


def corner_speed(numbers: dict[str, float]) -> FeatureBlock:
    v_straight = numbers.get("v_straight", numbers.get("v_target", V_STRAIGHT))
    v_corner = min(numbers.get("v_corner", V_CORNER), v_straight)
    return FeatureBlock("corner_speed", [
        _f("corner_ahead", "border.amax(dim=1)", "1 when any of the 8 tiles ahead carries a "
           "corner kerb", "border of tiles 0-7 (positively correlated)", "maximum"),
        _f("sharpest_turn", "torch.abs(theta).amax(dim=1)", "the largest |relative heading| of "
           "the tiles ahead: how sharply the road ahead turns", "|theta| of tiles 0-7 "
           "(positively correlated)", "maximum of absolute values"),
        _f("corner_near", "(border * corner_closeness).amax(dim=1)",
           "how close the nearest kerb tile is: 1 at the car, 0 at corner_dist or beyond",
           "border (positively correlated), dist (negatively correlated), "
           "corner_dist (positively correlated)",
           "max over tiles of border * relu(1 - |dist| / |corner_dist|)",
           ("corner_closeness = torch.relu(1.0 - torch.abs(dist) / "
            "torch.abs(self.corner_dist))",)),
        _f("above_corner_speed", "speed - self.v_corner", "how much faster than the corner "
           "speed the car goes", "speed (positively correlated), v_corner (negatively "
           "correlated)", "difference"),
        _f("above_straight_speed", "speed - self.v_straight", "how much faster than the "
           "straight-line speed the car goes", "speed (positively correlated), v_straight "
           "(negatively correlated)", "difference"),
    ], params=[
        FeatureParam("corner_dist", CORNER_DIST, "distance within which a kerb counts as a "
                     "coming corner (track units)"),
        FeatureParam("v_corner", v_corner, "speed for corners (speed / 100)"),
        FeatureParam("v_straight", v_straight, "speed on the straight (speed / 100)"),
    ], description=f"To slow down before corners it adds whether a kerb lies ahead, how sharply "
                   f"the road ahead turns, how near the next kerb is (learned distance, starting "
                   f"at {CORNER_DIST:.2f} track units) and the speed above a corner speed and a "
                   f"straight-line speed (starting at {round(v_corner * 100)} and "
                   f"{round(v_straight * 100)}).")


def brake_before_corners(numbers: dict[str, float]) -> FeatureBlock:
    return FeatureBlock("brake_before_corners", [
        _f("kerb_near", "(border * kerb_closeness).amax(dim=1)",
           "how close the nearest kerb tile is within the braking distance",
           "border (positively correlated), dist (negatively correlated), "
           "brake_dist (positively correlated)",
           "max over tiles of border * relu(1 - |dist| / |brake_dist|)",
           ("kerb_closeness = torch.relu(1.0 - torch.abs(dist) / torch.abs(self.brake_dist))",)),
        _f("kerb_speed", "kerb_near * speed", "speed while a kerb is near: how much there is to "
           "brake", "kerb_near (positively correlated), speed (positively correlated)",
           "product"),
    ], params=[FeatureParam("brake_dist", BRAKE_DIST, "distance within which a kerb is one to "
                            "brake for (track units)")],
        description=f"To brake before sharp corners it adds how near a kerb is within a "
                    f"learned braking distance (starting at {BRAKE_DIST:.2f}) and that "
                    f"nearness times the speed.")


def grass_recovery(_: dict[str, float]) -> FeatureBlock:
    return FeatureBlock("grass_recovery", [
        _f("past_edge", "torch.relu(torch.abs(near_x) - torch.abs(self.half_width))", "how far "
           "beyond the road's edge the car is (0 on the road)", "|near_x| (positively "
           "correlated), half_width (negatively correlated)", "relu(|near_x| - |half_width|)"),
        _f("grass_share", "indicators[:, 5]", "share of the wheels on the grass",
           "indicators slot 5", "read directly"),
        _f("grass_side", "grass_share * near_x", "signed grass reading: positive on the grass "
           "left of the road", "grass_share (positively correlated), near_x (positively "
           "correlated)", "product"),
    ], params=[FeatureParam("half_width", HALF_WIDTH, "the road's half-width (track units)")],
        description=f"To get back from the grass it adds how far past the road's edge the car "
                    f"is (learned half-width, starting at {HALF_WIDTH:.2f}), the share of wheels "
                    f"on the grass, and that share signed by the side of the road.")


def speed_cap(numbers: dict[str, float]) -> FeatureBlock:
    cap = numbers.get("v_cap", V_CAP)
    return FeatureBlock("speed_cap", [
        _f("below_cap", "self.v_cap - speed", "how far below the speed limit the car is "
           "(negative above it)", "v_cap (positively correlated), speed (negatively "
           "correlated)", "difference"),
    ], params=[FeatureParam("v_cap", cap, "the speed limit the person gave (speed / 100; "
                            "training does not change it)", fixed=True)],
        description=f"To keep under the limit it adds how far below {round(cap * 100)} the car "
                    f"is (a stated limit, which training does not change).")


def smooth_steering(_: dict[str, float]) -> FeatureBlock:
    return FeatureBlock("smooth_steering", [
        _f("yaw_rate", "indicators[:, 2]", "the car's turning rate (positive: turning left)",
           "indicators slot 2", "read directly"),
        _f("wheel_angle", "indicators[:, 4]", "the front wheels' angle (positive: right)",
           "indicators slot 4", "read directly"),
        _f("side_slip", "indicators[:, 3]", "sideways sliding velocity (positive: to the left)",
           "indicators slot 3", "read directly"),
    ], description="To steer smoothly it adds the car's turning rate, where its wheels point "
                   "and how much it slides sideways.")


def go_fast(_: dict[str, float]) -> FeatureBlock:
    return FeatureBlock("go_fast", [
        _f("straightness", "1.0 - torch.abs(kappa).amax(dim=1)", "1 when the road ahead is "
           "straight, less as its sharpest bend tightens", "|kappa| of tiles 0-7 (negatively "
           "correlated)", "1 minus the maximum"),
    ], description="To go fast where it can it adds how straight the road ahead is.")


def target_speed(numbers: dict[str, float]) -> FeatureBlock:
    target = numbers.get("v_target", V_TARGET)
    return FeatureBlock("target_speed", [
        _f("above_target", "speed - self.v_target", "how much faster than the desired speed "
           "the car goes", "speed (positively correlated), v_target (negatively correlated)",
           "difference"),
    ], params=[FeatureParam("v_target", target, "the desired speed (speed / 100)")],
        description=f"To hold a desired speed it adds the speed above that target (learned, "
                    f"starting at {round(target * 100)}).")


BLOCKS = {
    "centre_line": centre_line,
    "align_heading": align_heading,
    "look_ahead": look_ahead,
    "corner_speed": corner_speed,
    "brake_before_corners": brake_before_corners,
    "grass_recovery": grass_recovery,
    "speed_cap": speed_cap,
    "smooth_steering": smooth_steering,
    "go_fast": go_fast,
    "target_speed": target_speed,
}


def asked_concepts(matches: Sequence[Match]) -> tuple[list[str], dict[str, float]]:
    """The concepts the person asked for, and the numbers they stated.

    The offline restructurer's plan also fills in what a hand-built controller needs to drive;
    here the MLP learns the control, so only what was asked for becomes features. With nothing
    asked for (no instructions, or none that mapped) the fixed structure's concepts are used.
    """
    p = plan(matches, fixed=not matches)
    concepts = [key for key in p.concepts if key not in p.filled_in]
    return (concepts or list(FIXED_CONCEPTS)), dict(p.numbers)


def build_feature_blocks(concepts: Sequence[str], numbers: dict[str, float]
                         ) -> tuple[list[FeatureBlock], list[str]]:
    """The base block plus one per concept; concepts with no feature block are returned too."""
    blocks = [base_block()]
    missing = []
    for key in concepts:
        maker = BLOCKS.get(key)
        if maker is None:
            missing.append(key)
        else:
            blocks.append(maker(numbers))
    return _deduplicated(blocks), missing


def _deduplicated(blocks: list[FeatureBlock]) -> list[FeatureBlock]:
    """Drop a feature already computed by an earlier block (two concepts may watch yaw rate)."""
    seen: set[str] = set()
    for block in blocks:
        kept = []
        for feature in block.features:
            if feature.name not in seen:
                seen.add(feature.name)
                kept.append(feature)
        block.features = kept
    return [block for block in blocks if block.features]


def compose_code(blocks: Sequence[FeatureBlock]) -> str:
    """The RacecarFeatures source: every parameter, every feature line, one stacked output."""
    init = ["        super().__init__()"]
    for block in blocks:
        for param in block.params:
            grad = ", requires_grad=False" if param.fixed else ""
            init.append(f"{_INDENT}# {param.meaning}")
            init.append(f"{_INDENT}self.{param.name} = "
                        f"nn.Parameter(torch.tensor({param.init!r}){grad})")
    used = " ".join(line for block in blocks for f in block.features
                    for line in (*f.before, f.line))
    # Only the tile slots some feature reads, so that every line of `forward` matters.
    body = [f"{name} = tiles[:, :, {slot}]" for name, slot in _TILE_SLICES
            if re.search(rf"\b{name}\b", used)]
    body.append("")
    names = []
    for block in blocks:
        body.append(f"# {block.concept.replace('_', ' ')}")
        for feature in block.features:
            body.extend(feature.before)
            body.append(feature.line)
            names.append(feature.name)
    body.append("")
    body.append("# one column per feature, in the order listed in [Variables]")
    body.append("features = torch.stack([")
    body.extend(textwrap.wrap(", ".join(names) + ",", width=80, initial_indent="    ",
                              subsequent_indent="    "))
    body.append("], dim=1)")
    body.append("return features")
    return "\n".join([
        "import torch",
        "from torch import nn",
        "",
        "",
        f"class {FEATURES_CLASS}(nn.Module):",
        "    def __init__(self):",
        *init,
        "",
        "    def forward(self, tiles, indicators):",
        f"        # tiles: (B, 8, 7), indicators: (B, 7) -> features (B, {len(names)})",
        *[f"{_INDENT}{line}" if line else "" for line in body],
    ]) + "\n"


def compose_sections(blocks: Sequence[FeatureBlock]) -> dict[str, str]:
    """[Variables], [Structure Description] and [Connections] of a feature layer."""
    features = [f for block in blocks for f in block.features]
    params = [p for block in blocks for p in block.params]
    variables = [" * tiles (float32, shape=(B, 8, 7)): input, the 8 tiles ahead",
                 " * indicators (float32, shape=(B, 7)): input, the car's own state"]
    variables += [f" * feature {i}, {f.name} (float32, shape=(B,)): {f.meaning}"
                  for i, f in enumerate(features)]
    variables += [f" * {p.name} (parameter, init {p.init:.2f}): {p.meaning}" for p in params]
    variables.append(f" * features (float32, shape=(B, {len(features)})): the output; an MLP "
                     f"({len(features)} -> 80 -> 3) on top of it decides steer, gas and brake")
    description = "\n".join([
        f"This agent is a neural network (an MLP) that reads {len(features)} features chosen "
        "from the instructions; the MLP learns from the demonstrations how they turn into "
        "steering, gas and brake.",
        *[block.description for block in blocks if block.description],
    ])
    connections = [f" * {f.name} (float32, shape=(B,))\n"
                   f"    - depends on {f.depends}\n"
                   f"    - computed by {f.operation}" for f in features]
    connections.append(f" * features (float32, shape=(B, {len(features)}))\n"
                       "    - torch.stack of the features above, in that order; no activation "
                       "or clipping (the MLP decides the actions)")
    return {"variables": "\n".join(variables), "description": description,
            "connections": "\n".join(connections)}


class OfflineFeatureLayer:
    """Instructions to a feature-layer `Structure` from the built-in concept library."""

    provider = PROVIDER
    model = MODEL

    def __init__(self, use_embedding: bool = True) -> None:
        self.use_embedding = use_embedding

    def restructure(self, instructions: Sequence[str]) -> Structure:
        texts = [t for t in instructions if t.strip()]
        matches = match_instructions(texts, use_embedding=self.use_embedding)
        concepts, numbers = asked_concepts(matches)
        blocks, missing = build_feature_blocks(concepts, numbers)
        sections = compose_sections(blocks)
        notes = [_match_note(m) for m in matches]
        if not any(m.mapped for m in matches):
            reason = "No instructions" if not texts else "No instruction mapped to a concept"
            notes.append(f"{reason}: these are the features of the fixed structure ("
                         + ", ".join(concept_title(k) for k in FIXED_CONCEPTS) + ").")
        notes += [f"The concept {concept_title(key)!r} has no feature block yet; it adds no "
                  "features." for key in missing]
        return Structure(
            variables=sections["variables"], description=sections["description"],
            connections=sections["connections"], code=compose_code(blocks),
            provider=PROVIDER, model=MODEL, instructions=list(texts),
            unmapped=[m.instruction for m in matches if not m.mapped], notes=notes,
        )


def _match_note(match: Match) -> str:
    if not match.mapped:
        return (f'"{match.instruction}" matched no driving concept, so it adds no features; try '
                "rephrasing it in terms of steering, speed, corners or the road.")
    titles = ", ".join(concept_title(k) for k in match.concepts)
    return f'"{match.instruction}" -> features for: {titles}.'


@lru_cache(maxsize=1)
def feature_library_version() -> str:
    """A fingerprint of this generator and the concept library it maps through."""
    digest = hashlib.sha256(library_version().encode())
    digest.update(Path(__file__).read_bytes())
    return digest.hexdigest()[:16]


# --- the feature-layer check of an LLM reply ------------------------------------------------

#: Names that, returned by a feature layer, mean it computed the actions itself.
ACTION_NAMES = frozenset({"steer", "steering", "gas", "throttle", "brake", "action", "actions"})


def feature_layer_problem(structure: Structure, report: Any) -> str | None:
    """One sentence when a checked feature layer is not a feature layer, else None."""
    returned = _returned_names(structure.code)
    actions = sorted(returned & ACTION_NAMES)
    width = list(getattr(report, "output_shape", None) or [])
    if actions:
        return (f"`{FEATURES_CLASS}.forward` returns the actions ({', '.join(actions)}) instead "
                "of features; the MLP on top decides steer, gas and brake, so return the named "
                "features themselves, stacked into a (B, F) tensor.")
    # A checker that reports no output shape (a custom one) leaves the shape to itself.
    if width and (len(width) != 2 or width[1] < 1):
        return (f"`{FEATURES_CLASS}.forward` must return a (B, F) tensor of features; it "
                f"returned shape {tuple(width)}.")
    return None


def _returned_names(code: str) -> set[str]:
    """Variable names used in the return statements of the feature class's forward."""
    try:
        tree = parsing.parse(code)
    except SyntaxError:
        return set()
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef) and node.name == FEATURES_CLASS:
            for item in node.body:
                if isinstance(item, ast.FunctionDef) and item.name == "forward":
                    for ret in ast.walk(item):
                        if isinstance(ret, ast.Return) and ret.value is not None:
                            names.update(n.id for n in ast.walk(ret.value)
                                         if isinstance(n, ast.Name))
    return names
