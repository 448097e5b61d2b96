# The first motion of the timeline example (config/timelines/replace_cancel_scale.yaml): a
# 0.32 m line across the front of the arm, tool pointing down as at the start (m; no
# frame_id: the planner's frame).
defaults: {max_linear_speed: 0.2, max_linear_acceleration: 0.5, max_angular_speed: 0.5,
           max_angular_acceleration: 1.0}
motions:
  - {name: across, type: lin, position: [-0.69, 0.16, 0.65]}
