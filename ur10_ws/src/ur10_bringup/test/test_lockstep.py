"""Deterministic lockstep mode: the node graph equals the offline simulation.

run_graph.sh --lockstep starts sim_node publishing /clock and stepping only when the command
answering its last joint state has arrived; planner_node and controller_node run on that clock
and answer every joint state in order. The recorded joint trajectory must then equal the
offline closed-loop simulation (ur10_controller.offline) of the same scenario, step for step.
"""

from __future__ import annotations

import os
from pathlib import Path
import subprocess
import time

import numpy as np
import pytest

SCENARIO = Path(__file__).resolve().parents[1] / 'config/scenarios/report_4_3.yaml'


def _installed(pkg: str, exe: str) -> Path:
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        p = Path(prefix) / 'lib' / pkg / exe
        if p.is_file():
            return p
    pytest.fail(f'{pkg}/{exe} is not installed: build the workspace (scripts/env.sh)')


def _ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


@pytest.fixture(scope='module')
def lockstep_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('lockstep')
    env = dict(os.environ, ROS_DOMAIN_ID=str(200 + os.getpid() % 30),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    t0 = time.perf_counter()
    proc = subprocess.run([str(_installed('ur10_bringup', 'run_graph.sh')), '--scenario',
                           'report_4_3', '--output-dir', str(out), '--settle-time', '4',
                           '--lockstep'], env=env, capture_output=True, text=True,
                          timeout=300)
    wall = time.perf_counter() - t0
    assert proc.returncode == 0, proc.stderr[-4000:]
    from rosbags.highlevel import AnyReader
    js, path_start, last_answer = [], None, None
    with AnyReader([out / 'bag']) as reader:
        for conn, _, raw in reader.messages():
            if conn.topic == '/joint_states':
                m = reader.deserialize(raw, conn.msgtype)
                js.append((_ns(m.header.stamp), *m.position))
            elif conn.topic == '/planned_path':
                m = reader.deserialize(raw, conn.msgtype)
                path_start = _ns(m.poses[0].header.stamp)  # = the plan's start time
            elif conn.topic == '/tracking_error':
                last_answer = _ns(reader.deserialize(raw, conn.msgtype).header.stamp)
    return np.array(js, dtype=object), path_start, last_answer, wall, out


def test_graph_equals_offline_simulation(lockstep_run):
    from ur10_controller.offline import simulate
    from ur10_controller.scenario import load_scenario
    js, path_start, last_answer, wall, _ = lockstep_run
    assert path_start is not None and last_answer is not None
    stamps = js[:, 0].astype(np.int64)
    q = js[:, 1:].astype(float)
    scenario = load_scenario(SCENARIO)
    dt_ns = int(round(1e9 / scenario.rate_hz))
    # Offline step k is at t = k dt, its motion starts at start_delay; the graph's at the
    # planned path's first stamp. Compare while the controller was answering.
    k = (stamps - path_start) // dt_ns + int(round(scenario.start_delay * scenario.rate_hz))
    assert np.all((stamps - path_start) % dt_ns == 0), 'sim time not on the step grid'
    use = (k >= 0) & (stamps <= last_answer)
    res = simulate(scenario, total_time=(int(k[use].max()) + 1) / scenario.rate_hz)
    diff = np.abs(q[use] - res.q[k[use]]).max()
    steps = int(use.sum())
    motion_steps = int((scenario.duration + scenario.hold_time) * scenario.rate_hz)
    print(f'\nlockstep: {steps} steps compared, max |q_graph - q_offline| = {diff:.3e} rad; '
          f'{steps / scenario.rate_hz:.1f} s simulated, whole run {wall:.1f} s of wall time')
    assert steps > motion_steps, 'the bag does not cover the motion'
    assert diff <= 1e-9


def test_one_joint_state_per_step(lockstep_run):
    js, path_start, last_answer, _, _ = lockstep_run
    stamps = js[:, 0].astype(np.int64)
    moving = stamps[stamps >= path_start]
    steps = np.diff(moving)
    # The sim advanced exactly one period per step while the graph ran (no skipped or
    # repeated steps once the plan had started).
    assert np.all(steps == steps[0]), np.unique(steps)
