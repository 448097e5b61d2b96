"""The joints along a planned tool path: limits crossed, singular passes, joint rates.

Given tool poses densely along a path (parameter u: metres of path, or seconds), with the
path's twist per unit u, :func:`joint_path` follows the inverse kinematics continuously from
the arm's present joints (:func:`ur10_kinematics.continuous_inverse_kinematics_along`: a
joint never jumps by a turn), and computes what the controller would command per unit u:
the damped inverse of the twist, as eq 52's damping does it (``lambda = max_damping (1 -
(sigma / sigma_threshold)^2)`` below the threshold). From it the planner:

* refuses a path whose continuous joint path crosses a joint's position limit
  (:meth:`JointPath.check_limits`): a path each of whose poses has a solution within the
  limits may still need a joint to wind past its limit to follow it;
* refuses a path through a singularity that the damping cannot follow closely
  (:meth:`JointPath.check_singular_passes`): where the damping acts, the part of the twist it
  gives up, integrated along the pass, is how far the feed-forward alone would fall behind
  the path there; above the tolerance the path is refused (the feedback recovers less than
  that, but the arm would leave the path by that order);
* bounds the path speed where joint speeds or accelerations would exceed their limits
  (``q_dot = q_u u_dot``, ``q_ddot = q_u u_ddot + q_uu u_dot^2``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ur10_kinematics import (
    continuous_inverse_kinematics_along,
    DHModel,
    forward_kinematics_and_jacobian,
    UnreachablePathError,
)
from ur10_kinematics.differential import SINGULAR_RANK_TOLERANCE
from ur10_planner.errors import JointLimitPathError, SingularPathError, UnreachableGoalError

Array = NDArray[np.float64]

JUMP_TOLERANCE = 0.2
"""rad: a step of the exact joint path this far from what its rate predicts is a branch change
at a singularity (the rate is not differenced across it)."""


@dataclass(frozen=True)
class JointPath:
    """The joints along a sampled path, and the damped joint rates per unit of its parameter.

    Attributes:
        u: (N,) the path parameter of each sample (m or s).
        q: (N, 6) the continuous joint path (rad, model convention).
        q_u: (N, 6) damped joint rate per unit u (rad/m or rad/s).
        q_uu: (N, 6) its derivative by u (differenced, never across a branch change).
        sigma_min: (N,) smallest singular value of J.
        residual: (N, 6) the twist per unit u the damped rate does not give (m, rad per u).
        model: the kinematic model.
        sigma_threshold: where damping starts.
    """

    u: Array
    q: Array
    q_u: Array
    q_uu: Array
    sigma_min: Array
    residual: Array
    model: DHModel
    sigma_threshold: float

    def check_limits(self, label: str, where: Callable[[int], str]) -> None:
        """Refuse a joint path outside the model's position limits.

        Args:
            label: the motion, for the message.
            where: the sample index -> where on the path (text).

        Raises:
            JointLimitPathError: the first sample beyond a limit: joint, value, limit, where.
        """
        lo, hi = self.model.lower_limits, self.model.upper_limits
        beyond = (self.q < lo - 1e-9) | (self.q > hi + 1e-9)
        if not beyond.any():
            return
        i, j = (int(x) for x in np.argwhere(beyond)[0])
        limit = hi[j] if self.q[i, j] > hi[j] else lo[j]
        raise JointLimitPathError(
            f'{label}: {self.model.joint_names[j]} would pass its limit {limit:+.4f} rad '
            f'(reaching {self.q[i, j]:+.4f} rad) {where(i)}, following the path continuously '
            'from the present joints')

    def check_singular_passes(self, label: str, where: Callable[[int], str],
                              position_tolerance: float, orientation_tolerance: float) -> None:
        """Refuse a pass through a singularity that the damping cannot follow closely.

        Raises:
            SingularPathError: the twist given up along a damped pass, integrated, exceeds
                position_tolerance (m) or orientation_tolerance (rad).
        """
        damped = self.sigma_min < self.sigma_threshold
        if not damped.any():
            return
        lin = np.linalg.norm(self.residual[:, :3], axis=1)
        ang = np.linalg.norm(self.residual[:, 3:], axis=1)
        du = np.diff(self.u)
        for start, stop in _runs(damped):
            lo, hi = max(start - 1, 0), min(stop + 1, len(self.u))
            seg = slice(lo, hi - 1)
            lost_p = float(np.sum(0.5 * (lin[lo:hi - 1] + lin[lo + 1:hi]) * du[seg]))
            lost_o = float(np.sum(0.5 * (ang[lo:hi - 1] + ang[lo + 1:hi]) * du[seg]))
            if lost_p > position_tolerance or lost_o > orientation_tolerance:
                i = start + int(np.argmin(self.sigma_min[start:stop]))
                raise SingularPathError(
                    f'{label} passes a singularity {where(i)} (sigma_min '
                    f'{self.sigma_min[i]:.2g}): the damped controller would fall '
                    f'{lost_p * 1e3:.2f} mm / {lost_o * 1e3:.2f} mrad behind the path there '
                    f'(tolerance {position_tolerance * 1e3:g} mm / '
                    f'{orientation_tolerance * 1e3:g} mrad); move the path away from it, or '
                    'use a ptp')


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """``[(start, stop), ...]`` of the runs of True in a boolean array."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def damped_rates(J: Array, X: Array, sigma_threshold: float, max_damping: float
                 ) -> tuple[Array, Array]:
    """Return ``(q_u, sigma_min)``: eq 52's damped inverse of twists X (N, 6) at J (N, 6, 6).

    The same damping as :func:`ur10_kinematics.differential.damped_solve`, for N at once.
    """
    U, S, Vt = np.linalg.svd(J)
    smin = S[:, -1]
    ratio = smin / sigma_threshold
    lam = np.where(smin < sigma_threshold, max_damping * (1.0 - ratio * ratio), 0.0)
    gain = np.where(S > SINGULAR_RANK_TOLERANCE, S / (S * S + (lam * lam)[:, None]), 0.0)
    coords = np.einsum('nji,nj->ni', U, X) * gain
    q_u: Array = np.einsum('nji,nj->ni', Vt, coords)
    return q_u, smin


