"""PlannerRuntime without ROS: goals, states, frames, the lockstep grid, gating and exit.

Every decision planner_node takes is checked here with plain stamps (int ns) and arrays; the
DDS tests (test_planner_node.py) only check that the node wires them to its topics.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from ur10_kinematics import forward_kinematics, KinematicsError, quaternion_from_rotation
from ur10_planner.config import build_planner_settings, PlannerSettings
from ur10_planner.errors import InvalidConfigError
from ur10_planner.frames import goal_in_frame, T_BASE_LINK_BASE
from ur10_planner.goal_checks import check_goal
from ur10_planner.outputs import Exit, Outputs
from ur10_planner.runtime import PlannerRuntime, PlannerState
from ur10_ros.status import LogLine, Severity

MS = 1_000_000  # ns
S = 1_000_000_000  # ns
Q0 = np.array([0.3, -0.8, 1.2, -0.5, 1.0, 0.2])
Q1 = Q0 + np.array([0.25, 0.2, -0.3, 0.2, -0.2, 0.3])
Q2 = Q1 + np.array([0.3, 0.1, -0.2, 0.1, 0.2, -0.2])
T0 = forward_kinematics(Q0)
T1 = forward_kinematics(Q1)
T2 = forward_kinematics(Q2)


def config(**params: Any) -> PlannerSettings:
    """A report-model planner at 100 Hz timing each move to 1 s unless overridden."""
    return build_planner_settings({'model': 'report', 'rate_hz': 100.0, 'duration': 1.0, **params})


def goal_params(T: np.ndarray) -> dict[str, Any]:
    return {'goal_position': T[:3, 3].tolist(),
            'goal_orientation_xyzw': quaternion_from_rotation(T[:3, :3]).tolist()}


def started(cfg: PlannerSettings, t_ns: int = 0) -> PlannerRuntime:
    rt = PlannerRuntime(cfg)
    rt.on_joint_state(t_ns, Q0, now_ns=t_ns)
    return rt


def run(rt: PlannerRuntime, start_ns: int, end_ns: int, step_ns: int = 10 * MS,
        subscribers: int = 0) -> list[Outputs]:
    """Tick the runtime at start_ns, start_ns + step_ns, ... <= end_ns."""
    return [rt.on_tick(t, subscribers) for t in range(start_ns, end_ns + 1, step_ns)]


def samples(outs: list[Outputs]) -> list[Any]:
    return [s for out in outs for s in out.samples]


def texts(out: Outputs) -> list[str]:
    return [line.text for line in out.logs]


# --- start pose and holding -------------------------------------------------------------------

def test_first_joint_state_is_the_start_pose_held_with_zero_twist() -> None:
    rt = PlannerRuntime(config())
    before = rt.status(5 * MS)
    assert before.message == 'idle: waiting for joint_states' and before.level is Severity.OK
    assert rt.on_tick(5 * MS).events == []  # nothing to publish before the start pose
    out = rt.on_joint_state(7 * MS, Q0, now_ns=8 * MS)
    assert rt.started and rt.state is PlannerState.IDLE
    assert out.samples == []  # outside lockstep the timer publishes
    assert texts(out) == [f'start pose {np.round(T0[:3, 3], 4).tolist()} m from joint_states']
    assert [s.message for s in out.statuses] == ['idle: holding the start pose']
    assert not rt.wants_joint_states  # outside lockstep only the first one matters
    assert rt.on_joint_state(9 * MS, Q1, now_ns=9 * MS).events == []
    (s,) = rt.on_tick(20 * MS).samples
    assert s.stamp_ns == 20 * MS
    np.testing.assert_allclose(s.T_base_tool, T0, atol=1e-12)
    np.testing.assert_allclose(s.quaternion_xyzw, quaternion_from_rotation(T0[:3, :3]),
                               atol=1e-12)
    assert not np.any(s.twist)
    assert rt.published == 1 and rt.status(30 * MS).values['published'] == 1


def test_bad_first_joint_state_changes_nothing() -> None:
    rt = PlannerRuntime(config())
    with pytest.raises(KinematicsError, match='NaN'):
        rt.on_joint_state(0, [np.nan] * 6, now_ns=0)
    assert not rt.started
    rt.on_joint_state(1, Q0, now_ns=1)
    np.testing.assert_allclose(rt.hold_T, T0, atol=1e-12)


# --- goals: start at once, queue while moving -------------------------------------------------

def test_goal_when_idle_starts_at_once_and_ends_at_rest_on_the_goal() -> None:
    rt = started(config(path_samples=10))
    t0 = 100 * MS
    out = rt.on_goal(T1, 'base', now_ns=t0)
    assert out.rejections == [] and rt.state is PlannerState.MOVING
    assert texts(out)[0].startswith('moving to goal_pose goal ')
    assert texts(out)[0].endswith(' m in 1.000 s')
    (path,) = out.paths
    assert path.stamp_ns == t0 and len(path.stamps_ns) == 10
    assert path.stamps_ns[0] == t0 and path.stamps_ns[-1] == t0 + S
    np.testing.assert_allclose(path.T_base_tool[0], T0, atol=1e-12)
    np.testing.assert_allclose(path.T_base_tool[-1], T1, atol=1e-12)
    status = out.statuses[-1]
    assert status.values['state'] == 'moving' and status.values['queued_waypoints'] == 1
    assert status.values['progress'] == 0.0 and status.values['duration'] == 1.0
    outs = run(rt, t0, t0 + S)
    got = samples(outs)
    np.testing.assert_allclose(got[0].T_base_tool, T0, atol=1e-12)  # no jump at the start
    np.testing.assert_allclose(got[-1].T_base_tool, T1, atol=1e-12)
    assert max(np.linalg.norm(s.twist[:3]) for s in got) > 0.0
    assert not np.any(np.abs(got[-1].twist) > 1e-12)
    assert rt.state is PlannerState.DONE
    assert texts(outs[-1]) == [f'motion done: reached {np.round(T1[:3, 3], 4).tolist()} m']
    assert outs[-1].statuses[-1].message.startswith('done: reached ')
    (hold,) = rt.on_tick(t0 + 2 * S).samples
    np.testing.assert_allclose(hold.T_base_tool, T1, atol=1e-12)
    assert not np.any(hold.twist)


def test_goal_pose_while_moving_replaces_it_without_a_stop() -> None:
    rt = started(config(path_samples=10, duration=4.0))
    rt.on_goal(T1, 'base', now_ns=0)
    before = samples(run(rt, 0, 1500 * MS, step_ns=MS))
    out = rt.on_goal(T2, 'base', now_ns=1500 * MS)
    assert texts(out)[0] == 'goal_pose goal goal_pose#1: PREEMPTED: replaced by goal goal_pose#2'
    assert texts(out)[1].startswith('goal_pose goal goal_pose#2 replaces the running motion '
                                    'without a stop')
    got = before + samples(run(rt, 1501 * MS, 12 * S, step_ns=MS))
    twists = np.array([s.twist for s in got])
    # No rest between the two motions: the tool moves at every sample up to the new goal's
    # approach, and twist and its rate of change have no step between 1 ms samples.
    speed = np.linalg.norm(twists[:, :3], axis=1)
    arrive = next(k for k in range(1501, len(got)) if speed[k] < 1e-12)
    assert np.all(speed[1:arrive] > 0.0)
    assert np.abs(np.diff(twists, axis=0)).max() < 0.01
    accel = np.diff(twists, axis=0) / 1e-3
    assert np.abs(np.diff(accel[1400:1700], axis=0)).max() < 0.01
    # Then the replacement ends exactly at T2, at rest.
    np.testing.assert_allclose(got[-1].T_base_tool, T2, atol=1e-12)
    assert not np.any(np.abs(got[-1].twist) > 1e-12)
    assert rt.state is PlannerState.DONE
    assert rt.plan is None and rt.goals == []


def test_goal_when_done_starts_at_once_from_the_last_pose() -> None:
    rt = started(config(path_samples=10))
    rt.on_goal(T1, 'base', now_ns=0)
    run(rt, 0, S + 10 * MS)
    assert rt.state is PlannerState.DONE
    out = rt.on_goal(T2, 'base', now_ns=3 * S)
    assert texts(out)[0].startswith('moving to goal_pose goal ')
    (path,) = out.paths
    assert path.stamps_ns[0] == 3 * S and len(path.stamps_ns) == 10
    np.testing.assert_allclose(path.T_base_tool[0], T1, atol=1e-12)
    (s,) = rt.on_tick(3 * S).samples
    np.testing.assert_allclose(s.T_base_tool, T1, atol=1e-12)


def test_goal_pose_before_the_first_joint_state_waits_for_it() -> None:
    rt = PlannerRuntime(config())
    out = rt.on_goal(T1, 'base', now_ns=0)
    assert texts(out) == ['goal_pose goal goal_pose#1: waits for the first joint_states']
    assert not out.paths
    out = rt.on_joint_state(5 * MS, Q0, now_ns=5 * MS)
    assert len(out.paths) == 1 and rt.state is PlannerState.MOVING
    assert out.paths[0].stamps_ns[0] == 5 * MS


# --- frames ----------------------------------------------------------------------------------

@pytest.mark.parametrize('own, given, T_given', [
    ('base', 'base_link', T_BASE_LINK_BASE @ T1),
    ('base_link', 'base', T_BASE_LINK_BASE @ T1),
    ('base', 'base', T1), ('base', '', T1),
])
def test_base_link_goals_are_turned_half_about_z(own: str, given: str,
                                                 T_given: np.ndarray) -> None:
    expected = T1 if own == 'base' else T_BASE_LINK_BASE @ T_BASE_LINK_BASE @ T1
    np.testing.assert_allclose(goal_in_frame(T_given, given, own), expected, atol=1e-15)
    if own == 'base':
        rt = started(config())
        out = rt.on_goal(T_given, given, now_ns=0)
        assert out.rejections == []
        np.testing.assert_allclose(out.paths[0].T_base_tool[-1], T1, atol=1e-12)


def test_goal_pose_fields_in_base_link_are_converted() -> None:
    rt = started(config())
    T = T_BASE_LINK_BASE @ T1
    out = rt.on_goal_pose(T[:3, 3], quaternion_from_rotation(T[:3, :3]), 'base_link', 0)
    assert out.rejections == []
    assert rt.plan is not None
    np.testing.assert_allclose(rt.plan.T_goal, T1, atol=1e-12)


def test_a_prefixed_planner_takes_its_own_arms_frames_and_names_another_arms() -> None:
    cfg = config(tf_prefix='arm1_')
    assert cfg.frame_id == 'arm1_base'
    q = quaternion_from_rotation(T1[:3, :3])
    for frame, T in (('arm1_base', T1), ('', T1), ('arm1_base_link', T_BASE_LINK_BASE @ T1)):
        rt = started(cfg)
        out = rt.on_goal_pose(T[:3, 3], quaternion_from_rotation(T[:3, :3]), frame, 0)
        assert out.rejections == [], (frame, out.rejections)
        np.testing.assert_allclose(rt.plan.T_goal, T1, atol=1e-12)
    for frame, needle in (
            ('arm2_base', "a frame of the arm with tf_prefix 'arm2_', this planner's "
                          "tf_prefix is 'arm1_'"),
            ('base', "a frame of the arm with tf_prefix '', this planner's tf_prefix is "
                     "'arm1_'"),
            ('world', "expected 'arm1_base' (or 'arm1_base' / 'arm1_base_link'")):
        rt = started(cfg)
        out = rt.on_goal_pose(T1[:3, 3], q, frame, 0)
        (message,) = out.rejections
        assert f'is in frame {frame!r}' in message and needle in message, message
        assert rt.plan is None  # nothing moves
        assert out.paths == []


def test_a_prefixed_planners_frame_id_is_given_without_the_prefix() -> None:
    with pytest.raises(InvalidConfigError, match='already starts with tf_prefix'):
        config(tf_prefix='arm1_', frame_id='arm1_base')
    assert config(tf_prefix='arm1_', frame_id='base_link').frame_id == 'arm1_base_link'


# --- rejections --------------------------------------------------------------------------------

Q_T0 = tuple(quaternion_from_rotation(T0[:3, :3]).tolist())
BAD_GOALS = {
    'nan_position': ((np.nan, 0.2, 0.6), Q_T0, 'base', 'invalid goal_pose: pose position is '
                     'not finite'),
    'zero_quaternion': ((0.5, 0.2, 0.6), (0.0, 0.0, 0.0, 0.0), 'base', 'zero'),
    'non_unit_quaternion': ((0.5, 0.2, 0.6), (0.0, 0.0, 0.0, 2.0), 'base', 'invalid goal_pose'),
    'nan_quaternion': ((0.5, 0.2, 0.6), (np.nan, 0.0, 0.0, 1.0), 'base', 'invalid goal_pose'),
    'wrong_frame': (tuple(T0[:3, 3]), Q_T0, 'tool0', "goal_pose is in frame 'tool0', expected "
                    "'base'"),
    'unreachable': ((5.0, 0.0, 0.5), Q_T0, 'base', 'goal_pose goal [5.0, 0.0, 0.5] m '
                    'rejected: the path is unreachable'),
}


@pytest.mark.parametrize('case', list(BAD_GOALS))
def test_bad_goals_are_rejected_with_a_message_and_no_motion(case: str) -> None:
    position, quat, frame, words = BAD_GOALS[case]
    rt = started(config())
    out = rt.on_goal_pose(position, quat, frame, now_ns=50 * MS)
    (message,) = out.rejections
    assert words in message, message
    assert out.paths == [] and rt.plan is None
    assert rt.state is PlannerState.REJECTED and rt.last_rejection == message
    assert [(line.level, line.text) for line in out.logs] == [(Severity.ERROR, message)]
    (status,) = out.statuses
    assert status.level is Severity.ERROR and status.message == message
    assert status.values['state'] == 'rejected' and status.values['last_rejection'] == message
    # The 1 Hz status stays an ERROR while rejected; the pose held does not move.
    later = rt.status(2 * S)
    assert later.level is Severity.ERROR and later.message == f'rejected: {message}'
    for s in samples(run(rt, 60 * MS, 200 * MS)):
        np.testing.assert_allclose(s.T_base_tool, T0, atol=1e-12)
        assert not np.any(s.twist)
    assert rt.exit is None  # a goal_pose rejection never ends the node
    # The next valid goal is taken and clears the rejection.
    assert rt.on_goal(T1, 'base', now_ns=S).rejections == []
    assert rt.state is PlannerState.MOVING and 'last_rejection' not in rt.status(S).values


def test_a_path_through_the_base_axis_is_rejected_though_its_goal_is_reachable() -> None:
    T_mirror = T0.copy()
    T_mirror[:2, 3] *= -1.0  # the straight line passes the base axis (inside d4)
    with pytest.raises(ValueError, match=r'^parameter goal .* rejected: the path is '
                                         r'unreachable at t = 0\.300 s'):
        check_goal(T0, T_mirror, Q0, config())
    rt = started(config())
    (message,) = rt.on_goal(T_mirror, 'base', now_ns=0).rejections
    assert message.startswith('goal_pose goal ') and 'shoulder offset' in message


def test_a_rejected_goal_while_moving_keeps_the_motion() -> None:
    rt = started(config())
    rt.on_goal(T1, 'base', now_ns=0)
    out = rt.on_goal(np.full((4, 4), np.nan), 'base', now_ns=200 * MS)
    (message,) = out.rejections
    assert message.startswith('invalid goal_pose: goal_pose contains NaN')
    assert rt.state is PlannerState.MOVING and out.statuses[0].level is Severity.ERROR
    assert rt.status(300 * MS).level is Severity.OK  # still moving, with the last rejection
    assert rt.status(300 * MS).values['last_rejection'] == message
    got = samples(run(rt, 0, S))
    np.testing.assert_allclose(got[-1].T_base_tool, T1, atol=1e-12)


# --- the parameter goal: start_delay, wait_for_subscribers ------------------------------------

def test_parameter_goal_starts_start_delay_after_the_first_joint_state() -> None:
    rt = started(config(start_delay=0.3, **goal_params(T1)), t_ns=2 * S)
    for out in run(rt, 2 * S, 2 * S + 290 * MS):
        assert out.paths == []
    assert rt.state is PlannerState.IDLE
    out = rt.on_tick(2 * S + 300 * MS)
    assert texts(out)[0].startswith('moving to parameter goal ')
    assert out.paths[0].stamps_ns[0] == 2 * S + 300 * MS
    np.testing.assert_allclose(out.samples[0].T_base_tool, T0, atol=1e-12)


def test_parameter_goal_waits_for_its_subscribers() -> None:
    rt = started(config(wait_for_subscribers=2, **goal_params(T1)))
    calls = []

    def count() -> int:
        calls.append(1)
        return len(calls) // 3  # 0, 0, 1, 1, 1, 2

    outs = [rt.on_tick(t, count) for t in range(0, 60 * MS, 10 * MS)]
    assert len(calls) == 6 and rt.state is PlannerState.MOVING
    assert outs[-1].paths and all(not o.paths for o in outs[:-1])
    waiting = [line for o in outs[:-1] for line in o.logs]
    assert [w.text for w in waiting] == (
        ['waiting for 2 subscribers of desired_pose / desired_twist (have 0)'] * 2
        + ['waiting for 2 subscribers of desired_pose / desired_twist (have 1)'] * 3)
    assert all(w.throttle_s == 1.0 for w in waiting)
    rt.on_tick(70 * MS, count)
    assert len(calls) == 6  # asked only while the goal waits


def test_without_a_wait_the_subscriber_count_is_never_asked() -> None:
    rt = started(config(**goal_params(T1)))

    def count() -> int:
        raise AssertionError('asked')

    assert rt.on_tick(0, count).paths


# --- exit_when_done ----------------------------------------------------------------------------

def test_exit_when_done_after_hold_time() -> None:
    rt = started(config(exit_when_done=True, hold_time=0.5, **goal_params(T1)))
    run(rt, 0, S)
    assert rt.state is PlannerState.DONE and rt.exit is None
    run(rt, S + 10 * MS, S + 490 * MS)
    assert rt.exit is None
    out = rt.on_tick(S + 500 * MS)
    np.testing.assert_allclose(out.samples[0].T_base_tool, T1, atol=1e-12)
    assert rt.exit == Exit(code=0, deliver=True, message='exit_when_done: exiting')
    # Exiting: nothing more is taken or published.
    assert rt.on_tick(S + 510 * MS).events == []
    assert rt.on_goal(T2, 'base', now_ns=S + 520 * MS).events == []
    assert not rt.wants_joint_states


def test_without_exit_when_done_the_goal_is_held_for_ever() -> None:
    rt = started(config(hold_time=0.0, **goal_params(T1)))
    run(rt, 0, 3 * S, step_ns=100 * MS)
    assert rt.state is PlannerState.DONE and rt.exit is None


def test_a_goal_pose_after_done_delays_the_exit_until_it_is_done() -> None:
    rt = started(config(exit_when_done=True, hold_time=0.5, **goal_params(T1)))
    run(rt, 0, S + 200 * MS)
    rt.on_goal(T2, 'base', now_ns=S + 300 * MS)
    run(rt, S + 300 * MS, 2 * S + 700 * MS)
    assert rt.exit is None and rt.state is PlannerState.DONE
    run(rt, 2 * S + 710 * MS, 2 * S + 800 * MS)
    assert rt.exit is not None and rt.exit.code == 0


def test_a_rejected_parameter_goal_exits_1_with_exit_when_done() -> None:
    T_mirror = T0.copy()
    T_mirror[:2, 3] *= -1.0
    rt = started(config(exit_when_done=True, **goal_params(T_mirror)))
    out = rt.on_tick(0)
    (message,) = out.rejections
    assert message.startswith('parameter goal ') and 'unreachable' in message
    assert rt.exit == Exit(code=1, deliver=False, message='')
    assert not any(np.any(s.twist) for s in out.samples)
    # Without exit_when_done the node stays up, rejected.
    rt = started(config(**goal_params(T_mirror)))
    rt.on_tick(0)
    assert rt.exit is None and rt.state is PlannerState.REJECTED


# --- lockstep ----------------------------------------------------------------------------------

def test_lockstep_samples_lie_on_the_grid_two_periods_ahead() -> None:
    rt = PlannerRuntime(config(lockstep=True))
    start = 1_234_567_891
    stamps: list[int] = []
    for k in range(0, 26):  # joint states at 500 Hz (2 ms); the grid is 100 Hz (10 ms)
        stamp = start + 2 * MS * k
        out = rt.on_joint_state(stamp, Q0 if k == 0 else None, now_ns=7)
        got = [s.stamp_ns for s in out.samples]
        if got:
            assert got[-1] <= stamp + 20 * MS < got[-1] + 10 * MS  # up to two periods ahead
        stamps += got
    assert stamps == [start + 10 * MS * i for i in range(len(stamps))]
    assert len(stamps) == 8  # the last joint state at +50 ms has the sample of +70 ms
    assert rt.wants_joint_states  # in lockstep every joint state is the clock


def test_lockstep_look_ahead_follows_slower_joint_states() -> None:
    rt = PlannerRuntime(config(lockstep=True))
    out = rt.on_joint_state(0, Q0, now_ns=0)
    assert [s.stamp_ns for s in out.samples] == [0, 10 * MS, 20 * MS]
    out = rt.on_joint_state(50 * MS, None, now_ns=0)  # joint states every 50 ms
    assert [s.stamp_ns for s in out.samples] == [10 * MS * i for i in range(3, 16)]
    assert out.samples[-1].stamp_ns == 50 * MS + 2 * 50 * MS


def test_lockstep_goals_and_delays_run_on_the_grid_clock() -> None:
    cfg = config(lockstep=True, start_delay=0.05, **goal_params(T1))
    rt = PlannerRuntime(cfg)
    start = 10 * S
    # now_ns (the node clock) is ignored in lockstep: the joint states' stamps are the clock.
    for k in range(3):  # ticks up to +40 ms
        out = rt.on_joint_state(start + 10 * MS * k, Q0, now_ns=123)
        assert not out.paths and rt.state is PlannerState.IDLE
    out = rt.on_joint_state(start + 30 * MS, None, now_ns=123)  # ticks +50 ms
    (path,) = out.paths
    assert path.stamps_ns[0] == start + 50 * MS == path.stamp_ns
    out = rt.on_goal(T2, 'base', now_ns=123)  # a replace: it takes over at the last tick
    assert texts(out)[0].startswith('goal_pose goal goal_pose#1 replaces the running motion')
    assert [s.stamp_ns for s in out.statuses] == [start + 50 * MS] * len(out.statuses)
    assert rt.status(123).stamp_ns == start + 50 * MS


def test_lockstep_exit_stops_the_grid() -> None:
    rt = PlannerRuntime(config(lockstep=True, exit_when_done=True, hold_time=0.0,
                               duration=0.0, max_linear_speed=1.0, max_angular_speed=1.0,
                               min_duration=0.05, **goal_params(T0)))
    out = rt.on_joint_state(0, Q0, now_ns=0)
    # Already at the goal: a 0.05 s move; the hold of 0 s ends at its last sample.
    assert rt.exit is None
    out = rt.on_joint_state(60 * MS, None, now_ns=0)
    assert rt.exit is not None and rt.exit.code == 0
    assert out.samples[-1].stamp_ns == 50 * MS  # none after the exit
    assert rt.on_joint_state(70 * MS, None, now_ns=0).events == []


def test_a_real_time_plan_starts_when_its_check_is_done() -> None:
    # The goal's check (IK along the path) takes time: the clock reads 150 ms later after it.
    clock = [150 * MS]
    rt = PlannerRuntime(config(**goal_params(T1)), lambda: clock[0])
    rt.on_joint_state(0, Q0, now_ns=0)
    (first,) = rt.on_tick(0).samples
    assert rt.plan_start_ns == 150 * MS
    # The sample of the tick that started the plan is its start, at rest: no step of the
    # plan is skipped while it was being checked.
    np.testing.assert_allclose(first.T_base_tool, T0, atol=1e-12)
    assert not np.any(first.twist)
    (next_sample,) = rt.on_tick(160 * MS).samples
    expected = rt.plan.sample(0.01)
    np.testing.assert_allclose(next_sample.T_base_tool, expected.T_base_tool, atol=1e-12)


def test_lockstep_on_the_sim_clock_skips_a_backlog_and_starts_in_the_present() -> None:
    # A planner that joins while the loop runs on without it gets joint states seconds older
    # than the sim's clock: it starts from the present, not with a plan stamped in the past.
    rt = PlannerRuntime(config(lockstep=True, **goal_params(T1)), sim_clock=True)
    now = 24 * S
    out = rt.on_joint_state(15 * S, Q0, now_ns=now)
    assert not rt.started and out.samples == [] and rt.skipped_joint_states == 1
    (line,) = [e for e in out.events if isinstance(e, LogLine)]
    assert line.level is Severity.WARN and line.throttle_s == 1.0
    assert line.text == 'lockstep: skipping joint_states 9.000 s behind the sim clock (a backlog)'
    fresh = now - 4 * MS  # within LOCKSTEP_BACKLOG_NS of the clock
    out = rt.on_joint_state(fresh, Q0, now_ns=now)
    (path,) = out.paths
    assert path.stamps_ns[0] == fresh and out.samples[0].stamp_ns == fresh
    # A later stall of the planner: the grid goes on from the joint state after the gap.
    rt.on_joint_state(fresh + 2 * MS, None, now_ns=now)
    later = fresh + 3 * S
    out = rt.on_joint_state(later, None, now_ns=later)
    stamps = [s.stamp_ns for s in out.samples]
    assert stamps[0] == later - (later - fresh) % (10 * MS) and stamps[-1] <= later + 20 * MS
    assert len(stamps) == 3
    # Without the sim's clock (or outside lockstep) nothing is skipped.
    plain = PlannerRuntime(config(lockstep=True))
    plain.on_joint_state(15 * S, Q0, now_ns=now)
    assert plain.started and plain.skipped_joint_states == 0


def test_an_unreadable_joint_state_is_ignored_with_a_throttled_warning() -> None:
    rt = PlannerRuntime(config())
    out = rt.on_invalid_joint_state('joint elbow_joint missing', now_ns=0)
    assert out.events == [LogLine(Severity.WARN, 'ignoring joint_states: joint elbow_joint '
                                              'missing', 2.0)]
    assert not rt.started
