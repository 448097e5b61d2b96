"""ur10_controller: the report's eq 52 pose control law (numpy core) and its ROS 2 node.

Core (no ROS)::

    from ur10_controller import ControllerConfig, PoseController, pose_control_law
    config = ControllerConfig.create(Kp=0.5, Ko=1.0, model='report')
    out = pose_control_law(q, p_des, R_des, v_des, w_des, config)   # out.q_dot in rad/s

Modules: :mod:`~ur10_controller.controller_config` (the validated parameters),
:mod:`~ur10_controller.law` (eq 52 for one measurement), :mod:`~ur10_controller.rate_limiter`
(the acceleration limit) and :mod:`~ur10_controller.pose_controller` (both run one
measurement at a time, with the desired-sample buffer and hold: what controller_node steps).
The offline closed-loop simulation lives in :mod:`ur10_bringup.offline` (it also needs the
planner core, ur10_planner) and scenario files are read by :mod:`ur10_bringup.scenario`.
"""

from ur10_controller.controller_config import (
    ControllerConfig,
    DEFAULT_MAX_JOINT_ACCELERATION,
    gain_matrix,
)
from ur10_controller.errors import ControllerError, InvalidGainError
from ur10_controller.law import (
    ControlOutput,
    CycleStatus,
    invert_L,
    pose_control_law,
    zero_output,
)
from ur10_controller.pose_controller import PoseController
from ur10_controller.rate_limiter import AccelerationLimiter, limit_acceleration, RAMP_MAX_DT

__all__ = [
    'AccelerationLimiter', 'ControllerConfig', 'ControllerError', 'ControlOutput',
    'CycleStatus', 'DEFAULT_MAX_JOINT_ACCELERATION', 'gain_matrix', 'InvalidGainError',
    'invert_L', 'limit_acceleration', 'pose_control_law',
    'PoseController', 'RAMP_MAX_DT', 'zero_output',
]
