"""ur10_ros.topics and ur10_ros.wire import no rclpy: the analysis reads bags with them."""

from __future__ import annotations

import os
import subprocess
import sys

PROBE = ("import sys\n"
         "for name in {modules!r}:\n"
         "    __import__(name)\n"
         "print(sorted(m for m in sys.modules if m.split('.')[0] == 'rclpy'))\n")


def loaded_rclpy(*modules: str) -> str:
    proc = subprocess.run([sys.executable, '-c', PROBE.format(modules=modules)],
                          capture_output=True, text=True, timeout=60, env=dict(os.environ))
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip()


def test_topics_and_wire_leave_rclpy_out() -> None:
    assert loaded_rclpy('ur10_ros', 'ur10_ros.topics', 'ur10_ros.wire') == '[]'


def test_the_probe_sees_rclpy_when_the_node_helpers_load() -> None:
    assert loaded_rclpy('ur10_ros.ros_node') != '[]'
