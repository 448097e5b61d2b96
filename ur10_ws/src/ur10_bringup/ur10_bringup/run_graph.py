"""run_graph: start the UR10 node graph for one scenario, without launch, and stop it cleanly.

Usage::

    ros2 run ur10_bringup run_graph --scenario NAME|FILE --output-dir DIR [--settle-time S]
        [--no-record] [--timeout S] [--lockstep] [--separate] [--namespace NS]

(``run_graph.sh``, installed beside it, runs it with the same arguments.)

It starts recorder_node (unless ``--no-record``) and the loop: by default sim_node,
controller_node and planner_node composed in one process (ur10_bringup's loop_container: one
executor, the loop's hops by direct calls, every topic still published); with ``--separate``
each of them as a process of its own, talking over DDS only. Every node gets the scenario's
parameter file and ``DIR/graph_overrides.yaml`` (the parameters this supervisor adds: the
planner exits when done and waits for its subscribers; ``--lockstep`` gives the three loop
nodes ``lockstep: true`` and the controller, the planner and the recorder
``use_sim_time: true``, so that the loop runs on the sim clock sim_node publishes). A node is
started only once the recorder has the first message of the topic before it, so the bag holds
the whole motion: the recorder says so on /diagnostics (its status counts the messages per
topic), which this supervisor watches from a node of its own, ``run_graph`` in the graph's
namespace (:class:`ur10_ros.status_watch_node.StatusWatch`).

It waits until the planner has finished its motion, lets the controller settle for
``--settle-time`` seconds (default: the scenario's ``ur10_scenario`` ``settle_time``; in
``--lockstep`` simulated seconds: the planner holds its goal that much longer), then stops
the controller, the sim and the recorder with SIGINT (SIGTERM after 10 s, SIGKILL 5 s later)
and checks every exit code. Whatever happens (a node dies, Ctrl-C, SIGTERM, a timeout), every
process it started is stopped before it returns: each node runs in a process group of its
own and is signalled by its id (:mod:`ur10_ros.processes`).

``--namespace NS`` runs the whole graph (recorder included) in namespace /NS, so that several
graphs share one ROS domain (two arms in one cell): the scenario's node sections are keyed
to the nodes' full names (/NS/sim_node) in ``DIR/scenario_ns.yaml``, and in ``--lockstep`` the
sim clock is /NS/clock (every node's /clock is remapped), so each graph keeps its own sim time.

The loop's processes get CPU priority ``nice -n -10`` when allowed (``UR10_NICE`` sets another
value, ``UR10_NICE=`` disables it), and with ``--separate``, where the system allows SCHED_FIFO,
the loop threads of the sim and the controller, and their processes' DDS threads, run at
real-time priority 50 once set up (``UR10_RT_PRIORITY``;
:func:`ur10_ros.ros_node.raise_thread_priority`), as ros2_control / ur_robot_driver run
theirs. In ``--lockstep`` nothing is real time and the loop runs flat out: no priority, so
that the recorder keeps up.

Output: ``DIR/bag`` (rosbag2, MCAP), ``DIR/logs/<node>.log``, ``DIR/scenario.yaml`` (the
file used), ``DIR/graph.json`` (exit codes, CPU seconds per process, timing). Exit status 0
only if every node exited 0; 1 if a node failed, 2 for bad arguments, 130 when interrupted.

It runs ``ros2 run <pkg> <exe>`` when ``ros2`` is on PATH and the installed executable
(``<prefix>/lib/<pkg>/<exe>``, which is what ``ros2 run`` runs) otherwise. The caller's
ROS_DOMAIN_ID and discovery range are used when set; else ROS's default domain (0), with
discovery on this machine only. A ROS_DOMAIN_ID that is not an integer from 0 to
:data:`MAX_DOMAIN_ID` is refused (exit 2) before anything starts, because Fast DDS maps no
UDP ports to a larger one.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass, field
import json
import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import time
from types import FrameType
from typing import Any, NoReturn

import yaml

from ur10_ros.processes import GraphProcess, ProcessSet
from ur10_ros.ros_node import RT_PRIORITY_ENV
from ur10_ros.status_watch_node import NodeStatus, StatusWatch
from ur10_ros.topics import COMMANDS, JOINT_STATES

LOOP_EXES = ('sim_node', 'controller_node', 'planner_node', 'loop_container')
"""The loop's executables (they get the CPU priority)."""
REALTIME_EXES = ('sim_node', 'controller_node')
"""The executables whose loop thread runs SCHED_FIFO where allowed: the separate sim and
controller, whose answers cross processes. Not the planner (the controller carries its
samples, so they may wait), nor the composed loop_container: it answers by direct calls
within 2 ms without it, and with its threads at SCHED_FIFO its shutdown after the planner's
exit can abort (heap corruption inside rclpy)."""
STOP_ORDER = ('controller_node', 'sim_node', 'loop_container', 'recorder_node')
"""The controller first (the sim then stops on its command timeout), the recorder last."""
PACKAGE_OF = {'sim_node': 'ur10_sim', 'controller_node': 'ur10_controller',
              'planner_node': 'ur10_planner', 'recorder_node': 'ur10_analysis',
              'loop_container': 'ur10_bringup'}
