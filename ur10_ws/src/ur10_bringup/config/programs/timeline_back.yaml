# The timeline example's queued motion (it is cancelled half way): back across (m, rad).
defaults: {max_linear_speed: 0.2, max_linear_acceleration: 0.5, max_angular_speed: 0.5,
           max_angular_acceleration: 1.0}
motions:
  - {name: back, type: lin, position: [-0.69, -0.16, 0.65],
     orientation_xyzw: [0.70710678, 0.70710678, 0.0, 0.0]}
