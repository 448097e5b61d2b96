"""The graph tests' harness: their ROS domains, their processes, the bag they record.

Every test module of this package that starts processes imports it (conftest.py puts this
directory on ``sys.path``) instead of keeping launch, stop and bag-reading helpers of its own:

* :func:`ros_domain` gives each module its ROS_DOMAIN_ID (the table :data:`DOMAINS`);
  :func:`ros_env` the environment of a ROS process on it (localhost discovery only);
* :class:`Processes` starts processes, each in a process group of its own with its output in
  a log file, and stops every one still running when the block ends (``with``);
  :class:`Proc` is one of them: wait for a log line, send a signal, stop it (SIGINT, then
  SIGTERM, then SIGKILL, each after a timeout) and get its exit code and output;
* :func:`wait_until`, :func:`poll_until`, :func:`wait_for_file`, :func:`wait_for_node` wait
  for a condition, failing early with the log of a process that died meanwhile;
* :func:`read_bag` reads a recorded bag with ur10_analysis's reader (the one the analysis
  uses, integer ns stamps) into arrays sorted for joins on stamps; :func:`stamp_index` is
  that join; :func:`desired_in_force` is the desired sample eq 52 uses at a stamp;
* :func:`controller_states` reads controller_node's own report of each answer (its
  ``controller_state``: the joint state, the desired sample used, the command) and checks it
  against the bag's joint states and desired samples; :func:`block_in` finds a run of
  commands in the commands topic.

Processes are signalled by their process group id (the group of a process this harness
started), never by name.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
import contextlib
from dataclasses import dataclass, field
import os
from pathlib import Path
import re
import signal
import sys
import threading
import time
from typing import Any, TypeVar

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp
import yaml

from ur10_analysis.bag_reader import BagData
from ur10_analysis.bag_reader import read_bag as read_bag_data
from ur10_bringup.run_graph import loop_priority as run_graph_priority
from ur10_bringup.scenario import load_scenario
from ur10_kinematics import forward_kinematics
from ur10_kinematics.rotations import rotation_from_quaternion
from ur10_ros.processes import (  # noqa: F401 (the tests import them from here)
    cpu_seconds,
    GraphProcess,
    pid_alive,
    processes_in_groups,
    ProcessSet,
    Stopped,
)
from ur10_ros.topics import status_node_name

WS = Path(__file__).resolve().parents[3]
INSTALL = WS / 'install'
SCENARIOS = WS / 'src' / 'ur10_bringup' / 'config' / 'scenarios'
SCENARIO = SCENARIOS / 'report_4_3.yaml'
SCENARIO_MODEL = str(load_scenario(SCENARIO).model.name)

LEASE_XML = WS / 'src' / 'ur10_bringup' / 'config' / 'fastdds_lease.xml'
"""The Fast DDS profile scripts/env.sh exports: the participant lease of our processes."""


def lease_s() -> float:
    """The participant lease (s) of our processes: how long a SIGKILLed node's writers stay in
    discovery for the nodes that knew it (docs/security.md)."""
    m = re.search(r'<leaseDuration><sec>(\d+)</sec>', LEASE_XML.read_text())
    assert m, f'no leaseDuration in {LEASE_XML}'
    return float(m.group(1))
"""Joint convention of the scenario's joint states (its nodes' ``model``)."""
PACKAGE_OF = {'sim_node': 'ur10_sim', 'controller_node': 'ur10_controller',
              'planner_node': 'ur10_planner', 'recorder_node': 'ur10_analysis',
              'salvage_bag': 'ur10_analysis', 'analyze_bag': 'ur10_analysis',
              'loop_container': 'ur10_bringup', 'run_graph.sh': 'ur10_bringup'}
EXES = {exe: INSTALL / pkg / 'lib' / pkg / exe for exe, pkg in PACKAGE_OF.items()}
"""The installed executables (what ``ros2 run <package> <exe>`` runs)."""
RUN_GRAPH = EXES['run_graph.sh']
LOOP_NODES = ('sim_node', 'controller_node', 'planner_node')
LOG_LINE = re.compile(r'\[(\d+\.\d+)\] \[([\w/.]+)\]: (.*)')
STARTED = re.compile(r'started (\w+) \(pid (\d+)\)')  # run_graph.sh's line per process
NS = 1_000_000_000

T = TypeVar('T')


# ---------------------------------------------------------------------------------------------
# ROS domains

DOMAINS: dict[str, tuple[int, int, int]] = {
    # module: (first domain, choices, domains per run). A module with several choices takes
    # the one of its process id (first + (pid % choices) * per_run): two checkouts testing
    # at once then rarely meet; one with one choice is fixed (a second run of it on the same
    # machine at the same time would share its graph).
    'composition': (41, 9, 1),       # 41..49
    'end_to_end': (51, 16, 3),       # 51..98: recorded run, dying node, SIGINT to the script
    'ros_native': (99, 2, 1),        # 99..100
    'load': (224, 1, 1),
    'singularities': (225, 1, 3),    # 225 wrist, 226 elbow, 227 shoulder
    'programs': (228, 1, 1),
    'two_hosts': (229, 1, 1),        # inside its own network namespaces
    'faults': (230, 1, 1),
    'lockstep_faults': (231, 1, 1),
    'namespaces': (232, 1, 1),       # 232: the largest id Fast DDS's port mapping allows
}
"""The ROS_DOMAIN_ID blocks of this package's graph tests, apart from each other.

