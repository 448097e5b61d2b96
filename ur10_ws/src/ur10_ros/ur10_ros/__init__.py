"""ROS 2 plumbing shared by the UR10 node modules: topic names, CDR wire codec, node helpers.

``topics`` and ``wire`` import no rclpy (the analysis reads bags with them); ``node`` holds the
rclpy helpers every node module uses (parameters, conversions, diagnostics, executors).
"""
