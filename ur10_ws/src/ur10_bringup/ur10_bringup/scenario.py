"""Scenarios: one parameter YAML for the whole graph, read into the nodes' own configs.

A scenario file is an ordinary ROS 2 parameters file with a section per node (``sim_node``,
``planner_node``, ``controller_node``, optionally ``recorder_node``), an optional ``/**``
section shared by all, and a ``ur10_scenario`` section for the graph script (settle_time).
The graph script passes it to every node with ``--params-file``; :func:`load_scenario` parses
each node's section with that node's parameter schema and config builder, so the offline
simulation runs exactly the configuration the nodes start with, and refuses what they refuse.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
import yaml

from ur10_analysis.recorder_params import RECORDER_PARAMETERS
from ur10_controller.parameters import (
    build_controller_settings,
    CONTROLLER_PARAMETERS,
    ControllerSettings,
)
from ur10_kinematics import DHModel, forward_kinematics, KinematicsError
from ur10_planner.config import build_planner_settings, PLANNER_PARAMETERS, PlannerSettings
from ur10_planner.errors import PlannerError
from ur10_planner.goal_checks import check_program
from ur10_planner.motion_plan import MotionPlan
from ur10_ros.params import closest_name, IGNORED, ParameterSchema
from ur10_sim.config import build_sim_settings, SIM_PARAMETERS, SimSettings

DEFAULT_SETTLE_TIME = 10.0
"""s the graph runs after the planner finished, when ``ur10_scenario`` does not say."""


class InvalidScenarioError(ValueError):
    """A scenario file is unreadable, or a node would refuse its section (named)."""


@dataclass(frozen=True)
class Scenario:
    """A scenario as the nodes see it: each loop node's validated configuration.

    A node's own setting is read from its configuration: ``scenario.sim.rate_hz`` (joint
    states, and so the controller's answers), ``scenario.planner.rate_hz`` (desired samples),
    ``scenario.sim.q_start``, ``scenario.planner.duration`` / ``start_delay`` /
    ``hold_time``; the properties are what belongs to the whole scenario.

    Attributes:
        name: file stem.
        sim: sim_node's configuration (start joints resolved).
        planner: planner_node's configuration (goal resolved).
        controller: controller_node's settings (the law's configuration included).
        settle_time: s the graph runs after the planner finished.
        source: the file read.
    """

    name: str
    sim: SimSettings
    planner: PlannerSettings
    controller: ControllerSettings
    settle_time: float
    source: Path | None = None

    @property
    def model(self) -> DHModel:
        """Kinematic model (joint convention) of every node (load_scenario checks they agree)."""
        return self.sim.model

    @property
    def T_base_start(self) -> NDArray[np.float64]:
        """(4, 4) tool pose at the sim's start joints ``sim.q_start`` (m, base frame)."""
        return forward_kinematics(self.sim.q_start, self.model)

    @property
    def T_base_goal(self) -> NDArray[np.float64]:
        """(4, 4) tool pose at the end of the planned motion (m, base frame)."""
        if self.planner.goal_T_base_tool is not None:
            return self.planner.goal_T_base_tool
        return self.plan().T_goal

    @property
    def has_timeline(self) -> bool:
        """The planner has an events_file: its goals come (also) at set times."""
        return bool(self.planner.timeline)

    def plan(self) -> MotionPlan:
        """The planner's plan of its parameter goal from the sim's start, as planner_node plans it.

        Raises:
            GoalRejectedError: the planner refuses it (load_scenario checks this already).
            ValueError: the scenario has no parameter goal (only a timeline).
        """
        program = self.planner.program
        if program is None:
            raise ValueError(f'scenario {self.name} has no parameter goal, only a timeline')
        return check_program(program, self.T_base_start, self.sim.q_start, self.planner,
                             'parameter')


def _check_shared(doc: dict[str, Any], where: str) -> None:
    """Refuse a ``/**`` parameter that no node of the graph declares (a typo).

    Each node ignores a shared parameter it does not declare (another node's), so the graph
    as a whole is where a name nobody knows can be caught.
    """
    part = doc.get('/**') or {}
    params = part.get('ros__parameters') if isinstance(part, dict) else None
    if not isinstance(params, dict):
        return
    known = sorted({name for schema in (SIM_PARAMETERS, PLANNER_PARAMETERS,
                                        CONTROLLER_PARAMETERS, RECORDER_PARAMETERS)
                    for name in schema.names} | IGNORED)
    unknown = sorted(set(params) - set(known))
    if unknown:
        hints = [f"'{n}'" + (f" (did you mean '{c}'?)" if (c := closest_name(n, known)) else '')
                 for n in unknown]
        raise InvalidScenarioError(f"{where}: /** (shared by every node): no node declares "
                                   f"{', '.join(hints)}")


