"""Prototype structures for `interpret bench learn --variant NAME`: recommendations, measured.

The offline restructurer (`interpretrt.restructurer`) owns the real concept library; this module
never edits it. It holds whole `RacecarPolicy` sources that change one thing at a time against
the library's structure for the three default instructions (centre line + grass recovery, corner
speed, go fast) as it was on 2026-12-12 at 16:00, so the benchmark could measure what each change
was worth before the library adopted it (docs/benchmarks.md has the figures; the library has
since moved on to pure pursuit, a braking-distance plan and a ramp throttle):

* `library_copy`: the library's structure as it was then (the control: it scored like `offline`).
* `heading_init`: the library's formulas with the initial steering gains that least squares on
  the curriculum gives (w_offset 1.6, w_heading -1.8 instead of 2.0 and -4.0). Adam at lr 1e-3
  moves a parameter by at most ~0.8 in 800 batches, so -4.0 never gets near -1.8.
* `aim`: steering towards an aim point a few tiles ahead (mean x of tiles 3-5) with a small
  centre-line term, instead of the nearest offset plus the heading of tiles 1-3.
* `ramp`: the library's speed target with a clamped-ramp throttle, gas = clamp(10 k_gas
  (target - speed), 0, 1) x gas_limit x grip, in place of the saturating p / (1 + p).
* `ramp_brake`: `ramp` with a brake ten times as firm (k_brake stored /10, initially 10).
* `pursuit`, `pursuit_ramp`: pure-pursuit steering (aim point one speed-dependent look-ahead
  away, bicycle-model gain) in place of offset + heading, without and with the ramp.

`prototype_code(name)` returns the source; `PROTOTYPES` maps every name to it.

They are kept exactly as they were measured, units error included: their steering gains were
sized as if a steer of 1 were full lock, while the steer action is the wheels' target angle in
radians and saturates at 0.4 (docs/environment.md), so each steers about 2.5 times harder than
its numbers suggest. The library's own gains are now sized in radians (#13).
"""

from __future__ import annotations

_HEADER = '''import torch
from torch import nn


class RacecarPolicy(nn.Module):
    def __init__(self):
        super().__init__()
'''

_INPUTS = '''
    def forward(self, tiles, indicators):
        x = tiles[:, :, 0]
        kappa = tiles[:, :, 3]
        theta = tiles[:, :, 4]
        border = tiles[:, :, 6]
        speed = indicators[:, 0]
        off_road = indicators[:, 5]
        turn_ahead = indicators[:, 6]
        near_x = x[:, 0]
'''

_LIBRARY_STEER_PARAMS = '''        self.w_offset = nn.Parameter(torch.tensor({w_offset}))
        self.w_heading = nn.Parameter(torch.tensor({w_heading}))
        self.w_grass = nn.Parameter(torch.tensor(4.0))
'''
_LIBRARY_STEER = '''        ahead_theta = theta[:, 1:4].mean(dim=1)
        raw_steer = (self.w_offset * near_x + self.w_heading * ahead_theta
                     + self.w_grass * off_road * near_x)
        steer = torch.clamp(raw_steer, -1.0, 1.0)
'''

# Where the car will be in about half a second: the tiles 0.3-0.5 track units ahead. Their x
# already holds the heading error and the bend, so one gain does what offset + heading did.
_AIM_STEER_PARAMS = '''        self.w_offset = nn.Parameter(torch.tensor(0.1))
        self.w_aim = nn.Parameter(torch.tensor(1.6))
        self.w_grass = nn.Parameter(torch.tensor(4.0))
'''
_AIM_STEER = '''        aim_x = x[:, 3:6].mean(dim=1)
        raw_steer = (self.w_offset * near_x + self.w_aim * aim_x
                     + self.w_grass * off_road * near_x)
        steer = torch.clamp(raw_steer, -1.0, 1.0)
'''

# Pure pursuit, as the teachers (and drivers) steer: aim at the road centre one look-ahead away,
# the look-ahead growing with speed, and turn the wheels by the bicycle-model angle. The 0.39
# below was 2 x wheelbase (0.194) / full lock (0.4 rad) x 0.8 in "fraction of lock" units; the
# action is radians, so this is twice the geometric angle 0.194 x aim_x / distance^2 (kept as
# measured).
# The aim tile is a soft choice (weights falling off within ~0.06 of the look-ahead) so that the
# look-ahead's two constants get a gradient.
_PURSUIT_STEER_PARAMS = '''        self.w_pursuit = nn.Parameter(torch.tensor(0.39))
        self.look_base = nn.Parameter(torch.tensor(0.3))
        self.look_per_speed = nn.Parameter(torch.tensor(0.3))
        self.w_grass = nn.Parameter(torch.tensor(4.0))
'''
_PURSUIT_STEER = '''        ahead = tiles[:, :, 1]
        distance = tiles[:, :, 5]
        look = self.look_base + self.look_per_speed * speed
        miss = (distance - look.unsqueeze(1)) / 0.06
        score = -miss * miss - 50.0 * (ahead <= 0.0).float()
        weight = torch.softmax(score, dim=1)
        aim_x = (weight * x).sum(dim=1)
        aim_distance = torch.clamp((weight * distance).sum(dim=1), min=0.1)
        raw_steer = (self.w_pursuit * aim_x / (aim_distance * aim_distance)
                     + self.w_grass * off_road * near_x)
        steer = torch.clamp(raw_steer, -1.0, 1.0)
'''

