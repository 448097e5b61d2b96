"""Errors raised by the ur10_kinematics core.

Every error is a subclass of :class:`KinematicsError` (itself a ``ValueError``), so callers can
catch the whole family or one precise kind. Messages name the offending argument and value.
"""

from __future__ import annotations


class KinematicsError(ValueError):
    """Base class of every error raised by ur10_kinematics."""


class InvalidInputError(KinematicsError):
    """An argument has the wrong shape, a wrong type, or holds NaN or inf."""


class NotOrthonormalError(KinematicsError):
    """A rotation matrix is further from SO(3) than the accepted tolerance."""


class InvalidQuaternionError(KinematicsError):
    """A quaternion is zero, non-finite, or too far from unit norm."""


class UnreachablePoseError(KinematicsError):
    """No joint configuration of the model reaches the requested tool pose."""


class UnreachablePathError(UnreachablePoseError):
    """A pose of a sequence of poses (a path) has no joint configuration.

    Attributes:
        index: which pose of the sequence (0-based).
        reason: the :class:`UnreachablePoseError` message of that pose alone.
    """

    def __init__(self, index: int, reason: str) -> None:
        """Name the pose ``index`` and why it is unreachable."""
        super().__init__(f'pose {index} of the path: {reason}')
        self.index = index
        self.reason = reason


class UnknownModelError(KinematicsError):
    """A model preset name is not one of the known presets."""


class JointLimitError(KinematicsError):
    """A joint configuration lies outside the model's position limits."""
