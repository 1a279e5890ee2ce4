"""What each driving concept contributes to a structured policy: parameters, code, sentences.

A `Block` holds one concept's share of the four sections: its `[Variables]` lines, its sentence
for `[Structure Description]` (with ``{{param}}`` placeholders for learned constants), its
`[Connections]` entries, its parameters with their initial values, and its lines of `forward`.
The blocks are sound controllers on their own: with the initial values below the car already
drives, so behaviour cloning only tunes them.

Initial values are chosen so that Adam (lr 1e-3, 800 steps: at most ~0.8 of travel) reaches the
useful range: speeds are stored as speed/100, so a target of 70 is 0.70; gains are in the units of
the observation (track units for offsets, the normalised heading for angles).

Observation semantics (docs/architecture.md): ``tiles[:, i, 0]`` x, positive when the car is LEFT
of tile i's centre; ``tiles[:, i, 4]`` theta, positive when the road turns left;
``tiles[:, i, 6]`` border, 1 on a sharp corner; ``indicators[:, 0]`` speed/100. Steer +1 is right.
So a car left of the centre steers right (positive weight on x) and a road turning left asks for a
left turn (negative weight on theta).
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: The stages of `forward`, in the order their lines are emitted.
STAGES = ("features", "steer", "target", "throttle")


@dataclass(frozen=True)
class Param:
    """One learned constant: its name (``self.<name>``), initial value and intent."""

    name: str
    init: float
    meaning: str
    correlation: str = ""  # "positively" / "negatively" (intent shown in [Connections])
    #: A limit the person stated ("never faster than 50"): kept as given, training never moves it.
    fixed: bool = False


@dataclass
class Block:
    """One concept's contribution to the four sections and to the code."""

    concept: str
    stage: str
    params: list[Param] = field(default_factory=list)
    variables: list[str] = field(default_factory=list)
    description: str = ""
    connections: list[str] = field(default_factory=list)
    lines: list[str] = field(default_factory=list)
    #: For steer blocks: the term added into raw_steer.
    steer_term: str = ""


# Initial values of the controller (see the module docstring for the units).
W_OFFSET = 2.0  # steer per track unit of offset at the nearest tile (edge of road: 0.4)
W_HEADING = -4.0  # steer per unit of normalised road heading a few tiles ahead
W_LOOKAHEAD = 2.5  # steer per (speed/100 x track units) of offset of the far tiles
W_GRASS = 4.0  # extra steer per track unit beyond the edge of the road
V_GRASS = 0.25  # speed target on grass
W_DAMP = 0.3  # steer per unit of normalised yaw rate (5 rad/s)
STEER_LIMIT = 0.8  # largest steering command when steering smoothly
V_STRAIGHT = 0.70  # target speed away from corners
V_STRAIGHT_FAST = 0.85  # target speed away from corners when asked to go fast
V_CORNER = 0.50  # target speed near a sharp corner
V_TARGET = 0.60  # single target speed when no corners are mentioned
W_BEND = 0.3  # share of the target taken off per unit of curvature ahead
K_GAS = 10.0  # throttle push per unit of speed deficit (half the limit at 10 below target)
W_TRACTION = 1.0  # throttle cut per unit of |steer|
GAS_LIMIT = 0.8  # most throttle (full throttle spins the rear wheels at low speed)
K_BRAKE = 2.0  # brake per unit of speed excess
W_CORNER_BRAKE = 1.5  # extra brake per unit of speed over the corner speed, near a corner
V_CAP = 0.60  # speed cap when none is stated


def _fmt(value: float) -> str:
    return f"{value:.2f}"


def centre_line() -> Block:
    return Block(
        concept="centre_line",
        stage="steer",
        params=[Param("w_offset", W_OFFSET, "steer per unit of offset from the centre line",
                      "positively")],
        variables=[" * near_x (float32, shape=(B,)): lateral offset from the nearest tile's "
                   "centre (positive: the car is left of the centre line)"],
        description="It steers back towards the centre line in proportion ({{w_offset}}) to how "
                    "far the car is from it at the nearest tile.",
        connections=[" * centre_term (float32, shape=(B,))\n"
                     "    - depends on near_x (positively correlated: left of centre -> steer "
                     "right)\n"
                     "    - computed as w_offset * near_x, no bias (on the centre line nothing "
                     "is needed)\n"
                     f"    - w_offset initialised {_fmt(W_OFFSET)}"],
        lines=["near_x = x[:, 0]",
               "centre_term = self.w_offset * near_x"],
        steer_term="centre_term",
    )


