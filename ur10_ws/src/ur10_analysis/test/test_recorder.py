"""Real recorder_node process over real DDS: SIGINT, SIGTERM, a backlog at the stop, SIGKILL +
salvage."""

from __future__ import annotations

import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

import pytest

DOMAIN = os.getpid() % 100 + 101
os.environ['ROS_DOMAIN_ID'] = str(DOMAIN)
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import Path as PathMsg  # noqa: E402
import rclpy  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

REPO = Path(__file__).resolve().parents[4]
EXE = REPO / 'ur10_ws/install/ur10_analysis/lib/ur10_analysis/recorder_node'
JOINTS = ['shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
          'wrist_2_joint', 'wrist_3_joint']


@pytest.fixture(scope='module')
def ros():
    rclpy.init()
    yield
    rclpy.try_shutdown()


class Talker(Node):
    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.js = self.create_publisher(JointState, 'joint_states', 1000)
        self.pose = self.create_publisher(PoseStamped, 'desired_pose', 100)
        self.cmd = self.create_publisher(Float64MultiArray,
                                         'forward_velocity_controller/commands', 1000)
        self.diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        self.path = self.create_publisher(PathMsg, 'planned_path', latched)

    def wait_for_recorder(self, proc: subprocess.Popen, timeout: float = 60.0) -> None:
        end = time.monotonic() + timeout
        pubs = (self.js, self.pose, self.cmd, self.diag)
        while time.monotonic() < end:
            rclpy.spin_once(self, timeout_sec=0.05)
            if all(p.get_subscription_count() > 0 for p in pubs):
                time.sleep(0.5)  # let the recorder's discovery see us too (offered QoS)
                return
            assert proc.poll() is None, 'recorder died'
        raise AssertionError('recorder never subscribed')

    def publish_path(self) -> None:
        msg = PathMsg()
        msg.header.frame_id = 'base_link'
        for k in range(5):
            ps = PoseStamped()
            ps.pose.position.x = 0.1 * k
            ps.pose.orientation.w = 1.0
            msg.poses.append(ps)
        self.path.publish(msg)

    def publish_stream(self, n: int, rate_hz: float, start: int = 0) -> float:
        """Publish n joint_states (+ a command each, a pose every 10th); return the wall time."""
        period = 1.0 / rate_hz
        t_next = time.monotonic()
        for i in range(start, start + n):
            js = JointState()
            js.header.stamp = self.get_clock().now().to_msg()
            js.header.frame_id = ''
            js.name = list(reversed(JOINTS))  # the analysis maps by name
            js.position = [float(i) + 0.1 * j for j in range(6)]
            if i % 2:
                js.velocity = [0.0] * 6  # half with, half without velocities (empty arrays)
            self.js.publish(js)
            self.cmd.publish(Float64MultiArray(data=[float(i)] * 6))
            if i % 10 == 0:
                ps = PoseStamped()
                ps.header.stamp = js.header.stamp
                ps.header.frame_id = 'base_link'
                ps.pose.position.x = float(i)
                ps.pose.orientation.w = 1.0
                self.pose.publish(ps)
            if i % 100 == 0:
                d = DiagnosticArray()
                d.header.stamp = js.header.stamp
                d.status.append(DiagnosticStatus(name='test: talker', message=str(i)))
                self.diag.publish(d)
            t_next += period
            delay = t_next - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        return time.monotonic()


def start_recorder(bag: Path, log: Path, *params: str) -> subprocess.Popen:
    cmd = [str(EXE), '--ros-args', '-p', f'output_dir:={bag}', *params]
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN), PYTHONUNBUFFERED='1')
    return subprocess.Popen(cmd, stdout=log.open('w'), stderr=subprocess.STDOUT, env=env,
                            start_new_session=True)


def stop(proc: subprocess.Popen, sig: int, timeout: float = 30.0) -> int:
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise


def read_with_rosbags(bag: Path) -> dict[str, list]:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import get_typestore, Stores
    out: dict[str, list] = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    out['__qos__'] = [qos]
    return out


def read_with_mcap(bag: Path) -> dict[str, list]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    (mcap_file,) = bag.glob('*.mcap')
    out: dict[str, list] = {}
    with mcap_file.open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, message, decoded in reader.iter_decoded_messages():
            out.setdefault(channel.topic, []).append((message.log_time, decoded))
    return out


