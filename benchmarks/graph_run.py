"""Shared by the graph benchmarks: run run_graph.sh so that an interrupt leaves nothing behind."""

from __future__ import annotations

import signal
import subprocess


def run_script(cmd: list[str], env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    """Run run_graph.sh (``cmd``) to its end and return its exit code and output.

    On Ctrl-C or any error it is sent SIGINT first, so that its trap stops every node it
    started (each in a process group of its own); killing it would orphan them.
    """
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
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
