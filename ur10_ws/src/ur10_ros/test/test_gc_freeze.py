"""A node process freezes its start-up objects out of the garbage collector's scans."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

PROBE = ('import gc\n'
         'from ur10_ros.ros_node import freeze_startup_objects\n'
         'before = len(gc.get_objects())\n'
         'freeze_startup_objects()\n'
         'gc.collect()\n'
         'print(before, gc.get_freeze_count(), len(gc.get_objects()))\n')


@pytest.mark.parametrize('setting', ['1', '0'])
def test_startup_objects_are_frozen_unless_disabled(setting: str) -> None:
    env = dict(os.environ, UR10_GC_FREEZE=setting)
    got = subprocess.run([sys.executable, '-c', PROBE], capture_output=True, text=True,
                         env=env, timeout=120, check=True)
    tracked, frozen, left = (int(x) for x in got.stdout.split())
    assert tracked > 10_000  # rclpy and numpy alone
    if setting == '1':
        # Every object of start-up that is not garbage is frozen: a full collection scans
        # only what came since.
        assert frozen > tracked // 2 and left < 100
    else:
        assert frozen == 0 and left >= tracked // 2
