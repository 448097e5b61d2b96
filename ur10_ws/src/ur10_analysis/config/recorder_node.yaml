# recorder_node: every parameter at its default, generated from its schema (python -m ur10_bringup.param_docs --write).
# ros2 run ur10_analysis recorder_node --ros-args --params-file <this file>
recorder_node:
  ros__parameters:
    # bag folder to create (must not exist or be empty); '': ./ur10_bag_<date-time>
    output_dir: ''
    # topics to record, relative names resolved in the node's namespace; 'name' for the graph's topics, 'name:pkg/msg/Type' for others
    topics: ['joint_states', 'forward_velocity_controller/commands', 'desired_pose', 'desired_twist', 'planned_path', 'goal_pose', 'tcp_pose', 'controller_node/controller_state', 'speed_scaling_state_broadcaster/speed_scaling', 'execute_motion/_action/status', 'execute_motion/_action/feedback', '/diagnostics']
    # time between forced writes of the pending data to disk (bounds the loss on SIGKILL) [s]
    flush_period: 0.5
    # bag storage plugin
    storage: 'mcap'
    # subscription history depth (messages) per topic
    queue_depth: 10000
    # time between checks for new publishers (offered QoS) [s]
    discovery_period: 0.2
    # after SIGINT / SIGTERM, longest time spent recording what the subscriptions still hold before the bag is closed [s]
    stop_drain_time: 5.0
    # prefix of the joint and frame names, as ur_robot_driver's tf_prefix (e.g. 'arm1_': arm1_shoulder_pan_joint, arm1_base, arm1_tool0); every node of one arm must agree
    tf_prefix: ''
