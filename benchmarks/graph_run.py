"""Shared by the graph benchmarks: run run_graph.sh safely, and watch its processes' CPU."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
import os
from pathlib import Path
import signal
import subprocess
import threading
import time

from ur10_ros.processes import cpu_seconds, descendants


def run_script(cmd: list[str], env: dict[str, str],
               on_start: Callable[[int], None] | None = None) -> subprocess.CompletedProcess[str]:
    """Run run_graph.sh (``cmd``) to its end and return its exit code and output.

    On Ctrl-C or any error it is sent SIGINT first, so that its trap stops every node it
    started (each in a process group of its own); killing it would orphan them.
    ``on_start(pid)`` is called once the script runs (e.g. to watch its processes).
    """
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        if on_start is not None:
            on_start(proc.pid)
        out, err = proc.communicate()
    except BaseException:
        proc.send_signal(signal.SIGINT)
        try:
            proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
        raise
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


def node_name(pid: int) -> str:
    """The graph node a process runs, from its command line (its executable's name)."""
    try:
        args = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
    except OSError:
        return ''
    for arg in args:
        base = os.path.basename(arg.decode(errors='replace'))
        if base in ('sim_node', 'controller_node', 'planner_node', 'recorder_node',
                    'loop_container'):
            return base
    return ''


@dataclass
class CpuMonitor:
    """Samples the CPU time of every graph node started under one process, every ``period``.

    ``samples[name]`` is a list of ``(wall time s, CPU s)`` of that node (its process group:
    a node under ``nice`` or ``ros2 run`` counts with the processes it starts).
    """

    root_pid: int
    period: float = 0.2
    samples: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    _stop: threading.Event = field(default_factory=threading.Event)
    _thread: threading.Thread | None = None

    def start(self) -> None:
        """Start sampling in a thread of its own."""
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop sampling."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()

    def _run(self) -> None:
        names: dict[int, str] = {}
        while not self._stop.is_set():
            now = time.time()
            per_node: dict[str, float] = {}
            for pid in descendants(self.root_pid):
                if pid not in names:
                    names[pid] = node_name(pid)
                name = names[pid]
                if not name:
                    continue
                try:
                    per_node[name] = per_node.get(name, 0.0) + cpu_seconds(pid)
                except ProcessLookupError:
                    continue
            for name, cpu in per_node.items():
                self.samples.setdefault(name, []).append((now, cpu))
            self._stop.wait(self.period)

    def cpu_between(self, name: str, t0: float, t1: float) -> float:
        """CPU seconds node ``name`` used between wall times t0 and t1 (nearest samples)."""
        series = self.samples.get(name, [])
        if not series:
            return float('nan')

        def at(t: float) -> float:
            best = min(series, key=lambda s: abs(s[0] - t))
            return best[1]
        return at(t1) - at(t0)
