"""The floor under the separate controller: a 500 Hz driver and an answering process, nothing else.

Two (or three) processes and raw CDR only, so that what is measured is rclpy and the DDS, not
this project's code:

* the driver publishes a sensor_msgs/JointState (six joints) every 2 ms, stamped with its
  clock, and takes the answers (geometry_msgs/TwistStamped carrying the joint state's stamp)
  in a wait-set loop between its deadlines;
* the answerer takes each joint state and publishes the answer with that stamp copied into a
  prebuilt message (no decode, no law): by ``executor`` (rclpy's SingleThreadedExecutor and a
  raw subscription callback), ``events`` (rclpy.experimental.EventsExecutor) or ``waitset``
  (a loop around a wait set holding only that subscription, taking the message directly);
* ``--readers 2`` adds a third process subscribed to both topics (as the recorder is).

Per variant it prints, and writes to benchmarks/results/floor.json: the share of joint
states answered (each stamp once), answer latency (driver's receipt minus the stamp) p50 /
p99 / max, the answerer's CPU per answer in us and as a ratio to the project's FK + Jacobian
yardstick, and the driver's publish cost p50 / p99. Variants: the answerer kind, the
transport (``shm``: Fast DDS's default, shared memory between processes on one host;
``udp``: ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``, loopback), the publication mode
(``RMW_FASTRTPS_PUBLICATION_MODE`` SYNCHRONOUS / ASYNCHRONOUS) and the number of readers.

Usage (inside the project environment: ``. scripts/env.sh && ur10_env``)::

    python benchmarks/bench_floor.py [--seconds S] [--repeat N] [--quick]

Every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST on a ROS_DOMAIN_ID of its own
(``--domain``, default 190) and is ended by its PID when the benchmark ends.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import resource
import signal
import statistics
import struct
import subprocess
import sys
import time
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

RATE_HZ = 500.0
JS_TOPIC = 'floor_joint_states'
ANSWER_TOPIC = 'floor_answers'


def _qos() -> Any:
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def _cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _stop_on_sigint() -> list[int]:
    """A list that becomes non-empty on SIGINT (the benchmark ends its processes so)."""
    flag: list[int] = []
    signal.signal(signal.SIGINT, lambda *_: flag.append(1))
    return flag


def _stamp(raw: bytes) -> int:
    """The header stamp (ns) of a CDR message whose first field is a std_msgs/Header."""
    sec, nsec = struct.unpack_from('<iI', raw, 4)
    return sec * 1_000_000_000 + nsec


def answerer(kind: str, seconds: float, out: str) -> None:
    """Answer every joint state with its stamp (process body)."""
    from geometry_msgs.msg import TwistStamped
    import rclpy
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = _stop_on_sigint()
    node = rclpy.create_node('floor_answerer')
    template = bytearray(serialize_message(TwistStamped()))
    pub = node.create_publisher(TwistStamped, ANSWER_TOPIC, _qos())
    answers = 0
    cpu_first = 0.0

    def answer(raw: bytes) -> None:
        nonlocal answers, cpu_first
        template[4:12] = raw[4:12]
        pub.publish(bytes(template))
        answers += 1
        if answers == 1:
            cpu_first = _cpu_s()

    end = time.monotonic() + seconds
    if kind == 'waitset':
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        sub = node.create_subscription(JointState, JS_TOPIC, lambda _: None, _qos(), raw=True)
        wait_set = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)
        while time.monotonic() < end and not stop:
            wait_set.clear_entities()
            wait_set.add_subscription(sub.handle)
            wait_set.wait(100_000_000)
            while True:
                taken = sub.handle.take_message(JointState, True)
                if taken is None:
                    break
                answer(taken[0])
    else:
        from rclpy.executors import SingleThreadedExecutor
        node.create_subscription(JointState, JS_TOPIC, answer, _qos(), raw=True)
        if kind == 'events':
            from rclpy.experimental import EventsExecutor
            executor: Any = EventsExecutor()
        else:
            executor = SingleThreadedExecutor()
        executor.add_node(node)
        while time.monotonic() < end and not stop:
            executor.spin_once(timeout_sec=0.1)
    # From the first answer on: start-up and discovery do not count.
    Path(out).write_text(json.dumps({'answers': max(answers - 1, 0),
                                     'cpu_s': _cpu_s() - cpu_first}))
    node.destroy_node()
    rclpy.try_shutdown()


def reader(seconds: float) -> None:
    """A passive subscriber of both topics (process body), as the recorder is."""
    from geometry_msgs.msg import TwistStamped
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = _stop_on_sigint()
    node = rclpy.create_node('floor_reader')
    node.create_subscription(JointState, JS_TOPIC, lambda _: None, _qos(), raw=True)
    node.create_subscription(TwistStamped, ANSWER_TOPIC, lambda _: None, _qos(), raw=True)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    end = time.monotonic() + seconds
    while time.monotonic() < end and not stop:
        executor.spin_once(timeout_sec=0.1)
    node.destroy_node()
    rclpy.try_shutdown()


def driver(seconds: float, subscribers: int, out: str) -> None:
    """Publish joint states at 500 Hz and time the answers (process body)."""
    from geometry_msgs.msg import TwistStamped
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node('floor_driver')
    msg = JointState()
    msg.name = [f'joint_{k}' for k in range(6)]
    msg.position = [0.1 * k for k in range(6)]
    msg.velocity = [0.0] * 6
    template = bytearray(serialize_message(msg))
    pub = node.create_publisher(JointState, JS_TOPIC, _qos())
    sub = node.create_subscription(TwistStamped, ANSWER_TOPIC, lambda _: None, _qos(), raw=True)
    deadline = time.monotonic() + 20.0
    while (pub.get_subscription_count() < subscribers or sub.get_publisher_count() < 1) \
            and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # let discovery settle
    wait_set = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)
    period = int(1e9 / RATE_HZ)
    sent: list[int] = []
    publish_ns: list[int] = []
    got: dict[int, int] = {}
    next_ns = time.monotonic_ns()
    end_ns = next_ns + int(seconds * 1e9)
    while True:
        now = time.monotonic_ns()
        if now >= next_ns:
            if now >= end_ns:
                break
            stamp = time.time_ns()
            struct.pack_into('<iI', template, 4, stamp // 1_000_000_000, stamp % 1_000_000_000)
            t0 = time.perf_counter_ns()
            pub.publish(bytes(template))
            publish_ns.append(time.perf_counter_ns() - t0)
            sent.append(stamp)
            next_ns += period
            continue
        wait_set.clear_entities()
        wait_set.add_subscription(sub.handle)
        wait_set.wait(next_ns - now)
        while True:
            taken = sub.handle.take_message(TwistStamped, True)
            if taken is None:
                break
            got.setdefault(_stamp(taken[0]), time.time_ns())
    drain = time.monotonic() + 0.2
    while time.monotonic() < drain:
        wait_set.clear_entities()
        wait_set.add_subscription(sub.handle)
        wait_set.wait(20_000_000)
        while (taken := sub.handle.take_message(TwistStamped, True)) is not None:
            got.setdefault(_stamp(taken[0]), time.time_ns())
    latency_ms = sorted((got[s] - s) * 1e-6 for s in sent if s in got)
    Path(out).write_text(json.dumps({
        'sent': len(sent), 'answered': sum(1 for s in sent if s in got),
        'latency_ms': latency_ms, 'publish_us': sorted(p * 1e-3 for p in publish_ns)}))
    node.destroy_node()
    rclpy.try_shutdown()


def _pct(values: list[float], q: float) -> float:
    if not values:
        return float('nan')
    return values[min(int(q * len(values)), len(values) - 1)]


def run_variant(kind: str, transport: str, mode: str, readers: int, seconds: float,
                domain: int, tmp: Path) -> dict[str, Any]:
    """Run one variant (driver + answerer [+ reader]) and return its figures."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               RMW_FASTRTPS_PUBLICATION_MODE=mode.upper())
    env.pop('FASTDDS_BUILTIN_TRANSPORTS', None)
    if transport == 'udp':
        env['FASTDDS_BUILTIN_TRANSPORTS'] = 'UDPv4'
    me = [sys.executable, str(Path(__file__).resolve())]
    ans_out, drv_out = tmp / 'answerer.json', tmp / 'driver.json'
    for f in (ans_out, drv_out):
        f.unlink(missing_ok=True)
    procs = [subprocess.Popen([*me, '--role', 'answerer', '--kind', kind, '--seconds',
                               str(seconds + 25), '--out', str(ans_out)], env=env)]
    try:
        if readers > 1:
            procs.append(subprocess.Popen([*me, '--role', 'reader', '--seconds',
                                           str(seconds + 25)], env=env))
        driver_proc = subprocess.Popen([*me, '--role', 'driver', '--seconds', str(seconds),
                                        '--subscribers', str(readers), '--out', str(drv_out)],
                                       env=env)
        procs.append(driver_proc)
        driver_proc.wait(timeout=seconds + 60)
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
    d = json.loads(drv_out.read_text())
    a = json.loads(ans_out.read_text()) if ans_out.exists() else {'answers': 0, 'cpu_s': 0.0}
    lat = d['latency_ms']
    return {
        'answerer': kind, 'transport': transport, 'publication_mode': mode, 'readers': readers,
        'sent': d['sent'], 'answered_pct': 100.0 * d['answered'] / max(d['sent'], 1),
        'latency_p50_ms': _pct(lat, 0.5), 'latency_p99_ms': _pct(lat, 0.99),
        'latency_max_ms': lat[-1] if lat else float('nan'),
        'answerer_cpu_us_per_answer': 1e6 * a['cpu_s'] / max(a['answers'], 1),
        'publish_p50_us': _pct(d['publish_us'], 0.5),
        'publish_p99_us': _pct(d['publish_us'], 0.99),
    }


