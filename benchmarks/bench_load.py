"""Benchmark of the real-time graph at 500 Hz and 1 kHz, idle and with a busy process on a core.

What it is for: at 1 kHz, and with a second process busy on one core, the graph degrades,
and the degradation (latency, missed cycles, tracking error) is measured and reported rather
than hidden.

Runs the report's section 4.3 experiment through ``run_graph.sh`` (recorder, sim, controller,
planner as real processes, REAL TIME, not lockstep) in four conditions, interleaved and
repeated ``--repeat`` times: scenario report_4_3 (sim and planner at 500 Hz) and
report_4_3_1khz (1000 Hz), each idle and with a busy process (``python3 -c 'while True:
pass'``, started by this script, pinned to core 0 with taskset when it exists, killed by its
PID in a finally). Each bag is analysed with ur10_analysis (``read_bag`` /
``compute_metrics``) plus a few numbers of its own; per condition it prints and writes
(benchmarks/results/load.json) the medians over the repeats of:

* ``latency_*_ms``: answer latency p50 / p99 / max = recorder receive time of controller_state
  minus the stamp of the joint state it answers (stamp-matched, as metrics.json's
  ``joint_states_answered``). It includes the recorder's own lag, so it also reports
  ``recorder_lag_*_ms`` (joint_states receive time minus stamp) and ``net_latency_*_ms``
  (controller_state receive time minus the receive time of the joint state it answers: the
  controller's latency without the recorder's lag, when the recorder is FIFO);
* ``answered_exactly_one`` and ``missed_cycles``: joint states (between the first and the last
  answered one) answered by exactly one command / by none (stamp-matched);
* ``sim_cycles`` vs ``sim_cycles_expected`` (rate x span of the joint_states stamps): the
  sim skips periods when its process is late (:func:`ur10_sim.runtime.next_deadline`);
  ``sim_cycles`` counts the distinct joint-state stamps in the bag plus answered stamps the
  bag lacks; ``js_max_interval_ms``;
* ``max_ep_motion_mm`` / ``max_eo_motion_mrad``: largest |ep| / |eo| while the desired pose
  moves (desired_pose interpolated at the joint-state stamps vs forward kinematics of the
  joint states, the ground truth), and ``final_ep_mm`` / ``final_eo_mrad`` at the end;
* ``recorder_drops``: messages the graph published but the bag lacks: answered joint states
  missing from joint_states, commands missing against the controller's own cycle count and
  the sim's accepted count, desired poses against the planner's count (the counters of their
  /diagnostics, from the first status after the recorder's first message on the topic);
  ``sim_command_timeouts`` (the sim stopped the arm for lack of commands, from its log; 1 is
  the normal end);
* ``max_command_hold_ms``: the longest the sim moved on one command (consecutive joint states
  with one same velocity, sent once; the sim stops on a command older than its
  command_timeout, 100 ms);
  ``velocity_without_recorded_command``: joint states whose velocity is no recorded command;
* ``cpu_s``: CPU seconds of every graph process together (getrusage of the children; the busy
  process is not included, its own CPU seconds are ``busy_cpu_s``), and ``wall_s``.

The 2-core machine is shared: other work running at the same time makes every number worse.
The JSON records the load average before and after.

Usage (inside the project environment: ``. scripts/env.sh && ur10_env``)::

    python benchmarks/bench_load.py [--repeat N] [--settle-time S] [--rates 500 1000]
                                    [--work-dir DIR] [--no-nice]
"""

from __future__ import annotations

import argparse
from collections import Counter
import json
import os
from pathlib import Path
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from typing import Any

from graph_run import run_script  # benchmarks/, the folder of this script
import numpy as np

from ur10_ros.processes import cpu_seconds

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SCENARIOS = ROOT / 'ur10_ws/src/ur10_bringup/config/scenarios'
SCENARIO_OF_RATE = {500: SCENARIOS / 'report_4_3.yaml', 1000: SCENARIOS / 'report_4_3_1khz.yaml'}
DOMAIN = 228
"""ROS_DOMAIN_ID of every run of this benchmark (one run at a time)."""
BUSY_CODE = 'while True: pass'
WRITTEN = re.compile(r'^\s+(/\S+): (\d+)$')


def find_run_graph() -> Path:
    """run_graph.sh of the first install prefix on AMENT_PREFIX_PATH that has it."""
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        candidate = Path(prefix) / 'lib/ur10_bringup/run_graph.sh'
        if prefix and candidate.exists():
            return candidate
    return ROOT / 'ur10_ws/install/ur10_bringup/lib/ur10_bringup/run_graph.sh'


