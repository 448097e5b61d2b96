# The timeline example's replacement: out and down, the tool turned by 30 degrees about the
# vertical on the way (m, rad).
defaults: {max_linear_speed: 0.2, max_linear_acceleration: 0.5, max_angular_speed: 0.5,
           max_angular_acceleration: 1.0}
motions:
  - {name: detour, type: lin, position: [-0.85, 0.0, 0.55],
     orientation_xyzw: [0.5, 0.8660254, 0.0, 0.0]}
