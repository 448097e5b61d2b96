"""execute_motion goals in PlannerRuntime without ROS: accept, refuse, feedback, cancel, modes.

The node (test_execute_motion.py in ur10_bringup) only maps these outcomes onto the action.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from ur10_kinematics import forward_kinematics, get_model, quaternion_from_rotation
from ur10_planner import replace_job as replace_job_module
from ur10_planner.config import build_planner_settings, PlannerSettings
from ur10_planner.goals import motion_document, program_document, RESULT_CODES
from ur10_planner.program import program_from_mapping
from ur10_planner.replace_job import REPLACE_LEAD_S, ReplaceJob
from ur10_planner.runtime import PlannerRuntime, PlannerState
from ur10_planner.stopping import RateRamp, stop_duration

MS = 1_000_000  # ns
Q0 = np.array([0.3, -0.8, 1.2, -0.5, 1.0, 0.2])
T0 = forward_kinematics(Q0)
RATE_HZ = 100.0


def config(**params: Any) -> PlannerSettings:
    return build_planner_settings({'model': 'report', 'rate_hz': RATE_HZ, 'duration': 0.0,
                         'max_linear_speed': 0.2, 'max_linear_acceleration': 0.5, **params})


def lin(dx: float, dy: float = 0.0, dz: float = 0.0, **extra: Any) -> dict[str, Any]:
    p = T0[:3, 3] + np.array([dx, dy, dz])
    return {'type': 'lin', 'position': p.tolist(),
            'orientation_xyzw': quaternion_from_rotation(T0[:3, :3]).tolist(), **extra}


def program(*motions: dict[str, Any], source: str = 'goal') -> Any:
    return program_from_mapping(program_document('', [motion_document(m) for m in motions]),
                                source)


def started() -> PlannerRuntime:
    rt = PlannerRuntime(config())
    rt.on_joint_state(0, Q0, now_ns=0)
    return rt


def idle() -> tuple[PlannerRuntime, Run]:
    """A started runtime, ticked 0.1 s at its start pose, and its Run."""
    rt = started()
    run = Run(rt)
    run.ticks(0.1)
    return rt, run


class Run:
    """Ticks a runtime at RATE_HZ and keeps every sample and outcome."""

    def __init__(self, rt: PlannerRuntime) -> None:
        self.rt, self.t_ns = rt, 10 * MS
        self.stamps: list[int] = []
        self.T: list[np.ndarray] = []
        self.twist: list[np.ndarray] = []
        self.outcomes: list[Any] = []

    def take(self, out: Any) -> Any:
        self.outcomes += out.outcomes
        for s in out.samples:
            self.stamps.append(s.stamp_ns)
            self.T.append(s.T_base_tool)
            self.twist.append(s.twist)
        return out

    def ticks(self, seconds: float) -> None:
        for _ in range(int(round(seconds * RATE_HZ))):
            self.take(self.rt.on_tick(self.t_ns))
            self.t_ns += int(1e9 / RATE_HZ)

    def send(self, key: str, goal: Any, mode: str) -> Any:
        """Send an action goal (``key``, its program, its mode) now, keeping what it gives."""
        return self.take(self.rt.on_action_goal(key, goal, mode, self.t_ns))

    def outcome(self, key: str) -> Any:
        found = [o for o in self.outcomes if o.key == key]
        assert len(found) == 1, (key, self.outcomes)
        return found[0]


def test_motion_document_leaves_out_what_is_not_given() -> None:
    doc = motion_document({'type': 'lin', 'position': [1.0, 2.0, 3.0], 'orientation_xyzw': [],
                           'blend_radius': 0.0, 'max_linear_speed': 0.1,
                           'max_joint_speed': [0.5], 'duration': float('nan')})
    assert doc['type'] == 'lin' and doc['position'] == [1.0, 2.0, 3.0]
    assert 'orientation_xyzw' not in doc and 'blend_radius' not in doc
    assert doc['max_linear_speed'] == 0.1 and doc['max_joint_speed'] == 0.5
    assert np.isnan(doc['duration'])  # passed on: the program checks refuse it


def test_accepted_goal_succeeds_with_feedback() -> None:
    rt, run = idle()
    run.take(rt.on_action_goal('g1', program(lin(0.05, name='first'), lin(0.05, 0.05)),
                               'replace', run.t_ns))
    assert not run.outcomes
    run.ticks(0.3)
    fb = rt.goal_feedback('g1')
    assert fb is not None and fb.primitive_index == 0 and fb.primitive_name == 'first'
    assert 0.0 < fb.progress < 0.5 and fb.time_left > 0.0 and fb.speed_scaling == 1.0
    run.ticks(3.0)
    o = run.outcome('g1')
    assert o.code == 'SUCCEEDED'
    assert np.allclose(o.T_final[:3, 3], T0[:3, 3] + [0.05, 0.05, 0.0], atol=1e-9)
    assert rt.goal_feedback('g1') is None and rt.state is PlannerState.DONE


@pytest.mark.parametrize('motion, code', [
    ({'type': 'lin', 'position': [5.0, 0.0, 0.5]}, 'UNREACHABLE'),
    ({'type': 'ptp', 'joints': [0.3, -0.8, 1.2, -0.5, 1.0, 9.0]}, 'JOINT_LIMIT'),
    ({'type': 'lin', 'position': [0.1, 0.2, 0.3], 'max_linear_speed': -1.0}, 'INVALID_GOAL'),
])
def test_refused_goals_name_their_code_and_nothing_moves(motion: dict[str, Any],
                                                         code: str) -> None:
    rt, run = idle()
    try:
        prog = program(motion)
    except ValueError as err:  # refused by the program checks: the node's INVALID_GOAL
        assert code == 'INVALID_GOAL', err
        return
    run.send('bad', prog, 'replace')
    assert run.outcome('bad').code == code, run.outcome('bad')
    run.ticks(0.5)
    assert all(np.array_equal(T, T0) for T in run.T)
    assert code in RESULT_CODES


def test_cancel_stops_on_the_path_without_a_twist_step() -> None:
    rt, run = idle()
    run.send('g', program(lin(0.3)), 'replace')
    run.ticks(1.0)  # cruising at 0.2 m/s
    n_before = len(run.twist)
    ok, out = rt.on_action_cancel('g', run.t_ns)
    run.take(out)
    assert ok
    run.ticks(1.5)
    o = run.outcome('g')
    assert o.code == 'CANCELED'
    p = np.array([T[:3, 3] for T in run.T])
    v = np.array([tw[:3] for tw in run.twist])
    # On the straight line from the start, short of the goal, and at rest at the end.
    offset = p - T0[:3, 3]
    assert np.max(np.abs(offset[:, 1:])) < 1e-9 and 0.05 < offset[-1, 0] < 0.3
    assert np.array_equal(v[-1], np.zeros(3))
    # The deceleration stays within max_linear_acceleration (0.5 m/s^2), sampled at 100 Hz.
    dv = np.linalg.norm(np.diff(v[n_before - 2:], axis=0), axis=1) * RATE_HZ
    assert np.max(dv) <= 0.5 * 1.05, np.max(dv)
    assert np.allclose(o.T_final, run.T[-1])
    assert rt.state is PlannerState.DONE


def test_cancel_of_a_queued_goal_keeps_the_running_one() -> None:
    rt, run = idle()
    run.send('a', program(lin(0.05)), 'queue')
    run.send('b', program(lin(0.05, 0.05)), 'queue')
    run.send('c', program(lin(0.05, 0.1)), 'queue')
    run.ticks(0.2)
    ok, out = rt.on_action_cancel('b', run.t_ns)
    run.take(out)
    assert ok
    assert run.outcome('b').code == 'CANCELED' and run.outcome('c').code == 'CANCELED'
    run.ticks(3.0)
    assert run.outcome('a').code == 'SUCCEEDED'
    assert np.allclose(run.T[-1][:3, 3], T0[:3, 3] + [0.05, 0.0, 0.0], atol=1e-9)


def test_reject_mode_refuses_while_moving_and_queue_appends() -> None:
    rt, run = idle()
    run.send('a', program(lin(0.05)), 'replace')
    run.ticks(0.1)
    run.send('r', program(lin(0.0, 0.05)), 'reject')
    assert run.outcome('r').code == 'INVALID_GOAL'
    run.send('q', program(lin(0.05, 0.05)), 'queue')
    run.ticks(4.0)
    assert run.outcome('a').code == 'SUCCEEDED' and run.outcome('q').code == 'SUCCEEDED'
    assert run.outcome('a').stamp_ns < run.outcome('q').stamp_ns
    assert np.allclose(run.T[-1][:3, 3], T0[:3, 3] + [0.05, 0.05, 0.0], atol=1e-9)


def test_replace_stops_the_running_goal_and_runs_the_new_one() -> None:
    rt, run = idle()
    run.send('old', program(lin(0.3)), 'replace')
    run.ticks(1.0)
    run.send('new', program(lin(0.0, 0.1)), 'replace')
    run.ticks(4.0)
    old, new = run.outcome('old'), run.outcome('new')
    assert old.code == 'PREEMPTED' and new.code == 'SUCCEEDED'
    # The new goal's target is relative to T0 in this test: it is reached exactly.
    assert np.allclose(new.T_final[:3, 3], T0[:3, 3] + [0.0, 0.1, 0.0], atol=1e-9)
    v = np.array([tw[:3] for tw in run.twist])
    assert np.max(np.linalg.norm(np.diff(v, axis=0), axis=1)) * RATE_HZ <= 0.5 * 1.05


def test_controller_fault_stops_and_ends_the_goal() -> None:
    rt, run = idle()
    run.send('g', program(lin(0.3)), 'replace')
    run.ticks(0.5)
    run.take(rt.on_abort('CONTROLLER_FAULT', 'no controller_state for 1.0 s', run.t_ns))
    run.ticks(1.5)
    o = run.outcome('g')
    assert o.code == 'CONTROLLER_FAULT' and 'controller_state' in o.message
    assert np.array_equal(run.twist[-1], np.zeros(6))


def test_rate_ramp_time_and_rate() -> None:
    stop = RateRamp(t_begin=2.0, tau_begin=1.5, rate_from=1.0, rate_to=0.0, duration=0.8)
    assert stop.warp(1.0) == (0.5, 1.0)
    tau, r = stop.warp(2.8)
    assert tau == pytest.approx(1.9) and r == 0.0 and stop.tau_end == pytest.approx(1.9)
    assert stop.warp(5.0) == (stop.tau_end, 0.0)
    # tau's derivative is the rate (finite differences), decreasing from 1 to 0.
    ts = np.linspace(2.0, 2.8, 801)
    taus, rates = np.array([stop.warp(t) for t in ts]).T
    assert np.allclose(np.gradient(taus, ts)[1:-1], rates[1:-1], atol=1e-5)
    assert np.all(np.diff(rates) <= 1e-15)
    up = RateRamp(t_begin=0.0, tau_begin=0.0, rate_from=0.5, rate_to=1.0, duration=1.0)
    assert up.tau_end == pytest.approx(0.75) and up.warp(2.0) == (pytest.approx(1.75), 1.0)
    steady = RateRamp(0.0, 0.0, 0.5, 0.5, 0.0)
    assert steady.warp(3.0) == (1.5, 0.5)
    assert stop_duration(0.2, 0.0, 0.5, 1.0, 0.02) == pytest.approx(15 / 8 * 0.2 / 0.5)


def speeds(run: Run) -> np.ndarray:
    return np.array([np.linalg.norm(tw[:3]) for tw in run.twist])


def test_speed_scaling_half_halves_the_speed_along_the_same_path() -> None:
    full, half = started(), started()
    runs = []
    for rt, factor in ((full, 1.0), (half, 0.5)):
        run = Run(rt)
        run.take(rt.on_speed_scaling(factor, run.t_ns))
        run.send('g', program(lin(0.1), lin(0.1, 0.05)), 'replace')
        run.ticks(8.0)
        assert run.outcome('g').code == 'SUCCEEDED'
        runs.append(run)
    a, b = runs
    assert np.max(speeds(b)) == pytest.approx(0.5 * np.max(speeds(a)), rel=1e-6)
    # The same path: every pose of the scaled run lies on the full run's path.
    pa = np.array([T[:3, 3] for T in a.T])
    pb = np.array([T[:3, 3] for T in b.T])
    gaps = [np.min(np.linalg.norm(pa - p, axis=1)) for p in pb]
    assert max(gaps) < 0.2 * 0.01 + 1e-9  # within one 10 ms step of the full run at 0.2 m/s
    ta = a.outcome('g').stamp_ns - a.stamps[0]
    tb = b.outcome('g').stamp_ns - b.stamps[0]
    assert tb == pytest.approx(2 * ta, abs=2e7)


def test_speed_scaling_zero_pauses_and_resumes_without_a_twist_step() -> None:
    rt = started()
    run = Run(rt)
    run.send('g', program(lin(0.3)), 'replace')
    run.ticks(1.0)
    run.take(rt.on_speed_scaling(0.0, run.t_ns))
    run.ticks(1.0)
    paused = run.T[-1][:3, 3].copy()
    fb = rt.goal_feedback('g')
    assert fb is not None and fb.speed_scaling == 0.0 and fb.time_left == float('inf')
    run.ticks(1.0)
    assert np.array_equal(run.T[-1][:3, 3], paused) and np.all(run.twist[-1] == 0.0)
    assert not run.outcomes  # the goal is still running
    status = rt.status(run.t_ns)
    assert status.values['speed_scaling'] == 0.0
    run.take(rt.on_speed_scaling(1.0, run.t_ns))
    run.ticks(3.0)
    assert run.outcome('g').code == 'SUCCEEDED'
    v = np.array([tw[:3] for tw in run.twist])
    assert np.max(np.linalg.norm(np.diff(v, axis=0), axis=1)) * RATE_HZ <= 0.5 * 1.05
    with pytest.raises(ValueError, match='speed scaling'):
        rt.on_speed_scaling(1.5, run.t_ns)


def test_a_goal_before_the_first_joint_state_waits_for_it() -> None:
    rt = PlannerRuntime(config())
    out = rt.on_action_goal('early', program(lin(0.05)), 'replace', 0)
    assert not out.outcomes
    run = Run(rt)
    run.take(rt.on_joint_state(5 * MS, Q0, now_ns=5 * MS))
    run.ticks(2.0)
    assert run.outcome('early').code == 'SUCCEEDED'


def test_a_goal_waiting_for_the_first_joint_state_can_be_canceled_or_aborted() -> None:
    rt = PlannerRuntime(config())
    rt.on_action_goal('early', program(lin(0.05)), 'queue', 0)
    rt.on_action_goal('second', program(lin(0.02)), 'queue', 0)
    found, out = rt.on_action_cancel('early', 1 * MS)
    assert found
    (outcome,) = out.outcomes
    assert (outcome.key, outcome.code) == ('early', 'CANCELED')
    assert 'waiting for the first joint_states' in outcome.message
    out = rt.on_abort('CONTROLLER_FAULT', 'controller_node stopped answering', 2 * MS)
    assert [(o.key, o.code) for o in out.outcomes] == [('second', 'CONTROLLER_FAULT')]
    run = Run(rt)
    run.take(rt.on_joint_state(5 * MS, Q0, now_ns=5 * MS))
    run.ticks(1.0)
    assert run.outcomes == [] and rt.plan is None  # neither starts once the arm is known
    np.testing.assert_allclose(run.T[-1], T0, atol=1e-12)


# --- a replace planned in a thread (real time) ------------------------------------------------


def deferred() -> PlannerRuntime:
    rt = PlannerRuntime(config(), defer_replace=True)
    rt.on_joint_state(0, Q0, now_ns=0)
    return rt


def moving(rt: PlannerRuntime) -> Run:
    """A run of ``rt`` 1 s into goal 'old', a 0.3 m lin (cruising at 0.2 m/s)."""
    run = Run(rt)
    run.ticks(0.1)
    run.send('old', program(lin(0.3)), 'replace')
    run.ticks(1.0)
    return run


def replace_job(run: Run, key: str, prog: Any) -> Any:
    out = run.take(run.rt.on_action_goal(key, prog, 'replace', run.t_ns))
    (job,) = [e for e in out.events if isinstance(e, ReplaceJob)]
    assert job.takeover_ns == run.t_ns + int(REPLACE_LEAD_S * 1e9)
    return job


def test_a_deferred_replace_takes_over_at_its_time_without_a_step() -> None:
    run = moving(deferred())
    job = replace_job(run, 'new', program(lin(0.3, -0.05)))
    run.ticks(0.1)  # the old motion goes on while the job is planned
    assert run.rt.running_goal() == 'old' and not run.outcomes
    run.take(run.rt.on_replace_planned(job, job.compute(), run.t_ns))
    run.ticks(0.1)
    assert run.rt.running_goal() == 'old'  # not before the takeover
    run.ticks(4.0)
    old, new = run.outcome('old'), run.outcome('new')
    assert old.code == 'PREEMPTED' and new.code == 'SUCCEEDED'
    assert old.stamp_ns >= job.takeover_ns
    np.testing.assert_allclose(new.T_final[:3, 3], T0[:3, 3] + [0.3, -0.05, 0.0], atol=1e-9)
    v = np.array([tw[:3] for tw in run.twist])
    assert np.max(np.linalg.norm(np.diff(v, axis=0), axis=1)) * RATE_HZ <= 0.5 * 1.05
    k = run.stamps.index(min(s for s in run.stamps if s >= job.takeover_ns))
    assert np.linalg.norm(v[k]) > 0.1  # moving through the takeover


def test_a_deferred_replace_planned_too_late_is_decided_again_at_once() -> None:
    run = moving(deferred())
    job = replace_job(run, 'new', program(lin(0.3, -0.05)))
    result = job.compute()
    run.ticks(0.5)  # past the takeover
    run.take(run.rt.on_replace_planned(job, result, run.t_ns))
    assert run.outcome('old').code == 'PREEMPTED'
    run.ticks(4.0)
    assert run.outcome('new').code == 'SUCCEEDED'
    v = np.array([tw[:3] for tw in run.twist])
    # The stop now begins while the old motion brakes for its own end: within the 1.4 times
    # the limit that stop_duration allows there.
    assert np.max(np.linalg.norm(np.diff(v, axis=0), axis=1)) * RATE_HZ <= 0.5 * 1.4


def test_a_pending_replace_can_be_cancelled_replaced_and_queued_after() -> None:
    run = moving(deferred())
    first = replace_job(run, 'first', program(lin(0.3, -0.05)))
    ok, out = run.rt.on_action_cancel('first', run.t_ns)
    run.take(out)
    assert ok and run.outcome('first').code == 'CANCELED'
    run.take(run.rt.on_replace_planned(first, first.compute(), run.t_ns))  # dropped
    second = replace_job(run, 'second', program(lin(0.3, -0.05)))
    run.take(run.rt.on_action_goal('after', program(lin(0.2, -0.05)), 'queue', run.t_ns))
    third = replace_job(run, 'third', program(lin(0.25, 0.05)))
    assert run.outcome('second').code == 'PREEMPTED'
    assert run.outcome('after').code == 'PREEMPTED'  # queued after the replaced one
    run.take(run.rt.on_action_goal('last', program(lin(0.2, -0.05)), 'queue', run.t_ns))
    run.take(run.rt.on_replace_planned(second, second.compute(), run.t_ns))  # dropped
    run.take(run.rt.on_replace_planned(third, third.compute(), run.t_ns))
    run.ticks(8.0)
    assert run.outcome('old').code == 'PREEMPTED'
    assert run.outcome('third').code == 'SUCCEEDED' and run.outcome('last').code == 'SUCCEEDED'
    np.testing.assert_allclose(run.T[-1][:3, 3], T0[:3, 3] + [0.2, -0.05, 0.0], atol=1e-9)
    assert run.rt.finished_ns is not None


def test_a_speed_change_before_the_takeover_decides_the_replace_again() -> None:
    run = moving(deferred())
    job = replace_job(run, 'new', program(lin(0.3, -0.05)))
    run.take(run.rt.on_replace_planned(job, job.compute(), run.t_ns))
    run.take(run.rt.on_speed_scaling(0.5, run.t_ns))
    run.ticks(8.0)
    assert run.outcome('old').code == 'PREEMPTED' and run.outcome('new').code == 'SUCCEEDED'
    np.testing.assert_allclose(run.T[-1][:3, 3], T0[:3, 3] + [0.3, -0.05, 0.0], atol=1e-9)
    v = np.array([tw[:3] for tw in run.twist])
    assert np.max(np.linalg.norm(np.diff(v, axis=0), axis=1)) * RATE_HZ <= 0.5 * 1.05


def test_a_replacement_shorter_than_the_stop_reaches_its_target() -> None:
    for rt in (started(), deferred()):
        run = moving(rt)
        # The old line at 0.2 m/s stops about 8 cm further on: a target just past where it
        # rests is a move far shorter than the stop.
        here = run.T[-1][:3, 3] - T0[:3, 3]
        out = run.take(rt.on_action_goal('new', program(lin(here[0] + 0.08, here[1])),
                                         'replace', run.t_ns))
        jobs = [e for e in out.events if isinstance(e, ReplaceJob)]
        if jobs:
            run.take(rt.on_replace_planned(jobs[0], jobs[0].compute(), run.t_ns))
        run.ticks(4.0)
        assert run.outcome('old').code == 'PREEMPTED'
        assert run.outcome('new').code == 'SUCCEEDED'
        np.testing.assert_allclose(run.T[-1][:3, 3], T0[:3, 3] + [here[0] + 0.08, here[1], 0.0],
                                   atol=1e-9)


def test_a_replacement_whose_planning_failed_stops_first_and_still_runs() -> None:
    run = moving(deferred())
    job = replace_job(run, 'new', program(lin(0.3, -0.05)))
    run.take(run.rt.on_replace_planned(job, None, run.t_ns))  # the thread's planning raised
    run.ticks(6.0)
    assert run.outcome('old').code == 'PREEMPTED' and run.outcome('new').code == 'SUCCEEDED'
    np.testing.assert_allclose(run.T[-1][:3, 3], T0[:3, 3] + [0.3, -0.05, 0.0], atol=1e-9)
    assert run.rt.finished_ns is not None


def test_a_second_planner_ends_the_goals_and_stops_a_parameter_motion_on_its_path() -> None:
    quat = quaternion_from_rotation(T0[:3, :3]).tolist()
    goal = (T0[:3, 3] + [0.3, 0.0, 0.0]).tolist()
    for action in (True, False):
        params = {} if action else {'goal_position': goal, 'goal_orientation_xyzw': quat,
                                    'wait_for_subscribers': 0}
        rt = PlannerRuntime(config(**params))
        rt.on_joint_state(0, Q0, now_ns=0)
        run = Run(rt)
        run.ticks(0.1)
        if action:
            run.send('g', program(lin(0.3)), 'replace')
        run.ticks(0.5)
        assert np.linalg.norm(run.twist[-1][:3]) > 0.05  # moving
        run.take(rt.on_writer_conflict('2 publishers of /desired_pose (1 allowed): /a, /b',
                                       run.t_ns))
        run.ticks(1.5)
        if action:
            o = run.outcome('g')
            assert o.code == 'CONTROLLER_FAULT' and '/a, /b' in o.message
        assert np.array_equal(run.twist[-1], np.zeros(6)), action
        v = np.array([tw[:3] for tw in run.twist])  # on the path, within the acceleration
        assert np.max(np.linalg.norm(np.diff(v, axis=0), axis=1)) * RATE_HZ <= 0.5 * 1.05
        stop = run.T[-1][:3, 3]
        assert 0.02 < stop[0] - T0[0, 3] < 0.29 and np.allclose(stop[1:], T0[1:3, 3], atol=1e-9)


def test_a_replace_whose_sum_passes_a_joint_limit_stops_first(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # Each part within the limits but the overlap's joints beyond them: no takeover on the
    # move, the running motion stops first. The limits are narrowed around the takeover's
    # joints for the sum's check only (the UR10's own leave this path far inside).
    run = moving(deferred())
    job = replace_job(run, 'new', program(lin(0.3, -0.05)))
    new, blended, q_now = job.compute()
    assert blended is not None
    real = get_model(job.cfg.model)
    narrow = dataclasses.replace(real, q_min=tuple(q_now - 1e-4), q_max=tuple(q_now + 1e-4))
    monkeypatch.setattr(replace_job_module, 'get_model', lambda _model: narrow)
    new_again, none, _ = job.compute()
    assert none is None and not isinstance(new_again, Exception)
    run.take(run.rt.on_replace_planned(job, (new_again, none, q_now), run.t_ns))
    run.ticks(5.0)
    assert run.outcome('old').code == 'PREEMPTED' and run.outcome('new').code == 'SUCCEEDED'
