"""A scenario's timeline: goals, cancels and speed changes at set times, for repeatable runs.

planner_node's ``events_file`` parameter names a YAML file of events; the planner applies
each at the first of its ticks at or after ``t`` s from its origin, in the order of t (file
order for equal t). The origin is the first tick after the first joint state at which
desired_pose and desired_twist have ``wait_for_subscribers`` subscribers (with a timeline the
parameter goal's start_delay counts from there too), so that a graph waiting for its
recorder shifts every event alike. The offline run and a lockstep graph therefore apply them
at the same sample, so their runs are equal::

    events:
      - {t: 2.0, speed_scaling: 0.3}            # the speed factor, 0..1, as the topic gives
      - {t: 3.0, send: prog2.yaml, mode: replace}  # a program as an execute_motion goal
      - {t: 6.0, cancel: true}                  # stop what moves, on its path

``send`` names a motion program file (docs/motion_programs.md): a path relative to the
events file's folder, an absolute one, or ``package://<package>/<path>``. ``mode`` is
``replace`` (default), ``queue`` or ``reject``, as an execute_motion goal's. ``cancel``
stops the running motion on its path (the parameter goal's too) and drops what is queued.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import math
from pathlib import Path
from typing import Any

import yaml

from ur10_planner.errors import PlannerError
from ur10_planner.goals import MODES, TIMELINE_KEY
from ur10_planner.program import load_program, MotionProgram

_KINDS = ('send', 'cancel', 'speed_scaling')


class TimelineError(PlannerError):
    """An events file is unreadable or malformed; the message names the file and event."""


@dataclass(frozen=True)
class TimelineEvent:
    """One event of a timeline.

    Attributes:
        t: s after the planner's first joint state.
        kind: ``'send'``, ``'cancel'`` or ``'speed_scaling'``.
        program: the program of a send (read and checked as a file), else None.
        mode: a send's mode (:data:`ur10_planner.goals.MODES`).
        factor: a speed_scaling's factor (0..1).
        index: 1-based place in the file (its goal's key is ``event#<index>``).
    """

    t: float
    kind: str
    program: MotionProgram | None = None
    mode: str = 'replace'
    factor: float = 1.0
    index: int = 0

    @property
    def key(self) -> str:
        """The key of a send's goal (``event#<index>``)."""
        return f'{TIMELINE_KEY}{self.index}'

    def describe(self) -> str:
        """Say what it does, for log lines."""
        if self.kind == 'send':
            assert self.program is not None
            return f'send {self.program.source} ({self.mode})'
        if self.kind == 'cancel':
            return 'cancel'
        return f'speed_scaling {self.factor:g}'


def _event(spec: Any, index: int, folder: Path, where: str,
           resolve: Callable[[str], Path]) -> TimelineEvent:
    what = f'{where}: event {index}'
    if not isinstance(spec, dict):
        raise TimelineError(f'{what}: expected a mapping like {{t: 1.0, cancel: true}}, got '
                            f'{spec!r}')
    unknown = sorted(set(spec) - {'t', 'mode', *_KINDS})
    if unknown:
        raise TimelineError(f'{what}: unknown key(s) {unknown}; an event has t and one of '
                            f'{list(_KINDS)} (and mode with send)')
    t = spec.get('t')
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not (math.isfinite(t)
                                                                     and t >= 0.0):
        raise TimelineError(f'{what}: t must be a number of s >= 0, got {t!r}')
    kinds = [k for k in _KINDS if k in spec]
    if len(kinds) != 1:
        raise TimelineError(f'{what}: give exactly one of {list(_KINDS)}, got {kinds}')
    kind = kinds[0]
    if 'mode' in spec and kind != 'send':
        raise TimelineError(f'{what}: mode belongs to a send')
    if kind == 'send':
        mode = spec.get('mode', 'replace')
        if mode not in MODES:
            raise TimelineError(f'{what}: mode must be one of {list(MODES)}, got {mode!r}')
        name = spec['send']
        if not isinstance(name, str) or not name:
            raise TimelineError(f'{what}: send must name a program file, got {name!r}')
        path = resolve(name) if name.startswith('package://') else folder / name
        try:
            program = load_program(path)
        except PlannerError as err:
            raise TimelineError(f'{what}: {err}') from err
        return TimelineEvent(float(t), kind, program=program, mode=mode, index=index)
    if kind == 'cancel':
        if spec['cancel'] is not True:
            raise TimelineError(f'{what}: cancel must be true, got {spec["cancel"]!r}')
        return TimelineEvent(float(t), kind, index=index)
    factor = spec['speed_scaling']
    if isinstance(factor, bool) or not isinstance(factor, (int, float)) or not (
            math.isfinite(factor) and 0.0 <= factor <= 1.0):
        raise TimelineError(f'{what}: speed_scaling must be a number in [0, 1], got '
                            f'{factor!r}')
    return TimelineEvent(float(t), kind, factor=float(factor), index=index)


def load_timeline(path: str | Path,
                  resolve: Callable[[str], Path]) -> tuple[TimelineEvent, ...]:
    """Read an events file (module docstring) into its events, sorted by t (stable).

    Args:
        path: the YAML file.
        resolve: maps a ``package://`` name to a Path (the planner's program_file lookup).

    Raises:
        TimelineError: unreadable file, or an event that is malformed, names a program file
            that cannot be read, or a program that is malformed (naming the event).
    """
    p = Path(path)
    try:
        doc = yaml.safe_load(p.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise TimelineError(f'cannot read events file {p}: {err}') from err
    if isinstance(doc, dict) and set(doc) == {'events'}:
        doc = doc['events']
    if not isinstance(doc, list) or not doc:
        raise TimelineError(f'{p}: expected a mapping with one key, events: a non-empty list '
                            'of events')
    events = [_event(spec, k + 1, p.parent, str(p), resolve) for k, spec in enumerate(doc)]
    return tuple(sorted(events, key=lambda e: e.t))
