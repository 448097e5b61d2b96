"""PNG figures of a recorded run (ROS-free, matplotlib Agg backend).

Third stage of the replay analysis: one function per figure, each taking the
:class:`~ur10_analysis.metrics.Metrics` / :class:`~ur10_analysis.bag_reader.BagData` and a
file path, and :func:`make_all_plots` to write them all; each is written by
:func:`save_figure`. Euler angles appear only here, with their convention in the axis labels:
roll, pitch, yaw with ``R = Rz(yaw) Ry(pitch) Rx(roll)``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from ur10_analysis.bag_reader import BagData  # noqa: E402
from ur10_analysis.metrics import Metrics, PoseTrack  # noqa: E402
from ur10_analysis.program_timing import tcp_speed  # noqa: E402
from ur10_kinematics import get_model, JOINT_NAMES, rpy_from_rotation  # noqa: E402

Array = NDArray[np.float64]
RPY_CONVENTION = 'R = Rz(yaw) Ry(pitch) Rx(roll)'
MAX_POINTS = 4000
DPI = 100


def _thin(n: int) -> slice:
    return slice(None, None, max(1, n // MAX_POINTS))


def rpy_series(R: Array) -> Array:
    """(N, 3) roll, pitch, yaw (rad, unwrapped over time) of (N, 3, 3) rotations."""
    out = np.array([rpy_from_rotation(r) if np.all(np.isfinite(r)) else np.full(3, np.nan)
                    for r in R]).reshape(-1, 3)
    ok = np.all(np.isfinite(out), axis=1)
    if np.count_nonzero(ok) > 1:
        out[ok] = np.unwrap(out[ok], axis=0)
    return out


def save_figure(fig: Figure, path: Path, dpi: int = DPI) -> Path:
    """Write ``fig`` to ``path`` (format from the suffix) with a tight layout, then close it.

    Args:
        fig: a pyplot figure; it is closed (released) once written.
        path: the file to write.
        dpi: resolution, dots per inch.

    Returns:
        ``path``.
    """
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def _tracks(metrics: Metrics) -> list[tuple[PoseTrack, str, str]]:
    out = []
    if metrics.desired is not None:
        out.append((metrics.desired, 'desired', '--'))
    if metrics.actual is not None:
        out.append((metrics.actual, f'actual ({metrics.actual.source})', '-'))
    if metrics.fk is not None and metrics.actual is not metrics.fk:
        out.append((metrics.fk, metrics.fk.source, ':'))
    return out


def _plot_tracks(metrics: Metrics, path: Path, values: Callable[[PoseTrack, slice], Array],
                 ylabels: tuple[str, str, str], title: str) -> Path:
    """Three stacked axes: column k of ``values(track, thinning)`` of every track vs time."""
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
    for track, label, style in _tracks(metrics):
        s = _thin(len(track.t))
        v = values(track, s)
        for k, ax in enumerate(axes):
            ax.plot(track.t[s], v[:, k], style, label=label)
    for ax, ylabel in zip(axes, ylabels):
        ax.set_ylabel(ylabel)
        ax.grid(True)
    axes[0].legend(fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel('t (s)')
    return save_figure(fig, path)


def plot_position(metrics: Metrics, path: Path) -> Path:
    """Desired vs actual x, y, z of the tool point (m, base frame) vs time (report fig. 2)."""
    return _plot_tracks(metrics, path, lambda track, s: track.p[s], ('x (m)', 'y (m)', 'z (m)'),
                        'Tool position in the base frame: desired vs actual')


def plot_orientation(metrics: Metrics, path: Path) -> Path:
    """Desired vs actual roll, pitch, yaw (rad) vs time (report fig. 3)."""
    return _plot_tracks(metrics, path, lambda track, s: rpy_series(track.R[s]),
                        ('roll (rad)', 'pitch (rad)', 'yaw (rad)'),
                        f'Tool orientation, roll-pitch-yaw with {RPY_CONVENTION}')


def mark_goals(ax: Axes, metrics: Metrics) -> None:
    """Mark each execute_motion goal of the run on a time axis (s).

    Its span is shaded and its end is a line labelled with its result code (green for
    SUCCEEDED, red otherwise).
    """
    for g in metrics.run.goals or []:
        color = 'g' if g['code'] == 'SUCCEEDED' else 'r'
        ax.axvspan(g['accepted_s'], g['end_s'], color=color, alpha=0.05)
        ax.axvline(g['end_s'], color=color, lw=0.8, ls=':')
        ax.annotate(g['code'], (g['end_s'], 1.0), xycoords=('data', 'axes fraction'),
                    rotation=90, va='top', ha='right', fontsize=7, color=color)


def _plot_error(metrics: Metrics, path: Path, orientation: bool) -> Path:
    """x, y, z of ep (m) or eo (rad) of ``metrics.error`` and its norm (black) vs time.

    With ``orientation`` also the angle of ``R_act^T R_des`` (rad) when it is known.
    """
    fig, ax = plt.subplots(figsize=(8, 4))
    err = metrics.error
    name, unit, what = ('eo', 'rad', 'Orientation') if orientation else ('ep', 'm', 'Position')
    if err is not None:
        s = _thin(len(err.t))
        e = (err.eo if orientation else err.ep)[s]
        for k, axis in enumerate('xyz'):
            ax.plot(err.t[s], e[:, k], label=f'{name}_{axis}')
        ax.plot(err.t[s], np.linalg.norm(e, axis=1), 'k', label=f'|{name}|')
        if orientation and np.any(np.isfinite(err.angle)):
            ax.plot(err.t[s], err.angle[s], 'k--', label='angle(R_act^T R_des)')
        ax.set_title(f'{what} error ({err.source})')
    mark_goals(ax, metrics)
    ax.set_xlabel('t (s)')
    ax.set_ylabel(unit)
    ax.grid(True)
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def plot_position_error(metrics: Metrics, path: Path) -> Path:
    """Position error ``ep = p_des - p_act`` (m, base axes) and its norm (report fig. 5)."""
    return _plot_error(metrics, path, orientation=False)


def plot_orientation_error(metrics: Metrics, path: Path) -> Path:
    """Orientation error eo (rad, Siciliano, base axes), |eo| and angle of R_act^T R_des."""
    return _plot_error(metrics, path, orientation=True)


def plot_joints(data: BagData, model: str, pos_path: Path, vel_path: Path) -> list[Path]:
    """Joint positions (rad) and velocities (rad/s: joint_states and commands, with limits)."""
    js, cmd = data.joint_states, data.commands
    fig, ax = plt.subplots(figsize=(8, 4))
    if js is not None:
        s = _thin(len(js.t_stamp))
        for j in range(6):
            ax.plot(js.t_stamp[s], js.q[s, j], label=JOINT_NAMES[j])
    ax.set_xlabel('t (s)')
    ax.set_ylabel('q (rad)')
    ax.set_title('Joint positions (joint_states)')
    ax.grid(True)
    ax.legend(fontsize=7, ncol=2)
    out = [save_figure(fig, pos_path)]
    fig, ax = plt.subplots(figsize=(8, 4))
    colors = plt.rcParams['axes.prop_cycle'].by_key()['color']
    if js is not None and np.any(np.isfinite(js.qd)):
        s = _thin(len(js.t_stamp))
        for j in range(6):
            ax.plot(js.t_stamp[s], js.qd[s, j], color=colors[j], label=JOINT_NAMES[j])
    if cmd is not None:
        s = _thin(len(cmd.t_log))
        for j in range(6):
            ax.plot(cmd.t_log[s], cmd.qd[s, j], ':', color=colors[j])
    qd_max = get_model(model).velocity_limits
    for lim in sorted(set(qd_max.tolist())):
        ax.axhline(lim, color='grey', lw=0.8)
        ax.axhline(-lim, color='grey', lw=0.8)
    ax.set_xlabel('t (s)')
    ax.set_ylabel('q_dot (rad/s)')
    ax.set_title('Joint velocities: joint_states (solid), commands (dotted), limits (grey)')
    ax.grid(True)
    ax.legend(fontsize=7, ncol=2)
    out.append(save_figure(fig, vel_path))
    return out


def plot_path_3d(metrics: Metrics, data: BagData, path: Path) -> Path:
    """The 3D tool path: planned_path, desired and actual (m, base frame)."""
    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_subplot(projection='3d')
    if data.planned_path is not None:
        pp = data.planned_path.p
        ax.plot(pp[:, 0], pp[:, 1], pp[:, 2], 'o', ms=2, label='planned_path')
    for track, label, style in _tracks(metrics):
        s = _thin(len(track.t))
        ax.plot(track.p[s, 0], track.p[s, 1], track.p[s, 2], style, label=label)
    plan, desired = metrics.plan, metrics.desired
    if plan is not None:
        targets = np.array([p.target for p in plan.primitives])
        ax.plot(targets[:, 0], targets[:, 1], targets[:, 2], 'kv', ms=6, label='waypoints')
        for p, xyz in zip(plan.primitives, targets):
            ax.text(xyz[0], xyz[1], xyz[2], f' {p.index}', fontsize=8)
        if desired is not None:
            for k, b in enumerate(plan.blends):
                sel = (desired.t >= b.t_start) & (desired.t <= b.t_end)
                ax.plot(desired.p[sel, 0], desired.p[sel, 1], desired.p[sel, 2], 'm-', lw=3,
                        alpha=0.6, label='blend zones' if k == 0 else None)
    ax.set_xlabel('x (m)')
    ax.set_ylabel('y (m)')
    ax.set_zlabel('z (m)')
    ax.set_title('Tool path in the base frame')
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def plot_tcp_speed(metrics: Metrics, data: BagData, path: Path) -> Path:
    """TCP speed (m/s): desired (desired_twist), actual (from FK), and each primitive's limit."""
    fig, ax = plt.subplots(figsize=(8, 4))
    tw = data.desired_twist
    if tw is not None and len(tw.t_stamp):
        s = _thin(len(tw.t_stamp))
        ax.plot(tw.t_stamp[s], np.linalg.norm(tw.linear[s], axis=1), '--',
                label='desired (desired_twist)')
    if metrics.fk is not None:
        t_v, v = tcp_speed(metrics.fk.t, metrics.fk.p)
        s = _thin(len(t_v))
        ax.plot(t_v[s], v[s], '-', lw=0.8, label='actual (FK of joint_states)')
    if metrics.plan is not None:
        label = 'limit'
        for p in metrics.plan.primitives:
            if p.linear_speed_limit is not None:
                ax.hlines(p.linear_speed_limit, p.t_start, p.t_end, colors='r', label=label)
                label = '_nolegend_'
            ax.axvline(p.t_start, color='0.85', lw=0.8)
        for b in metrics.plan.blends:
            ax.axvspan(b.t_start, b.t_end, color='m', alpha=0.1)
    mark_goals(ax, metrics)
    ax.set_xlabel('t (s)')
    ax.set_ylabel('m/s')
    ax.set_title('TCP speed against its limit (primitives: grey lines, blends: shaded)')
    ax.grid(True)
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def plot_latency(metrics: Metrics, path: Path) -> Path:
    """Histogram of command latency (ms): command log time - latest joint_states stamp."""
    fig, ax = plt.subplots(figsize=(7, 4))
    if len(metrics.latency):
        ax.hist(metrics.latency * 1e3, bins=60)
    ax.set_xlabel('latency (ms)')
    ax.set_ylabel('commands')
    ax.set_title('Command latency: command arrival - stamp of latest joint_states')
    ax.grid(True)
    return save_figure(fig, path)