VARIANTS = [  # (answerer, transport, publication mode, readers)
    ('executor', 'shm', 'synchronous', 1),
    ('events', 'shm', 'synchronous', 1),
    ('waitset', 'shm', 'synchronous', 1),
    ('waitset', 'udp', 'synchronous', 1),
    ('waitset', 'shm', 'asynchronous', 1),
    ('waitset', 'shm', 'synchronous', 2),
    ('executor', 'shm', 'synchronous', 2),
]


def main() -> int:
    """Entry point: run the variants (or one process role) and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--seconds', type=float, default=10.0, help='s of 500 Hz per run')
    parser.add_argument('--repeat', type=int, default=1, help='runs per variant (medians)')
    parser.add_argument('--quick', action='store_true', help='3 s runs')
    parser.add_argument('--domain', type=int, default=190, help='ROS_DOMAIN_ID of the runs')
    parser.add_argument('--role', choices=('driver', 'answerer', 'reader'), help=argparse.SUPPRESS)
    parser.add_argument('--kind', default='executor', help=argparse.SUPPRESS)
    parser.add_argument('--subscribers', type=int, default=1, help=argparse.SUPPRESS)
    parser.add_argument('--out', default='', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.role == 'driver':
        driver(args.seconds, args.subscribers, args.out)
        return 0
    if args.role == 'answerer':
        answerer(args.kind, args.seconds, args.out)
        return 0
    if args.role == 'reader':
        reader(args.seconds)
        return 0
    from bench_common import environment, write_results, yardstick_us
    seconds = 3.0 if args.quick else args.seconds
    yard = yardstick_us()
    print(f'yardstick (FK + Jacobian of one configuration): {yard:.1f} us; {seconds:g} s at '
          f'{RATE_HZ:g} Hz per run, {args.repeat} run(s) per variant', flush=True)
    tmp = HERE / 'results' / 'floor_tmp'
    tmp.mkdir(parents=True, exist_ok=True)
    rows = []
    for kind, transport, mode, readers in VARIANTS:
        runs = [run_variant(kind, transport, mode, readers, seconds, args.domain, tmp)
                for _ in range(args.repeat)]
        row = dict(runs[0])
        for key in ('answered_pct', 'latency_p50_ms', 'latency_p99_ms', 'latency_max_ms',
                    'answerer_cpu_us_per_answer', 'publish_p50_us', 'publish_p99_us'):
            row[key] = statistics.median(r[key] for r in runs)
        row['cpu_per_answer_over_yardstick'] = row['answerer_cpu_us_per_answer'] / yard
        rows.append(row)
        print(f"{kind:8s} {transport:3s} {mode:12s} readers {readers}: answered "
              f"{row['answered_pct']:.2f} %, latency p50 / p99 / max {row['latency_p50_ms']:.3f}"
              f" / {row['latency_p99_ms']:.3f} / {row['latency_max_ms']:.2f} ms, answerer "
              f"{row['answerer_cpu_us_per_answer']:.0f} us CPU per answer "
              f"({row['cpu_per_answer_over_yardstick']:.1f} x yardstick), publish p50 / p99 "
              f"{row['publish_p50_us']:.1f} / {row['publish_p99_us']:.1f} us", flush=True)
    for f in tmp.iterdir():
        f.unlink()
    tmp.rmdir()
    write_results(HERE / 'results' / 'floor.json',
                  {'environment': environment(args.quick), 'yardstick_us': yard,
                   'seconds': seconds, 'repeat': args.repeat, 'variants': rows})
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
