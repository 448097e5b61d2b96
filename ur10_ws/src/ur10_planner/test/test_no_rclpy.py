"""The planner core must import without rclpy (it is a plain numpy library)."""

from __future__ import annotations

import subprocess
import sys


def test_core_does_not_import_rclpy() -> None:
    code = ('import sys\n'
            'import ur10_planner, ur10_planner.config, ur10_planner.cli, '
            'ur10_planner.report_case, ur10_planner.runtime\n'
            'from ur10_planner import CartesianSegment, CartesianPlan, PlanSample, quintic, '
            'PlannerError\n'
            "assert 'ur10_planner.segment' in sys.modules\n"
            "print('rclpy' in sys.modules)\n")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120, check=True)
    assert out.stdout.strip() == 'False', out.stdout + out.stderr
