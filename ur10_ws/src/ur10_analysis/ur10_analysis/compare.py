"""Compare a recorded run with a reference run (e.g. the offline simulation), ROS-free.

A :class:`TimeSeries` is the common currency: times, tool poses and joint angles. The bag's
series (FK of joint_states) is exported as CSV (columns ``t, x, y, z, qx, qy, qz, qw, q1..q6``;
s, m, quaternion x y z w, rad) and any series of those columns can be loaded back, so the
offline simulation of ur10_controller can be compared by building a TimeSeries from its
output and calling :func:`compare_series`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ur10_analysis.bag_reader import rotations_from_quaternions
from ur10_analysis.errors import ComparisonError
from ur10_analysis.so3 import interpolate_poses, relative_angle
from ur10_kinematics import quaternion_from_rotation

Array = NDArray[np.float64]

CSV_COLUMNS: tuple[str, ...] = ('t', 'x', 'y', 'z', 'qx', 'qy', 'qz', 'qw',
                                'q1', 'q2', 'q3', 'q4', 'q5', 'q6')


@dataclass(frozen=True)
class TimeSeries:
    """A run: times, tool poses and joint angles.

    Attributes:
        t: (N,) s.
        p: (N, 3) tool position, m, base frame.
        R: (N, 3, 3) tool rotation in the base frame.
        q: (N, 6) joint angles, rad, JOINT_NAMES order.
    """

    t: Array
    p: Array
    R: Array
    q: Array

    def __post_init__(self) -> None:
        n = len(self.t)
        if n < 2 or self.p.shape != (n, 3) or self.R.shape != (n, 3, 3) or \
                self.q.shape != (n, 6):
            raise ComparisonError(
                f'inconsistent time series: t {self.t.shape}, p {self.p.shape}, '
                f'R {self.R.shape}, q {self.q.shape} (need N >= 2)')


def write_csv(series: TimeSeries, path: str | Path) -> None:
    """Write ``series`` as CSV with the header :data:`CSV_COLUMNS`."""
    quat = np.array([quaternion_from_rotation(R) for R in series.R]).reshape(-1, 4)
    table = np.column_stack([series.t, series.p, quat, series.q])
    np.savetxt(path, table, delimiter=',', header=','.join(CSV_COLUMNS), comments='',
               fmt='%.9g')


def read_csv(path: str | Path) -> TimeSeries:
    """Read a CSV with the columns of :data:`CSV_COLUMNS` (any order, header required).

    Raises:
        ComparisonError: missing columns or unreadable numbers.
    """
    try:
        with Path(path).open(encoding='utf-8') as f:
            header = [h.strip() for h in f.readline().split(',')]
            table = np.loadtxt(f, delimiter=',', ndmin=2)
    except (OSError, ValueError) as err:
        raise ComparisonError(f'cannot read {path}: {err}') from err
    missing = [c for c in CSV_COLUMNS if c not in header]
    if missing:
        raise ComparisonError(f'{path} lacks columns {missing}')
    col = {c: table[:, header.index(c)] for c in CSV_COLUMNS}
    quat = np.column_stack([col[c] for c in ('qx', 'qy', 'qz', 'qw')])
    return TimeSeries(col['t'], np.column_stack([col['x'], col['y'], col['z']]),
                      rotations_from_quaternions(quat),
                      np.column_stack([col[f'q{i}'] for i in range(1, 7)]))


def motion_start(series: TimeSeries, joint_threshold: float = 1e-3,
                 position_threshold: float = 1e-3) -> float:
    """Time (s) at which the arm first leaves its initial configuration.

    The crossing is interpolated linearly between the last sample still at the start and the
    first one away from it: two runs sampled at different phases of their periods then align
    to a small fraction of a period (a sample's time alone is off by up to one period, 2 ms
    at 500 Hz, which is 0.3 mm at the report's peak tool speed).

    Args:
        series: the run.
        joint_threshold: rad; motion = some joint away from its initial angle by more.
        position_threshold: m; or the tool away from its initial position by more.

    Returns:
        That time, or the first time when the arm never moves.
    """
    dq = np.max(np.abs(series.q - series.q[0]), axis=1)
    dp = np.linalg.norm(series.p - series.p[0], axis=1)
    moving = np.flatnonzero((dq > joint_threshold) | (dp > position_threshold))
    if not len(moving):
        return float(series.t[0])
    k = int(moving[0])
    if k == 0:
        return float(series.t[0])
    fraction = min((threshold - m[k - 1]) / (m[k] - m[k - 1])
                   for m, threshold in ((dq, joint_threshold), (dp, position_threshold))
                   if m[k] > threshold)
    return float(series.t[k - 1] + fraction * (series.t[k] - series.t[k - 1]))


def compare_series(run: TimeSeries, reference: TimeSeries,
                   joint_threshold: float = 1e-3) -> dict[str, Any]:
    """Difference between a run and a reference after aligning them on motion start.

    The reference is shifted in time so that both start moving together, then resampled at
    the run's times (linear in position and joints, geodesic in rotation) over the overlap.

    Args:
        run: the recorded run.
        reference: e.g. the offline simulation of the same scenario.
        joint_threshold: rad, see :func:`motion_start`.

    Returns:
        ``time_shift_s`` (added to reference times), ``overlap_s``, ``samples``, and
        ``position_m`` / ``orientation_rad`` / ``joints_rad`` dictionaries with ``max``,
        ``rms`` and ``final`` differences (joints: max over joints of the absolute difference).

    Raises:
        ComparisonError: fewer than two samples overlap.
    """
    t0_run = motion_start(run, joint_threshold)
    t0_ref = motion_start(reference, joint_threshold)
    shift = t0_run - t0_ref
    t_ref = reference.t + shift
    inside = (run.t >= t_ref[0]) & (run.t <= t_ref[-1])
    if np.count_nonzero(inside) < 2:
        raise ComparisonError('the run and the reference do not overlap in time')
    t = run.t[inside]
    p_ref, R_ref, _ = interpolate_poses(t_ref, reference.p, reference.R, t)
    q_ref = np.column_stack([np.interp(t, t_ref, reference.q[:, j]) for j in range(6)])
    dp = np.linalg.norm(run.p[inside] - p_ref, axis=1)
    da = relative_angle(run.R[inside], R_ref)
    dq = np.max(np.abs(run.q[inside] - q_ref), axis=1)

    def stats(x: Array) -> dict[str, float]:
        return {'max': float(np.max(x)), 'rms': float(np.sqrt(np.mean(x * x))),
                'final': float(x[-1])}

    return {'time_shift_s': float(shift), 'motion_start_run_s': t0_run,
            'motion_start_reference_s': t0_ref, 'overlap_s': float(t[-1] - t[0]),
            'samples': int(len(t)), 'position_m': stats(dp), 'orientation_rad': stats(da),
            'joints_rad': stats(dq)}
