"""Inverse differential kinematics: joint velocities for a tool twist, safe near singularities.

``q_dot = J^-1 V`` (report eq 20) is exact away from singularities; near them it is replaced by
a damped least-squares inverse whose damping is zero while the smallest singular value of J is
above a threshold and grows smoothly (C1) as it falls below it (Nakamura / Maciejewski style):

    lambda^2 = lambda_max^2 * (1 - (sigma_min / sigma_threshold)^2)^2   if sigma_min < threshold
    q_dot    = V diag(sigma_i / (sigma_i^2 + lambda^2)) U^T twist
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_kinematics.errors import InvalidInputError
from ur10_kinematics.validation import as_finite_array

_SVD_VALUES: Any
_SOLVE_VECTOR: Any
try:
    # numpy.linalg's own LAPACK gufuncs: np.linalg.svd and solve call these after type checks
    # and an errstate context that cost about twice the 6x6 work itself at the loop's rate.
    from numpy.linalg import _umath_linalg
    _SVD_VALUES = _umath_linalg.svd
    _SOLVE_VECTOR = _umath_linalg.solve1
except (ImportError, AttributeError):  # another numpy layout: the public functions
    _SVD_VALUES = _SOLVE_VECTOR = None

DEFAULT_SIGMA_THRESHOLD = 0.04
"""Smallest singular value of J (mixed m and rad units) below which damping starts."""

DEFAULT_MAX_DAMPING = 0.04
"""lambda_max: the damping reached at an exact singularity (same units as sigma)."""

SINGULAR_RANK_TOLERANCE = 1e-6
"""Singular values below this count as lost rank."""


@dataclass(frozen=True)
class DifferentialSolution:
    """Result of :func:`solve_inverse_differential`.

    Attributes:
        q_dot: joint velocities in rad/s, shape (6,).
        singular_values: of J, descending, shape (6,).
        manipulability: Yoshikawa's measure sqrt(det(J J^T)) = product of singular values.
        damping: lambda applied (0 away from singularities).
        rank: number of singular values above SINGULAR_RANK_TOLERANCE.
    """

    q_dot: NDArray[np.float64]
    singular_values: NDArray[np.float64]
    manipulability: float
    damping: float
    rank: int

    @property
    def sigma_min(self) -> float:
        """Smallest singular value of J."""
        return float(self.singular_values[-1])

    @property
    def damped(self) -> bool:
        """True when damping was applied (near a singularity)."""
        return self.damping > 0.0

    @property
    def condition_number(self) -> float:
        """sigma_max / sigma_min (inf at a singularity)."""
        smin = self.sigma_min
        return float('inf') if smin <= 0.0 else float(self.singular_values[0] / smin)


def damping_for(sigma_min: float, sigma_threshold: float = DEFAULT_SIGMA_THRESHOLD,
                max_damping: float = DEFAULT_MAX_DAMPING) -> float:
    """Return lambda (>= 0) for a smallest singular value: 0 above the threshold, C1 below."""
    if sigma_min >= sigma_threshold:
        return 0.0
    ratio = sigma_min / sigma_threshold
    return float(max_damping * (1.0 - ratio * ratio))


def solve_inverse_differential(J: ArrayLike, twist: ArrayLike,
                               sigma_threshold: float = DEFAULT_SIGMA_THRESHOLD,
                               max_damping: float = DEFAULT_MAX_DAMPING) -> DifferentialSolution:
    """Return joint velocities for a desired twist, damped only near singularities.

    Args:
        J: (6, 6) geometric Jacobian of the tool point, base axes (see geometric_jacobian).
        twist: (6,) desired ``[v; w]`` of the tool point, m/s and rad/s, base axes.
        sigma_threshold: singular value below which damping starts (> 0).
        max_damping: damping at an exact singularity (>= 0; 0 means
            no damping at all, so only for analysis).

    Returns:
        A :class:`DifferentialSolution`; with zero damping its q_dot solves J q_dot = twist
        exactly.

    Raises:
        InvalidInputError: wrong shapes, NaN / inf, or non-positive threshold.
    """
    Ja = as_finite_array(J, 'J', shape=(6, 6))
    v = as_finite_array(twist, 'twist', shape=(6,))
    if not sigma_threshold > 0.0 or not max_damping >= 0.0:
        raise InvalidInputError(
            f'sigma_threshold must be > 0 and max_damping >= 0, got {sigma_threshold}, '
            f'{max_damping}')
    q_dot, s, lam = damped_solve(Ja, v, sigma_threshold, max_damping)
    return DifferentialSolution(
        q_dot=q_dot, singular_values=s, manipulability=float(np.prod(s)), damping=lam,
        rank=int(np.sum(s > SINGULAR_RANK_TOLERANCE)))


def damped_solve(J: NDArray[np.float64], twist: NDArray[np.float64], sigma_threshold: float,
                 max_damping: float
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """The unchecked core of :func:`solve_inverse_differential`, for control loops.

    Inputs must already be valid (6, 6) and (6,) float arrays (no checks: this runs at the
    controller rate). Returns ``(q_dot, singular_values, damping)``.
    """
    s = _singular_values(J)
    if s[-1] >= sigma_threshold:
        # Well-conditioned: the exact inverse of eq 20 (an LU solve is cheaper than U, V).
        exact = _solve(J, twist)
        return exact, s, 0.0
    U, s_full, Vt = np.linalg.svd(J)
    s = np.asarray(s_full, dtype=np.float64)
    lam = damping_for(float(s[-1]), sigma_threshold, max_damping)
    gain = np.where(s > SINGULAR_RANK_TOLERANCE, s / (s * s + lam * lam), 0.0)
    damped: NDArray[np.float64] = Vt.T @ ((U.T @ twist) * gain)
    return damped, s, lam


def _singular_values(J: NDArray[np.float64]) -> NDArray[np.float64]:
    """The singular values of a finite (6, 6) float64 J, descending (as np.linalg.svd)."""
    if _SVD_VALUES is not None:
        s: NDArray[np.float64] = _SVD_VALUES(J)
        if np.isfinite(s[-1]):
            return s
    # No gufunc, or LAPACK did not converge: the public function (it raises LinAlgError).
    return np.asarray(np.linalg.svd(J, compute_uv=False), dtype=np.float64)


def _solve(J: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """J^-1 b for a well-conditioned (6, 6) float64 J (as np.linalg.solve)."""
    if _SOLVE_VECTOR is not None:
        x: NDArray[np.float64] = _SOLVE_VECTOR(J, b)
        if np.isfinite(x).all():
            return x
    # (a singular J: numpy's error. The loop never gets here: it solves only when
    # sigma_min >= sigma_threshold > 0.)
    return np.asarray(np.linalg.solve(J, b), dtype=np.float64)