# The library's speed target and throttle (corner_speed with go_fast, then throttle).
_LIBRARY_SPEED_PARAMS = '''        self.v_grass = nn.Parameter(torch.tensor(0.25))
        self.v_straight = nn.Parameter(torch.tensor(0.85))
        self.v_corner = nn.Parameter(torch.tensor(0.5))
        self.w_bend = nn.Parameter(torch.tensor(0.2))
        self.k_gas = nn.Parameter(torch.tensor({k_gas}))
        self.gas_limit = nn.Parameter(torch.tensor(1.0))
        self.w_traction = nn.Parameter(torch.tensor(1.0))
        self.k_brake = nn.Parameter(torch.tensor(2.0))
'''
_TARGET = '''
        corner_share = border.mean(dim=1)
        bend = torch.maximum(torch.abs(kappa).amax(dim=1), torch.abs(turn_ahead))
        base_speed = self.v_straight + (self.v_corner - self.v_straight) * corner_share
        target_speed = base_speed - torch.abs(self.w_bend) * bend
        goal_speed = torch.where(off_road > 0.0, self.v_grass, target_speed)
        speed_error = goal_speed - speed
        grip = torch.relu(1.0 - self.w_traction * torch.abs(steer))
'''
_SOFT_GAS = '''        push = self.k_gas * torch.relu(speed_error)
        gas = torch.clamp(self.gas_limit * grip * push / (1.0 + push), 0.0, 1.0)
'''
# Full gas from 10 below the target, as the demonstrations (and people) do; the slope is stored
# /10 so that Adam's ~0.8 of travel is a useful range for it.
_RAMP_GAS = '''        ramp = torch.clamp(10.0 * self.k_gas * speed_error, 0.0, 1.0)
        gas = ramp * self.gas_limit * grip
'''
_PEDALS_END = '''        brake = torch.clamp(self.k_brake * torch.relu(-speed_error), 0.0, 1.0)
        return torch.stack([steer, gas, brake], dim=1)
'''
# A firm brake: full brake 10 over the target. Stored /10 like the ramp's slope: cloning barely
# moves the brake gain (the brake is on in ~10% of the demonstrations' steps), so its initial
# value must already be right, and the library's 2.0 brakes too softly to shed the speed before
# a sharp corner.
_FIRM_BRAKE_END = '''        excess = torch.relu(-speed_error)
        brake = torch.clamp(10.0 * self.k_brake * excess, 0.0, 1.0)
        return torch.stack([steer, gas, brake], dim=1)
'''


def _source(steer_params: str, steer: str, gas: str, k_gas: float, firm_brake: bool = False
            ) -> str:
    params = _LIBRARY_SPEED_PARAMS.format(k_gas=k_gas)
    if firm_brake:
        params = params.replace("k_brake = nn.Parameter(torch.tensor(2.0))",
                                "k_brake = nn.Parameter(torch.tensor(1.0))")
    end = _FIRM_BRAKE_END if firm_brake else _PEDALS_END
    return _HEADER + steer_params + params + _INPUTS + steer + _TARGET + gas + end


PROTOTYPES: dict[str, str] = {
    "library_copy": _source(_LIBRARY_STEER_PARAMS.format(w_offset=2.0, w_heading=-4.0),
                            _LIBRARY_STEER, _SOFT_GAS, 10.0),
    "heading_init": _source(_LIBRARY_STEER_PARAMS.format(w_offset=1.6, w_heading=-1.8),
                            _LIBRARY_STEER, _SOFT_GAS, 10.0),
    "aim": _source(_AIM_STEER_PARAMS, _AIM_STEER, _SOFT_GAS, 10.0),
    "ramp": _source(_LIBRARY_STEER_PARAMS.format(w_offset=2.0, w_heading=-4.0),
                    _LIBRARY_STEER, _RAMP_GAS, 1.0),
    "pursuit": _source(_PURSUIT_STEER_PARAMS, _PURSUIT_STEER, _SOFT_GAS, 10.0),
    "pursuit_ramp": _source(_PURSUIT_STEER_PARAMS, _PURSUIT_STEER, _RAMP_GAS, 1.0),
    "ramp_brake": _source(_LIBRARY_STEER_PARAMS.format(w_offset=2.0, w_heading=-4.0),
                          _LIBRARY_STEER, _RAMP_GAS, 1.0, firm_brake=True),
}


def prototype_code(name: str) -> str:
    """The source of prototype `name`; `ValueError` naming the choices otherwise."""
    try:
        return PROTOTYPES[name]
    except KeyError:
        raise ValueError(f"unknown structure variant {name!r}; choose offline or one of "
                         f"{sorted(PROTOTYPES)}") from None
