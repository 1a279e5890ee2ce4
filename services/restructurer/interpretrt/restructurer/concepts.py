"""The offline restructurer's library of driving concepts.

Each `Concept` is one idea a person may ask for ("slow down before turns"), with the keyword rules
and example phrasings that recognise it. What a concept contributes to the model (parameters,
code, sentences) lives in `components`; how instructions are matched to concepts lives in
`matching`. This module is data only.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Concept:
    """One driving concept: its key, a short title, and how to recognise it.

    ``patterns`` are regular expressions over the normalised instruction (lower case, single
    spaces, typos corrected against the keyword vocabulary); ``examples`` are phrasings the
    sentence-embedding fallback compares against when no pattern fires.
    """

    key: str
    title: str
    patterns: tuple[str, ...]
    examples: tuple[str, ...]


_ROAD = r"(road|track|lane|tarmac|asphalt|grey|gray|black|pavement)"
_CORNER = r"(corner|corners|turn|turns|turning|bend|bends|curve|curves|curvy|hairpin|sharp)"
_SLOW = (r"(slow|slower|slowing|brake|braking|decelerat\w*|reduce (the )?speed|ease off|ease up|"
         r"careful|carefully|take it easy|easy)")

CONCEPTS: tuple[Concept, ...] = (
    Concept(
        key="centre_line",
        title="follow the centre line",
        patterns=(
            r"\b(middle|center|centre|central|centred|centered)\b",
            r"\bstay (with)?in\b.*\b" + _ROAD,
            r"\b(stay|staying|keep|keeping|remain|be|drive|go)( the)?( car)? on\b.*\b" + _ROAD,
            r"\b(never|don'?t|do not|avoid|not)\b.*\b(leave|leaving|exit|off)\b.*\b" + _ROAD,
            r"\bwithin\b.*\b(track|road|lines|edges)\b",
        ),
        examples=(
            "stay in the middle of the road",
            "keep to the centre of the track",
            "stay within the grey track",
            "never leave the road",
            "drive down the middle of the lane",
        ),
    ),
    Concept(
        key="align_heading",
        title="align with the road ahead",
        patterns=(
            r"\b(straight|parallel|align|aligned|direction|heading|point)\b.*\b"
            r"(road|track|way|straight)\b",
            r"\bkeep\b.*\bstraight\b",
            r"\b(turn|steer|follow|take)\b.*\b(corner|corners|bend|bends|curve|curves|road)\b",
            r"\bfollow\b.*\b(track|road|path|lines?)\b",
        ),
        examples=(
            "keep the car straight on a straight road",
            "point the car where the road goes",
            "turn with the road at corners",
            "follow the direction of the track",
            "turn a corner",
        ),
    ),
    Concept(
        key="look_ahead",
        title="look further ahead at speed",
        patterns=(
            r"\b(look|looking|plan|anticipat\w*|see|watch)\b.*\b(ahead|further|far|upcoming|early)\b",
            r"\b(ahead of time|in advance|early|earlier)\b.*\b" + _CORNER,
            r"\b(turn|steer)\b.*\b(early|earlier|before)\b",
        ),
        examples=(
            "look further ahead when going fast",
            "anticipate the road ahead",
            "start turning early before the bend",
        ),
    ),
    Concept(
        key="corner_speed",
        title="a target speed on straights and another near corners",
        patterns=(
            r"\b" + _SLOW + r"\b.*\b" + _CORNER + r"\b",
            r"\b" + _CORNER + r"\b.*\b" + _SLOW + r"\b",
            r"\b(corner|corners|turn|turns|bend|bends|curve|curves)\b.*\b(slowly|speed|"
            r"decelerate|decelerating)\b",
            r"\b(fast|faster|speed up|accelerate)\b.*\bstraights?\b",
            r"\bstraights?\b.*\b(fast|faster|speed up|accelerate)\b",
        ),
        examples=(
            "slow down before turns",
            "go slower around the corners",
            "at the corners slow down then drive at the previous speed",
            "speed up on the straights",
            "ease off before the bends",
            "take it easy in the curves",
        ),
    ),
    Concept(
        key="brake_before_corners",
        title="brake before sharp corners",
        patterns=(
            r"\b(brake|braking|brakes)\b.*\b(before|ahead|approach\w*|coming|entering|into)\b",
            r"\b(brake|braking|brakes)\b.*\b(sharp|hairpin|red|white|barrier|kerb|curb)\b",
            r"\b(red|white|barrier|kerb|curb)\b.*\b(brake|braking|slow)\b",
        ),
        examples=(
            "brake before sharp corners",
            "brake proportional to speed when a curve with red and white barrier is ahead",
            "hit the brakes when approaching a hairpin",
        ),
    ),
    Concept(
        key="grass_recovery",
        title="recover from the grass",
        patterns=(
            r"\b(grass|grassy|green|offroad|off-road|dirt|verge)\b",
            r"\bstay (with)?in\b.*\b" + _ROAD,
            r"\b(stay|staying|keep|keeping|remain)( the)?( car)? on\b.*\b" + _ROAD,
            r"\b(back|return|recover|get back)\b.*\b" + _ROAD,
            r"\b(edge|edges|border|side)\b.*\b(move|steer|get|come|go)\b",
            r"\b(move|steer|get|come|go)\b.*\b(away from|off) the (edge|side)\b",
            r"\bon the edge\b",
            r"\b(never|don'?t|do not|avoid)\b.*\b(leave|leaving|go off|run off)\b",
        ),
        examples=(
            "if you go on the grass get back on the road",
            "recover when the car leaves the track",
            "if on the edge of the track move over so as to not go off",
            "avoid the grass",
        ),
    ),
    Concept(
        key="speed_cap",
        title="cap the speed",
        patterns=(
            r"\b(never|don'?t|do not|not)\b.*\b(exceed|faster|above|over|more than)\b",
            r"\b(max|maximum|top|limit|cap|capped|at most|no more than|under|below)\b.*"
            r"\b(speed|\d+)\b",
            r"\bspeed limit\b",
            r"\btoo fast\b",
        ),
        examples=(
            "never go faster than 50",
            "don't drive too fast",
            "keep the speed under 60",
            "the maximum speed is 80",
            "drive carefully",
        ),
    ),
    Concept(
        key="smooth_steering",
        title="steer smoothly",
        patterns=(
            r"\b(smooth|smoothly|gentle|gently|gradual\w*|soft|softly|calm|steady)\b.*"
            r"\b(steer\w*|turn\w*|wheel)\b",
            r"\b(steer\w*|turn\w*)\b.*\b(smooth|smoothly|gentle|gently|gradual\w*|softly)\b",
            r"\b(zig ?zag\w*|wobbl\w*|oscillat\w*|swerv\w*|jerk\w*|overcorrect\w*|"
            r"over-correct\w*)\b",
            r"\bsharp (steering|turns of the wheel)\b",
        ),
        examples=(
            "steer smoothly",
            "don't zigzag",
            "avoid jerky steering",
            "turn the wheel gently",
        ),
    ),
    Concept(
        key="go_fast",
        title="go as fast as it can",
        patterns=(
            r"\b(as fast as|full speed|maximum speed|max speed|top speed|floor it|hurry|"
            r"quick\w*)\b",
            r"\b(speed up|go fast|be fast|drive fast|go faster|faster|accelerate|accelerating)\b",
        ),
        examples=(
            "speed up to go as fast as you can",
            "drive fast",
            "accelerate whenever you can",
            "finish the lap quickly",
        ),
    ),
    Concept(
        key="target_speed",
        title="hold a target speed",
        patterns=(
            r"\b(desired|target|constant|steady|cruise|cruising|keep a|maintain|moderate|"
            r"reasonable)\b.*\bspeed\b",
            r"\bspeed\b.*\b(of|is|at|around|about|=)\b\s*\d",
            r"\b(drive|go|move|keep|stay)\b.*\b(at|around|about)\b\s*\d",
            r"\b(keep|always)\b.*\b(moving|going|driving)\b",
            r"\b(move|drive|go)\b.*\bforward\b",
            r"\b(don'?t|never|not) (stop|stops|stopping)\b",
        ),
        examples=(
            "desired speed is 70",
            "keep a steady speed",
            "keep moving forward",
            "drive at a moderate pace",
        ),
    ),
)

CONCEPTS_BY_KEY: dict[str, Concept] = {concept.key: concept for concept in CONCEPTS}
