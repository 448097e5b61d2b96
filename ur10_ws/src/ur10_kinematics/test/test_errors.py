"""Bad input raises the package's own errors, with messages that name the problem."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ur10_kinematics import (
    axis_angle_from_rotation,
    DHModel,
    forward_kinematics,
    forward_kinematics_and_jacobian,
    generic_forward_kinematics_and_jacobian,
    geometric_jacobian,
    get_model,
    InvalidInputError,
    InvalidQuaternionError,
    inverse_kinematics,
    KinematicsError,
    link_transforms,
    normalize_quaternion,
    NotOrthonormalError,
    quaternion_from_rotation,
    rotation_from_euler_xyz_intrinsic,
    rotation_from_quaternion,
    skew,
    solve_inverse_differential,
    UnknownModelError,
    UnreachablePoseError,
    validate_rotation,
)

FK_FUNCTIONS = [forward_kinematics, geometric_jacobian, forward_kinematics_and_jacobian,
                generic_forward_kinematics_and_jacobian, link_transforms]


def test_error_family() -> None:
    for cls in (InvalidInputError, NotOrthonormalError, InvalidQuaternionError,
                UnreachablePoseError, UnknownModelError):
        assert issubclass(cls, KinematicsError)
    assert issubclass(KinematicsError, ValueError)


@pytest.mark.parametrize('func', FK_FUNCTIONS)
@pytest.mark.parametrize('q', [np.zeros(5), np.zeros(7), np.zeros((3, 5)), np.zeros((2, 3, 6)),
                               [[0.0] * 6, [0.0] * 5], 0.0])
def test_wrong_joint_shapes(func, q) -> None:
    with pytest.raises(InvalidInputError, match=r'q must (have shape|be numeric)'):
        func(q)


@pytest.mark.parametrize('func', FK_FUNCTIONS)
@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_non_finite_joints(func, bad: float) -> None:
    q = np.zeros(6)
    q[3] = bad
    with pytest.raises(InvalidInputError, match='NaN or inf'):
        func(q)
    Q = np.zeros((4, 6))
    Q[2, 1] = bad
    with pytest.raises(InvalidInputError, match='NaN or inf'):
        func(Q)
    with pytest.raises(InvalidInputError, match='NaN or inf'):
        func(q.tolist())


def test_non_numeric_joints() -> None:
    with pytest.raises(InvalidInputError, match='numeric'):
        forward_kinematics(['a'] * 6)


def test_unknown_model_preset() -> None:
    with pytest.raises(UnknownModelError, match="unknown model preset 'ur10e'.*report.*ur"):
        forward_kinematics(np.zeros(6), 'ur10e')
    with pytest.raises(UnknownModelError):
        get_model(None)  # type: ignore[arg-type]
    with pytest.raises(UnknownModelError):
        inverse_kinematics(np.eye(4), 'nope')


def test_invalid_model_table() -> None:
    with pytest.raises(InvalidInputError, match='convention'):
        DHModel(name='x', convention='craig', a=(0,) * 6, alpha=(0,) * 6, d=(0,) * 6,
                theta_offset=(0,) * 6, T_flange_tool=tuple(map(tuple, np.eye(4))))
    with pytest.raises(InvalidInputError, match='6 finite numbers'):
        DHModel(name='x', convention='modified', a=(0,) * 5, alpha=(0,) * 6, d=(0,) * 6,
                theta_offset=(0,) * 6, T_flange_tool=tuple(map(tuple, np.eye(4))))


def test_ik_bad_pose_inputs() -> None:
    with pytest.raises(InvalidInputError, match=r'T_base_tool must have shape \(4, 4\)'):
        inverse_kinematics(np.eye(3))
    T = np.eye(4)
    T[0, 3] = math.nan
    with pytest.raises(InvalidInputError, match='NaN or inf'):
        inverse_kinematics(T)
    T = forward_kinematics(np.full(6, 0.3))
    T[3, 0] = 0.5
    with pytest.raises(InvalidInputError, match='last row'):
        inverse_kinematics(T)
    T = forward_kinematics(np.full(6, 0.3))
    T[:3, :3] *= 1.01
    with pytest.raises(NotOrthonormalError, match='not a rotation matrix'):
        inverse_kinematics(T)
    with pytest.raises(InvalidInputError, match='q_ref'):
        inverse_kinematics(forward_kinematics(np.full(6, 0.3)), q_ref=np.zeros(5))


def test_unreachable_pose_message() -> None:
    T = np.eye(4)
    T[:3, 3] = (3.0, 0.0, 0.0)
    with pytest.raises(UnreachablePoseError, match=r'position \[3\.0, 0\.0, 0\.0\]'):
        inverse_kinematics(T)


def test_rotation_inputs() -> None:
    with pytest.raises(NotOrthonormalError, match='not a rotation matrix'):
        validate_rotation(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(NotOrthonormalError):
        validate_rotation(2 * np.eye(3))
    with pytest.raises(InvalidInputError, match=r'shape \(3, 3\)'):
        validate_rotation(np.eye(4))
    with pytest.raises(NotOrthonormalError):
        axis_angle_from_rotation(np.ones((3, 3)))
    with pytest.raises(NotOrthonormalError):
        quaternion_from_rotation(np.zeros((3, 3)))
    with pytest.raises(InvalidInputError):
        skew([1.0, 2.0])
    with pytest.raises(InvalidInputError, match='NaN or inf'):
        rotation_from_euler_xyz_intrinsic(0.1, math.nan, 0.0)


def test_quaternion_inputs() -> None:
    with pytest.raises(InvalidQuaternionError, match='zero'):
        rotation_from_quaternion([0.0, 0.0, 0.0, 0.0])
    with pytest.raises(InvalidQuaternionError, match='norm'):
        normalize_quaternion([0.0, 0.0, 0.0, 2.0])
    with pytest.raises(InvalidInputError, match=r'shape \(4,\)'):
        rotation_from_quaternion([0.0, 0.0, 1.0])
    with pytest.raises(InvalidInputError, match='NaN or inf'):
        rotation_from_quaternion([0.0, math.nan, 0.0, 1.0])


def test_differential_inputs() -> None:
    with pytest.raises(InvalidInputError, match=r'J must have shape \(6, 6\)'):
        solve_inverse_differential(np.eye(5), np.zeros(6))
    with pytest.raises(InvalidInputError, match=r'twist must have shape \(6,\)'):
        solve_inverse_differential(np.eye(6), np.zeros(3))
    J = np.eye(6)
    J[0, 0] = math.inf
    with pytest.raises(InvalidInputError, match='NaN or inf'):
        solve_inverse_differential(J, np.zeros(6))
    with pytest.raises(InvalidInputError, match='sigma_threshold'):
        solve_inverse_differential(np.eye(6), np.zeros(6), sigma_threshold=0.0)
    with pytest.raises(InvalidInputError, match='max_damping'):
        solve_inverse_differential(np.eye(6), np.zeros(6), max_damping=-1.0)