def plot_sigma_min(metrics: Metrics, data: BagData, path: Path) -> Path:
    """Smallest singular value of the geometric Jacobian along the run."""
    fig, ax = plt.subplots(figsize=(8, 3))
    if len(metrics.sigma_min) and data.joint_states is not None:
        s = _thin(len(metrics.sigma_min))
        ax.plot(data.joint_states.t_stamp[s], metrics.sigma_min[s])
    ax.set_xlabel('t (s)')
    ax.set_ylabel('sigma_min(J)')
    ax.set_title('Distance to singularity: smallest singular value of J_base')
    ax.grid(True)
    return save_figure(fig, path)


def make_all_plots(metrics: Metrics, data: BagData, out_dir: Path,
                   model: str = 'report') -> dict[str, Path]:
    """Write every figure into ``out_dir``; return them by name."""
    out_dir.mkdir(parents=True, exist_ok=True)
    figs = {
        'position': plot_position(metrics, out_dir / 'position.png'),
        'orientation_rpy': plot_orientation(metrics, out_dir / 'orientation_rpy.png'),
        'position_error': plot_position_error(metrics, out_dir / 'position_error.png'),
        'orientation_error': plot_orientation_error(metrics, out_dir / 'orientation_error.png'),
    }
    figs['joint_positions'], figs['joint_velocities'] = plot_joints(
        data, model, out_dir / 'joint_positions.png', out_dir / 'joint_velocities.png')
    figs['path_3d'] = plot_path_3d(metrics, data, out_dir / 'path_3d.png')
    figs['tcp_speed'] = plot_tcp_speed(metrics, data, out_dir / 'tcp_speed.png')
    figs['latency'] = plot_latency(metrics, out_dir / 'latency_histogram.png')
    figs['sigma_min'] = plot_sigma_min(metrics, data, out_dir / 'sigma_min.png')
    return figs