def align_heading() -> Block:
    return Block(
        concept="align_heading",
        stage="steer",
        params=[Param("w_heading", W_HEADING, "steer per unit of road heading ahead",
                      "negatively")],
        variables=[" * ahead_theta (float32, shape=(B,)): mean relative heading of tiles 1-3 "
                   "(positive: the road turns left)"],
        description="It turns the car to line up with the direction of the road a few tiles "
                    "ahead ({{w_heading}} per unit of heading), which keeps it straight on "
                    "straights and turns it into corners.",
        connections=[" * heading_term (float32, shape=(B,))\n"
                     "    - depends on ahead_theta (negatively correlated: road turning left -> "
                     "steer left)\n"
                     "    - computed as w_heading * ahead_theta, no bias (aligned with the road "
                     "means no steering)\n"
                     f"    - w_heading initialised {_fmt(W_HEADING)}"],
        lines=["ahead_theta = theta[:, 1:4].mean(dim=1)",
               "heading_term = self.w_heading * ahead_theta"],
        steer_term="heading_term",
    )


def look_ahead() -> Block:
    return Block(
        concept="look_ahead",
        stage="steer",
        params=[Param("w_lookahead", W_LOOKAHEAD,
                      "steer per unit of far-tile offset, scaled by speed", "positively")],
        variables=[" * far_x (float32, shape=(B,)): mean lateral offset of tiles 4-7 (where the "
                   "road goes further ahead)"],
        description="The faster it goes, the more it steers towards where the road lies further "
                    "ahead ({{w_lookahead}} times speed times the offset of the far tiles).",
        connections=[" * lookahead_term (float32, shape=(B,))\n"
                     "    - depends on far_x (positively correlated) and speed (positively "
                     "correlated: the look-ahead grows with speed)\n"
                     "    - computed as w_lookahead * speed * far_x (a product: the effect of "
                     "far_x depends on speed), no bias\n"
                     f"    - w_lookahead initialised {_fmt(W_LOOKAHEAD)}"],
        lines=["far_x = x[:, 4:8].mean(dim=1)",
               "lookahead_term = self.w_lookahead * speed * far_x"],
        steer_term="lookahead_term",
    )


def grass_recovery() -> Block:
    return Block(
        concept="grass_recovery",
        stage="steer",
        params=[Param("w_grass", W_GRASS, "extra steer towards the road per unit of offset, "
                      "while wheels are on the grass", "positively"),
                Param("v_grass", V_GRASS, "target speed while on the grass")],
        variables=[" * off_road (float32, shape=(B,)): share of the wheels on the grass (0 on "
                   "the road)"],
        description="When wheels leave the road it steers back harder ({{w_grass}} times the "
                    "offset, times the share of wheels on the grass) and aims for a low speed "
                    "of {{v_grass|speed}} until it is back.",
        connections=[" * recovery_term (float32, shape=(B,))\n"
                     "    - depends on off_road and near_x (positively correlated: on the grass "
                     "left of the road -> steer right)\n"
                     "    - computed as w_grass * off_road * near_x (a product: it only acts "
                     "off the road), no bias\n"
                     f"    - w_grass initialised {_fmt(W_GRASS)}\n"
                     " * goal_speed (float32, shape=(B,))\n"
                     "    - torch.where(off_road > 0, v_grass, the speed target)\n"
                     f"    - v_grass initialised {_fmt(V_GRASS)}"],
        lines=["off_road = indicators[:, 5]",
               "recovery_term = self.w_grass * off_road * near_x"],
        steer_term="recovery_term",
    )


def smooth_steering() -> Block:
    return Block(
        concept="smooth_steering",
        stage="steer",
        params=[Param("w_damp", W_DAMP, "steer against the car's yaw rate", "positively"),
                Param("steer_limit", STEER_LIMIT, "largest steering command")],
        variables=[" * yaw_rate (float32, shape=(B,)): the car's angular velocity (positive: "
                   "turning left)"],
        description="It steers smoothly: it damps the car's turning ({{w_damp}} per unit of yaw "
                    "rate) and never steers beyond {{steer_limit}} either way.",
        connections=[" * damping_term (float32, shape=(B,))\n"
                     "    - depends on yaw_rate (positively correlated: turning left -> steer "
                     "right to calm it)\n"
                     "    - computed as |w_damp| * yaw_rate, no bias; the magnitude keeps the "
                     "damping from turning into its opposite, which makes the car wobble\n"
                     f"    - w_damp initialised {_fmt(W_DAMP)}\n"
                     " * steer (float32, shape=(B,))\n"
                     "    - depends on raw_steer (positively correlated)\n"
                     "    - limited to [-steer_limit, steer_limit] with torch.minimum / "
                     "torch.maximum so the limit itself is learned\n"
                     f"    - steer_limit initialised {_fmt(STEER_LIMIT)}"],
        lines=["yaw_rate = indicators[:, 2]",
               "damping_term = torch.abs(self.w_damp) * yaw_rate"],
        steer_term="damping_term",
    )


