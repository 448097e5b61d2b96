"""Scenarios: one parameter YAML for the whole graph, read here for the offline simulation.

A scenario file is an ordinary ROS 2 parameters file with a section per node (``sim_node``,
``planner_node``, ``controller_node``, optionally ``recorder_node``) and an optional ``/**``
section shared by all. The graph script passes it to every node with ``--params-file``; the
offline simulation reads the same keys, so both run the same experiment.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
import yaml

from ur10_controller.errors import InvalidScenarioError
from ur10_kinematics import (
    closest_inverse_kinematics,
    DHModel,
    forward_kinematics,
    get_model,
    KinematicsError,
    pose_from_position_and_orientation,
)
from ur10_planner.config import build_config, PLANNER_PARAMETERS, PlannerConfig
from ur10_planner.errors import PlannerError
from ur10_planner.runtime import check_goal

DEFAULT_PLANNER_RATE_HZ = PlannerConfig().rate_hz
"""Hz: planner_node's rate_hz when a scenario does not set it."""


@dataclass(frozen=True)
class Scenario:
    """Everything the offline simulation needs to reproduce a graph run.

    Attributes:
        name: file stem.
        model: kinematic model of every node.
        rate_hz: sim (and controller) rate, Hz.
        desired_rate_hz: the planner's rate (desired samples), Hz.
        q_start: initial joint positions, rad.
        T_base_goal: (4, 4) goal tool pose.
        duration: s, motion time (0: from the planner's speed limits).
        limits: planner limits (max_linear_speed, ...), used when duration is 0.
        start_delay: s, wait after the first joint state before moving.
        hold_time: s, the planner holds the final pose this long after the motion.
        settle_time: s, how long the graph runs after the planner finished.
        kp: position gain (scalar, 3 or 9 values), 1/s.
        ko: orientation gain, 1/s.
        controller: the remaining controller_node parameters.
        source: the file read.
    """

    name: str
    model: DHModel
    rate_hz: float
    desired_rate_hz: float
    q_start: NDArray[np.float64]
    T_base_goal: NDArray[np.float64]
    duration: float
    limits: dict[str, float]
    start_delay: float
    hold_time: float
    settle_time: float
    kp: Any
    ko: Any
    controller: dict[str, Any]
    source: Path | None = None

    @property
    def T_base_start(self) -> NDArray[np.float64]:
        """(4, 4) tool pose at q_start."""
        return forward_kinematics(self.q_start, self.model)


def _section(doc: dict[str, Any], node: str) -> dict[str, Any]:
    merged: dict[str, Any] = {}
    for key in ('/**', node, f'/{node}'):
        part = doc.get(key) or {}
        params = part.get('ros__parameters') if isinstance(part, dict) else None
        if params:
            merged.update(params)
    return merged


def _pose(params: dict[str, Any], prefix: str, where: str) -> NDArray[np.float64] | None:
    """Read ``<prefix>_position`` + orientation (quaternion or Euler with convention).

    Returns:
        The (4, 4) pose (m), or None when ``<prefix>_position`` is not set.

    Raises:
        InvalidScenarioError: see
            :func:`ur10_kinematics.rotations.pose_from_position_and_orientation`.
    """
    pos = params.get(f'{prefix}_position')
    if pos is None or len(pos) == 0:
        return None
    try:
        return pose_from_position_and_orientation(
            pos, params.get(f'{prefix}_orientation_xyzw') or (),
            params.get(f'{prefix}_euler') or (),
            str(params.get(f'{prefix}_euler_convention', 'xyz_intrinsic')), prefix=f'{prefix}_')
    except KinematicsError as err:
        raise InvalidScenarioError(f'{where}: invalid {prefix} pose: {err}') from err