def start_busy() -> subprocess.Popen[bytes]:
    """Start the busy process, pinned to core 0 when taskset exists."""
    cmd = [sys.executable, '-c', BUSY_CODE]
    if shutil.which('taskset'):
        cmd = ['taskset', '-c', '0', *cmd]
    return subprocess.Popen(cmd, stdin=subprocess.DEVNULL)


def stop_busy(proc: subprocess.Popen[bytes]) -> None:
    """Kill the busy process by its PID and reap it."""
    if proc.poll() is None:
        proc.kill()
    proc.wait(timeout=10)


def _pct(x: np.ndarray, q: float) -> float:
    return float(np.percentile(x, q)) if len(x) else float('nan')


def _diagnostics(bag: Path) -> dict[str, list[tuple[int, dict[str, str]]]]:
    """/diagnostics of the bag: status name -> [(log time ns, key-values)]."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import get_typestore, Stores

    out: dict[str, list[tuple[int, dict[str, str]]]] = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == '/diagnostics']
        for conn, t_ns, raw in reader.messages(connections=conns):
            for st in reader.deserialize(raw, conn.msgtype).status:
                out.setdefault(st.name, []).append((t_ns, {kv.key: kv.value for kv in st.values}))
    return out


def _recorder_written(log: Path) -> dict[str, int]:
    """Per-topic counts the recorder says it wrote (its closing log lines)."""
    text = log.read_text(errors='replace') if log.exists() else ''
    return {m.group(1): int(m.group(2)) for m in map(WRITTEN.match, text.splitlines()) if m}


def _missing_against(diag: list[tuple[int, dict[str, str]]], key: str, t_log_ns: np.ndarray
                     ) -> int | None:
    """Messages a node counted (``key`` of its /diagnostics) that the bag lacks, between its
    first status after the bag's first message of the topic and its last status."""
    if len(t_log_ns) == 0:
        return None
    rows = [(t, int(v[key])) for t, v in diag if key in v and t > t_log_ns.min()]
    if len(rows) < 2:
        return None
    (t0, n0), (t1, n1) = rows[0], rows[-1]
    return (n1 - n0) - int(np.sum((t_log_ns > t0) & (t_log_ns <= t1)))


def motion_window(t_stamp: np.ndarray, p: np.ndarray, R: np.ndarray) -> tuple[float, float]:
    """First and last stamp (s) at which the desired pose changes (the planned motion)."""
    moved = (np.linalg.norm(np.diff(p, axis=0), axis=1) > 0.0) | np.any(
        np.diff(R.reshape(-1, 9), axis=0) != 0.0, axis=1)
    idx = np.flatnonzero(moved)
    if len(idx) == 0:
        return float('nan'), float('nan')
    return float(t_stamp[idx[0]]), float(t_stamp[idx[-1] + 1])


def max_hold(t_stamp: np.ndarray, qd: np.ndarray, commands: np.ndarray) -> float:
    """Longest span (s) of consecutive joint states showing one same non-zero velocity that
    was commanded once (a value sent several times, like the zero-error commands before the
    motion, is refreshed by each copy)."""
    copies = Counter(row.tobytes() for row in commands)
    best, start = 0.0, 0
    for i in range(1, len(qd) + 1):
        if i < len(qd) and np.array_equal(qd[i], qd[start]):
            continue
        if np.any(qd[start] != 0.0) and copies[qd[start].tobytes()] == 1:
            best = max(best, float(t_stamp[i - 1] - t_stamp[start]))
        start = i
    return best


