"""What each driving concept contributes to a structured policy: parameters, code, sentences.

A `Block` holds one concept's share of the four sections: its `[Variables]` lines, its sentence
for `[Structure Description]` (with ``{{param}}`` placeholders for learned constants), its
`[Connections]` entries, its parameters with their initial values, and its lines of `forward`.
The blocks are sound controllers on their own: with the initial values below the car already
drives like the scripted expert of `interpretrt.carracing.teachers` (pure pursuit on the tile
centres, a cornering-speed plan), so behaviour cloning only tunes them.

Units are chosen so that every parameter's natural value is O(0.01-1) and Adam (lr 1e-3, 800
steps: at most ~0.8 of travel) covers its useful range, with no scaling constant hidden in a
formula: speeds are speed/100 (a target of 70 is 0.70), distances are track units (the road is
0.4 wide), and steering is in **radians of wheel angle**: CarRacing's steer action is the front
wheels' target angle, and the wheels stop at their joint limit of 0.4 rad (`STEER_LOCK`), so every
steering gain is sized for that range (a gain that gave 1 for a small error would be 2.5 times
past full lock) and the command is limited to the lock.

Observation semantics (docs/architecture.md): ``tiles[:, i, 0]`` x, positive when tile i's centre
lies to the car's RIGHT (the car is left of it); ``tiles[:, i, 1]`` y, positive ahead;
``tiles[:, i, 3]`` curvature and ``tiles[:, i, 4]`` theta, positive when the road turns left;
``tiles[:, i, 5]`` distance; ``tiles[:, i, 6]`` border, 1 on a sharp corner; ``indicators[:, 0]``
speed/100, ``[:, 2]`` yaw rate (positive: turning left), ``[:, 5]`` share of wheels on the grass,
``[:, 6]`` the turn beyond the observed tiles. Positive steer is right. So an aim point to the right
(positive x, positive bearing) asks for a right turn, a road turning left (positive theta) for a
left one (negative weight), and damping a left turn (positive yaw rate) for steering right
(positive weight).

Weights whose sign is the intent (`w_offset`, `w_heading`, `w_damp`, `w_reach`, ...) enter the
code as magnitudes: forward uses ``softplus(self.w)``, positive whatever the stored value, so the
demonstrations can shrink such a weight towards nothing but never turn it into its opposite (the
paper's damping weight that turned positive and made the car wobble). Softplus rather than
``abs``: a weight inside ``abs`` that reaches exactly 0 gets a zero gradient for good (the "keep
it in the middle" weight ended at 0.00), while softplus has a gradient everywhere, proportional to
the weight's size near 0, so a weight trained down can grow again. `Param.init` is the magnitude;
the stored value is its inverse softplus, so the untrained structure behaves the same.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Param:
    """One learned constant: its name (``self.<name>``), initial value and intent."""

    name: str
    init: float
    meaning: str
    correlation: str = ""  # "positively" / "negatively" (intent shown in [Connections])
    #: A limit the person stated ("never faster than 50"): kept as given, training never moves it.
    fixed: bool = False
    #: A magnitude: forward reads ``softplus(self.<name>)`` (`init` > 0 is that value), see above.
    magnitude: bool = False

    @property
    def stored(self) -> float:
        """The value the parameter is created with: `init`, or its inverse softplus."""
        if not self.magnitude:
            return self.init
        if self.init <= 0:
            raise ValueError(f"the magnitude {self.name} must start above 0, not {self.init}")
        return math.log(math.expm1(self.init))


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


# Initial values of the controller (see the module docstring for the units). The steering and
# speed laws are those of the scripted expert (interpretrt.carracing.teachers): pure pursuit on the
# tile centres and a cornering-speed plan, so the untrained structure already drives like it.
#
# Steering is in radians of wheel angle and saturates at STEER_LOCK. The pursuit gain follows from
# the geometry; the corrections on top of it were first written as shares of full lock per unit of
# their input (as if a steer of 1 were full lock) and are now those shares times the lock, so each
# still saturates where it was meant to: the comment says at which input it alone reaches full lock.
STEER_LOCK = 0.4  # rad: the wheels' joint limit; commands beyond it turn them no further
#: steer per (radian of bearing / track unit of distance) to the aim point: pure pursuit's
#: small-angle wheel angle is 2 x wheelbase x bearing / distance, the angle that puts the car on
#: the arc through the aim point, so 2 x 0.0972 track units. (The scripted expert turns its wheels
#: twice that; the structure starts from the geometry and the demonstrations say how stiffly their
#: driver steers.) Alone it reaches full lock at a bearing of 0.62 rad to an aim point 0.3 ahead
#: (the standstill look-ahead), 1.2 rad at full speed's 0.6.
W_AIM = 0.194
W_OFFSET = 0.04  # rad per track unit of offset at the nearest tile: full lock only 10 units off
#: (a nudge towards the centre line on top of the aim point, 2% of the lock at the road's edge)
LOOK_BASE = 0.3  # distance of the aim point at standstill, track units (about tile 3)
LOOK_PER_SPEED = 0.3  # extra look-ahead per unit of speed/100, track units
LOOK_WIDTH = 0.05  # how sharply the aim point picks the tiles near the look-ahead (track units)
W_HEADING = 0.04  # rad per unit of normalised heading of the nearest tile (a magnitude: it steers
#: towards where the road points; full lock at 10 units, i.e. never alone)
W_DAMP = 0.02  # rad per unit of normalised yaw rate (5 rad/s, about a full-lock turn at speed
#: 40), against the turning: 5% of the lock there
W_DAMP_SMOOTH = 0.12  # the same, when asked to steer smoothly: 30% of the lock there
W_LOOKAHEAD = 0.2  # rad per (speed/100 x track units) of offset of the far tiles: full lock at
#: full speed with the far tiles 2 units to the side
W_GRASS = 0.4  # extra rad per track unit of offset, times the share of wheels on the grass: full
#: lock (with every wheel on the grass) 1 unit off the centre line
V_GRASS = 0.3  # speed while recovering (on the grass or turned away); the floor of every target
TURN_TOL = 0.3  # heading error (normalised: 0.3 = 0.94 rad) beyond which it slows to recover
STEER_LIMIT = 0.32  # largest wheel angle when steering smoothly, rad: 80% of the lock
V_STRAIGHT = 0.80  # target speed on the straight
V_STRAIGHT_FAST = 1.00  # target speed on the straight when asked to go fast
V_CORNER = 0.45  # target speed in the sharpest bend (|curvature| = 1 in the observation)
V_TARGET = 0.70  # single target speed when no corners are mentioned
#: squared speed (speed/100 units) that braking sheds per track unit of distance: the expert's
#: 3 track units/s^2, i.e. 2 x 3 x (33.3 / 100)^2 = 0.67
W_REACH = 0.67
GAS_GAP = 0.1  # speed deficit at which the throttle is full
#: throttle cut per radian of wheel angle: at full lock the throttle keeps 1 - 1.6 x 0.4 = 0.36,
#: the expert's ceiling (1 - |steer|)^2 there; it never reaches zero, so the car always pulls away
W_TRACTION = 1.6
BRAKE_GAP = 0.2  # speed excess at which the brake reaches its limit
BRAKE_LIMIT = 0.8  # most brake (0.9 and above locks the wheels)
W_CORNER_BRAKE = 1.5  # extra brake per unit of speed over the corner speed, near a corner
V_CAP = 0.60  # speed cap when none is stated


def _fmt(value: float) -> str:
    return f"{value:.2f}"


def centre_line() -> Block:
    return Block(
        concept="centre_line",
        stage="steer",
        params=[Param("w_offset", W_OFFSET, "steer per unit of offset from the centre line",
                      "positively", magnitude=True)],
        description="On top of that it steers back towards the centre line in proportion "
                    "({{w_offset}}) to how far the car is from it at the nearest tile.",
        connections=[" * centre_term (float32, shape=(B,))\n"
                     "    - depends on near_x (positively correlated: left of centre -> steer "
                     "right)\n"
                     "    - computed as softplus(w_offset) * near_x, no bias (on the centre line "
                     "nothing is needed); the magnitude keeps the gain pulling towards the "
                     "centre\n"
                     f"    - softplus(w_offset) initialised {_fmt(W_OFFSET)} (rad per track unit)"],
        lines=["centre_term = w_offset * near_x"],
        steer_term="centre_term",
    )


def align_heading(w_damp: float = W_DAMP) -> Block:
    """Pure pursuit: steer towards a point on the road one look-ahead away, as drivers do."""
    return Block(
        concept="align_heading",
        stage="steer",
        params=[Param("w_aim", W_AIM, "steer per radian of bearing to the aim point, per track "
                      "unit of its distance", "positively"),
                Param("look_base", LOOK_BASE, "distance of the aim point at standstill (track "
                      "units)"),
                Param("look_per_speed", LOOK_PER_SPEED, "extra look-ahead distance per unit of "
                      "speed", "positively"),
                Param("look_width", LOOK_WIDTH, "how far from the look-ahead a tile still counts "
                      "towards the aim point (track units)", magnitude=True),
                Param("w_heading", W_HEADING, "steer towards where the nearest tile points, per "
                      "unit of its heading (the term is negatively correlated with theta)",
                      magnitude=True),
                Param("w_damp", w_damp, "steer against the car's yaw rate", "positively",
                      magnitude=True)],
        variables=[" * look (float32, shape=(B,)): the look-ahead distance, growing with speed",
                   " * aim_weight (float32, shape=(B, 8)): how much each tile counts towards the "
                   "aim point (the tiles nearest to the look-ahead distance)",
                   " * aim_x, aim_y (float32, shape=(B,)): the aim point on the centre line, in "
                   "the car's frame (x positive: to the car's right)",
                   " * bearing (float32, shape=(B,)): angle from the car's nose to the aim point "
                   "(positive: to the right; up to +-pi when the road lies behind)",
                   " * yaw_rate (float32, shape=(B,)): the car's angular velocity (positive: "
                   "turning left)"],
        description="It steers towards a point on the centre line ahead, as a driver looks "
                    "where the road goes: the point lies {{look_base}} track units ahead when "
                    "standing and {{look_per_speed}} further per unit of speed, and the "
                    "wheel angle is {{w_aim}} times the angle to that point divided by its "
                    "distance (pure pursuit). When the road lies behind the car the angle is "
                    "large and it steers hard towards it. It also turns towards where the nearest "
                    "tile points ({{w_heading}} per unit of its heading) and damps its own "
                    "turning ({{w_damp}} per unit of yaw rate).",
        connections=[" * look (float32, shape=(B,))\n"
                     "    - depends on speed (positively correlated: look further when fast)\n"
                     "    - computed as look_base + look_per_speed * speed\n"
                     f"    - look_base initialised {_fmt(LOOK_BASE)}, look_per_speed "
                     f"{_fmt(LOOK_PER_SPEED)}\n"
                     " * aim_weight (float32, shape=(B, 8))\n"
                     "    - depends on dist of tiles 0-7 and look\n"
                     "    - computed as softmax over the tiles of -|dist - look| / "
                     "softplus(look_width): a soft choice of the tile one look-ahead away, so "
                     "that the look-ahead learns\n"
                     f"    - softplus(look_width) initialised {_fmt(LOOK_WIDTH)}\n"
                     " * aim_term (float32, shape=(B,))\n"
                     "    - depends on bearing (positively correlated: aim point to the right -> "
                     "steer right) and on the aim point's distance (negatively correlated: a "
                     "near point needs more steering)\n"
                     "    - computed as w_aim * atan2(aim_x, aim_y) / aim_dist, aim_dist at least "
                     "softplus(look_width), no bias: pure pursuit's wheel angle in radians\n"
                     f"    - w_aim initialised {W_AIM:.3f} (2 x the wheelbase)\n"
                     " * heading_term (float32, shape=(B,))\n"
                     "    - depends on the nearest tile's theta (negatively correlated: road "
                     "turning left -> steer left)\n"
                     "    - computed as -softplus(w_heading) * theta[:, 0], no bias; the "
                     "magnitude keeps the sign that was meant\n"
                     f"    - softplus(w_heading) initialised {_fmt(W_HEADING)}\n"
                     " * damping_term (float32, shape=(B,))\n"
                     "    - depends on yaw_rate (positively correlated: turning left -> steer "
                     "right to calm it)\n"
                     "    - computed as softplus(w_damp) * yaw_rate, no bias; the magnitude keeps "
                     "the damping from turning into its opposite, which makes the car wobble\n"
                     f"    - softplus(w_damp) initialised {_fmt(w_damp)}"],
        lines=["look = self.look_base + self.look_per_speed * speed",
               # A soft choice of the tile one look-ahead away (the expert takes the nearest
               # one): every constant of the look-ahead gets a gradient.
               "closeness = -torch.abs(dist - look.unsqueeze(1)) / look_width",
               "aim_weight = torch.softmax(closeness, dim=1)",
               "aim_x = (aim_weight * x).sum(dim=1)",
               "aim_y = (aim_weight * y).sum(dim=1)",
               "aim_dist = torch.clamp(torch.sqrt(aim_x * aim_x + aim_y * aim_y), "
               "min=look_width)",
               # atan2 stays right when the aim point is beside or behind the car (a start
               # turned away from the road): the bearing grows to +-pi and the steering
               # saturates towards the road.
               "bearing = torch.atan2(aim_x, aim_y)",
               "aim_term = self.w_aim * bearing / aim_dist",
               "heading_term = -w_heading * theta[:, 0]",
               "damping_term = w_damp * yaw_rate"],
        steer_term="aim_term + heading_term + damping_term",
    )


def look_ahead() -> Block:
    return Block(
        concept="look_ahead",
        stage="steer",
        params=[Param("w_lookahead", W_LOOKAHEAD,
                      "steer per unit of far-tile offset, scaled by speed", "positively")],
        variables=[" * far_x (float32, shape=(B,)): mean lateral offset of tiles 4-7 (where the "
                   "road goes further ahead)"],
        description="The faster it goes, the more it also steers towards where the road lies "
                    "further ahead ({{w_lookahead}} times speed times the offset of the far "
                    "tiles).",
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
                Param("v_grass", V_GRASS, "speed while recovering, and the lowest target",
                      magnitude=True),
                # A safety rule that training keeps: demonstrations hardly ever show a car
                # turned this far, and the slowdowns they do show in ordinary bends would pull
                # the tolerance down until the car crawled through every bend.
                Param("turn_tol", TURN_TOL, "heading error (normalised) beyond which it slows "
                      "down to recover (a safety rule; training does not change it)",
                      fixed=True)],
        variables=[" * astray (float32, shape=(B,)): 0 on the road and facing along it, 1 on "
                   "the grass or turned well away from the road"],
        description="When wheels leave the road it steers back harder ({{w_grass}} times the "
                    "offset, times the share of wheels on the grass). On the grass, or turned "
                    "away from the road by more than {{turn_tol}} of a half turn, it slows "
                    "to {{v_grass|speed}} until it is back; it never aims below that speed, so "
                    "it never stands still.",
        connections=[" * recovery_term (float32, shape=(B,))\n"
                     "    - depends on off_road and near_x (positively correlated: on the grass "
                     "left of the road -> steer right)\n"
                     "    - computed as w_grass * off_road * near_x (a product: it only acts "
                     "off the road), no bias\n"
                     f"    - w_grass initialised {_fmt(W_GRASS)}\n"
                     " * astray (float32, shape=(B,))\n"
                     "    - depends on off_road (positively correlated) and the nearest tile's "
                     "|theta| beyond turn_tol (positively correlated)\n"
                     "    - computed as clamp(off_road + relu(|theta0| - turn_tol) / "
                     "turn_tol, 0, 1): fully astray at twice the tolerance\n"
                     f"    - turn_tol initialised {_fmt(TURN_TOL)}, a parameter without gradient: "
                     "the demonstrations' slowdowns in ordinary bends must not move it\n"
                     " * goal_speed (float32, shape=(B,))\n"
                     "    - depends on the speed target (positively correlated) and astray "
                     "(negatively correlated)\n"
                     "    - computed as softplus(v_grass) + (1 - astray) * relu(target - "
                     "softplus(v_grass)): v_grass while astray, and a floor under every target\n"
                     f"    - softplus(v_grass) initialised {_fmt(V_GRASS)}"],
        lines=["recovery_term = self.w_grass * off_road * near_x"],
        steer_term="recovery_term",
    )


def recovery_target(current: str) -> list[str]:
    """Lines that slow the car while it is astray and floor the target at v_grass."""
    return ["heading_error = torch.abs(theta[:, 0])",
            "turned = torch.relu(heading_error - self.turn_tol) / self.turn_tol",
            "astray = torch.clamp(off_road + turned, 0.0, 1.0)",
            f"goal_speed = v_grass + (1.0 - astray) * torch.relu({current} - v_grass)"]


def smooth_steering() -> Block:
    return Block(
        concept="smooth_steering",
        stage="steer",
        params=[Param("steer_limit", STEER_LIMIT, "largest wheel angle it asks for (rad)")],
        description="It steers smoothly: its damping starts firmer and it never turns the "
                    "wheels beyond {{steer_limit}} rad either way.",
        variables=[" * raw_steer_limited (float32, shape=(B,)): raw_steer within the smooth "
                   "limit"],
        connections=[" * raw_steer_limited (float32, shape=(B,))\n"
                     "    - depends on raw_steer (positively correlated)\n"
                     "    - limited to [-steer_limit, steer_limit] with torch.minimum / "
                     "torch.maximum so the limit itself is learned\n"
                     f"    - steer_limit initialised {_fmt(STEER_LIMIT)} rad, softplus(w_damp) "
                     f"{_fmt(W_DAMP_SMOOTH)}"],
    )


def wheel_lock() -> Block:
    """The steering command's limit: the wheels' full lock, a fact of the car, never learned."""
    return Block(
        concept="wheel_lock",
        stage="steer",
        params=[Param("steer_lock", STEER_LOCK, "the wheels' full lock in radians: a larger "
                      "command turns them no further (a fact of the car; training does not "
                      "change it)", fixed=True)],
        variables=[" * steer (float32, shape=(B,)): the wheel angle asked for, in radians "
                   "(positive: right), within the lock"],
        connections=[" * steer (float32, shape=(B,))\n"
                     "    - depends on the summed steering terms (positively correlated)\n"
                     "    - limited to [-steer_lock, steer_lock]: the steer action is the front "
                     "wheels' target angle in radians and they stop at their joint limit, so a "
                     "command beyond it would do nothing and only mislead the imitation loss\n"
                     f"    - steer_lock is {STEER_LOCK:g} rad, a parameter without gradient"],
    )


def _plan(straight: str, straight_init: float, v_corner: float, straight_meaning: str,
          concept: str, description: str) -> Block:
    """The cornering-speed plan, with the straight-line speed named `straight`."""
    return Block(
        concept=concept,
        stage="target",
        params=[Param(straight, straight_init, straight_meaning),
                Param("v_corner", v_corner, "target speed in the sharpest bend"),
                Param("w_reach", W_REACH, "squared speed braking sheds per track unit before a "
                      "bend", "positively", magnitude=True)],
        variables=[" * corner_sq (float32, shape=(B, 8)): the squared speed allowed at each tile "
                   "ahead: its bend's speed plus what braking sheds on the way there",
                   " * target_speed (float32, shape=(B,)): the speed the car aims for"],
        description=description,
        connections=[" * corner_sq (float32, shape=(B, 8))\n"
                     "    - depends on |kappa| of tiles 0-7 (negatively correlated: the sharper "
                     "the bend, the slower) and on their dist (positively correlated: a far "
                     "bend leaves room to brake)\n"
                     f"    - computed as 1 / (|kappa| / v_corner^2 + 1 / {straight}^2)"
                     " + softplus(w_reach) * dist: {straight} on a straight, v_corner in "
                     "the sharpest bend\n"
                     " * beyond_sq (float32, shape=(B,))\n"
                     "    - the same for the bend beyond the tiles (|turn_ahead|) at the last "
                     "tile's distance\n"
                     " * target_speed (float32, shape=(B,))\n"
                     "    - depends on corner_sq and beyond_sq (positively correlated)\n"
                     "    - computed as the square root of their minimum: the speed that lets "
                     "the car take every bend it can see\n"
                     f"    - {straight} initialised {_fmt(straight_init)}, v_corner "
                     f"{_fmt(v_corner)}, softplus(w_reach) {_fmt(W_REACH)}"],
        lines=[f"inv_straight = 1.0 / (self.{straight} * self.{straight})",
               "inv_corner = 1.0 / (self.v_corner * self.v_corner)",
               # relu: a distance is never negative, so the squared speeds stay positive
               "room = torch.relu(dist)",
               "corner_sq = 1.0 / (torch.abs(kappa) * inv_corner + inv_straight) + w_reach * room",
               "beyond_sq = 1.0 / (torch.abs(turn_ahead) * inv_corner + inv_straight) + w_reach * "
               "room[:, 7]",
               "target_speed = torch.sqrt(torch.minimum(corner_sq.amin(dim=1), beyond_sq))"],
    )


def corner_speed(v_straight: float, v_corner: float) -> Block:
    return _plan("v_straight", v_straight, v_corner, "target speed on the straight",
                 "corner_speed",
                 "It aims for {{v_straight|speed}} on the straight and slows down before "
                 "bends: in the sharpest bend to {{v_corner|speed}}, in gentler ones less, and "
                 "it starts braking as soon as a bend is nearer than braking needs "
                 "({{w_reach}} of squared speed shed per track unit).")


def target_speed(v_target: float) -> Block:
    return _plan("v_target", v_target, min(V_CORNER, v_target), "the desired speed",
                 "target_speed",
                 "It aims for a desired speed of {{v_target|speed}}, slowing in bends (to "
                 "{{v_corner|speed}} in the sharpest) early enough to brake for them "
                 "({{w_reach}} of squared speed shed per track unit).")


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


def throttle(with_corner_brake: bool) -> Block:
    params = [Param("gas_gap", GAS_GAP, "speed deficit at which the throttle is full",
                    magnitude=True),
              Param("w_traction", W_TRACTION, "how much steering cuts the throttle, per radian "
                    "of wheel angle", "negatively"),
              Param("brake_gap", BRAKE_GAP, "speed excess at which the brake reaches its limit",
                    magnitude=True),
              Param("brake_limit", BRAKE_LIMIT, "the most brake it uses")]
    lines = ["speed_error = goal_speed - speed",
             # A rear-wheel-drive car that spins its wheels in a bend loses side grip: steering
             # cuts the throttle.
             "grip = torch.relu(1.0 - self.w_traction * torch.abs(steer))",
             "push = torch.clamp(speed_error / gas_gap, 0.0, 1.0)",
             "gas_raw = grip * push",
             "brake_raw = torch.minimum(torch.relu(-speed_error) / brake_gap, self.brake_limit)"]
    description = ("It opens the throttle in proportion to how far it is below the target speed, "
                   "fully from {{gas_gap|speed}} below, easing off while it "
                   "steers ({{w_traction}} per radian of wheel angle), and brakes in "
                   "proportion to "
                   "how much faster than the target it is, up to {{brake_limit}} from "
                   "{{brake_gap|speed}} above.")
    connections = [" * speed_error (float32, shape=(B,))\n"
                   "    - depends on the target speed (positively correlated), speed "
                   "(negatively correlated)\n"
                   "    - computed as target - speed\n"
                   " * grip (float32, shape=(B,))\n"
                   "    - depends on |steer| (negatively correlated)\n"
                   "    - computed as relu(1 - w_traction * |steer|), steer in radians (at "
                   "most the lock)\n"
                   " * gas (float32, shape=(B,))\n"
                   "    - depends on speed_error (positively correlated), grip (positively "
                   "correlated)\n"
                   "    - computed as grip * clamp(speed_error / softplus(gas_gap), 0, 1), "
                   "no bias (at the target no throttle is needed)\n"
                   f"    - softplus(gas_gap) initialised {_fmt(GAS_GAP)}, w_traction "
                   f"{_fmt(W_TRACTION)}\n"
                   " * brake (float32, shape=(B,))\n"
                   "    - depends on speed_error (negatively correlated)\n"
                   "    - computed as min(relu(-speed_error) / softplus(brake_gap), "
                   "brake_limit), no bias\n"
                   f"    - softplus(brake_gap) initialised {_fmt(BRAKE_GAP)}, brake_limit "
                   f"{_fmt(BRAKE_LIMIT)}"]
    if with_corner_brake:
        params.append(Param("w_corner_brake", W_CORNER_BRAKE,
                            "extra brake per unit of speed above the corner speed, near a corner",
                            "positively"))
        lines.extend(["corner_ahead = border.amax(dim=1)",
                      "corner_brake = self.w_corner_brake * corner_ahead * torch.relu(speed - "
                      "self.v_corner)",
                      "brake_raw = brake_raw + corner_brake"])
        description += (" Before a sharp corner (a red-and-white kerb ahead) it also brakes in "
                        "proportion ({{w_corner_brake}}) to how much faster than the corner "
                        "speed it is.")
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
