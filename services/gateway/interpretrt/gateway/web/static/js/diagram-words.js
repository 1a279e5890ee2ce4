// The diagram's plain words: for each variable of the offline concept library, the box's label, its
// hover text, and the part of the library (strategy_plain.PARTS) that computes it. An LLM written
// to the same prompt uses the same names; any other name is shown as it is, with its words split.
//
// part: a key of strategy_plain.PARTS; "input" for what the car observes; "car" for what every
// agent has (adding the steering up, the wheel, the pedals' command); null: plumbing not drawn
// (the arrows pass through it).

export const WORDS = {
  // what the car observes
  speed: ["its speed", "How fast the car goes (the speed readout)", "input"],
  theta: ["which way the road turns", "The direction of the road just ahead, compared with the car's", "input"],
  dist: ["distance to each tile ahead", "How far away each of the 8 road tiles it sees is", "input"],
  kappa: ["how sharp each bend is", "The curvature of the road at each tile ahead", "input"],
  border: ["red-and-white kerbs ahead", "Where a sharp corner (with a kerb) is among the tiles ahead", "input"],
  yaw_rate: ["how fast it is turning", "How quickly the car is rotating right now", "input"],
  off_road: ["wheels on the grass", "How many of its wheels are on the grass", "input"],
  turn_ahead: ["the bend beyond sight", "How much the road turns after the tiles it can see", "input"],
  near_x: ["how far from the middle", "How far the car is from the middle of the road, and to which side", "input"],
  far_x: ["where the road goes further on", "Where the road lies a few tiles further ahead, to the left or right", "input"],
  x: [null, null, null],
  y: [null, null, null],
  aim_x: [null, null, null],
  aim_y: [null, null, null],
  bearing: [null, null, null],
  gas_raw: [null, null, null],
  brake_raw: [null, null, null],
  // what it works out
  look: ["how far ahead it looks", "The distance ahead it aims at: further when it goes faster", "align_heading"],
  aim_weight: ["the point it aims at", "The spot on the road, one look-ahead away, that it steers towards", "align_heading"],
  aim_term: ["steer towards that point", "Steering that points the car at the spot it aims at", "align_heading"],
  heading_term: ["turn with the road", "Steering that follows the direction of the road", "align_heading"],
  damping_term: ["calm its own turning", "Steering against its own turning, so that it does not wobble", "align_heading"],
  centre_term: ["steer back to the middle", "Steering back towards the middle when it drifts to one side", "centre_line"],
  lookahead_term: ["steer for the road further on", "Steering towards where the road goes further ahead, more when fast", "look_ahead"],
  recovery_term: ["steer back harder on the grass", "Extra steering back towards the road while its wheels are on the grass", "grass_recovery"],
  astray: ["is it off the road?", "Whether it is on the grass or turned far away from the road", "grass_recovery"],
  goal_speed: ["the speed the pedals work to", "Its aimed speed, or a slow speed while it is off the road", "throttle"],
  raw_steer_limited: ["steering kept gentle", "The steering, never more than a share of full lock", "smooth_steering"],
  corner_sq: ["a safe speed for each bend", "For each bend ahead, the speed it can take it at, allowing for the braking on the way", "corner_speed"],
  beyond_sq: ["a safe speed beyond sight", "The same for the bend after the tiles it can see", "corner_speed"],
  target_speed: ["the speed it aims for", "The speed that lets it take every bend it can see", "corner_speed"],
  capped_speed: ["kept under your limit", "The aimed speed, never above the limit you gave", "speed_cap"],
  corner_brake: ["extra brake at sharp corners", "Extra braking before a sharp corner when it is too fast", "brake_before_corners"],
  speed_error: ["how much faster it should go", "The speed it aims for minus the speed it has", "throttle"],
  grip: ["less gas while steering", "It eases off the gas while steering, so the wheels keep their grip", "throttle"],
  // what every agent has, and what it does
  raw_steer: ["all steering added up", "Every steering idea above, added together", "car"],
  steer: ["the steering wheel", "The steering it asks for, within the wheel's lock", "car"],
  gas: ["the gas pedal", "How hard it presses the gas", "throttle"],
  brake: ["the brake pedal", "How hard it presses the brake", "throttle"],
};

// The bands, top to bottom: the steering parts, then the speed parts, then the pedals.
export const PART_ORDER = ["align_heading", "centre_line", "look_ahead", "grass_recovery", "smooth_steering",
  "corner_speed", "target_speed", "speed_cap", "brake_before_corners", "throttle"];

// The band of a part no instruction asked for says what the part does and why it is there.
export const ORIGIN_TITLE = { added: "added so the car can drive", default: "part of every agent" };
export const PART_TITLE = {
  centre_line: "Staying in the middle", align_heading: "Following the road ahead",
  look_ahead: "Looking further ahead when fast", grass_recovery: "Getting back onto the road",
  smooth_steering: "Steering smoothly", corner_speed: "Slowing for bends", target_speed: "Holding a speed",
  speed_cap: "Keeping under a speed limit", brake_before_corners: "Braking before sharp corners",
  throttle: "Using the pedals",
};

// A name this table does not know, in words: "lane_gain" -> "lane gain".
export function wordsOf(name) {
  const known = WORDS[name];
  if (known && known[0]) return { label: known[0], hover: known[1], part: known[2] };
  return { label: name.replace(/_/g, " "), hover: `“${name}”, a quantity the structure computes`, part: null };
}

// Whether the diagram leaves the name out (the arrows pass through it).
export const isPlumbing = (name) => Object.hasOwn(WORDS, name) && WORDS[name][0] === null;
