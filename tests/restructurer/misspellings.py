"""Instructions as people really type them, and sentences that are not instructions at all.

`MISSPELT` pairs a misspelt instruction with the concepts it must (at least) map to: swapped
letters, a letter missing or doubled, a neighbouring key hit, homophones, missing apostrophes.
`NOT_INSTRUCTIONS` are things participants type that say nothing the car can do; the offline
restructurer must leave every one of them unmapped, typo tolerance or not (a false match would
put a part in the agent that nobody asked for).
"""

from __future__ import annotations

MISSPELT: list[tuple[str, set[str]]] = [
    # the one from issue #12: dropped as unusable before typo-tolerant matching
    ("slow down befor the cruves", {"corner_speed"}),
    ("slwo down before the curves", {"corner_speed"}),
    ("slow donw before turns", {"corner_speed"}),
    ("slow down befroe the tunrs", {"corner_speed"}),
    ("sloww down before the curvs", {"corner_speed"}),
    ("slow down arround corners", {"corner_speed"}),
    ("slowdown before the bends", {"corner_speed"}),
    ("take the bends slowley", {"corner_speed"}),
    ("slow down in the coners", {"corner_speed"}),
    ("go slower aroudn the corenrs", {"corner_speed"}),
    ("deccelerate before the trun", {"corner_speed"}),
    ("stay in the midle of the raod", {"centre_line"}),
    ("stay in the middel of the road", {"centre_line"}),
    ("keep to the cetner of the trakc", {"centre_line"}),
    ("stay in the centr of the track", {"centre_line"}),
    ("keep the car on the tarck", {"centre_line"}),
    ("dont go on the gras", {"grass_recovery"}),
    ("avoid the grasss", {"grass_recovery"}),
    ("get back on the raod if you go on the grass", {"grass_recovery"}),
    ("breake before sharp corners", {"brake_before_corners"}),
    ("brake befor sharp cornres", {"brake_before_corners"}),
    ("break before the sharp turns", {"brake_before_corners"}),
    ("go as fsat as you can", {"go_fast"}),
    ("accelarate whenever you can", {"go_fast"}),
    ("speeed up on the straigths", {"corner_speed"}),
    ("steer smoothy", {"smooth_steering"}),
    ("stear smoothly", {"smooth_steering"}),
    ("dont zig zag", {"smooth_steering"}),
    ("look furhter ahead when going fast", {"look_ahead"}),
    ("never go faster then 50", {"speed_cap"}),
    ("desierd speed is 70", {"target_speed"}),
    ("mantain a steady speed", {"target_speed"}),
    ("keep moving foward", {"target_speed"}),
    ("folow the direction of the road", {"align_heading"}),
]

NOT_INSTRUCTIONS: list[str] = [
    "play some jazz on the radio",
    "I had pizza for lunch",
    "what time is it",
    "hello there",
    "tell me a joke",
    "show me the menu",
    "this is fun",
    "I like the colour blue",
    "thank you",
    "asdfgh",
    "lol",
    "who made this game",
    "my cat is called Tiger",
    "slot machines are boring",
    "the weather is nice today",
    "can you sing a song",
    "I am tired",
    "where is the bathroom",
    "blah blah",
    "how long does this study take",
    "my name is Sam",
    "ok",
    "brave new world",
    "the cure for boredom",
    "ride a bike",
    "read a book",
    "master the game",
    "greet the experimenter",
    "say hi to my sister",
    "where do I click next",
    "helo there",
    "thnak you",
    "whats teh time",
    "i cant wait for luch",
    "pizaz and jazz",
]
