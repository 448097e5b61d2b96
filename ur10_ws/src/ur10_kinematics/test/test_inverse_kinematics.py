"""Analytic inverse kinematics: round trips, singular poses, and an independent numerical IK."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import least_squares

from ur10_kinematics import (
    CB3_UR10,
    closest_inverse_kinematics,
    closest_inverse_kinematics_along,
    forward_kinematics,
    forward_kinematics_and_jacobian,
    geometric_jacobian,
    InvalidInputError,
    inverse_kinematics,
    NotOrthonormalError,
    rotation_from_euler_xyz_intrinsic,
    UnreachablePathError,
    UnreachablePoseError,
    UR_FROM_REPORT_OFFSET,
    wrap_to_pi,
)

# requirements section 5: position (m) then Euler angles (rad), R = Rx(a) Ry(b) Rz(g).
X0 = (1.06034935, 0.53317201, 0.56651503,
      0.30910149216651917, -0.4955812096595764, 0.5295810699462891)
XF = (-0.22134912, 0.14831257, 1.37516093,
      1.218836784362793, -1.554880142211914, 1.5740549564361572)
POSE_TOL = 1e-9
PRESETS = ('report', 'ur')
OFFSET = np.asarray(UR_FROM_REPORT_OFFSET)


def pose_from_x(x: tuple[float, ...]) -> np.ndarray:
    T_base_tool = np.eye(4)
    T_base_tool[:3, :3] = rotation_from_euler_xyz_intrinsic(*x[3:])
    T_base_tool[:3, 3] = x[:3]
    return T_base_tool


def random_q(rng: np.random.Generator) -> np.ndarray:
    """A configuration within the joint limits (q3 in [-pi, pi], others [-2 pi, 2 pi])."""
    q = rng.uniform(-2 * np.pi, 2 * np.pi, 6)
    q[2] = rng.uniform(-np.pi, np.pi)
    return q


def angle_distance(Q: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Largest per-joint distance modulo 2 pi between each row of Q and q."""
    return np.max(np.abs(wrap_to_pi(np.atleast_2d(Q) - q)), axis=-1)


def assert_solutions_reach(Q: np.ndarray, T_base_tool: np.ndarray, model: str = 'report'
                           ) -> None:
    assert Q.ndim == 2 and Q.shape[1] == 6 and 1 <= len(Q) <= 8
    err = np.max(np.abs(forward_kinematics(Q, model) - T_base_tool), axis=(1, 2))
    assert np.all(err <= POSE_TOL), err
    # Distinct solutions: no two rows equal modulo 2 pi.
    for i in range(len(Q)):
        for k in range(i + 1, len(Q)):
            assert angle_distance(Q[i], Q[k])[0] > 1e-7


def ur_to_report(q_ur: np.ndarray) -> np.ndarray:
    return np.asarray(q_ur) - OFFSET


# --- random round trips --------------------------------------------------------------------

@pytest.mark.parametrize('model', PRESETS)
def test_round_trip_at_random_configurations(model: str, rng: np.random.Generator) -> None:
    counts = []
    for _ in range(300):
        q = random_q(rng)
        T_base_tool = forward_kinematics(q, model)
        Q = inverse_kinematics(T_base_tool, model)
        assert_solutions_reach(Q, T_base_tool, model)
        assert angle_distance(Q, q).min() < 1e-7, (q, Q)
        # With q as the reference, q itself comes first (same angles, not just modulo 2 pi).
        Q_ref = inverse_kinematics(T_base_tool, model, q_ref=q)
        np.testing.assert_allclose(Q_ref[0], q, atol=1e-7)
        np.testing.assert_allclose(closest_inverse_kinematics(T_base_tool, q, model), q,
                                   atol=1e-7)
        dist = np.linalg.norm(Q_ref - q, axis=1)
        assert np.all(np.diff(dist) >= 0.0)
        counts.append(len(Q))
    # Most random poses have all eight branches.
    assert np.mean(np.array(counts) == 8) > 0.3
    assert set(counts) <= {2, 4, 6, 8}


