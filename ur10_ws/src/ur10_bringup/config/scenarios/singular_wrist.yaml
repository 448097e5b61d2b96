# Wrist singularity (q5 = 0: the axes of joints 4 and 6 line up), passed through.
# Start and goal differ in q5 only: start q = [0, 0.5, 1.2, -0.3, +0.25, 0] rad, goal = the tool
# pose at the same q with q5 = -0.25 (4.6 cm and 29 degrees away). The straight line with the
# quintic time law (3 s, motion from 0.5 s after the planner's first joint state) is not the arc
# that turning q5 alone draws: the exact joint path along the line keeps q5 > 0, passes within
# 2.9 mrad of q5 = 0 (sigma_min(J) = 1.2e-3) in the middle of the motion and turns q4 and q6 by
# about pi there within a fraction of a millisecond (a wrist flip, > 1e4 rad/s). The damped
# controller (sigma_min < 0.04) takes q5 through 0 instead (offline: min |q5| 0.15 mrad,
# sigma_min 7e-5, |ep| <= 2.5 mm, |eo| <= 2.5 mrad) and ends at the goal configuration; the
# undamped eq 52 peaks at ~285x the joint speed limits (joint 4). Gains Kp = Ko = 2 /s, so that
# the error left by the pass is gone (< 1e-5) by the end of the planner's 1.5 s hold.
# test_singularities.py runs it through the lockstep graph and checks the bag.
# ur10_scenario is read by the graph script and the offline simulation, not by a node (rcl
# accepts only node sections in a params file, so it is written as one).
ur10_scenario:
  ros__parameters:
    description: "Wrist singularity: q5 +0.25 -> -0.25 rad along a straight line, through q5 = 0"
    settle_time: 3.0

/**:
  ros__parameters:
    model: report

sim_node:
  ros__parameters:
    rate_hz: 500.0
    command_timeout: 0.1
    initial_positions: [0.0, 0.5, 1.2, -0.3, 0.25, 0.0]

planner_node:
  ros__parameters:
    rate_hz: 100.0
    goal_position: [-0.253274725281722, 0.978831794573101, 0.587829278226387]
    goal_euler: [-2.970796326794897, -1.320796326794896, 0.0]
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
