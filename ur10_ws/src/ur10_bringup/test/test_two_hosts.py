"""Two hosts: the node graph split across two network namespaces joined by a veth pair.

The issue: "The graph split across two network namespaces created by the test (veth pair,
addresses of its own), DDS discovery limited to them: it still converges. Nothing leaves those
namespaces."

The module fixture creates two network namespaces (``ur10a-<pid>``, ``ur10b-<pid>``), each with
``lo`` up and one end of a veth pair created inside them (the pair never exists in the host's
namespace): ``10.231.0.1/30`` on host A, ``10.231.0.2/30`` on host B, IPv6 disabled, no default
route, only the kernel route of the /30 and ``224.0.0.0/4`` on the veth for DDS multicast. No
link, route or address connects them with the host's namespace. Both namespaces are deleted in
a finally (every process in them is stopped before). Without CAP_NET_ADMIN (not root) the
module is skipped with ``ip``'s own error message.

Host A runs sim_node and recorder_node, host B controller_node and planner_node, each started
as ``ip netns exec <ns> <installed executable> --ros-args --params-file <scenario>`` in a
process group of its own, in the order and with the parameters of run_graph.sh (``--lockstep``
ones in lockstep), and stopped with SIGINT (SIGKILL after 10 s) by PID. The scenario is the
report's 4.3 one with a longer planner hold (HOLD_TIME) so that the error has decayed below
1e-6 m when the planner exits; the graph is stopped a second later. Every node runs with
ROS_DOMAIN_ID 229 (``ros_env`` of conftest.py) and

* ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET: Fast DDS's default multicast discovery, as on a LAN.
  What limits it to the two namespaces is the network itself, not a DDS setting: each has lo
  and a /30 veth and nothing else, so the subnet is exactly the two hosts, and that is what
  the tests check. (LOCALHOST alone finds 127.0.0.1 only: host B is never found.
  LOCALHOST + ROS_STATIC_PEERS=<the other address> does find it, unicast only, but Jazzy's
  rmw_fastrtps then replaces Fast DDS's builtin transports with its own shared memory +
  UDPv4 pair: FASTDDS_BUILTIN_TRANSPORTS is ignored, the nodes map /dev/shm/fastrtps_*
  segments, shared by the namespaces, with the system's 208 KiB socket buffers, which
  overflowed: 1839 datagrams lost on host A in one run. Not used for that reason.)
* FASTDDS_BUILTIN_TRANSPORTS=UDPv4: the two "hosts" share /dev/shm, and Fast DDS would
  otherwise use its shared-memory transport; checked: no node maps a Fast DDS shared-memory
  file. ``?sockets_size=`` gives 4 MiB socket buffers (SOCKET_BUFFER).

The graph runs twice: in lockstep (deterministic; sim_node publishes /clock): the recorded
joints equal the offline simulation (ur10_bringup.offline) to 1e-9 rad; and in real time.

The bag (recorder_node on host A: every topic of host B crossed the link) is read back with
rosbags' AnyReader: the motion X0 -> Xf happened; in lockstep the FK tracking error during the
motion is within 1 mm / 1 mrad and the final error below 1e-6 m / rad (exact, as offline); in
real time, where it depends on the machine's load, it is printed and only checked loosely
(20 mm during the motion, 1e-4 at the end).

"Nothing leaves those namespaces" is measured: each namespace has exactly lo + its veth end
with exactly its two addresses and no default route (``ip route get`` of the host's own
addresses and of 203.0.113.1 fails); the veth counters read inside the namespaces show the DDS
traffic went over the link (> 1 MB each way, A's tx = B's rx); a packet counter (AF_PACKET
sockets with BPF filters, counting in the kernel what is sent or received: IPv4 from/to
10.231.0.0/30, or UDP from/to the port range of domain 229, or UDP multicast) on every
interface of the host's namespace, for the whole fixture, counts nothing but the module's own
canary datagrams (sent on the host's lo to a port of domain 229: it is live), while the same
counter on host A's veth counts every packet the veth counters show (but a few ARP). The
host's interfaces and addresses are the same before and after. Numbers are printed
(``pytest -s``); no duration is asserted.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
import ipaddress
import json
import os
from pathlib import Path
import signal
import socket
import subprocess
import sys
import time
from typing import Any

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores
from scipy.spatial.transform import Rotation
import yaml

from ur10_bringup.offline import motion_start, simulate
from ur10_bringup.scenario import load_scenario
from ur10_kinematics import (
    forward_kinematics,
    get_model,
    JOINT_NAMES,
    rotation_from_euler_xyz_intrinsic,
)

sys.path.insert(0, str(Path(__file__).parent))
from graph_harness import (  # noqa: E402
    fk_tracking_error,
    loop_priority,
    SCENARIO_MODEL,
    siciliano_eo,
    stop_process_groups,
)

WS = Path(__file__).resolve().parents[3]
INSTALL = WS / 'install'
SCENARIO = WS / 'src' / 'ur10_bringup' / 'config' / 'scenarios' / 'report_4_3.yaml'
EXES = {exe: INSTALL / pkg / 'lib' / pkg / exe for pkg, exe in [
    ('ur10_sim', 'sim_node'), ('ur10_controller', 'controller_node'),
    ('ur10_planner', 'planner_node'), ('ur10_analysis', 'recorder_node')]}
DOMAIN = 229
"""This module's DDS domain (its port range is 7400 + 250 * 229 = 64650 ... 64899)."""
PORTS = (7400 + 250 * DOMAIN, 7400 + 250 * (DOMAIN + 1) - 1)

