"""SimRuntime and build_sim_config without rclpy: commands, stepping, lockstep, status.

The node tests (test_sim_node.py) check that sim_node wires these to its topics over DDS.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from ur10_kinematics import forward_kinematics
from ur10_kinematics.errors import InvalidInputError
from ur10_kinematics.model import convert_joint_positions
from ur10_sim.config import build_sim_config, DEFAULT_INITIAL_POSITIONS
from ur10_sim.runtime import CLOCK_PERIOD_NS, LOCKSTEP_START_NS, next_deadline, SimRuntime

NS = 1_000_000_000


class Log:
    def __init__(self) -> None:
        self.lines: list[tuple[int, str]] = []

    def __call__(self, severity: int, text: str) -> None:
        self.lines.append((severity, text))


def runtime(**params: Any) -> tuple[SimRuntime, Log]:
    log = Log()
    return SimRuntime(build_sim_config(params), log), log


def test_default_start_is_the_same_arm_pose_in_both_conventions() -> None:
    ur, report = build_sim_config({}), build_sim_config({'model': 'report'})
    np.testing.assert_allclose(report.q_start, DEFAULT_INITIAL_POSITIONS)
    np.testing.assert_allclose(ur.q_start, convert_joint_positions(
        np.asarray(DEFAULT_INITIAL_POSITIONS), 'report', 'ur'))
    np.testing.assert_allclose(forward_kinematics(ur.q_start, ur.model),
                               forward_kinematics(report.q_start, report.model), atol=1e-12)


def test_start_from_a_tool_pose_on_the_branch_of_the_reference() -> None:
    q_ref = build_sim_config({}).q_start
    T = forward_kinematics(q_ref, 'ur')
    cfg = build_sim_config({'initial_tool_position': T[:3, 3].tolist(),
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
        build_sim_config(params)
    assert message in str(err.value)


def test_next_deadline_sleeps_when_early_and_skips_whole_missed_periods() -> None:
    assert next_deadline(10.0, 10.0005, 0.002) == pytest.approx((0.0015, 10.002, 0))
    assert next_deadline(10.0, 10.003, 0.002) == pytest.approx((0.0, 10.002, 0))
    sleep, deadline, missed = next_deadline(10.0, 10.0175, 0.002)  # stalled 15.5 ms
    assert (sleep, missed) == (0.0, 7) and deadline == pytest.approx(10.016)


def test_real_time_integrates_the_elapsed_time_and_follows_a_clock_stepping_back() -> None:
    rt, _ = runtime(command_timeout=1.0)
    q0 = rt.sim.q.copy()
    first = rt.real_time_step(100 * NS)
    assert first.stamp_ns == 100 * NS and first.q == q0.tolist()
    assert rt.on_command([0.1, 0.0, 0.0, 0.0, 0.0, -0.2], 100.0)
    rt.real_time_step(100 * NS + 50_000_000)  # 50 ms
    np.testing.assert_allclose(rt.sim.q - q0, [0.005, 0, 0, 0, 0, -0.01], atol=1e-12)
    back = rt.real_time_step(99 * NS)
    assert back.stamp_ns == 99 * NS
    np.testing.assert_allclose(rt.sim.q - q0, [0.005, 0, 0, 0, 0, -0.01], atol=1e-12)
    assert rt.published == 3


def test_a_bad_command_is_refused_counted_logged_and_stops_the_arm() -> None:
    rt, log = runtime()
    rt.real_time_step(NS)
    assert rt.on_command([0.1] * 6, 1.0)
    assert not rt.on_command([0.1] * 5, 1.001)
    assert not rt.on_command(None, 1.002, 'not a Float64MultiArray')
    assert rt.refused == 2 and rt.accepted == 1
    assert log.lines[-1] == (2, 'refused command (arm stopped): not a Float64MultiArray')
    sample = rt.real_time_step(NS + 10_000_000)
    assert sample.q_dot == [0.0] * 6
    severity, message, values = rt.status()
    assert severity == 2 and message.startswith('2 command(s) refused')
    assert values['commands_refused'] == 2 and values['missed_ticks'] == 0


def test_the_arm_stops_after_command_timeout_once_logged() -> None:
    rt, log = runtime(command_timeout=0.1)
    rt.real_time_step(NS)
    rt.on_command([0.2] * 6, 1.0)
    rt.real_time_step(NS + 50_000_000)
    assert rt.sim.q_dot.any()
    rt.real_time_step(NS + 300_000_000)
    assert not rt.sim.q_dot.any() and rt.timeouts == 1
    assert (1, 'no command for command_timeout: arm stopped') in log.lines
    assert rt.status()[1] == 'no recent command: holding still'


def test_lockstep_stands_still_until_commanded_then_steps_with_each_answer() -> None:
    rt, log = runtime(lockstep=True, lockstep_timeout=5.0)
    assert rt.lockstep_wait_s() == pytest.approx(0.2)
    sample, clock_due = rt.lockstep_step()  # nobody commands: the same state again
    assert sample.stamp_ns == LOCKSTEP_START_NS and not clock_due
    command = np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    q0 = rt.sim.q.copy()
    stamps, clocks = [], []
    for _ in range(10):
        rt.on_command(np.zeros(6), rt.command_time(0))  # the commands topic, any order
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
    assert rt.lockstep_timeouts == 1 and rt.status()[2]['lockstep_timeouts'] == 1
    assert log.lines[-1] == (1, 'lockstep: no command for 5.0 s; stepping without one')
    with pytest.raises(InvalidInputError):
        rt.on_answer(rt.sim_ns, [np.nan] * 6)
    assert not rt.answered  # an invalid answer is ignored
