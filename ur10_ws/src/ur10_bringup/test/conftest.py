"""Shared fixture of the ur10_bringup tests: the environment their ROS processes run in."""

from __future__ import annotations

from collections.abc import Callable
import os
from pathlib import Path
import sys

import pytest

INSTALL = Path(__file__).resolve().parents[3] / 'install'


def _ros_env(domain: int) -> dict[str, str]:
    """The environment of scripts/env.sh on ROS_DOMAIN_ID ``domain`` (localhost discovery),
    made complete if pytest was started without it."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    prefixes = [p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    for pkg in sorted(p.name for p in INSTALL.iterdir() if (p / 'share').is_dir()):
        if str(INSTALL / pkg) not in prefixes:
            prefixes.insert(0, str(INSTALL / pkg))
    if sys.prefix not in prefixes:
        prefixes.append(sys.prefix)
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(prefixes)
    env['PATH'] = os.pathsep.join([str(Path(sys.executable).parent), env.get('PATH', '')])
    env.setdefault('ROS_LOG_DIR', str(Path(env.get('TMPDIR', '/tmp')) / 'ur10_ros_log'))
    return env


@pytest.fixture(scope='session')
def ros_env() -> Callable[[int], dict[str, str]]:
    """``ros_env(domain)``: the environment for a process on that ROS domain."""
    return _ros_env