def corner_speed(v_straight: float, v_corner: float) -> Block:
    return Block(
        concept="corner_speed",
        stage="target",
        params=[Param("v_straight", v_straight, "target speed away from sharp corners"),
                Param("v_corner", v_corner, "target speed near a sharp corner"),
                Param("w_bend", W_BEND, "share of the target taken off per unit of curvature ahead",
                      "negatively")],
        variables=[" * corner_share (float32, shape=(B,)): share of the 8 tiles ahead that are "
                   "on a sharp corner (border)",
                   " * bend (float32, shape=(B,)): largest |curvature| of the tiles ahead, or the "
                   "turn beyond them (turn_ahead) if larger",
                   " * target_speed (float32, shape=(B,)): the speed the car aims for"],
        description="It aims for a desired speed of {{v_straight|speed}} on the straight, "
                    "falling towards {{v_corner|speed}} as more of the tiles ahead belong to a "
                    "sharp corner (border = 1), "
                    "easing off further in bends ({{w_bend}} of the target per unit of "
                    "curvature ahead).",
        connections=[" * corner_share (float32, shape=(B,))\n"
                     "    - depends on border of tiles 0-7 (positively correlated)\n"
                     "    - computed as the mean of border over the tiles\n"
                     " * bend (float32, shape=(B,))\n"
                     "    - depends on |kappa| of tiles 0-7 and |turn_ahead| (positively "
                     "correlated)\n"
                     "    - computed as the maximum of those\n"
                     " * target_speed (float32, shape=(B,))\n"
                     "    - depends on corner_share (negatively correlated), bend (negatively "
                     "correlated)\n"
                     "    - computed as v_straight + (v_corner - v_straight) * corner_share "
                     "times relu(1 - |w_bend| * bend): a bend lowers the target in proportion and "
                     "never raises it\n"
                     f"    - v_straight initialised {_fmt(v_straight)}, v_corner "
                     f"{_fmt(v_corner)}, w_bend {_fmt(W_BEND)}"],
        lines=["corner_share = border.mean(dim=1)",
               "bend = torch.maximum(torch.abs(kappa).amax(dim=1), torch.abs(turn_ahead))",
               # Blend rather than switch on the share of corner tiles: the target falls as the
               # corner comes closer, and both speeds always get a gradient.
               "base_speed = self.v_straight + (self.v_corner - self.v_straight) * "
               "corner_share",
               "target_speed = base_speed * torch.relu(1.0 - torch.abs(self.w_bend) * bend)"],
    )


def target_speed(v_target: float) -> Block:
    return Block(
        concept="target_speed",
        stage="target",
        params=[Param("v_target", v_target, "the desired speed"),
                Param("w_bend", W_BEND, "share of the target taken off per unit of curvature ahead",
                      "negatively")],
        variables=[" * bend (float32, shape=(B,)): largest |curvature| of the tiles ahead, or the "
                   "turn beyond them (turn_ahead) if larger",
                   " * target_speed (float32, shape=(B,)): the speed the car aims for"],
        description="It aims for a desired speed of {{v_target|speed}}, easing off in bends "
                    "({{w_bend}} of the target per unit of curvature ahead).",
        connections=[" * target_speed (float32, shape=(B,))\n"
                     "    - depends on bend (negatively correlated)\n"
                     "    - computed as v_target * relu(1 - |w_bend| * bend); v_target is the "
                     "bias: the "
                     "car must move when the road is straight\n"
                     f"    - v_target initialised {_fmt(v_target)}, w_bend {_fmt(W_BEND)}"],
        lines=["bend = torch.maximum(torch.abs(kappa).amax(dim=1), torch.abs(turn_ahead))",
               "target_speed = self.v_target * torch.relu(1.0 - torch.abs(self.w_bend) * bend)"],
    )


