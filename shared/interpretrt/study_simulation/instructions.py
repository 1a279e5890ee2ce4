"""The pool of instructions simulated participants type, in the words laypeople use.

Each participant picks a few of their own (`profiles.make_profile`), led by what their driving
style makes them think of first: a careful driver asks to slow down, a confident one to go fast.
The phrasings are deliberately loose — some the offline restructurer maps to a concept, some it
lists as unmapped — as a study's participants' are.
"""

from __future__ import annotations

#: Instructions about speed and braking.
SPEED = (
    "slow down before sharp turns",
    "go fast on straight parts",
    "brake before the corner, not in it",
    "take it easy in the curves",
    "speed up when the road is straight",
    "slow down a lot for the red and white corners",
    "accelerate out of the turns",
    "keep a steady speed",
    "go as fast as you can without leaving the track",
    "don't brake on the straights",
    "never stop completely",
)
#: Instructions about where on the road to be and how to steer.
LINE = (
    "stay in the middle of the road",
    "don't go on the grass",
    "steer back to the centre when you drift to the side",
    "turn earlier when a sharp corner is coming",
    "look ahead and follow the road",
    "don't steer too hard",
    "stay close to the inside of the turn",
    "keep the car pointed along the road",
    "drive smoothly, no zigzagging",
    "if you go off the road, slow down and get back on",
)
POOL: tuple[str, ...] = SPEED + LINE
