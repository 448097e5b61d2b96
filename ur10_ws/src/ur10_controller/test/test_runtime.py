"""ControllerRuntime without rclpy: pairing, gates, lockstep wait, watchdog, status.

Every rule controller_node applies is driven here on stamps and arrays; the node tests over
DDS check only that the node wires these answers to its topics.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from ur10_controller import CycleStatus, PoseController
from ur10_controller.parameters import build_controller_settings
from ur10_controller.runtime import Answer, ControllerRuntime
from ur10_kinematics import forward_kinematics, get_model

MODEL = get_model('ur')
Q0 = np.array([-1.5707963267948966, -1.0707963267948966, 1.2, -1.8707963267948966,
               1.5707963267948966, 0.0])
T0 = forward_kinematics(Q0, MODEL)
NS = 1_000_000_000
START = 1_700_000_000 * NS  # a wall-clock-like stamp, ns
MS = 1_000_000
PERIOD = 2_000_000  # 500 Hz joint states


class Log:
    def __init__(self) -> None:
        self.lines: list[tuple[int, str]] = []

    def __call__(self, severity: int, text: str) -> None:
        self.lines.append((severity, text))


def runtime(counts: tuple[int, int, int] = (1, 1, 1), **params: Any
            ) -> tuple[ControllerRuntime, Log]:
    log = Log()
    return ControllerRuntime(build_controller_settings(params), lambda: counts, log,
                             START), log


def goal(offset_m: float) -> np.ndarray:
    T = T0.copy()
    T[0, 3] += offset_m
    return T


def js(rt: ControllerRuntime, stamp_ns: int, q: np.ndarray = Q0, **kw: Any) -> list[Answer]:
    now = kw.pop('now', stamp_ns)
    return rt.on_joint_state(stamp_ns, q, None, now, kw.pop('sent', now), kw.pop('mono', 0),
                             **kw)


def test_each_joint_state_gets_one_answer_equal_to_the_pose_controller() -> None:
    rt, _ = runtime(kp=2.0)
    twist = np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.02])
    assert rt.on_desired_pose(START, goal(0.01), START) == []
    assert rt.on_desired_twist(START, twist) == []
    ref = PoseController(build_controller_settings({'kp': 2.0}).law, 0.1)
    ref.set_desired(START / NS, goal(0.01), twist, stamp=0.0)
    for k in range(1, 5):
        stamp = START + k * PERIOD
        (answer,) = js(rt, stamp)
        expected = ref.update(stamp / NS, Q0, k * PERIOD / NS, None, t_sent=stamp / NS)
        assert answer.stamp_ns == stamp and answer.answers_joint_state
        np.testing.assert_allclose(answer.output.q_dot, expected.q_dot, atol=1e-12)
    assert rt.cycles == 4


def test_a_twist_is_paired_with_the_pose_of_its_stamp_whichever_comes_first() -> None:
    twist_a = np.array([0.0, 0.02, 0.0, 0.0, 0.0, 0.0])
    twist_b = np.array([0.0, 0.0, 0.03, 0.0, 0.0, 0.0])
    rt, _ = runtime()
    rt.on_desired_twist(START, twist_a)                 # twist before its pose
    rt.on_desired_pose(START, goal(0.0), START)
    np.testing.assert_array_equal(rt.controller.twist_des, twist_a)
    rt.on_desired_pose(START + 10 * PERIOD, goal(0.0), START)
    rt.on_desired_twist(START, twist_b)                 # late twist of the older pose
    # The newer pose keeps the newest twist until its own comes; the old one got twist_b.
    np.testing.assert_array_equal(rt.controller.twist_des, twist_a)
    assert rt.on_desired_twist(START + 10 * PERIOD, twist_b) == []
    np.testing.assert_array_equal(rt.controller.twist_des, twist_b)


def test_invalid_and_stale_joint_states_give_zero_velocity() -> None:
    rt, log = runtime(max_joint_state_age=0.5)
    rt.on_desired_pose(START, goal(0.05), START)
    rt.on_desired_twist(START, np.zeros(6))
    (bad,) = rt.on_joint_state(START + PERIOD, None, None, START, 0, 0,
                               'joint wrist_3_joint missing')
    assert bad.output.status is CycleStatus.INPUT_INVALID and not bad.decoded
    assert not bad.output.q_dot.any() and bad.report_now
    assert log.lines[-1] == (2, 'input_invalid: invalid joint_states: joint wrist_3_joint '
                                'missing -> zero velocity')
    (old,) = js(rt, START + 2 * PERIOD, now=START + 900 * MS)
    assert old.output.status is CycleStatus.INPUT_STALE and not old.output.q_dot.any()
    assert 'joint_states stamp is 0.896 s old (max_joint_state_age 0.5 s)' in (
        old.output.message)
    (fresh,) = js(rt, START + 3 * PERIOD, sent=START + 902 * MS)
    assert fresh.output.status not in (CycleStatus.INPUT_STALE, CycleStatus.INPUT_INVALID)
    # The ramp restarts from zero after the stop, then moves.
    (moving,) = js(rt, START + 4 * PERIOD, sent=START + 904 * MS)
    assert np.abs(moving.output.q_dot).max() > 0.0


def test_zero_velocity_until_the_outputs_have_their_subscribers() -> None:
    counts = [0, 0, 0]
    log = Log()
    rt = ControllerRuntime(build_controller_settings({'wait_for_subscribers': 2}),
                           lambda: (counts[0], counts[1], counts[2]), log, START)
    rt.on_desired_pose(START, goal(0.05), START)
    rt.on_desired_twist(START, np.zeros(6))
    (wait,) = js(rt, START + PERIOD)
    assert wait.output.status is CycleStatus.NO_DESIRED and not wait.output.q_dot.any()
    assert wait.output.message == ('waiting for subscribers (wait_for_subscribers 2): '
                                   'commands 0/2, tcp_pose 0/1, controller_state 0/1')
    counts[:] = [2, 1, 0]
    assert js(rt, START + 2 * PERIOD)[0].output.status is CycleStatus.NO_DESIRED
    counts[:] = [2, 1, 1]
    assert np.abs(js(rt, START + 3 * PERIOD)[0].output.q_dot).max() > 0.0
    counts[:] = [0, 0, 0]  # met once: latched
    assert np.abs(js(rt, START + 4 * PERIOD)[0].output.q_dot).max() > 0.0
    assert (0, '2 subscribers of commands, 1 of tcp_pose, 1 of controller_state: '
               'controlling') in log.lines


def test_tcp_pose_is_due_at_state_publish_rate_on_the_stamps() -> None:
    rt, _ = runtime(state_publish_rate=50.0)
    rt.on_desired_pose(START, goal(0.0), START)
    due = [js(rt, START + k * PERIOD)[0].publish_tcp_pose for k in range(1, 21)]
    assert due == [k % 10 == 1 for k in range(1, 21)]
    rt_never, _ = runtime(state_publish_rate=0.0)
    rt_never.on_desired_pose(START, goal(0.0), START)
    assert not any(js(rt_never, START + k * PERIOD)[0].publish_tcp_pose for k in range(5))


def test_watchdog_sends_one_zero_command_per_gap_and_none_in_lockstep() -> None:
    rt, _ = runtime(joint_state_timeout=0.1)
    t0 = START
    assert rt.on_watchdog(t0 + 50 * MS, 0) is None
    stop = rt.on_watchdog(t0 + 150 * MS, 0)
    assert stop is not None and not stop.answers_joint_state
    assert stop.output.status is CycleStatus.INPUT_STALE
    assert stop.output.message == 'no joint_states for 0.1 s'
    assert rt.on_watchdog(t0 + 300 * MS, 0) is None  # once per gap
    js(rt, START + PERIOD, now=t0 + 310 * MS)
    assert rt.on_watchdog(t0 + 350 * MS, 0) is None
    assert rt.on_watchdog(t0 + 450 * MS, 0) is not None
    assert rt.cycles == 1  # watchdog commands answer no joint state
    rt_lockstep, _ = runtime(lockstep=True, joint_state_timeout=0.1)
    assert rt_lockstep.on_watchdog(t0 + 10 * NS, 0) is None


def lockstep_runtime(**params: Any) -> tuple[ControllerRuntime, Log]:
    return runtime(**{'lockstep': True, 'lockstep_wait': 0.5, **params})


def sample(rt: ControllerRuntime, stamp_ns: int, twist_first: bool = False) -> list[Answer]:
    if twist_first:
        out = rt.on_desired_twist(stamp_ns, np.zeros(6))
        return out + rt.on_desired_pose(stamp_ns, goal(0.01), 0)
    out = rt.on_desired_pose(stamp_ns, goal(0.01), 0)
    return out + rt.on_desired_twist(stamp_ns, np.zeros(6))


def test_lockstep_joint_state_waits_for_a_complete_pair_stamped_after_it() -> None:
    rt, _ = lockstep_runtime()
    assert js(rt, START) == []                      # no desired pose at all: waits
    assert sample(rt, START) == []                  # stamped at, not after, the joint state
    released = sample(rt, START + 10 * PERIOD, twist_first=True)
    assert [a.stamp_ns for a in released] == [START]
    # The pair is ahead of the next joint states: they are answered at once.
    assert [a.stamp_ns for a in js(rt, START + PERIOD)] == [START + PERIOD]
    # A pose alone does not release a joint state at or after the newest pair.
    assert js(rt, START + 10 * PERIOD) == []
    assert rt.on_desired_pose(START + 20 * PERIOD, goal(0.01), 0) == []
    (answer,) = rt.on_desired_twist(START + 20 * PERIOD, np.zeros(6))
    assert answer.stamp_ns == START + 10 * PERIOD
    assert rt.lockstep_releases == 0


def test_lockstep_superseded_joint_state_is_answered_as_it_is() -> None:
    rt, _ = lockstep_runtime()
    assert js(rt, START) == []
    assert [a.stamp_ns for a in js(rt, START + PERIOD)] == [START]  # then START+PERIOD waits
    assert [a.stamp_ns for a in sample(rt, START + 5 * PERIOD)] == [START + PERIOD]


def test_lockstep_release_after_lockstep_wait_is_counted_and_logged() -> None:
    rt, log = lockstep_runtime()
    sample(rt, START + PERIOD)
    assert js(rt, START + PERIOD, mono=10 * NS) == []
    assert rt.release_if_waited(10_400 * MS) == []
    (released,) = rt.release_if_waited(10_500 * MS)
    assert released.stamp_ns == START + PERIOD and rt.lockstep_releases == 1
    assert log.lines[-1][0] == 1 and 'no desired sample within lockstep_wait' in log.lines[-1][1]
    # The planner seems gone: the next joint states no longer wait, until a new sample.
    assert len(js(rt, START + 2 * PERIOD, mono=11 * NS)) == 1
    sample(rt, START + 10 * PERIOD)
    assert len(js(rt, START + 3 * PERIOD)) == 1     # the sample is ahead of it
    assert js(rt, START + 10 * PERIOD) == []        # waits again
    assert rt.status(0).values['lockstep_releases'] == 1


def test_status_reports_the_worst_news_at_once_and_the_counts() -> None:
    rt, _ = runtime()
    rt.on_desired_pose(START, goal(0.01), START)
    rt.on_desired_twist(START, np.zeros(6))
    first = js(rt, START + PERIOD)[0]
    assert not first.report_now
    st = rt.status(0)
    severity, message, values = st.level, st.message, st.values
    assert severity == 0 and values['cycles'] == 1 and values['model'] == 'ur'
    bad = rt.on_joint_state(START + 2 * PERIOD, None, None, START, 0, 0, 'NaN')[0]
    assert bad.report_now
    st = rt.status(0)
    severity, message, values = st.level, st.message, st.values
    assert severity == 2 and message == 'invalid joint_states: NaN'
    assert values['cycles_input_invalid'] == 1 and values['cycles'] == 2
    again = rt.on_joint_state(START + 3 * PERIOD, None, None, START, 0, 0, 'NaN')[0]
    assert not again.report_now  # reported already


@pytest.mark.parametrize('params, message', [
    ({'kp': -1.0}, 'Kp must be positive (semi-)definite'),
    ({'velocity_scale': 2.0}, "'velocity_scale' must be values in [0.001, 1]"),
    ({'kp': [1.0, 2.0]}, "'kp' must be 1 or 3 or 9 values"),
    ({'gain': 1.0}, "unknown parameter(s) 'gain'"),
])
def test_settings_refuse_bad_parameters(params: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError) as err:
        build_controller_settings(params)
    assert message in str(err.value)


def test_desired_fields_with_nan_or_a_bad_quaternion_are_refused_and_the_last_stays() -> None:
    rt, log = runtime()
    position, quaternion = T0[:3, 3], np.array([0.0, 0.0, 0.0, 1.0])
    assert rt.on_desired_pose_fields(START, position, quaternion, START) == []
    assert rt.controller.newest_desired_stamp == 0.0  # s since the epoch: START
    for bad_position, bad_quaternion, needle in [
            (np.array([np.nan, 0.0, 0.0]), quaternion, 'pose position'),
            (position, np.array([0.0, 0.0, 0.5, 0.5]), 'quaternion'),
            (position, np.zeros(4), 'quaternion')]:
        assert rt.on_desired_pose_fields(START + PERIOD, bad_position, bad_quaternion,
                                         START) == []
        severity, text = log.lines[-1]
        assert severity == 2 and text.startswith('refused desired_pose: ') and needle in text
        assert rt.controller.newest_desired_stamp == 0.0  # the refused one was not taken
    twist = np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert rt.on_desired_twist_fields(START, twist) == []
    np.testing.assert_array_equal(rt.controller.twist_des, twist)
    assert rt.on_desired_twist_fields(START, np.array([0.0, np.inf, 0, 0, 0, 0])) == []
    assert log.lines[-1] == (2, 'refused desired_twist: twist is not finite: '
                                '[0.0, inf, 0.0, 0.0, 0.0, 0.0]')
    np.testing.assert_array_equal(rt.controller.twist_des, twist)


def test_desired_samples_in_another_frame_are_refused_naming_both_frames() -> None:
    rt, log = runtime(tf_prefix='arm1_')
    assert rt.settings.frame_id == 'arm1_base'
    assert rt.settings.law.model.joint_names[0] == 'arm1_shoulder_pan_joint'
    position, quaternion = T0[:3, 3], np.array([0.0, 0.0, 0.0, 1.0])
    for frame in ('arm2_base', 'base', 'arm1_base_link'):
        assert rt.on_desired_pose_fields(START, position, quaternion, START, frame) == []
        severity, text = log.lines[-1]
        assert severity == 2 and text.startswith('refused desired_pose: '), text
        assert repr(frame) in text and "'arm1_base'" in text, text
        assert not rt.controller.has_desired, text  # nothing taken from another frame
        assert rt.on_desired_twist_fields(START, np.zeros(6), frame) == []
        assert log.lines[-1][1].startswith('refused desired_twist: ')
    for frame in ('arm1_base', ''):  # its own frame, or none (the controller's)
        n = len(log.lines)
        rt.on_desired_pose_fields(START, position, quaternion, START, frame)
        rt.on_desired_twist_fields(START, np.zeros(6), frame)
        assert not [line for line in log.lines[n:] if line[0] == 2], log.lines[n:]
    assert rt.controller.newest_desired_stamp == 0.0


def test_tf_prefix_is_checked_and_not_doubled() -> None:
    with pytest.raises(ValueError, match="tf_prefix 'arm 1' may hold only"):
        build_controller_settings({'tf_prefix': 'arm 1'})
    with pytest.raises(ValueError, match="frame_id 'arm1_base' already starts with tf_prefix"):
        build_controller_settings({'tf_prefix': 'arm1_', 'frame_id': 'arm1_base'})
    # A prefix that merely starts the frame's name is no double prefix.
    assert build_controller_settings({'tf_prefix': 'base_', 'frame_id': 'base_link'}
                                     ).frame_id == 'base_base_link'


def test_a_prefixed_controller_takes_live_gains() -> None:
    rt, _ = runtime(tf_prefix='arm1_')
    change = rt.set_live_parameters(LIVE, {'kp': 2.0})
    assert change.successful, change
    assert rt.controller.config.model.joint_names[0] == 'arm1_shoulder_pan_joint'


LIVE = {'kp': 0.5, 'ko': 1.0, 'max_joint_acceleration': 40.0, 'sigma_threshold': 0.04,
        'max_damping': 0.04, 'velocity_scale': 1.0}


def test_live_parameters_change_all_or_none_and_a_refusal_names_the_value() -> None:
    rt, _ = runtime()
    unchanged = rt.set_live_parameters(LIVE, {'kp': 0.5, 'model': 'ur'})
    assert unchanged.successful and unchanged.changed == {}
    changed = rt.set_live_parameters(LIVE, {'kp': [1.0, 2.0, 3.0], 'velocity_scale': 0.5})
    assert changed.successful and changed.changed == {'kp': [1.0, 2.0, 3.0],
                                                      'velocity_scale': 0.5}
    assert changed.describe() == 'parameters changed: kp = [1.0, 2.0, 3.0], velocity_scale = 0.5'
    np.testing.assert_array_equal(np.diag(rt.controller.config.Kp), [1.0, 2.0, 3.0])
    assert rt.controller.config.velocity_scale == 0.5
    in_force = {**LIVE, 'kp': [1.0, 2.0, 3.0], 'velocity_scale': 0.5}
    for request, needle in [({'ko': 3.0, 'kp': -1.0}, 'Kp must be positive'),
                            ({'velocity_scale': 2.0}, "'velocity_scale' must be values in"),
                            ({'kp': [1.0, 2.0]}, "'kp' must be 1 or 3 or 9 values")]:
        refused = rt.set_live_parameters(in_force, request)
        assert not refused.successful and needle in refused.reason
        assert refused.describe() == f'parameter change refused: {refused.reason}'
        # Nothing of the request is in force, not even its valid part.
        np.testing.assert_array_equal(np.diag(rt.controller.config.Kp), [1.0, 2.0, 3.0])
        np.testing.assert_array_equal(np.diag(rt.controller.config.Ko), [1.0, 1.0, 1.0])
        assert rt.controller.config.velocity_scale == 0.5


def test_what_goes_out_with_each_answer_real_time_and_lockstep() -> None:
    rt, _ = runtime()
    (no_pose,) = js(rt, START)
    # Every answer carries what its controller_state says of the desired sample used: none
    # before the first one, in a stop or for invalid joint states (stamp 0).
    assert no_pose.measure_latency and no_pose.desired.stamp_ns == 0
    twist = np.array([0.1, 0.0, -0.2, 0.0, 0.3, 0.0])
    rt.on_desired_pose(START, goal(0.01), START)
    rt.on_desired_twist(START, twist)
    (answer,) = js(rt, START + PERIOD)
    assert answer.measure_latency and not answer.publish_lockstep_answer
    assert answer.desired.stamp_ns == START
    assert answer.desired.carry_s == pytest.approx(PERIOD / NS, abs=1e-12)
    np.testing.assert_array_equal(answer.desired.twist, twist)  # the first: no twist rate
    assert (answer.desired.twist_stamp_ns, answer.desired.twist_rate_from_ns) == (START, 0)
    (bad,) = rt.on_joint_state(START + 2 * PERIOD, None, None, START, 0, 0, 'NaN')
    assert not (bad.measure_latency or bad.publish_tcp_pose) and bad.desired.stamp_ns == 0
    stop = rt.on_watchdog(START + NS, 0)
    assert stop is not None and not stop.measure_latency and not stop.answers_joint_state
    assert stop.desired.stamp_ns == 0
    rt_lockstep, _ = lockstep_runtime()
    sample(rt_lockstep, START + 10 * PERIOD)
    (answer,) = js(rt_lockstep, START + PERIOD)
    assert answer.publish_lockstep_answer
    assert not answer.measure_latency  # lockstep: stamps are sim time, no wall latency
    # The only sample is newer than the joint state: it is carried back to it.
    assert answer.desired.stamp_ns == START + 10 * PERIOD
    assert answer.desired.carry_s == pytest.approx(-9 * PERIOD / NS, abs=1e-12)


def test_controller_state_names_the_twist_and_rate_that_carried_the_sample() -> None:
    rt, _ = runtime()
    tw1, tw2 = np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.2]), np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0])
    rt.on_desired_pose(START, goal(0.0), START)
    rt.on_desired_twist(START, tw1)
    # The next pose comes before its twist: the newest twist (sample START's) carries it,
    # and no rate is made up from a twist that is not its own.
    rt.on_desired_pose(START + PERIOD, goal(0.01), START + PERIOD)
    (early,) = js(rt, START + 2 * PERIOD)
    d = early.desired
    assert (d.stamp_ns, d.twist_stamp_ns, d.twist_rate_from_ns) == (START + PERIOD, START, 0)
    np.testing.assert_array_equal(d.twist, tw1)
    np.testing.assert_array_equal(d.twist_rate, np.zeros(6))
    # Its own twist comes: the rate is that of the two samples' own twists.
    rt.on_desired_twist(START + PERIOD, tw2)
    (late,) = js(rt, START + 3 * PERIOD)
    d = late.desired
    assert (d.stamp_ns, d.twist_stamp_ns, d.twist_rate_from_ns) == (
        START + PERIOD, START + PERIOD, START)
    rate = (tw2 - tw1) / (PERIOD / NS)
    np.testing.assert_allclose(d.twist_rate, rate, rtol=1e-9)
    np.testing.assert_allclose(d.twist, tw2 + rate * (2 * PERIOD / NS), rtol=1e-9)
    assert d.carry_s == pytest.approx(2 * PERIOD / NS, abs=1e-12)


def test_status_stamp_and_periods() -> None:
    rt, _ = runtime(joint_state_timeout=0.02)
    rt.on_desired_pose(START, goal(0.0), START)
    js(rt, START + PERIOD)
    assert rt.status_stamp_ns(START + 7) == START + 7  # real time: the node's clock
    assert rt.watchdog_period_s == 0.02 and rt.joint_state_queue_depth == 1
    rt_lockstep, _ = lockstep_runtime(lockstep_wait=0.1)
    assert rt_lockstep.status_stamp_ns(123) == 123  # nothing answered yet
    sample(rt_lockstep, START + 10 * PERIOD)
    js(rt_lockstep, START + PERIOD)
    # Lockstep: the last joint state answered (the node's /clock may lag it).
    assert rt_lockstep.status_stamp_ns(123) == START + PERIOD
    assert rt_lockstep.status(123).stamp_ns == START + PERIOD  # the status carries it
    assert rt_lockstep.release_poll_period_s == 0.025
    assert rt_lockstep.joint_state_queue_depth == 10
    assert runtime()[0].watchdog_period_s == 0.05


def test_lockstep_answers_do_not_depend_on_wall_times() -> None:
    # The ramp counts on the stamps in lockstep: wall times sent with a joint state are
    # ignored, so a run is the same however fast the machine answers.
    runs = []
    for sent_times in ([0.0] * 8, [0.0, 0.5, 0.51, 3.0, 3.0, 7.2, 7.3, 9.9]):
        rt, _ = lockstep_runtime()
        sample(rt, START + 20 * PERIOD)
        runs.append([js(rt, START + k * PERIOD, sent=round(t * NS), mono=round(t * NS))[0]
                     .output.q_dot for k, t in enumerate(sent_times)])
    assert np.abs(runs[0][-1]).max() > 0.0
    np.testing.assert_array_equal(np.array(runs[0]), np.array(runs[1]))


def test_a_warning_after_a_recovery_is_reported_at_once() -> None:
    # no_desired (WARN) is reported; then OK cycles, with no report in between; then a
    # damped cycle (WARN again): reported at once, not hidden by the earlier WARN report.
    rt, _ = runtime()
    (waiting,) = js(rt, START)
    assert waiting.output.status is CycleStatus.NO_DESIRED and waiting.report_now
    assert rt.status(0).level == 1
    rt.on_desired_pose(START, goal(0.0), START)
    rt.on_desired_twist(START, np.zeros(6))
    (ok,) = js(rt, START + PERIOD)
    assert ok.output.status is CycleStatus.OK and not ok.report_now
    q_wrist = Q0.copy()
    q_wrist[4] = 1e-4  # wrist singularity: sigma_min below sigma_threshold
    (damped,) = js(rt, START + 2 * PERIOD, q_wrist)
    assert damped.output.status is CycleStatus.DAMPED and damped.report_now
    (again,) = js(rt, START + 3 * PERIOD, q_wrist)
    assert again.output.status is CycleStatus.DAMPED and not again.report_now


def test_a_writer_conflict_answers_zero_with_an_error_until_it_ends() -> None:
    rt, _ = runtime(kp=2.0, max_joint_acceleration=[1.0] * 6)
    rt.on_desired_pose(START, goal(0.05), START)
    rt.on_desired_twist(START, np.zeros(6))
    moving = [js(rt, START + k * PERIOD)[0].output.q_dot for k in range(1, 4)]
    assert np.any(moving[-1] != 0.0)
    reason = '2 publishers of /forward_velocity_controller/commands (1 allowed): /a, /b'
    rt.set_writer_conflict(reason)
    st = rt.status(0)
    severity, message, values = st.level, st.message, st.values  # at once, before any joint state
    assert severity == 2 and reason in message and values['writer_conflicts'] == 1
    (answer,) = js(rt, START + 4 * PERIOD)
    assert answer.output.status is CycleStatus.WRITER_CONFLICT
    assert np.all(answer.output.q_dot == 0.0) and answer.output.message == reason
    assert answer.report_now and answer.desired.stamp_ns == 0
    rt.set_writer_conflict(reason)  # the same conflict seen again: not a new one
    rt.set_writer_conflict('')
    assert 'writer' not in rt.status(0).message
    # After the conflict the command ramps up again from rest (1 rad/s^2).
    after = [js(rt, START + k * PERIOD)[0].output for k in range(5, 8)]
    assert all(o.status is not CycleStatus.WRITER_CONFLICT for o in after)
    steps = np.abs(np.diff([np.zeros(6)] + [o.q_dot for o in after], axis=0))
    assert np.any(after[-1].q_dot != 0.0) and np.max(steps) <= 1.0 * PERIOD / NS + 1e-12
    assert rt.writer_conflicts == 1 and rt.counts[CycleStatus.WRITER_CONFLICT] == 1
