"""SimRuntime and build_sim_settings without rclpy: commands, stepping, lockstep, status.

The node tests (test_sim_node.py) check that sim_node wires these to its topics over DDS.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from ur10_kinematics import (
    closest_inverse_kinematics,
    forward_kinematics,
    rotation_from_euler_xyz_intrinsic,
    rotation_from_rpy,
)
from ur10_kinematics.errors import InvalidInputError, KinematicsError
from ur10_kinematics.model import convert_joint_positions
from ur10_sim.config import build_sim_settings, DEFAULT_INITIAL_POSITIONS
from ur10_sim.runtime import CLOCK_PERIOD_NS, LOCKSTEP_START_NS, next_deadline, SimRuntime

NS = 1_000_000_000
# The report's X0 (requirements section 5) and the IK branch reference of the report_4_3 scenario.
X0_POSITION = [1.06034935, 0.53317201, 0.56651503]
X0_EULER = [0.30910149216651917, -0.4955812096595764, 0.5295810699462891]
X0_BRANCH = [-1.2, 1.2, 0.3, -0.5, 1.7, -1.5]
X0_OTHER_BRANCHES = {  # references near X0's other three IK solutions
    'elbow': [-1.2, 1.5, -0.3, -0.1, 1.7, -1.5],
    'shoulder': [2.2, -1.5, 0.3, 0.1, -1.6, -1.7],
}


class Log:
    def __init__(self) -> None:
        self.lines: list[tuple[int, str]] = []

    def __call__(self, severity: int, text: str) -> None:
        self.lines.append((severity, text))


def runtime(**params: Any) -> tuple[SimRuntime, Log]:
    log = Log()
    return SimRuntime(build_sim_settings(params), log), log


def test_default_start_is_the_same_arm_pose_in_both_conventions() -> None:
    ur, report = build_sim_settings({}), build_sim_settings({'model': 'report'})
    np.testing.assert_allclose(report.q_start, DEFAULT_INITIAL_POSITIONS)
    np.testing.assert_allclose(ur.q_start, convert_joint_positions(
        np.asarray(DEFAULT_INITIAL_POSITIONS), 'report', 'ur'))
    np.testing.assert_allclose(forward_kinematics(ur.q_start, ur.model),
                               forward_kinematics(report.q_start, report.model), atol=1e-12)


def test_start_from_a_tool_pose_on_the_branch_of_the_reference() -> None:
    q_ref = build_sim_settings({}).q_start
    T = forward_kinematics(q_ref, 'ur')
    cfg = build_sim_settings({'initial_tool_position': T[:3, 3].tolist(),
                            'initial_tool_orientation_xyzw': [0.0, 0.0, 0.0, 1.0]})
    assert np.allclose(forward_kinematics(cfg.q_start, 'ur')[:3, 3], T[:3, 3], atol=1e-9)


@pytest.mark.parametrize('params, message', [
    ({'initial_positions': [0.0] * 5}, "'initial_positions' must be 0 or 6 values"),
    ({'initial_tool_position': [0.5, 0.2, 0.6]},
     'initial_tool_position is set but neither initial_tool_orientation_xyzw nor'),
    ({'initial_tool_euler': [0.0, 0.0, 0.0]}, 'initial_tool_position is not'),
    ({'initial_tool_position': [5.0, 0.0, 0.0], 'initial_tool_euler': [0.0, 0.0, 0.0]},
     "no joint configuration of model 'ur' reaches position [5.0, 0.0, 0.0] m"),
    ({'rate_hz': 0.0}, "'rate_hz' must be values in [1, 5000]"),
    ({'model': 'ur5'}, "'model' must be one of ['report', 'ur']"),
])
def test_bad_parameters_are_refused_with_the_reason(params: dict[str, Any],
                                                    message: str) -> None:
    with pytest.raises(ValueError) as err:
        build_sim_settings(params)
    assert message in str(err.value)


def test_a_start_outside_the_joint_limits_is_refused() -> None:
    with pytest.raises(KinematicsError, match='outside the limits'):
        runtime(initial_positions=[0.0, 0.5, 1.2, -0.3, 1.5, 7.0])


def test_next_deadline_sleeps_when_early_and_skips_whole_missed_periods() -> None:
    us = 1_000  # ns
    t0, period = 10 * NS, 2_000 * us
    assert next_deadline(t0, t0 + 500 * us, period) == (1_500 * us, t0 + period, 0)
    assert next_deadline(t0, t0 + 3_000 * us, period) == (0, t0 + period, 0)
    # Stalled 15.5 ms: 7 whole periods skipped, the grid kept.
    assert next_deadline(t0, t0 + 17_500 * us, period) == (0, t0 + 16_000 * us, 7)
    # Stalled while sleeping: the state taken on waking (0.4 ms ago) was the state of now,
    # so the grid goes on a period after it instead of taking another at once.
    assert next_deadline(t0, t0 + 17_500 * us, period, stepped_ns=t0 + 17_100 * us) == (
        1_600 * us, t0 + 19_100 * us, 7)
    # Stalled in the step (taken 15 ms ago): the state of now is taken at once.
    assert next_deadline(t0, t0 + 17_500 * us, period, stepped_ns=t0 + 2_500 * us) == (
        0, t0 + 16_000 * us, 7)


def test_real_time_integrates_the_elapsed_time_and_follows_a_clock_stepping_back() -> None:
    rt, _ = runtime(command_timeout=1.0)
    q0 = rt.sim.q.copy()
    first = rt.real_time_step(100 * NS)
    assert first.stamp_ns == 100 * NS and first.q == q0.tolist()
    assert rt.on_command([0.1, 0.0, 0.0, 0.0, 0.0, -0.2], 100 * NS)
    rt.real_time_step(100 * NS + 50_000_000)  # 50 ms
    np.testing.assert_allclose(rt.sim.q - q0, [0.005, 0, 0, 0, 0, -0.01], atol=1e-12)
    back = rt.real_time_step(99 * NS)
    assert back.stamp_ns == 99 * NS
    np.testing.assert_allclose(rt.sim.q - q0, [0.005, 0, 0, 0, 0, -0.01], atol=1e-12)
    assert rt.published == 3


def test_a_bad_command_is_refused_counted_logged_and_stops_the_arm() -> None:
    rt, log = runtime()
    rt.real_time_step(NS)
    assert rt.on_command([0.1] * 6, NS)
    assert not rt.on_command([0.1] * 5, NS + 1_000_000)
    assert not rt.on_command(None, NS + 2_000_000, 'not a Float64MultiArray')
    assert rt.refused == 2 and rt.accepted == 1
    assert log.lines[-1] == (2, 'refused command (arm stopped): not a Float64MultiArray')
    sample = rt.real_time_step(NS + 10_000_000)
    assert sample.q_dot == [0.0] * 6
    st = rt.status(0)
    severity, message, values = st.level, st.message, st.values
    assert severity == 2 and message.startswith('2 command(s) refused')
    assert values['commands_refused'] == 2 and values['missed_ticks'] == 0


def test_the_arm_stops_after_command_timeout_once_logged() -> None:
    rt, log = runtime(command_timeout=0.1)
    rt.real_time_step(NS)
    rt.on_command([0.2] * 6, NS)
    rt.real_time_step(NS + 50_000_000)
    assert rt.sim.q_dot.any()
    rt.real_time_step(NS + 300_000_000)
    assert not rt.sim.q_dot.any() and rt.timeouts == 1
    assert (1, 'no command for command_timeout: arm stopped') in log.lines
    assert rt.status(0).message == 'no recent command: holding still'


def test_lockstep_stands_still_until_commanded_then_steps_with_each_answer() -> None:
    rt, log = runtime(lockstep=True, lockstep_timeout=5.0)
    assert rt.lockstep_wait_s() == pytest.approx(0.2)
    sample, clock_due = rt.lockstep_step()  # nobody commands: the same state again
    assert sample.stamp_ns == LOCKSTEP_START_NS and not clock_due
    command = np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    q0 = rt.sim.q.copy()
    stamps, clocks = [], []
    for _ in range(10):
        rt.on_command(np.zeros(6), 0)  # the commands topic, any order (lockstep: sim time)
        rt.on_answer(rt.sim_ns, command)                 # the answer carries the command
        assert rt.answered
        sample, clock_due = rt.lockstep_step()
        stamps.append(sample.stamp_ns)
        clocks.append(clock_due)
    period = rt.period_ns
    assert stamps == [LOCKSTEP_START_NS + k * period for k in range(1, 11)]
    assert clocks == [(LOCKSTEP_START_NS + k * period) % CLOCK_PERIOD_NS == 0
                      for k in range(1, 11)]
    np.testing.assert_allclose(rt.sim.q - q0, command * 10 * period / NS, atol=1e-12)
    assert rt.lockstep_wait_s() == 5.0
    # No answer within the wait: one step with the command in force, counted and logged.
    assert not rt.answered
    rt.lockstep_step()
    assert rt.lockstep_timeouts == 1 and rt.status(0).values['lockstep_timeouts'] == 1
    assert log.lines[-1] == (1, 'lockstep: no command for 5.0 s; stepping without one')
    with pytest.raises(InvalidInputError):
        rt.on_answer(rt.sim_ns, [np.nan] * 6)
    assert not rt.answered  # an invalid answer is ignored


def test_an_answer_by_joint_name_is_mapped_to_model_order_or_ignored_and_logged() -> None:
    rt, log = runtime(lockstep=True)
    names = list(rt.config.model.joint_names)
    command = np.arange(1.0, 7.0) * 0.01
    rt.on_command(np.zeros(6), 0)
    shuffled = names[::-1] + ['gripper_joint']
    velocity = np.append(command[::-1], 9.0)
    assert rt.on_answer_by_name(rt.sim_ns, shuffled, velocity) and rt.answered
    q0 = rt.sim.q.copy()
    rt.lockstep_step()
    np.testing.assert_allclose(rt.sim.q - q0, command * rt.period_ns / NS, atol=1e-12)
    for bad_names, bad_velocity, needle in [
            (names[:5], command[:5], 'an answer needs a velocity for each joint'),
            (names, command[:5], 'with 5 velocities'),
            (names, np.append(command[:5], np.nan), 'NaN or inf')]:
        assert not rt.on_answer_by_name(rt.sim_ns, bad_names, bad_velocity)
        assert not rt.answered
        severity, text = log.lines[-1]
        assert severity == 2 and text.startswith('ignoring lockstep_answer: ')
        assert needle in text
    rt.refuse_answer('truncated message')
    assert log.lines[-1] == (2, 'ignoring lockstep_answer: truncated message')


def test_status_is_stamped_with_sim_time_in_lockstep_else_the_node_clock() -> None:
    rt, _ = runtime()
    assert rt.status_stamp_ns(5 * NS + 3) == 5 * NS + 3
    rt_lockstep, _ = runtime(lockstep=True)
    assert rt_lockstep.status_stamp_ns(5 * NS + 3) == LOCKSTEP_START_NS
    assert rt_lockstep.status(5 * NS + 3).stamp_ns == LOCKSTEP_START_NS


@pytest.mark.parametrize('convention,R_fn,euler,reference,position', [
    pytest.param('xyz_intrinsic', rotation_from_euler_xyz_intrinsic, X0_EULER, X0_BRANCH,
                 X0_POSITION, id='report-X0-scenario-branch'),
    pytest.param('xyz_intrinsic', rotation_from_euler_xyz_intrinsic, X0_EULER,
                 X0_OTHER_BRANCHES['elbow'], X0_POSITION, id='report-X0-other-elbow'),
    pytest.param('xyz_intrinsic', rotation_from_euler_xyz_intrinsic, X0_EULER,
                 X0_OTHER_BRANCHES['shoulder'], X0_POSITION, id='report-X0-other-shoulder'),
    pytest.param('rpy', rotation_from_rpy, [0.4, -0.3, 1.1], [0.3, 0.6, 1.0, -0.4, 1.4, 0.2],
                 [0.7, -0.3, 0.6], id='rpy'),
])
def test_initial_tool_pose_starts_at_the_ik_solution_closest_to_the_reference(
        convention: str, R_fn: Callable[..., np.ndarray], euler: list[float],
        reference: list[float], position: list[float]) -> None:
    cfg = build_sim_settings({'model': 'report', 'initial_tool_position': position,
                            'initial_tool_euler': euler,
                            'initial_tool_euler_convention': convention,
                            'initial_branch_reference': reference})
    T = np.eye(4)
    T[:3, :3] = R_fn(*euler)
    T[:3, 3] = position
    np.testing.assert_allclose(cfg.q_start, closest_inverse_kinematics(T, reference, 'report'),
                               atol=1e-12)
    np.testing.assert_allclose(forward_kinematics(cfg.q_start, 'report'), T, atol=1e-9)


def test_branch_reference_selects_the_branch() -> None:
    """The X0 cases above start on different branches (shoulder q1, elbow q3 signs)."""
    T = np.eye(4)
    T[:3, :3] = rotation_from_euler_xyz_intrinsic(*X0_EULER)
    T[:3, 3] = X0_POSITION
    a = closest_inverse_kinematics(T, X0_BRANCH, 'report')
    b = closest_inverse_kinematics(T, X0_OTHER_BRANCHES['elbow'], 'report')
    c = closest_inverse_kinematics(T, X0_OTHER_BRANCHES['shoulder'], 'report')
    assert a[0] == pytest.approx(-1.236, abs=0.01) and a[2] > 0.3
    assert b[0] == pytest.approx(-1.236, abs=0.01) and b[2] < -0.3
    assert c[0] == pytest.approx(2.172, abs=0.01)


def test_a_command_above_the_speed_limit_is_clamped_and_warned() -> None:
    rt, _ = runtime(command_timeout=1.0)
    vmax = rt.config.model.velocity_limits
    command = np.zeros(6)
    command[0] = -3.0  # shoulder_pan limit 2.094 rad/s
    rt.real_time_step(0)
    rt.on_command(command, 0)
    sample = rt.real_time_step(NS // 100)
    assert sample.q_dot[0] == -vmax[0] and vmax[0] == pytest.approx(2.094)
    st = rt.status(0)
    severity, message, values = st.level, st.message, st.values
    assert severity == 1 and message == 'limits reached (see values)'
    assert values['velocity_clamp_steps'] >= 1


def test_a_joint_held_at_its_position_limit_is_named_while_pushed_there() -> None:
    rt, log = runtime(command_timeout=1.0)
    upper = rt.config.model.upper_limits[2]  # elbow_joint, pi rad
    rt.real_time_step(0)
    command = np.zeros(6)
    command[2] = 3.0  # rad/s towards the upper limit, within the speed limit
    t_ns = 0
    for _ in range(200):  # 2 s at 100 Hz: the elbow reaches pi from DEFAULT_INITIAL_POSITIONS
        rt.on_command(command, t_ns)
        t_ns += NS // 100
        sample = rt.real_time_step(t_ns)
    assert sample.q[2] == pytest.approx(upper)
    st = rt.status(0)
    severity, message, values = st.level, st.message, st.values
    assert severity == 1
    assert message == 'held at its position limit: elbow_joint (upper limit 3.1416 rad)'
    assert values['joints_at_limit'] == ['elbow_joint (upper limit 3.1416 rad)']
    assert [text for s, text in log.lines if 'held at' in text] == [
        'elbow_joint (upper limit 3.1416 rad): held at its position limit'], log.lines
    command[2] = -1.0  # away from it
    rt.on_command(command, t_ns)
    rt.real_time_step(t_ns + NS // 100)
    st = rt.status(0)
    severity, message, values = st.level, st.message, st.values
    assert (severity, message) == (1, 'limits reached (see values)')
    assert values['joints_at_limit'] == []
    assert log.lines[-1] == (0, 'elbow_joint (upper limit 3.1416 rad): no longer pushed into '
                                'its position limit')


def test_a_second_commander_stops_the_arm_and_commands_are_ignored_until_it_is_gone() -> None:
    rt, _ = runtime(command_timeout=1.0)
    rt.real_time_step(NS)
    assert rt.on_command([0.1] * 6, NS)
    rt.real_time_step(NS + 10_000_000)
    reason = '2 publishers of /forward_velocity_controller/commands (1 allowed): /a, /b'
    rt.set_writer_conflict(reason, NS + 10_000_000)
    q = rt.sim.q.copy()
    assert not rt.on_command([0.3] * 6, NS + 20_000_000)
    sample = rt.real_time_step(NS + 50_000_000)
    assert sample.q_dot == [0.0] * 6 and np.array_equal(rt.sim.q, q)
    st = rt.status(0)
    severity, message, values = st.level, st.message, st.values
    assert severity == 2 and reason in message
    assert values['commands_ignored'] == 1 and values['writer_conflicts'] == 1
    assert values['commands_refused'] == 0  # ignored, not refused: the commands were valid
    rt.set_writer_conflict('', NS + 60_000_000)
    assert rt.on_command([0.1] * 6, NS + 70_000_000)
    rt.real_time_step(NS + 80_000_000)
    assert rt.sim.q_dot.any() and rt.status(0).level == 0


def test_lockstep_steps_on_standing_still_during_a_writer_conflict() -> None:
    rt, _ = runtime(lockstep=True)
    rt.on_command(np.zeros(6), 0)
    rt.set_writer_conflict('2 publishers of /c (1 allowed): /a, /b', 0)
    q = rt.sim.q.copy()
    for _ in range(3):
        rt.on_answer(rt.sim_ns, [0.5] * 6)
        rt.lockstep_step()
    assert np.array_equal(rt.sim.q, q) and rt.sim_ns == LOCKSTEP_START_NS + 3 * rt.period_ns