def test_solutions_respect_joint_limits(rng: np.random.Generator) -> None:
    for _ in range(50):
        q = random_q(rng)
        Q = inverse_kinematics(forward_kinematics(q), q_ref=q)
        assert np.all(Q[:, 2] >= -np.pi - 1e-12) and np.all(Q[:, 2] <= np.pi + 1e-12)
        assert np.all(np.abs(Q) <= 2 * np.pi + 1e-12)


def test_ur_and_report_solutions_correspond(rng: np.random.Generator) -> None:
    for _ in range(30):
        q = random_q(rng)
        T_base_tool = forward_kinematics(q)
        Q_report = inverse_kinematics(T_base_tool, 'report')
        Q_ur = inverse_kinematics(T_base_tool, 'ur')
        assert len(Q_report) == len(Q_ur)
        for q_ur in Q_ur:
            assert angle_distance(Q_report, ur_to_report(q_ur)).min() < 1e-7


# --- singular and near-singular poses ------------------------------------------------------

def wrist_tolerance(q5: float) -> float:
    """Bound on the distance of the closest solution to q when q5 is (near) singular, rad.

    At q5 = 0 (or pi) only q4 + q6 (or q4 - q6) is defined: q6 comes from the reference, so q
    itself must come back. Just off it q6 is ill-conditioned (error ~ eps / sin q5, and q2..q4
    follow it along the near self-motion) while the pose stays exact.
    """
    if abs(math.sin(q5)) < 1e-10:
        return 1e-9
    return 1e-6 + 1e-12 / abs(math.sin(q5))


@pytest.mark.parametrize('joint, value, tol', [
    *(pytest.param(4, q5, wrist_tolerance(q5), id=f'wrist q5={q5:g}')
      for q5 in (0.0, 1e-13, 1e-10, 1e-9, 1e-8, 1e-6, 1e-4, -1e-6, np.pi)),
    *(pytest.param(2, q3, 1e-6, id=f'elbow q3={q3:g}')
      for q3 in (0.0, 1e-12, 1e-9, 1e-6, -1e-6, 1e-4)),
])
def test_singular_and_near_singular_joint(joint: int, value: float, tol: float,
                                          rng: np.random.Generator) -> None:
    # The wrist (q5 = 0 or pi) and the stretched elbow (q3 = 0), and just off them.
    for _ in range(100):
        q = random_q(rng)
        q[joint] = value
        T_base_tool = forward_kinematics(q)
        Q = inverse_kinematics(T_base_tool, q_ref=q)
        assert_solutions_reach(Q, T_base_tool)
        assert angle_distance(Q, q).min() < tol, (q, Q)


def shoulder_singular_q(rng: np.random.Generator, margin: float = 0.0) -> np.ndarray:
    """Report-model q whose wrist centre o5 lies at distance d4 (+ margin) from the base axis.

    In UR's convention o5 has in-plane coordinate u5 = a2 c2 + a3 c23 + d5 s234 along x1 and
    d4 along z1, so r = hypot(u5, d4): r == d4 exactly when u5 == 0.
    """
    g = CB3_UR10
    u5_target = math.sqrt((g.d4 + margin) ** 2 - g.d4 ** 2)
    while True:
        q_ur = rng.uniform(-np.pi, np.pi, 6)
        q2, q3 = q_ur[1], q_ur[2]
        s234 = (u5_target - g.a2 * math.cos(q2) - g.a3 * math.cos(q2 + q3)) / g.d5
        if abs(s234) <= 1.0:
            q_ur[3] = math.asin(s234) - q2 - q3
            return ur_to_report(q_ur)


@pytest.mark.parametrize('margin', [0.0, 1e-12, 1e-9, 1e-6, 1e-3])
def test_shoulder_singular_and_near_singular(margin: float, rng: np.random.Generator) -> None:
    for _ in range(100):
        q = shoulder_singular_q(rng, margin)
        T_base_tool = forward_kinematics(q)
        o5 = T_base_tool[:3, 3] - CB3_UR10.d6 * T_base_tool[:3, 2]
        assert math.hypot(o5[0], o5[1]) == pytest.approx(CB3_UR10.d4 + margin, abs=1e-12)
        Q = inverse_kinematics(T_base_tool, q_ref=q)
        assert_solutions_reach(Q, T_base_tool)
        assert angle_distance(Q, q).min() < 1e-6, (q, Q)


