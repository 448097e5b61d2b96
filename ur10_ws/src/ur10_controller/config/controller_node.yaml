# controller_node: every parameter at its default, generated from its schema (python -m ur10_bringup.param_docs --write).
# ros2 run ur10_controller controller_node --ros-args --params-file <this file>
controller_node:
  ros__parameters:
    # joint convention (DH preset) of joint_states: 'ur' (UR's, as ur_robot_driver) or 'report' (the report's); every node of a graph must agree
    model: 'ur'
    # prefix of the joint and frame names, as ur_robot_driver's tf_prefix (e.g. 'arm1_': arm1_shoulder_pan_joint, arm1_base, arm1_tool0); every node of one arm must agree
    tf_prefix: ''
    # hardware_id of the /diagnostics status (the arm controlled)
    hardware_id: 'ur10'
    # a second publisher on a loop topic stops this node; it resumes once the extra publisher has been gone this long (docs/security.md) [s]
    writer_clear_time: 0.5
    # position gain Kp: a scalar, 3 diagonal values or a row-major 3x3 matrix, positive (semi-)definite [1/s]
    kp: 0.5
    # orientation gain Ko: a scalar, 3 diagonal values or a row-major 3x3 matrix, positive (semi-)definite [1/s]
    ko: 1.0
    # bound on the change of the command per second, 1 or 6 values > 0 (.inf: none) [rad/s^2]
    max_joint_acceleration: 10.0
    # smallest singular value of J where damping starts
    sigma_threshold: 0.04
    # damping at an exact singularity
    max_damping: 0.04
    # fraction of the joint speed limits the command may use
    velocity_scale: 1.0
    # desired input older than this is stale (the last desired pose is held, feedback only) [s]
    desired_timeout: 0.1
    # watchdog: a zero command after this long without joint states (not in lockstep) [s]
    joint_state_timeout: 0.1
    # refuse joint states stamped longer ago than this on our clock (0: off, for unsynchronized clocks; not in lockstep) [s]
    max_joint_state_age: 0.5
    # frame of tcp_pose and controller_state, without tf_prefix (the DH base frame, UR's base)
    frame_id: 'base'
    # highest rate of tcp_pose, on the joint-state stamps (0: never) [Hz]
    state_publish_rate: 50.0
    # deterministic mode (with use_sim_time and sim_node lockstep): times are message stamps, and a joint state is answered once a complete desired pose + twist pair stamped after it has arrived
    lockstep: false
    # lockstep: wall seconds a joint state waits for its desired sample (the planner may have exited); keep it below sim_node's lockstep_timeout [s]
    lockstep_wait: 0.5
    # zero velocity until commands has this many subscribers and tcp_pose and controller_state this many minus one (0: do not wait)
    wait_for_subscribers: 0
