"""Benchmark of the whole node graph at 500 Hz with recording: executors side by side.

Runs the report's section 4.3 scenario through ``run_graph.sh`` (recorder, sim, controller,
planner as real processes) once per executor and configuration, analyses each bag with
ur10_analysis, and prints / writes (benchmarks/results/graph.json):

* joint states answered by exactly one command (exact: controller_state carries the stamp
  of the joint state it answers) and the answer latency p50 / p99 / max (recorder receive time of
  the answer minus the joint state's stamp);
* tracking error during the motion (desired pose interpolated at the joint-state stamps vs
  forward kinematics of the joint states) and at the end;
* joint_states rate and the largest gap; messages per topic;
* CPU seconds used by all the graph's processes together (getrusage of the children).

Usage (inside the project environment: ``. scripts/env.sh && ur10_env``)::

    python benchmarks/bench_graph.py [--runs N] [--settle-time S]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import resource
import sys
import tempfile
import time

from graph_run import run_script  # benchmarks/, the script's folder

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def run_once(executor: str, nice: bool, settle: float, work: Path, index: int) -> dict:
    """Run the graph once and return its metrics."""
    from ur10_analysis.bag_reader import read_bag
    from ur10_analysis.metrics import compute_metrics

    out = work / f'{executor}-{"nice" if nice else "plain"}-{index}'
    env = dict(os.environ, UR10_EXECUTOR=executor,
               ROS_DOMAIN_ID=str(120 + (os.getpid() + index) % 60),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    if not nice:
        env['UR10_NICE'] = ''
    script = ROOT / 'ur10_ws/install/ur10_bringup/lib/ur10_bringup/run_graph.sh'
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = run_script([str(script), '--scenario', 'report_4_3', '--output-dir', str(out),
                       '--settle-time', str(settle)], env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        return {'error': proc.stderr[-2000:]}
    m = compute_metrics(read_bag(out / 'bag')).values
    ans = m.get('joint_states_answered', {})
    fk = m.get('tracking_error_fk', {})
    return {
        'executor': executor, 'nice': nice, 'wall_s': wall,
        'cpu_s': (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime),
        'answered_exactly_one': ans.get('exactly_one'), 'missing': ans.get('missing'),
        'latency_ms': ans.get('latency_ms'),
        'max_position_error_m': fk.get('position_m', {}).get('max'),
        'final_position_error_m': fk.get('position_m', {}).get('final'),
        'max_orientation_error_rad': fk.get('orientation_eo_rad', {}).get('max'),
        'joint_states_rate_hz': m['joint_states_timing']['stamp']['rate_hz'],
        'joint_states_max_interval_ms': m['joint_states_timing']['stamp']['max_interval_ms'],
        'counts': {k: v['count'] for k, v in m['topics'].items()},
    }


def main() -> int:
    """Run the benchmark; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=2, help='runs per configuration')
    parser.add_argument('--settle-time', type=float, default=2.0)
    args = parser.parse_args()
    configs = [('events', True), ('single', True), ('events', False), ('single', False)]
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.runs):
            for executor, nice in configs:  # interleaved, so that load changes hit all alike
                r = run_once(executor, nice, args.settle_time, Path(tmp), i)
                results.append(r)
                if 'error' in r:
                    print(f'{executor} nice={nice}: FAILED {r["error"]}', flush=True)
                    continue
                lat = r['latency_ms'] or {}
                nan = float('nan')
                print(f"{executor:6s} nice={str(nice):5s} answered "
                      f"{r['answered_exactly_one']:.4f} latency p50 {lat.get('p50', nan):.2f} "
                      f"p99 {lat.get('p99', nan):.2f} max {lat.get('max', nan):.1f} ms  "
                      f"max|ep| {r['max_position_error_m'] * 1e3:.3f} mm  max|eo| "
                      f"{r['max_orientation_error_rad'] * 1e3:.3f} mrad  cpu {r['cpu_s']:.1f} s"
                      f" / wall {r['wall_s']:.1f} s", flush=True)
    out = HERE / 'results'
    out.mkdir(exist_ok=True)
    env = {'load_average': os.getloadavg(), 'cpus': os.cpu_count()}
    (out / 'graph.json').write_text(json.dumps({'environment': env, 'runs': results}, indent=2))
    print(f'wrote {out / "graph.json"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
