"""The two "hosts" of test_two_hosts.py: network namespaces joined by a veth pair, their
counters, a packet counter, and one run of the graph split across them.

Helpers of that test module only (its docstring says what is built and why); processes are
started and stopped by graph_harness.Processes, inside a namespace by ``ip netns exec``.
Creating namespaces needs CAP_NET_ADMIN: without it, :meth:`Namespaces.create` skips the
test with ``ip``'s own message.
"""

from __future__ import annotations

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

from graph_harness import Proc, Processes, ros_domain, ros_env, SCENARIO, wait_until
import pytest
import yaml

DOMAIN = ros_domain('two_hosts')
"""The two hosts' DDS domain (229: its port range is 7400 + 250 * 229 = 64650 ... 64899)."""
PORTS = (7400 + 250 * DOMAIN, 7400 + 250 * (DOMAIN + 1) - 1)

NETWORK = ipaddress.ip_network('10.231.0.0/30')
HOSTS = ('a', 'b')
ADDRESS = {'a': '10.231.0.1', 'b': '10.231.0.2'}
VETH = {'a': 'ur10veth-a', 'b': 'ur10veth-b'}
PREFIX = NETWORK.prefixlen
MODES = ('lockstep', 'real_time')

GAIN = 2.0
"""1/s, the controller's Kp and Ko on these runs (the report's are 0.5 and 1): what is tested
here is the link, and with four times the report's Kp the error settles in a quarter of the
time."""
HOLD_TIME = {'lockstep': 3.0, 'real_time': 3.0}
"""s, the planner's hold after the motion. |ep| decays as exp(-Kp t) from its value at the
motion's end: the 20 mm bound of the motion falls below the real-time final bound, 1e-4 m, in
ln(200) / Kp = 2.6 s; in lockstep (1e-4 m at the motion's end with the report's gains, a
quarter of that with these) it ends well below 1e-6 m."""
AFTER_PLANNER = 1.0  # s of wall time between the planner's exit and the stop
GRAPH_TIMEOUT = 150.0  # s, a run's planner must have exited by then
SOCKET_BUFFER = 4 << 20
"""bytes, Fast DDS's UDP send and receive socket buffers (its default, the system's 208 KiB,
overflowed on host A, whose recorder receives every topic: 1000 - 2500 datagrams lost per run,
each a reliable sample held back until repaired)."""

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
        """Nothing is created yet (:meth:`create`)."""
        self.name = {h: f'ur10{h}-{os.getpid()}' for h in HOSTS}
        self.created: list[str] = []

    def prefix(self, host: str) -> list[str]:
        """What runs a command on ``host`` ('a', 'b'; 'host': the host's own namespace):
        ``ip netns exec <ns>``, which execs it (its PID is the command's)."""
        return [] if host == 'host' else ['ip', 'netns', 'exec', self.name[host]]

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


