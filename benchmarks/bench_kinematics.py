"""Benchmarks of the ur10_kinematics core (run: python benchmarks/bench_kinematics.py).

Targets (issue): FK + Jacobian of one configuration <= 10 us median; vectorized FK + Jacobian
<= 0.5 us per configuration on 100,000 configurations. Prints a table and writes
benchmarks/results/kinematics.json. Medians of many repeats after a warm-up; the machine is
shared, so read the numbers as indicative (never assert on them in tests).
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
import statistics
import sys
import time

# bench_common: benchmarks/, the folder of this script
from bench_common import batch_stats_us, environment, print_table, write_results
import numpy as np

from ur10_kinematics import (
    closest_inverse_kinematics,
    closest_inverse_kinematics_along,
    forward_kinematics,
    forward_kinematics_and_jacobian,
    generic_forward_kinematics_and_jacobian,
    geometric_jacobian,
    inverse_kinematics,
    solve_inverse_differential,
)
from ur10_kinematics.forward import _ur_tool_and_jacobian
from ur10_kinematics.model import REPORT_MODEL
from ur10_kinematics.validation import as_joint_array

RESULTS = Path(__file__).resolve().parent / 'results' / 'kinematics.json'


def per_call_us(fn, args_list, repeats: int, inner: int) -> dict[str, float]:
    """Median / p10 / p90 of the per-call time (us) over `repeats` batches of `inner` calls."""
    k = len(args_list)
    for i in range(min(inner, 200)):  # warm-up
        fn(*args_list[i % k])
    samples = []
    for r in range(repeats):
        t0 = time.perf_counter()
        for i in range(inner):
            fn(*args_list[(r * inner + i) % k])
        samples.append((time.perf_counter() - t0) / inner * 1e6)
    return {**batch_stats_us(samples), 'repeats': repeats, 'inner': inner}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='fewer repeats (smoke run)')
    args = parser.parse_args()
    rep = 15 if args.quick else 60
    rng = np.random.default_rng(7)
    Q = [(q,) for q in rng.uniform(-np.pi, np.pi, size=(256, 6))]
    results: dict[str, dict[str, float]] = {}

    results['fk_and_jacobian_single'] = per_call_us(forward_kinematics_and_jacobian, Q, rep, 2000)
    results['fk_plus_jacobian_two_calls'] = per_call_us(
        lambda q: (forward_kinematics(q), geometric_jacobian(q)), Q, rep, 1000)
    results['generic_dh_chain_single'] = per_call_us(generic_forward_kinematics_and_jacobian, Q,
                                                     rep, 500)

    # Validation vs math of the single-config fast path: the closed-form arithmetic alone
    # (floats in, tuple out), the input check alone, and the array wrapping is the rest.
    g = REPORT_MODEL.ur_geometry
    o = REPORT_MODEL.q_offset_to_ur

    def math_only(q: np.ndarray) -> tuple[float, ...]:
        qs = q.tolist()
        q1, q2, q3, q4, q5, q6 = (qs[i] + o[i] for i in range(6))
        q23 = q2 + q3
        angles = (q1, q2, q23, q23 + q4, q5, q6)
        return _ur_tool_and_jacobian([math.cos(a) for a in angles],
                                     [math.sin(a) for a in angles], g)

    def fast_path_check(q: np.ndarray) -> bool:
        return type(q) is np.ndarray and q.shape == (6,) and all(map(math.isfinite, q.tolist()))

    results['single_math_only'] = per_call_us(math_only, Q, rep, 2000)
    results['single_fast_path_check'] = per_call_us(fast_path_check, Q, rep, 5000)
    results['single_full_validation_as_joint_array'] = per_call_us(as_joint_array, Q, rep, 5000)

    # Vectorized: 100,000 configurations per call.
    n = 100_000
    Q_big = rng.uniform(-np.pi, np.pi, size=(n, 6))
    forward_kinematics_and_jacobian(Q_big)
    samples = []
    for _ in range(5 if args.quick else 15):
        t0 = time.perf_counter()
        forward_kinematics_and_jacobian(Q_big)
        samples.append((time.perf_counter() - t0) / n * 1e6)
    results['fk_and_jacobian_vectorized_100k'] = {
        'median_us': statistics.median(samples), 'p10_us': min(samples),
        'p90_us': sorted(samples)[int(0.9 * (len(samples) - 1))], 'repeats': len(samples),
        'inner': n}

    # The same 100,000 in blocks of 8192 (temporaries stay in cache): shows what blocking
    # inside the vectorized path would gain.
    samples = []
    for _ in range(5 if args.quick else 15):
        t0 = time.perf_counter()
        for i in range(0, n, 8192):
            forward_kinematics_and_jacobian(Q_big[i:i + 8192])
        samples.append((time.perf_counter() - t0) / n * 1e6)
    results['fk_and_jacobian_vectorized_100k_in_8192_blocks'] = {
        'median_us': statistics.median(samples), 'p10_us': min(samples),
        'p90_us': sorted(samples)[int(0.9 * (len(samples) - 1))], 'repeats': len(samples),
        'inner': n}

    # Of which the closed-form arithmetic on (6, N) arrays (no validation, no output packing).
    qu = (Q_big + np.asarray(o)).T
    ang = np.empty((6, n))
    ang[[0, 1, 4, 5]] = qu[[0, 1, 4, 5]]
    ang[2] = qu[1] + qu[2]
    ang[3] = ang[2] + qu[3]
    samples = []
    for _ in range(5 if args.quick else 15):
        t0 = time.perf_counter()
        _ur_tool_and_jacobian(np.cos(ang), np.sin(ang), g)
        samples.append((time.perf_counter() - t0) / n * 1e6)
    results['vectorized_100k_math_only'] = {
        'median_us': statistics.median(samples), 'p10_us': min(samples),
        'p90_us': sorted(samples)[int(0.9 * (len(samples) - 1))], 'repeats': len(samples),
        'inner': n}

    poses = [(forward_kinematics(q[0]),) for q in Q[:64]]
    results['inverse_kinematics_per_pose'] = per_call_us(inverse_kinematics, poses, rep, 100)
    # The planner's goal check: IK along a straight path of 51 poses, each from the last.
    q_a = np.array([0.3, -0.8, 1.2, -0.5, 1.0, 0.2])
    path = forward_kinematics(q_a + np.linspace(0.0, 1.0, 51)[:, None] * 0.4)

    def one_at_a_time(T_path: np.ndarray) -> np.ndarray:
        q = q_a
        for T in T_path:
            q = closest_inverse_kinematics(T, q)
        return q

    results['ik_along_path_51_poses_one_at_a_time'] = per_call_us(one_at_a_time, [(path,)],
                                                                  rep, 3)
    results['ik_along_path_51_poses_batched'] = per_call_us(
        closest_inverse_kinematics_along, [(path, q_a)], rep, 10)
    Js = [(geometric_jacobian(q[0]), rng.normal(size=6)) for q in Q[:64]]
    results['solve_inverse_differential_per_call'] = per_call_us(solve_inverse_differential, Js,
                                                                 rep, 500)

    single = results['fk_and_jacobian_single']['median_us']
    generic = results['generic_dh_chain_single']['median_us']
    vec = results['fk_and_jacobian_vectorized_100k']['median_us']
    summary = {
        'closed_form_speedup_vs_generic_dh': generic / single,
        'single_target_us': 10.0, 'single_meets_target': single <= 10.0,
        'vectorized_target_us': 0.5, 'vectorized_meets_target': vec <= 0.5,
        'math_share_of_single': results['single_math_only']['median_us'] / single,
        'check_share_of_single': results['single_fast_path_check']['median_us'] / single,
        'ik_along_path_batched_speedup': (
            results['ik_along_path_51_poses_one_at_a_time']['median_us']
            / results['ik_along_path_51_poses_batched']['median_us']),
    }
    env = environment(args.quick)

    print_table('benchmark', results, 3)
    print(f'\nclosed form vs generic DH chain (single): {single:.2f} us vs {generic:.2f} us '
          f'-> {generic / single:.1f}x faster')
    print(f'single FK+J: {single:.2f} us (target <= 10 us: '
          f'{"met" if summary["single_meets_target"] else "MISSED"}); of which closed-form math '
          f'{100 * summary["math_share_of_single"]:.0f}%, fast-path input check '
          f'{100 * summary["check_share_of_single"]:.0f}%, the rest array creation/dispatch')
    print(f'vectorized FK+J: {vec:.3f} us/config on {n} configs (target <= 0.5 us: '
          f'{"met" if summary["vectorized_meets_target"] else "MISSED"})')
    print(f'  of which closed-form math on arrays: '
          f'{results["vectorized_100k_math_only"]["median_us"]:.3f} us/config, the rest is '
          'validation, angle set-up and packing into (N, 4, 4) / (N, 6, 6)')
    print(f"IK along a 51-pose path (the planner's goal check): "
          f'{results["ik_along_path_51_poses_batched"]["median_us"] / 1e3:.2f} ms batched vs '
          f'{results["ik_along_path_51_poses_one_at_a_time"]["median_us"] / 1e3:.2f} ms one '
          f'pose at a time -> {summary["ik_along_path_batched_speedup"]:.1f}x')
    print(f'load average {env["load_average_1_5_15min"]} on {os.cpu_count()} cores')
    print(f'numpy {np.__version__}, OPENBLAS_CORETYPE '
          f'{"set to " + env["OPENBLAS_CORETYPE"] if env["OPENBLAS_CORETYPE_set"] else "not set"}')

    write_results(RESULTS, {'environment': env, 'results': results, 'summary': summary})
    return 0


if __name__ == '__main__':
    sys.exit(main())
