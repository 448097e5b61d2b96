"""``plan_program``: plan a motion program and print its timing table, or why it is refused.

The same planning as planner_node's (:func:`ur10_planner.goal_checks.check_program`), from given
joints, with the planner parameters of a ROS parameters file (a scenario's ``/**`` and
``planner_node`` sections) or the defaults. Per primitive the table gives its type, length,
turn, duration, peak TCP speed against its limit, the peak joint speed as a share of its
limit and how much the joint limits stretched its timing; then the notes (where and why it
was slowed). Exit code 0: planned; 1: refused (the reason on stderr); 2: bad arguments.

Examples::

    plan_program pick_and_place.yaml --joints 0 -1.57 1.57 -1.57 -1.57 0
    plan_program --params config/scenarios/program_rounded_square.yaml
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
from typing import Any

import numpy as np
import yaml

from ur10_kinematics import forward_kinematics, KinematicsError
from ur10_planner.config import build_planner_settings, PLANNER_PARAMETERS, resolve_program_path
from ur10_planner.errors import PlannerError
from ur10_planner.goal_checks import check_program
from ur10_planner.program import load_program


def _planner_params(path: Path) -> tuple[dict[str, Any], list[float] | None]:
    """The planner_node parameters of a parameters file, and sim_node's initial_positions."""
    doc = yaml.safe_load(path.read_text()) or {}
    if not isinstance(doc, dict):
        raise ValueError(f'{path} is not a YAML mapping')
    params: dict[str, Any] = {}
    for key in ('/**', 'planner_node', '/planner_node'):
        section = (doc.get(key) or {}).get('ros__parameters') or {}
        params.update({k: v for k, v in section.items()
                       if key != '/**' or k in PLANNER_PARAMETERS})
    sim = (doc.get('sim_node') or {}).get('ros__parameters') or {}
    joints = sim.get('initial_positions')
    return params, (list(joints) if joints else None)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``plan_program``; returns the exit code."""
    parser = argparse.ArgumentParser(
        prog='plan_program',
        description='Plan a motion program (YAML) and print its timing table.')
    parser.add_argument('program', nargs='?', help="the program file (or package://...); "
                        "default: the parameters file's program_file")
    parser.add_argument('--joints', type=float, nargs=6, metavar='Q',
                        help="start joints (rad, the model's convention, UR joint order); "
                        "default: the parameters file's sim_node initial_positions")
    parser.add_argument('--params', type=Path, help='a ROS parameters file (a scenario): its '
                        'planner_node parameters (model, limits, ...) are used')
    args = parser.parse_args(argv)
    params: dict[str, Any] = {}
    joints = args.joints
    try:
        if args.params is not None:
            params, initial = _planner_params(args.params)
            joints = joints if joints is not None else initial
    except (OSError, ValueError, yaml.YAMLError) as err:
        print(f'error: cannot read --params: {err}', file=sys.stderr)
        return 2
    name = args.program or params.get('program_file')
    if not name:
        parser.print_usage(sys.stderr)
        print('error: give a program file (or --params with a program_file)', file=sys.stderr)
        return 2
    if joints is None:
        print('error: give --joints (or --params with sim_node initial_positions)',
              file=sys.stderr)
        return 2
    params = {k: v for k, v in params.items() if k not in ('goal_position', 'goal_euler',
                                                           'goal_orientation_xyzw',
                                                           'program_file')}
    try:
        cfg = build_planner_settings(params)
        program = load_program(resolve_program_path(str(name)))
        q = np.array(joints, dtype=np.float64)
        plan = check_program(program, forward_kinematics(q, cfg.model), q, cfg, '')
    except (PlannerError, KinematicsError) as err:
        print(f'refused: {err}', file=sys.stderr)
        return 1
    print(f'{program.source}: {len(program.motions)} motions from joints '
          f'{np.round(q, 4).tolist()} rad (model {cfg.model!r}, frame {cfg.frame_id!r})')
    print(plan.table())
    return 0


if __name__ == '__main__':
    sys.exit(main())