def analyse(out: Path, rate_hz: float) -> dict[str, Any]:
    """Degradation numbers of one recorded run (see the module docstring).

    Args:
        out: the run's output directory (run_graph.sh --output-dir): bag/, logs/.
        rate_hz: the sim's rate, Hz.

    Returns:
        A JSON-ready dictionary.
    """
    from ur10_analysis.bag_reader import read_bag
    from ur10_analysis.metrics import compute_metrics
    from ur10_kinematics import get_model
    from ur10_ros.topics import status_node_name

    data = read_bag(out / 'bag')
    m = compute_metrics(data)
    v = m.values
    js, te, cmd = data.joint_states, data.tracking_error, data.commands
    assert js is not None and te is not None and cmd is not None, 'topics missing in the bag'
    ans = v.get('joint_states_answered', {})
    lat = ans.get('latency_ms', {})
    r: dict[str, Any] = {
        'latency_p50_ms': lat.get('p50'), 'latency_p99_ms': lat.get('p99'),
        'latency_max_ms': lat.get('max'),
        'answered_exactly_one': ans.get('exactly_one'), 'missed_cycles': ans.get('missing'),
        'answered_window_joint_states': ans.get('joint_states'),
        'answered_more_than_once': ans.get('more_than_one'),
    }
    lag = (js.t_log - js.t_stamp) * 1e3
    r.update({'recorder_lag_p50_ms': _pct(lag, 50), 'recorder_lag_p99_ms': _pct(lag, 99),
              'recorder_lag_max_ms': float(np.max(lag))})
    js_ns = np.round(js.t_stamp * 1e9).astype(np.int64)
    te_ns = np.round(te.t_stamp * 1e9).astype(np.int64)
    order = np.argsort(js_ns, kind='stable')
    pos = np.minimum(np.searchsorted(js_ns[order], te_ns), len(js_ns) - 1)
    found = js_ns[order][pos] == te_ns
    net = (te.t_log[found] - js.t_log[order][pos[found]]) * 1e3
    r.update({'net_latency_p50_ms': _pct(net, 50), 'net_latency_p99_ms': _pct(net, 99),
              'net_latency_max_ms': float(np.max(net)) if len(net) else float('nan')})
    # Sim cycles: distinct stamps seen (joint_states, plus answered ones the bag lacks).
    stamps = np.unique(np.concatenate([js_ns, te_ns]))
    span = (stamps[-1] - stamps[0]) * 1e-9
    dt = np.diff(np.sort(np.unique(js_ns))) * 1e-9
    r.update({'sim_cycles': int(len(stamps)),
              'sim_cycles_expected': int(round(rate_hz * span)) + 1, 'sim_span_s': span,
              'js_max_interval_ms': float(np.max(dt)) * 1e3,
              'js_intervals_over_1_5_periods': int(np.sum(dt > 1.5 / rate_hz))})
    r['sim_cycle_fraction'] = r['sim_cycles'] / r['sim_cycles_expected']
    # Tracking error (FK of joint_states = ground truth) during the motion and at the end.
    err = m.error_fk
    if err is not None and data.desired_pose is not None:
        t0, t1 = motion_window(m.desired.t, m.desired.p, m.desired.R)  # type: ignore[union-attr]
        during = (err.t >= t0) & (err.t <= t1)
        ep, eo = err.position_norm, err.orientation_norm
        r.update({'max_ep_motion_mm': float(np.max(ep[during])) * 1e3 if during.any() else None,
                  'max_eo_motion_mrad': float(np.max(eo[during])) * 1e3 if during.any()
                  else None, 'max_eo_mrad': float(np.max(eo)) * 1e3,
                  'final_ep_mm': float(ep[-1]) * 1e3, 'final_eo_mrad': float(eo[-1]) * 1e3,
                  'motion_window_s': [t0, t1]})
    # Completeness of the bag.
    diag = _diagnostics(out / 'bag')
    by_node = {status_node_name(name): rows for name, rows in diag.items()}
    sim = by_node.get('sim_node', [])
    ctl = by_node.get('controller_node', [])
    cmd_log_ns = np.round(cmd.t_log * 1e9).astype(np.int64) + data.t0_ns
    missing_js = int(np.sum(~np.isin(te_ns, js_ns)))
    missing_cmd_ctl = _missing_against(ctl, 'cycles', cmd_log_ns)
    missing_cmd_sim = _missing_against(sim, 'commands_accepted', cmd_log_ns)
    planner = by_node.get('planner_node', [])
    pose = data.topics.get('desired_pose')
    pose_log_ns = (np.round(pose.t_log * 1e9).astype(np.int64) + data.t0_ns if pose is not None
                   else np.zeros(0, np.int64))
    missing_pose = _missing_against(planner, 'published', pose_log_ns)
    r.update({'drops_joint_states': missing_js, 'drops_commands_vs_controller': missing_cmd_ctl,
              'drops_commands_vs_sim': missing_cmd_sim, 'drops_desired_pose': missing_pose})
    r['recorder_drops'] = (missing_js + max(0, missing_cmd_ctl or 0, missing_cmd_sim or 0)
                           + max(0, missing_pose or 0))
    written = _recorder_written(out / 'logs/recorder_node.log')
    r['recorder_written_vs_bag'] = {name: written.get(info.name, -1) - info.count
                                    for name, info in data.topics.items()
                                    if written.get(info.name, -1) != info.count}
    sim_last = sim[-1][1] if sim else {}
    r['sim_commands_refused'] = int(sim_last.get('commands_refused', -1))
    sim_log = out / 'logs/sim_node.log'
    r['sim_command_timeouts'] = (sim_log.read_text(errors='replace').count(
        'no command for command_timeout') if sim_log.exists() else None)
    # Stale data: how long the sim moved on one command (lower bound of the command's age at
    # the sim: it got the command after the previous joint state), and velocities that no
    # recorded command explains (a dropped command, or invented motion).
    r['max_command_hold_ms'] = max_hold(js.t_stamp, js.qd, cmd.qd) * 1e3
    recorded = {row.tobytes() for row in cmd.qd}
    moving = np.any(js.qd != 0.0, axis=1)
    r['velocity_without_recorded_command'] = int(sum(row.tobytes() not in recorded
                                                     for row in js.qd[moving]))
    vmax = get_model('report').velocity_limits
    r['max_command_over_limit'] = float(np.max(np.abs(cmd.qd) / vmax))
    r['counts'] = {k: info.count for k, info in data.topics.items()}
    return r