NETWORK = ipaddress.ip_network('10.231.0.0/30')
HOSTS = ('a', 'b')
ADDRESS = {'a': '10.231.0.1', 'b': '10.231.0.2'}
VETH = {'a': 'ur10veth-a', 'b': 'ur10veth-b'}
PREFIX = NETWORK.prefixlen

HOLD_TIME = {'lockstep': 11.0, 'real_time': 16.0}
"""s, the planner's hold after the motion. Lockstep: |ep| = 4.7e-7 m when it exits (as offline).
Real time: |ep| decays as exp(-Kp t) from its value at the motion's end, up to the 3 mm bound
there: 16 s bring 3 mm to 1e-6 m."""
AFTER_PLANNER = 1.0  # s of wall time between the planner's exit and the stop
GRAPH_TIMEOUT = 150.0  # s, a run's planner must have exited by then

# X0 and Xf of SPEC section 5 (position m, Euler xyz intrinsic rad: R = Rx Ry Rz).
X0 = ([1.06034935, 0.53317201, 0.56651503],
      [0.30910149216651917, -0.4955812096595764, 0.5295810699462891])
XF = ([-0.22134912, 0.14831257, 1.37516093],
      [1.218836784362793, -1.554880142211914, 1.5740549564361572])

# Lockstep: the bounds of test_end_to_end.py (exact, as offline). Real time over UDP on two
# shared cores: the tracking error depends on the machine's load (2-3 mm quiet, 3-845 mm with
# other graphs running meanwhile), so it is printed, and asserted only loosely, as a check
# that the link carried the loop at all; the load report (test_load.py, bench_load.py)
# measures the degradation.
MAX_ERROR_REAL_TIME = 20e-3  # m and rad, during the motion
MAX_ERROR_LOCKSTEP = 1e-3  # m and rad
FINAL_ERROR = {'lockstep': 1e-6, 'real_time': 1e-4}  # m and rad
OFFLINE_TOLERANCE = 1e-9  # rad
LINK_BYTES_MIN = 1_000_000  # bytes each way over the veth in one run
SOCKET_BUFFER = 4 << 20
"""bytes, Fast DDS's UDP send and receive socket buffers (its default, the system's 208 KiB,
overflowed on host A, whose recorder receives every topic: 1000 - 2500 datagrams lost per run,
each a reliable sample held back until repaired)."""

TS = get_typestore(Stores.ROS2_JAZZY)
MODES = ('lockstep', 'real_time')

SNIFFER = r'''
"""Count IPv4 packets in the kernel: AF_PACKET sockets with BPF filters that are never read.

argv: network mask port_lo port_hi [interface]. Counts what is sent and what is received on
that interface (default: every interface of the namespace). Prints "ready" once counting, and
a JSON line of counts on SIGINT / SIGTERM. A packet socket counts every packet its filter accepts
(PACKET_STATISTICS tp_packets, including those dropped for a full receive buffer), so this
process does no work per packet.
"""
import ctypes, json, signal, socket, struct, sys

net, mask, lo, hi = (int(x) for x in sys.argv[1:5])
ifname = sys.argv[5] if len(sys.argv) > 5 else None
# Classic BPF on the IPv4 header (a SOCK_DGRAM packet socket sees no link header):
# (code, jt, jf, k); ret 0 = reject, ret 0x40000 = accept.
REJECT, ACCEPT = (0x06, 0, 0, 0), (0x06, 0, 0, 0x40000)
UDP_PORTS = [  # UDP, first fragment, source or destination port in [lo, hi]
    (0x30, 0, 0, 9), (0x15, 0, 9, 17), (0x28, 0, 0, 6), (0x45, 7, 0, 0x1FFF),
    (0xB1, 0, 0, 0), (0x48, 0, 0, 0), (0x35, 0, 1, lo), (0x25, 0, 4, hi),
    (0x48, 0, 0, 2), (0x35, 0, 1, lo), (0x25, 0, 1, hi), REJECT, ACCEPT]
FILTERS = {
    'packets': [  # source or destination in the network, or UDP_PORTS
        (0x20, 0, 0, 12), (0x54, 0, 0, mask), (0x15, 4, 0, net),
        (0x20, 0, 0, 16), (0x54, 0, 0, mask), (0x15, 1, 0, net),
        (0x05, 0, 0, 1), ACCEPT, *UDP_PORTS],
    'in_network': [
        (0x20, 0, 0, 12), (0x54, 0, 0, mask), (0x15, 4, 0, net),
        (0x20, 0, 0, 16), (0x54, 0, 0, mask), (0x15, 1, 0, net), REJECT, ACCEPT],
    'domain_ports': UDP_PORTS,
    'udp_multicast': [  # UDP to 224.0.0.0/4
        (0x30, 0, 0, 9), (0x15, 0, 3, 17), (0x20, 0, 0, 16), (0x54, 0, 0, 0xF0000000),
        (0x15, 1, 0, 0xE0000000), REJECT, ACCEPT],
}
keep = []
socks = {}
for name, prog in FILTERS.items():
    # IPv4 only (the ancillary load of skb->protocol), then the filter.
    prog = [(0x20, 0, 0, 0xFFFFF000), (0x15, 1, 0, 0x0800), REJECT, *prog]
    code = ctypes.create_string_buffer(b''.join(struct.pack('HBBI', *i) for i in prog))
    keep.append(code)
    # Every protocol (ETH_P_ALL: sent and received packets). On one interface: no protocol
    # (nothing received) until bound; on all of them: from now on.
    sock = socket.socket(socket.AF_PACKET, socket.SOCK_DGRAM, 0 if ifname else socket.htons(3))
    sock.setsockopt(socket.SOL_SOCKET, 26, struct.pack('HL', len(prog), ctypes.addressof(code)))
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1)  # the minimum: drops are counted
    if ifname:
        sock.bind((ifname, 3))  # (CPython converts this one to network order)
    sock.getsockopt(263, 6, 8)  # PACKET_STATISTICS: reading resets them (now filtered)
    socks[name] = sock
stop = []
signal.signal(signal.SIGINT, lambda *_: stop.append(1))
signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
print('ready', flush=True)
while not stop:
    signal.pause()
counts = {name: struct.unpack('II', sock.getsockopt(263, 6, 8))[0]
          for name, sock in socks.items()}
print(json.dumps(counts), flush=True)
'''