def joint_path(T_all: Array, X_u: Array, u: Array, q_start: Array, model: DHModel,
               sigma_threshold: float, max_damping: float, breaks: Sequence[int],
               label: str, where: Callable[[int], str]) -> JointPath:
    """Follow the IK along sampled poses and compute the damped joint rates per unit u.

    Args:
        T_all: (N, 4, 4) tool poses along the path (m, base frame), in order.
        X_u: (N, 6) the path's twist ``[v; w]`` per unit u (base axes).
        u: (N,) the path parameter of each sample, non-decreasing.
        q_start: (6,) the joints the arm starts from (rad).
        model: the kinematic model.
        sigma_threshold: the controller's sigma_threshold (see the module docstring).
        max_damping: the controller's max_damping.
        breaks: sample indices where a new smooth part starts (pieces meeting there share
            their end sample): the rate is not differenced across them.
        label: the motion, for messages.
        where: the sample index -> where on the path (text).

    Raises:
        UnreachableGoalError: a pose no configuration reaches (which one, and why).
    """
    try:
        Q = continuous_inverse_kinematics_along(T_all, q_start, model)
    except UnreachablePathError as err:
        raise UnreachableGoalError(f'{label} is unreachable {where(err.index)}: '
                                   f'{err.reason}') from err
    _, J = forward_kinematics_and_jacobian(Q, model)
    q_u, smin = damped_rates(J, X_u, sigma_threshold, max_damping)
    residual = X_u - np.einsum('nij,nj->ni', J, q_u)
    # Differences of the rate along u, within each smooth run (never across a break or a
    # branch change, where the exact joint path steps).
    du = np.diff(u)
    predicted = 0.5 * (q_u[1:] + q_u[:-1]) * du[:, None]
    jumps = np.flatnonzero(np.max(np.abs(np.diff(Q, axis=0) - predicted), axis=1)
                           > JUMP_TOLERANCE) + 1
    cuts = sorted({0, len(u), *breaks, *jumps.tolist()})
    q_uu = np.zeros_like(q_u)
    for a, b in zip(cuts[:-1], cuts[1:]):
        if b - a >= 2 and u[b - 1] > u[a]:
            q_uu[a:b] = np.gradient(q_u[a:b], u[a:b], axis=0)
    return JointPath(u=u, q=Q, q_u=q_u, q_uu=q_uu, sigma_min=smin, residual=residual,
                     model=model, sigma_threshold=sigma_threshold)
