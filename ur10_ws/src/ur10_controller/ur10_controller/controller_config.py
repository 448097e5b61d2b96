"""Parameters of the eq 52 controller: :class:`ControllerConfig`, validated, and its defaults.

:meth:`ControllerConfig.create` builds it from the node's parameters (or a scenario file) and
refuses invalid values; the law (:mod:`ur10_controller.law`), the acceleration limit
(:mod:`ur10_controller.rate_limiter`) and the controller that runs both
(:mod:`ur10_controller.pose_controller`) read it. No ROS.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import functools
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_controller.errors import InvalidGainError
from ur10_kinematics import DEFAULT_MAX_DAMPING, DEFAULT_SIGMA_THRESHOLD, DHModel, get_model

DEFAULT_MAX_JOINT_ACCELERATION = 10.0
"""rad/s^2, every joint: the default bound on how fast the command may change."""


def gain_matrix(gain: ArrayLike, name: str) -> NDArray[np.float64]:
    """Return a (3, 3) gain matrix (1/s) from a scalar, a 3-vector (diagonal) or a 3x3 matrix.

    Example: ``gain_matrix([0.5, 0.5, 1.0], 'Kp')`` is ``diag(0.5, 0.5, 1.0)``.

    Raises:
        InvalidGainError: non-finite, wrong shape, or not positive semi-definite (a negative
            gain makes the error grow).
    """
    try:
        g = np.asarray(gain, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InvalidGainError(f'{name} must be numeric, got {gain!r}') from err
    if g.shape == ():
        g = float(g) * np.eye(3)
    elif g.shape == (3,):
        g = np.diag(g)
    elif g.shape == (9,):
        g = g.reshape(3, 3)
    if g.shape != (3, 3):
        raise InvalidGainError(f'{name} must be a scalar, 3 values or a 3x3 matrix, got '
                               f'shape {np.shape(gain)}')
    if not np.all(np.isfinite(g)):
        raise InvalidGainError(f'{name} contains NaN or inf: {g.tolist()}')
    eig = np.linalg.eigvalsh(0.5 * (g + g.T))
    if eig.min() < 0.0:
        raise InvalidGainError(f'{name} must be positive (semi-)definite; its symmetric part has '
                               f'eigenvalue {eig.min():.3g} < 0: the error would grow')
    return g


def acceleration_limits(value: ArrayLike) -> NDArray[np.float64]:
    """Return the (6,) joint acceleration bounds, rad/s^2, from one value or six.

    Raises:
        InvalidGainError: not 1 or 6 numbers, NaN, or not > 0 (inf means unlimited).
    """
    try:
        acc: NDArray[np.float64] = np.array(
            np.broadcast_to(np.asarray(value, dtype=np.float64), (6,)))
    except (TypeError, ValueError) as err:
        raise InvalidGainError(f'max_joint_acceleration must be 1 or 6 numbers (rad/s^2), '
                               f'got {value!r}') from err
    if np.any(np.isnan(acc)) or np.any(acc <= 0.0):
        raise InvalidGainError(f'max_joint_acceleration must be > 0 rad/s^2 (inf: '
                               f'unlimited), got {acc.tolist()}')
    return acc


@dataclass(frozen=True)
class ControllerConfig:
    """Parameters of the control law.

    Attributes:
        Kp: (3, 3) position gain, 1/s.
        Ko: (3, 3) orientation gain, 1/s.
        model: the kinematic model (limits and preset).
        sigma_threshold: smallest singular value of J below which damping starts.
        max_damping: damping reached at an exact singularity.
        velocity_scale: fraction (0, 1] of the model's joint speed limits the command may use.
        use_damping: False gives the plain eq 52 (J^-1 by SVD, no damping): for comparisons
            only, it blows up at singularities.
        enforce_velocity_limits: False leaves q_dot unscaled and unramped, the raw law (for
            comparisons only).
        max_joint_acceleration: (6,) rad/s^2, bound on the change of the command per second
            (inf: no bound); applied by
            :class:`~ur10_controller.pose_controller.PoseController`.
    """

    Kp: NDArray[np.float64] = field(default_factory=lambda: 0.5 * np.eye(3))
    Ko: NDArray[np.float64] = field(default_factory=lambda: 1.0 * np.eye(3))
    model: DHModel = field(default_factory=lambda: get_model('report'))
    sigma_threshold: float = DEFAULT_SIGMA_THRESHOLD
    max_damping: float = DEFAULT_MAX_DAMPING
    velocity_scale: float = 1.0
    use_damping: bool = True
    enforce_velocity_limits: bool = True
    max_joint_acceleration: NDArray[np.float64] = field(
        default_factory=lambda: np.full(6, DEFAULT_MAX_JOINT_ACCELERATION))

    @functools.cached_property
    def gain_lists(self) -> tuple[list[list[float]], list[list[float]]]:
        """Kp and Ko (1/s) as nested lists of floats, for the per-cycle arithmetic."""
        return self.Kp.tolist(), self.Ko.tolist()

    @functools.cached_property
    def speed_limits(self) -> NDArray[np.float64]:
        """(6,) rad/s: the speed limit per joint the command may use (velocity_scale applied)."""
        limits: NDArray[np.float64] = self.model.velocity_limits * self.velocity_scale
        return limits

    @functools.cached_property
    def inverse_speed_limits(self) -> list[float]:
        """1 / (velocity_scale x the model's speed limit) per joint, s/rad."""
        inverse: list[float] = (1.0 / self.speed_limits).tolist()
        return inverse

    @classmethod
    def create(cls, Kp: ArrayLike = 0.5, Ko: ArrayLike = 1.0, model: str | DHModel = 'report',
               sigma_threshold: float = DEFAULT_SIGMA_THRESHOLD,
               max_damping: float = DEFAULT_MAX_DAMPING, velocity_scale: float = 1.0,
               use_damping: bool = True,
               enforce_velocity_limits: bool = True,
               max_joint_acceleration: ArrayLike = DEFAULT_MAX_JOINT_ACCELERATION
               ) -> ControllerConfig:
        """Build and validate a configuration (gains as scalars, 3-vectors or 3x3, 1/s).

        ``max_joint_acceleration`` (rad/s^2) is one value for every joint or six values, each
        > 0 (inf: unlimited).

        Raises:
            InvalidGainError: bad gains or limits.
            UnknownModelError: unknown model preset.
        """
        if not (math.isfinite(sigma_threshold) and sigma_threshold > 0.0):
            raise InvalidGainError(f'sigma_threshold must be > 0, got {sigma_threshold}')
        if not (math.isfinite(max_damping) and max_damping >= 0.0):
            raise InvalidGainError(f'max_damping must be >= 0, got {max_damping}')
        if not (math.isfinite(velocity_scale) and 0.0 < velocity_scale <= 1.0):
            raise InvalidGainError(f'velocity_scale must be in (0, 1], got {velocity_scale}')
        acc = acceleration_limits(max_joint_acceleration)
        return cls(Kp=gain_matrix(Kp, 'Kp'), Ko=gain_matrix(Ko, 'Ko'), model=get_model(model),
                   sigma_threshold=float(sigma_threshold), max_damping=float(max_damping),
                   velocity_scale=float(velocity_scale), use_damping=use_damping,
                   enforce_velocity_limits=enforce_velocity_limits,
                   max_joint_acceleration=acc)
