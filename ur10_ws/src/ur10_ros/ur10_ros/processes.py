"""The graph's processes: each in a process group of its own, stopped as Ctrl-C does.

One place for what every supervisor of the node graph needs: ``run_graph`` (ur10_bringup),
the graph tests' harness and the benchmarks start their processes with :class:`ProcessSet`
and read ``/proc`` through the functions here; the node tests, which read a node's output
through pipes, stop it with :func:`stop_piped`. No ROS: a process is a command line.

Each process leads a session (so a process group) of its own, with stdin from /dev/null and
stdout and stderr in a log file. It is signalled by its process group id, so a node started
through ``nice`` or ``ros2 run`` gets the signal together with the processes it starts, and
nothing is ever signalled by name. Stopping sends SIGINT first (what Ctrl-C sends, and what
every node of this workspace shuts down cleanly on), then SIGTERM, then SIGKILL, each after a
timeout.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
import os
from pathlib import Path
import signal
import subprocess
import time
from types import TracebackType

CLOCK_TICKS_PER_S = os.sysconf('SC_CLK_TCK')
"""Units of the CPU times in ``/proc/<pid>/stat`` per second."""

# Fields of /proc/<pid>/stat after the command name (proc(5), counted from 0 here).
_STATE, _PPID, _PGRP, _UTIME, _STIME = 0, 1, 2, 11, 12


def proc_stat(pid: int) -> list[str] | None:
    """The fields of ``/proc/<pid>/stat`` after the command name (None: no such process).

    Index 0 is the state (``'Z'``: a zombie), 1 the parent pid, 2 the process group, 11 and
    12 the user and system CPU time in clock ticks (:data:`CLOCK_TICKS_PER_S`).
    """
    try:
        return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except (OSError, IndexError):
        return None


def pid_alive(pid: int) -> bool:
    """True while process ``pid`` exists and is not a zombie."""
    fields = proc_stat(pid)
    return fields is not None and fields[_STATE] != 'Z'


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of process ``pid`` so far, s.

    Raises:
        ProcessLookupError: there is no such process.
    """
    fields = proc_stat(pid)
    if fields is None:
        raise ProcessLookupError(f'no process {pid}')
    return (int(fields[_UTIME]) + int(fields[_STIME])) / CLOCK_TICKS_PER_S


def _live_pids() -> Iterable[tuple[int, list[str]]]:
    """(pid, stat fields) of every live process of this machine (pid namespace)."""
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            fields = proc_stat(int(entry))
            if fields is not None and fields[_STATE] != 'Z':
                yield int(entry), fields


def group_cpu_seconds(pgid: int) -> float:
    """User + system CPU time of the live processes of process group ``pgid``, s."""
    return sum(int(f[_UTIME]) + int(f[_STIME])
               for _, f in _live_pids() if int(f[_PGRP]) == pgid) / CLOCK_TICKS_PER_S


def processes_in_groups(pgids: Iterable[int]) -> list[str]:
    """Command lines (arguments joined by spaces) of the live processes of groups ``pgids``."""
    groups, out = set(pgids), []
    for pid, fields in _live_pids():
        if int(fields[_PGRP]) in groups:
            try:
                out.append(Path(f'/proc/{pid}/cmdline').read_text().replace('\0', ' '))
            except OSError:
                continue
    return out


def descendants(root_pid: int) -> dict[int, int]:
    """Pid -> process group id of every live process below ``root_pid`` (not itself)."""
    parent, group = {}, {}
    for pid, fields in _live_pids():
        parent[pid], group[pid] = int(fields[_PPID]), int(fields[_PGRP])
    below = {}
    for pid in parent:
        p = pid
        while p in parent and p != root_pid and p > 1:
            p = parent[p]
        if p == root_pid and pid != root_pid:
            below[pid] = group[pid]
    return below


def sigint_default() -> list[str]:
    """``env --default-signal=INT`` when this process ignores SIGINT, else nothing.

    A process inherits an ignored SIGINT (a background job of a non-interactive shell has one)
    and a shell script cannot trap a signal ignored at its start: put this before a command
    that must stop on SIGINT. (coreutils' env since 8.31.)
    """
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
        return []
    return ['env', '--default-signal=INT']