POLL_S = 0.2
"""How often the nodes are checked while the graph runs, s."""
MAX_DOMAIN_ID = 232
"""The largest ROS_DOMAIN_ID Fast DDS maps to UDP ports (its port formula's limit)."""
RECORDER_READY_S = 15.0
"""s to wait for the recorder's first /diagnostics status (its subscriptions exist)."""
FIRST_MESSAGE_S = 10.0
"""s to wait for the recorder's first message of a topic before starting the next node."""
PLANNER_LINE = re.compile(r'\[([a-zA-Z0-9_]*\.)*planner_node\]')
"""A log line of the planner node (``[planner_node]``, ``[arm1.planner_node]``)."""
PLANNER_FINISHED = re.compile(r'\[([a-zA-Z0-9_]*\.)*planner_node\]: finished')
"""The composed planner's last line: its node is destroyed, the loop holds the pose."""


class GraphError(Exception):
    """The graph cannot run or failed: the message says why; ``code`` is the exit status."""

    def __init__(self, message: str, code: int = 1) -> None:
        """A failure with exit status ``code`` (2: bad arguments or setup, 1: a node failed)."""
        super().__init__(message)
        self.code = code


class SignalledError(Exception):
    """SIGINT or SIGTERM reached the supervisor."""


_START_S = time.monotonic()


def log(message: str) -> None:
    """Print a progress line on stderr, with the seconds since the start."""
    print(f'[run_graph {time.monotonic() - _START_S:6.1f}s] {message}', file=sys.stderr,
          flush=True)


def find_share(package: str, relative: str) -> Path | None:
    """The first ``<prefix>/share/<package>/<relative>`` on AMENT_PREFIX_PATH, None if none."""
    for prefix in filter(None, os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)):
        path = Path(prefix) / 'share' / package / relative
        if path.exists():
            return path
    return None


def node_command(package: str, exe: str) -> list[str]:
    """The command line that runs a node: ``ros2 run`` when on PATH, else its installed file.

    Raises:
        GraphError: neither is found (the workspace is not built or not sourced).
    """
    if shutil.which('ros2'):
        return ['ros2', 'run', package, exe]
    for prefix in filter(None, os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)):
        path = Path(prefix) / 'lib' / package / exe
        if os.access(path, os.X_OK):
            return [str(path)]
    raise GraphError(f'executable {package}/{exe} not found (is the workspace built and '
                     'sourced?)', 2)


def loop_priority(lockstep: bool) -> list[str]:
    """The loop nodes' ``nice -n N`` prefix (N: UR10_NICE, default -10), or nothing.

    Nothing when it would not raise their priority here (no permission), when UR10_NICE is
    empty, and in ``lockstep`` (not real time).
    """
    value = os.environ.get('UR10_NICE', '-10')
    if lockstep or not value:
        return []
    try:
        got = subprocess.run(['nice', '-n', value, 'nice'], capture_output=True, text=True,
                             check=True, timeout=10).stdout.strip()
        if int(got) < os.getpriority(os.PRIO_PROCESS, 0):
            return ['nice', '-n', value]
    except (OSError, ValueError, subprocess.SubprocessError):
        pass
    return []


def realtime_priority(lockstep: bool) -> str:
    """The SCHED_FIFO priority the sim and the controller give their loop threads ('' none).

    UR10_RT_PRIORITY (default 50, as ros2_control's controller manager uses), when this
    machine allows it (CAP_SYS_NICE: ``chrt`` can set it); never in ``lockstep``. An empty
    UR10_RT_PRIORITY disables it.
    """
    value = os.environ.get(RT_PRIORITY_ENV, '50')
    if lockstep or not value or not _allowed(['chrt', '-f', value, 'true']):
        return ''
    return value


