"""Benchmark of ur10_analysis: recorder throughput / drops, SIGKILL loss, analysis time.

Run from the repo root after ``ur10_env``:
``python ur10_ws/src/ur10_analysis/benchmarks/bench_recorder.py``. Prints the numbers and
writes them to ``benchmarks/results/ur10_analysis.json``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import signal
import sys
import tempfile
import time

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / 'ur10_ws/src/ur10_analysis/test'))
os.environ['ROS_DOMAIN_ID'] = str(os.getpid() % 100 + 101)
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import rclpy  # noqa: E402
from synthetic import make_scenario, write_bag  # noqa: E402
from test_recorder import read_with_rosbags, start_recorder, stop, Talker  # noqa: E402

from ur10_analysis.analyze import analyze  # noqa: E402
from ur10_ros.processes import cpu_seconds  # noqa: E402


def bench_throughput(tmp: Path, rate: float, seconds: float) -> dict[str, float]:
    """Publish joint_states + commands at ``rate`` for ``seconds``; count what is recorded."""
    talker = Talker(f'bench_{int(rate)}')
    talker.publish_path()
    bag = tmp / f'rate_{int(rate)}'
    proc = start_recorder(bag, tmp / f'rate_{int(rate)}.log')
    try:
        talker.wait_for_recorder(proc)
        n = int(rate * seconds)
        cpu0, t0 = cpu_seconds(proc.pid), time.monotonic()
        t1 = talker.publish_stream(n, rate)
        cpu1 = cpu_seconds(proc.pid)
        time.sleep(1.5)
        stop(proc, signal.SIGINT)
    finally:
        if proc.poll() is None:
            proc.kill()
        talker.destroy_node()
    got = len(read_with_rosbags(bag)['/joint_states'])
    return {'rate_hz': rate, 'published_joint_states': n, 'recorded_joint_states': got,
            'dropped': n - got, 'achieved_publish_rate_hz': n / (t1 - t0),
            'recorder_cpu_percent': 100.0 * (cpu1 - cpu0) / (t1 - t0)}


def bench_sigkill(tmp: Path, trial: int, rate: float = 500.0) -> dict[str, float]:
    """SIGKILL the recorder while data flows; salvage; measure the lost tail in seconds."""
    from ur10_analysis.salvage import salvage_bag
    talker = Talker(f'bench_kill_{trial}')
    bag = tmp / f'kill_{trial}'
    proc = start_recorder(bag, tmp / f'kill_{trial}.log', '-p', 'flush_period:=0.5')
    try:
        talker.wait_for_recorder(proc)
        n = int(rate * (2.0 + 0.37 * trial))
        talker.publish_stream(n, rate)
        proc.send_signal(signal.SIGKILL)  # right after the last publish: mid-stream
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
        talker.destroy_node()
    salvage_bag(bag, tmp / f'kill_{trial}_salvaged')
    got = len(read_with_rosbags(tmp / f'kill_{trial}_salvaged')['/joint_states'])
    return {'published': n, 'salvaged': got, 'lost': n - got, 'lost_s': (n - got) / rate}


def bench_analysis(tmp: Path) -> dict[str, float]:
    """Analysis time of a synthetic 20 s bag with 500 Hz joint_states, with animation."""
    sc = make_scenario(duration=20.0, rate=500.0)
    bag = write_bag(tmp / 'bag20s', sc)
    t0 = time.monotonic()
    analyze(bag, tmp / 'out20s', animation=False)
    t1 = time.monotonic()
    analyze(bag, tmp / 'out20s_anim', animation=True)
    t2 = time.monotonic()
    return {'joint_states': len(sc.t), 'seconds_without_animation': t1 - t0,
            'seconds_with_animation': t2 - t1,
            'gif_bytes': (tmp / 'out20s_anim' / 'animation.gif').stat().st_size}


def main() -> None:
    """Run every benchmark and write the JSON."""
    results: dict[str, object] = {}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        results['analysis_20s'] = bench_analysis(tmp)
        print(results['analysis_20s'], flush=True)
        rclpy.init()
        try:
            results['throughput'] = [bench_throughput(tmp, r, 10.0) for r in (500.0, 1000.0)]
            print(results['throughput'], flush=True)
            results['sigkill'] = [bench_sigkill(tmp, k) for k in range(3)]
            print(results['sigkill'], flush=True)
        finally:
            rclpy.try_shutdown()
    out = HERE / 'results'
    out.mkdir(parents=True, exist_ok=True)
    (out / 'ur10_analysis.json').write_text(json.dumps(results, indent=2))
    print(json.dumps(results, indent=2))


if __name__ == '__main__':
    main()
