"""WriterWatch: when a loop topic has a writer too many, and when the node may resume."""

from __future__ import annotations

from ur10_ros.writers import Conflict, PeerReports, REPORT_TTL_S, WriterWatch

CMD = '/forward_velocity_controller/commands'
JS = '/joint_states'


def test_a_second_writer_is_a_conflict_at_once_naming_every_writer() -> None:
    watch = WriterWatch({CMD: 1, JS: 1}, clear_time_s=0.5)
    assert watch.update(0.0, {CMD: ['/controller_node'], JS: ['/sim_node']}) is None
    assert not watch.blocked and watch.reason == ''
    line = watch.update(0.1, {CMD: ['/teleop', '/controller_node'], JS: ['/sim_node']})
    assert line is not None and line[0] == 2
    assert watch.blocked and watch.detections == 1
    assert watch.conflicts == (Conflict(CMD, 1, ('/controller_node', '/teleop')),)
    assert watch.reason == f'2 publishers of {CMD} (1 allowed): /controller_node, /teleop'
    assert watch.reason in line[1]
    # The same conflict again: no new line.
    assert watch.update(0.2, {CMD: ['/controller_node', '/teleop'], JS: ['/sim_node']}) is None


def test_same_named_writers_count_as_two() -> None:
    watch = WriterWatch({CMD: 1}, 0.5)
    watch.update(0.0, {CMD: ['/controller_node', '/controller_node']})
    assert watch.blocked and '/controller_node, /controller_node' in watch.reason


def test_a_change_of_the_conflict_is_logged_again() -> None:
    watch = WriterWatch({CMD: 1, JS: 1}, 0.5)
    watch.update(0.0, {CMD: ['/a', '/b'], JS: ['/sim_node']})
    line = watch.update(0.1, {CMD: ['/a', '/b'], JS: ['/sim_node', '/sim_node']})
    assert line is not None and line[0] == 2 and JS in line[1] and CMD in line[1]
    assert watch.detections == 1  # still the one conflict


def test_it_resumes_only_after_the_clear_time_without_a_break() -> None:
    watch = WriterWatch({CMD: 1}, clear_time_s=0.5)
    watch.update(0.0, {CMD: ['/a', '/b']})
    assert watch.update(0.1, {CMD: ['/a']}) is None and watch.blocked
    assert watch.update(0.5, {CMD: ['/a']}) is None and watch.blocked
    # The writer comes back before the clear time is over: said again, the clear time
    # starts again, and it is still the one conflict.
    line = watch.update(0.55, {CMD: ['/a', '/b']})
    assert line is not None and line[0] == 2 and watch.blocked and watch.detections == 1
    assert watch.update(0.6, {CMD: ['/a']}) is None
    assert watch.update(1.05, {CMD: ['/a']}) is None and watch.blocked
    line = watch.update(1.1, {CMD: ['/a']})
    assert line is not None and line[0] == 0 and 'resuming' in line[1] and '/b' in line[1]
    assert not watch.blocked and watch.reason == ''
    assert watch.detections == 1
    watch.update(2.0, {CMD: ['/a', '/c']})
    assert watch.detections == 2


def test_no_writer_yet_and_a_topic_not_counted_are_no_conflict() -> None:
    watch = WriterWatch({CMD: 1, JS: 1}, 0.0)
    assert watch.update(0.0, {}) is None and not watch.blocked
    assert watch.update(0.1, {'/other': ['/x', '/y']}) is None and not watch.blocked
    watch.update(0.2, {JS: ['/x', '/y']})
    line = watch.update(0.3, {JS: ['/x']})  # clear_time 0: at once
    assert line is not None and not watch.blocked


def test_peer_reports_of_the_commands_count_until_that_node_reports_otherwise() -> None:
    peers = PeerReports(CMD, '/controller_node: eq 52 pose control')
    sim = '/sim_node: simulator'
    report = (f'writer_conflict (arm stopped): 2 publishers of {CMD} (1 allowed): '
              '(node unknown), /controller_node')
    assert not peers.update(sim, 'running', 0.0) and peers.reason == ''
    assert peers.update(sim, report, 0.1) and peers.reason == f'/sim_node reports: {report}'
    assert not peers.update(sim, report, 1.1)  # the same report again
    # Its own status, and reports about other topics, do not count.
    assert not peers.update('/controller_node: eq 52 pose control', report, 1.2)
    assert not peers.update('/planner_node: state', 'writer_conflict (not publishing): 2 '
                            'publishers of /desired_pose (1 allowed): /a, /b', 1.3)
    assert peers.update(sim, 'running', 1.4) and peers.reason == ''


def test_a_peer_report_not_repeated_expires() -> None:
    # A node that ended (a second controller stopped with Ctrl-C) never says its conflict is
    # over: its last report counts only for REPORT_TTL_S.
    peers = PeerReports(CMD, '/controller_node: eq 52 pose control')
    other = '/other/controller_node: eq 52 pose control'
    peers.update(other, f'writer_conflict: 2 publishers of {CMD} (1 allowed): /a, /b', 0.0)
    assert peers.reason and not peers.expire(REPORT_TTL_S)
    assert peers.update('/sim_node: simulator', 'running', REPORT_TTL_S + 0.1)
    assert peers.reason == ''
