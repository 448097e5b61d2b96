"""Unit tests of the planner core: time law, segment, plan (numpy; scipy only as a reference)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from ur10_kinematics import (
    KinematicsError,
    NotOrthonormalError,
    rotation_from_axis_angle,
    rotation_from_euler_xyz_intrinsic,
    UnreachablePoseError,
)
from ur10_planner import (
    CartesianPlan,
    CartesianSegment,
    InvalidPoseError,
    InvalidTimingError,
    minimum_duration,
    PlannerError,
    quintic,
    QUINTIC_PEAK_ACCELERATION,
    QUINTIC_PEAK_SPEED,
    quintic_scalar,
    RotationNotOrthonormalError,
    UnreachableGoalError,
)
from ur10_planner.report_case import report_poses, REPORT_RF, report_times

RNG = np.random.default_rng(7)


def random_pose(rng: np.random.Generator) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=rng.integers(1 << 31)).as_matrix()
    T[:3, 3] = rng.uniform(-1.0, 1.0, 3)
    return T


def pose(R: np.ndarray, p: tuple[float, float, float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


# -- time law ------------------------------------------------------------------------------

def test_quintic_boundaries_and_midpoint() -> None:
    tf = 20.0
    r, rd, rdd = quintic(np.array([0.0, tf, tf / 2]), tf)
    np.testing.assert_allclose(r, [0.0, 1.0, 0.5], atol=1e-15)
    np.testing.assert_allclose(rd[:2], [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(rdd, [0.0, 0.0, 0.0], atol=1e-15)
    assert rd[2] == pytest.approx(QUINTIC_PEAK_SPEED / tf)
    # Clamped outside [0, tf].
    r, rd, rdd = quintic(np.array([-3.0, tf + 5.0]), tf)
    np.testing.assert_array_equal(r, [0.0, 1.0])
    np.testing.assert_array_equal(rd, [0.0, 0.0])
    np.testing.assert_array_equal(rdd, [0.0, 0.0])


def test_quintic_derivatives_match_finite_differences() -> None:
    tf = 3.7
    t = RNG.uniform(0.01, tf - 0.01, 50)
    h = 1e-6
    r, rd, rdd = quintic(t, tf)
    rp, rdp, _ = quintic(t + h, tf)
    rm, rdm, _ = quintic(t - h, tf)
    np.testing.assert_allclose(rd, (rp - rm) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(rdd, (rdp - rdm) / (2 * h), atol=1e-7)
    for ti in t[:10]:
        np.testing.assert_allclose(quintic_scalar(float(ti), tf),
                                   [x[0] for x in quintic(np.array([ti]), tf)], rtol=1e-14)


def test_quintic_peaks() -> None:
    tf = 2.0
    s = np.linspace(0.0, tf, 200001)
    _, rd, rdd = quintic(s, tf)
    assert rd.max() == pytest.approx(1.875 / tf, rel=1e-9)
    assert np.abs(rdd).max() == pytest.approx(5.7735 / tf ** 2, rel=1e-4)
    assert QUINTIC_PEAK_ACCELERATION == pytest.approx(5.7735, abs=1e-4)


# -- segment ---------------------------------------------------------------------------------

@pytest.mark.parametrize('trial', range(5))
def test_twist_and_acceleration_are_derivatives(trial: int) -> None:
    rng = np.random.default_rng(100 + trial)
    seg = CartesianSegment(random_pose(rng), random_pose(rng), duration=rng.uniform(1.0, 10.0))
    t = rng.uniform(0.05, seg.duration - 0.05, 20)
    h = 1e-6
    s, sp, sm = seg.sample(t), seg.sample(t + h), seg.sample(t - h)
    np.testing.assert_allclose(s.linear_velocity, (sp.position - sm.position) / (2 * h),
                               atol=1e-7)
    # w from R_dot R^T (skew part), base axes.
    R_dot = (sp.rotation - sm.rotation) / (2 * h)
    W = R_dot @ np.transpose(s.rotation, (0, 2, 1))
    w_num = np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], axis=1)
    np.testing.assert_allclose(s.angular_velocity, w_num, atol=1e-7)
    np.testing.assert_allclose(s.linear_acceleration,
                               (sp.linear_velocity - sm.linear_velocity) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(s.angular_acceleration,
                               (sp.angular_velocity - sm.angular_velocity) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(s.twist, np.hstack([s.linear_velocity, s.angular_velocity]))


@pytest.mark.parametrize('trial', range(5))
def test_orientation_is_slerp_at_r(trial: int) -> None:
    rng = np.random.default_rng(200 + trial)
    T0, T1 = random_pose(rng), random_pose(rng)
    seg = CartesianSegment(T0, T1, duration=4.0)
    t = rng.uniform(-1.0, 5.0, 40)
    s = seg.sample(t)
    slerp = Slerp([0.0, 1.0], Rotation.from_matrix([T0[:3, :3], T1[:3, :3]]))
    r, _, _ = quintic(t, 4.0)
    np.testing.assert_allclose(s.rotation, slerp(r).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(s.position, T0[:3, 3] + r[:, None] * (T1[:3, 3] - T0[:3, 3]),
                               atol=1e-12)
    # Quaternion field agrees with the rotation (up to sign).
    q_ref = Rotation.from_matrix(s.rotation).as_quat()
    dots = np.abs(np.sum(q_ref * s.quaternion_xyzw, axis=1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-12)
    # Rotations stay orthonormal.
    RtR = np.transpose(s.rotation, (0, 2, 1)) @ s.rotation
    np.testing.assert_allclose(RtR, np.broadcast_to(np.eye(3), RtR.shape), atol=1e-13)


def test_endpoints_and_clamping() -> None:
    rng = np.random.default_rng(3)
    T0, T1 = random_pose(rng), random_pose(rng)
    seg = CartesianSegment(T0, T1, duration=2.5)
    for t, T in ((0.0, T0), (-4.0, T0), (2.5, T1), (99.0, T1)):
        s = seg.sample(t)
        np.testing.assert_allclose(s.T_base_tool, T, atol=1e-12)
        np.testing.assert_array_equal(s.twist, np.zeros(6))
        np.testing.assert_allclose(s.linear_acceleration, 0.0, atol=1e-15)
    assert seg.sample(99.0).time == 2.5


def test_scalar_and_vector_paths_agree() -> None:
    rng = np.random.default_rng(4)
    seg = CartesianSegment(random_pose(rng), random_pose(rng), duration=3.0)
    t = rng.uniform(-0.5, 3.5, 30)
    vec = seg.sample(t)
    for i, ti in enumerate(t):
        one = seg.sample(float(ti))
        assert one.position.shape == (3,) and one.rotation.shape == (3, 3)
        assert one.T_base_tool.shape == (4, 4) and one.twist.shape == (6,)
        np.testing.assert_allclose(one.data, vec.data[i], atol=1e-14)
    np.testing.assert_allclose(seg.sample(np.float64(1.2)).data, seg.sample(1.2).data)


def test_theta_pi_half_turn() -> None:
    # Rf = Ri rot(u, pi): S = 0 like theta = 0, but the orientation must turn half a turn.
    Ri = rotation_from_euler_xyz_intrinsic(0.3, -0.2, 0.9)
    u = np.array([1.0, 2.0, -2.0]) / 3.0
    Rf = Ri @ rotation_from_axis_angle(u, math.pi)
    seg = CartesianSegment(pose(Ri, (0, 0, 0)), pose(Rf, (0.1, 0, 0)), duration=2.0)
    assert seg.angle == pytest.approx(math.pi)
    assert abs(abs(seg.axis_start @ u) - 1.0) < 1e-9
    np.testing.assert_allclose(seg.sample(2.0).rotation, Rf, atol=1e-12)
    mid = seg.sample(1.0)
    np.testing.assert_allclose(mid.rotation, Ri @ rotation_from_axis_angle(seg.axis_start,
                                                                           math.pi / 2),
                               atol=1e-12)
    # Peak angular speed 1.875 pi / tf about Ri u.
    np.testing.assert_allclose(np.linalg.norm(mid.angular_velocity), 1.875 * math.pi / 2.0)
    # Exactly pi about a coordinate axis (vee part exactly 0).
    seg_x = CartesianSegment(np.eye(4), pose(np.diag([1.0, -1.0, -1.0]), (0, 0, 0)), 1.0)
    assert seg_x.angle == pytest.approx(math.pi)
    np.testing.assert_allclose(np.abs(seg_x.axis_start), [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(seg_x.sample(1.0).rotation, np.diag([1.0, -1.0, -1.0]),
                               atol=1e-12)


def test_theta_zero_and_zero_length_moves() -> None:
    T = random_pose(np.random.default_rng(5))
    T_moved = T.copy()
    T_moved[:3, 3] += (0.1, 0.0, -0.2)
    seg = CartesianSegment(T, T_moved, duration=1.0)
    assert seg.angle == 0.0
    s = seg.sample(np.linspace(0, 1, 11))
    np.testing.assert_allclose(s.rotation, np.broadcast_to(T[:3, :3], (11, 3, 3)), atol=1e-15)
    np.testing.assert_array_equal(s.angular_velocity, 0.0)
    null = CartesianSegment.with_limits(T, T, max_linear_speed=0.1, max_angular_speed=0.1)
    assert null.duration == 0.0
    np.testing.assert_allclose(null.sample(0.5).T_base_tool, T, atol=1e-15)
    np.testing.assert_array_equal(null.sample(np.array([0.0, 1.0])).twist, 0.0)
    assert CartesianSegment.with_limits(T, T, max_linear_speed=0.1,
                                        min_duration=0.7).duration == 0.7
    with pytest.raises(InvalidTimingError, match='jump'):
        CartesianSegment(T, T_moved, duration=0.0)


def test_report_rf_repaired_and_bad_rotations_rejected() -> None:
    T_start, T_goal = report_poses()
    seg = CartesianSegment(T_start, T_goal, duration=20.0)
    R_end = seg.sample(20.0).rotation
    np.testing.assert_allclose(R_end.T @ R_end, np.eye(3), atol=1e-14)
    assert np.abs(R_end - REPORT_RF).max() < 5e-5  # the repair moves it less than the rounding
    s = seg.sample(report_times())
    assert s.position.shape == (100, 3)
    np.testing.assert_allclose(s.position[-1], [0.2, 0.1, 0.5], atol=1e-15)
    bad = T_goal.copy()
    bad[:3, :3] = REPORT_RF * 1.01
    with pytest.raises(RotationNotOrthonormalError, match='too far'):
        CartesianSegment(T_start, bad, duration=1.0)
    reflection = np.eye(4)
    reflection[2, 2] = -1.0
    with pytest.raises(RotationNotOrthonormalError):
        CartesianSegment(T_start, reflection, duration=1.0)
    nan = T_goal.copy()
    nan[0, 3] = np.nan
    with pytest.raises(InvalidPoseError, match='NaN'):
        CartesianSegment(T_start, nan, duration=1.0)
    with pytest.raises(InvalidPoseError, match='shape'):
        CartesianSegment(T_start, np.eye(3), duration=1.0)
    with pytest.raises(PlannerError):
        CartesianSegment(T_start, T_goal, duration=float('nan'))


def test_errors_of_a_kinematics_fault_are_also_kinematics_errors() -> None:
    for cls in (InvalidPoseError, RotationNotOrthonormalError, InvalidTimingError,
                UnreachableGoalError):
        assert issubclass(cls, PlannerError)
    assert issubclass(RotationNotOrthonormalError, InvalidPoseError)
    assert issubclass(RotationNotOrthonormalError, NotOrthonormalError)
    assert issubclass(UnreachableGoalError, UnreachablePoseError)
    for cls in (PlannerError, InvalidPoseError, InvalidTimingError):
        assert not issubclass(cls, KinematicsError)


def test_with_limits_is_the_shortest_meeting_every_limit() -> None:
    rng = np.random.default_rng(9)
    T0, T1 = random_pose(rng), random_pose(rng)
    limits = dict(max_linear_speed=0.3, max_angular_speed=0.4, max_linear_acceleration=0.2,
                  max_angular_acceleration=0.5)
    seg = CartesianSegment.with_limits(T0, T1, **limits)
    s = seg.sample(np.linspace(0.0, seg.duration, 20001))
    peaks = (np.linalg.norm(s.linear_velocity, axis=1).max(),
             np.linalg.norm(s.angular_velocity, axis=1).max(),
             np.linalg.norm(s.linear_acceleration, axis=1).max(),
             np.linalg.norm(s.angular_acceleration, axis=1).max())
    ratios = [p / lim for p, lim in zip(peaks, limits.values())]
    assert max(ratios) == pytest.approx(1.0, abs=1e-6)  # one limit is active
    assert all(r <= 1.0 + 1e-6 for r in ratios)
    assert seg.peak_linear_speed == pytest.approx(peaks[0], rel=1e-6)
    assert minimum_duration(1.0, 0.0, max_linear_speed=1.875) == pytest.approx(1.0)
    # A free quantity is allowed (timed by the others), a move no limit bounds is not.
    assert CartesianSegment.with_limits(T0, T1, max_linear_speed=0.3).peak_linear_speed == (
        pytest.approx(0.3))
    T_turn = T0.copy()
    T_turn[:3, :3] = T1[:3, :3]
    with pytest.raises(InvalidTimingError, match='neither'):
        CartesianSegment.with_limits(T0, T_turn, max_linear_speed=0.3)
    with pytest.raises(InvalidTimingError, match='> 0'):
        CartesianSegment.with_limits(T0, T1, max_linear_speed=-1.0, max_angular_speed=1.0)


# -- plan ------------------------------------------------------------------------------------

def test_plan_chains_segments_and_samples_as_one() -> None:
    rng = np.random.default_rng(11)
    T0, T1, T2, T3 = (random_pose(rng) for _ in range(4))
    plan = CartesianPlan(T0, [T1, T2, T2, T3], durations=[1.0, 2.0, 0.0, 1.5])
    assert plan.duration == pytest.approx(4.5)
    np.testing.assert_allclose(plan.start_times, [0.0, 1.0, 3.0, 3.0])
    for t, T in ((0.0, T0), (1.0, T1), (3.0, T2), (4.5, T3), (10.0, T3)):
        np.testing.assert_allclose(plan.sample(t).T_base_tool, T, atol=1e-12)
        np.testing.assert_allclose(plan.sample(t).twist, 0.0, atol=1e-12)
    seg1 = CartesianSegment(T1, T2, 2.0)
    np.testing.assert_allclose(plan.sample(1.7).data, seg1.sample(0.7).data, atol=1e-14)
    t = rng.uniform(-1.0, 5.0, 500)  # unsorted on purpose
    vec = plan.sample(t)
    one = np.array([plan.sample(float(x)).data for x in t])
    np.testing.assert_allclose(vec.data, one, atol=1e-13)
    np.testing.assert_allclose(plan.sample(np.sort(t)).data, one[np.argsort(t)], atol=1e-13)
    # Continuous pose over the whole plan.
    dense = plan.sample(np.linspace(0.0, plan.duration, 45001)).position
    assert np.abs(np.diff(dense, axis=0)).max() < 1e-3
    limited = CartesianPlan(T0, [T1, T2], max_linear_speed=0.5, max_angular_speed=0.5)
    assert limited.duration == pytest.approx(sum(
        CartesianSegment.with_limits(a, b, max_linear_speed=0.5, max_angular_speed=0.5).duration
        for a, b in ((T0, T1), (T1, T2))))
    with pytest.raises(InvalidTimingError):
        CartesianPlan(T0, [T1], durations=[1.0, 2.0])
    with pytest.raises(InvalidTimingError):
        CartesianPlan(T0, [])
    with pytest.raises(InvalidTimingError):
        CartesianPlan(T0, [T1])