def speed_cap(v_cap: float) -> Block:
    return Block(
        concept="speed_cap",
        stage="target",
        params=[Param("v_cap", v_cap, "the speed the car never aims above (as instructed; "
                      "training does not change it)", fixed=True)],
        description="It never aims faster than {{v_cap|speed}}, the limit it was given (training "
                    "does not change it).",
        connections=[" * capped_speed (float32, shape=(B,))\n"
                     "    - depends on target_speed (positively correlated)\n"
                     "    - computed as torch.minimum(target_speed, v_cap); v_cap is a stated "
                     "limit, a parameter without gradient so that no demonstration can raise "
                     "it\n"
                     f"    - v_cap initialised {_fmt(v_cap)}"],
        lines=["capped_speed = torch.minimum(target_speed, self.v_cap)"],
    )


def go_fast() -> Block:
    """A modifier: it raises the straight-line target and the throttle limit (see composer)."""
    return Block(
        concept="go_fast",
        stage="target",
        description="Where the road allows it, it goes as fast as it can.",
    )


def throttle(with_corner_brake: bool, gas_limit: float) -> Block:
    params = [Param("k_gas", K_GAS, "throttle per unit of speed below the target", "positively"),
              Param("gas_limit", gas_limit, "the most throttle it uses on a straight"),
              Param("w_traction", W_TRACTION, "how much steering cuts the throttle",
                    "negatively"),
              Param("k_brake", K_BRAKE, "brake per unit of speed above the target",
                    "positively")]
    lines = ["speed_error = goal_speed - speed",
             "push = self.k_gas * torch.relu(speed_error)",
             # push / (1 + push) levels off smoothly (no hard limit), so the gradient reaches
             # the target speeds even far below them; steering cuts the throttle because a
             # rear-wheel-drive car that spins its wheels in a bend loses side grip.
             "grip = torch.relu(1.0 - self.w_traction * torch.abs(steer))",
             "gas_raw = self.gas_limit * grip * push / (1.0 + push)",
             "brake_raw = self.k_brake * torch.relu(-speed_error)"]
    description = ("It presses the gas harder the further it is below the target speed (gain "
                   "{{k_gas}}), levelling off at {{gas_limit}} on a straight and easing off while "
                   "it steers ({{w_traction}} per unit of steering), and brakes in proportion "
                   "({{k_brake}}) to how much faster than the target it is.")
    connections = [" * speed_error (float32, shape=(B,))\n"
                   "    - depends on the target speed (positively correlated), speed "
                   "(negatively correlated)\n"
                   "    - computed as target - speed\n"
                   " * grip (float32, shape=(B,))\n"
                   "    - depends on |steer| (negatively correlated)\n"
                   "    - computed as relu(1 - w_traction * |steer|)\n"
                   " * gas (float32, shape=(B,))\n"
                   "    - depends on speed_error (positively correlated), grip (positively "
                   "correlated)\n"
                   "    - computed as gas_limit * grip * p / (1 + p) with p = k_gas * "
                   "relu(speed_error), no bias (at the target no throttle is needed)\n"
                   f"    - k_gas initialised {_fmt(K_GAS)}, gas_limit {_fmt(gas_limit)}, "
                   f"w_traction {_fmt(W_TRACTION)}\n"
                   " * brake (float32, shape=(B,))\n"
                   "    - depends on speed_error (negatively correlated)\n"
                   "    - computed as k_brake * relu(-speed_error), no bias\n"
                   f"    - k_brake initialised {_fmt(K_BRAKE)}"]
    if with_corner_brake:
        params.append(Param("w_corner_brake", W_CORNER_BRAKE,
                            "extra brake per unit of speed above the corner speed, near a corner",
                            "positively"))
        lines[-1:] = ["corner_ahead = border.amax(dim=1)",
                      "corner_brake = self.w_corner_brake * corner_ahead * torch.relu(speed - "
                      "self.v_corner)",
                      "brake_raw = self.k_brake * torch.relu(-speed_error) + corner_brake"]
        description += (" Before a sharp corner it also brakes in proportion "
                        "({{w_corner_brake}}) to how much faster than the corner speed it is.")
        connections.append(
            " * corner_brake (float32, shape=(B,))\n"
            "    - depends on corner_ahead (positively correlated) and on speed above v_corner "
            "(positively correlated)\n"
            "    - computed as w_corner_brake * corner_ahead * relu(speed - v_corner), added to "
            "the brake\n"
            f"    - w_corner_brake initialised {_fmt(W_CORNER_BRAKE)}")
    return Block(
        concept="throttle",
        stage="throttle",
        params=params,
        variables=[" * speed_error (float32, shape=(B,)): target speed minus speed",
                   " * grip (float32, shape=(B,)): 1 driving straight, less while steering",
                   " * gas_raw, brake_raw (float32, shape=(B,)): pedal commands before "
                   "clipping"],
        description=description,
        connections=connections,
        lines=lines,
    )
