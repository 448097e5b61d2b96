"""Timelines (events_file): reading the file, and the planner applying each event at its tick."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from ur10_kinematics import forward_kinematics, quaternion_from_rotation
from ur10_planner.config import build_planner_settings, PlannerSettings
from ur10_planner.errors import InvalidConfigError
from ur10_planner.goals import goal_source
from ur10_planner.runtime import PlannerRuntime, PlannerState
from ur10_planner.timeline import load_timeline, TimelineError

MS = 1_000_000
Q0 = np.array([0.3, -0.8, 1.2, -0.5, 1.0, 0.2])
T0 = forward_kinematics(Q0)
QUAT = quaternion_from_rotation(T0[:3, :3]).tolist()


def no_package(name: str) -> Path:
    raise AssertionError(f'no package lookup expected: {name}')


def program_file(folder: Path, name: str, dx: float, dy: float = 0.0) -> str:
    p = T0[:3, 3] + [dx, dy, 0.0]
    (folder / name).write_text(yaml.safe_dump({'motions': [
        {'type': 'lin', 'position': p.tolist(), 'orientation_xyzw': QUAT}]}))
    return name


def events_file(folder: Path, events: Any) -> Path:
    path = folder / 'events.yaml'
    path.write_text(yaml.safe_dump(events))
    return path


def config(tmp_path: Path, events: list[dict[str, Any]], **params: Any) -> PlannerSettings:
    return build_planner_settings({'model': 'report', 'rate_hz': 100.0, 'duration': 0.0,
                         'max_linear_speed': 0.2, 'max_linear_acceleration': 0.5,
                         'events_file': str(events_file(tmp_path, {'events': events})),
                         **params})


def test_a_timeline_reads_sorted_by_time_with_programs_beside_it(tmp_path: Path) -> None:
    program_file(tmp_path, 'a.yaml', 0.1)
    path = events_file(tmp_path, {'events': [
        {'t': 3.0, 'send': 'a.yaml', 'mode': 'queue'}, {'t': 6.0, 'cancel': True},
        {'t': 2.0, 'speed_scaling': 0.3}, {'t': 3.0, 'send': 'a.yaml'}]})
    events = load_timeline(path, no_package)
    assert [(e.t, e.kind, e.index) for e in events] == [
        (2.0, 'speed_scaling', 3), (3.0, 'send', 1), (3.0, 'send', 4), (6.0, 'cancel', 2)]
    assert events[0].factor == 0.3 and events[1].mode == 'queue' and events[2].mode == 'replace'
    assert events[1].program is not None and events[1].program.source.endswith('a.yaml')
    assert events[1].key == 'event#1' and goal_source(events[1].key) == 'timeline'
    assert load_timeline(events_file(tmp_path, [{'t': 0, 'cancel': True}]), no_package)


@pytest.mark.parametrize('events, message', [
    ([{'t': -1.0, 'cancel': True}], 'event 1: t must be a number of s >= 0, got -1.0'),
    ([{'t': 1.0}], "event 1: give exactly one of ['send', 'cancel', 'speed_scaling'], got []"),
    ([{'t': 1.0, 'cancel': True, 'speed_scaling': 0.5}], 'give exactly one of'),
    ([{'t': 1.0, 'cancle': True}], "event 1: unknown key(s) ['cancle']"),
    ([{'t': 1.0, 'speed_scaling': 1.5}], 'speed_scaling must be a number in [0, 1], got 1.5'),
    ([{'t': 1.0, 'cancel': False}], 'cancel must be true, got False'),
    ([{'t': 1.0, 'send': 'a.yaml', 'mode': 'later'}], 'mode must be one of'),
    ([{'t': 1.0, 'speed_scaling': 0.5, 'mode': 'queue'}], 'mode belongs to a send'),
    ([{'t': 1.0, 'send': 'missing.yaml'}], 'event 1: cannot read program file'),
    ([{'t': 0.5, 'cancel': True}, 'stop'], 'event 2: expected a mapping'),
    ([], 'a non-empty list of events'),
])
def test_a_malformed_timeline_is_refused_naming_the_event(tmp_path: Path, events: Any,
                                                          message: str) -> None:
    program_file(tmp_path, 'a.yaml', 0.1)
    with pytest.raises(TimelineError) as err:
        load_timeline(events_file(tmp_path, {'events': events}), no_package)
    assert message in str(err.value) and 'events.yaml' in str(err.value)


def test_events_file_is_a_planner_parameter(tmp_path: Path) -> None:
    program_file(tmp_path, 'a.yaml', 0.1)
    cfg = config(tmp_path, [{'t': 1.0, 'send': 'a.yaml'}])
    assert len(cfg.timeline) == 1 and cfg.program is None
    with pytest.raises(InvalidConfigError, match='events_file: cannot read events file'):
        build_planner_settings({'events_file': str(tmp_path / 'none.yaml')})


class Ticks:
    """A started runtime ticked at 100 Hz; samples and outcomes kept."""

    def __init__(self, cfg: PlannerSettings) -> None:
        self.rt = PlannerRuntime(cfg)
        self.t_ns = 0
        self.samples: list[Any] = []
        self.outcomes: list[Any] = []
        self.logs: list[str] = []
        self.take(self.rt.on_joint_state(0, Q0, now_ns=0))

    def take(self, out: Any) -> None:
        self.samples += out.samples
        self.outcomes += out.outcomes
        self.logs += [line.text for line in out.logs]

    def run(self, seconds: float) -> None:
        for _ in range(int(round(seconds * 100))):
            self.t_ns += 10 * MS
            self.take(self.rt.on_tick(self.t_ns))

    def speed(self, t: float) -> float:
        s = next(s for s in self.samples if s.stamp_ns == int(round(t * 1e9)))
        return float(np.linalg.norm(s.twist[:3]))


def test_the_planner_applies_each_event_at_its_tick(tmp_path: Path) -> None:
    program_file(tmp_path, 'a.yaml', 0.3)
    program_file(tmp_path, 'b.yaml', 0.0, 0.1)
    program_file(tmp_path, 'c.yaml', 0.1, 0.1)
    run = Ticks(config(tmp_path, [
        {'t': 0.1, 'send': 'a.yaml'}, {'t': 1.0, 'speed_scaling': 0.5},
        {'t': 3.0, 'send': 'b.yaml', 'mode': 'replace'},
        {'t': 3.01, 'send': 'c.yaml', 'mode': 'queue'},
        {'t': 3.02, 'send': 'c.yaml', 'mode': 'reject'}, {'t': 4.0, 'cancel': True}],
        exit_when_done=True, hold_time=0.5))
    run.run(0.09)
    assert run.rt.state is PlannerState.IDLE  # nothing before its time
    run.run(0.01)
    assert run.rt.state is PlannerState.MOVING
    assert any(line.startswith('timeline event 1 at 0.1 s: send ') for line in run.logs)
    run.run(2.0)
    # Cruising at 0.2 m/s, slowed to half by event 2.
    assert run.speed(2.0) == pytest.approx(0.1, abs=1e-9)
    run.run(1.5)
    codes = {o.key: o.code for o in run.outcomes}
    assert codes == {'event#1': 'PREEMPTED', 'event#5': 'INVALID_GOAL'}
    run.run(5.0)
    codes = {o.key: o.code for o in run.outcomes}
    assert codes['event#3'] == 'CANCELED' and codes['event#4'] == 'CANCELED'
    assert run.rt.finished_ns is not None
    assert run.rt.exit is not None and run.rt.exit.code == 0
    assert np.linalg.norm(run.samples[-1].twist) == 0.0


def test_exit_waits_for_the_last_event(tmp_path: Path) -> None:
    program_file(tmp_path, 'a.yaml', 0.05)
    run = Ticks(config(tmp_path, [{'t': 3.0, 'send': 'a.yaml'}], exit_when_done=True,
                       hold_time=0.0, goal_position=T0[:3, 3].tolist(),
                       goal_orientation_xyzw=QUAT))
    run.run(2.5)
    assert run.rt.exit is None and run.rt.finished_ns is None  # the goal at 3 s is to come
    run.run(3.0)
    assert run.rt.exit is not None
    assert [o.code for o in run.outcomes] == ['SUCCEEDED']


def test_a_timeline_whose_only_goal_is_refused_ends(tmp_path: Path) -> None:
    far = tmp_path / 'far.yaml'
    far.write_text(yaml.safe_dump({'motions': [
        {'type': 'lin', 'position': [5.0, 0.0, 0.0], 'orientation_xyzw': QUAT}]}))
    run = Ticks(config(tmp_path, [{'t': 0.5, 'send': 'far.yaml'}], exit_when_done=True,
                       hold_time=0.2))
    run.run(0.6)
    assert [o.code for o in run.outcomes] == ['UNREACHABLE']
    assert run.rt.finished_ns == 500 * MS
    run.run(0.3)
    assert run.rt.exit is not None and run.rt.exit.code == 0


def test_waiting_for_the_subscribers_shifts_the_parameter_goal_and_every_event(
        tmp_path: Path) -> None:
    program_file(tmp_path, 'a.yaml', 0.05)
    cfg = config(tmp_path, [{'t': 0.3, 'send': 'a.yaml'}], wait_for_subscribers=1,
                 start_delay=0.1, goal_position=T0[:3, 3].tolist(), goal_orientation_xyzw=QUAT)
    rt = PlannerRuntime(cfg)
    rt.on_joint_state(0, Q0, now_ns=0)
    logs: list[tuple[int, str]] = []
    for k in range(1, 120):
        t = 10 * MS * k
        out = rt.on_tick(t, 0 if t < 500 * MS else 1)  # the subscriber comes at 0.5 s
        logs += [(t, line.text) for line in out.logs]
    started = [t for t, text in logs if text.startswith('moving to parameter goal')]
    sent = [t for t, text in logs if text.startswith('timeline event 1 at 0.3 s')]
    assert started == [600 * MS] and sent == [800 * MS]  # 0.5 s + 0.1 s, 0.5 s + 0.3 s