def test_wrist_centre_inside_shoulder_cylinder_is_unreachable() -> None:
    T_base_tool = np.eye(4)
    T_base_tool[:3, 3] = (0.05, 0.0, 0.8 + CB3_UR10.d6)  # z6 = +z: o5 at r = 0.05 < d4
    with pytest.raises(UnreachablePoseError, match='shoulder offset'):
        inverse_kinematics(T_base_tool)


def test_pose_beyond_reach_is_unreachable() -> None:
    T_base_tool = np.eye(4)
    T_base_tool[:3, 3] = (2.0, 0.5, 0.3)
    with pytest.raises(UnreachablePoseError, match='no joint configuration'):
        inverse_kinematics(T_base_tool)


# --- independent count of solutions: a numerical IK ----------------------------------------

def numerical_ik(T_base_tool: np.ndarray, rng: np.random.Generator, starts: int = 150
                 ) -> list[np.ndarray]:
    """Distinct solutions (wrapped to [-pi, pi)) found by Levenberg-Marquardt from random starts.

    Residual: the 12 entries of [R | p] minus the target (smooth everywhere, no Euler angles),
    with its exact Jacobian from the geometric one: d(R e_c) = w x (R e_c).
    """
    target = T_base_tool[:3, :].ravel()

    def residual(q: np.ndarray) -> np.ndarray:
        return forward_kinematics(q)[:3, :].ravel() - target

    def jacobian(q: np.ndarray) -> np.ndarray:
        T_q, J_q = forward_kinematics_and_jacobian(q)
        out = np.empty((3, 4, 6))
        for c in range(3):
            out[:, c, :] = np.cross(J_q[3:].T, T_q[:3, c]).T
        out[:, 3, :] = J_q[:3]
        return out.reshape(12, 6)

    found: list[np.ndarray] = []
    for _ in range(starts):
        res = least_squares(residual, rng.uniform(-np.pi, np.pi, 6), jac=jacobian, method='lm',
                            xtol=1e-15, ftol=1e-15, gtol=1e-15)
        if np.max(np.abs(residual(res.x))) > 1e-10:
            continue  # a local minimum, not a solution
        q = wrap_to_pi(res.x)
        if all(angle_distance(s, q)[0] > 1e-6 for s in found):
            found.append(q)
    return found


@pytest.mark.parametrize('name', ['X0', 'Xf', 'random', 'near_singular'])
def test_solution_count_matches_numerical_ik(name: str, rng: np.random.Generator) -> None:
    if name == 'X0':
        T_base_tool = pose_from_x(X0)
    elif name == 'Xf':
        T_base_tool = pose_from_x(XF)
    elif name == 'random':
        T_base_tool = forward_kinematics(np.array([0.4, -0.9, 1.2, 0.3, -0.8, 2.0]))
    else:
        T_base_tool = forward_kinematics(np.array([0.4, -0.9, 1.2, 0.3, 0.05, 2.0]))
    Q = inverse_kinematics(T_base_tool)
    assert_solutions_reach(Q, T_base_tool)
    numeric = numerical_ik(T_base_tool, rng)
    # Every numerical solution is one of the analytic ones, and vice versa.
    for q in numeric:
        assert angle_distance(Q, q).min() < 1e-6, q
    for q in Q:
        assert min(angle_distance(s, q)[0] for s in numeric) < 1e-6, q
    assert len(numeric) == len(Q)


def test_report_poses_have_four_solutions_not_eight() -> None:
    """requirements section 5 says 8 solutions each; the arm reaches X0 and Xf with 4 only.

    In the other wrist branch (q5 -> -q5 for the same shoulder) the wrist-1 origin o3 lies
    about 1.39 m from the shoulder, beyond the 1.1843 m reach |a2| + |a3| of the upper arm and
    forearm, so the elbow triangle cannot close; the numerical IK above agrees.
    """
    for x in (X0, XF):
        Q = inverse_kinematics(pose_from_x(x))
        assert len(Q) == 4
        # Two shoulder branches, each with elbow up and down and one wrist branch.
        assert len(np.unique(np.round(wrap_to_pi(Q[:, 0]), 9))) == 2
        assert len(np.unique(np.round(wrap_to_pi(Q[:, 4]), 9))) == 2


