# planner_node: every parameter at its default, generated from its schema (python -m ur10_bringup.param_docs --write).
# ros2 run ur10_planner planner_node --ros-args --params-file <this file>
planner_node:
  ros__parameters:
    # joint convention (DH preset) of joint_states: 'ur' (UR's, as ur_robot_driver) or 'report' (the report's); every node of a graph must agree
    model: 'ur'
    # prefix of the joint and frame names, as ur_robot_driver's tf_prefix (e.g. 'arm1_': arm1_shoulder_pan_joint, arm1_base, arm1_tool0); every node of one arm must agree
    tf_prefix: ''
    # hardware_id of the /diagnostics status (the arm planned for)
    hardware_id: 'ur10'
    # a second publisher on a loop topic stops this node; it resumes once the extra publisher has been gone this long (docs/security.md) [s]
    writer_clear_time: 0.5
    # frame of the published poses and of goal_position, without tf_prefix (the DH base frame, UR's 'base'; goals may also use 'base_link')
    frame_id: 'base'
    # publishing rate of desired_pose / desired_twist; keep it well above 1 / the controller's desired_timeout [Hz]
    rate_hz: 100.0
    # goal [x, y, z] in frame_id; unset: wait for goal_pose messages [m]
    # goal_position: []
    # goal orientation as a unit quaternion [x, y, z, w] (or give goal_euler)
    # goal_orientation_xyzw: []
    # goal orientation as three Euler angles in goal_euler_convention (or give goal_orientation_xyzw) [rad]
    # goal_euler: []
    # 'xyz_intrinsic': R = Rx Ry Rz (CoppeliaSim, the report's X0 / Xf); 'rpy': R = Rz(yaw) Ry(pitch) Rx(roll)
    goal_euler_convention: 'xyz_intrinsic'
    # duration of each move; 0: the shortest within the limits [s]
    duration: 0.0
    # peak tool speed of a limit-timed move (a limit-timed move needs all four speed and acceleration limits > 0) [m/s]
    max_linear_speed: 0.25
    # peak tool angular speed of a limit-timed move [rad/s]
    max_angular_speed: 0.5
    # peak tool acceleration of a limit-timed move (the centripetal part of a curve takes at most half of it) [m/s^2]
    max_linear_acceleration: 0.5
    # peak tool angular acceleration of a limit-timed move [rad/s^2]
    max_angular_acceleration: 1.0
    # peak path jerk of a limit-timed move (speed changes are smooth: no acceleration steps) [m/s^3]
    max_linear_jerk: 5.0
    # peak angular jerk of a limit-timed move [rad/s^3]
    max_angular_jerk: 10.0
    # joint speeds a limit-timed move keeps within, 1 value or 6 (UR joint order; at most the model's limits); where a path would exceed them it is slowed there, not refused [rad/s]
    max_joint_speed: [1.6, 1.6, 2.4, 2.4, 2.4, 2.4]
    # joint accelerations a limit-timed move keeps within, 1 value or 6 [rad/s^2]
    max_joint_acceleration: [5.0]
    # shortest limit-timed move [s]
    min_duration: 0.5
    # motion program (YAML: lin / circ / ptp motions, blends, limits; docs/motion_programs.md) run as the parameter goal: an absolute path, one relative to the working directory, or 'package://<package>/<path>'; '' : none
    program_file: ''
    # timeline (YAML: goals sent, cancels and speed_scaling changes at set times after the first joint_states; docs/motion_programs.md) for repeatable runs: a path or 'package://<package>/<path>'; '' : none
    events_file: ''
    # a path through a singularity is refused when the controller's damped feed-forward would fall this far behind it along the pass (a pass the damping rides through costs a few mm, the feedback takes most of it back; one it cannot pass costs the rest of the path) [m]
    singular_position_tolerance: 0.02
    # the same for the orientation [rad]
    singular_orientation_tolerance: 0.1
    # the controller's sigma_threshold (where its damping starts), for the singular check
    sigma_threshold: 0.04
    # the controller's max_damping, for the singular check
    max_damping: 0.04
    # wait after the first joint_states before the parameter goal starts (with an events_file: after the first tick with wait_for_subscribers subscribers, the timeline's origin) [s]
    start_delay: 0.0
    # exit when the motion is done (after hold_time)
    exit_when_done: false
    # final pose held this long before exit_when_done exits [s]
    hold_time: 1.0
    # poses per segment in planned_path
    path_samples: 100
    # not used any more: the planner follows the IK along the whole path (kept so that older parameter files load)
    reachability_samples: 50
    # the parameter goal starts only when desired_pose and desired_twist have this many subscribers (0: do not wait)
    wait_for_subscribers: 0
    # deterministic mode (with use_sim_time and sim_node lockstep): samples on a grid of 1 / rate_hz from the first joint state, published up to two periods ahead of each joint state, instead of the rate_hz timer
    lockstep: false
    # execute_motion goals: a tracking error |ep| above this for longer than path_tolerance_time aborts the goal (PATH_TOLERANCE) [m]
    path_position_tolerance: 0.02
    # execute_motion goals: the same for |eo| [rad]
    path_orientation_tolerance: 0.1
    # execute_motion goals: how long a path tolerance may be exceeded [s]
    path_tolerance_time: 0.2
    # execute_motion goals: |ep| the arm must be within after the planned end for SUCCEEDED [m]
    goal_position_tolerance: 0.002
    # execute_motion goals: the same for |eo| [rad]
    goal_orientation_tolerance: 0.01
    # execute_motion goals: time after the planned end to be within the goal tolerances, else GOAL_TOLERANCE [s]
    goal_time_tolerance: 5.0
    # factor on the plan's speed, times the last value on speed_scaling_state_broadcaster/speed_scaling (a UR speed slider); 0 pauses on the path
    speed_scaling: 1.0
