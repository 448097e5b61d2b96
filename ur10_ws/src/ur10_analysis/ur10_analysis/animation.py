"""Stick-figure animation of the arm following the desired and actual paths (ROS-free).

For a user without RViz: the arm (base, the six DH frame origins of
:func:`ur10_kinematics.link_transforms` and the tool point) drawn at up to ``max_frames``
instants of joint_states, with the desired path and the trace of the actual tool point.
Written as MP4 when ffmpeg is on PATH and asked for, else as GIF (pillow).
"""

from __future__ import annotations

from pathlib import Path
import shutil
from typing import Any

import matplotlib

matplotlib.use('Agg')
from matplotlib import animation as mpl_animation  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from ur10_analysis.metrics import PoseTrack  # noqa: E402
from ur10_kinematics import forward_kinematics, link_transforms  # noqa: E402

Array = NDArray[np.float64]


def arm_points(q: Array, model: str = 'report') -> Array:
    """(N, 8, 3) points of the stick figure: base origin, 6 DH frame origins, tool point (m)."""
    qa = np.asarray(q, dtype=np.float64).reshape(-1, 6)
    links = link_transforms(qa, model).reshape(-1, 6, 4, 4)[:, :, :3, 3]
    tool = forward_kinematics(qa, model).reshape(-1, 4, 4)[:, :3, 3]
    return np.concatenate([np.zeros((len(qa), 1, 3)), links, tool[:, None, :]], axis=1)


def write_animation(t: Array, q: Array, path: str | Path, model: str = 'report',
                    desired: PoseTrack | None = None, max_frames: int = 100, fps: int = 10,
                    dpi: int = 60, use_mp4: bool = False) -> Path:
    """Render the arm following its path.

    Args:
        t: (N,) joint_states times, s.
        q: (N, 6) joint angles, rad, in ``model``'s convention.
        path: output file; its suffix is replaced by .gif or .mp4.
        model: kinematic preset.
        desired: the desired poses, drawn as a dashed path.
        max_frames: frames rendered (instants evenly spread over the run).
        fps: frames per second of the output.
        dpi: resolution.
        use_mp4: write MP4 when ffmpeg exists.

    Returns:
        The file written.
    """
    n = len(t)
    idx = np.unique(np.linspace(0, n - 1, min(max_frames, n)).round().astype(int))
    pts = arm_points(q[idx], model)
    tool_all = forward_kinematics(q[::max(1, n // 400)], model).reshape(-1, 4, 4)[:, :3, 3]
    fig = plt.figure(figsize=(5, 5))
    ax = fig.add_subplot(projection='3d')
    every = np.concatenate([pts.reshape(-1, 3), tool_all])
    if desired is not None and len(desired.p):
        p_des = desired.p[::max(1, len(desired.p) // 400)]  # a few hundred points draw fast
        every = np.concatenate([every, p_des])
        ax.plot(p_des[:, 0], p_des[:, 1], p_des[:, 2], 'g--', lw=1, label='desired path')
    lo, hi = every.min(axis=0), every.max(axis=0)
    centre, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, 0.1)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(max(0.0, centre[2] - half) if lo[2] >= 0 else centre[2] - half,
                centre[2] + half)
    ax.set_xlabel('x (m)')
    ax.set_ylabel('y (m)')
    ax.set_zlabel('z (m)')
    (arm_line,) = ax.plot([], [], [], 'o-', color='tab:blue', lw=3, ms=4, label='arm')
    (trace,) = ax.plot([], [], [], '-', color='tab:red', lw=1.5, label='actual tool path')
    title = ax.set_title('')
    ax.legend(loc='upper left', fontsize=7)
    trace_pts = pts[:, -1, :]

    def update(k: int) -> tuple[Any, ...]:
        p = pts[k]
        arm_line.set_data_3d(p[:, 0], p[:, 1], p[:, 2])
        trace.set_data_3d(trace_pts[:k + 1, 0], trace_pts[:k + 1, 1], trace_pts[:k + 1, 2])
        title.set_text(f't = {t[idx[k]]:.2f} s')
        return arm_line, trace, title

    anim = mpl_animation.FuncAnimation(fig, update, frames=len(idx), blit=False)
    out = Path(path)
    if use_mp4 and shutil.which('ffmpeg'):
        out = out.with_suffix('.mp4')
        anim.save(out, writer=mpl_animation.FFMpegWriter(fps=fps), dpi=dpi)
    else:
        out = out.with_suffix('.gif')
        anim.save(out, writer=mpl_animation.PillowWriter(fps=fps), dpi=dpi)
    plt.close(fig)
    return out