def run_once(rate: int, busy: bool, args: argparse.Namespace, work: Path, index: int
             ) -> dict[str, Any]:
    """Run the graph once in one condition and return its numbers."""
    name = f'{rate}hz-{"busy" if busy else "idle"}'
    out = work / f'{name}-{index}'
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    if args.no_nice:
        env['UR10_NICE'] = ''
    cmd = [str(find_run_graph()), '--scenario', str(SCENARIO_OF_RATE[rate]), '--output-dir',
           str(out), '--settle-time', str(args.settle_time), '--timeout', '120']
    result: dict[str, Any] = {'condition': name, 'rate_hz': rate, 'busy': busy, 'index': index}
    proc = start_busy() if busy else None
    try:
        time.sleep(0.5 if busy else 0.0)  # the busy loop is running before the graph starts
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        graph = run_script(cmd, env)
        result['wall_s'] = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)  # the busy loop is not reaped yet
        result['cpu_s'] = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
        if proc is not None:
            result['busy_cpu_s'] = cpu_seconds(proc.pid)
    finally:
        if proc is not None:
            stop_busy(proc)
    if graph.returncode != 0:
        result['error'] = f'run_graph exit {graph.returncode}: {graph.stderr[-1500:]}'
        return result
    try:
        result.update(analyse(out, float(rate)))
    except Exception as err:  # noqa: BLE001 - a broken bag is a result to report, not a crash
        result['error'] = f'analysis failed: {err!r}'
    return result


KEYS = ['latency_p50_ms', 'latency_p99_ms', 'latency_max_ms', 'net_latency_p50_ms',
        'net_latency_p99_ms', 'recorder_lag_p99_ms', 'answered_exactly_one', 'missed_cycles',
        'sim_cycles', 'sim_cycles_expected', 'sim_cycle_fraction', 'js_max_interval_ms',
        'max_ep_motion_mm', 'max_eo_motion_mrad', 'max_eo_mrad', 'final_ep_mm',
        'final_eo_mrad', 'recorder_drops', 'drops_joint_states', 'drops_commands_vs_controller',
        'drops_commands_vs_sim', 'sim_command_timeouts', 'max_command_hold_ms',
        'velocity_without_recorded_command', 'max_command_over_limit', 'cpu_s', 'busy_cpu_s',
        'wall_s']


def medians(runs: list[dict[str, Any]]) -> dict[str, float | None]:
    """Median over the successful runs of every numeric key of KEYS."""
    out: dict[str, float | None] = {}
    for key in KEYS:
        vals = [float(r[key]) for r in runs if isinstance(r.get(key), (int, float))]
        out[key] = float(np.median(vals)) if vals else None
    return out


def _f(x: float | None, fmt: str) -> str:
    return format(x, fmt) if x is not None and np.isfinite(x) else '-'


def progress_line(r: dict[str, Any]) -> str:
    """One line per run."""
    if 'error' in r:
        return f'{r["condition"]:12s} #{r["index"]}: FAILED {r["error"]}'
    return (f'{r["condition"]:12s} #{r["index"]}: answered {_f(r["answered_exactly_one"], ".4f")}'
            f' missed {r["missed_cycles"]} latency p50 {_f(r["latency_p50_ms"], ".2f")} p99 '
            f'{_f(r["latency_p99_ms"], ".1f")} max {_f(r["latency_max_ms"], ".0f")} ms (net p99 '
            f'{_f(r["net_latency_p99_ms"], ".1f")}) sim cycles {r["sim_cycles"]}/'
            f'{r["sim_cycles_expected"]} max|ep| {_f(r.get("max_ep_motion_mm"), ".3f")} mm '
            f'max|eo| {_f(r.get("max_eo_mrad"), ".3f")} mrad final |ep| '
            f'{_f(r.get("final_ep_mm"), ".4f")} mm drops {r["recorder_drops"]} cpu '
            f'{r["cpu_s"]:.1f} s / wall {r["wall_s"]:.1f} s')


