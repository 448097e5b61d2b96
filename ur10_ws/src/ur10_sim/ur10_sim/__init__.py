"""Kinematic UR10 simulator: joint velocity commands in, joint states out.

Stands in for ur_robot_driver; the integration itself is ur10_kinematics.simulator.
"""
