# A pick-and-place cycle in the planner's frame (UR's base by default; no frame_id, so it runs
# on an arm of any tf_prefix), tool pointing down (m, rad; see docs/motion_programs.md). A ptp to the approach pose above the pick, a slow lin down to the
# pick, a lin up that blends into a circular arc around to above the place (turning the tool
# by a quarter turn about the vertical on the way), blending into the lin down to the place.
defaults: {max_linear_speed: 0.25, max_linear_acceleration: 1.0, max_angular_speed: 0.5,
           max_angular_acceleration: 1.0}
motions:
  - {name: approach, type: ptp, position: [-0.70, -0.20, 0.60],
     orientation_xyzw: [0.70710678, 0.70710678, 0.0, 0.0]}
  - {name: pick, type: lin, position: [-0.70, -0.20, 0.40], max_linear_speed: 0.1}
  - {name: lift, type: lin, position: [-0.70, -0.20, 0.60], blend_radius: 0.05}
  - {name: carry, type: circ, interim_position: [-0.90, 0.0, 0.60], position: [-0.70, 0.20, 0.60],
     orientation_xyzw: [0.0, 1.0, 0.0, 0.0], blend_radius: 0.05}
  - {name: place, type: lin, position: [-0.70, 0.20, 0.40], max_linear_speed: 0.1}
