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
process group of its own (graph_harness.Processes), in the order and with the parameters of
run_graph.sh (``--lockstep`` ones in lockstep), and stopped with SIGINT (then SIGTERM, SIGKILL)
by its process group id. The scenario is the report's 4.3 one with four times its Kp (GAIN)
and a longer planner hold (HOLD_TIME), so that the error has decayed below 1e-6 m when the
planner exits; the graph is stopped a second later. Every node runs with ROS_DOMAIN_ID 229
(``ros_domain('two_hosts')``, ``ros_env`` of graph_harness) and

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
ur10_analysis's reader (graph_harness.read_bag): the motion X0 -> Xf happened; in lockstep the
FK tracking error during the motion is within 1 mm / 1 mrad and the final error below 1e-6 m /
rad (exact, as offline); in real time, where it depends on the machine's load, it is printed
and only checked loosely (20 mm during the motion, 1e-4 at the end).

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
(``pytest -s``); no duration is asserted. The namespaces, the packet counter and the graph
run are two_hosts_net.py's (helpers of this module only).
"""

from __future__ import annotations

from collections.abc import Iterator
import ipaddress
import os
import time

from graph_harness import (
    fk_tracking_error,
    offline_steps,
    read_bag,
    SCENARIO_MODEL,
    siciliano_eo,
)
import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from two_hosts_net import (
    ADDRESS,
    CANARIES,
    DOMAIN,
    HOLD_TIME,
    HOSTS,
    ip,
    MODES,
    NETWORK,
    PREFIX,
    run_two_hosts,
    TwoHosts,
    VETH,
)

from ur10_bringup.offline import motion_start, simulate
from ur10_bringup.scenario import load_scenario
from ur10_kinematics import forward_kinematics, get_model, rotation_from_euler_xyz_intrinsic

NODES = ('sim_node', 'controller_node', 'planner_node', 'recorder_node')

# X0 and Xf of requirements section 5 (position m, Euler xyz intrinsic rad: R = Rx Ry Rz).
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


@pytest.fixture(scope='module')
def two_hosts(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TwoHosts]:
    yield run_two_hosts(tmp_path_factory.mktemp('two_hosts'))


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
    for exe in NODES:
        log = (run.out / 'logs' / f'{exe}.log').read_text()
        assert 'Traceback' not in log, f'{exe}:\n{log}'
    bag = read_bag(run.out / 'bag')
    t, ep, eo = fk_tracking_error(bag, -np.inf, np.inf)
    T_first = forward_kinematics(bag.js_q[0], SCENARIO_MODEL)
    T_final = forward_kinematics(bag.js_q[-1], SCENARIO_MODEL)
    R_last = Rotation.from_quat(bag.des_quat[-1]).as_matrix()
    ep_final = float(np.linalg.norm(bag.des_p[-1] - T_final[:3, 3]))
    eo_final = float(np.linalg.norm(siciliano_eo(R_last, T_final[:3, :3])))
    T0, Tf = pose(*X0), pose(*XF)
    moving = (t >= bag.des_t[0]) & (t <= bag.path_starts_ns[-1] * 1e-9 + 10.0)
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
                  '/desired_twist', '/planned_path', '/tcp_pose',
                  '/controller_node/controller_state'):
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
    # Offline step k is at t = k dt with the motion from start_delay on; the graph's motion
    # starts at the planned path's first stamp (on the step grid, exactly). Compared while
    # the controller answered.
    k = offline_steps(bag.js_ns, bag.path_starts_ns[-1], scenario.sim.rate_hz,
                      int(round(motion_start(scenario) * scenario.sim.rate_hz)))
    use = (k >= 0) & (bag.js_ns <= bag.err_ns.max())
    t0 = time.monotonic()
    res = simulate(scenario, total_time=(int(k[use].max()) + 1) / scenario.sim.rate_hz)
    diff = float(np.abs(bag.js_q[use] - res.q[k[use]]).max())
    steps = int(use.sum())
    sim_seconds = steps / scenario.sim.rate_hz
    print(f'\n[two_hosts] lockstep across the link vs offline: {steps} steps ({sim_seconds:.1f} '
          f's of sim time in {run.seconds:.1f} s of wall time for the whole run), max '
          f'|q_graph - q_offline| = {diff:.3e} rad (offline simulation {time.monotonic() - t0:.1f}'
          f' s)')
    assert steps > (scenario.planner.duration + HOLD_TIME['lockstep']) * scenario.sim.rate_hz
    assert diff <= OFFLINE_TOLERANCE


# ---------------------------------------------------------------------------------------------


def pose(position: list[float], euler: list[float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rotation_from_euler_xyz_intrinsic(*euler)
    T[:3, 3] = position
    return T
