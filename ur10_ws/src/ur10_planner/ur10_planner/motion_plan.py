"""A planned motion program: sections on one time axis, with its timing table.

:func:`ur10_planner.planning.plan_program` returns a :class:`MotionPlan`: the program's
sections (each from rest to rest) one after the other, sampled like a segment
(:meth:`MotionPlan.sample`: pose, twist and acceleration of the tool in the base frame), the
joints it ends at (the next program's start), and what a person reads about it: per primitive
its span, length, peak TCP and joint speeds and how much the joint limits stretched it
(:class:`PrimitiveTiming`), the blend zones (:class:`BlendZone`), and notes (stretches, and
duration-timed moves that would exceed a joint limit).
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass, replace
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_planner.sections import Section
from ur10_planner.segment import PlanSample, SAMPLE_WIDTH

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PrimitiveTiming:
    """One primitive of a planned program, as its timing table row shows it.

    Attributes:
        index: the primitive's index in its program (in the plan, counting every program).
        kind: ``'lin'``, ``'circ'`` or ``'ptp'``.
        label: how messages name it (``"motion 2 (circ, line 9)"``).
        t_start, t_end: s on the plan's time axis; blended neighbours meet in the middle of
            their blend.
        length: m of tool path (the primitive's own, before blending).
        angle: rad the tool turns.
        target: (3,) the target position (m, planner frame).
        linear_speed_limit: m/s (None: no limit, or a ptp).
        peak_linear_speed: m/s, largest TCP speed over the span (sampled).
        peak_angular_speed: rad/s.
        peak_joint_speed_ratio: largest |q_dot_i| / limit_i over the span.
        peak_joint: the joint of that ratio.
        stretch: duration over the duration the Cartesian limits alone give (1: the joint
            limits did not slow it; None: timed by a duration, or a ptp).
        stretch_reason: where and by what it was slowed ('' for none).
    """

    index: int
    kind: str
    label: str
    t_start: float
    t_end: float
    length: float
    angle: float
    target: tuple[float, ...]
    linear_speed_limit: float | None
    peak_linear_speed: float
    peak_angular_speed: float
    peak_joint_speed_ratio: float
    peak_joint: str
    stretch: float | None
    stretch_reason: str

    @property
    def duration(self) -> float:
        """S of the span."""
        return self.t_end - self.t_start


@dataclass(frozen=True)
class BlendZone:
    """Where the path leaves one primitive for the next without stopping.

    Attributes:
        after: the index of the primitive it leaves (the waypoint is that primitive's end).
        t_start, t_end: s on the plan's time axis.
        waypoint: (3,) the corner it rounds (m, planner frame).
        radius: m.
    """

    after: int
    t_start: float
    t_end: float
    waypoint: tuple[float, ...]
    radius: float


class MotionPlan:
    """Sections from rest to rest, one after the other, with their timing table.

    Args:
        sections: the sections in order.
        T_start: (4, 4) the pose the plan starts at (m).
        q_goal: (6,) the joints it ends at (rad; the next plan's start).
        primitives, blends: the timing table (times on this plan's axis).
        notes: lines a person should read (stretches, limits exceeded by a duration).
        source: what it was planned from.

    Attributes:
        duration: s from start to rest at the end.
        start_times: (n,) start of each section (s).
    """

    def __init__(self, sections: Sequence[Section], T_start: ArrayLike, q_goal: ArrayLike,
                 primitives: Sequence[PrimitiveTiming], blends: Sequence[BlendZone],
                 notes: Sequence[str] = (), source: str = '') -> None:
        if not sections:
            raise ValueError('a motion plan needs at least one section')
        self.sections = tuple(sections)
        self.T_start = np.array(T_start, dtype=np.float64)
        self.q_goal = np.array(q_goal, dtype=np.float64)
        self.primitives = tuple(primitives)
        self.blends = tuple(blends)
        self.notes = tuple(notes)
        self.source = source
        ends = np.cumsum([s.duration for s in self.sections])
        self.start_times = np.concatenate([[0.0], ends[:-1]])
        self._starts = self.start_times.tolist()
        self.duration = float(ends[-1])
        self.T_goal = self.sample(self.duration).T_base_tool

    def then(self, other: MotionPlan) -> MotionPlan:
        """Return this plan followed by ``other`` (which must start at this one's end, at rest).

        The other's primitives are renumbered after this one's and shifted in time.
        """
        shift, base = self.duration, len(self.primitives)
        prims = [replace(p, index=p.index + base, t_start=p.t_start + shift,
                         t_end=p.t_end + shift) for p in other.primitives]
        blends = [replace(b, after=b.after + base, t_start=b.t_start + shift,
                          t_end=b.t_end + shift) for b in other.blends]
        return MotionPlan(self.sections + other.sections, self.T_start, other.q_goal,
                          self.primitives + tuple(prims), self.blends + tuple(blends),
                          self.notes + other.notes, self.source)

    def primitive_at(self, t: float) -> int:
        """Return the index of the primitive whose span holds plan time t (s)."""
        for p in self.primitives:
            if t < p.t_end:
                return p.index
        return self.primitives[-1].index if self.primitives else 0

    def sample(self, t: float | ArrayLike) -> PlanSample:
        """Return the desired pose, twist and acceleration at plan time(s) t (clamped).

        Args:
            t: s since the plan start, a float or an (N,) array.

        Returns:
            A :class:`PlanSample` (scalar fields for a float, a leading N axis for an array).
        """
        if isinstance(t, (float, int)):
            tc = min(max(float(t), 0.0), self.duration)
            k = max(bisect_right(self._starts, tc) - 1, 0)
            # A boundary belongs to the later section (both are at rest there); zero-length
            # sections are skipped that way too.
            while k + 1 < len(self.sections) and self._starts[k + 1] <= tc:
                k += 1
            return PlanSample(tc, self.sections[k].row(tc - self._starts[k]))
        tt = np.asarray(t, dtype=np.float64)
        if tt.ndim == 0:
            return self.sample(float(tt))
        tv = np.clip(tt, 0.0, self.duration)
        flat = np.ravel(tv)
        index = np.clip(np.searchsorted(self.start_times, flat, side='right') - 1, 0,
                        len(self.sections) - 1)
        rows = np.empty((flat.size, SAMPLE_WIDTH))
        # The sections present, ascending (bincount: np.unique would import numpy.ma at its
        # first call, 18 ms in the planner's first tick of a motion).
        for k in np.flatnonzero(np.bincount(index)).tolist():
            sel = index == k
            rows[sel] = self.sections[k].rows(flat[sel] - self.start_times[k])
        return PlanSample(tv, rows.reshape(tt.shape + (SAMPLE_WIDTH,)))

    def path_times(self, per_primitive: int) -> Array:
        """Return plan times (s) with ``per_primitive`` evenly spaced over each primitive."""
        spans = [(p.t_start, p.t_end) for p in self.primitives] or [(0.0, self.duration)]
        out: Array = np.concatenate([np.linspace(a, b, per_primitive) for a, b in spans])
        return out

    def table(self) -> str:
        """Return the timing table as text: one row per primitive, then the notes."""
        head = ('#', 'type', 'length m', 'turn deg', 'duration s', 'peak TCP m/s',
                'TCP limit', 'peak joint', 'stretched')
        rows = []
        for p in self.primitives:
            stretch = 'duration' if p.stretch is None and p.kind != 'ptp' else (
                'ptp' if p.stretch is None else f'{p.stretch:.2f}x')
            rows.append((str(p.index), p.kind, f'{p.length:.4f}', f'{math.degrees(p.angle):.1f}',
                         f'{p.duration:.3f}', f'{p.peak_linear_speed:.4f}',
                         '-' if p.linear_speed_limit is None else f'{p.linear_speed_limit:g}',
                         f'{100 * p.peak_joint_speed_ratio:.0f} % {p.peak_joint}', stretch))
        widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
        lines = ['  '.join(c.rjust(w) for c, w in zip(r, widths)) for r in [head, *rows]]
        lines.append(f'total {self.duration:.3f} s, {len(self.blends)} blend(s)')
        lines.extend(self.notes)
        return '\n'.join(lines)

    def __repr__(self) -> str:
        return (f'MotionPlan({len(self.primitives)} primitives, {len(self.sections)} sections, '
                f'duration={self.duration:.6g} s)')
