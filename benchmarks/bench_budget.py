"""The loop's budget: CPU and messages per control cycle of the 500 Hz graph with recording.

Runs the report's section 4.3 experiment in real time through ``run_graph.sh`` in each design,
interleaved and repeated (``--runs``), idle and, with ``--busy``, with one core kept busy by
another process (``taskset -c 0 python3 -c 'while True: pass'``):

* ``composed``: recorder_node + loop_container (sim, controller, planner in one process);
* ``separate``: recorder_node + sim_node + controller_node + planner_node, one process each;
* ``old`` (with ``--old DIR``): the same experiment through another checkout's installed
  workspace (``DIR/ur10_ws/install``), e.g. the design before the budget, side by side;
* ``composed-lockstep`` / ``separate-lockstep`` (with ``--lockstep``): the deterministic
  mode, whose speed (simulated seconds of the motion per wall second) is reported too.

Per run it prints and writes (benchmarks/results/budget.json):

* CPU seconds per simulated second, for each node process and in total, measured over the
  planned motion (from the planner's 'moving to' to its 'motion done' log line) by sampling
  /proc (so start-up and settling do not count);
* messages per control cycle (per joint state) in the bag, per topic and in total;
* joint states: rate on their stamps, share answered by exactly one command (controller_state
  carries the stamp of the joint state it answers), answer latency p50 / p99 as the recorder
  sees it (its receive time of the answer minus the joint state's stamp) and, where the
  controller reports it, its own (stamp to command sent);
* largest tracking error during the motion and at the end (desired pose interpolated at the
  joint-state stamps against forward kinematics of the joint states);
* CPU per answer of each process (its CPU per simulated second over the joint-state rate),
  in us and as a ratio to the yardstick: the controller_node's (separate) and the
  loop_container's (composed: sim, controller and planner together) are printed.

A machine-speed yardstick is printed next to the figures: the median time of the project's
forward kinematics + Jacobian for one configuration on this machine.

``--cpu-quota C`` runs each graph in a CPU cgroup limited to C cores (CFS quota over 1-2 ms
periods; needs root and the cgroup v1 ``cpu`` controller or cgroup v2): a stand-in for a
slower machine, e.g. ``--cpu-quota 0.9`` gives a 2-core machine about 2.2x slower in total
(not in latency: the group runs at full speed until its quota of each millisecond is used).

Usage (inside the project environment: ``. scripts/env.sh && ur10_env``)::

    python benchmarks/bench_budget.py [--runs N] [--busy] [--old DIR] [--settle-time S]
                                      [--designs composed separate] [--cpu-quota C]
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import re
import statistics
import sys
import tempfile
import time
from typing import Any

from bench_common import yardstick_us  # benchmarks/, the folder of this script
from bench_load import start_busy, stop_busy
from graph_run import CpuMonitor, run_script
import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
INSTALL = ROOT / 'ur10_ws' / 'install'
DOMAIN = 229
"""ROS_DOMAIN_ID of every run of this benchmark (one run at a time)."""
LOG_WALL = re.compile(r'\[(\d+\.\d+)\] \[planner_node\]: (.*)')


def workspace_env(install: Path) -> dict[str, str]:
    """The environment with ``install``'s packages in place of this checkout's."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    keep_ament = [p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
                  if p and '/ur10_ws/install/' not in p]
    keep_py = [p for p in env.get('PYTHONPATH', '').split(os.pathsep)
               if p and '/ur10_ws/install/' not in p]
    pkgs = sorted(p for p in install.iterdir() if (p / 'share').is_dir())
    env['AMENT_PREFIX_PATH'] = os.pathsep.join([str(p) for p in pkgs] + keep_ament)
    sites = [str(s) for p in pkgs for s in p.glob('lib/python3*/site-packages')]
    env['PYTHONPATH'] = os.pathsep.join(sites + keep_py)
    return env


