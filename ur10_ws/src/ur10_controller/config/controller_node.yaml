# controller_node parameters (ros2 run ur10_controller controller_node --ros-args
#   --params-file <this file>). Values are the defaults; see README.md for units and ranges.
controller_node:
  ros__parameters:
    model: ur                # 'ur' (UR's convention, a real UR) or 'report' (the report's)
    kp: [0.5, 0.5, 0.5]      # position gain Kp, 1/s (scalar, 3 diagonal values or 3x3)
    ko: [1.0, 1.0, 1.0]      # orientation gain Ko, 1/s
    sigma_threshold: 0.04    # smallest singular value of J where damping starts
    max_damping: 0.04        # damping at an exact singularity
    velocity_scale: 1.0      # fraction of the joint speed limits the command may use
    desired_timeout: 0.1     # s: older desired input -> hold the last desired pose
    joint_state_timeout: 0.1 # s: no joint_states this long -> zero command (watchdog)
    max_joint_state_age: 0.5 # s: refuse older joint_states stamps (0: off; unsynchronized clocks)
    frame_id: base           # frame of tcp_pose and tracking_error (DH base = UR's base)
    hardware_id: ur10        # hardware_id of the /diagnostics status
    state_publish_rate: 50.0 # Hz: highest rate of tcp_pose (tracking_error: every answer)
