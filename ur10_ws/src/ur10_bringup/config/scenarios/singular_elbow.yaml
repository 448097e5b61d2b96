# Elbow singularity (q3 = 0: the arm stretched, the wrist point on the reach sphere), passed
# next to: a straight line tangent to the reach boundary. Built around q_mid = [0.3, 0.4,
# -0.0005, -0.6, 1.3, 0.2] rad (q3 = -0.5 mrad, sigma_min(J) = 1.2e-4): start and goal are the
# tool pose of q_mid moved back and forth along the twist J(q_mid) [0, 0, 0, 0, 1, 0] (joint 5
# alone), so the tool moves 18 cm while it turns by 115 degrees; the turning carries the wrist
# point out to the reach sphere and back. The exact joint path along the line goes q3 = -0.297
# -> -0.0005 (mid-motion) -> -0.412 rad, elbow-down all along: it bounces off full stretch (the
# line is 37 nm inside the boundary there) at bounded joint speeds (0.4x the limits) but with
# ~500 rad/s^2 of joint acceleration. Motion 3 s (quintic) from 0.5 s after the planner's first
# joint state. Offline, the damped controller cuts the bounce short (min |q3| 0.084 rad,
# sigma_min 0.020 < 0.04: damped; |ep| <= 1.1 mm) and then tracks again; the undamped eq 52
# stays within the speed limits here (0.4x) but steps its commands at ~80 rad/s^2 (8x the
# controller's acceleration limit). Gains Kp = Ko = 2 /s; the planner holds the goal 1.5 s.
# test_singularities.py runs it through the lockstep graph and checks the bag.
# ur10_scenario is read by the graph script and the offline simulation, not by a node (rcl
# accepts only node sections in a params file, so it is written as one).
ur10_scenario:
  ros__parameters:
    description: "Elbow singularity: a line tangent to the reach boundary, 0.5 mrad from stretch"
    settle_time: 3.0

/**:
  ros__parameters:
    model: report

sim_node:
  ros__parameters:
    rate_hz: 500.0
    command_timeout: 0.1
    initial_positions: [0.362408659320329, 0.530047406183969, -0.297203965054246,
                            -0.483933316383125, 0.239155052772595, 0.252460337351402]

planner_node:
  ros__parameters:
    rate_hz: 100.0
    goal_position: [-0.19184081665227, 0.282580355134721, 1.309000823787321]
    goal_euler: [1.858854665066808, 1.02069984550123, -3.054416107492385]
    goal_euler_convention: xyz_intrinsic
    duration: 3.0
    start_delay: 0.5
    exit_when_done: true
    hold_time: 1.5

controller_node:
  ros__parameters:
    kp: [2.0, 2.0, 2.0]
    ko: [2.0, 2.0, 2.0]
    desired_timeout: 0.1
    # lockstep only: wall seconds a joint state waits for its desired sample (default 0.5),
    # longer so that a planner starved by a loaded machine never makes the run diverge
    lockstep_wait: 2.0
