"""A recorded motion program's timing table, the tracking error per primitive, the goals.

When planner_node accepts a program (or a goal), the status it publishes on ``/diagnostics``
carries the plan's timing table as JSON in its ``plan`` value: when the plan started (ns, the
clock of the desired samples' stamps) and, per primitive, its span, type, target and TCP
speed limit, and the blend zones. :func:`recorded_plan` reads the last such table of a bag
(the plan in force at the end: a queued goal extends it) with its times on the bag's time
axis (s since its t0, as every other series), and :func:`primitive_errors` splits a tracking
error into the primitives' spans. Each ``execute_motion`` goal's end is a planner status with
a ``goal`` value (JSON): :func:`recorded_goals` lists them.
"""

from __future__ import annotations

from dataclasses import dataclass
import json
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ur10_analysis.bag_reader import BagData
from ur10_ros.topics import status_node_name

Array = NDArray[np.float64]


@dataclass(frozen=True)
class RecordedPrimitive:
    """One primitive of a recorded plan (times in s on the bag's axis, positions in m)."""

    index: int
    kind: str
    label: str
    t_start: float
    t_end: float
    target: tuple[float, ...]
    linear_speed_limit: float | None
    stretch: float | None


@dataclass(frozen=True)
class RecordedBlend:
    """A blend zone of a recorded plan: it rounds ``waypoint`` (m) between t_start and t_end."""

    after: int
    t_start: float
    t_end: float
    waypoint: tuple[float, ...]
    radius: float


@dataclass(frozen=True)
class RecordedPlan:
    """The timing table of the plan in force at the end of a bag."""

    source: str
    primitives: tuple[RecordedPrimitive, ...]
    blends: tuple[RecordedBlend, ...]


def recorded_plan(data: BagData) -> RecordedPlan | None:
    """Return the last plan planner_node published in the bag's /diagnostics (None: none).

    A table that cannot be read is skipped (a warning is added to ``data.warnings``).
    """
    for d in reversed(data.diagnostics):
        if status_node_name(d.name) != 'planner_node' or 'plan' not in d.values:
            continue
        try:
            doc = json.loads(d.values['plan'])
            t0 = (int(doc['start_ns']) - data.t0_ns) * 1e-9
            prims = tuple(RecordedPrimitive(
                int(p['index']), str(p['kind']), str(p['label']), t0 + float(p['t_start']),
                t0 + float(p['t_end']), tuple(float(x) for x in p['target']),
                None if p.get('linear_speed_limit') is None else float(p['linear_speed_limit']),
                None if p.get('stretch') is None else float(p['stretch']))
                for p in doc['primitives'])
            blends = tuple(RecordedBlend(int(b['after']), t0 + float(b['t_start']),
                                         t0 + float(b['t_end']),
                                         tuple(float(x) for x in b['waypoint']),
                                         float(b['radius'])) for b in doc['blends'])
        except (KeyError, TypeError, ValueError) as err:
            data.warnings.append(f"planner_node's plan in /diagnostics is unreadable: {err}")
            continue
        return RecordedPlan(str(doc.get('source', '')), prims, blends)
    return None


def primitive_errors(plan: RecordedPlan, t: Array, ep: Array, eo: Array,
                     t_speed: Array | None = None, speed: Array | None = None
                     ) -> list[dict[str, Any]]:
    """Per primitive: the tracking error over its span, and the largest TCP speed there.

    Args:
        plan: the recorded plan.
        t: (N,) s, times of the error samples (bag axis).
        ep: (N, 3) position error (m).
        eo: (N, 3) orientation error (rad).
        t_speed: (M,) s, times of a TCP speed series (the actual one), optional.
        speed: (M,) m/s, that series.

    Returns:
        One dict per primitive: index, kind, label, t_start_s, t_end_s, samples,
        position_max_m, position_rms_m, orientation_max_rad, and peak_tcp_speed_m_s with
        linear_speed_limit_m_s when given (None where no sample falls in its span).
    """
    pn, on = np.linalg.norm(ep, axis=1), np.linalg.norm(eo, axis=1)
    out = []
    for p in plan.primitives:
        sel = (t >= p.t_start) & (t <= p.t_end)
        row: dict[str, Any] = {
            'index': p.index, 'kind': p.kind, 'label': p.label, 't_start_s': p.t_start,
            't_end_s': p.t_end, 'samples': int(np.count_nonzero(sel)),
            'position_max_m': float(pn[sel].max()) if sel.any() else None,
            'position_rms_m': float(np.sqrt(np.mean(pn[sel] ** 2))) if sel.any() else None,
            'orientation_max_rad': float(on[sel].max()) if sel.any() else None,
            'linear_speed_limit_m_s': p.linear_speed_limit, 'stretch': p.stretch}
        if t_speed is not None and speed is not None:
            s_sel = (t_speed >= p.t_start) & (t_speed <= p.t_end)
            row['peak_tcp_speed_m_s'] = float(speed[s_sel].max()) if s_sel.any() else None
        out.append(row)
    return out


def tcp_speed(t: Array, p: Array) -> tuple[Array, Array]:
    """Return ``(t_mid, speed)``: the TCP speed (m/s) of positions p (N, 3) at times t (N,).

    Central differences of consecutive samples, at the midpoints; samples with the same
    stamp are dropped.
    """
    keep = np.concatenate([[True], np.diff(t) > 0.0])
    t, p = t[keep], p[keep]
    if len(t) < 2:
        return np.zeros(0), np.zeros(0)
    dt = np.diff(t)
    v = np.linalg.norm(np.diff(p, axis=0), axis=1) / dt
    return 0.5 * (t[1:] + t[:-1]), v


def recorded_goals(data: BagData) -> list[dict[str, Any]]:
    """The ``execute_motion`` goals of a bag, in the order they ended.

    Returns:
        One dict per goal: id, code (the result code), message, accepted_s and end_s (s on
        the bag's axis), motions, final_position_error_m and final_orientation_error_rad
        (None: unknown). A value that cannot be read is skipped with a warning.
    """
    out: list[dict[str, Any]] = []
    seen: set[str] = set()
    for d in data.diagnostics:
        if status_node_name(d.name) != 'planner_node' or 'goal' not in d.values:
            continue
        try:
            doc = json.loads(d.values['goal'])
            row = {'id': str(doc['id']), 'code': str(doc['code']),
                   'message': str(doc.get('message', '')),
                   'accepted_s': (int(doc['accepted_ns']) - data.t0_ns) * 1e-9,
                   'end_s': (int(doc['end_ns']) - data.t0_ns) * 1e-9,
                   'motions': int(doc.get('motions', 0)),
                   'final_position_error_m': doc.get('final_position_error_m'),
                   'final_orientation_error_rad': doc.get('final_orientation_error_rad')}
        except (KeyError, TypeError, ValueError) as err:
            data.warnings.append(f"planner_node's goal in /diagnostics is unreadable: {err}")
            continue
        if row['id'] not in seen:  # a status may be recorded twice (two connections)
            seen.add(row['id'])
            out.append(row)
    return out