def test_xf_is_close_to_singular_for_every_solution() -> None:
    # requirements section 5: condition number 28-30 (28.4 - 29.7) for every IK solution.
    for q in inverse_kinematics(pose_from_x(XF)):
        cond = np.linalg.cond(geometric_jacobian(q))
        assert 20.0 < cond < 35.0, cond


def test_regression_wrist_singularity_keeps_every_branch() -> None:
    # acos(c5) near c5 = 1 gave q5 ~ 1.5e-8 instead of 1e-9: every candidate then missed the
    # pose by ~1e-8 and this reachable pose raised UnreachablePoseError.
    q = np.array([1.9163898891237885, 1.9348490455536158, 0.0962933399642707,
                  -1.3458496214483335, 1e-09, -0.7328149346083426])
    T_base_tool = forward_kinematics(q)
    Q = inverse_kinematics(T_base_tool, q_ref=q)
    assert_solutions_reach(Q, T_base_tool)
    assert angle_distance(Q, q).min() < 1e-3


def closest_one_at_a_time(T_path: np.ndarray, q_ref: np.ndarray, model: str) -> np.ndarray:
    out, q = [], q_ref
    for T_base_tool in T_path:
        q = closest_inverse_kinematics(T_base_tool, q, model)
        out.append(q)
    return np.array(out)


@pytest.mark.parametrize('model', PRESETS)
@pytest.mark.parametrize('through, tol', [
    ('generic', 1e-11), ('wrist_singularity', 1e-11),
    # At the stretched elbow acos(c3) turns a rounding of c3 into sqrt(eps) ~ 1.5e-8 rad.
    ('elbow_stretched', 1e-7)])
def test_closest_along_a_path_equals_one_pose_at_a_time(model: str, through: str, tol: float,
                                                        rng: np.random.Generator) -> None:
    for _ in range(40):
        q0 = random_q(rng)
        q1 = q0 + rng.uniform(-0.4, 0.4, 6)
        if through == 'wrist_singularity':
            q0[4] = q1[4] = 0.0  # every pose singular: q6 comes from the branch
        elif through == 'elbow_stretched':
            q0[2], q1[2] = -0.05, 0.05
        s = np.linspace(0.0, 1.0, 25)[:, None]
        T_path = forward_kinematics(q0 + s * (q1 - q0), model)
        q_ref = q0 + rng.uniform(-0.2, 0.2, 6)
        Q = closest_inverse_kinematics_along(T_path, q_ref, model)
        np.testing.assert_allclose(Q, closest_one_at_a_time(T_path, q_ref, model), rtol=0,
                                   atol=tol)
        np.testing.assert_allclose(forward_kinematics(Q, model), T_path, rtol=0, atol=POSE_TOL)


def test_closest_along_a_path_names_the_first_unreachable_pose() -> None:
    T_path = np.stack([pose_from_x(X0), pose_from_x(X0), pose_from_x(XF)])
    T_path[1, :3, 3] = [3.0, 0.0, 0.5]  # beyond reach
    T_path[2, :3, 3] = [0.0, 0.0, 0.2]  # wrist centre on the base axis
    with pytest.raises(UnreachablePathError) as err:
        closest_inverse_kinematics_along(T_path, np.zeros(6))
    assert err.value.index == 1
    with pytest.raises(UnreachablePoseError) as alone:
        closest_inverse_kinematics(T_path[1], closest_inverse_kinematics(T_path[0], np.zeros(6)))
    assert err.value.reason == str(alone.value)
    assert str(err.value) == f'pose 1 of the path: {alone.value}'


def test_closest_along_a_path_refuses_bad_input() -> None:
    T_path = np.stack([pose_from_x(X0)] * 3)
    with pytest.raises(InvalidInputError, match=r'\(N, 4, 4\)'):
        closest_inverse_kinematics_along(T_path[0], np.zeros(6))
    T_path[2, :3, :3] *= 1.01
    with pytest.raises(NotOrthonormalError, match=r'T_base_tool\[2\]'):
        closest_inverse_kinematics_along(T_path, np.zeros(6))
    T_path[2] = pose_from_x(X0)
    T_path[1, 0, 3] = np.nan
    with pytest.raises(InvalidInputError):
        closest_inverse_kinematics_along(T_path, np.zeros(6))


