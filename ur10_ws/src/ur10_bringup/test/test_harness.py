"""The graph tests' harness itself (graph_harness.py): domains, stops, waits, the stamp join.

Real processes (bash and sleep), no ROS: each check takes well under a second.
"""

from __future__ import annotations

from pathlib import Path
import signal
import time

from graph_harness import (
    DOMAINS,
    OTHER_PACKAGES_DOMAINS,
    Processes,
    ros_domain,
    ros_env,
    stamp_index,
    wait_for_file,
    wait_until,
)
import numpy as np
import pytest


def test_domains_are_the_ones_each_module_had_and_apart() -> None:
    # The values the modules used before they shared this table.
    assert {m: ros_domain(m, pid=0) for m in DOMAINS} == {
        'composition': 41, 'end_to_end': 51, 'ros_native': 99, 'load': 224,
        'singularities': 225, 'programs': 228, 'two_hosts': 229, 'faults': 230,
        'lockstep_faults': 231, 'namespaces': 232}
    assert [ros_domain('singularities', k) for k in range(3)] == [225, 226, 227]
    assert {ros_domain('end_to_end', 2, pid) for pid in range(16)} == set(range(53, 99, 3))
    assert {ros_domain('composition', pid=pid) for pid in range(100)} == set(range(41, 50))
    assert {ros_domain('ros_native', pid=pid) for pid in range(10)} == {99, 100}
    with pytest.raises(AssertionError):
        ros_domain('faults', 1)
    # Every domain any module can take, per module: apart from every other module's, and
    # within Fast DDS's range (0..232). (The other packages' node tests pick their own.)
    taken = {m: {first + c * per_run + k for c in range(choices) for k in range(per_run)}
             for m, (first, choices, per_run) in DOMAINS.items()}
    for m, ids in taken.items():
        assert ids <= set(range(0, 233)), m
        for other, other_ids in taken.items():
            assert other == m or not ids & other_ids, (m, other, sorted(ids & other_ids))
    assert all(0 <= lo <= hi <= 232 for lo, hi in OTHER_PACKAGES_DOMAINS.values())


def test_ros_env_is_on_its_domain_and_localhost_only() -> None:
    env = ros_env(7, {'PATH': '/usr/bin', 'ROS_DOMAIN_ID': '3',
                      'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'})
    assert env['ROS_DOMAIN_ID'] == '7'
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert env['PYTHONUNBUFFERED'] == '1' and 'ROS_LOG_DIR' in env
    assert any(p.endswith('/install/ur10_bringup') for p in env['AMENT_PREFIX_PATH'].split(':'))


def test_stop_escalates_from_sigint_to_sigterm_to_sigkill(tmp_path: Path) -> None:
    with Processes(tmp_path) as procs:
        plain = procs.start('plain', ['bash', '-c', 'echo up; exec sleep 60'])
        deaf = procs.start('deaf', ['bash', '-c', "trap '' INT; echo up; sleep 60 & wait"])
        deafer = procs.start('deafer', ['bash', '-c',
                                        "trap '' INT TERM; echo up; sleep 60 & wait"])
        for p in (plain, deaf, deafer):
            p.wait_log('up', timeout=10.0)
        t0 = time.monotonic()
        stopped = [p.stop(signal.SIGINT, timeout=0.5, term_timeout=0.5)
                   for p in (plain, deaf, deafer)]
        assert time.monotonic() - t0 < 15.0
    assert [(s.code, s.by) for s in stopped] == [
        (-signal.SIGINT, 'SIGINT'), (-signal.SIGTERM, 'SIGTERM'), (-signal.SIGKILL, 'SIGKILL')]
    assert all(s.output.startswith('up') for s in stopped)
    assert [p.code for p in procs.procs] == [s.code for s in stopped]
    assert (tmp_path / 'logs' / 'deaf.log').read_text().startswith('up')


def test_a_shell_script_gets_sigint_even_when_pytest_ignores_it(tmp_path: Path) -> None:
    # (pytest started as a background job of a script ignores SIGINT, and so would its
    # children: run_graph.sh could not trap it.)
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with Processes(tmp_path) as procs:
            # (Its trap ends the background sleep too: a shell's background job ignores
            # SIGINT, and the harness would wait for it to end.)
            script = procs.start('script', ['bash', '-c', 'trap "echo got SIGINT; kill %1; '
                                                          'exit 3" INT; echo up; sleep 30 & wait'])
            script.wait_log('up', timeout=10.0)
            script.send(signal.SIGINT, group=False)
            assert script.wait_exit(timeout=10.0) == 3
    finally:
        signal.signal(signal.SIGINT, previous)
    assert 'got SIGINT' in script.text()


def test_waits_end_at_their_condition_or_when_a_watched_process_dies(tmp_path: Path) -> None:
    with Processes(tmp_path) as procs:
        short = procs.start('short', ['bash', '-c', 'echo bye; exit 4'])
        with pytest.raises(pytest.fail.Exception, match=r'short exited \(4\)'):
            wait_until(lambda: False, 30.0, 'nothing', alive=[short])
        t0 = time.monotonic()
        with pytest.raises(pytest.fail.Exception, match='no nothing within 0.2 s'):
            wait_until(lambda: False, 0.2, 'nothing')
        assert time.monotonic() - t0 < 5.0
        writer = procs.start('writer', ['bash', '-c', f'sleep 0.3; touch {tmp_path / "f"}'])
        assert wait_for_file(tmp_path / 'f', timeout=10.0, alive=[]) == tmp_path / 'f'
        assert writer.wait_exit(timeout=10.0) == 0
        assert wait_until(lambda: 42, 1.0, 'a value') == 42


def test_stamp_join_is_exact_to_the_nanosecond() -> None:
    stamps = np.array([1_000_000_000_000_000_001, 1_000_000_000_002_000_001], dtype=np.int64)
    np.testing.assert_array_equal(stamp_index(stamps, stamps[::-1]), [1, 0])
    with pytest.raises(AssertionError, match='have no equal stamp'):
        stamp_index(stamps, stamps + 1)
    with pytest.raises(AssertionError):
        stamp_index(np.zeros(0, dtype=np.int64), stamps[:1])
