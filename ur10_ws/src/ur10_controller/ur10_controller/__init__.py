"""ur10_controller: the report's eq 52 pose control law (numpy core) and its ROS 2 node.

Core (no ROS)::

    from ur10_controller import ControllerConfig, PoseController, pose_control_law
    config = ControllerConfig.create(Kp=0.5, Ko=1.0, model='report')
    out = pose_control_law(q, p_des, R_des, v_des, w_des, config)   # out.q_dot in rad/s

The offline closed-loop simulation lives in :mod:`ur10_controller.offline` (it also needs the
planner core, ur10_planner) and scenario files are read by :mod:`ur10_controller.scenario`.
"""

from ur10_controller.control_law import (
    AccelerationLimiter,
    ControllerConfig,
    ControlOutput,
    CycleStatus,
    gain_matrix,
    invert_L,
    limit_acceleration,
    pose_control_law,
    PoseController,
    zero_output,
)
from ur10_controller.errors import ControllerError, InvalidGainError, InvalidScenarioError

__all__ = [
    'AccelerationLimiter', 'ControllerConfig', 'ControllerError', 'ControlOutput',
    'CycleStatus', 'gain_matrix', 'InvalidGainError', 'InvalidScenarioError', 'invert_L',
    'limit_acceleration', 'pose_control_law', 'PoseController', 'zero_output',
]
