# sim_node: every parameter at its default, generated from its schema (python -m ur10_bringup.param_docs --write).
# ros2 run ur10_sim sim_node --ros-args --params-file <this file>
sim_node:
  ros__parameters:
    # joint convention (DH preset) of the joint states it publishes: 'ur' (UR's, as ur_robot_driver) or 'report' (the report's); every node of a graph must agree
    model: 'ur'
    # prefix of the joint and frame names, as ur_robot_driver's tf_prefix (e.g. 'arm1_': arm1_shoulder_pan_joint, arm1_base, arm1_tool0); every node of one arm must agree
    tf_prefix: ''
    # hardware_id of the /diagnostics status (the arm simulated)
    hardware_id: 'ur10'
    # a second publisher on a loop topic stops this node; it resumes once the extra publisher has been gone this long (docs/security.md) [s]
    writer_clear_time: 0.5
    # joint_states and integration rate [Hz]
    rate_hz: 500.0
    # the arm stops after this long without a command [s]
    command_timeout: 0.1
    # start configuration in the model convention; unset: the report's [0, 0.5, 1.2, -0.3, pi/2, 0] in the model convention [rad]
    # initial_positions: []
    # start at this tool position (base frame) instead, by inverse kinematics [m]
    # initial_tool_position: []
    # orientation of that start pose as a unit quaternion [x, y, z, w] (or give initial_tool_euler)
    # initial_tool_orientation_xyzw: []
    # orientation of that start pose as Euler angles in initial_tool_euler_convention [rad]
    # initial_tool_euler: []
    # 'xyz_intrinsic' (Rx Ry Rz) or 'rpy' (Rz Ry Rx)
    initial_tool_euler_convention: 'xyz_intrinsic'
    # IK branch of the start pose: the solution closest to this configuration; unset: initial_positions [rad]
    # initial_branch_reference: []
    # header frame_id of joint_states, without tf_prefix (empty, as ur_robot_driver)
    frame_id: ''
    # deterministic mode: publish /clock and step only when the command answering the last joint_states has arrived
    lockstep: false
    # lockstep: wall seconds to wait for that command before stepping without one [s]
    lockstep_timeout: 5.0
