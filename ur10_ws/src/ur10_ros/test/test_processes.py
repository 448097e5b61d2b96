"""ur10_ros.processes with real processes: process groups, the stop sequence, CPU accounting."""

from __future__ import annotations

from pathlib import Path
import signal
import sys
import time

import pytest

from ur10_ros.processes import (
    cpu_seconds,
    descendants,
    group_cpu_seconds,
    pid_alive,
    processes_in_groups,
    ProcessSet,
)

IGNORES_SIGINT = ('import signal, sys, time\n'
                  'signal.signal(signal.SIGINT, signal.SIG_IGN)\n'
                  'print("ready", flush=True)\n'
                  'time.sleep(60)\n')
# Burns 0.3 s of CPU, then says so and sleeps: its CPU time is known whatever the machine.
BURNS = ('import time\n'
         'while time.process_time() < 0.3:\n'
         '    pass\n'
         'print("burnt", flush=True)\n'
         'time.sleep(60)\n')


def wait_for(proc, text: str, timeout: float = 20.0) -> None:
    deadline = time.monotonic() + timeout
    while text not in proc.text():
        assert proc.alive(), f'{proc.name} exited ({proc.code}): {proc.text()}'
        assert time.monotonic() < deadline, f'no {text!r} from {proc.name}'
        time.sleep(0.02)


def test_sigint_stops_a_process_and_its_group(tmp_path: Path) -> None:
    with ProcessSet(tmp_path) as procs:
        # The shell and the sleep it runs share the shell's group: both get the signal.
        proc = procs.start('sleeper', ['sh', '-c', 'echo started; sleep 60; echo never'])
        wait_for(proc, 'started')
        assert len(processes_in_groups([proc.pid])) == 2
        assert set(descendants(proc.pid).values()) == {proc.pid}
        stopped = proc.stop(timeout=10.0)
    assert stopped.by == 'SIGINT' and stopped.code != 0
    assert stopped.output == 'started\n'
    assert processes_in_groups([proc.pid]) == [] and not pid_alive(proc.pid)


def test_a_child_left_by_its_leader_is_stopped_too(tmp_path: Path) -> None:
    with ProcessSet(tmp_path) as procs:
        # A shell's background job ignores SIGINT: the shell ends on it, the sleep does not,
        # and the stop goes on (SIGTERM) until the group is empty.
        proc = procs.start('sleeper', ['sh', '-c', 'sleep 60 & echo started; wait'])
        wait_for(proc, 'started')
        deadline = time.monotonic() + 20.0  # until the sleep runs (it ignores SIGINT since)
        while not any(c.startswith('sleep 60') for c in processes_in_groups([proc.pid])):
            assert time.monotonic() < deadline, processes_in_groups([proc.pid])
            time.sleep(0.02)
        stopped = proc.stop(timeout=1.0)
    assert stopped.by == 'SIGTERM'
    assert processes_in_groups([proc.pid]) == [] and not pid_alive(proc.pid)


def test_a_process_that_ended_is_not_signalled(tmp_path: Path) -> None:
    with ProcessSet(tmp_path) as procs:
        proc = procs.start('short', ['sh', '-c', 'echo bye; exit 3'])
        assert proc.wait(20.0) == 3
        assert not proc.kill(signal.SIGINT)
        stopped = proc.stop()
    assert stopped == type(stopped)(3, 'bye\n', '')


def test_cpu_time_of_a_process_and_of_its_group(tmp_path: Path) -> None:
    with ProcessSet(tmp_path) as procs:
        proc = procs.start('burner', [sys.executable, '-c', BURNS])
        wait_for(proc, 'burnt')
        own, group = cpu_seconds(proc.pid), proc.cpu_seconds()
        assert own >= 0.29 and group == pytest.approx(own, abs=0.02)
    assert group_cpu_seconds(proc.pid) == 0.0
    with pytest.raises(ProcessLookupError):
        cpu_seconds(proc.pid)


def test_the_block_stops_every_process_even_on_an_error(tmp_path: Path) -> None:
    procs = ProcessSet(tmp_path / 'logs', grace_s=0.5)  # 'stubborn' waits it out
    with pytest.raises(RuntimeError, match='in the block'):
        with procs:
            for _ in range(3):
                procs.start('sleeper', ['sleep', '60'])
            procs.start('stubborn', [sys.executable, '-c', IGNORES_SIGINT])
            wait_for(procs.procs[-1], 'ready')
            raise RuntimeError('in the block')
    assert [p.alive() for p in procs.procs] == [False] * 4
    assert sorted(p.log.name for p in procs.procs) == [
        'sleeper.1.log', 'sleeper.2.log', 'sleeper.log', 'stubborn.log']