def _allowed(cmd: list[str]) -> bool:
    """True when ``cmd`` runs and exits 0 (a priority this process may give)."""
    try:
        return subprocess.run(cmd, capture_output=True, timeout=10).returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False


def read_yaml(path: Path) -> dict[str, Any]:
    """A parameter file's document (a mapping; {} if empty).

    Raises:
        GraphError: it cannot be read or is not a YAML mapping.
    """
    try:
        doc = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as err:
        raise GraphError(f'cannot read {path}: {err}', 2) from err
    if not isinstance(doc, dict):
        raise GraphError(f'{path}: not a parameter file (a mapping of node names)', 2)
    return doc


def parameters_of(doc: dict[str, Any], *keys: str) -> dict[str, Any]:
    """The ``ros__parameters`` of the sections ``keys`` of a parameter file, later ones winning."""
    merged: dict[str, Any] = {}
    for key in keys:
        section = doc.get(key) or {}
        merged.update((section.get('ros__parameters') if isinstance(section, dict) else None)
                      or {})
    return merged


def namespaced(doc: dict[str, Any], ns: str) -> dict[str, Any]:
    """The parameter file with each node section keyed to the node's full name in ``ns``.

    A params file's ``sim_node:`` section applies to the node of that name in the root
    namespace only; ``/**`` sections, ``ur10_scenario`` and keys already in ``ns`` are kept.
    """
    out = {}
    for key, section in doc.items():
        name = str(key)
        if name == 'ur10_scenario' or name.startswith('/**') or name.startswith(ns + '/'):
            out[name] = section
        else:
            out[f'{ns}/{name.lstrip("/")}'] = section
    return out


@dataclass
class Options:
    """The command line, checked."""

    scenario: str
    output_dir: Path
    settle_time_s: float | None
    record: bool
    timeout_s: float
    lockstep: bool
    composed: bool
    namespace: str


def parse_args(argv: list[str] | None) -> Options:
    """Read the command line (argparse exits 2 with a message on a bad one).

    Raises:
        GraphError: an option's value is invalid.
    """
    p = argparse.ArgumentParser(prog='run_graph', description=__doc__.split('\n')[0],
                                epilog='See the module docstring (ur10_bringup.run_graph) or '
                                'docs/running.md.')
    p.add_argument('--scenario', required=True, help='scenario name (share/ur10_bringup/config/'
                   'scenarios/NAME.yaml) or parameter file')
    p.add_argument('--output-dir', required=True, type=Path, help='folder of the run (bag, '
                   'logs, graph.json); its bag must not exist yet')
    p.add_argument('--settle-time', type=float, default=None, help='s after the motion before '
                   "stopping (default: the scenario's settle_time)")
    p.add_argument('--no-record', dest='record', action='store_false', help='no recorder_node')
    p.add_argument('--timeout', type=float, default=300.0, help='s the planner may run '
                   '(default 300)')
    p.add_argument('--lockstep', action='store_true', help='deterministic, on the sim clock')
    p.add_argument('--separate', dest='composed', action='store_false',
                   help='sim, controller and planner each a process of its own')
    p.add_argument('--namespace', default='', help='run the whole graph in namespace /NS')
    a = p.parse_args(argv)
    ns = ''
    if a.namespace:
        ns = '/' + a.namespace.strip('/')
        if ns == '/' or not re.fullmatch(r'(/[a-zA-Z_][a-zA-Z0-9_]*)+', ns):
            raise GraphError(f'--namespace: not a ROS namespace: {a.namespace}', 2)
    for name, value in (('--settle-time', a.settle_time), ('--timeout', a.timeout)):
        if value is not None and not (value >= 0.0 and value < float('inf')):
            raise GraphError(f'{name} must be a finite number of seconds >= 0, got {value}', 2)
    return Options(a.scenario, a.output_dir, a.settle_time, a.record, a.timeout, a.lockstep,
                   a.composed, ns)


