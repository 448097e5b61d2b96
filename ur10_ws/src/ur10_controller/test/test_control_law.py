"""The eq 52 core law against a direct numpy reading of requirements section 5, and its safety
margins.

The reference below is written from the definitions (np.linalg.inv(J), eo from cross
products, L from skew matrices) and deliberately shares no code with law.py except
the kinematics (forward_kinematics, geometric_jacobian, tested in ur10_kinematics).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ur10_controller import (
    ControllerConfig,
    CycleStatus,
    gain_matrix,
    InvalidGainError,
    pose_control_law,
)
from ur10_kinematics import (
    forward_kinematics,
    geometric_jacobian,
    get_model,
    rotation_from_axis_angle,
    UnknownModelError,
)

LIMITS = get_model('report').velocity_limits


def S(v: np.ndarray) -> np.ndarray:
    """Skew matrix: S(a) b = a x b."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def eq52_reference(q, p_des, R_des, v_des, w_des, Kp, Ko, model='report'):
    """q_dot = J^-1 [xd_dot + Kp ep ; L^-1 (L^T wd + Ko eo)] (requirements section 5), numpy."""
    T = forward_kinematics(q, model)
    J = geometric_jacobian(q, model)
    ne, se, ae = T[:3, 0], T[:3, 1], T[:3, 2]
    nd, sd, ad = R_des[:, 0], R_des[:, 1], R_des[:, 2]
    ep = p_des - T[:3, 3]
    eo = 0.5 * (np.cross(ne, nd) + np.cross(se, sd) + np.cross(ae, ad))
    L = -0.5 * (S(nd) @ S(ne) + S(sd) @ S(se) + S(ad) @ S(ae))
    upper = v_des + Kp @ ep
    lower = np.linalg.inv(L) @ (L.T @ w_des + Ko @ eo)
    return np.linalg.inv(J) @ np.concatenate((upper, lower)), ep, eo


def random_unit(rng: np.random.Generator) -> np.ndarray:
    u = rng.normal(size=3)
    return u / np.linalg.norm(u)


def random_regular_q(rng: np.random.Generator, model: str = 'report') -> np.ndarray:
    """A configuration well away from singularities (sigma_min of J > 0.08)."""
    while True:
        q = rng.uniform(-np.pi, np.pi, 6)
        if np.linalg.svd(geometric_jacobian(q, model), compute_uv=False)[-1] > 0.08:
            return q


def small_desired(rng, q, model='report'):
    """Desired pose a few mm / mrad from the actual one, and a slow desired twist."""
    T = forward_kinematics(q, model)
    p_des = T[:3, 3] + rng.uniform(-0.01, 0.01, 3)
    R_des = rotation_from_axis_angle(random_unit(rng), rng.uniform(0.0, 0.05)) @ T[:3, :3]
    return p_des, R_des, rng.uniform(-0.03, 0.03, 3), rng.uniform(-0.03, 0.03, 3)


def random_psd_gain(rng: np.random.Generator) -> np.ndarray:
    """A full, non-symmetric 3x3 gain whose symmetric part is positive definite."""
    A = rng.normal(size=(3, 3))
    return A @ A.T + 0.2 * np.eye(3) + 0.1 * (A - A.T)


GAIN_KINDS = ['scalar', 'vector', 'matrix']


def gains_of_kind(kind: str, rng: np.random.Generator):
    if kind == 'scalar':
        kp, ko = rng.uniform(0.1, 3.0), rng.uniform(0.1, 3.0)
        return kp, ko, kp * np.eye(3), ko * np.eye(3)
    if kind == 'vector':
        kp, ko = rng.uniform(0.1, 3.0, 3), rng.uniform(0.1, 3.0, 3)
        return kp, ko, np.diag(kp), np.diag(ko)
    kp, ko = random_psd_gain(rng), random_psd_gain(rng)
    return kp, ko, kp, ko


