# report_4_3 at 1 kHz: the same experiment as report_4_3.yaml with sim_node (joint_states and
# integration, so the controller's answers too) at rate_hz 1000 instead of 500; everything
# else is identical (the planner's desired samples stay at 100 Hz). Used by
# benchmarks/bench_load.py and ur10_bringup/test/test_load.py (1 kHz, with and without a busy
# process on one core).
#
# The report's section 4.3 experiment (requirements section 5), through the whole node graph.
# Start: X0, goal: Xf, both given as position (m) + Euler angles (rad) as CoppeliaSim reports
# them: R = Rx(a) Ry(b) Rz(g) ('xyz_intrinsic'). Gains Kp = 0.5, Ko = 1 as in the report.
# Motion: 10 s (quintic time law); the planner then holds Xf for 1 s and exits, and the graph
# script lets the controller settle for ur10_scenario.settle_time more seconds.
# ur10_scenario is read by the graph script and the offline simulation, not by a node (rcl
# accepts only node sections in a params file, so it is written as one).
ur10_scenario:
  ros__parameters:
    description: "Report section 4.3 at 1 kHz: X0 -> Xf, Kp = 0.5, Ko = 1, 10 s + settling"
    settle_time: 15.0

/**:
  ros__parameters:
    # UR's joint convention, as a real arm publishes it: X0 and Xf are Cartesian, so the
    # results are those of 'report' (the report's joint numbers: q_report = q_ur + [pi/2,
    # pi/2, 0, pi/2, 0, 0]).
    model: ur

sim_node:
  ros__parameters:
    rate_hz: 1000.0  # 1 kHz (report_4_3.yaml: 500)
    command_timeout: 0.1
    initial_tool_position: [1.06034935, 0.53317201, 0.56651503]
    initial_tool_euler: [0.30910149216651917, -0.4955812096595764, 0.5295810699462891]
    initial_tool_euler_convention: xyz_intrinsic
    # IK branch of the start (UR convention): shoulder q1 ~ -2.81 rad (report: -1.24), elbow
    # q3 ~ +0.33 rad. (From the other shoulder branch, q5 < 0, every Xf solution has q5 > 0:
    # the straight line would cross the elbow and wrist singularities: the planner refuses
    # it.)
    initial_branch_reference: [-2.7707963267948966, -0.3707963267948966, 0.3, -2.0707963267948966, 1.7, -1.5]

planner_node:
  ros__parameters:
    rate_hz: 100.0  # desired samples, as in report_4_3.yaml
    goal_position: [-0.22134912, 0.14831257, 1.37516093]
    goal_euler: [1.218836784362793, -1.554880142211914, 1.5740549564361572]
    goal_euler_convention: xyz_intrinsic
    duration: 10.0
    start_delay: 1.0
    exit_when_done: true
    hold_time: 1.0

controller_node:
  ros__parameters:
    kp: [0.5, 0.5, 0.5]
    ko: [1.0, 1.0, 1.0]
    desired_timeout: 0.1
