"""Rotation utilities: round trips, edge angles, Siciliano's eo and L, checked against scipy."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ur10_kinematics import InvalidInputError, InvalidQuaternionError, NotOrthonormalError
from ur10_kinematics import rotations as rot

# requirements section 4: the report's Rf, printed to 4 digits.
RF_4_DIGITS = np.array([[0.433, -0.75, 0.5], [0.6495, -0.125, -0.75], [0.625, 0.6495, 0.433]])


def random_rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    return Rotation.random(n, random_state=rng).as_matrix()


def unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def test_skew_is_the_cross_product(rng: np.random.Generator) -> None:
    np.testing.assert_array_equal(rot.skew([1, 2, 3]), [[0, -3, 2], [3, 0, -1], [-2, 1, 0]])
    for _ in range(20):
        a, b = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(rot.skew(a) @ b, np.cross(a, b), atol=1e-15)


# --- axis-angle ----------------------------------------------------------------------------

def test_axis_angle_round_trip_random(rng: np.random.Generator) -> None:
    for R in random_rotations(rng, 300):
        u, theta = rot.axis_angle_from_rotation(R)
        assert 0.0 <= theta <= math.pi
        assert np.linalg.norm(u) == pytest.approx(1.0)
        np.testing.assert_allclose(rot.rotation_from_axis_angle(u, theta), R, atol=1e-12)
        np.testing.assert_allclose(rot.rotation_vector_from_rotation(R),
                                   Rotation.from_matrix(R).as_rotvec(), atol=1e-10)


@pytest.mark.parametrize('theta', [0.0, 1e-15, 1e-10, 1e-7, 1e-3, 1.0, math.pi - 1e-3,
                                   math.pi - 1e-6, math.pi - 1e-9, math.pi])
def test_axis_angle_edge_angles(theta: float, rng: np.random.Generator) -> None:
    for _ in range(30):
        u = unit(rng)
        R = rot.rotation_from_axis_angle(u, theta)
        np.testing.assert_allclose(R, Rotation.from_rotvec(u * theta).as_matrix(), atol=1e-14)
        u2, theta2 = rot.axis_angle_from_rotation(R)
        np.testing.assert_allclose(rot.rotation_from_axis_angle(u2, theta2), R, atol=1e-12)
        if theta == 0.0:
            assert theta2 == 0.0
            np.testing.assert_array_equal(u2, [0.0, 0.0, 1.0])
        elif theta < 1e-12:
            assert theta2 < 1e-11
        else:
            assert theta2 == pytest.approx(theta, abs=1e-10)
            if theta == math.pi:
                # u and -u are the same half turn.
                assert abs(float(u2 @ u)) == pytest.approx(1.0, abs=1e-12)
            elif theta > 1e-7:
                np.testing.assert_allclose(u2, u, atol=1e-8 / min(theta, math.pi - theta)
                                           + 1e-12)


def test_axis_angle_accepts_zero_axis_only_with_zero_angle() -> None:
    np.testing.assert_array_equal(rot.rotation_from_axis_angle([0, 0, 0], 0.0), np.eye(3))
    with pytest.raises(NotOrthonormalError, match='zero length'):
        rot.rotation_from_axis_angle([0, 0, 0], 0.3)
    # A non-unit axis is normalized.
    np.testing.assert_allclose(rot.rotation_from_axis_angle([0, 0, 5], math.pi / 2) @ [1, 0, 0],
                               [0, 1, 0], atol=1e-15)


@pytest.mark.parametrize('theta', [0.0, 1e-15, 1e-10, 1e-9, 1.1e-9, 1e-7, 1e-3, 1.0,
                                   math.pi - 1e-6, math.pi])
def test_rotation_vector_rodrigues_equals_scipy(theta: float, rng: np.random.Generator) -> None:
    w = np.array([unit(rng) * theta for _ in range(30)])
    ref = Rotation.from_rotvec(w).as_matrix()
    for v, R in zip(w, ref):
        np.testing.assert_allclose(rot.rotation_from_rotation_vector(v), R, atol=1e-15)
    # A stack of any leading shape gives the rotation of each vector.
    stacked = rot.rotation_from_rotation_vector(w.reshape(5, 6, 3))
    assert stacked.shape == (5, 6, 3, 3)
    np.testing.assert_allclose(stacked.reshape(30, 3, 3), ref, atol=1e-15)


def test_rotation_vector_refuses_bad_input() -> None:
    with pytest.raises(InvalidInputError, match='rotation vector'):
        rot.rotation_from_rotation_vector([0.1, np.nan, 0.0])
    with pytest.raises(InvalidInputError, match='rotation vector'):
        rot.rotation_from_rotation_vector([0.1, 0.2])


# --- quaternions ---------------------------------------------------------------------------

def test_quaternion_round_trip_and_sign(rng: np.random.Generator) -> None:
    for R in random_rotations(rng, 300):
        quat = rot.quaternion_from_rotation(R)
        assert quat[3] >= 0.0
        assert np.linalg.norm(quat) == pytest.approx(1.0, abs=1e-15)
        ref = Rotation.from_matrix(R).as_quat()  # scipy is (x, y, z, w) too
        ref = -ref if ref[3] < 0 else ref
        np.testing.assert_allclose(quat, ref, atol=1e-12)
        np.testing.assert_allclose(rot.rotation_from_quaternion(quat), R, atol=1e-12)
        np.testing.assert_allclose(rot.rotation_from_quaternion(-quat), R, atol=1e-12)


@pytest.mark.parametrize('axis', [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (1, -1, 1)])
def test_quaternion_of_half_turns_and_identity(axis: tuple[int, ...]) -> None:
    u = np.array(axis, dtype=float) / np.linalg.norm(axis)
    for theta in (0.0, math.pi - 1e-9, math.pi):
        R = rot.rotation_from_axis_angle(u, theta)
        quat = rot.quaternion_from_rotation(R)
        assert quat[3] >= 0.0
        np.testing.assert_allclose(rot.rotation_from_quaternion(quat), R, atol=1e-12)
    np.testing.assert_allclose(rot.quaternion_from_rotation(np.eye(3)), [0, 0, 0, 1], atol=0)


def test_quaternion_normalization() -> None:
    np.testing.assert_allclose(rot.normalize_quaternion([0, 0, 0, 1.0005]), [0, 0, 0, 1])
    np.testing.assert_allclose(rot.normalize_quaternion([0, 0, 0, 7], tolerance=math.inf),
                               [0, 0, 0, 1])


# --- Euler angles --------------------------------------------------------------------------

@dataclass(frozen=True)
class EulerConvention:
    angles_of: Callable[[np.ndarray], np.ndarray]  # (3,) angles of R, rad
    rotation_of: Callable[..., np.ndarray]  # R of the three angles
    scipy_seq: str  # scipy's name of the same sequence
    zeroed: int  # the angle set to 0 at gimbal lock (the middle one at +-90 degrees)


EULER_CONVENTIONS = [
    # scipy: uppercase = intrinsic.
    pytest.param(EulerConvention(rot.euler_xyz_intrinsic_from_rotation,
                                 rot.rotation_from_euler_xyz_intrinsic, 'XYZ', 2),
                 id='xyz_intrinsic'),
    # scipy: lowercase = extrinsic x-y-z, the ROS rpy convention.
    pytest.param(EulerConvention(rot.rpy_from_rotation, rot.rotation_from_rpy, 'xyz', 0),
                 id='rpy'),
]


@pytest.mark.parametrize('c', EULER_CONVENTIONS)
def test_euler_round_trip(c: EulerConvention, rng: np.random.Generator) -> None:
    for R in random_rotations(rng, 300):
        angles = c.angles_of(R)
        assert abs(angles[1]) <= math.pi / 2
        np.testing.assert_allclose(c.rotation_of(*angles), R, atol=1e-12)
        np.testing.assert_allclose(angles, Rotation.from_matrix(R).as_euler(c.scipy_seq),
                                   atol=1e-9)
    for angles in rng.uniform(-1.5, 1.5, size=(100, 3)):
        np.testing.assert_allclose(c.angles_of(c.rotation_of(*angles)), angles, atol=1e-12)
        np.testing.assert_allclose(c.rotation_of(*angles),
                                   Rotation.from_euler(c.scipy_seq, angles).as_matrix(),
                                   atol=1e-15)


@pytest.mark.parametrize('sign', [1.0, -1.0])
@pytest.mark.parametrize('c', EULER_CONVENTIONS)
def test_gimbal_lock(c: EulerConvention, sign: float, rng: np.random.Generator) -> None:
    for a, g in rng.uniform(-3, 3, size=(30, 2)):
        R = c.rotation_of(a, sign * math.pi / 2, g)
        angles = c.angles_of(R)
        assert angles[1] == pytest.approx(sign * math.pi / 2)
        assert angles[c.zeroed] == 0.0
        np.testing.assert_allclose(c.rotation_of(*angles), R, atol=1e-12)


def test_report_x0_orientation_convention() -> None:
    # requirements section 5: X0's angles are CoppeliaSim's, R = Rx(a) Ry(b) Rz(g).
    a, b, g = 0.30910149216651917, -0.4955812096595764, 0.5295810699462891
    R = rot.rotation_from_euler_xyz_intrinsic(a, b, g)
    c, s = math.cos, math.sin
    Rx = np.array([[1, 0, 0], [0, c(a), -s(a)], [0, s(a), c(a)]])
    Ry = np.array([[c(b), 0, s(b)], [0, 1, 0], [-s(b), 0, c(b)]])
    Rz = np.array([[c(g), -s(g), 0], [s(g), c(g), 0], [0, 0, 1]])
    np.testing.assert_allclose(R, Rx @ Ry @ Rz, atol=1e-15)


# --- orientation error and L ----------------------------------------------------------------

def test_orientation_error_is_sin_theta_u(rng: np.random.Generator) -> None:
    for theta in (1e-6, 0.1, 1.0, math.pi / 2, 2.5):
        u = unit(rng)
        R_act = random_rotations(rng, 1)[0]
        # R_des = rot(u, theta) R_act: an error of theta about u, in base axes.
        R_des = rot.rotation_from_axis_angle(u, theta) @ R_act
        np.testing.assert_allclose(rot.orientation_error(R_des, R_act), math.sin(theta) * u,
                                   atol=1e-14)
    R = random_rotations(rng, 1)[0]
    np.testing.assert_allclose(rot.orientation_error(R, R), 0.0, atol=1e-15)


def test_orientation_error_of_stacks_is_the_sum_of_cross_products(rng: np.random.Generator
                                                                   ) -> None:
    R_des = random_rotations(rng, 12).reshape(3, 4, 3, 3)
    R_act = random_rotations(rng, 12).reshape(3, 4, 3, 3)
    eo = rot.orientation_error(R_des, R_act)
    assert eo.shape == (3, 4, 3)
    # The definition, 1/2 sum_k (R_act[:, k] x R_des[:, k]), as an independent reference.
    ref = 0.5 * sum(np.cross(R_act[..., :, k], R_des[..., :, k]) for k in range(3))
    np.testing.assert_allclose(eo, ref, atol=1e-15)
    np.testing.assert_array_equal(eo[1, 2], rot.orientation_error(R_des[1, 2], R_act[1, 2]))


def test_L_is_identity_at_zero_error_and_singular_at_90_degrees(rng: np.random.Generator
                                                                 ) -> None:
    for R in random_rotations(rng, 20):
        np.testing.assert_allclose(rot.orientation_error_matrix_L(R, R), np.eye(3), atol=1e-14)
        u = unit(rng)
        R_des = rot.rotation_from_axis_angle(u, math.pi / 2) @ R
        L = rot.orientation_error_matrix_L(R_des, R)
        assert abs(np.linalg.det(L)) < 1e-14
        assert np.linalg.matrix_rank(L, tol=1e-10) == 2
        # Below 90 degrees L stays invertible.
        L = rot.orientation_error_matrix_L(rot.rotation_from_axis_angle(u, 1.2) @ R, R)
        assert abs(np.linalg.det(L)) > 1e-3


def test_eo_dot_equals_LT_w_des_minus_L_w_act(rng: np.random.Generator) -> None:
    h = 1e-6
    for _ in range(50):
        R_des, R_act = random_rotations(rng, 2)
        w_des, w_act = rng.normal(size=3), rng.normal(size=3)

        def eo(t: float, R_des=R_des, R_act=R_act, w_des=w_des, w_act=w_act) -> np.ndarray:
            # Both frames turn at constant angular velocities given in base axes.
            return rot.orientation_error(
                rot.rotation_from_axis_angle(w_des, np.linalg.norm(w_des) * t) @ R_des,
                rot.rotation_from_axis_angle(w_act, np.linalg.norm(w_act) * t) @ R_act)

        eo_dot_num = (eo(h) - eo(-h)) / (2 * h)
        L = rot.orientation_error_matrix_L(R_des, R_act)
        np.testing.assert_allclose(eo_dot_num, L.T @ w_des - L @ w_act, atol=1e-8)


def test_L_matches_the_skew_definition(rng: np.random.Generator) -> None:
    R_des, R_act = random_rotations(rng, 2)
    expected = -0.5 * sum(rot.skew(R_des[:, k]) @ rot.skew(R_act[:, k]) for k in range(3))
    np.testing.assert_allclose(rot.orientation_error_matrix_L(R_des, R_act), expected, atol=1e-15)


# --- poses from parameters ------------------------------------------------------------------

def test_pose_from_position_and_a_quaternion_or_euler_angles() -> None:
    angles = [0.30910149216651917, -0.4955812096595764, 0.5295810699462891]
    T = rot.pose_from_position_and_orientation([1.0, 0.5, 0.25], euler=angles)
    np.testing.assert_array_equal(T[:3, 3], [1.0, 0.5, 0.25])
    np.testing.assert_array_equal(T[3], [0.0, 0.0, 0.0, 1.0])
    np.testing.assert_array_equal(T[:3, :3], rot.rotation_from_euler_xyz_intrinsic(*angles))
    T = rot.pose_from_position_and_orientation([0, 0, 0], euler=angles, euler_convention='rpy')
    np.testing.assert_array_equal(T[:3, :3], rot.rotation_from_rpy(*angles))
    quat = Rotation.from_euler('XYZ', angles).as_quat()
    T = rot.pose_from_position_and_orientation((0, 0, 0), orientation_xyzw=quat)
    np.testing.assert_allclose(T[:3, :3], rot.rotation_from_euler_xyz_intrinsic(*angles),
                               atol=1e-15)


@pytest.mark.parametrize('kwargs, error, words', [
    (dict(position=[1.0, 2.0]), InvalidInputError, 'goal_position needs 3'),
    (dict(position=[1.0, np.nan, 0.0], euler=[0, 0, 0]), InvalidInputError, 'not finite'),
    (dict(position=['a', 0, 0], euler=[0, 0, 0]), InvalidInputError, 'numbers'),
    (dict(position=[0, 0, 0]), InvalidInputError, 'neither goal_orientation_xyzw nor'),
    (dict(position=[0, 0, 0], euler=[0, 0, 0], orientation_xyzw=[0, 0, 0, 1]),
     InvalidInputError, 'not both'),
    (dict(position=[0, 0, 0], euler=[0, 0]), InvalidInputError, 'goal_euler needs 3'),
    (dict(position=[0, 0, 0], orientation_xyzw=[0, 0, 1]), InvalidInputError, '4 values'),
    (dict(position=[0, 0, 0], orientation_xyzw=[0, 0, 0, 0]), InvalidQuaternionError, 'zero'),
    (dict(position=[0, 0, 0], euler=[0, 0, 0], euler_convention='zyx'), InvalidInputError,
     'convention'),
])
def test_pose_from_parameters_refuses_what_is_ambiguous_or_broken(
        kwargs: dict, error: type[Exception], words: str) -> None:
    with pytest.raises(error, match=words):
        rot.pose_from_position_and_orientation(prefix='goal_', **kwargs)


# --- validation and repair -----------------------------------------------------------------

def test_orthonormalize_repairs_the_report_rf() -> None:
    with pytest.raises(NotOrthonormalError):
        rot.validate_rotation(RF_4_DIGITS)
    R = rot.orthonormalize_rotation(RF_4_DIGITS)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(R, RF_4_DIGITS, atol=1e-3)  # the nearest rotation: tiny change
    rot.validate_rotation(R)
    # Nearest in Frobenius norm: no other rotation nearby is closer.
    d0 = np.linalg.norm(R - RF_4_DIGITS)
    for axis in np.eye(3):
        for eps in (1e-4, -1e-4):
            assert np.linalg.norm(rot.rotation_from_axis_angle(axis, eps) @ R - RF_4_DIGITS) > d0


def test_orthonormalize_rejects_far_matrices_and_reflections() -> None:
    with pytest.raises(NotOrthonormalError, match='too far'):
        rot.orthonormalize_rotation(RF_4_DIGITS * 1.01)
    with pytest.raises(NotOrthonormalError, match='too far'):
        rot.orthonormalize_rotation(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(NotOrthonormalError):
        rot.orthonormalize_rotation(RF_4_DIGITS, tolerance=1e-6)
    np.testing.assert_allclose(rot.orthonormalize_rotation(np.eye(3)), np.eye(3), atol=1e-15)
