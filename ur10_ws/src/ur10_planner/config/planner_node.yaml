# Scenario-independent parameters of planner_node (ur10_planner). Use with
#   planner_node --ros-args --params-file config/planner_node.yaml [-p name:=value ...]
# Every parameter is described in ur10_planner/planner_node.py. Floats must be written with a
# decimal point (1.0, not 1): the parameters are typed.
planner_node:
  ros__parameters:
    model: ur                   # 'ur' (UR's joint convention) or 'report' (SPEC section 1)
    frame_id: base              # the DH base frame = UR's 'base' (not base_link)
    hardware_id: ur10           # hardware_id of the /diagnostics status
    rate_hz: 100.0              # Hz
    # No goal here: the node waits for goal_pose messages. A scenario sets, e.g.:
    # goal_position: [0.5, 0.3, 0.8]                  # m, in frame_id
    # goal_orientation_xyzw: [1.0, 0.0, 0.0, 0.0]     # or:
    # goal_euler: [1.2188, -1.5549, 1.5741]           # rad
    goal_euler_convention: xyz_intrinsic              # Rx Ry Rz (CoppeliaSim) or 'rpy'
    duration: 0.0               # s; 0 = shortest duration within the limits below
    max_linear_speed: 0.25      # m/s (0 = no limit)
    max_angular_speed: 0.5      # rad/s
    max_linear_acceleration: 0.5    # m/s^2
    max_angular_acceleration: 1.0   # rad/s^2
    min_duration: 0.5           # s
    start_delay: 0.0            # s after the first joint_states
    exit_when_done: false
    hold_time: 1.0              # s of final pose before exit_when_done exits
    path_samples: 100           # poses per segment in planned_path
    reachability_samples: 50    # IK checks along each new segment
    wait_for_subscribers: 0     # start the parameter goal only with this many subscribers
