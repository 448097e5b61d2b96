# Shoulder singularity, passed next to. On a UR arm it is the wrist centre o5 = p - d6 z6 in
# the plane of the axes of joints 1 and 2, i.e. o5 at distance d4 = 0.1639 m (the shoulder
# offset) from joint 1's axis; closer is unreachable. Distance to it: x = sqrt(r^2 - d4^2), r =
# distance of o5 from joint 1's axis. Built around q_mid = [0, -0.77346, 1.5, -0.3, 1.2, 0] rad
# (x = 0.49 mm, sigma_min(J) = 3.4e-4; det J = 0 at q2 = -0.77396): start and goal are the tool
# pose of q_mid moved back and forth along the twist J(q_mid) [0.6, 0, 0, 0, 0, 0] (joint 1
# alone): a 25 cm chord of the circle the tool would draw, with a 69 degree turn about the base
# z axis. The exact joint path along the line stays on one shoulder branch, x >= 0.49 mm, and
# swings joint 1 through the middle (0.74x its speed limit, ~230 rad/s^2). Motion 3 s (quintic)
# from 0.5 s after the planner's first joint state. Offline, the damped controller cuts the
# swing short (min x 3.4 cm, sigma_min 0.023 < 0.04: damped; |ep| <= 3.8 mm) and then tracks
# again; the undamped eq 52 peaks at ~5x the joint speed limits (joint 1) and ~6000 rad/s^2 and
# loses the path by 4 mm / 11 mrad. Gains Kp = Ko = 2 /s; the planner holds the goal 1.5 s.
# test_singularities.py runs it through the lockstep graph and checks the bag.
# ur10_scenario is read by the graph script and the offline simulation, not by a node (rcl
# accepts only node sections in a params file, so it is written as one).
ur10_scenario:
  ros__parameters:
    description: "Shoulder singularity: a line passing 0.49 mm from it"
    settle_time: 3.0

/**:
  ros__parameters:
    model: report

sim_node:
  ros__parameters:
    rate_hz: 500.0
    command_timeout: 0.1
    initial_positions: [-1.018058719730366, -0.874851331239088, 1.476244235870906,
                            -0.205492323160255, 1.584138512768494, 0.168780901294502]

planner_node:
  ros__parameters:
    rate_hz: 100.0
    goal_position: [-0.150700922906724, -0.196159334404358, 1.133852251257328]
    goal_euler: [1.167979333961144, 0.181037442438766, -2.901815598550753]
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
