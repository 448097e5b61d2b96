# The example motion program config/programs/pick_and_place.yaml through the whole node graph, from
# UR's home-like pose (UR convention, rad). The planner plans the program at the first joint
# state, runs it, holds its end for 1 s and exits; the graph settles for settle_time more (the
# final error then decays below 1e-6 m / rad).
ur10_scenario:
  ros__parameters:
    description: "Motion program pick_and_place.yaml: ptp, lin, circ and blends"
    settle_time: 6.0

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
    program_file: package://ur10_bringup/config/programs/pick_and_place.yaml
    start_delay: 1.0
    exit_when_done: true
    hold_time: 1.0

controller_node:
  ros__parameters:
    kp: [2.0, 2.0, 2.0]  # s^-1: errors decay by e in 0.5 s (the report's 0.5 is slow)
    ko: [2.0, 2.0, 2.0]
    desired_timeout: 0.1
