"""Singularities and the damped inverse differential model (requirements section 3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ur10_kinematics import (
    CB3_UR10,
    damping_for,
    DEFAULT_MAX_DAMPING,
    DEFAULT_SIGMA_THRESHOLD,
    forward_kinematics,
    geometric_jacobian,
    solve_inverse_differential,
    UR_FROM_REPORT_OFFSET,
)

OFFSET = np.asarray(UR_FROM_REPORT_OFFSET)


def regular_q(rng: np.random.Generator) -> np.ndarray:
    """A configuration well away from every singularity (sigma_min > 0.1)."""
    while True:
        q = rng.uniform(-np.pi, np.pi, 6)
        if np.linalg.svd(geometric_jacobian(q), compute_uv=False)[-1] > 0.1:
            return q


def shoulder_singular_q(rng: np.random.Generator) -> np.ndarray:
    """Report-model q with the wrist centre on the line r == d4 (u5 = 0 in UR's convention)."""
    g = CB3_UR10
    while True:
        q_ur = rng.uniform(-np.pi, np.pi, 6)
        s234 = -(g.a2 * math.cos(q_ur[1]) + g.a3 * math.cos(q_ur[1] + q_ur[2])) / g.d5
        if abs(s234) <= 1.0:
            q_ur[3] = math.asin(s234) - q_ur[1] - q_ur[2]
            return q_ur - OFFSET


def singular_q(kind: str, rng: np.random.Generator) -> np.ndarray:
    if kind == 'shoulder':
        return shoulder_singular_q(rng)
    q = rng.uniform(-np.pi, np.pi, 6)
    q[2 if kind == 'elbow' else 4] = 0.0
    return q


@pytest.mark.parametrize('kind', ['elbow', 'wrist', 'shoulder'])
def test_singularities_are_detected(kind: str, rng: np.random.Generator) -> None:
    twist = np.array([0.1, -0.2, 0.05, 0.3, 0.1, -0.2])
    for _ in range(50):
        q = singular_q(kind, rng)
        J_base = geometric_jacobian(q)
        s = np.linalg.svd(J_base, compute_uv=False)
        assert s[-1] < 1e-10
        assert s[-2] > 1e-4  # one rank lost (the three kinds are independent)
        sol = solve_inverse_differential(J_base, twist)
        assert sol.rank < 6 and sol.rank == 5
        assert sol.sigma_min < 1e-10
        assert sol.damped and sol.damping == pytest.approx(DEFAULT_MAX_DAMPING, rel=1e-6)
        assert sol.condition_number > 1e9
        assert np.all(np.isfinite(sol.q_dot))
        # Bounded: no joint speed beyond |twist| / (2 lambda) in the damped directions plus
        # |twist| / sigma_5 in the others.
        assert np.linalg.norm(sol.q_dot) <= np.linalg.norm(twist) * (
            1.0 / s[-2] + 1.0 / (2 * DEFAULT_MAX_DAMPING)) + 1e-9


def test_regular_configurations_have_full_rank(rng: np.random.Generator) -> None:
    for _ in range(50):
        sol = solve_inverse_differential(geometric_jacobian(regular_q(rng)), np.zeros(6))
        assert sol.rank == 6 and not sol.damped
        assert sol.manipulability == pytest.approx(np.prod(sol.singular_values))
        assert np.all(np.diff(sol.singular_values) <= 0.0)


def test_exact_inverse_away_from_singularities(rng: np.random.Generator) -> None:
    for _ in range(200):
        q = regular_q(rng)
        J_base = geometric_jacobian(q)
        twist = rng.normal(size=6)
        sol = solve_inverse_differential(J_base, twist)
        assert sol.damping == 0.0
        np.testing.assert_allclose(J_base @ sol.q_dot, twist, atol=1e-10)
        np.testing.assert_allclose(sol.q_dot, np.linalg.solve(J_base, twist), atol=1e-9)


def test_joint_velocity_moves_the_tool_by_the_twist(rng: np.random.Generator) -> None:
    # End to end with forward kinematics: q + q_dot dt moves the tool point by v dt.
    q = regular_q(rng)
    twist = np.array([0.05, -0.02, 0.03, 0.0, 0.0, 0.0])
    q_dot = solve_inverse_differential(geometric_jacobian(q), twist).q_dot
    dt = 1e-6
    dp = forward_kinematics(q + q_dot * dt)[:3, 3] - forward_kinematics(q)[:3, 3]
    np.testing.assert_allclose(dp / dt, twist[:3], atol=1e-6)


def test_damping_is_continuous_and_monotone() -> None:
    th, lam_max = DEFAULT_SIGMA_THRESHOLD, DEFAULT_MAX_DAMPING
    sigma = np.linspace(0.0, 2 * th, 20001)
    lam = np.array([damping_for(s) for s in sigma])
    assert np.all(lam >= 0.0)
    assert np.all(lam[sigma >= th] == 0.0)
    assert lam[0] == pytest.approx(lam_max)
    assert np.all(np.diff(lam) <= 0.0)  # monotone: more damping as sigma falls
    assert np.max(np.abs(np.diff(lam))) < 1e-3 * lam_max  # no jump anywhere
    # lambda^2 is C1 at the threshold: its slope vanishes as sigma -> threshold.
    eps = 1e-6 * th
    assert damping_for(th - eps) ** 2 / eps < 1e-6
    assert damping_for(th, th, lam_max) == 0.0
    assert damping_for(0.5 * th, 0.1, 0.2) == pytest.approx(0.2 * (1 - (0.5 * th / 0.1) ** 2))


def test_solution_is_continuous_across_the_threshold(rng: np.random.Generator) -> None:
    # Scale the smallest singular value of a fixed J through the threshold: q_dot and the
    # reported damping change continuously, and damping starts exactly below the threshold.
    U, s, Vt = np.linalg.svd(geometric_jacobian(regular_q(rng)))
    twist = rng.normal(size=6)
    th = DEFAULT_SIGMA_THRESHOLD
    sigmas = np.linspace(1.5 * th, 1e-6, 3000)
    prev = None
    damping = []
    for smin in sigmas:
        s2 = s.copy()
        s2[-1] = smin
        sol = solve_inverse_differential(U @ np.diag(s2) @ Vt, twist)
        damping.append(sol.damping)
        assert sol.damped == (smin < th)
        if prev is not None:
            assert np.linalg.norm(sol.q_dot - prev) < 0.05 * (1 + np.linalg.norm(prev))
        prev = sol.q_dot
    assert np.all(np.diff(damping) >= 0.0)
    # The damped component stays bounded: |q_dot| <= |twist| (1/sigma_5 + 1/(2 lambda_max))
    # once damping is large; at sigma -> 0 the singular direction is dropped.
    assert np.linalg.norm(prev) < np.linalg.norm(twist) * (1 / s[-2] + 1 / th)


def test_damped_solution_at_singularity_is_the_filtered_inverse(rng: np.random.Generator) -> None:
    # At an exact singularity J q_dot = U diag(s^2 / (s^2 + lambda^2)) U^T twist, and a twist
    # along the lost direction gives no motion at all.
    q = singular_q('wrist', rng)
    J_base = geometric_jacobian(q)
    U, s, Vt = np.linalg.svd(J_base)
    reachable = U[:, :5] @ np.array([0.1, 0.2, -0.1, 0.05, 0.1])
    sol = solve_inverse_differential(J_base, reachable)
    lam = DEFAULT_MAX_DAMPING
    filt = np.where(s > 1e-6, s * s / (s * s + lam * lam), 0.0)
    np.testing.assert_allclose(J_base @ sol.q_dot, U @ (filt * (U.T @ reachable)), atol=1e-12)
    blocked = U[:, 5]
    sol = solve_inverse_differential(J_base, blocked)
    np.testing.assert_allclose(sol.q_dot, 0.0, atol=1e-6)


def test_the_loops_lapack_calls_equal_numpys_public_functions() -> None:
    from ur10_kinematics.differential import _singular_values, _solve, damped_solve
    rng = np.random.default_rng(7)
    for _ in range(500):
        J = rng.normal(size=(6, 6))
        x = rng.normal(size=6)
        np.testing.assert_array_equal(_singular_values(J), np.linalg.svd(J, compute_uv=False))
        np.testing.assert_array_equal(_solve(J, x), np.linalg.solve(J, x))
    # Damped near a singularity: the full SVD path, unchanged.
    J = np.diag([1.0, 1.0, 1.0, 1.0, 1.0, 1e-6])
    q_dot, s, lam = damped_solve(J, np.ones(6), 0.04, 0.04)
    assert lam > 0.0 and s[-1] == 1e-6 and abs(q_dot[-1]) < 1e3
    # A singular J with a threshold of 0 (no damping): numpy's own error, as before.
    with pytest.raises(np.linalg.LinAlgError), np.errstate(invalid='ignore'):
        _solve(np.zeros((6, 6)), np.ones(6))
