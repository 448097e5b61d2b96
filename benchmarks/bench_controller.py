"""Benchmarks of the ur10_controller core (run: python benchmarks/bench_controller.py).

Targets (issue): "Controller compute per cycle (FK + Jacobian + law) <= 50 us median; the
offline simulation of a 10 s experiment at 500 Hz in <= 1 s". Measured side by side in one
run: the batches of every per-call benchmark are interleaved round by round, so a load spike
on the shared 2-core machine hits them all alike. Prints a table and writes
benchmarks/results/controller.json. Never assert on these numbers in tests.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
import os
from pathlib import Path
import statistics
import sys
import time
from typing import Any

# bench_common: benchmarks/, the folder of this script
from bench_common import batch_stats_us, environment, print_table, write_results
import numpy as np

from ur10_bringup.offline import simulate
from ur10_bringup.scenario import load_scenario
from ur10_controller import ControllerConfig, pose_control_law, PoseController
from ur10_kinematics import (
    forward_kinematics,
    forward_kinematics_and_jacobian,
    geometric_jacobian,
    rotation_from_axis_angle,
)

ROOT = Path(__file__).resolve().parent.parent
RESULTS = Path(__file__).resolve().parent / 'results' / 'controller.json'
SCENARIO = ROOT / 'ur10_ws/src/ur10_bringup/config/scenarios/report_4_3.yaml'
CYCLE_TARGET_US = 50.0
OFFLINE_TARGET_S = 1.0


def inputs(rng: np.random.Generator, k: int, singular: bool) -> list[tuple[Any, ...]]:
    """k (q, p_des, R_des, v_des, w_des) tuples a few mm / mrad from the actual pose."""
    out = []
    while len(out) < k:
        q = rng.uniform(-np.pi, np.pi, 6)
        if singular:
            q[4] = rng.uniform(-1e-3, 1e-3)  # wrist singularity: the damped (SVD) branch
        elif np.linalg.svd(geometric_jacobian(q), compute_uv=False)[-1] < 0.08:
            continue
        T = forward_kinematics(q)
        axis = rng.normal(size=3)
        R_des = rotation_from_axis_angle(axis / np.linalg.norm(axis), 0.01) @ T[:3, :3]
        out.append((q, T[:3, 3] + rng.uniform(-5e-3, 5e-3, 3), R_des,
                    rng.uniform(-0.02, 0.02, 3), rng.uniform(-0.02, 0.02, 3)))
    return out


def summarize(samples: list[float], **extra: Any) -> dict[str, Any]:
    return {**batch_stats_us(samples), 'batches': len(samples), **extra}


def interleaved(benches: dict[str, tuple[Callable[[int], None], int]],
                rounds: int) -> dict[str, dict[str, Any]]:
    """Per-call time (us) of each benchmark: `rounds` rounds, one batch of each per round."""
    for fn, inner in benches.values():  # warm-up
        fn(min(inner, 200))
    samples: dict[str, list[float]] = {name: [] for name in benches}
    names = list(benches)
    for r in range(rounds):
        for name in names[r % len(names):] + names[:r % len(names)]:
            fn, inner = benches[name]
            t0 = time.perf_counter()
            fn(inner)
            samples[name].append((time.perf_counter() - t0) / inner * 1e6)
    return {name: summarize(samples[name], inner=benches[name][1]) for name in names}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='fewer repeats (smoke run)')
    args = parser.parse_args()
    rounds = 10 if args.quick else 40
    sim_runs = 2 if args.quick else 5
    rng = np.random.default_rng(52)
    config = ControllerConfig.create(Kp=0.5, Ko=1.0)
    regular = inputs(rng, 256, singular=False)
    singular = inputs(rng, 256, singular=True)
    kq = len(regular)

    def fk_jac(n: int) -> None:
        for i in range(n):
            forward_kinematics_and_jacobian(regular[i % kq][0])

    def law(n: int) -> None:
        for i in range(n):
            pose_control_law(*regular[i % kq], config)

    def law_singular(n: int) -> None:
        for i in range(n):
            pose_control_law(*singular[i % kq], config)

    controller = PoseController(config, desired_timeout=0.1)
    T_des = np.eye(4)
    q0, p0, R0, v0, w0 = regular[0]
    T_des[:3, :3], T_des[:3, 3] = R0, p0
    twist = np.concatenate((v0, w0))
    clock = [0.0]

    def update(n: int) -> None:
        # As controller_node runs it: a fresh desired sample (stamped) and joint states
        # 2 ms later, so the stamp extrapolation is on.
        t = clock[0]
        for i in range(n):
            if i % 2 == 0:
                controller.set_desired(t, T_des, twist, stamp=t)
            controller.update(t + 0.001, q0 + 1e-4 * (i % 7), stamp=t + 0.002)
            t += 0.002
        clock[0] = t

    def update_only(n: int) -> None:
        controller.set_desired(clock[0], T_des, twist, stamp=clock[0])
        for i in range(n):
            controller.update(clock[0] + 0.001, q0 + 1e-4 * (i % 7), stamp=clock[0] + 0.002)

    per_call = interleaved({
        'fk_and_jacobian_single': (fk_jac, 2000),
        'pose_control_law_regular': (law, 1000),
        'pose_control_law_near_singularity': (law_singular, 1000),
        'pose_controller_update': (update_only, 1000),
        'pose_controller_set_desired_plus_update': (update, 1000),
    }, rounds)

    scenario = load_scenario(SCENARIO)
    sim_s = []
    steps = 0
    simulate(scenario, total_time=1.0)  # warm-up
    for _ in range(sim_runs):
        t0 = time.perf_counter()
        res = simulate(scenario, total_time=10.0)
        sim_s.append(time.perf_counter() - t0)
        steps = res.t.size
    sim = {'median_s': statistics.median(sim_s), 'min_s': min(sim_s), 'max_s': max(sim_s),
           'runs': sim_runs, 'simulated_s': 10.0, 'rate_hz': scenario.sim.rate_hz, 'steps': steps,
           'per_step_us': statistics.median(sim_s) / steps * 1e6}

    law_us = per_call['pose_control_law_regular']['median_us']
    summary = {
        'cycle_target_us': CYCLE_TARGET_US,
        'pose_control_law_meets_target': law_us <= CYCLE_TARGET_US,
        'offline_target_s': OFFLINE_TARGET_S,
        'offline_meets_target': sim['median_s'] <= OFFLINE_TARGET_S,
        'fk_jacobian_share_of_law': per_call['fk_and_jacobian_single']['median_us'] / law_us,
        'real_time_factor_offline': 10.0 / sim['median_s'],
    }
    env = environment(args.quick)

    print_table('benchmark (per call)', per_call, 2)
    print(f'{"offline simulate(report_4_3, 10 s, 500 Hz)":42s} {sim["median_s"]:9.3f}s '
          f'{sim["min_s"]:9.3f}s {sim["max_s"]:9.3f}s  (median, min, max of {sim_runs}; '
          f'{sim["per_step_us"]:.1f} us/step)')
    ok = {True: 'met', False: 'MISSED'}
    print(f'\ncontrol cycle (FK + Jacobian + eq 52): {law_us:.1f} us (target <= '
          f'{CYCLE_TARGET_US:.0f} us: {ok[summary["pose_control_law_meets_target"]]}); '
          f'FK + J alone {100 * summary["fk_jacobian_share_of_law"]:.0f}% of it')
    print(f'PoseController.update (the law plus input checks and the stamp extrapolation; no '
          f'target of its own): {per_call["pose_controller_update"]["median_us"]:.1f} us')
    print(f'offline 10 s at 500 Hz: {sim["median_s"]:.3f} s (target <= {OFFLINE_TARGET_S} s: '
          f'{ok[summary["offline_meets_target"]]}), {summary["real_time_factor_offline"]:.1f}x '
          'real time')
    print(f'load average {env["load_average_1_5_15min"]} on {os.cpu_count()} cores, '
          f'numpy {np.__version__}')

    write_results(RESULTS, {'environment': env, 'results': per_call, 'offline': sim,
                            'summary': summary})
    return 0


if __name__ == '__main__':
    sys.exit(main())
