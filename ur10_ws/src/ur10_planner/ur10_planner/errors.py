"""Exceptions of the ur10_planner core: malformed poses, bad timings, refused goals, settings.

``except PlannerError`` (a ``ValueError``) catches everything the planner refuses. Two of
them are also the ur10_kinematics error of the same fault, so a handler of either family
catches them: :class:`RotationNotOrthonormalError` is a
:class:`~ur10_kinematics.errors.NotOrthonormalError` and :class:`UnreachableGoalError` an
:class:`~ur10_kinematics.errors.UnreachablePoseError`. The text says which input failed and
why.
"""

from __future__ import annotations

from ur10_kinematics.errors import NotOrthonormalError, UnreachablePoseError


class PlannerError(ValueError):
    """Base class of every error raised by ur10_planner."""


class InvalidPoseError(PlannerError):
    """A pose is malformed (shape, NaN / inf, last row not [0, 0, 0, 1]) or in a foreign frame."""


class RotationNotOrthonormalError(InvalidPoseError, NotOrthonormalError):
    """A pose's rotation is further from SO(3) than the planner repairs (see segment module)."""


class InvalidTimingError(PlannerError):
    """A duration or a speed / acceleration limit is missing, negative, NaN or inconsistent."""


class UnreachableGoalError(PlannerError, UnreachablePoseError):
    """A goal (or a point of the path to it) has no inverse-kinematics solution."""


class InvalidConfigError(PlannerError):
    """A planner node setting is missing, out of range or inconsistent (see config module)."""


class JointLimitPathError(PlannerError):
    """The joint path the arm would follow to a goal crosses a joint's position limit."""


class SingularPathError(PlannerError):
    """A path passes a singularity that the controller's damping cannot follow closely."""


REJECTION_KINDS = ('invalid', 'unreachable', 'joint_limit', 'singular')
"""Why a goal is refused, as :attr:`GoalRejectedError.kind` names it."""


def rejection_kind(err: Exception) -> str:
    """Return which of :data:`REJECTION_KINDS` a planner error is."""
    if isinstance(err, UnreachablePoseError):
        return 'unreachable'
    if isinstance(err, JointLimitPathError):
        return 'joint_limit'
    if isinstance(err, SingularPathError):
        return 'singular'
    return 'invalid'


class GoalRejectedError(PlannerError):
    """The planner refuses a goal; the message is its rejection line (source, goal, reason).

    Attributes:
        kind: one of :data:`REJECTION_KINDS` (what an action result reports).
    """

    def __init__(self, message: str, kind: str = 'invalid') -> None:
        """Hold the rejection line and its kind."""
        super().__init__(message)
        self.kind = kind