def table(summary: dict[str, dict[str, Any]]) -> str:
    """The per-condition table of medians (markdown)."""
    cols = [('runs', None, 'd'), ('answered', 'answered_exactly_one', '.4f'),
            ('missed', 'missed_cycles', '.0f'), ('lat p50 ms', 'latency_p50_ms', '.2f'),
            ('lat p99 ms', 'latency_p99_ms', '.1f'), ('lat max ms', 'latency_max_ms', '.0f'),
            ('net p99 ms', 'net_latency_p99_ms', '.1f'),
            ('rec lag p99 ms', 'recorder_lag_p99_ms', '.1f'),
            ('sim cycles', 'sim_cycles', '.0f'), ('expected', 'sim_cycles_expected', '.0f'),
            ('max js gap ms', 'js_max_interval_ms', '.1f'),
            ('max|ep| motion mm', 'max_ep_motion_mm', '.3f'),
            ('max|eo| mrad', 'max_eo_mrad', '.3f'), ('final|ep| mm', 'final_ep_mm', '.4f'),
            ('final|eo| mrad', 'final_eo_mrad', '.4f'), ('drops', 'recorder_drops', '.0f'),
            ('timeouts', 'sim_command_timeouts', '.0f'), ('cpu s', 'cpu_s', '.1f')]
    lines = ['| condition | ' + ' | '.join(c for c, _, _ in cols) + ' |',
             '|---|' + '---|' * len(cols)]
    for name, s in summary.items():
        cells = [str(s['runs_ok'])] + [_f(s['medians'][k], f) for _, k, f in cols[1:]]
        lines.append(f'| {name} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def main() -> int:
    """Run the benchmark; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=3, help='runs per condition')
    parser.add_argument('--settle-time', type=float, default=2.0,
                        help='seconds of settling after the motion (run_graph --settle-time)')
    parser.add_argument('--rates', type=int, nargs='+', default=[500, 1000],
                        choices=sorted(SCENARIO_OF_RATE), help='sim / planner rates, Hz')
    parser.add_argument('--work-dir', type=Path, default=None,
                        help='keep the runs (bags, logs) here instead of a temporary folder')
    parser.add_argument('--no-nice', action='store_true',
                        help="UR10_NICE='': no higher priority for the loop nodes")
    args = parser.parse_args()
    conditions = [(rate, busy) for rate in args.rates for busy in (False, True)]
    load_before = os.getloadavg()
    runs: list[dict[str, Any]] = []
    total = args.repeat * len(conditions)
    with tempfile.TemporaryDirectory(prefix='bench_load_') as tmp:
        work = args.work_dir or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        for i in range(args.repeat):
            for rate, busy in conditions:  # interleaved: load changes hit every condition
                print(f'[{len(runs) + 1}/{total}] {rate} Hz, '
                      f'{"busy process on core 0" if busy else "idle"} ...', flush=True)
                r = run_once(rate, busy, args, work, i)
                runs.append(r)
                print('  ' + progress_line(r), flush=True)
    summary: dict[str, dict[str, Any]] = {}
    for rate, busy in conditions:
        name = f'{rate}hz-{"busy" if busy else "idle"}'
        ok = [r for r in runs if r['condition'] == name and 'error' not in r]
        summary[name] = {'rate_hz': rate, 'busy': busy, 'runs_ok': len(ok),
                         'runs_failed': sum(r['condition'] == name and 'error' in r
                                            for r in runs),
                         'medians': medians(ok)}
    print()
    print(table(summary))
    env = {'load_average_before': load_before, 'load_average_after': os.getloadavg(),
           'cpus': os.cpu_count(), 'taskset': shutil.which('taskset') is not None,
           'executor': os.environ.get('UR10_EXECUTOR', 'events'),
           'loop_nice': '' if args.no_nice else os.environ.get('UR10_NICE', '-10'),
           'ros_domain_id': DOMAIN, 'settle_time_s': args.settle_time, 'repeat': args.repeat}
    results = HERE / 'results'
    results.mkdir(exist_ok=True)
    (results / 'load.json').write_text(json.dumps(
        {'environment': env, 'conditions': summary, 'runs': runs}, indent=2))
    print(f'wrote {results / "load.json"}')
    return 0 if all('error' not in r for r in runs) else 1


if __name__ == '__main__':
    sys.exit(main())