def _section(doc: dict[str, Any], node: str, schema: ParameterSchema,
             where: str) -> dict[str, Any]:
    """A node's parameters: the ``/**`` ones it declares, then its own section's."""
    merged: dict[str, Any] = {}
    for key in ('/**', node, f'/{node}'):
        part = doc.get(key) or {}
        params = part.get('ros__parameters') if isinstance(part, dict) else None
        if params is not None and not isinstance(params, dict):
            raise InvalidScenarioError(f'{where}: {key} ros__parameters is not a mapping')
        for name, value in (params or {}).items():
            # A node ignores a shared parameter it does not declare, not one of its own.
            if key != '/**' or name in schema:
                merged[name] = value
    return merged


def _settle_time(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
            math.isfinite(value) and value >= 0.0):
        raise InvalidScenarioError(f'{where}: settle_time must be a number >= 0, got {value!r}')
    return float(value)


def load_scenario(path: str | Path, settle_time: float | None = None) -> Scenario:
    """Read a scenario parameters file into the nodes' configurations.

    Args:
        path: the YAML file.
        settle_time: s; overrides the file's ``ur10_scenario.ros__parameters.settle_time``.

    Raises:
        InvalidScenarioError: unreadable file, no goal, a section a node refuses (naming the
            node and its reason), desired samples too far apart for the controller's
            desired_timeout, or a goal the planner rejects from the sim's start.
    """
    p = Path(path)
    try:
        doc = yaml.safe_load(p.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise InvalidScenarioError(f'cannot read scenario {p}: {err}') from err
    if not isinstance(doc, dict):
        raise InvalidScenarioError(f'scenario {p} is not a YAML mapping')
    _check_shared(doc, str(p))
    sections = {node: _section(doc, node, schema, str(p)) for node, schema in (
        ('sim_node', SIM_PARAMETERS), ('planner_node', PLANNER_PARAMETERS),
        ('controller_node', CONTROLLER_PARAMETERS))}
    try:
        sim = build_sim_settings(sections['sim_node'])
    except ValueError as err:
        raise InvalidScenarioError(f'{p}: sim_node: {err}') from err
    try:
        planner = build_planner_settings(sections['planner_node'])
    except (PlannerError, KinematicsError) as err:
        raise InvalidScenarioError(f'{p}: planner_node: {err}') from err
    try:
        controller = build_controller_settings(sections['controller_node'])
    except ValueError as err:
        raise InvalidScenarioError(f'{p}: controller_node: {err}') from err
    models = {'sim_node': sim.model.name, 'planner_node': planner.model,
              'controller_node': controller.law.model.name}
    if len(set(models.values())) > 1:
        # loop_container refuses these too: joint_states would be read in another convention.
        raise InvalidScenarioError(f'{p}: the nodes disagree on the joint convention: {models}')
    prefixes = {'sim_node': sim.tf_prefix, 'planner_node': planner.tf_prefix,
                'controller_node': controller.tf_prefix}
    if len(set(prefixes.values())) > 1:
        # The controller would refuse every joint state of a sim with another prefix.
        raise InvalidScenarioError(f'{p}: the nodes disagree on tf_prefix: {prefixes} (set it '
                                   "once in the '/**' section)")
    if planner.program is None and not planner.timeline:
        raise InvalidScenarioError(f'{p}: planner_node needs goal_position and an orientation, '
                                   'a program_file, or an events_file that sends programs')
    if planner.rate_hz * controller.desired_timeout < 2.0:
        # Samples further apart than half the timeout would go stale between them.
        raise InvalidScenarioError(
            f'{p}: planner_node rate_hz {planner.rate_hz:g} Hz is too slow for controller_node '
            f'desired_timeout {controller.desired_timeout:g} s: keep rate_hz >= 2 / '
            'desired_timeout')
    try:
        # The planner's first joint state is the sim's start: it checks the goal from there.
        if planner.program is not None:
            check_program(planner.program, forward_kinematics(sim.q_start, planner.model),
                          sim.q_start, planner, 'parameter')
    except (PlannerError, KinematicsError) as err:
        raise InvalidScenarioError(f'{p}: planner_node: {err}') from err
    meta = _section(doc, 'ur10_scenario', ParameterSchema('ur10_scenario', '', []), str(p))
    settle = _settle_time(meta.get('settle_time', DEFAULT_SETTLE_TIME) if settle_time is None
                          else settle_time, f'{p}: ur10_scenario' if settle_time is None
                          else 'override')
    return Scenario(name=p.stem, sim=sim, planner=planner, controller=controller,
                    settle_time=settle, source=p)