def stop_piped(proc: subprocess.Popen[str], sig: int = signal.SIGINT,
               timeout: float = 15.0) -> tuple[int, str]:
    """Stop a process whose output is piped to the caller: ``sig``, then SIGKILL.

    For a node a test starts by itself with :class:`subprocess.Popen` and reads the output
    of: the pipes are drained while it waits (a full pipe would block the process). Sends
    ``sig`` unless it has exited, waits ``timeout`` s, then sends SIGKILL.

    Returns:
        (exit code, its stdout followed by its stderr when that was piped separately).
    """
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    return proc.returncode, (out or '') + (err or '')


@dataclass(frozen=True)
class Stopped:
    """How a process ended: exit code, output, and the signal that ended it.

    ``code`` is negative for a signal; ``by`` is ``'SIGINT'``, ``'SIGTERM'``, ``'SIGKILL'`` or
    '' if it had exited by itself.
    """

    code: int
    output: str
    by: str


class GraphProcess:
    """One process of a :class:`ProcessSet`, leader of a process group of its own.

    Its stdout and stderr go to its log file.

    Args:
        name: what logs and messages call it (e.g. the node's executable).
        popen: the started process.
        log: its log file.
    """

    def __init__(self, name: str, popen: subprocess.Popen[bytes], log: Path) -> None:
        """Wrap a started process (see :meth:`ProcessSet.start`)."""
        self.name = name
        self.popen = popen
        self.log = log
        self.started = time.time()
        """Wall time it was started, s."""
        self.code: int | None = None
        """Exit code once it ended (negative: the signal)."""

    @property
    def pid(self) -> int:
        """Its pid (= its process group id)."""
        return self.popen.pid

    def text(self) -> str:
        """Its output so far."""
        return self.log.read_text(errors='replace') if self.log.exists() else ''

    def tail(self, chars: int = 3000) -> str:
        """The end of its output (for error messages)."""
        return self.text()[-chars:]

    def alive(self) -> bool:
        """True while it runs (reaps it, and sets :attr:`code`, once it has ended)."""
        if self.popen.poll() is None:
            return True
        self.code = self.popen.returncode
        return False

    def wait(self, timeout: float) -> int | None:
        """Wait up to ``timeout`` s for it to end; its exit code, None if it still runs."""
        try:
            self.code = self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None
        return self.code

    def cpu_seconds(self) -> float:
        """CPU time of its process group so far, s (0 once every process of it has ended)."""
        return group_cpu_seconds(self.pid)

    def kill(self, sig: int, group: bool = True) -> bool:
        """Send ``sig`` to its process group (or to its pid only); False if it had ended."""
        if not self.alive():
            return False
        try:
            (os.killpg if group else os.kill)(self.pid, sig)
        except ProcessLookupError:
            return False
        return True

    def running(self) -> bool:
        """True while it, or any process of its group, runs (reaps it once it has ended).

        A child can outlive the leader: one started in the background by a shell ignores
        SIGINT, so the group is stopped only when it is empty.
        """
        return self.alive() or bool(processes_in_groups([self.pid]))

    def wait_group(self, timeout: float) -> bool:
        """Wait up to ``timeout`` s until no process of its group runs; True once none does."""
        deadline = time.monotonic() + timeout
        while self.running():
            left = deadline - time.monotonic()
            if left <= 0.0:
                return False
            if self.wait(min(0.05, left)) is not None:
                continue
            if not self.alive():  # the leader is gone, a child of it is not
                time.sleep(min(0.05, left))
        return True

    def stop(self, sig: int = signal.SIGINT, timeout: float = 20.0,
             term_timeout: float = 5.0, kill_timeout: float = 10.0) -> Stopped:
        """Stop its group: ``sig``, then SIGTERM, then SIGKILL, each after its timeout.

        Args:
            sig: the first signal (SIGINT: what Ctrl-C sends).
            timeout: s to wait after ``sig``.
            term_timeout: s to wait after SIGTERM.
            kill_timeout: s to wait after SIGKILL.

        Returns:
            Its exit code, output and the signal after which its group was empty.

        Raises:
            RuntimeError: a process of it survived SIGKILL (uninterruptible sleep).
        """
        by = ''
        for s, wait in ((sig, timeout), (signal.SIGTERM, term_timeout),
                        (signal.SIGKILL, kill_timeout)):
            if not self.running():
                break
            try:
                os.killpg(self.pid, s)
            except ProcessLookupError:
                break
            if self.wait_group(wait):
                by = signal.Signals(s).name
                break
        if self.running() or self.code is None:
            raise RuntimeError(f'{self.name} (pid {self.pid}) survived SIGKILL')
        return Stopped(self.code, self.text(), by)