@dataclass
class Graph:
    """One run of the graph: its options, files and processes."""

    opt: Options
    procs: ProcessSet
    scenario_file: Path  # the parameter file the nodes get
    overrides: Path
    node_args: list[str]
    nice: list[str]
    rt_priority: str
    watch: StatusWatch | None = None  # the nodes' /diagnostics (with a recorder)
    by_exe: dict[str, GraphProcess] = field(default_factory=dict)
    cpu_s: dict[str, float] = field(default_factory=dict)

    def start(self, exe: str, *extra: str) -> GraphProcess:
        """Start node ``exe`` with the parameter files (its log: logs/<exe>.log)."""
        cmd = [*node_command(PACKAGE_OF[exe], exe), '--ros-args',
               '--params-file', str(self.scenario_file), '--params-file', str(self.overrides),
               *self.node_args, *extra]
        env = {k: v for k, v in os.environ.items() if k != RT_PRIORITY_ENV}
        if self.rt_priority and exe in REALTIME_EXES:
            env[RT_PRIORITY_ENV] = self.rt_priority
        proc = self.procs.start(exe, cmd, env, nice=self.nice if exe in LOOP_EXES else ())
        self.by_exe[exe] = proc
        log(f'started {exe} (pid {proc.pid})')
        return proc

    def recorder_status(self, ready: Callable[[NodeStatus], bool], timeout_s: float
                        ) -> NodeStatus | None:
        """Wait for a /diagnostics status of the recorder that satisfies ``ready``.

        Returns None after ``timeout_s`` s without one.

        Raises:
            GraphError: the recorder (or another node) exited meanwhile.
        """
        assert self.watch is not None
        return self.watch.wait_for(f'{self.opt.namespace}/recorder_node', ready, timeout_s,
                                   lambda: self.check_alive('at start'))

    def wait_recorded(self, topic: str) -> None:
        """Wait until the recorder reports a message of ``topic`` on /diagnostics.

        ``topic`` is relative to the graph's namespace. After FIRST_MESSAGE_S s it goes on
        with a warning: the bag may then miss the start.
        """
        if not self.opt.record:
            return
        resolved = f'{self.opt.namespace}/{topic}'
        if self.recorder_status(lambda s: s.count(resolved) > 0, FIRST_MESSAGE_S) is None:
            log(f'warning: the recorder reported no {resolved} within {FIRST_MESSAGE_S:g} s; '
                'the bag may miss the start')

    def check_alive(self, during: str) -> None:
        """Raise if a node other than the separate planner has exited.

        Raises:
            GraphError: one has (its exit code and last log lines in the message).
        """
        for exe, proc in self.by_exe.items():
            if exe != 'planner_node' and not proc.alive():
                lines = '\n'.join(proc.text().splitlines()[-15:])
                raise GraphError(f'{exe} exited {during} (code {proc.code}); last log lines:\n'
                                 f'{lines}')

    def planner_done(self) -> bool:
        """The planner finished: its process exited, or (composed) its node was destroyed."""
        if not self.opt.composed:
            return not self.by_exe['planner_node'].alive()
        return PLANNER_FINISHED.search(self.by_exe['loop_container'].text()) is not None

    def planner_line(self) -> str:
        """The planner's last log line (for progress output)."""
        proc = self.by_exe['loop_container' if self.opt.composed else 'planner_node']
        lines = [line for line in proc.text().splitlines() if PLANNER_LINE.search(line)]
        return lines[-1][:110] if lines else 'starting'

    def stop(self, exe: str) -> None:
        """Stop node ``exe``: SIGINT, SIGTERM after 10 s, SIGKILL 5 s later.

        Its CPU time is read just before (:attr:`cpu_s`).
        """
        proc = self.by_exe.get(exe)
        if proc is None:
            return
        if proc.alive():
            self.cpu_s[exe] = proc.cpu_seconds()
        stopped = proc.stop(signal.SIGINT, timeout=10.0, term_timeout=5.0)
        if stopped.by not in ('', 'SIGINT'):
            log(f'warning: {exe} ignored SIGINT; it ended by {stopped.by}')

    def stop_every_node(self) -> None:
        """Stop every node still running, the loop before the recorder."""
        for exe in [*STOP_ORDER, *self.by_exe]:
            if exe in self.by_exe and self.by_exe[exe].alive():
                self.stop(exe)


