"""The ur10_controller core is a plain numpy library: importing it never loads rclpy."""

from __future__ import annotations

import os
import subprocess
import sys

CORE = ['ur10_controller', 'ur10_controller.controller_config', 'ur10_controller.law',
        'ur10_controller.rate_limiter', 'ur10_controller.pose_controller',
        'ur10_bringup.offline', 'ur10_bringup.scenario', 'ur10_controller.errors']


def test_core_imports_leave_rclpy_out() -> None:
    code = (
        'import sys\n'
        f'for name in {CORE!r}:\n'
        '    __import__(name)\n'
        'import ur10_bringup.offline as off\n'
        "assert hasattr(off, 'simulate')\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rcl_interfaces',"
        " 'sensor_msgs', 'geometry_msgs', 'std_msgs'))\n"
        "print('LOADED', bad)\n"
        'sys.exit(1 if bad else 0)\n')
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=60, env=dict(os.environ))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'LOADED []' in proc.stdout


def test_the_check_can_fail() -> None:
    # The same probe sees rclpy when the node module is imported: the test above is real.
    code = ('import sys\nimport ur10_controller.controller_node\n'
            "sys.exit(0 if 'rclpy' in sys.modules else 1)\n")
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=60, env=dict(os.environ))
    assert proc.returncode == 0, proc.stdout + proc.stderr
