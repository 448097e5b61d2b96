# sim_node parameters (ros2 run ur10_sim sim_node --ros-args --params-file <this file>).
# Values are the defaults; see README.md ("sim_node") for units and ranges. Parameters are
# typed: floats must be written with a decimal point (1.0, not 1), also inside arrays.
sim_node:
  ros__parameters:
    model: ur                      # 'ur' (UR's convention, as ur_robot_driver) or 'report'
                                   # (modified DH, zero pose upright): joint_states' angles
    rate_hz: 500.0                 # Hz, [1, 5000]: integration and joint_states rate
    command_timeout: 0.1           # s, [0.001, 10]: no command this long -> the arm stops
    # rad, model convention (the default: report [0, 0.5, 1.2, -0.3, pi/2, 0] in UR's)
    initial_positions: [-1.5707963267948966, -1.0707963267948966, 1.2, -1.8707963267948966, 1.5707963267948966, 0.0]
    # Start from a tool pose instead (inverse kinematics), e.g. the report's X0:
    # initial_tool_position: [1.06034935, 0.53317201, 0.56651503]       # m, base frame
    # initial_tool_orientation_xyzw: [0.0, 0.0, 0.0, 1.0]               # or:
    # initial_tool_euler: [0.30910149216651917, -0.4955812096595764, 0.5295810699462891]  # rad
    # initial_branch_reference: [0.0, 0.5, 1.2, -0.3, 1.5707963267948966, 0.0]  # IK branch
    initial_tool_euler_convention: xyz_intrinsic   # 'xyz_intrinsic' (Rx Ry Rz) or 'rpy'
    frame_id: ''                   # header frame_id of joint_states (empty, as ur_robot_driver)
    hardware_id: ur10              # hardware_id of the /diagnostics status
    lockstep: false                # deterministic mode: publish /clock, step on each answer
    lockstep_timeout: 5.0          # s, [0.001, 60]: lockstep wait before stepping anyway