def prepare(opt: Options) -> tuple[Path, Path, Path, float, float]:
    """Check the inputs and write the run's files.

    Returns:
        (scenario file given, parameter file the nodes get, overrides file, settle time s,
        the planner's hold_time s).

    Raises:
        GraphError: the scenario is missing or unreadable, or the output folder is unusable.
    """
    given = Path(opt.scenario)
    if not given.is_file():
        found = find_share('ur10_bringup', f'config/scenarios/{opt.scenario}.yaml')
        if found is None:
            raise GraphError(f"no scenario '{opt.scenario}' (neither a file nor share/"
                             f'ur10_bringup/config/scenarios/{opt.scenario}.yaml)', 2)
        given = found
    doc = read_yaml(given)
    settle = opt.settle_time_s
    if settle is None:
        settle = float(parameters_of(doc, 'ur10_scenario').get('settle_time', 10.0))
    out = opt.output_dir
    try:
        (out / 'logs').mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise GraphError(f'cannot create {out}: {err}', 2) from err
    if (out / 'bag').exists():
        raise GraphError(f'{out / "bag"} exists already: choose a new --output-dir', 2)
    shutil.copyfile(given, out / 'scenario.yaml')
    scenario_file = given
    ns = opt.namespace
    if ns:
        doc = namespaced(doc, ns)
        scenario_file = out / 'scenario_ns.yaml'
        scenario_file.write_text(yaml.safe_dump(doc, sort_keys=False))
    key = f'{ns}/' if ns else ''
    hold = float(parameters_of(doc, '/**', 'planner_node', '/planner_node',
                               f'{ns}/planner_node').get('hold_time', 1.0))
    # The planner starts moving once its subscribers are there: the recorder, and with
    # separate processes the controller (composed, the controller takes the samples by
    # direct calls).
    planner: dict[str, Any] = {'exit_when_done': True,
                               'wait_for_subscribers': int(opt.record) + int(not opt.composed)}
    overrides: dict[str, Any] = {f'{key}planner_node': {'ros__parameters': planner}}
    if opt.lockstep:
        planner.update(hold_time=hold + settle, use_sim_time=True, lockstep=True)
        overrides[f'{key}controller_node'] = {'ros__parameters': {'use_sim_time': True,
                                                                  'lockstep': True}}
        overrides[f'{key}sim_node'] = {'ros__parameters': {'lockstep': True}}
    path = out / 'graph_overrides.yaml'
    path.write_text('# Written by run_graph: parameters it adds to the scenario file (applied '
                    'after it).\n' + yaml.safe_dump(overrides, sort_keys=False))
    return given, scenario_file, path, settle, hold


def run(opt: Options) -> int:
    """Run the graph once (see the module docstring); the exit status.

    Every node it started is stopped before it returns.

    Raises:
        GraphError: the run cannot start (bad scenario, output folder).
        SignalledError: SIGINT or SIGTERM came before any node was started.
    """
    given, scenario_file, overrides, settle, _ = prepare(opt)
    out = opt.output_dir
    node_args: list[str] = []
    if opt.namespace:
        node_args = ['-r', f'__ns:={opt.namespace}']
        if opt.lockstep:  # each lockstep graph steps on a sim clock of its own
            node_args += ['-r', f'/clock:={opt.namespace}/clock']
    env = os.environ
    log(f'ROS_DOMAIN_ID={env["ROS_DOMAIN_ID"]}, discovery '
        f'{env["ROS_AUTOMATIC_DISCOVERY_RANGE"]}; to watch from another terminal: '
        f'ROS_DOMAIN_ID={env["ROS_DOMAIN_ID"]} ROS_AUTOMATIC_DISCOVERY_RANGE='
        f'{env["ROS_AUTOMATIC_DISCOVERY_RANGE"]} ros2 topic echo {opt.namespace}/joint_states')
    graph = Graph(opt, ProcessSet(out / 'logs'), scenario_file, overrides, node_args,
                  loop_priority(opt.lockstep), realtime_priority(opt.lockstep))
    if graph.rt_priority and not opt.composed:
        log(f'--separate: the loop threads of sim_node and controller_node at SCHED_FIFO '
            f'priority {graph.rt_priority} ({RT_PRIORITY_ENV}= disables it)')
    try:
        return exit_status(lambda: _run(graph, given, settle))
    finally:
        # No second signal may cut the stopping short: each node has its own timeouts.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        graph.stop_every_node()
        if graph.watch is not None:
            graph.watch.close()


