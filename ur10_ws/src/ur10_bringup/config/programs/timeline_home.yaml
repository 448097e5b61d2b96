# The timeline example's last goal, sent after the cancel: to the start pose (m, rad).
defaults: {max_linear_speed: 0.2, max_linear_acceleration: 0.5, max_angular_speed: 0.5,
           max_angular_acceleration: 1.0}
motions:
  - {name: home, type: lin, position: [-0.688414, -0.164014, 0.647008],
     orientation_xyzw: [0.70710678, 0.70710678, 0.0, 0.0]}
