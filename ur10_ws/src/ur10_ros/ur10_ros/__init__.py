"""ROS 2 plumbing shared by the UR10 node modules: topic names, CDR wire codec, node helpers.

``topics``, ``wire`` and ``params`` import no rclpy (the analysis and the configs use them);
``ros_node`` holds the rclpy helpers every node module uses (parameters, conversions,
diagnostics, executors), ``testing_node`` those the node tests share (a domain, a node
process's start and stop, /diagnostics statuses).
"""