class ProcessSet:
    """The processes one supervisor starts, stopped by their process group ids at the end.

    Every one still running when the ``with`` block ends (or at :meth:`stop_all`) is stopped.

    Args:
        logs: folder of the log files (``<name>.log``, ``<name>.1.log`` for a second process
            of that name, ...); made if missing.
        env: environment of the processes (default: this process's).
        cwd: their working directory (default: this process's).
        prefix: put before every command (e.g. ``ip netns exec <ns>``).
        grace_s: s between the SIGINT and the SIGTERM of the stop at the end (a node's clean
            shutdown, a recorder's last flush, takes seconds on a loaded machine).
    """

    def __init__(self, logs: Path, env: dict[str, str] | None = None, cwd: Path | None = None,
                 prefix: Sequence[str] = (), grace_s: float = 10.0) -> None:
        """Nothing is started yet; the log folder is made."""
        self.logs = logs
        self.logs.mkdir(parents=True, exist_ok=True)
        self.env = env
        self.cwd = cwd
        self.prefix = list(prefix)
        self.grace_s = grace_s
        self.procs: list[GraphProcess] = []
        """Every process started, in order."""

    def __enter__(self) -> ProcessSet:
        """Start using it (``with ProcessSet(...) as procs:``)."""
        return self

    def __exit__(self, kind: type[BaseException] | None, err: BaseException | None,
                 tb: TracebackType | None) -> None:
        """Stop every process still running (:meth:`stop_all` with ``grace_s``)."""
        self.stop_all(self.grace_s)

    def start(self, name: str, cmd: Sequence[str], env: dict[str, str] | None = None,
              log_name: str | None = None, nice: Sequence[str] = (),
              prefix: Sequence[str] | None = None) -> GraphProcess:
        """Start ``cmd`` in a session of its own; the process.

        The command runs after ``prefix`` (default :attr:`prefix`) and ``nice``, with stdin
        from /dev/null, stdout and stderr into its log file, and SIGINT not ignored.

        Raises:
            OSError: the command cannot be started (not found, not executable).
        """
        n = sum(p.name == name for p in self.procs)
        log = self.logs / f'{log_name or (name if n == 0 else f"{name}.{n}")}.log'
        first = self.prefix if prefix is None else list(prefix)
        with open(log, 'wb') as f:
            popen = subprocess.Popen([*first, *sigint_default(), *nice, *cmd],
                                     stdin=subprocess.DEVNULL, stdout=f,
                                     stderr=subprocess.STDOUT,
                                     env=self.env if env is None else env, cwd=self.cwd,
                                     start_new_session=True)
        proc = GraphProcess(name, popen, log)
        self.procs.append(proc)
        return proc

    def stop_all(self, grace: float = 10.0) -> None:
        """Stop every process group still running: SIGINT to all, SIGTERM, SIGKILL.

        SIGTERM goes to what is left after ``grace`` s, SIGKILL 5 s after that.
        """
        running = [p for p in self.procs if p.running()]
        for sig, wait in ((signal.SIGINT, grace), (signal.SIGTERM, 5.0),
                          (signal.SIGKILL, 10.0)):
            for p in running:
                try:
                    os.killpg(p.pid, sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + wait
            for p in running:
                p.wait_group(max(0.1, deadline - time.monotonic()))
            running = [p for p in running if p.running()]
            if not running:
                break
