"""recorder_node's parameters, described once (no rclpy: the docs generator reads them)."""

from __future__ import annotations

from ur10_ros.params import Param, ParameterSchema, tf_prefix_param
from ur10_ros.topics import DEFAULT_TOPIC_TYPES

RECORDER_PARAMETERS = ParameterSchema('recorder_node', 'ur10_analysis', [
    Param('output_dir', '', '', "bag folder to create (must not exist or be empty); '': "
          './ur10_bag_<date-time>'),
    Param('topics', tuple(DEFAULT_TOPIC_TYPES), '', "topics to record, relative names resolved "
          "in the node's namespace; 'name' for the graph's topics, 'name:pkg/msg/Type' for "
          'others', kind='str[]'),
    Param('flush_period', 0.5, 's', 'time between forced writes of the pending data to disk '
          '(bounds the loss on SIGKILL)', low=0.01, high=60.0),
    Param('storage', 'mcap', '', 'bag storage plugin', choices=('mcap',)),
    Param('queue_depth', 10000, '', 'subscription history depth (messages) per topic', low=1,
          high=100000),
    Param('discovery_period', 0.2, 's', 'time between checks for new publishers (offered QoS)',
          low=0.01, high=60.0),
    Param('stop_drain_time', 5.0, 's', 'after SIGINT / SIGTERM, longest time spent recording '
          'what the subscriptions still hold before the bag is closed', low=0.0, high=60.0),
    tf_prefix_param(),
])
"""Every recorder_node parameter, declared by the node."""

TF_PREFIX_KEY = 'ur10.tf_prefix'
"""Key of the recorder's tf_prefix in the bag's metadata.yaml ``custom_data``: the arm's
prefix as the recorder was told it, for readers that cannot infer it from the joint names."""
