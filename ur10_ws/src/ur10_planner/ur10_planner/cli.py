"""``plan_report_test``: the report's section 3.3 trajectory test (requirements section 4).

Plans the report's move (0 to 20 s, 100 samples, xi = 0, Ri = I to xf = (0.2, 0.1, 0.5) and
the 4-digit Rf, repaired to the nearest rotation) and writes into the output directory:

* ``report_test_samples.csv``: t, position, quaternion, roll-pitch-yaw (``rpy``:
  R = Rz(yaw) Ry(pitch) Rx(roll)), twist and accelerations of every sample (SI units, rad);
* ``report_test_position.png``: x, y, z versus time (the report's figure 2);
* ``report_test_orientation.png``: roll, pitch, yaw versus time (the report's figure 3);
* ``report_test_path_3d.png``: the 3D path with the start and goal tool frames.

It prints the paths it wrote. Example: ``plan_report_test --output-dir /tmp/report``.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path
import sys

import numpy as np

from ur10_kinematics import rpy_from_rotation
from ur10_planner.errors import PlannerError
from ur10_planner.report_case import REPORT_DURATION, report_poses, report_times
from ur10_planner.segment import CartesianSegment, PlanSample

CSV_COLUMNS = ('t', 'x', 'y', 'z', 'qx', 'qy', 'qz', 'qw', 'roll', 'pitch', 'yaw',
               'vx', 'vy', 'vz', 'wx', 'wy', 'wz', 'ax', 'ay', 'az', 'alpha_x', 'alpha_y',
               'alpha_z')
"""Columns of the CSV (s, m, quaternion, rad (rpy), m/s, rad/s, m/s^2, rad/s^2; base axes)."""


def report_test_samples() -> tuple[CartesianSegment, PlanSample, np.ndarray]:
    """Return the report's segment, its 100 samples and their (100, 3) rpy angles (rad)."""
    T_start, T_goal = report_poses()
    seg = CartesianSegment(T_start, T_goal, duration=REPORT_DURATION)
    s = seg.sample(report_times())
    rpy = np.array([rpy_from_rotation(R) for R in s.rotation])
    return seg, s, rpy


def write_csv(path: Path, s: PlanSample, rpy: np.ndarray) -> None:
    """Write the samples as CSV with :data:`CSV_COLUMNS`."""
    table = np.column_stack([s.time, s.position, s.quaternion_xyzw, rpy, s.twist,
                             s.linear_acceleration, s.angular_acceleration])
    with path.open('w', newline='') as f:
        writer = csv.writer(f)
        writer.writerow(CSV_COLUMNS)
        for row in table:
            writer.writerow([f'{v:.9g}' for v in row])


def write_plots(out_dir: Path, seg: CartesianSegment, s: PlanSample,
                rpy: np.ndarray) -> list[Path]:
    """Write the three PNG figures into out_dir and return their paths."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib.figure import Figure
    import matplotlib.pyplot as plt

    def save(fig: Figure, name: str) -> Path:
        fig.tight_layout()
        fig.savefig(out_dir / name, dpi=100)
        plt.close(fig)
        return out_dir / name

    paths = []
    t = np.asarray(s.time)
    for name, data, labels, unit, title in (
            ('report_test_position.png', s.position, ('x', 'y', 'z'), 'm',
             'Desired position (report fig. 2)'),
            ('report_test_orientation.png', rpy, ('roll', 'pitch', 'yaw'), 'rad',
             'Desired orientation, rpy = Rz(yaw) Ry(pitch) Rx(roll) (report fig. 3)')):
        fig, ax = plt.subplots(figsize=(7, 4))
        for k, label in enumerate(labels):
            ax.plot(t, data[:, k], label=label)
        ax.set_xlabel('t [s]')
        ax.set_ylabel(f'[{unit}]')
        ax.set_title(title)
        ax.grid(True)
        ax.legend()
        paths.append(save(fig, name))

    fig = plt.figure(figsize=(6, 6))
    ax3 = fig.add_subplot(projection='3d')
    p = s.position
    ax3.plot(p[:, 0], p[:, 1], p[:, 2], 'k-', label='path')
    scale = 0.08
    for T in (seg.T_start, seg.T_goal):
        for k, color in enumerate('rgb'):
            end = T[:3, 3] + scale * T[:3, k]
            ax3.plot(*zip(T[:3, 3], end), color=color)
    ax3.set_xlabel('x [m]')
    ax3.set_ylabel('y [m]')
    ax3.set_zlabel('z [m]')
    ax3.set_title('Path (start and goal tool axes: x red, y green, z blue)')
    paths.append(save(fig, 'report_test_path_3d.png'))
    return paths


def report_test_main(argv: list[str] | None = None) -> int:
    """Entry point of ``plan_report_test``; returns the exit code."""
    parser = argparse.ArgumentParser(
        prog='plan_report_test',
        description="Reproduce the report's section 3.3 trajectory test: CSV + PNG plots.")
    parser.add_argument('--output-dir', type=Path, default=Path('planner_report_test'),
                        help='directory to write into (created; default ./planner_report_test/)')
    parser.add_argument('--no-plots', action='store_true', help='write only the CSV')
    args = parser.parse_args(argv)
    try:
        seg, s, rpy = report_test_samples()
    except PlannerError as err:
        print(f'error: {err}', file=sys.stderr)
        return 1
    out_dir: Path = args.output_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path = out_dir / 'report_test_samples.csv'
    write_csv(csv_path, s, rpy)
    paths = [csv_path]
    if not args.no_plots:
        paths += write_plots(out_dir, seg, s, rpy)
    print(f'{seg}: axis (start frame) {np.round(seg.axis_start, 6).tolist()}, '
          f'peak speed {seg.peak_linear_speed:.6g} m/s, {seg.peak_angular_speed:.6g} rad/s')
    for path in paths:
        print(path.resolve())
    return 0


if __name__ == '__main__':
    sys.exit(report_test_main())
