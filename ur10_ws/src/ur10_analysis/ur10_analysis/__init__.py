"""ur10_analysis: recording and ROS-free replay analysis of the UR10 node graph.

Library use (no ROS needed)::

    from ur10_analysis.bag_reader import read_bag
    from ur10_analysis.metrics import compute_metrics
    data = read_bag('bags/run1')            # numpy time series per topic
    m = compute_metrics(data)     # m.run: its numbers (RunMetrics); m.values: as metrics.json

``ur10_analysis.analyze.analyze`` runs the whole pipeline (metrics, plots, animation,
report); ``ur10_analysis.salvage.salvage_bag`` repairs a bag whose recorder was killed. Only
``recorder_node`` imports rclpy.
"""
