# planner_node: every parameter at its default, generated from its schema (python -m ur10_bringup.param_docs --write).
# ros2 run ur10_planner planner_node --ros-args --params-file <this file>
planner_node:
  ros__parameters:
    # joint convention (DH preset) of joint_states: 'ur' (UR's, as ur_robot_driver) or 'report' (the report's); every node of a graph must agree
    model: 'ur'
    # frame of the published poses and of goal_position (the DH base frame, UR's 'base'; goal_pose may also use 'base_link')
    frame_id: 'base'
    # hardware_id of the /diagnostics status (the arm planned for)
    hardware_id: 'ur10'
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
    # peak tool speed of a limit-timed move (0: none) [m/s]
    max_linear_speed: 0.25
    # peak tool angular speed (0: none) [rad/s]
    max_angular_speed: 0.5
    # peak tool acceleration (0: none) [m/s^2]
    max_linear_acceleration: 0.5
    # peak tool angular acceleration (0: none) [rad/s^2]
    max_angular_acceleration: 1.0
    # shortest limit-timed move [s]
    min_duration: 0.5
    # wait after the first joint_states before the parameter goal starts [s]
    start_delay: 0.0
    # exit when the motion is done (after hold_time)
    exit_when_done: false
    # final pose held this long before exit_when_done exits [s]
    hold_time: 1.0
    # poses per segment in planned_path
    path_samples: 100
    # IK checks along each new segment (0: the goal only)
    reachability_samples: 50
    # the parameter goal starts only when desired_pose and desired_twist have this many subscribers (0: do not wait)
    wait_for_subscribers: 0
    # deterministic mode (with use_sim_time and sim_node lockstep): samples on a grid of 1 / rate_hz from the first joint state, published up to two periods ahead of each joint state, instead of the rate_hz timer
    lockstep: false
