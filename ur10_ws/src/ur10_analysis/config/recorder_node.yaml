# recorder_node parameters: `recorder_node --ros-args --params-file recorder_node.yaml`
# (override output_dir per run: `-p output_dir:=bags/run1`).
/**:
  ros__parameters:
    output_dir: ''                 # '' = ./ur10_bag_<date-time>; must not exist or be empty
    topics:                        # relative names; 'name:pkg/msg/Type' for extra topics
      - joint_states
      - forward_velocity_controller/commands
      - desired_pose
      - desired_twist
      - planned_path
      - goal_pose
      - tcp_pose
      - tracking_error
      - /diagnostics
    flush_period: 0.5              # s between forced writes to disk (data lost on SIGKILL)
    storage: mcap
    queue_depth: 10000             # subscription depth per topic: 20 s at 500 Hz of lag
    discovery_period: 0.2          # s between checks for new publishers