def _run(graph: Graph, given: Path, settle: float) -> int:
    opt, out = graph.opt, graph.opt.output_dir
    if opt.record:
        try:
            graph.watch = StatusWatch('run_graph', opt.namespace)
        except Exception as err:  # noqa: BLE001 - rcl refuses the environment (e.g. the domain)
            raise GraphError(f'cannot join the ROS graph to watch /diagnostics: {err}', 2) from err
        # A deep queue: in --lockstep the loop runs flat out and the recorder may lag seconds.
        rec = graph.start('recorder_node', '-p', f'output_dir:={out / "bag"}',
                          '-p', 'queue_depth:=20000',
                          *(['-p', 'use_sim_time:=true'] if opt.lockstep else []))
        # Its first status goes out once its subscriptions exist: start nothing before.
        try:
            ready = graph.recorder_status(lambda s: True, RECORDER_READY_S)
        except GraphError:
            print(rec.text(), file=sys.stderr)
            raise GraphError('recorder_node exited at start', 2) from None
        if ready is None:
            log(f'warning: no /diagnostics status of the recorder within {RECORDER_READY_S:g} '
                's; starting the loop all the same')
    # DDS discovery among processes started together can take seconds: the recorder hears the
    # sim (and the controller) before the planner starts, and the planner waits for its
    # subscribers (the controller, and the recorder) before it moves.
    if opt.composed:
        graph.start('loop_container')
        graph.wait_recorded(JOINT_STATES)
    else:
        graph.start('sim_node')
        graph.wait_recorded(JOINT_STATES)
        graph.start('controller_node')
        graph.wait_recorded(COMMANDS)
        graph.start('planner_node')

    deadline = time.monotonic() + opt.timeout_s
    last_report = 0.0
    while not graph.planner_done():
        graph.check_alive('early')
        now = time.monotonic()
        if now >= deadline:
            raise GraphError(f'planner_node still running after {opt.timeout_s:g} s')
        if now - last_report >= 2.0:
            last_report = now
            log(f'planner running: {graph.planner_line()}')
        time.sleep(POLL_S)
    if opt.composed:
        log('planner_node finished')
    else:
        log(f'planner_node finished (code {graph.by_exe["planner_node"].code})')
    if opt.lockstep:
        log(f"settled for {settle:g} s of sim time (the planner's hold)")
    else:
        log(f'settling for {settle:g} s')
        end = time.monotonic() + settle
        while time.monotonic() < end:
            graph.check_alive('during settling')
            time.sleep(min(POLL_S, max(0.0, end - time.monotonic())))

    for exe in STOP_ORDER:
        if exe in graph.by_exe:
            graph.stop(exe)
            proc = graph.by_exe[exe]
            log(f'stopped {exe} (exit code {proc.code}, {graph.cpu_s.get(exe, 0.0):.2f} s of '
                'CPU)')
    codes = {exe: proc.code for exe, proc in graph.by_exe.items()}
    status = 0
    for exe, code in codes.items():
        if code != 0:
            status = 1
            log(f'error: {exe} exited with code {code}')
    (out / 'graph.json').write_text(json.dumps({
        'exit_codes': codes,
        'cpu_s': {exe: round(cpu, 2) for exe, cpu in graph.cpu_s.items()},
        'mode': 'composed' if opt.composed else 'separate', 'lockstep': opt.lockstep,
        'scenario': str(given), 'namespace': opt.namespace, 'settle_time_s': settle,
        'ros_domain_id': int(os.environ['ROS_DOMAIN_ID']),
        'elapsed_s': round(time.monotonic() - _START_S, 1)}) + '\n')
    if status == 0:
        log(f'all nodes exited cleanly; output in {out}')
    return status


def exit_status(call: Callable[[], int]) -> int:
    """What ``call`` returns, or the exit status of its failure, said on stderr.

    2 (bad arguments or setup) or 1 (a node failed) for a :class:`GraphError`, 130 when
    SIGINT or SIGTERM came.
    """
    try:
        return call()
    except GraphError as err:
        log(f'error: {err}')
        return err.code
    except SignalledError:
        log('interrupted: stopping every node')
        return 130


def _interrupt(signum: int, _frame: FrameType | None) -> NoReturn:
    raise SignalledError(signal.Signals(signum).name)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ros2 run ur10_bringup run_graph``; the exit status."""
    for name, default in (('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST'), ('ROS_DOMAIN_ID', '0')):
        if not os.environ.get(name):
            os.environ[name] = default
    domain = os.environ['ROS_DOMAIN_ID']
    if not (domain.isdigit() and int(domain) <= MAX_DOMAIN_ID):
        log(f'error: ROS_DOMAIN_ID must be an integer from 0 to {MAX_DOMAIN_ID}, got {domain!r}')
        return 2
    # Set even when SIGINT was ignored at the start (a background job of a script): Ctrl-C
    # and a supervisor's SIGINT must stop the graph. The nodes start with the default action
    # (exec resets a handled signal).
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        return exit_status(lambda: run(parse_args(argv)))
    finally:
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


if __name__ == '__main__':
    sys.exit(main())