def load_scenario(path: str | Path, settle_time: float | None = None) -> Scenario:
    """Read a scenario parameters file.

    Args:
        path: the YAML file.
        settle_time: s; overrides the file's ``ur10_scenario.ros__parameters.settle_time``.

    Raises:
        InvalidScenarioError: unreadable file, missing start or goal, unreachable start pose,
            or a planner_node section the planner refuses (see :func:`check_planner_accepts`).
    """
    p = Path(path)
    try:
        doc = yaml.safe_load(p.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise InvalidScenarioError(f'cannot read scenario {p}: {err}') from err
    if not isinstance(doc, dict):
        raise InvalidScenarioError(f'scenario {p} is not a YAML mapping')
    sim = _section(doc, 'sim_node')
    planner = _section(doc, 'planner_node')
    ctrl = _section(doc, 'controller_node')
    meta = _section(doc, 'ur10_scenario')
    try:
        model = get_model(str(sim.get('model', 'ur')))  # the nodes' default
    except KinematicsError as err:
        raise InvalidScenarioError(f'{p}: {err}') from err
    T_start = _pose(sim, 'initial_tool', f'{p} sim_node')
    if T_start is not None:
        ref = sim.get('initial_branch_reference') or sim.get('initial_positions') or [0.0] * 6
        try:
            q_start = closest_inverse_kinematics(T_start, ref, model)
        except KinematicsError as err:
            raise InvalidScenarioError(f'{p}: initial tool pose: {err}') from err
    elif sim.get('initial_positions'):
        q_start = np.asarray(sim['initial_positions'], dtype=float)
    else:
        raise InvalidScenarioError(f'{p}: sim_node needs initial_positions or initial_tool_*')
    T_goal = _pose(planner, 'goal', f'{p} planner_node')
    if T_goal is None:
        raise InvalidScenarioError(f'{p}: planner_node needs goal_position and an orientation')
    limit_keys = ('max_linear_speed', 'max_angular_speed', 'max_linear_acceleration',
                  'max_angular_acceleration', 'min_duration')

    def number(section: dict[str, Any], key: str, default: float, where: str,
               positive: bool = False) -> float:
        raw = section.get(key, default)
        try:
            value = float(raw)
        except (TypeError, ValueError) as err:
            raise InvalidScenarioError(
                f'{p}: {where} {key} must be a number, got {raw!r}') from err
        if not math.isfinite(value) or value < 0.0 or (positive and value == 0.0):
            raise InvalidScenarioError(
                f'{p}: {where} {key} must be {"> 0" if positive else ">= 0"}, got {raw!r}')
        return value

    settle = (number(meta, 'settle_time', 10.0, 'ur10_scenario') if settle_time is None
              else number({'settle_time': settle_time}, 'settle_time', 0.0, 'override'))
    desired_rate = number(planner, 'rate_hz', DEFAULT_PLANNER_RATE_HZ, 'planner_node', True)
    desired_timeout = number(ctrl, 'desired_timeout', 0.1, 'controller_node', True)
    if desired_rate * desired_timeout < 2.0:
        # Samples further apart than half the timeout would go stale between them.
        raise InvalidScenarioError(
            f'{p}: planner_node rate_hz {desired_rate:g} Hz is too slow for controller_node '
            f'desired_timeout {desired_timeout:g} s: keep rate_hz >= 2 / desired_timeout')
    check_planner_accepts(planner, q_start, f'{p}')
    return Scenario(
        name=p.stem, model=model, rate_hz=number(sim, 'rate_hz', 500.0, 'sim_node', True),
        desired_rate_hz=desired_rate,
        q_start=q_start, T_base_goal=T_goal,
        duration=number(planner, 'duration', 0.0, 'planner_node'),
        limits={k: number(planner, k, 0.0, 'planner_node') for k in limit_keys if k in planner},
        start_delay=number(planner, 'start_delay', 0.0, 'planner_node'),
        hold_time=number(planner, 'hold_time', 0.0, 'planner_node'), settle_time=settle,
        kp=ctrl.get('kp', 0.5), ko=ctrl.get('ko', 1.0),
        controller={k: v for k, v in ctrl.items() if k not in ('kp', 'ko')}, source=p)


def check_planner_accepts(planner: dict[str, Any], q_start: NDArray[np.float64],
                          where: str) -> None:
    """Refuse a scenario whose goal planner_node would refuse, with the planner's message.

    The planner refuses to start on an invalid parameter or a goal without an IK solution,
    and rejects a parameter goal whose straight path it cannot follow from the start pose
    (:func:`ur10_planner.runtime.check_goal`); an offline run of such a scenario would end
    far from a goal the graph never moves to, so it is refused the same way.

    Args:
        planner: the scenario's planner_node parameters (``/**`` merged in).
        q_start: (6,) the sim's start joint positions (rad): the planner's first joint state.
        where: the scenario's name for the message.

    Raises:
        InvalidScenarioError: ``'<where>: planner_node: <the planner's message>'``.
    """
    try:
        cfg = build_config({k: v for k, v in planner.items() if k in PLANNER_PARAMETERS})
        if cfg.goal_T_base_tool is not None:
            check_goal(forward_kinematics(q_start, cfg.model), cfg.goal_T_base_tool, q_start,
                       cfg, 'parameter')
    except (PlannerError, KinematicsError) as err:
        raise InvalidScenarioError(f'{where}: planner_node: {err}') from err