# ---------------------------------------------------------------------------------------------
# Namespaces


def ip(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    """Run ``ip args``; on failure (check) an AssertionError with its stderr."""
    got = subprocess.run(['ip', *args], capture_output=True, text=True, timeout=30)
    if check and got.returncode != 0:
        raise AssertionError(f'ip {" ".join(args)} failed ({got.returncode}): '
                             f'{got.stderr.strip()}')
    return got


def ip_json(*args: str) -> Any:
    return json.loads(ip('-j', *args).stdout or '[]')


def link_stats(ns: str, dev: str) -> dict[str, int]:
    """The veth's counters, read inside its namespace (bytes and packets, both directions)."""
    (info,) = ip_json('-s', '-n', ns, 'link', 'show', 'dev', dev)
    s = info['stats64']
    return {'rx_bytes': s['rx']['bytes'], 'rx_packets': s['rx']['packets'],
            'tx_bytes': s['tx']['bytes'], 'tx_packets': s['tx']['packets'],
            'rx_dropped': s['rx']['dropped'], 'tx_dropped': s['tx']['dropped']}


def udp_counters(ns: str) -> dict[str, int]:
    """The namespace's UDP counters (/proc/net/snmp is per network namespace)."""
    got = subprocess.run(['ip', 'netns', 'exec', ns, 'cat', '/proc/net/snmp'],
                         capture_output=True, text=True, timeout=30, check=True)
    head, values = [line.split()[1:] for line in got.stdout.splitlines()
                    if line.startswith('Udp:')]
    return dict(zip(head, (int(v) for v in values)))


@dataclass
class Snapshot:
    """What a namespace holds: interfaces, IPv4/IPv6 addresses, routes of every table."""

    interfaces: dict[str, str]  # name -> operstate
    addresses: dict[str, list[str]]  # name -> ['10.231.0.1/30', ...]
    routes: list[str]
    unreachable: dict[str, str]  # destination -> what `ip route get` said
    peers: dict[str, str]  # interface -> namespace of its peer (veth), by iproute2 name


def snapshot(ns: str | None, probes: list[str]) -> Snapshot:
    where = ['-n', ns] if ns else []
    links = ip_json(*where, 'link', 'show')
    addrs = ip_json(*where, 'addr', 'show')
    routes = []
    for family in ('-4', '-6'):
        for r in ip_json(*where, family, 'route', 'show', 'table', 'all'):
            routes.append(' '.join(f'{k}={v}' for k, v in r.items() if k in (
                'type', 'dst', 'gateway', 'dev', 'table')))
    names = {str(n['nsid']): n.get('name', '?') for n in ip_json(*where, 'netns', 'list-id')}
    peers = {x['ifname']: names.get(str(x['link_netnsid']), f'nsid {x["link_netnsid"]}')
             for x in links if 'link_netnsid' in x}
    unreachable = {}
    for dst in probes:
        got = ip(*where, 'route', 'get', dst, check=False)
        unreachable[dst] = (got.stderr.strip() if got.returncode != 0
                            else 'ROUTE: ' + got.stdout.strip())
    return Snapshot({x['ifname']: x.get('operstate', '') for x in links},
                    {a['ifname']: sorted(f'{i["local"]}/{i["prefixlen"]}'
                                         for i in a.get('addr_info', [])) for a in addrs},
                    routes, unreachable, peers)


class Namespaces:
    """The two namespaces and their veth pair; delete() removes both."""

    def __init__(self) -> None:
        self.name = {h: f'ur10{h}-{os.getpid()}' for h in HOSTS}
        self.created: list[str] = []

    def create(self) -> None:
        for h in HOSTS:
            try:
                got = subprocess.run(['ip', 'netns', 'add', self.name[h]], capture_output=True,
                                     text=True, timeout=30)
            except OSError as err:
                pytest.skip(f'cannot create a network namespace: {err}')
            if got.returncode != 0:
                pytest.skip(f'cannot create a network namespace: ip netns add {self.name[h]}: '
                            f'{got.stderr.strip()}')
            self.created.append(self.name[h])
        a, b = self.name['a'], self.name['b']
        for h in HOSTS:
            ns = self.name[h]
            # No IPv6 at all (no link-local address on the veth): its two IPv4 addresses only.
            for key in ('all', 'default'):
                subprocess.run(['ip', 'netns', 'exec', ns, 'sh', '-c',
                                f'echo 1 > /proc/sys/net/ipv6/conf/{key}/disable_ipv6'],
                               check=True, timeout=30)
            ip('-n', ns, 'link', 'set', 'lo', 'up')
        # Created inside A with its peer inside B: the pair never is in the host's namespace.
        ip('-n', a, 'link', 'add', VETH['a'], 'type', 'veth', 'peer', 'name', VETH['b'],
           'netns', b)
        for h in HOSTS:
            ns = self.name[h]
            ip('-n', ns, 'addr', 'add', f'{ADDRESS[h]}/{PREFIX}', 'dev', VETH[h])
            ip('-n', ns, 'link', 'set', VETH[h], 'up')
            ip('-n', ns, 'route', 'add', '224.0.0.0/4', 'dev', VETH[h])
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            if all(ip_json('-n', self.name[h], 'link', 'show', 'dev', VETH[h])[0]['operstate']
                   == 'UP' for h in HOSTS):
                return
            time.sleep(0.05)
        raise AssertionError('the veth pair did not come up within 10 s')

    def delete(self) -> list[str]:
        """Delete every namespace created; the errors (if any)."""
        errors = []
        for ns in reversed(self.created):
            got = ip('netns', 'delete', ns, check=False)
            if got.returncode != 0:
                errors.append(f'ip netns delete {ns}: {got.stderr.strip()}')
        self.created.clear()
        return errors


# ---------------------------------------------------------------------------------------------
# Processes


@dataclass
class Proc:
    """One process in a process group of its own (``ip netns exec`` execs the node: the PID
    is the node's)."""

    name: str
    host: str  # 'a', 'b' or 'host'
    popen: subprocess.Popen[bytes]
    log: Path
    code: int | None = None

    def text(self) -> str:
        return self.log.read_text(errors='replace') if self.log.exists() else ''

    def alive(self) -> bool:
        return self.popen.poll() is None

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """sig to its process group, SIGKILL after timeout; its exit code."""
        if self.alive():
            try:
                os.killpg(self.popen.pid, sig)
            except ProcessLookupError:
                pass
            try:
                self.popen.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(self.popen.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                self.popen.wait(timeout=10)
        self.code = self.popen.wait()
        return self.code


class Launcher:
    """Starts processes inside the namespaces (or the host's) and stops all of them."""

    def __init__(self, nets: Namespaces, out: Path) -> None:
        self.nets = nets
        self.out = out
        self.procs: list[Proc] = []

    def start(self, host: str, name: str, cmd: list[str], env: dict[str, str],
              log_name: str | None = None, nice: list[str] | None = None) -> Proc:
        log = self.out / 'logs' / f'{log_name or name}.log'
        log.parent.mkdir(parents=True, exist_ok=True)
        prefix = [] if host == 'host' else ['ip', 'netns', 'exec', self.nets.name[host]]
        with open(log, 'wb') as f:
            popen = subprocess.Popen([*prefix, *(nice or []), *cmd], stdout=f,
                                     stderr=subprocess.STDOUT, env=env, cwd=self.out,
                                     start_new_session=True)
        proc = Proc(name, host, popen, log)
        self.procs.append(proc)
        return proc

    def wait_log(self, proc: Proc, needle: str, timeout: float = 30.0,
                 watch: Proc | None = None) -> None:
        """Until the log of ``watch`` (default proc) has a line containing needle."""
        source = watch or proc
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if needle in source.text():
                return
            for p in (proc, source):
                assert p.alive(), f'{p.name} exited ({p.popen.returncode}):\n{p.text()}'
            time.sleep(0.05)
        pytest.fail(f'no {needle!r} in the log of {source.name} within {timeout} s:\n'
                    f'{source.text()}')

    def stop_all(self) -> None:
        """SIGINT to every process group still running, SIGKILL after 10 s."""
        stop_process_groups(self.procs)


class Sniffer:
    """SNIFFER in a namespace (or the host's), on one interface or all of them."""

    def __init__(self, launcher: Launcher, script: Path, host: str, name: str,
                 interface: str | None = None) -> None:
        args = [str(int(NETWORK.network_address)), str(int(NETWORK.netmask)), str(PORTS[0]),
                str(PORTS[1])] + ([interface] if interface else [])
        # Below the graph's priority: it must not take CPU from the loop.
        self.proc = launcher.start(host, name, [sys.executable, '-u', str(script), *args],
                                   dict(os.environ), nice=['nice', '-n', '10'])
        launcher.wait_log(self.proc, 'ready', timeout=20.0)

    def result(self) -> dict[str, Any]:
        code = self.proc.stop(signal.SIGINT)
        lines = self.proc.text().splitlines()
        assert code == 0 and lines and lines[-1].startswith('{'), \
            f'sniffer {self.proc.name} failed ({code}):\n{self.proc.text()}'
        return dict(json.loads(lines[-1]))


# ---------------------------------------------------------------------------------------------
# The runs


@dataclass
class Run:
    mode: str  # 'lockstep' or 'real_time'
    discovery: dict[str, str]
    out: Path
    scenario: Path
    codes: dict[str, int]
    link: dict[str, dict[str, int]]  # host -> counter deltas of its veth end
    sniffed: dict[str, Any]  # the sniffer on host A's veth
    udp: dict[str, dict[str, int]]  # host -> UDP counter deltas of its namespace
    shm: dict[str, list[str]]  # node -> Fast DDS shared-memory files it mapped (while moving)
    seconds: float
    load: tuple[float, float, float]  # the machine's load average at the end of the run
    phases: dict[str, float] = field(default_factory=dict)


@dataclass
class TwoHosts:
    nets: dict[str, str]
    runs: dict[str, Run]
    before: dict[str, Snapshot]  # 'a', 'b', 'host'
    after: dict[str, Snapshot]
    host_sniffed: dict[str, Any]
    delete_errors: list[str]
    seconds: float


CANARIES = 3
"""UDP datagrams the fixture sends on the host's lo to a port of domain 229 (nobody listens
there): the host's sniffer must count exactly these, which shows it is live."""


def send_canaries() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        for _ in range(CANARIES):
            sock.sendto(b'ur10 two_hosts canary', ('127.0.0.1', PORTS[1]))


def shared_memory_of(pid: int) -> list[str]:
    """The Fast DDS shared-memory files (/dev/shm/fastrtps_*) process pid has mapped."""
    maps = Path(f'/proc/{pid}/maps').read_text()
    return sorted({line.split()[-1] for line in maps.splitlines()
                   if '/dev/shm/fastrtps' in line or '/dev/shm/fast_datasharing' in line})


def socket_buffer_size() -> int:
    """Bytes for Fast DDS's UDP socket buffers: SOCKET_BUFFER, at most what the kernel allows."""
    limits = [int(Path(f'/proc/sys/net/core/{k}_max').read_text()) for k in ('rmem', 'wmem')]
    return min(SOCKET_BUFFER, *limits)


def node_env(base: dict[str, str]) -> dict[str, str]:
    """The nodes' environment: ros_env(229), SUBNET discovery, UDPv4 only."""
    env = dict(base)
    for key in ('ROS_STATIC_PEERS', 'ROS_LOCALHOST_ONLY', 'ROS_DISCOVERY_SERVER',
                'ROS_SUPER_CLIENT', 'FASTRTPS_DEFAULT_PROFILES_FILE',
                'FASTDDS_DEFAULT_PROFILES_FILE', 'FASTDDS_ENVIRONMENT_FILE',
                'RMW_FASTRTPS_USE_QOS_FROM_XML'):
        env.pop(key, None)
    env.update(RMW_IMPLEMENTATION='rmw_fastrtps_cpp',
               FASTDDS_BUILTIN_TRANSPORTS=f'UDPv4?sockets_size={socket_buffer_size()}',
               ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET')
    return env


def run_graph(nets: Namespaces, out: Path, base_env: dict[str, str], mode: str,
              sniffer_script: Path) -> Run:
    """One run of the graph: sim + recorder on host A, controller + planner on host B."""
    out.mkdir(parents=True)
    doc = yaml.safe_load(SCENARIO.read_text())
    doc['planner_node']['ros__parameters']['hold_time'] = HOLD_TIME[mode]
    doc['ur10_scenario']['ros__parameters']['settle_time'] = AFTER_PLANNER
    scenario = out / 'scenario.yaml'
    scenario.write_text(yaml.safe_dump(doc, sort_keys=False))
    launcher = Launcher(nets, out)
    lockstep = mode == 'lockstep'
    extra = ['-p', 'use_sim_time:=true', '-p', 'lockstep:=true'] if lockstep else []
    nice = [] if lockstep else loop_priority()
    env = node_env(base_env)
    codes: dict[str, int] = {}
    phases: dict[str, float] = {}

    def node(host: str, exe: str, *args: str) -> Proc:
        assert EXES[exe].exists(), f'{EXES[exe]} missing: build the workspace (ur10_env)'
        return launcher.start(host, exe, [str(EXES[exe]), '--ros-args', '--params-file',
                                          str(scenario), *args], env,
                              nice=nice if exe != 'recorder_node' else [])

    stats0 = {h: link_stats(nets.name[h], VETH[h]) for h in HOSTS}
    udp0 = {h: udp_counters(nets.name[h]) for h in HOSTS}
    t0 = time.monotonic()
    try:
        sniffer = Sniffer(launcher, sniffer_script, 'a', 'sniffer_a', VETH['a'])
        recorder = node('a', 'recorder_node', '-p', f'output_dir:={out / "bag"}',
                        '-p', 'queue_depth:=20000',
                        *(['-p', 'use_sim_time:=true'] if lockstep else []))
        launcher.wait_log(recorder, 'recording')
        sim = node('a', 'sim_node', *(['-p', 'lockstep:=true'] if lockstep else []))
        launcher.wait_log(sim, 'first message on /joint_states', watch=recorder)
        phases['host A up'] = time.monotonic() - t0
        controller = node('b', 'controller_node', *extra)
        # Across the link: host A's recorder hears host B's controller.
        launcher.wait_log(controller, 'first message on /forward_velocity_controller/commands',
                          watch=recorder, timeout=60.0)
        phases['recorder heard the controller'] = time.monotonic() - t0
        # The planner moves only when the controller and the recorder (across the link)
        # subscribe to its desired pose.
        planner = node('b', 'planner_node', '-p', 'planner_node:exit_when_done:=true',
                       '-p', 'planner_node:wait_for_subscribers:=2', *extra)
        launcher.wait_log(planner, 'moving to', timeout=60.0)
        phases['moving'] = time.monotonic() - t0
        shm = {p.name: shared_memory_of(p.popen.pid) for p in (recorder, sim, controller, planner)}
        deadline = time.monotonic() + GRAPH_TIMEOUT
        while planner.alive():
            for p in (recorder, sim, controller):
                assert p.alive(), f'{p.name} exited early ({p.popen.returncode}):\n{p.text()}'
            assert time.monotonic() < deadline, \
                f'planner_node still running after {GRAPH_TIMEOUT} s:\n{planner.text()}'
            time.sleep(0.1)
        codes['planner_node'] = planner.stop()
        phases['planner exited'] = time.monotonic() - t0
        time.sleep(AFTER_PLANNER)
        # The controller first (the sim then stops on its command timeout), the recorder last.
        for p in (controller, sim, recorder):
            codes[p.name] = p.stop()
        phases['stopped'] = time.monotonic() - t0
        sniffed = sniffer.result()
    finally:
        launcher.stop_all()
    seconds = time.monotonic() - t0
    stats1 = {h: link_stats(nets.name[h], VETH[h]) for h in HOSTS}
    link = {h: {k: stats1[h][k] - stats0[h][k] for k in stats0[h]} for h in HOSTS}
    udp1 = {h: udp_counters(nets.name[h]) for h in HOSTS}
    udp = {h: {k: udp1[h][k] - udp0[h][k] for k in udp0[h]} for h in HOSTS}
    discovery = {k: env[k] for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE',
                                     'FASTDDS_BUILTIN_TRANSPORTS')}
    return Run(mode, discovery, out, scenario, codes, link, sniffed, udp, shm, seconds,
               os.getloadavg(), phases)


@pytest.fixture(scope='module')
def two_hosts(tmp_path_factory: pytest.TempPathFactory,
              ros_env: Callable[[int], dict[str, str]]) -> Iterator[TwoHosts]:
    out = tmp_path_factory.mktemp('two_hosts')
    script = out / 'sniffer.py'
    script.write_text(SNIFFER)
    nets = Namespaces()
    t0 = time.monotonic()
    host_addresses = [a.split('/')[0] for addrs in snapshot(None, []).addresses.values()
                      for a in addrs if ':' not in a and not a.startswith('127.')]
    probes = [*host_addresses, '203.0.113.1']
    host_before = snapshot(None, [])
    host_launcher = Launcher(nets, out)
    runs: dict[str, Run] = {}
    try:
        assert not any(ipaddress.ip_interface(a).ip in NETWORK
                       for addrs in host_before.addresses.values() for a in addrs), \
            f'{NETWORK} is in use in the host namespace: {host_before.addresses}'
        nets.create()
        before = {h: snapshot(nets.name[h], probes) for h in HOSTS}
        # The host's sniffer listens on every interface of the host's namespace throughout.
        host_sniffer = Sniffer(host_launcher, script, 'host', 'sniffer_host')
        send_canaries()
        for mode in MODES:
            runs[mode] = run_graph(nets, out / mode, ros_env(DOMAIN), mode, script)
        after = {h: snapshot(nets.name[h], probes) for h in HOSTS}
        after['host'] = snapshot(None, [])  # while the namespaces exist
        host_sniffed = host_sniffer.result()
    finally:
        host_launcher.stop_all()
        delete_errors = nets.delete()
    before['host'] = host_before
    seconds = time.monotonic() - t0
    yield TwoHosts(dict(nets.name), runs, before, after, host_sniffed, delete_errors, seconds)


# ---------------------------------------------------------------------------------------------
# The bag


@dataclass
class Bag:
    counts: dict[str, int]
    js_t: np.ndarray  # stamps, s
    js_q: np.ndarray  # (N, 6) rad, JOINT_NAMES order
    js_qd: np.ndarray
    des_t: np.ndarray
    des_p: np.ndarray
    des_quat: np.ndarray  # (x, y, z, w)
    path_start_ns: int  # stamp of the planned path's first pose
    last_answer_ns: int  # stamp of the last tracking_error (= the last answered joint state)


def _ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


_bags: dict[Path, Bag] = {}


def read_bag(path: Path) -> Bag:
    if path in _bags:
        return _bags[path]
    counts: dict[str, int] = {}
    js_t, js_q, js_qd, des_t, des_p, des_quat = [], [], [], [], [], []
    path_start = last_answer = None
    with AnyReader([path], default_typestore=TS) as r:
        for conn, _, raw in r.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic not in ('/joint_states', '/desired_pose', '/planned_path',
                                  '/tracking_error'):
                continue
            msg = r.deserialize(raw, conn.msgtype)
            if conn.topic == '/joint_states':
                idx = [list(msg.name).index(n) for n in JOINT_NAMES]
                js_t.append(_ns(msg.header.stamp) * 1e-9)
                js_q.append(np.asarray(msg.position)[idx])
                js_qd.append(np.asarray(msg.velocity)[idx])
            elif conn.topic == '/desired_pose':
                p, o = msg.pose.position, msg.pose.orientation
                des_t.append(_ns(msg.header.stamp) * 1e-9)
                des_p.append([p.x, p.y, p.z])
                des_quat.append([o.x, o.y, o.z, o.w])
            elif conn.topic == '/planned_path':
                path_start = _ns(msg.poses[0].header.stamp)
            else:
                stamp = _ns(msg.header.stamp)
                last_answer = stamp if last_answer is None else max(last_answer, stamp)
    assert js_t and des_t, f'bag without joint_states or desired_pose: {counts}'
    assert path_start is not None and last_answer is not None, counts
    js = np.argsort(js_t, kind='stable')
    des = np.argsort(des_t, kind='stable')
    bag = Bag(counts, np.array(js_t)[js], np.array(js_q)[js], np.array(js_qd)[js],
              np.array(des_t)[des], np.array(des_p)[des], np.array(des_quat)[des],
              path_start, last_answer)
    _bags[path] = bag
    return bag


def pose(position: list[float], euler: list[float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rotation_from_euler_xyz_intrinsic(*euler)
    T[:3, 3] = position
    return T


def tracking_error(b: Bag) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """|ep| (m), |eo| (rad) at the joint_states stamps within the desired_pose span: FK of the
    joint states against desired_pose interpolated at their stamps."""
    return fk_tracking_error(b, -np.inf, np.inf)


# ---------------------------------------------------------------------------------------------
# The tests


def test_namespaces_hold_only_lo_and_their_veth(two_hosts: TwoHosts) -> None:
    for when, snaps in (('before', two_hosts.before), ('after', two_hosts.after)):
        for h in HOSTS:
            s = snaps[h]
            print(f'\n[two_hosts] {two_hosts.nets[h]} {when}: interfaces {s.interfaces}, '
                  f'peers {s.peers}, addresses {s.addresses}, routes {s.routes}')
            assert set(s.interfaces) == {'lo', VETH[h]}, s.interfaces
            other = two_hosts.nets['b' if h == 'a' else 'a']
            assert s.peers == {VETH[h]: other}, s.peers  # the veth's other end
            assert s.interfaces[VETH[h]] == 'UP'
            assert s.addresses == {'lo': ['127.0.0.1/8'], VETH[h]: [f'{ADDRESS[h]}/{PREFIX}']}
            assert not any('dst=default' in r for r in s.routes), s.routes
            assert not any('gateway=' in r for r in s.routes), s.routes
            # Every route goes to lo or the veth, and the main table holds exactly the /30
            # and the multicast route.
            assert all(f'dev={VETH[h]}' in r or 'dev=lo' in r for r in s.routes), s.routes
            main = sorted(r for r in s.routes if 'table=' not in r)
            assert main == sorted([f'dst={NETWORK} dev={VETH[h]}',
                                   f'dst=224.0.0.0/4 dev={VETH[h]}']), main
            # Nothing outside the /30 (the host's own addresses included) can be reached.
            for dst, said in s.unreachable.items():
                print(f'[two_hosts]   ip route get {dst}: {said}')
                assert 'Network is unreachable' in said, (dst, said)
    assert two_hosts.delete_errors == []


def test_nothing_reached_the_host_namespace(two_hosts: TwoHosts) -> None:
    before, after = two_hosts.before['host'], two_hosts.after['host']
    sniffed = two_hosts.host_sniffed
    print(f'\n[two_hosts] host namespace: interfaces {sorted(before.interfaces)}; sniffer on all '
          f'of them for {two_hosts.seconds:.1f} s: {sniffed}')
    # (Others may add interfaces to the host's namespace meanwhile: none of them is ours.)
    new = set(after.interfaces) - set(before.interfaces)
    print(f'[two_hosts] host namespace while the two hosts ran: new interfaces {sorted(new)}, '
          f'veth peers {after.peers}')
    assert not any(VETH[h] in before.interfaces or VETH[h] in after.interfaces for h in HOSTS)
    assert not set(after.peers.values()) & set(two_hosts.nets.values()), after.peers
    assert not any(ipaddress.ip_interface(a).ip in NETWORK
                   for addrs in after.addresses.values() for a in addrs)
    # Only this module's canaries have the ports of domain 229 (seen twice on lo: sent and
    # received), and nothing had an address of the two hosts. (UDP multicast on the host is
    # counted and printed, not asserted: other software on a machine may send some.)
    assert sniffed['in_network'] == 0, sniffed
    assert sniffed['domain_ports'] == 2 * CANARIES, sniffed
    assert sniffed['packets'] == 2 * CANARIES, sniffed
    # The namespaces are gone.
    listed = ip('netns', 'list').stdout
    assert not any(name in listed for name in two_hosts.nets.values()), listed
    # The sniffer works: on host A's veth it saw the graph's traffic (both runs).
    for run in two_hosts.runs.values():
        assert run.sniffed['packets'] > 1000, run.sniffed
        assert run.sniffed['in_network'] == run.sniffed['packets']
        assert run.sniffed['domain_ports'] > 1000


@pytest.mark.parametrize('mode', MODES)
def test_no_shared_memory_between_the_hosts(two_hosts: TwoHosts, mode: str) -> None:
    """UDPv4 only: no node has a Fast DDS shared-memory segment (they would share /dev/shm)."""
    shm = two_hosts.runs[mode].shm
    print(f'\n[two_hosts] {mode}: Fast DDS shared memory mapped while moving: {shm}')
    assert set(shm) == {'recorder_node', 'sim_node', 'controller_node', 'planner_node'}
    assert all(files == [] for files in shm.values()), shm


@pytest.mark.parametrize('mode', MODES)
def test_traffic_went_over_the_link(two_hosts: TwoHosts, mode: str) -> None:
    run = two_hosts.runs[mode]
    a, b = run.link['a'], run.link['b']
    s = run.sniffed
    on_link = a['tx_packets'] + a['rx_packets']
    print(f'\n[two_hosts] {mode} ({run.discovery}): veth A tx {a["tx_bytes"] / 1e6:.2f} MB / '
          f'{a["tx_packets"]} packets, rx {a["rx_bytes"] / 1e6:.2f} MB / {a["rx_packets"]} '
          f'packets; veth B tx {b["tx_bytes"] / 1e6:.2f} MB, rx {b["rx_bytes"] / 1e6:.2f} MB; '
          f'dropped A {a["rx_dropped"]}/{a["tx_dropped"]}, B {b["rx_dropped"]}/'
          f'{b["tx_dropped"]} (rx/tx) in {run.seconds:.1f} s')
    print(f'[two_hosts] {mode}: sniffer on veth A: {s["packets"]} IPv4 packets sent or '
          f'received, {s["in_network"]} from/to {NETWORK}, {s["domain_ports"]} on the ports '
          f'of domain {DOMAIN}, {s["udp_multicast"]} UDP multicast; {on_link - s["packets"]} '
          f'other packets on the link')
    for h in HOSTS:
        u = run.udp[h]
        print(f'[two_hosts] {mode}: UDP of host {h.upper()}: {u["InDatagrams"]} datagrams in, '
              f'{u["OutDatagrams"]} out, {u["RcvbufErrors"]} receive buffer overflows, '
              f'{u["InErrors"]} in errors, {u["NoPorts"]} to no port')
    assert a['tx_bytes'] > LINK_BYTES_MIN and a['rx_bytes'] > LINK_BYTES_MIN
    # Everything on the link was the graph's IPv4 traffic (but a few ARP packets).
    on_link = a['tx_packets'] + a['rx_packets']
    assert s['in_network'] == s['packets'] and 0 <= on_link - s['packets'] <= 100, (on_link, s)
    assert s['domain_ports'] >= 0.99 * s['packets'], s
    # Point to point: what one end sent, the other received.
    assert b['rx_packets'] + b['rx_dropped'] == a['tx_packets']
    assert a['rx_packets'] + a['rx_dropped'] == b['tx_packets']
    assert b['rx_bytes'] == a['tx_bytes'] or b['rx_dropped'] > 0
    assert a['rx_bytes'] == b['tx_bytes'] or a['rx_dropped'] > 0
    assert s['udp_multicast'] > 0, s  # SUBNET: multicast discovery over the link


@pytest.mark.parametrize('mode', MODES)
def test_graph_converges_across_the_link(two_hosts: TwoHosts, mode: str) -> None:
    run = two_hosts.runs[mode]
    assert run.codes == {'planner_node': 0, 'controller_node': 0, 'sim_node': 0,
                         'recorder_node': 0}, run.codes
    for exe in EXES:
        log = (run.out / 'logs' / f'{exe}.log').read_text()
        assert 'Traceback' not in log, f'{exe}:\n{log}'
    bag = read_bag(run.out / 'bag')
    t, ep, eo = tracking_error(bag)
    T_first = forward_kinematics(bag.js_q[0], SCENARIO_MODEL)
    T_final = forward_kinematics(bag.js_q[-1], SCENARIO_MODEL)
    R_last = Rotation.from_quat(bag.des_quat[-1]).as_matrix()
    ep_final = float(np.linalg.norm(bag.des_p[-1] - T_final[:3, 3]))
    eo_final = float(np.linalg.norm(siciliano_eo(R_last, T_final[:3, :3])))
    T0, Tf = pose(*X0), pose(*XF)
    moving = (t >= bag.des_t[0]) & (t <= bag.path_start_ns * 1e-9 + 10.0)
    peak = np.abs(bag.js_qd).max(axis=0)
    stops = (run.out / 'logs' / 'sim_node.log').read_text().count('no command for command_timeout')
    print(f'\n[two_hosts] {mode}: {run.seconds:.1f} s ('
          + ', '.join(f'{k} +{v:.1f} s' for k, v in run.phases.items())
          + f'); load average {run.load[0]:.1f}; sim_node stopped the arm on its command '
          f'timeout {stops} times')
    print(f'[two_hosts] {mode}: bag {dict(sorted(bag.counts.items()))}')
    print(f'[two_hosts] {mode}: FK tracking error over {len(t)} joint states: max |ep| '
          f'{ep.max() * 1e3:.4f} mm, max |eo| {eo.max() * 1e3:.4f} mrad (during the motion '
          f'{ep[moving].max() * 1e3:.4f} mm, {eo[moving].max() * 1e3:.4f} mrad); final |ep| '
          f'{ep_final:.3e} m, |eo| {eo_final:.3e} rad; peak |q_dot| {peak.max():.3f} rad/s')
    # Every topic of host B reached host A's recorder.
    for topic in ('/joint_states', '/forward_velocity_controller/commands', '/desired_pose',
                  '/desired_twist', '/planned_path', '/tcp_pose', '/tracking_error'):
        assert bag.counts.get(topic, 0) > 0, f'{topic} missing: {bag.counts}'
    # The motion X0 -> Xf happened.
    np.testing.assert_allclose(T_first[:3, 3], T0[:3, 3], atol=1e-6)
    np.testing.assert_allclose(bag.des_p[0], T0[:3, 3], atol=1e-6)
    np.testing.assert_allclose(bag.des_p[-1], Tf[:3, 3], atol=1e-9)
    np.testing.assert_allclose(R_last, Tf[:3, :3], atol=1e-9)
    assert np.linalg.norm(T_final[:3, 3] - T_first[:3, 3]) > 1.5
    assert np.all(peak <= get_model('report').velocity_limits * (1 + 1e-12))
    assert peak.max() > 0.05
    assert moving.sum() > 1000, f'{moving.sum()} joint states during the motion'
    limit = MAX_ERROR_LOCKSTEP if mode == 'lockstep' else MAX_ERROR_REAL_TIME
    load = f'load average {run.load[0]:.1f} on {os.cpu_count()} cores'
    assert ep.max() < limit, f'max |ep| {ep.max():.3e} m ({load})'
    assert eo.max() < limit, f'max |eo| {eo.max():.3e} rad ({load})'
    assert ep_final < FINAL_ERROR[mode] and eo_final < FINAL_ERROR[mode]


def test_lockstep_across_the_link_equals_offline_simulation(two_hosts: TwoHosts) -> None:
    run = two_hosts.runs['lockstep']
    bag = read_bag(run.out / 'bag')
    scenario = load_scenario(run.scenario)
    dt_ns = int(round(1e9 / scenario.rate_hz))
    stamps = np.round(bag.js_t * 1e9).astype(np.int64)
    # Offline step k is at t = k dt with the motion from start_delay on; the graph's motion
    # starts at the planned path's first stamp. Compared while the controller answered.
    offset = (stamps - bag.path_start_ns).astype(np.float64) / dt_ns
    k = np.round(offset).astype(np.int64) + int(round(motion_start(scenario) * scenario.rate_hz))
    assert np.abs(offset - np.round(offset)).max() < 1e-3, 'sim time is off the step grid'
    use = (k >= 0) & (stamps <= bag.last_answer_ns)
    t0 = time.monotonic()
    res = simulate(scenario, total_time=(int(k[use].max()) + 1) / scenario.rate_hz)
    diff = float(np.abs(bag.js_q[use] - res.q[k[use]]).max())
    steps = int(use.sum())
    sim_seconds = steps / scenario.rate_hz
    print(f'\n[two_hosts] lockstep across the link vs offline: {steps} steps ({sim_seconds:.1f} '
          f's of sim time in {run.seconds:.1f} s of wall time for the whole run), max '
          f'|q_graph - q_offline| = {diff:.3e} rad (offline simulation {time.monotonic() - t0:.1f}'
          f' s)')
    assert steps > (scenario.duration + HOLD_TIME['lockstep']) * scenario.rate_hz
    assert diff <= OFFLINE_TOLERANCE