class CpuQuota:
    """A CPU cgroup limited to ``cores`` (CFS periods of 1-2 ms), created and removed by us."""

    def __init__(self, cores: float) -> None:
        """Create the cgroup (cgroup v1 ``cpu`` controller, else cgroup v2)."""
        name = f'ur10_bench_{os.getpid()}'
        period = 1000 if cores >= 1.0 else 2000  # us; the kernel wants a quota >= 1 ms
        quota = int(round(cores * period))
        v1 = Path('/sys/fs/cgroup/cpu')
        if (v1 / 'cpu.cfs_quota_us').exists():
            self.path = v1 / name
            self.path.mkdir()
            (self.path / 'cpu.cfs_period_us').write_text(str(period))
            (self.path / 'cpu.cfs_quota_us').write_text(str(quota))
            self.tasks = self.path / 'tasks'
        else:
            self.path = Path('/sys/fs/cgroup') / name
            self.path.mkdir()
            (self.path / 'cpu.max').write_text(f'{quota} {period}')
            self.tasks = self.path / 'cgroup.procs'

    def wrap(self, cmd: list[str]) -> list[str]:
        """The command, run inside the cgroup (it joins before it execs)."""
        return ['sh', '-c', f'echo $$ > {self.tasks} && exec "$@"', 'sh', *cmd]

    def remove(self) -> None:
        """Remove the cgroup (its processes have ended)."""
        for _ in range(50):
            try:
                self.path.rmdir()
                return
            except OSError:
                time.sleep(0.1)


def motion_window(log: Path) -> tuple[float, float] | None:
    """Wall times (s) of the planner's 'moving to' and 'motion done' log lines."""
    start = end = None
    for line in log.read_text(errors='replace').splitlines():
        m = LOG_WALL.search(line)
        if not m:
            continue
        if start is None and m.group(2).startswith('moving to'):
            start = float(m.group(1))
        elif m.group(2).startswith('motion done'):
            end = float(m.group(1))
    return (start, end) if start is not None and end is not None else None