# -- continuous IK along a path, IK branches ---------------------------------------------------

def _turned_about_z(T: np.ndarray, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    Rz = np.array([[c, -s, 0.0, 0.0], [s, c, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0, 0, 0, 1.0]])
    return Rz @ T


def test_continuous_ik_follows_the_path_without_jumps_and_reproduces_it() -> None:
    from ur10_kinematics import continuous_inverse_kinematics_along
    q0 = np.array([0.2, -1.3, 1.4, -1.6, -1.5, 0.3])
    T0 = forward_kinematics(q0, 'ur')
    T = np.array([_turned_about_z(T0, a) for a in np.linspace(0.0, 0.5, 101)])
    Q = continuous_inverse_kinematics_along(T, q0, 'ur')
    np.testing.assert_allclose(forward_kinematics(Q, 'ur'), T, atol=1e-9)
    assert np.abs(np.diff(Q, axis=0)).max() < 0.01  # no branch change, no turn jump
    # Turning the base by 0.5 rad only moves the shoulder pan joint.
    np.testing.assert_allclose(Q[-1], q0 + [0.5, 0, 0, 0, 0, 0], atol=1e-9)


def test_continuous_ik_winds_past_a_joint_limit_instead_of_jumping() -> None:
    # closest_inverse_kinematics_along shifts q1 by a turn to stay within +-2 pi; the
    # continuous path goes on past the limit, so the caller can see the crossing.
    from ur10_kinematics import (
        closest_inverse_kinematics_along,
        continuous_inverse_kinematics_along,
    )
    q0 = np.array([2 * np.pi - 0.05, -1.3, 1.4, -1.6, -1.5, 0.3])
    T0 = forward_kinematics(q0, 'ur')
    T = np.array([_turned_about_z(T0, a) for a in np.linspace(0.0, 0.2, 41)])
    Q = continuous_inverse_kinematics_along(T, q0, 'ur')
    assert Q[-1, 0] == pytest.approx(2 * np.pi + 0.15, abs=1e-9)
    shifted = closest_inverse_kinematics_along(T, q0, 'ur')
    assert np.all(shifted[:, 0] <= 2 * np.pi)


def test_ik_branch_signs_match_the_closed_form_choices() -> None:
    from ur10_kinematics import ik_branch
    assert ik_branch([0.0, -1.2, 1.5, -1.9, -1.57, 0.0], 'ur') == (-1, -1, 1)
    q = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
    T = forward_kinematics(q, 'ur')
    branches = {ik_branch(s, 'ur') for s in inverse_kinematics(T, 'ur')}
    assert len(branches) == len(inverse_kinematics(T, 'ur')) == 8  # one solution per branch
    flipped = q.copy()
    flipped[4] = -flipped[4]
    assert ik_branch(flipped, 'ur')[1] == 1  # the wrist sign follows sin q5


def test_quaternion_multiply_composes_rotations() -> None:
    from ur10_kinematics import quaternion_multiply, rotations_from_unit_quaternions
    rng = np.random.default_rng(5)
    a = rng.normal(size=(50, 4))
    b = rng.normal(size=(50, 4))
    a /= np.linalg.norm(a, axis=1)[:, None]
    b /= np.linalg.norm(b, axis=1)[:, None]
    Ra, Rb = rotations_from_unit_quaternions(a), rotations_from_unit_quaternions(b)
    np.testing.assert_allclose(rotations_from_unit_quaternions(quaternion_multiply(a, b)),
                               Ra @ Rb, atol=1e-12)
    for qa, Rq in zip(a, Ra):
        np.testing.assert_allclose(Rq, rotation_from_quaternion_reference(qa), atol=1e-12)


def rotation_from_quaternion_reference(q: np.ndarray) -> np.ndarray:
    """R = (w^2 - v.v) I + 2 v v^T + 2 w [v]x (the textbook formula, independent)."""
    v, w = q[:3], q[3]
    skew = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return (w * w - v @ v) * np.eye(3) + 2 * np.outer(v, v) + 2 * w * skew
