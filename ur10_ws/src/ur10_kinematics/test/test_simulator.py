"""The kinematic simulator core: exact integration, limits, timeout, command validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ur10_kinematics import (
    DEFAULT_COMMAND_TIMEOUT,
    forward_kinematics,
    InvalidInputError,
    inverse_kinematics,
    JointLimitError,
    KinematicSimulator,
    REPORT_MODEL,
    UnreachablePoseError,
)

Q0 = np.array([0.1, -0.4, 0.9, -0.2, 0.6, 0.3])


def make_sim(q0: np.ndarray = Q0) -> KinematicSimulator:
    return KinematicSimulator.from_joint_positions(q0)


def test_integrates_exactly() -> None:
    sim = make_sim()
    cmd = np.array([0.1, -0.2, 0.3, -0.05, 0.4, -1.0])
    t, dt = 0.0, 0.002
    for _ in range(25):  # 25 steps of 2 ms, command refreshed every step
        sim.set_command(cmd, t)
        report = sim.step(t, dt)
        t += dt
        assert not report.timed_out
        np.testing.assert_array_equal(report.q_dot, cmd)
    np.testing.assert_allclose(sim.q, Q0 + cmd * 0.05, atol=1e-14)
    np.testing.assert_array_equal(sim.q_dot, cmd)
    # One step is q += q_dot dt, bit for bit.
    q_before = sim.q.copy()
    sim.set_command(cmd, t)
    report = sim.step(t, 0.01)
    np.testing.assert_array_equal(report.q, q_before + cmd * 0.01)
    # The report is a snapshot, not a view of the state.
    report.q[0] = 99.0
    assert sim.q[0] != 99.0


def test_speed_is_clamped_to_qd_max() -> None:
    sim = make_sim()
    vmax = np.asarray(REPORT_MODEL.qd_max)
    cmd = np.array([5.0, -5.0, 1.0, -10.0, 0.5, 3.2])
    sim.set_command(cmd, 0.0)
    report = sim.step(0.0, 0.01)
    np.testing.assert_array_equal(report.velocity_clamped, np.abs(cmd) > vmax)
    np.testing.assert_allclose(report.q_dot, np.clip(cmd, -vmax, vmax))
    np.testing.assert_allclose(report.q, Q0 + np.clip(cmd, -vmax, vmax) * 0.01)
    assert not report.position_clamped.any()


def test_stops_at_position_limits() -> None:
    hi = np.asarray(REPORT_MODEL.q_max)
    q0 = Q0.copy()
    q0[2] = hi[2] - 0.001  # elbow 1 mrad below its limit (pi)
    sim = make_sim(q0)
    cmd = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.1])
    sim.set_command(cmd, 0.0)
    report = sim.step(0.0, 0.01)
    assert report.q[2] == hi[2]
    assert report.position_clamped.tolist() == [False, False, True, False, False, False]
    assert report.q_dot[2] == 0.0  # the velocity at the end of the step: stopped
    assert report.q_dot[5] == 0.1
    report = sim.step(0.01, 0.01)
    assert report.q[2] == hi[2] and report.q_dot[2] == 0.0
    # Moving away from the limit is free again.
    sim.set_command(-cmd, 0.02)
    report = sim.step(0.02, 0.01)
    assert report.q[2] == pytest.approx(hi[2] - 0.01)
    assert not report.position_clamped.any()


def test_command_timeout_zeroes_velocity() -> None:
    assert DEFAULT_COMMAND_TIMEOUT == 0.1
    sim = make_sim()
    # Before any command: still.
    report = sim.step(0.0, 0.01)
    assert report.timed_out and not report.q_dot.any()
    cmd = np.full(6, 0.2)
    sim.set_command(cmd, 0.0)
    report = sim.step(0.09, 0.01)
    assert not report.timed_out
    np.testing.assert_array_equal(report.q_dot, cmd)
    # A step crossing the timeout integrates only its part before it, then stands still.
    q_before = sim.q.copy()
    report = sim.step(0.095, 0.01)
    assert report.timed_out
    np.testing.assert_allclose(report.q, q_before + cmd * 0.005, atol=1e-15)
    np.testing.assert_array_equal(report.q_dot, np.zeros(6))
    # Past the timeout nothing moves.
    q_before = sim.q.copy()
    report = sim.step(0.2, 0.01)
    assert report.timed_out
    np.testing.assert_array_equal(report.q_dot, np.zeros(6))
    np.testing.assert_array_equal(sim.q, q_before)
    # A fresh command moves it again.
    sim.set_command(cmd, 2.0)
    assert not sim.step(2.0, 0.01).timed_out


def test_custom_timeout() -> None:
    sim = KinematicSimulator.from_joint_positions(Q0, command_timeout=0.5)
    sim.set_command(np.ones(6) * 0.1, 0.0)
    assert not sim.step(0.4, 0.01).timed_out
    assert sim.step(0.51, 0.01).timed_out


@pytest.mark.parametrize('bad', [np.zeros(5), np.zeros(7), [0.1, 0.2, math.nan, 0, 0, 0],
                                 [math.inf] * 6, ['a'] * 6])
def test_invalid_command_leaves_state_untouched(bad) -> None:
    sim = make_sim()
    good = np.array([0.1, 0.0, -0.1, 0.0, 0.2, 0.0])
    sim.set_command(good, 0.0)
    sim.step(0.0, 0.01)
    q_before, qd_before = sim.q.copy(), sim.q_dot.copy()
    with pytest.raises(InvalidInputError, match='velocity command'):
        sim.set_command(bad, 0.05)
    np.testing.assert_array_equal(sim.q, q_before)
    np.testing.assert_array_equal(sim.q_dot, qd_before)
    # The previous command, with its original time stamp, still applies...
    report = sim.step(0.05, 0.01)
    np.testing.assert_array_equal(report.q_dot, good)
    # ...and times out relative to t = 0, not to the rejected command's time.
    assert sim.step(0.11, 0.01).timed_out


def test_wrong_length_message_names_the_joints() -> None:
    with pytest.raises(InvalidInputError, match='6 values.*shoulder_pan_joint.*got 5'):
        make_sim().set_command(np.zeros(5), 0.0)


def test_bad_construction_and_step() -> None:
    with pytest.raises(JointLimitError, match='elbow_joint'):
        KinematicSimulator.from_joint_positions([0, 0, 3.5, 0, 0, 0])
    with pytest.raises(InvalidInputError):
        KinematicSimulator.from_joint_positions([0, 0, math.nan, 0, 0, 0])
    with pytest.raises(InvalidInputError, match='command_timeout'):
        KinematicSimulator.from_joint_positions(Q0, command_timeout=0.0)
    with pytest.raises(InvalidInputError, match='dt'):
        make_sim().step(0.0, 0.0)


def test_from_tool_pose_picks_the_branch_closest_to_reference(rng: np.random.Generator
                                                               ) -> None:
    for _ in range(20):
        q_true = rng.uniform(-np.pi, np.pi, 6)
        T_base_tool = forward_kinematics(q_true)
        solutions = inverse_kinematics(T_base_tool)
        assert len(solutions) >= 2
        d_min = min(np.linalg.norm(a - b) for i, a in enumerate(solutions)
                    for b in solutions[i + 1:])
        for q_branch in solutions:
            # A reference clearly nearer this branch than any other (triangle inequality).
            noise = rng.normal(size=6)
            q_ref = q_branch + 0.3 * d_min * noise / np.linalg.norm(noise)
            sim = KinematicSimulator.from_tool_pose(T_base_tool, q_ref)
            expected = q_branch + 2 * np.pi * np.round((q_ref - q_branch) / (2 * np.pi))
            np.testing.assert_allclose(sim.q, expected, atol=1e-7)
            np.testing.assert_allclose(forward_kinematics(sim.q), T_base_tool, atol=1e-9)


def test_from_tool_pose_unreachable() -> None:
    T = np.eye(4)
    T[:3, 3] = (2.5, 0.0, 0.0)
    with pytest.raises(UnreachablePoseError):
        KinematicSimulator.from_tool_pose(T, np.zeros(6))