def check_complete(bag: Path, n: int) -> None:
    assert (bag / 'metadata.yaml').is_file()
    import yaml
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['storage_identifier'] == 'mcap'
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    assert counts['/joint_states'] == n
    for reader in (read_with_rosbags, read_with_mcap):
        msgs = reader(bag)
        js = msgs['/joint_states']
        assert [int(m.position[0]) for _, m in js] == list(range(n))
        assert list(js[0][1].name) == list(reversed(JOINTS))
        assert [len(m.velocity) for _, m in js[:4]] == [0, 6, 0, 6]
        assert [int(m.data[0]) for _, m in msgs['/forward_velocity_controller/commands']] == \
            list(range(n))
        assert [int(m.pose.position.x) for _, m in msgs['/desired_pose']] == \
            list(range(0, n, 10))
        statuses = [m.status[0] for _, m in msgs['/diagnostics']]
        assert [x.message for x in statuses if x.name == 'test: talker'] == \
            [str(i) for i in range(0, n, 100)]
        # The recorder's own status (recorded too: /diagnostics is one of its topics).
        own = [x for x in statuses if x.name == '/recorder_node: recorder']
        assert own and all(x.message.startswith('recording ') for x in own)
        (path_t, path), = msgs['/planned_path']  # the latched path, published before start
        assert [p.pose.position.x for p in path.poses] == pytest.approx([0, .1, .2, .3, .4])
        stamps = [t for t, _ in js]
        assert stamps == sorted(stamps)
    qos = read_with_rosbags(bag)['__qos__'][0]
    assert qos['/planned_path'][0].durability.name == 'TRANSIENT_LOCAL'
    assert qos['/joint_states'][0].reliability.name == 'RELIABLE'


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_recorder_complete_on_signal(ros, tmp_path, sig):
    from ur10_ros.status_watch_node import StatusWatch
    talker = Talker(f'talker_{sig.name.lower()}')
    talker.publish_path()  # before the recorder exists: it must get it (transient local)
    bag = tmp_path / 'bag'
    log = tmp_path / 'recorder.log'
    watch = StatusWatch(f'watch_{sig.name.lower()}')
    proc = start_recorder(bag, log)
    try:
        talker.wait_for_recorder(proc)
        # What a supervisor reads on /diagnostics: the bag and the messages per topic.
        first = watch.wait_for('/recorder_node', lambda s: True, 10.0)
        assert first is not None, 'no /diagnostics status of the recorder'
        assert first.values['bag'] == str(bag) and first.count('/joint_states') == 0
        n = 1000
        t0 = time.monotonic()
        t1 = talker.publish_stream(n, 500.0)
        print(f'published {n} joint_states in {t1 - t0:.2f} s ({n / (t1 - t0):.0f} Hz)')
        done = watch.wait_for('/recorder_node', lambda s: s.count('/joint_states') == n, 5.0)
        assert done is not None, f'the recorder reported {watch.latest("/recorder_node")}'
        assert done.level == 0 and done.count('/forward_velocity_controller/commands') == n
        time.sleep(0.5)
        assert stop(proc, sig) == 0, log.read_text()
    finally:
        watch.close()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        talker.destroy_node()
    text = log.read_text()
    # The summary goes through the node's logger (console, log file and /rosout).
    assert re.search(r'\[INFO\] \[[0-9.]+\] \[recorder_node\]: bag .* closed: ', text), text
    check_complete(bag, n)


def test_recorder_records_its_backlog_on_stop(ros, tmp_path):
    """A recorder that lags behind still records, on SIGINT, what it had been sent.

    The recorder process is stopped (SIGSTOP) while the talker publishes, and SIGINT is sent
    before it continues, then once more (as a user pressing Ctrl-C twice): on SIGCONT it sees
    the stop at once, with the stream still queued in its subscriptions (the end of a run on a
    machine where it lags behind). Rarely it takes the whole stream before it sees the signal;
    the run is then repeated (3 at most), so that one of them shows the drain.
    """
    n, drains = 100, []
    for attempt in range(3):
        talker = Talker(f'talker_backlog_{attempt}')
        talker.publish_path()
        bag = tmp_path / f'bag{attempt}'
        log = tmp_path / f'recorder{attempt}.log'
        proc = start_recorder(bag, log)
        try:
            talker.wait_for_recorder(proc)
            os.kill(proc.pid, signal.SIGSTOP)
            try:
                talker.publish_stream(n, 2000.0)
                time.sleep(0.2)
                proc.send_signal(signal.SIGINT)
            finally:
                os.kill(proc.pid, signal.SIGCONT)
            assert stop(proc, signal.SIGINT) == 0, log.read_text()
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            talker.destroy_node()
        check_complete(bag, n)
        found = re.search(r'recorded (\d+) messages still queued at the stop', log.read_text())
        drains.append(int(found.group(1)) if found else 0)
        if drains[-1] > 0:
            break
    print(f'messages recorded after the stop, per run: {drains}')
    assert drains[-1] > 0, 'the recorder never had a backlog at the stop'


def test_recorder_refuses_non_empty_output(tmp_path):
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'x').write_text('x')
    proc = start_recorder(bag, tmp_path / 'log.txt')
    assert proc.wait(30) == 2
    assert 'not empty' in (tmp_path / 'log.txt').read_text()


def test_recorder_sigkill_then_salvage(ros, tmp_path):
    talker = Talker('talker_kill')
    talker.publish_path()
    bag = tmp_path / 'bag'
    proc = start_recorder(bag, tmp_path / 'recorder.log', '-p', 'flush_period:=0.5')
    try:
        talker.wait_for_recorder(proc)
        rate, n = 500.0, 2000
        talker.publish_stream(n, rate)
        time.sleep(0.2)
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        talker.destroy_node()
    assert not (bag / 'metadata.yaml').exists()
    out = tmp_path / 'salvaged'
    res = subprocess.run([str(EXE.parent / 'salvage_bag'), str(bag), '--output', str(out)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    print(res.stdout)
    msgs = read_with_rosbags(out)
    got = [int(m.position[0]) for _, m in msgs['/joint_states']]
    assert got == list(range(len(got)))  # a prefix, no holes
    lost = n - len(got)
    print(f'SIGKILL: {len(got)}/{n} joint_states salvaged, lost {lost} = {lost / rate:.2f} s')
    sys.stdout.flush()
    assert lost <= rate * 1.0 + 50
    assert len(read_with_mcap(out)['/joint_states']) == len(got)
    assert msgs['__qos__'][0]['/planned_path'][0].durability.name == 'TRANSIENT_LOCAL'