class Sniffer:
    """SNIFFER in a namespace (or the host's), on one interface or all of them."""

    def __init__(self, procs: Processes, script: Path, prefix: list[str], name: str,
                 interface: str | None = None) -> None:
        """Start it (in the namespace of ``prefix``) and wait until it counts."""
        args = [str(int(NETWORK.network_address)), str(int(NETWORK.netmask)), str(PORTS[0]),
                str(PORTS[1])] + ([interface] if interface else [])
        # Below the graph's priority: it must not take CPU from the loop.
        self.proc = procs.start(name, [sys.executable, '-u', str(script), *args],
                                dict(os.environ), nice=['nice', '-n', '10'], prefix=prefix)
        self.proc.wait_log('ready', timeout=20.0)

    def result(self) -> dict[str, Any]:
        """Stop it (SIGINT); its counts."""
        stopped = self.proc.stop(signal.SIGINT)
        lines = stopped.output.splitlines()
        assert stopped.code == 0 and lines and lines[-1].startswith('{'), \
            f'sniffer {self.proc.name} failed ({stopped.code}):\n{stopped.output}'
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
    doc['controller_node']['ros__parameters'].update(kp=[GAIN] * 3, ko=[GAIN] * 3)
    doc['ur10_scenario']['ros__parameters']['settle_time'] = AFTER_PLANNER
    scenario = out / 'scenario.yaml'
    scenario.write_text(yaml.safe_dump(doc, sort_keys=False))
    lockstep = mode == 'lockstep'
    extra = ['-p', 'use_sim_time:=true', '-p', 'lockstep:=true'] if lockstep else []
    env = node_env(base_env)
    codes: dict[str, int] = {}
    phases: dict[str, float] = {}
    procs = Processes(out, env, cwd=out)
    if lockstep:
        procs.nice = []  # lockstep is not real time: no priorities (as run_graph.sh)

    def node(host: str, exe: str, *args: str) -> Proc:
        return procs.node(exe, *args, params=scenario, prefix=nets.prefix(host))

    stats0 = {h: link_stats(nets.name[h], VETH[h]) for h in HOSTS}
    udp0 = {h: udp_counters(nets.name[h]) for h in HOSTS}
    t0 = time.monotonic()
    with procs:
        sniffer = Sniffer(procs, sniffer_script, nets.prefix('a'), 'sniffer_a', VETH['a'])
        recorder = node('a', 'recorder_node', '-p', f'output_dir:={out / "bag"}',
                        '-p', 'queue_depth:=20000',
                        *(['-p', 'use_sim_time:=true'] if lockstep else []))
        recorder.wait_log('recording')
        sim = node('a', 'sim_node', *(['-p', 'lockstep:=true'] if lockstep else []))
        recorder.wait_log('first message on /joint_states', alive=[sim])
        phases['host A up'] = time.monotonic() - t0
        controller = node('b', 'controller_node', *extra)
        # Across the link: host A's recorder hears host B's controller.
        recorder.wait_log('first message on /forward_velocity_controller/commands',
                          timeout=60.0, alive=[controller])
        phases['recorder heard the controller'] = time.monotonic() - t0
        # The planner moves only when the controller and the recorder (across the link)
        # subscribe to its desired pose.
        planner = node('b', 'planner_node', '-p', 'planner_node:exit_when_done:=true',
                       '-p', 'planner_node:wait_for_subscribers:=2', *extra)
        planner.wait_log('moving to', timeout=60.0)
        phases['moving'] = time.monotonic() - t0
        shm = {p.name: shared_memory_of(p.pid) for p in (recorder, sim, controller, planner)}
        wait_until(lambda: not planner.alive(), GRAPH_TIMEOUT, 'the exit of planner_node',
                   alive=[recorder, sim, controller], period=0.1)
        codes['planner_node'] = planner.stop().code
        phases['planner exited'] = time.monotonic() - t0
        time.sleep(AFTER_PLANNER)
        # The controller first (the sim then stops on its command timeout), the recorder last.
        for p in (controller, sim, recorder):
            codes[p.name] = p.stop().code
        phases['stopped'] = time.monotonic() - t0
        sniffed = sniffer.result()
    seconds = time.monotonic() - t0
    stats1 = {h: link_stats(nets.name[h], VETH[h]) for h in HOSTS}
    link = {h: {k: stats1[h][k] - stats0[h][k] for k in stats0[h]} for h in HOSTS}
    udp1 = {h: udp_counters(nets.name[h]) for h in HOSTS}
    udp = {h: {k: udp1[h][k] - udp0[h][k] for k in udp0[h]} for h in HOSTS}
    discovery = {k: env[k] for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE',
                                     'FASTDDS_BUILTIN_TRANSPORTS')}
    return Run(mode, discovery, out, scenario, codes, link, sniffed, udp, shm, seconds,
               os.getloadavg(), phases)


def run_two_hosts(out: Path) -> TwoHosts:
    """Create the two hosts, run the graph across them in both modes, delete them.

    The host's sniffer counts on every interface of the host's namespace meanwhile; the
    namespaces, and every process started in them, are gone when this returns (or raises).
    Skips (pytest) without CAP_NET_ADMIN, with ip's message.
    """
    script = out / 'sniffer.py'
    script.write_text(SNIFFER)
    nets = Namespaces()
    t0 = time.monotonic()
    host_addresses = [a.split('/')[0] for addrs in snapshot(None, []).addresses.values()
                      for a in addrs if ':' not in a and not a.startswith('127.')]
    probes = [*host_addresses, '203.0.113.1']
    host_before = snapshot(None, [])
    host_procs = Processes(out)
    runs: dict[str, Run] = {}
    try:
        assert not any(ipaddress.ip_interface(a).ip in NETWORK
                       for addrs in host_before.addresses.values() for a in addrs), \
            f'{NETWORK} is in use in the host namespace: {host_before.addresses}'
        nets.create()
        before = {h: snapshot(nets.name[h], probes) for h in HOSTS}
        # The host's sniffer listens on every interface of the host's namespace throughout.
        host_sniffer = Sniffer(host_procs, script, [], 'sniffer_host')
        send_canaries()
        for mode in MODES:
            runs[mode] = run_graph(nets, out / mode, ros_env(DOMAIN), mode, script)
        after = {h: snapshot(nets.name[h], probes) for h in HOSTS}
        after['host'] = snapshot(None, [])  # while the namespaces exist
        host_sniffed = host_sniffer.result()
    finally:
        host_procs.stop_all()
        delete_errors = nets.delete()
    before['host'] = host_before
    seconds = time.monotonic() - t0
    return TwoHosts(dict(nets.name), runs, before, after, host_sniffed, delete_errors, seconds)

