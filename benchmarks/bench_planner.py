"""Benchmark of the planner core: vectorized sampling, the node timer's scalar sample, and
planning a motion program.

Targets (issue): 100,000 vectorized samples <= 50 ms; one scalar sample <= 20 us median.
Also times the whole per-tick work of planner_node (sample + PoseStamped + TwistStamped
conversion) when rclpy is available, and planning a 20-waypoint blended program (lin and circ
motions, every waypoint blended: geometry, IK along the path, joint-limit stretching, timing
table) against the machine yardstick (forward kinematics + Jacobian of one configuration), so
that the figure can be compared across machines. Prints medians and writes
benchmarks/results/planner.json.
Run: ``cd /work/main && . scripts/env.sh && ur10_env && python benchmarks/bench_planner.py``.
"""

from __future__ import annotations

import json
from pathlib import Path
import platform
import time

from bench_common import yardstick_us  # benchmarks/, the folder of this script
import numpy as np

from ur10_planner import CartesianPlan, CartesianSegment
from ur10_planner.config import build_planner_settings
from ur10_planner.planning import plan_program
from ur10_planner.program import parse_program
from ur10_planner.report_case import report_poses

Q_HOME = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
"""Start joints of the program (UR convention, rad): tool down at about (-0.69, -0.16, 0.65)."""


def blended_program(waypoints: int = 20) -> str:
    """A program of ``waypoints`` motions round an ellipse-like loop, every corner blended.

    Lins along a 16-gon in a horizontal plane with every fifth motion a circ through a point
    off the polygon, each blending 0.02 m into the next; the last one stops.
    """
    lines = ['defaults: {max_linear_speed: 0.25, max_linear_acceleration: 1.0}', 'motions:',
             '  - {type: lin, position: [-0.60, -0.30, 0.50], '
             'orientation_xyzw: [0.70710678, 0.70710678, 0.0, 0.0], blend_radius: 0.02}']
    center = np.array([-0.75, -0.15, 0.50])
    for k in range(1, waypoints):
        a = 2 * np.pi * k / 16 + np.pi / 4
        p = center + [0.21 * np.cos(a), 0.21 * np.sin(a), 0.0]
        blend = ', blend_radius: 0.02' if k < waypoints - 1 else ''
        if k % 5 == 0:
            am = a - np.pi / 32
            m = center + [0.23 * np.cos(am), 0.23 * np.sin(am), 0.0]
            lines.append(f'  - {{type: circ, interim_position: {np.round(m, 6).tolist()}, '
                         f'position: {np.round(p, 6).tolist()}{blend}}}')
        else:
            lines.append(f'  - {{type: lin, position: {np.round(p, 6).tolist()}{blend}}}')
    return '\n'.join(lines) + '\n'


def median_time(fn, repeat: int, number: int = 1) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return float(np.median(times))


def main() -> None:
    T0, T1 = report_poses()
    seg = CartesianSegment(T0, T1, duration=20.0)
    T2 = T1.copy()
    T2[:3, 3] += (0.1, -0.2, 0.0)
    plan = CartesianPlan(T0, [T1, T2, T0], durations=[8.0, 6.0, 6.0])
    rng = np.random.default_rng(0)
    t_sorted = np.linspace(0.0, 20.0, 100_000)
    t_random = rng.uniform(0.0, 20.0, 100_000)
    results: dict[str, float] = {
        'segment_vector_100k_ms': 1e3 * median_time(lambda: seg.sample(t_sorted), 21),
        'plan3_vector_100k_sorted_ms': 1e3 * median_time(lambda: plan.sample(t_sorted), 21),
        'plan3_vector_100k_random_ms': 1e3 * median_time(lambda: plan.sample(t_random), 21),
    }
    scalar_times = rng.uniform(0.0, 20.0, 2000).tolist()
    it = iter(scalar_times * 1000)
    results['segment_scalar_us'] = 1e6 * median_time(lambda: seg.sample(next(it)), 2001)
    results['plan3_scalar_us'] = 1e6 * median_time(lambda: plan.sample(next(it)), 2001)
    results['plan3_scalar_T_and_twist_us'] = 1e6 * median_time(
        lambda: (lambda s: (s.T_base_tool, s.twist))(plan.sample(next(it))), 2001)
    try:
        from builtin_interfaces.msg import Time

        from ur10_ros.ros_node import pose_to_msg, twist_to_msg

        stamp = Time(sec=1, nanosec=2)

        def tick() -> None:
            s = plan.sample(next(it))
            pose_to_msg(s.T_base_tool, stamp, 'base_link')
            twist_to_msg(s.twist, stamp, 'base_link')

        results['node_tick_sample_and_messages_us'] = 1e6 * median_time(tick, 2001)
    except ImportError:
        pass
    program = parse_program(blended_program(20), 'bench_20_waypoints.yaml')
    cfg = build_planner_settings({'model': 'ur'})
    settings = cfg.planning_settings()
    plan = plan_program(program, Q_HOME, settings)
    plan_s = median_time(lambda: plan_program(program, Q_HOME, settings), 7)
    yard = yardstick_us()
    results['program20_plan_ms'] = 1e3 * plan_s
    results['yardstick_fk_jacobian_us'] = yard
    results['program20_plan_over_yardstick'] = plan_s * 1e6 / yard
    results['program20_duration_s'] = plan.duration
    results['program20_blends'] = float(len(plan.blends))
    t_random = rng.uniform(0.0, plan.duration, 100_000)
    results['program20_vector_100k_ms'] = 1e3 * median_time(lambda: plan.sample(t_random), 11)
    it2 = iter(rng.uniform(0.0, plan.duration, 4000).tolist() * 10)
    results['program20_scalar_us'] = 1e6 * median_time(lambda: plan.sample(next(it2)), 2001)
    for key, value in results.items():
        print(f'{key:40s} {value:10.3f}')
    out = Path(__file__).resolve().parent / 'results' / 'planner.json'
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({'machine': platform.platform(), 'python': platform.python_version(),
                               'targets': {'segment_vector_100k_ms': 50.0,
                                           'segment_scalar_us': 20.0},
                               'results': results}, indent=2) + '\n')
    print(f'wrote {out}')


if __name__ == '__main__':
    main()
