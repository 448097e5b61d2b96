"""``offline_experiment``: run a scenario in closed loop without ROS and plot the result.

By default it runs the report's section 4.3 experiment (config/scenarios/report_4_3.yaml of
ur10_bringup) and writes into the output folder:

* ``summary.json``: final / maximum errors, joint speeds, smallest singular value;
* ``timeseries.csv``: t, actual pose (x y z qx qy qz qw), joint positions (the columns
  ``analyze_bag --reference-csv`` compares a bag with);
* ``position_error.png`` and ``orientation_error.png`` (the report's figures 5 and 6),
  ``joints.png`` (positions and velocities), ``path_3d.png``;
* ``euler_vs_siciliano.png``: the same run with an Euler-angle difference in place of eq 52's
  orientation error (the likely cause of the report's failure) against the right way.
"""

from __future__ import annotations

import argparse
import csv
import datetime
import json
import os
from pathlib import Path
import sys
import time

import numpy as np

from ur10_bringup.offline import simulate, SimulationResult
from ur10_bringup.scenario import InvalidScenarioError, load_scenario, Scenario
from ur10_kinematics import KinematicsError, quaternion_from_rotation


def default_scenario() -> Path:
    """Return the path of the report's section 4.3 scenario (installed or in the source)."""
    here = Path(__file__).resolve()
    candidates = []
    prefix = os.environ.get('AMENT_PREFIX_PATH', '')
    for root in prefix.split(os.pathsep):
        if root:
            candidates.append(Path(root) / 'share/ur10_bringup/config/scenarios/report_4_3.yaml')
    for parent in here.parents:
        candidates.append(parent / 'ur10_bringup/config/scenarios/report_4_3.yaml')
        candidates.append(parent / 'src/ur10_bringup/config/scenarios/report_4_3.yaml')
    for c in candidates:
        if c.is_file():
            return c
    raise FileNotFoundError('report_4_3.yaml not found; pass --scenario')


