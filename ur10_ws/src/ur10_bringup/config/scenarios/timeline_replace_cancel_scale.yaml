# A timeline through the whole node graph (config/timelines/replace_cancel_scale.yaml): the
# planner starts a line, is slowed to half speed, has its goal replaced without a stop, goes
# back to full speed, queues a second program, cancels it half way and finally goes back to
# the start pose. Every event is applied at the planner's sample of its time, so a --lockstep
# run equals the offline run (ur10_offline) to 1e-9 rad.
ur10_scenario:
  ros__parameters:
    description: "Timeline: speed scaling, a replace, a queue, a cancel and a last goal"
    settle_time: 4.0

/**:
  ros__parameters:
    model: ur

sim_node:
  ros__parameters:
    rate_hz: 500.0
    command_timeout: 0.1
    initial_positions: [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]

planner_node:
  ros__parameters:
    rate_hz: 100.0
    program_file: package://ur10_bringup/config/programs/timeline_line.yaml
    events_file: package://ur10_bringup/config/timelines/replace_cancel_scale.yaml
    start_delay: 0.5
    exit_when_done: true
    hold_time: 1.0

controller_node:
  ros__parameters:
    kp: [2.0, 2.0, 2.0]  # s^-1
    ko: [2.0, 2.0, 2.0]
    desired_timeout: 0.1
