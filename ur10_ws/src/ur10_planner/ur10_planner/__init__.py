"""ur10_planner: operational-space trajectories of the UR10 tool (numpy only, no ROS).

requirements section 4: a quintic time law, straight-line position and axis-angle orientation,
sampled as pose, twist and acceleration in the base frame; multi-waypoint plans. The planner node
(:mod:`ur10_planner.planner_node`) publishes these samples to the controller.

Public API (SI units, rad; poses are (4, 4) tool poses in the base frame)::

    from ur10_planner import CartesianSegment, CartesianPlan
    seg = CartesianSegment(T_start, T_goal, duration=10.0)
    seg = CartesianSegment.with_limits(T_start, T_goal, max_linear_speed=0.2,
                                       max_angular_speed=0.5)
    s = seg.sample(t)         # t float or (N,): s.position, s.rotation, s.twist, ...
    plan = CartesianPlan(T_start, [T_1, T_2], durations=[5.0, 5.0])
"""

from ur10_planner.errors import (
    InvalidPoseError,
    InvalidTimingError,
    PlannerError,
    RotationNotOrthonormalError,
    UnreachableGoalError,
)
from ur10_planner.plan import CartesianPlan
from ur10_planner.segment import as_pose, CartesianSegment, ORTHONORMALIZE_TOLERANCE, PlanSample
from ur10_planner.time_law import (
    minimum_duration,
    quintic,
    QUINTIC_PEAK_ACCELERATION,
    QUINTIC_PEAK_SPEED,
    quintic_scalar,
)

__all__ = [
    'as_pose', 'CartesianPlan', 'CartesianSegment', 'InvalidPoseError', 'InvalidTimingError',
    'minimum_duration', 'ORTHONORMALIZE_TOLERANCE', 'PlannerError', 'PlanSample',
    'QUINTIC_PEAK_ACCELERATION', 'QUINTIC_PEAK_SPEED', 'quintic', 'quintic_scalar',
    'RotationNotOrthonormalError', 'UnreachableGoalError',
]