The node tests of the other packages pick their own (not from here): ur10_sim's
test_sim_node 1..50 (by pid, so it can meet composition's 41..49), the planner's and the
recorder's tests 101..200, ur10_controller's test_controller_node 201..230 (by pid: it can
meet load, singularities, two_hosts and faults). run_tests.sh runs the modules one after
another, so only two test runs at once on one machine can meet there."""

OTHER_PACKAGES_DOMAINS = {'ur10_sim': (1, 50), 'ur10_planner, ur10_analysis': (101, 200),
                          'ur10_controller': (201, 230)}
"""Inclusive domain ranges the other packages' node tests use (documentation, checked)."""


def ros_domain(module: str, index: int = 0, pid: int | None = None) -> int:
    """The ROS_DOMAIN_ID of a graph test module (its ``index``-th if it uses several).

    Args:
        module: a key of :data:`DOMAINS` (the module's name without ``test_``).
        index: which of the module's domains for one run (0 <= index < per_run).
        pid: the process id that picks among the choices (default: this process's).

    Returns:
        The domain id, e.g. ``ros_domain('singularities', 1) == 226``.
    """
    first, choices, per_run = DOMAINS[module]
    assert 0 <= index < per_run, f'{module} has {per_run} domains per run, not {index + 1}'
    return first + ((os.getpid() if pid is None else pid) % choices) * per_run + index


def ros_env(domain: int, base: dict[str, str] | None = None) -> dict[str, str]:
    """The environment of scripts/env.sh on ROS_DOMAIN_ID ``domain`` (localhost discovery),
    made complete if pytest was started without it."""
    env = dict(os.environ if base is None else base, ROS_DOMAIN_ID=str(domain),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    prefixes = [p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    for pkg in sorted(p.name for p in INSTALL.iterdir() if (p / 'share').is_dir()):
        if str(INSTALL / pkg) not in prefixes:
            prefixes.insert(0, str(INSTALL / pkg))
    if sys.prefix not in prefixes:
        prefixes.append(sys.prefix)
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(prefixes)
    env['PATH'] = os.pathsep.join([str(Path(sys.executable).parent), env.get('PATH', '')])
    env.setdefault('ROS_LOG_DIR', str(Path(env.get('TMPDIR', '/tmp')) / 'ur10_ros_log'))
    return env


def loop_priority() -> list[str]:
    """The loop nodes' ``nice`` prefix, as run_graph gives them (real time: not lockstep)."""
    return run_graph_priority(lockstep=False)


# ---------------------------------------------------------------------------------------------
# Processes


class Proc(GraphProcess):
    """One process started by :class:`Processes` (ur10_ros.processes' GraphProcess), with the
    waits of a test: each fails the test, with the process's log, instead of returning."""

    def line_time(self, needle: str) -> float | None:
        """Wall time (s) of its first ROS log line whose message contains ``needle``."""
        for line in self.text().splitlines():
            m = LOG_LINE.search(line)
            if m and needle in m.group(3):
                return float(m.group(1))
        return None

    def wait_log(self, needle: str, timeout: float = 30.0, alive: Iterable[Proc] = ()) -> float:
        """Wait for a line of its output containing ``needle``, while it and ``alive`` run.

        Returns:
            The wall time (s) of the line: its ROS log time, or when it was seen for a line
            that is not a ROS log line.
        """
        def found() -> float | None:
            text = self.text()
            if needle not in text:
                return None
            return self.line_time(needle) or time.time()

        return wait_until(found, timeout, f'{needle!r} in the log of {self.name}',
                          alive=[self, *alive])

    def send(self, sig: int, group: bool = True) -> float:
        """Send ``sig`` to its process group (or to its pid only); the wall time of the send."""
        assert self.alive(), f'{self.name} is not running ({self.code}):\n{self.tail()}'
        t = time.time()
        self.kill(sig, group)
        return t

    def signal_and_wait(self, sig: int, timeout: float = 20.0) -> float:
        """Send ``sig`` to its group and wait for its exit (a test fails if it ignores it).

        Returns:
            The wall time of the send, s.
        """
        t = self.send(sig)
        if self.wait(timeout) is None:
            self.stop(signal.SIGKILL, timeout=10.0)
            pytest.fail(f'{self.name} ignored {signal.Signals(sig).name} for {timeout} s:\n'
                        f'{self.tail()}')
        return t

    def wait_exit(self, timeout: float) -> int:
        """Wait for it to exit by itself; its exit code (a test fails after ``timeout`` s,
        and it is stopped)."""
        code = self.wait(timeout)
        if code is None:
            self.stop()
            pytest.fail(f'{self.name} still running after {timeout} s:\n{self.tail()}')
        return code

    def started_nodes(self) -> dict[str, int]:
        """The processes a run_graph reported starting (``started <exe> (pid <pid>)``):
        exe -> pid (each the leader of a process group of its own)."""
        return {m.group(1): int(m.group(2)) for m in STARTED.finditer(self.text())}


class Processes(ProcessSet):
    """The processes a fixture or test starts (ur10_ros.processes' ProcessSet, its logs in
    ``<out>/logs``); every one still running when the ``with`` block ends (or at
    :meth:`stop_all`) is stopped by its process group id.

    Args:
        out: folder of the logs (``<out>/logs/<name>.log``, ``<name>.1.log`` for a second
            process of that name, ...).
        env: environment of the processes (default: this process's).
        cwd: their working directory (default: this process's).
        prefix: put before every command (``ip netns exec <ns>``).
    """

    def __init__(self, out: Path, env: dict[str, str] | None = None, cwd: Path | None = None,
                 prefix: Sequence[str] = ()) -> None:
        """Nothing is started yet; the log folder is made."""
        super().__init__(out / 'logs', env, cwd, prefix)
        self.out = out
        self.nice = loop_priority()
        """Put before the loop nodes' commands by :meth:`node` (``[]`` to run them as is)."""
        self.procs: list[Proc] = []  # type: ignore[assignment]  (start makes Procs)

    def __enter__(self) -> Processes:
        """Start using it (``with Processes(...) as procs:``)."""
        return self

    def start(self, name: str, cmd: Sequence[str], env: dict[str, str] | None = None,
              log_name: str | None = None, nice: Sequence[str] = (),
              prefix: Sequence[str] | None = None) -> Proc:
        """Start ``cmd`` as :meth:`ProcessSet.start` does; a :class:`Proc`."""
        started = super().start(name, cmd, env, log_name, nice, prefix)
        proc = Proc(started.name, started.popen, started.log)
        self.procs[-1] = proc
        return proc

    def node(self, exe: str, *ros_args: str, params: Path | None = SCENARIO,
             env: dict[str, str] | None = None, prefix: Sequence[str] | None = None) -> Proc:
        """Start an installed node (``ros2 run``'s executable) with ``--params-file params``
        (None: none) and ``ros_args``; the loop nodes with :attr:`nice`."""
        assert EXES[exe].exists(), f'{EXES[exe]} missing: build the workspace (ur10_env)'
        args = [*(['--params-file', str(params)] if params is not None else []), *ros_args]
        cmd = [str(EXES[exe]), *(['--ros-args', *args] if args else [])]
        return self.start(exe, cmd, env, nice=self.nice if exe in LOOP_NODES else (),
                          prefix=prefix)

    def run_graph(self, *args: str, env: dict[str, str] | None = None,
                  name: str = 'run_graph') -> Proc:
        """Start the installed run_graph.sh with ``args`` (its log: stdout + stderr)."""
        assert RUN_GRAPH.exists(), f'{RUN_GRAPH} missing: build the workspace (ur10_env)'
        return self.start(name, [str(RUN_GRAPH), *args], env)

    def stop_all(self, grace: float = 10.0) -> None:
        """Stop every process still running (:meth:`ProcessSet.stop_all`). Then SIGKILL the
        node groups a run_graph reported if one of them still runs a program of this
        workspace (a supervisor killed before it could stop them leaves them)."""
        super().stop_all(grace)
        for p in self.procs:
            for pgid in p.started_nodes().values():
                if our_group_alive(pgid):
                    try:
                        os.killpg(pgid, signal.SIGKILL)
                    except ProcessLookupError:
                        pass


def our_group_alive(pgid: int) -> bool:
    """True while a process of group ``pgid`` runs a program of this workspace's install (a
    recycled group id of somebody else's is never signalled)."""
    return any(str(INSTALL) in cmdline for cmdline in processes_in_groups([pgid]))


# ---------------------------------------------------------------------------------------------
# Waiting


def poll_until(cond: Callable[[], Any], timeout: float, period: float = 0.05) -> bool:
    """True as soon as ``cond()`` is true, False if it is not within ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(period)
    return bool(cond())


def wait_until(cond: Callable[[], T | None], timeout: float, what: str,
               alive: Iterable[Proc] = (), period: float = 0.05) -> T:
    """Wait until ``cond()`` gives a true value and return it; fail (with their logs) when
    one of ``alive`` has exited meanwhile, or after ``timeout`` s."""
    watched = list(alive)
    deadline = time.monotonic() + timeout
    while True:
        value = cond()
        if value:
            return value
        for p in watched:
            if not p.alive():
                pytest.fail(f'{p.name} exited ({p.code}) while waiting for {what}:\n{p.tail()}')
        if time.monotonic() >= deadline:
            logs = ''.join(f'\n--- {p.name}:\n{p.tail(1500)}' for p in watched)
            pytest.fail(f'no {what} within {timeout} s{logs}')
        time.sleep(period)


def future_result(future: Any, timeout: float, what: str) -> Any:
    """Wait up to ``timeout`` s for an rclpy future (another thread spins it); its result."""
    return wait_until(lambda: future.result() if future.done() else None, timeout, what)


def wait_for_file(path: Path, timeout: float = 30.0, alive: Iterable[Proc] = ()) -> Path:
    """Wait until ``path`` exists (while ``alive`` run); return it."""
    return wait_until(lambda: path if path.exists() else None, timeout, f'file {path}', alive)


def wait_for_node(node: Any, name: str, timeout: float = 40.0, alive: Iterable[Proc] = (),
                  namespace: str = '/') -> None:
    """Wait until the rclpy node ``node`` sees a node ``namespace``/``name`` in its graph."""
    wait_until(lambda: (name, namespace) in node.get_node_names_and_namespaces(), timeout,
               f'node {name!r} in the graph', alive)


def write_ur_params(path: Path, sections: dict[str, dict[str, Any]]) -> Path:
    """Write a params file at ``path``: each node section (name -> parameters) and a ``/**``
    section that sets the UR joint convention for every node; return ``path``."""
    doc: dict[str, Any] = {'/**': {'ros__parameters': {'model': 'ur'}}}
    doc.update({node: {'ros__parameters': values} for node, values in sections.items()})
    path.write_text(yaml.safe_dump(doc))
    return path


def stiff_scenario(source: Path, path: Path, gain: float) -> Path:
    """Write the scenario ``source`` at ``path`` with the controller's Kp = Ko = ``gain`` (1/s).

    For tests of something other than the report's gains: the error after a motion decays as
    exp(-gain t), so a run settles in 0.5 / gain of the time it takes at the report's Kp.
    """
    doc = yaml.safe_load(source.read_text())
    doc['controller_node']['ros__parameters'].update(kp=[gain] * 3, ko=[gain] * 3)
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def wait_for_action_graph(server: Any, joint_states: Callable[[], int], planner: Proc,
                          alive: Iterable[Proc], what: str = '') -> None:
    """Wait until a graph takes motion goals: ``server`` (an rclpy ActionClient) sees its
    execute_motion server, more than 10 joint states have come (``joint_states()`` counts
    them) and ``planner`` has logged its start pose (it plans from it)."""
    watched = list(alive)
    assert server.wait_for_server(timeout_sec=40.0), f'no {what}execute_motion server'
    wait_until(lambda: joint_states() > 10, 20.0, f'{what}joint_states', alive=watched)
    planner.wait_log('start pose', 40.0)


class ContextNode:
    """An rclpy node in a context of its own on ``domain`` (localhost discovery by the
    environment), spun by a thread once :meth:`start` is called (after its subscriptions are
    made): a test's probe that leaves the global context alone."""

    def __init__(self, name: str, domain: int) -> None:
        """Create the node (not spinning yet)."""
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from ur10_ros.testing_node import ros_context
        self._context = contextlib.ExitStack()
        self.context = self._context.enter_context(ros_context(domain))
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)

    def start(self) -> ContextNode:
        """Start spinning the node in its thread."""
        self._thread.start()
        return self

    def _spin(self) -> None:
        while not self._stop.is_set():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - a shutdown race ends the spin
                return

    def close(self) -> None:
        """Stop the thread, destroy the node, shut the context down."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        self._context.close()  # shuts the context down, restores the environment


class JointStateProbe(ContextNode):
    """The newest joint_states message (and how many came), from a probe in this process.

    Best effort with a depth of 1: a probe slower than the loop (Python, thousands of joint
    states a second in lockstep) reads the present, not a backlog a reliable reader would
    work through seconds late.
    """

    def __init__(self, domain: int) -> None:
        """Subscribe and start spinning."""
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        super().__init__('graph_test_probe', domain)
        self.last: Any = None
        self.count = 0
        self.node.create_subscription(
            JointState, 'joint_states', self._on_joint_state,
            QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.start()

    def _on_joint_state(self, msg: Any) -> None:
        self.last = msg
        self.count += 1

    def stamp(self) -> float:
        """Stamp of the newest joint state, s (-1 before the first)."""
        msg = self.last
        return -1.0 if msg is None else msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec

    def wait_for_messages(self, n: int, timeout: float = 20.0) -> None:
        """Wait until it has received ``n`` joint states."""
        wait_until(lambda: self.count >= n, timeout, f'{n} joint_states at the probe')



# ---------------------------------------------------------------------------------------------
# The recorded bag


def _rows(n: int, width: int) -> np.ndarray:
    return np.zeros((n, width))


@dataclass
class Bag:
    """A recorded bag (ur10_analysis.bag_reader) as arrays for joins on stamps.

    Times are integer ns since the epoch (``*_ns``, exact) with float-second views (``js_t``,
    ``js_log``, ...: s since the epoch, for comparisons with wall-clock events; they resolve
    2.4e-7 s). Series with a stamp are sorted by it (stable: log order among equal stamps);
    commands and tracking errors keep the log order, which is the order their one publisher
    sent them in (one writer, one topic, a reliable reader).
    """

    data: BagData
    counts: dict[str, int]  # resolved topic name -> messages
    types: dict[str, str]  # resolved topic name -> message type
    first_log_ns: int
    last_log_ns: int
    js_ns: np.ndarray  # joint_states header stamps
    js_log_ns: np.ndarray
    js_q: np.ndarray  # (N, 6) rad, ur10_kinematics.JOINT_NAMES order (mapped by name)
    js_qd: np.ndarray  # (N, 6) rad/s
    cmd: np.ndarray  # (M, 6) rad/s, log order
    cmd_log_ns: np.ndarray
    des_ns: np.ndarray  # desired_pose stamps
    des_log_ns: np.ndarray
    des_p: np.ndarray  # (K, 3) m
    des_quat: np.ndarray  # (K, 4) (x, y, z, w)
    tw_ns: np.ndarray  # desired_twist stamps
    tw_log_ns: np.ndarray
    tw: np.ndarray  # (K, 6) [v; w], m/s, rad/s
    err_ns: np.ndarray  # controller_state stamps (= the joint state answered) where the law
    # ran, log order
    err_log_ns: np.ndarray
    err: np.ndarray  # (E, 6) [ep; eo], m, rad
    tcp_ns: np.ndarray  # tcp_pose stamps, log order
    tcp_p: np.ndarray  # (P, 3) m
    tcp_quat: np.ndarray  # (P, 4) (x, y, z, w)
    diag: list[tuple[float, str, str, dict[str, str], float]] = field(default_factory=list)
    """Every /diagnostics status: (log time s, name, message, values, stamp s), log order."""
    path_starts_ns: list[int] = field(default_factory=list)
    """The first pose stamp of every planned_path (log order): each plan's t = 0."""

    js_t = property(lambda self: self.js_ns * 1e-9)
    js_log = property(lambda self: self.js_log_ns * 1e-9)
    cmd_log = property(lambda self: self.cmd_log_ns * 1e-9)
    des_t = property(lambda self: self.des_ns * 1e-9)
    des_log = property(lambda self: self.des_log_ns * 1e-9)
    tw_t = property(lambda self: self.tw_ns * 1e-9)
    err_t = property(lambda self: self.err_ns * 1e-9)
    err_log = property(lambda self: self.err_log_ns * 1e-9)
    tcp = property(lambda self: np.hstack([self.tcp_p, self.tcp_quat]))
    states = property(lambda self: self.data.controller_state)
    """controller_node's controller_state (ur10_analysis ControllerStates, log order)."""

    def status(self, node: str, by_stamp: bool = False
               ) -> list[tuple[float, str, str, dict[str, str]]]:
        """(time s, status value, message, values) of a node's /diagnostics (any namespace):
        the recorder's log time, or with ``by_stamp`` the report's stamp (the node's clock
        when it published: free of the recorder's lag)."""
        return [(stamp if by_stamp else t, v.get('status', ''), m, v)
                for t, name, m, v, stamp in self.diag if status_node_name(name) == node]


_bags: dict[Path, Bag] = {}


def read_bag(path: Path, namespace: str = '') -> Bag:
    """Read a bag (folder) of the graph with ur10_analysis.bag_reader into a :class:`Bag`;
    each bag is read once per test session."""
    key = Path(path).resolve()
    if key in _bags and not namespace:
        return _bags[key]
    d = read_bag_data(key, namespace)
    logs = [t.t_log_ns for t in d.topics.values() if len(t.t_log_ns)]
    no_ns = np.zeros(0, dtype=np.int64)

    def by_stamp(stamps: np.ndarray, *cols: np.ndarray) -> list[np.ndarray]:
        order = np.argsort(stamps, kind='stable')
        return [stamps[order], *(c[order] for c in cols)]

    js = d.joint_states
    if js is not None:
        js_ns, js_log, js_q, js_qd = by_stamp(js.t_stamp_ns, js.t_log_ns, js.q, js.qd)
    else:
        js_ns, js_log, js_q, js_qd = no_ns, no_ns, _rows(0, 6), _rows(0, 6)
    dp = d.desired_pose
    if dp is not None:
        des_ns, des_log, des_p, des_quat = by_stamp(dp.t_stamp_ns, dp.t_log_ns, dp.p, dp.quat)
    else:
        des_ns, des_log, des_p, des_quat = no_ns, no_ns, _rows(0, 3), _rows(0, 4)
    dt = d.desired_twist
    if dt is not None:
        tw_ns, tw_log, tw = by_stamp(dt.t_stamp_ns, dt.t_log_ns,
                                     np.hstack([dt.linear, dt.angular]))
    else:
        tw_ns, tw_log, tw = no_ns, no_ns, _rows(0, 6)
    te, tcp, cmd = d.tracking_error, d.tcp_pose, d.commands
    bag = Bag(
        d, {t.name: t.count for t in d.topics.values()},
        {t.name: t.msgtype for t in d.topics.values()},
        int(min(x.min() for x in logs)) if logs else 0,
        int(max(x.max() for x in logs)) if logs else 0,
        js_ns, js_log, js_q, js_qd,
        cmd.qd if cmd is not None else _rows(0, 6),
        cmd.t_log_ns if cmd is not None else no_ns,
        des_ns, des_log, des_p, des_quat, tw_ns, tw_log, tw,
        te.t_stamp_ns if te is not None else no_ns, te.t_log_ns if te is not None else no_ns,
        np.hstack([te.linear, te.angular]) if te is not None else _rows(0, 6),
        tcp.t_stamp_ns if tcp is not None else no_ns,
        tcp.p if tcp is not None else _rows(0, 3), tcp.quat if tcp is not None else _rows(0, 4),
        [(r.t_log_ns * 1e-9, r.name, r.message, r.values, r.t_stamp_ns * 1e-9)
         for r in d.diagnostics],
        [int(p.t_stamp_ns[0]) for p in d.planned_paths])
    if not namespace:
        _bags[key] = bag
    return bag


def stamp_index(sorted_ns: np.ndarray, stamps_ns: np.ndarray, what: str = 'stamp') -> np.ndarray:
    """The join on stamps: for each of ``stamps_ns``, the index of the equal stamp in
    ``sorted_ns`` (sorted); fails if one has none (ns, exactly: no tolerance)."""
    stamps_ns = np.asarray(stamps_ns, dtype=np.int64)
    assert len(sorted_ns) or not len(stamps_ns), f'no {what} to join with'
    i = np.minimum(np.searchsorted(sorted_ns, stamps_ns), max(len(sorted_ns) - 1, 0))
    missing = sorted_ns[i] != stamps_ns
    assert not np.any(missing), (f'{int(np.sum(missing))} {what}s have no equal stamp, e.g. '
                                 f'{stamps_ns[missing][:3].tolist()} ns')
    return i


def lockstep_vs_offline(out: Path, namespace: str = '') -> tuple[Any, int, float]:
    """Compare a lockstep run_graph.sh output folder with the offline simulation.

    Returns ``(scenario, steps, max |q_graph - q_offline| rad)`` over the joint states the
    controller answered (from the first one of the motion).
    """
    from ur10_bringup.offline import motion_start, simulate
    sc = load_scenario(out / 'scenario.yaml')
    bag = read_bag(out / 'bag', namespace=namespace)
    assert bag.path_starts_ns, 'no planned_path in the bag'
    k = offline_steps(bag.js_ns, bag.path_starts_ns[0], sc.sim.rate_hz,
                      int(round(motion_start(sc) * sc.sim.rate_hz)))
    use = (k >= 0) & (bag.js_ns <= bag.err_ns.max())
    res = simulate(sc, total_time=(int(k[use].max()) + 1) / sc.sim.rate_hz)
    return sc, int(use.sum()), float(np.abs(bag.js_q[use] - res.q[k[use]]).max())


def offline_steps(stamps_ns: np.ndarray, path_start_ns: int, rate_hz: float,
                  start_step: int) -> np.ndarray:
    """Step k of the offline simulation (ur10_bringup.offline) of each lockstep stamp: the
    graph's motion starts at its plan's first stamp, the offline one at step ``start_step``
    (motion_start x rate). Fails unless every stamp is on the step grid, exactly."""
    dt_ns = int(round(NS / rate_hz))
    off = np.asarray(stamps_ns, dtype=np.int64) - path_start_ns
    assert np.all(off % dt_ns == 0), 'sim time is off the step grid'
    return off // dt_ns + start_step


# ---------------------------------------------------------------------------------------------
# Errors and the desired samples eq 52 uses


def siciliano_eo(R_des: np.ndarray, R_act: np.ndarray) -> np.ndarray:
    """eo = 1/2 (n_e x n_d + s_e x s_d + a_e x a_d), rad, base axes; batch (N, 3, 3)."""
    return 0.5 * sum(np.cross(R_act[..., :, k], R_des[..., :, k]) for k in range(3))


def desired_at(b: Bag, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Desired position (m) and rotation interpolated at the stamps t (s, inside the span):
    the path itself, independently of how a controller holds its samples."""
    p = np.column_stack([np.interp(t, b.des_t, b.des_p[:, k]) for k in range(3)])
    R = Slerp(b.des_t, Rotation.from_quat(b.des_quat))(t).as_matrix()
    return p, R


def fk_tracking_error(b: Bag, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """|ep| (m), |eo| (rad) at the joint_states stamps in [t0, t1] s (and in the desired
    span): FK of joint_states against desired_pose interpolated at the stamps."""
    inside = (b.js_t >= max(t0, b.des_t[0])) & (b.js_t <= min(t1, b.des_t[-1]))
    t = b.js_t[inside]
    T_act = forward_kinematics(b.js_q[inside], SCENARIO_MODEL)
    p_des, R_des = desired_at(b, t)
    ep = np.linalg.norm(p_des - T_act[:, :3, 3], axis=1)
    eo = np.linalg.norm(siciliano_eo(R_des, T_act[:, :3, :3]), axis=1)
    return t, ep, eo


@dataclass(frozen=True)
class DesiredSamples:
    """The desired samples of a bag with both halves: pose and twist of one stamp."""

    ns: np.ndarray  # stamps, sorted
    p: np.ndarray  # (K, 3) m
    R: np.ndarray  # (K, 3, 3), from the quaternion as the controller decodes it
    twist: np.ndarray  # (K, 6) [v; w]


def desired_samples(b: Bag) -> DesiredSamples:
    """The complete desired samples: desired_pose and desired_twist joined on their stamps."""
    ns, i_pose, i_tw = np.intersect1d(b.des_ns, b.tw_ns, assume_unique=False,
                                      return_indices=True)
    R = np.array([rotation_from_quaternion(q) for q in b.des_quat[i_pose]]).reshape(-1, 3, 3)
    return DesiredSamples(ns, b.des_p[i_pose], R, b.tw[i_tw])


def _rotate(rotation_vector: np.ndarray) -> np.ndarray:
    """Rodrigues' rotation matrix of a rotation vector (rad)."""
    return Rotation.from_rotvec(rotation_vector).as_matrix()


def carried(p: np.ndarray, R: np.ndarray, twist: np.ndarray, rate: np.ndarray, tau: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A desired pose (m, rotation) carried ``tau`` s on by the controller's second-order
    hold: ``p + v tau + a tau^2 / 2``, ``rot(w tau + alpha tau^2 / 2) R`` and the twist
    ``[v + a tau; w + alpha tau]``, with ``twist = [v; w]`` and ``rate = [a; alpha]``.

    Returns:
        (p_des (3,), R_des (3, 3), twist (6,)).
    """
    moved = twist * tau + 0.5 * tau * tau * rate
    return p + moved[:3], _rotate(moved[3:]) @ R, twist + rate * tau


def twist_rate(s: DesiredSamples, k: int, timeout: float) -> np.ndarray:
    """The twist rate (6,) of sample k against sample k - 1, m/s^2 and rad/s^2 (zero when
    there is none at most ``timeout`` s older)."""
    if k >= 1:
        gap = (int(s.ns[k]) - int(s.ns[k - 1])) * 1e-9
        if 0.0 < gap <= timeout:
            return (s.twist[k] - s.twist[k - 1]) / gap
    return np.zeros(6)


def desired_in_force(s: DesiredSamples, stamps_ns: np.ndarray, timeout: float
                     ) -> tuple[np.ndarray, ...]:
    """What eq 52 takes at each stamp when the controller has every sample in time: the newest
    sample stamped at or before it (the first if none is), carried to the stamp (tau clipped
    to +-timeout) by :func:`carried` with the rate of :func:`twist_rate`.

    Returns:
        (p (N, 3), R (N, 3, 3), v (N, 3), w (N, 3), index of the sample (N,)).
    """
    k_all = np.maximum(np.searchsorted(s.ns, stamps_ns, side='right') - 1, 0)
    p, R, v, w = [], [], [], []
    for stamp, k in zip(np.asarray(stamps_ns, dtype=np.int64), k_all):
        tau = min(max((int(stamp) - int(s.ns[k])) * 1e-9, -timeout), timeout)
        pk, Rk, twk = carried(s.p[k], s.R[k], s.twist[k], twist_rate(s, int(k), timeout), tau)
        p.append(pk)
        R.append(Rk)
        v.append(twk[:3])
        w.append(twk[3:])
    return np.array(p), np.array(R), np.array(v), np.array(w), k_all


# ---------------------------------------------------------------------------------------------
# The controller's answers, as its controller_state reports them, checked against the bag

MATCH = 1e-10
"""m, rad: the desired pose a controller_state reports is the bag's sample carried (float
rounding of the carry and of the quaternion: ~1e-15)."""
EXACT = 1e-9
"""rad/s: a command equals what the law gives (float rounding of the inputs: ~1e-14); also
s for a carry and m/s^2, rad/s^2 (relative above 1) for a twist rate."""


@dataclass(frozen=True)
class Answers:
    """Some of the controller's answers as its ``controller_state`` reports them.

    Each state names the joint state it answers (its stamp, joined exactly), the desired
    sample it used, the sample whose twist carried it and the one its twist rate is against
    (their stamps), how far it carried it, the pose and twist that eq 52 took, and the
    command it sent. Each is checked against the bag's samples with no search: the rate must
    be that of the two named twists, the carry that of the stamps, and the pose and twist
    the named sample carried by them. ``sample`` says what the check found: 'in force' (the
    newest sample stamped at or before the joint state), 'late sample' (an older one: the
    newest had not reached the controller), 'late twist' (its pose came before its twist:
    the newest twist before it carried it), 'held' (the newest, carried desired_timeout, no
    twist: the desired input stale), 'not in the bag' (the recorder lacks a sample it
    names), 'mismatch: <what>' (the report disagrees with the bag: a failure) or 'no law' (a
    stop: the law did not run).
    """

    rows: np.ndarray  # indices into the bag's controller_state (log order)
    js: np.ndarray  # indices of the joint states answered (-1: a stop of the watchdog)
    stamps_ns: np.ndarray
    sample: list[str]
    status: list[str]
    law_ran: np.ndarray  # bool
    limited: np.ndarray  # bool: the acceleration ramp changed the command
    command: np.ndarray  # (N, 6) rad/s, what went out
    u: np.ndarray  # (N, 6) eq 52 on the reported pose and twist, rad/s (NaN: no law)
    ep: np.ndarray  # (N, 3) m, the controller's own error
    eo: np.ndarray  # (N, 3) rad
    twist: np.ndarray  # (N, 6) the feed-forward twist eq 52 took


class _Recorded:
    """The bag's desired poses and twists by stamp (ns), as the controller decodes them."""

    def __init__(self, b: Bag) -> None:
        self.pose_at = {int(t): i for i, t in enumerate(b.des_ns)}
        self.twist_at = {int(t): i for i, t in enumerate(b.tw_ns)}
        self.R = [rotation_from_quaternion(q) for q in b.des_quat]
        self.b = b

    def pose(self, stamp_ns: int) -> tuple[np.ndarray, np.ndarray] | None:
        i = self.pose_at.get(stamp_ns)
        return None if i is None else (self.b.des_p[i], self.R[i])

    def twist(self, stamp_ns: int) -> np.ndarray | None:
        """The twist of a stamp (0: the zero twist of no sample; None: not recorded)."""
        if stamp_ns == 0:
            return np.zeros(6)
        i = self.twist_at.get(stamp_ns)
        return None if i is None else self.b.tw[i]


def _check_input(rec: _Recorded, cs: Any, r: int, R_used: np.ndarray, js_ns: int,
                 holding: bool, newest_ns: int, timeout: float) -> str:
    """What the desired input of controller_state row ``r`` (its rotation ``R_used``) is,
    checked against the bag (see :class:`Answers`): the reported rate, carry, pose and twist
    must all be the named samples' own, to float rounding."""
    d_ns, ts_ns = int(cs.desired_stamp_ns[r]), int(cs.desired_twist_stamp_ns[r])
    rf_ns = int(cs.desired_twist_rate_from_ns[r])
    pose, tw = rec.pose(d_ns), rec.twist(ts_ns)
    tw_from = rec.twist(rf_ns) if rf_ns else np.zeros(6)
    if pose is None or tw is None or tw_from is None:
        return 'not in the bag'
    rate = np.zeros(6)
    if rf_ns:
        gap = (d_ns - rf_ns) * 1e-9
        if ts_ns != d_ns or not 0.0 < gap <= timeout:
            return 'mismatch: a twist rate that is not of two own twists within the timeout'
        rate = (tw - tw_from) / gap
    reported_rate = cs.desired_twist_rate[r]
    if np.abs(reported_rate - rate).max() > EXACT * max(1.0, np.abs(rate).max()):
        return 'mismatch: twist rate'
    tau = timeout if holding else min(max((js_ns - d_ns) * 1e-9, -timeout), timeout)
    if abs(float(cs.desired_carry[r]) - tau) > EXACT:
        return 'mismatch: carry'
    p, R, twist = carried(pose[0], pose[1], tw, reported_rate, float(cs.desired_carry[r]))
    if (np.abs(p - cs.desired_p[r]).max() > MATCH
            or np.abs(R - R_used).max() > MATCH):
        return 'mismatch: pose'
    if np.abs((np.zeros(6) if holding else twist) - cs.desired_twist[r]).max() > EXACT:
        return 'mismatch: twist'
    if holding:
        return 'held'
    if ts_ns != d_ns:
        return 'late twist'
    return 'in force' if d_ns == newest_ns else 'late sample'


def controller_states(b: Bag, rows: np.ndarray, config: Any, desired_timeout: float
                      ) -> Answers:
    """Read the controller_state rows ``rows`` and check each against the bag.

    Args:
        b: the bag.
        rows: indices into ``b.states`` (in log order).
        config: the controller's ur10_controller.ControllerConfig.
        desired_timeout: s, the controller's.

    Returns:
        :class:`Answers`; eq 52 is evaluated on each state's own reported input (``u``), and
        the input is checked against the bag's desired samples (``sample``).
    """
    from ur10_controller import pose_control_law
    cs = b.states
    assert cs is not None, 'no controller_state in the bag'
    rows = np.asarray(rows, dtype=np.int64)
    n = len(rows)
    stamps = cs.t_stamp_ns[rows]
    answers = cs.answers[rows]
    js = np.full(n, -1)
    js[answers] = stamp_index(b.js_ns, stamps[answers], 'controller_state')
    ran = cs.law_ran[rows] & answers
    s = desired_samples(b)
    rec = _Recorded(b)
    u = np.full((n, 6), np.nan)
    sample = ['no law'] * n
    status = [str(x) for x in cs.status[rows]]
    for i in np.flatnonzero(ran):
        r = int(rows[i])
        twist = cs.desired_twist[r]
        q = b.js_q[js[i]]
        R_used = rotation_from_quaternion(cs.desired_quat[r])
        u[i] = pose_control_law(q, cs.desired_p[r], R_used, twist[:3], twist[3:], config).q_dot
        newest = max(int(np.searchsorted(s.ns, stamps[i], side='right')) - 1, 0)
        sample[i] = _check_input(rec, cs, r, R_used, int(stamps[i]), status[i] == 'holding',
                                 int(s.ns[newest]) if len(s.ns) else -1, desired_timeout)
    return Answers(rows, js, stamps, sample, status, ran, cs.acceleration_limited[rows],
                   cs.command[rows], u, cs.ep[rows], cs.eo[rows], cs.desired_twist[rows])


def block_in(commands: np.ndarray, block: np.ndarray, max_head: int = 100) -> tuple[int, int]:
    """Where ``block`` (M, 6) sits in ``commands`` (K, 6), row for row, exactly.

    The recorder may match one topic a little after the other: up to ``max_head`` leading
    rows of the block may be missing from ``commands``. Returns ``(head, start)``:
    ``block[head:]`` equals ``commands[start:start + M - head]``; fails if none does.
    """
    for head in range(min(max_head, len(block)) + 1):
        rest = block[head:]
        if not len(rest):
            break
        for start in np.flatnonzero(np.all(commands == rest[0], axis=1)):
            if start + len(rest) <= len(commands) and np.array_equal(
                    commands[start:start + len(rest)], rest):
                return head, int(start)
    raise AssertionError(f'the {len(block)} commands of the controller_states are not, in '
                         'order, a run of the recorded commands')
