"""Benchmark of the planner core: vectorized sampling and the node timer's scalar sample.

Targets (issue): 100,000 vectorized samples <= 50 ms; one scalar sample <= 20 us median.
Also times the whole per-tick work of planner_node (sample + PoseStamped + TwistStamped
conversion) when rclpy is available. Prints medians and writes benchmarks/results/planner.json.
Run: ``cd /work/main && . scripts/env.sh && ur10_env && python benchmarks/bench_planner.py``.
"""

from __future__ import annotations

import json
from pathlib import Path
import platform
import time

import numpy as np

from ur10_planner import CartesianPlan, CartesianSegment
from ur10_planner.report_case import report_poses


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
