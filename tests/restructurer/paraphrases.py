"""Instructions in a participant's own words, each labelled with the concept it asks for.

Written for the review of the embedding layer (issue #15): six per concept, as people phrase
them, whether or not the keyword rules know the words. `tests/restructurer/test_paraphrases.py`
measures how many the rules map alone and how many the sentence-embedding fallback adds;
docs/restructuring.md reports the figures.
"""

from __future__ import annotations

PARAPHRASES: list[tuple[str, str]] = [
    (text, concept)
    for concept, texts in {
        "centre_line": [
            "stay in the middle of the road", "keep to the centre of the lane",
            "drive down the middle", "don't drift to the sides of the track",
            "position yourself halfway between the two edges of the asphalt",
            "hug the middle of the track"],
        "align_heading": [
            "point the car the way the road goes", "face along the track",
            "keep the nose pointed down the road", "line the car up with the road direction",
            "match your direction to the road", "don't go sideways, keep straight with the road"],
        "look_ahead": [
            "look further down the road when going fast", "plan ahead for what is coming",
            "anticipate the next turn earlier", "look far ahead",
            "watch the road in front of you, not just under the car",
            "see the turn coming before you are in it"],
        "corner_speed": [
            "go slower in the turns and faster on the straights", "take the bends slowly",
            "speed up on straight parts", "be quick on straights, careful in curves",
            "ease up ahead of the bends", "slow down in front of a bend"],
        "brake_before_corners": [
            "brake before sharp turns", "hit the brakes before the hairpins",
            "slow down hard before tight corners",
            "stop accelerating and brake ahead of a sharp curve",
            "use the brake before you turn", "decelerate before entering the curve"],
        "grass_recovery": [
            "if you go off the road, get back on it",
            "when you are on the grass steer back to the track",
            "come back to the asphalt if you leave it", "get off the green stuff quickly",
            "if you end up off track, return to the road",
            "recover when the car leaves the road"],
        "speed_cap": [
            "never go above 50", "don't drive faster than 60", "keep it under 40",
            "limit your speed", "no speeding", "max speed 70"],
        "smooth_steering": [
            "steer gently", "don't jerk the wheel", "make smooth turns", "avoid zig-zagging",
            "no sudden steering", "stop wobbling left and right"],
        "go_fast": [
            "go as fast as possible", "floor it", "drive faster", "speed up", "full throttle",
            "hurry"],
        "target_speed": [
            "keep a steady speed of 50", "drive at a constant pace",
            "hold your speed around 60", "cruise at a moderate speed", "maintain speed 45",
            "keep the same speed all the time"],
    }.items()
    for text in texts
]
