# A 0.3 m square in a horizontal plane, its corners rounded by 0.05 m blends: the tool goes
# round without stopping (m, rad; see docs/motion_programs.md). A ptp to the first corner,
# then four lines, each blending into the next; the last one stops where the square began.
# No frame_id: the planner's frame (UR's base by default), on an arm of any tf_prefix.
defaults: {max_linear_speed: 0.2, max_linear_acceleration: 1.0, max_angular_speed: 0.5,
           max_angular_acceleration: 1.0}
motions:
  - {name: corner 1, type: ptp, position: [-0.60, -0.30, 0.50],
     orientation_xyzw: [0.70710678, 0.70710678, 0.0, 0.0]}
  - {type: lin, position: [-0.90, -0.30, 0.50], blend_radius: 0.05}
  - {type: lin, position: [-0.90, 0.00, 0.50], blend_radius: 0.05}
  - {type: lin, position: [-0.60, 0.00, 0.50], blend_radius: 0.05}
  - {type: lin, position: [-0.60, -0.30, 0.50]}
