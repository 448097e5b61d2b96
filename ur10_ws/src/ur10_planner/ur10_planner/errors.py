"""Errors raised by the ur10_planner core.

Every error is a subclass of :class:`PlannerError` (itself a ``ValueError``), so callers can
catch the whole family or one precise kind. Messages name the offending argument and value.
"""

from __future__ import annotations


class PlannerError(ValueError):
    """Base class of every error raised by ur10_planner."""


class InvalidPoseError(PlannerError):
    """A pose has the wrong shape, holds NaN / inf, or its last row is not [0, 0, 0, 1]."""


class RotationNotOrthonormalError(InvalidPoseError):
    """A pose's rotation is further from SO(3) than the planner repairs (see segment module)."""


class InvalidTimingError(PlannerError):
    """A duration or a speed / acceleration limit is missing, negative, NaN or inconsistent."""


class UnreachableGoalError(PlannerError):
    """A goal (or a point of the path to it) has no inverse-kinematics solution."""


class InvalidConfigError(PlannerError):
    """A planner node setting is missing, out of range or inconsistent (see config module)."""


class GoalRejectedError(PlannerError):
    """The planner refuses a goal; the message is its rejection line (source, goal, reason)."""