def write_timeseries_csv(path: Path, t: np.ndarray, p: np.ndarray, R: np.ndarray,
                         q: np.ndarray) -> None:
    """Write t (s), tool position (m), quaternion (x y z w) and joints (rad) as CSV."""
    with path.open('w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['t', 'x', 'y', 'z', 'qx', 'qy', 'qz', 'qw'] + [f'q{i}' for i in range(1, 7)])
        for k in range(t.size):
            quat = quaternion_from_rotation(R[k])
            w.writerow([f'{t[k]:.6f}'] + [f'{v:.12g}' for v in (*p[k], *quat, *q[k])])


def _plots(out_dir: Path, res: SimulationResult, naive: SimulationResult | None,
           scenario: Scenario) -> list[Path]:
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib.figure import Figure
    import matplotlib.pyplot as plt

    from ur10_analysis.plots import save_figure

    figures: dict[str, Figure] = {}
    for key, name, title, unit in (
            ('ep', 'position_error.png', 'Position error ep = p_des - p (report fig. 5)', 'm'),
            ('eo', 'orientation_error.png', 'Orientation error eo, Siciliano (report fig. 6)',
             'rad')):
        fig, ax = plt.subplots(figsize=(8, 4.5))
        data = getattr(res, key)
        for i, axis in enumerate('xyz'):
            ax.plot(res.t, data[:, i], label=f'{key}_{axis}')
        ax.axvspan(res.motion_start, res.motion_end, color='0.92', label='planned motion')
        ax.set(title=title, xlabel='time [s]', ylabel=f'error [{unit}]')
        ax.grid(True, alpha=0.4)
        ax.legend()
        figures[name] = fig
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    limits = scenario.model.velocity_limits
    for i, name in enumerate(scenario.model.joint_names):
        a1.plot(res.t, res.q[:, i], label=name)
        a2.plot(res.t, res.q_dot[:, i], label=name)
    a2.axhline(limits.min(), color='r', ls=':', lw=1, label='smallest speed limit')
    a2.axhline(-limits.min(), color='r', ls=':', lw=1)
    a1.set(title='Joint positions', ylabel='rad')
    a2.set(title='Joint velocity commands', xlabel='time [s]', ylabel='rad/s')
    for a in (a1, a2):
        a.grid(True, alpha=0.4)
    a1.legend(fontsize=7, ncol=2)
    figures['joints.png'] = fig
    fig = plt.figure(figsize=(7, 6))
    ax3 = fig.add_subplot(projection='3d')
    ax3.plot(*res.p_des.T, 'k--', label='desired')
    ax3.plot(*res.p_act.T, 'C0', label='actual')
    ax3.scatter(*res.p_act[0], color='g', label='start X0')
    ax3.scatter(*res.p_des[-1], color='r', label='goal Xf')
    ax3.set(xlabel='x [m]', ylabel='y [m]', zlabel='z [m]', title='Tool path, base frame')
    ax3.legend()
    figures['path_3d.png'] = fig
    if naive is not None:
        fig, (b1, b2) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
        for r, label, style in ((naive, 'Euler-angle difference (wrong)', 'C3'),
                                (res, 'eq 52 with Siciliano eo and L (right)', 'C0')):
            b1.semilogy(r.t, np.maximum(np.linalg.norm(r.ep, axis=1), 1e-12), style,
                        label=label)
            b2.semilogy(r.t, np.maximum(np.linalg.norm(r.eo, axis=1), 1e-12), style,
                        label=label)
        b1.set(title='|position error|', ylabel='m')
        b2.set(title='|orientation error| (Siciliano eo, both runs)', xlabel='time [s]',
               ylabel='rad')
        for b in (b1, b2):
            b.grid(True, which='both', alpha=0.3)
            b.axvspan(res.motion_start, res.motion_end, color='0.92')
        b1.legend()
        figures['euler_vs_siciliano.png'] = fig
    return [save_figure(fig, out_dir / name, dpi=110) for name, fig in figures.items()]


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``offline_experiment``; returns the exit code."""
    parser = argparse.ArgumentParser(
        prog='offline_experiment',
        description='Closed-loop planner + eq 52 controller + kinematic sim, without ROS.')
    parser.add_argument('--scenario', type=Path, default=None,
                        help='scenario parameters file (default: the report section 4.3 one)')
    parser.add_argument('--output-dir', type=Path, default=None,
                        help='output folder (default: runs/offline-<timestamp>)')
    parser.add_argument('--settle-time', type=float, default=None,
                        help='seconds simulated after the planner is done (default: scenario)')
    parser.add_argument('--no-plots', action='store_true', help='numbers only')
    parser.add_argument('--no-comparison', action='store_true',
                        help='skip the Euler-angle (wrong way) comparison run (a scenario '
                        'with a timeline has none)')
    args = parser.parse_args(argv)
    try:
        path = args.scenario or default_scenario()
        scenario = load_scenario(path, args.settle_time)
        out_dir = args.output_dir or Path('runs') / (
            'offline-' + datetime.datetime.now().strftime('%Y%m%d-%H%M%S'))
        out_dir.mkdir(parents=True, exist_ok=True)
        print(f'scenario {path}: {scenario.sim.rate_hz:g} Hz, settle {scenario.settle_time:g} s')
        t0 = time.perf_counter()
        res = simulate(scenario)
        elapsed = time.perf_counter() - t0
        # The report's mistaken law is a study of its own goal; a timeline has none to compare.
        naive = None if args.no_comparison or scenario.has_timeline else simulate(
            scenario, orientation_error_mode='euler_naive')
    except (InvalidScenarioError, KinematicsError, OSError, RuntimeError) as err:
        print(f'offline_experiment: error: {err}', file=sys.stderr)
        return 2
    summary = res.summary(scenario.model.velocity_limits)
    summary['scenario'] = str(path)
    summary['joint_names'] = list(scenario.model.joint_names)
    summary['wall_time_s'] = elapsed
    summary['simulated_s'] = float(res.t[-1])
    if naive is not None:
        summary['euler_naive'] = naive.summary(scenario.model.velocity_limits)
    (out_dir / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    write_timeseries_csv(out_dir / 'timeseries.csv', res.t, res.p_act, res.R_act, res.q)
    files = [] if args.no_plots else _plots(out_dir, res, naive, scenario)
    print(f'simulated {res.t[-1]:.1f} s in {elapsed:.2f} s of wall time')
    print(f"max |ep| during motion {summary['max_position_error_during_motion_m']:.3e} m, "
          f"max |eo| {summary['max_orientation_error_during_motion_rad']:.3e} rad")
    print(f"final |ep| {summary['final_position_error_m']:.3e} m, final |eo| "
          f"{summary['final_orientation_error_rad']:.3e} rad, min sigma "
          f"{summary['min_sigma']:.4f}")
    if naive is not None:
        ns = summary['euler_naive']
        print(f"Euler-angle error instead of eo: max |ep| {ns['max_position_error_m']:.3e} m, "
              f"max |eo| {ns['max_orientation_error_rad']:.3e} rad, final |ep| "
              f"{ns['final_position_error_m']:.3e} m")
    for f in [out_dir / 'summary.json', out_dir / 'timeseries.csv', *files]:
        print(f'wrote {f}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