def controller_latency(bag: Path) -> dict[str, float]:
    """The controller's own answer latency from its last /diagnostics status (ms)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import get_typestore, Stores

    from ur10_ros.topics import status_node_name

    last: dict[str, float] = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == '/diagnostics']
        for conn, _, raw in reader.messages(connections=conns):
            for status in reader.deserialize(raw, conn.msgtype).status:
                if status_node_name(status.name) == 'controller_node':
                    values = {kv.key: kv.value for kv in status.values}
                    if 'answer_latency_p99_ms' in values:
                        last = {k: float(values[k]) for k in (
                            'answer_latency_p50_ms', 'answer_latency_p99_ms',
                            'answer_latency_max_ms')}
    return last


def run_once(design: str, load: str, args: argparse.Namespace, work: Path,
             index: int) -> dict[str, Any]:
    """One run of the graph; its figures."""
    from ur10_analysis.bag_reader import read_bag
    from ur10_analysis.metrics import compute_metrics

    out = work / f'{design}-{load}-{index}'
    install = Path(args.old) / 'ur10_ws' / 'install' if design == 'old' else INSTALL
    env = workspace_env(install)
    script = install / 'ur10_bringup' / 'lib' / 'ur10_bringup' / 'run_graph.sh'
    cmd = [str(script), '--scenario', 'report_4_3', '--output-dir', str(out),
           '--settle-time', str(args.settle_time)]
    if design.startswith('separate'):
        cmd.append('--separate')
    if design.endswith('lockstep'):
        cmd.append('--lockstep')
    if args.quota is not None:
        cmd = args.quota.wrap(cmd)
    monitors: list[CpuMonitor] = []

    def watch(pid: int) -> None:
        monitors.append(CpuMonitor(pid))
        monitors[0].start()

    busy = start_busy() if load == 'busy' else None
    try:
        proc = run_script(cmd, env, on_start=watch)
    finally:
        if monitors:
            monitors[0].stop()
        if busy is not None:
            stop_busy(busy)
    if proc.returncode != 0:
        return {'design': design, 'load': load, 'error': proc.stderr[-3000:]}
    logs = out / 'logs'
    planner_log = logs / ('loop_container.log' if design.startswith('composed')
                          else 'planner_node.log')
    window = motion_window(planner_log)
    data = read_bag(out / 'bag')
    m = compute_metrics(data).values
    js = data.joint_states
    assert js is not None
    cycles = len(js.t_stamp)
    result: dict[str, Any] = {'design': design, 'load': load}
    if window is not None:
        t0, t1 = window
        sim_s = t1 - t0
        if design.endswith('lockstep'):
            sim_s = float(data.planned_path.t_stamp[-1] - data.planned_path.t_stamp[0]) \
                if data.planned_path is not None else float('nan')
            result['lockstep_speed'] = sim_s / (t1 - t0)
        cpu = {name: monitors[0].cpu_between(name, t0, t1) / sim_s
               for name in sorted(monitors[0].samples)}
        result['cpu_per_sim_s'] = cpu
        result['cpu_per_sim_s_total'] = float(sum(cpu.values()))
    rate = m['joint_states_timing']['stamp']['rate_hz']
    if 'cpu_per_sim_s' in result and rate:
        # CPU per answer: a process's CPU per simulated second over the joint-state rate.
        result['cpu_us_per_answer'] = {name: 1e6 * v / rate
                                       for name, v in result['cpu_per_sim_s'].items()}
        result['cpu_per_answer_over_yardstick'] = {
            name: v / args.yardstick_us for name, v in result['cpu_us_per_answer'].items()}
    result['messages_per_cycle'] = {
        k: v['count'] / cycles for k, v in m['topics'].items()}
    result['messages_per_cycle_total'] = float(sum(result['messages_per_cycle'].values()))
    timing = m['joint_states_timing']['stamp']
    result['joint_states_rate_hz'] = timing['rate_hz']
    result['joint_states_max_interval_ms'] = timing['max_interval_ms']
    ans = m.get('joint_states_answered', {})
    result['answered_exactly_one'] = ans.get('exactly_one')
    result['recorder_latency_ms'] = ans.get('latency_ms')
    result['controller_latency_ms'] = controller_latency(out / 'bag')
    motion = m.get('tracking_error_fk_motion') or {}
    fk = m.get('tracking_error_fk', {})
    result['max_position_error_motion_m'] = (motion.get('position_m') or fk.get(
        'position_m', {})).get('max')
    result['max_orientation_error_motion_rad'] = (motion.get('orientation_eo_rad') or fk.get(
        'orientation_eo_rad', {})).get('max')
    result['final_position_error_m'] = fk.get('position_m', {}).get('final')
    return result


def _fmt(r: dict[str, Any]) -> str:
    if 'error' in r:
        return f"{r['design']:9s} {r['load']:4s} FAILED: {r['error'][-300:]}"
    cpu = r.get('cpu_per_sim_s', {})
    cpu_txt = ' '.join(f'{k}={v:.2f}' for k, v in cpu.items())
    rl = r.get('recorder_latency_ms') or {}
    cl = r.get('controller_latency_ms') or {}
    nan = float('nan')
    speed = (f" lockstep {r['lockstep_speed']:.2f}x real time" if 'lockstep_speed' in r
             else '')
    loop = next((k for k in ('controller_node', 'loop_container')
                 if k in r.get('cpu_us_per_answer', {})), None)
    per = (f" {loop} {r['cpu_us_per_answer'][loop]:.0f} us CPU per answer "
           f"({r['cpu_per_answer_over_yardstick'][loop]:.1f} x yardstick)" if loop else '')
    return (f"{r['design']:9s} {r['load']:4s}{speed} cpu/sim-s "
            f"{r.get('cpu_per_sim_s_total', nan):.2f} "
            f"({cpu_txt}){per} msgs/cycle {r['messages_per_cycle_total']:.2f} "
            f"js {r['joint_states_rate_hz']:.1f} Hz answered {r['answered_exactly_one']:.4f} "
            f"latency rec p50/p99 {rl.get('p50', nan):.2f}/{rl.get('p99', nan):.2f} ms "
            f"ctrl p99 {cl.get('answer_latency_p99_ms', nan):.2f} ms "
            f"max|ep| {r['max_position_error_motion_m'] * 1e3:.3f} mm "
            f"max|eo| {r['max_orientation_error_motion_rad'] * 1e3:.3f} mrad")


def main() -> int:
    """Run the benchmark; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=2, help='runs per design and load')
    parser.add_argument('--busy', action='store_true', help='also with one core kept busy')
    parser.add_argument('--old', help='another checkout (built) to run side by side')
    parser.add_argument('--designs', nargs='+', default=['composed', 'separate'],
                        choices=['composed', 'separate'])
    parser.add_argument('--lockstep', action='store_true',
                        help='also the lockstep mode of each design (its speed)')
    parser.add_argument('--settle-time', type=float, default=2.0)
    parser.add_argument('--cpu-quota', type=float, help='run each graph limited to C cores')
    args = parser.parse_args()
    args.quota = CpuQuota(args.cpu_quota) if args.cpu_quota else None
    designs = list(args.designs) + (['old'] if args.old else [])
    if args.lockstep:
        designs += [f'{d}-lockstep' for d in args.designs]
    loads = ['idle'] + (['busy'] if args.busy else [])
    yard = args.yardstick_us = yardstick_us()
    print(f'yardstick: forward_kinematics_and_jacobian {yard:.2f} us per configuration '
          f'(numpy {np.__version__}, {os.cpu_count()} cores)', flush=True)
    results = []
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for i in range(args.runs):
                for load in loads:
                    for design in designs:  # interleaved: load changes hit every design alike
                        r = run_once(design, load, args, Path(tmp), i)
                        results.append(r)
                        print(_fmt(r), flush=True)
    finally:
        if args.quota is not None:
            args.quota.remove()
    summary: dict[str, Any] = {}
    for design in designs:
        for load in loads:
            rs = [r for r in results if r['design'] == design and r['load'] == load
                  and 'error' not in r]
            if not rs:
                continue

            def med(key: str, rs: list[dict[str, Any]] = rs) -> float:
                vals = [r[key] for r in rs if r.get(key) is not None]
                return float(statistics.median(vals)) if vals else float('nan')
            summary[f'{design}/{load}'] = {
                'runs': len(rs),
                'cpu_per_sim_s_total': med('cpu_per_sim_s_total'),
                'messages_per_cycle_total': med('messages_per_cycle_total'),
                'joint_states_rate_hz': med('joint_states_rate_hz'),
                'answered_exactly_one': med('answered_exactly_one'),
                'recorder_latency_p99_ms': float(statistics.median(
                    [r['recorder_latency_ms']['p99'] for r in rs if r['recorder_latency_ms']])),
                'max_position_error_motion_m': med('max_position_error_motion_m'),
                'max_orientation_error_motion_rad': med('max_orientation_error_motion_rad'),
                'lockstep_speed': med('lockstep_speed'),
            }
    print('\nmedians per design and load:')
    for key, s in summary.items():
        speed = (f"  lockstep {s['lockstep_speed']:.2f}x real time"
                 if math.isfinite(s['lockstep_speed']) else '')
        print(f"  {key:16s}{speed} cpu/sim-s {s['cpu_per_sim_s_total']:.2f}  msgs/cycle "
              f"{s['messages_per_cycle_total']:.2f}  js {s['joint_states_rate_hz']:.1f} Hz  "
              f"answered {s['answered_exactly_one']:.4f}  recorder p99 "
              f"{s['recorder_latency_p99_ms']:.2f} ms  max|ep| "
              f"{s['max_position_error_motion_m'] * 1e3:.3f} mm  max|eo| "
              f"{s['max_orientation_error_motion_rad'] * 1e3:.3f} mrad")
    out = HERE / 'results'
    out.mkdir(exist_ok=True)
    env = {'yardstick_fk_jacobian_us': yard, 'numpy': np.__version__,
           'cpus': os.cpu_count(), 'load_average': os.getloadavg(),
           'cpu_quota_cores': args.cpu_quota}
    (out / 'budget.json').write_text(json.dumps(
        {'environment': env, 'summary': summary, 'runs': results}, indent=2))
    print(f'wrote {out / "budget.json"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