@pytest.mark.parametrize('model', ['report', 'ur'])
@pytest.mark.parametrize('kind', GAIN_KINDS)
def test_eq52_exactly_at_random_regular_configurations(kind: str, model: str) -> None:
    rng = np.random.default_rng(52 + GAIN_KINDS.index(kind))
    for _ in range(25):
        kp, ko, Kp, Ko = gains_of_kind(kind, rng)
        config = ControllerConfig.create(Kp=kp, Ko=ko, model=model)
        q = random_regular_q(rng, model)
        p_des, R_des, v_des, w_des = small_desired(rng, q, model)
        out = pose_control_law(q, p_des, R_des, v_des, w_des, config)
        ref, ep, eo = eq52_reference(q, p_des, R_des, v_des, w_des, Kp, Ko, model)
        assert out.status is CycleStatus.OK, (out.status, out.sigma_min, out.scale)
        np.testing.assert_allclose(out.q_dot, ref, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(out.ep, ep, rtol=0, atol=1e-15)
        np.testing.assert_allclose(out.eo, eo, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(out.T_base_tool, forward_kinematics(q, model), atol=1e-15)
        assert out.damping == 0.0 and out.scale == 1.0 and not out.L_damped
        assert out.sigma_min > 0.08


def test_eq52_with_larger_orientation_errors_still_exact() -> None:
    # L differs from the identity far more at 1 rad than at a few mrad: a law that replaced
    # L^-1 (L^T wd + Ko eo) by (wd + Ko eo) would pass the small-error test but not this one.
    rng = np.random.default_rng(7)
    config = ControllerConfig.create(Kp=0.5, Ko=1.0)
    for angle in (0.3, 0.8, 1.2):
        q = random_regular_q(rng)
        T = forward_kinematics(q)
        R_des = rotation_from_axis_angle(random_unit(rng), angle) @ T[:3, :3]
        p_des = T[:3, 3] + 0.005
        w_des = np.array([0.02, -0.01, 0.015])
        out = pose_control_law(q, p_des, R_des, np.zeros(3), w_des, config)
        ref, _, _ = eq52_reference(q, p_des, R_des, np.zeros(3), w_des, 0.5 * np.eye(3),
                                   np.eye(3))
        naive_lower = w_des + (0.5 * (np.cross(T[:3, 0], R_des[:, 0])
                                      + np.cross(T[:3, 1], R_des[:, 1])
                                      + np.cross(T[:3, 2], R_des[:, 2])))
        assert not np.allclose(naive_lower, geometric_jacobian(q)[3:] @ ref, atol=1e-6)
        if out.status is CycleStatus.OK:
            np.testing.assert_allclose(out.q_dot, ref, rtol=1e-9, atol=1e-12)
        else:  # a large error can ask for more than the speed limits: direction kept
            assert out.status is CycleStatus.SATURATED
            np.testing.assert_allclose(out.q_dot, ref * out.scale, rtol=1e-9, atol=1e-12)


# --- singularities ---------------------------------------------------------------------------
Q_BASE = np.array([0.3, -0.8, 1.2, -0.5, 1.0, 0.2])
WRIST, ELBOW = 4, 2


def desired_near(q: np.ndarray):
    T = forward_kinematics(q)
    p_des = T[:3, 3] + np.array([0.003, -0.002, 0.004])
    R_des = rotation_from_axis_angle([0.3, 0.5, 0.8], 0.01) @ T[:3, :3]
    return p_des, R_des, np.array([0.02, 0.01, -0.01]), np.array([0.01, 0.02, 0.0])


@pytest.mark.parametrize('joint', [WRIST, ELBOW], ids=['wrist_q5', 'elbow_q3'])
@pytest.mark.parametrize('offset', [0.0, 1e-8, 1e-6, 1e-4, -1e-4])
def test_bounded_near_and_at_singularity(joint: int, offset: float) -> None:
    q = Q_BASE.copy()
    q[joint] = offset
    p_des, R_des, v_des, w_des = desired_near(q)
    out = pose_control_law(q, p_des, R_des, v_des, w_des, ControllerConfig.create())
    assert out.status in (CycleStatus.DAMPED, CycleStatus.SATURATED)
    assert out.damping > 0.0 and out.sigma_min < 1e-3
    assert np.all(np.isfinite(out.q_dot))
    assert np.all(np.abs(out.q_dot) <= LIMITS * (1 + 1e-12))
    # Bounded by a few times the task speed over the damping, not by 1 / sigma_min.
    assert np.linalg.norm(out.q_dot) < 1.0


@pytest.mark.parametrize('joint', [WRIST, ELBOW], ids=['wrist_q5', 'elbow_q3'])
def test_plain_eq52_blows_up_where_the_damped_law_does_not(joint: int) -> None:
    raw = ControllerConfig.create(use_damping=False, enforce_velocity_limits=False)
    safe = ControllerConfig.create()
    ratios = []
    for offset in (1e-3, 1e-4, 1e-5):
        q = Q_BASE.copy()
        q[joint] = offset
        args = desired_near(q)
        n_raw = np.abs(pose_control_law(q, *args, raw).q_dot).max()
        n_safe = np.abs(pose_control_law(q, *args, safe).q_dot).max()
        ratios.append(n_raw / n_safe)
    print(f'blow-up ratio plain / damped at offsets 1e-3, 1e-4, 1e-5 rad: '
          f'{[round(float(r)) for r in ratios]}')
    assert ratios[1] > 100.0, ratios
    assert ratios[2] > 1000.0, ratios
    # Plain J^-1 scales like 1 / sigma_min, i.e. like 1 / offset.
    assert ratios[2] / ratios[1] == pytest.approx(10.0, rel=0.2)


@pytest.mark.parametrize('joint', [WRIST, ELBOW], ids=['wrist_q5', 'elbow_q3'])
def test_damped_law_is_continuous_through_the_singularity(joint: int) -> None:
    config = ControllerConfig.create()
    outs = []
    for offset in (-1e-6, 0.0, 1e-6):
        q = Q_BASE.copy()
        q[joint] = offset
        outs.append(pose_control_law(q, *desired_near(Q_BASE), config).q_dot)
    np.testing.assert_allclose(outs[0], outs[1], atol=1e-4)
    np.testing.assert_allclose(outs[2], outs[1], atol=1e-4)


def test_damping_only_below_the_threshold() -> None:
    q = Q_BASE.copy()
    q[WRIST] = 0.3
    out = pose_control_law(q, *desired_near(q), ControllerConfig.create(sigma_threshold=1e-3))
    assert out.status is CycleStatus.OK and out.damping == 0.0
    out = pose_control_law(q, *desired_near(q), ControllerConfig.create(sigma_threshold=0.9))
    assert out.status is CycleStatus.DAMPED and out.damping > 0.0


# --- L near 90 degrees -------------------------------------------------------------------------
@pytest.mark.parametrize('angle_deg', [89.97, 90.0, 90.03, 89.9, 90.1, 88.0])
def test_L_inverted_safely_near_90_degrees(angle_deg: float) -> None:
    # The law damps L^-1 when |cos(angle)| < 1 / L_CONDITION_LIMIT (within 0.057 deg of
    # 90); just outside that band the exact L^-1 (gain up to 1000) is used and the speed
    # limits bound the command. Either way: finite and within the limits.
    expect_damped = abs(math.cos(math.radians(angle_deg))) < 1e-3
    rng = np.random.default_rng(90)
    config = ControllerConfig.create()
    for _ in range(5):
        q = random_regular_q(rng)
        T = forward_kinematics(q)
        R_des = rotation_from_axis_angle(random_unit(rng), math.radians(angle_deg)) @ T[:3, :3]
        w_des = rng.uniform(-0.05, 0.05, 3)
        out = pose_control_law(q, T[:3, 3], R_des, np.zeros(3), w_des, config)
        assert out.L_damped is expect_damped
        assert np.all(np.isfinite(out.q_dot)) and np.all(np.isfinite(out.eo))
        assert np.all(np.abs(out.q_dot) <= LIMITS * (1 + 1e-12))
        # Bounded by the damping: |L^-1| <= 1 / (2 L_DAMPING) = 50 along the error axis.
        w_act = geometric_jacobian(q)[3:] @ out.q_dot
        assert np.linalg.norm(w_act) <= 50.0 * (np.linalg.norm(w_des) + 1.0) + 1e-9


def test_L_exact_away_from_90_degrees() -> None:
    rng = np.random.default_rng(91)
    q = random_regular_q(rng)
    T = forward_kinematics(q)
    R_des = rotation_from_axis_angle(random_unit(rng), math.radians(80.0)) @ T[:3, :3]
    out = pose_control_law(q, T[:3, 3], R_des, np.zeros(3), np.zeros(3),
                           ControllerConfig.create(Ko=0.05))
    assert not out.L_damped


# --- velocity limits -------------------------------------------------------------------------
@pytest.mark.parametrize('velocity_scale', [1.0, 0.5, 0.1])
def test_velocity_limits_by_uniform_scaling(velocity_scale: float) -> None:
    rng = np.random.default_rng(3)
    limited = ControllerConfig.create(Kp=5.0, Ko=5.0, velocity_scale=velocity_scale)
    free = ControllerConfig.create(Kp=5.0, Ko=5.0, enforce_velocity_limits=False)
    for _ in range(10):
        q = random_regular_q(rng)
        T = forward_kinematics(q)
        p_des = T[:3, 3] + 0.4 * random_unit(rng)
        R_des = rotation_from_axis_angle(random_unit(rng), 0.6) @ T[:3, :3]
        v_des, w_des = 0.5 * random_unit(rng), 0.5 * random_unit(rng)
        out = pose_control_law(q, p_des, R_des, v_des, w_des, limited)
        unscaled = pose_control_law(q, p_des, R_des, v_des, w_des, free).q_dot
        peak = np.max(np.abs(unscaled) / LIMITS)
        assert peak > velocity_scale, 'test input must exceed the limits'
        assert out.status is CycleStatus.SATURATED
        cos = out.q_dot @ unscaled / (np.linalg.norm(out.q_dot) * np.linalg.norm(unscaled))
        assert cos == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(out.q_dot, unscaled * out.scale, rtol=1e-12, atol=1e-15)
        assert np.max(np.abs(out.q_dot) / LIMITS) == pytest.approx(velocity_scale, rel=1e-12)
        assert out.scale == pytest.approx(velocity_scale / peak, rel=1e-12)


def test_no_scaling_below_the_limits() -> None:
    rng = np.random.default_rng(4)
    q = random_regular_q(rng)
    out = pose_control_law(q, *small_desired(rng, q), ControllerConfig.create())
    assert out.scale == 1.0 and out.status is CycleStatus.OK


# --- gains and configuration -----------------------------------------------------------------
def test_gain_matrix_accepts_scalar_vector_and_matrix() -> None:
    np.testing.assert_array_equal(gain_matrix(0.5, 'Kp'), 0.5 * np.eye(3))
    np.testing.assert_array_equal(gain_matrix([1, 2, 3], 'Kp'), np.diag([1.0, 2.0, 3.0]))
    M = [[2.0, 0.1, 0.0], [-0.1, 1.0, 0.0], [0.0, 0.0, 0.5]]
    np.testing.assert_array_equal(gain_matrix(M, 'Kp'), np.array(M))
    np.testing.assert_array_equal(gain_matrix(np.ravel(M).tolist(), 'Kp'), np.array(M))
    np.testing.assert_array_equal(gain_matrix(0.0, 'Ko'), np.zeros((3, 3)))


@pytest.mark.parametrize('bad', [
    -0.5, [0.5, -0.1, 0.5], float('nan'), [0.5, float('inf'), 0.5], [1.0, 2.0], [1.0] * 4,
    np.eye(4), np.ones((3, 3, 1)), 'fast', [[1, 0, 0], [0, 1, 0], [0, 0, -0.01]],
    [[0, 2, 0], [0, 0, 0], [0, 0, 0]],  # symmetric part indefinite although the diagonal is 0
], ids=['negative', 'negative_entry', 'nan', 'inf', 'len2', 'len4', '4x4', '3x3x1', 'string',
        'negative_eigenvalue', 'indefinite'])
def test_gain_matrix_rejects(bad: object) -> None:
    with pytest.raises(InvalidGainError, match='Kp'):
        gain_matrix(bad, 'Kp')
    with pytest.raises(InvalidGainError, match='Ko'):
        ControllerConfig.create(Kp=0.5, Ko=bad)


@pytest.mark.parametrize('kwargs, name', [
    ({'sigma_threshold': 0.0}, 'sigma_threshold'),
    ({'sigma_threshold': -0.01}, 'sigma_threshold'),
    ({'sigma_threshold': float('nan')}, 'sigma_threshold'),
    ({'sigma_threshold': float('inf')}, 'sigma_threshold'),
    ({'velocity_scale': 0.0}, 'velocity_scale'),
    ({'velocity_scale': 1.5}, 'velocity_scale'),
    ({'velocity_scale': -0.2}, 'velocity_scale'),
    ({'velocity_scale': float('nan')}, 'velocity_scale'),
    ({'max_damping': -0.01}, 'max_damping'),
    ({'max_damping': float('nan')}, 'max_damping'),
    ({'Kp': -1.0}, 'Kp'),
])
def test_config_create_rejects(kwargs: dict, name: str) -> None:
    with pytest.raises(InvalidGainError, match=name):
        ControllerConfig.create(**kwargs)


def test_config_create_unknown_model() -> None:
    with pytest.raises(UnknownModelError):
        ControllerConfig.create(model='foo')


def test_config_defaults_are_the_report_gains() -> None:
    c = ControllerConfig.create()
    np.testing.assert_array_equal(c.Kp, 0.5 * np.eye(3))
    np.testing.assert_array_equal(c.Ko, np.eye(3))
    assert c.model.name == 'report' and c.velocity_scale == 1.0
