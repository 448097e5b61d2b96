"""Command-line tools ``fk`` and ``ik`` of ur10_kinematics (no ROS needed to run them).

``fk`` prints 0T1 ... 0T6, 0R6 and the tool point for given joint angles, like the report's
part1.py (at q = 0 it reproduces requirements section 1). ``ik`` prints every joint solution for
a tool pose given as position plus quaternion (x, y, z, w) or plus Euler angles of a named
convention.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from ur10_kinematics.differential import solve_inverse_differential
from ur10_kinematics.errors import KinematicsError
from ur10_kinematics.forward import forward_kinematics, geometric_jacobian, link_transforms
from ur10_kinematics.inverse import inverse_kinematics
from ur10_kinematics.model import MODEL_PRESETS
from ur10_kinematics.rotations import (
    euler_xyz_intrinsic_from_rotation,
    quaternion_from_rotation,
    rotation_from_euler_xyz_intrinsic,
    rotation_from_quaternion,
    rotation_from_rpy,
)


def _angle(text: str) -> float:
    """Parse an angle in rad; accepts expressions of pi such as ``-pi/2``."""
    try:
        value = float(eval(text, {'__builtins__': {}}, {'pi': math.pi}))  # noqa: S307
    except Exception as err:
        raise argparse.ArgumentTypeError(f'not an angle: {text!r}') from err
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'not a finite angle: {text!r}')
    return value


def _fmt(m: np.ndarray, decimals: int) -> str:
    return np.array2string(np.where(np.abs(m) < 0.5 * 10 ** -decimals, 0.0, m),
                           precision=decimals, suppress_small=True, floatmode='fixed')


def fk_main(argv: list[str] | None = None) -> int:
    """Entry point of ``fk``: print the frames of a joint configuration. Returns the exit code."""
    parser = argparse.ArgumentParser(
        prog='fk', description='UR10 forward kinematics: 0T1..0T6, 0R6 and the tool point.')
    parser.add_argument('q', nargs='*', type=_angle, default=[0.0] * 6,
                        help='six joint angles in rad (pi expressions allowed); default zeros')
    parser.add_argument('--model', choices=sorted(MODEL_PRESETS), default='report',
                        help='DH preset (default: report, zero pose upright)')
    parser.add_argument('--degrees', action='store_true', help='angles given in degrees')
    parser.add_argument('--decimals', type=int, default=4, help='printed decimals (default 4)')
    args = parser.parse_args(argv)
    if len(args.q) != 6:
        parser.error(f'expected 6 joint angles, got {len(args.q)}')
    q = np.radians(args.q) if args.degrees else np.array(args.q)
    try:
        T_links = link_transforms(q, args.model)
        T_tool = forward_kinematics(q, args.model)
        J = geometric_jacobian(q, args.model)
    except KinematicsError as err:
        print(f'fk: error: {err}', file=sys.stderr)
        return 2
    print(f'model: {args.model}   q [rad] = {np.array2string(q, precision=6)}')
    for i, T in enumerate(T_links, start=1):
        print(f'\n0T{i} =\n{_fmt(T, args.decimals)}')
    print(f'\n0R6 =\n{_fmt(T_links[5][:3, :3], args.decimals)}')
    print(f'\ntool point (base frame, m) = {_fmt(T_tool[:3, 3], args.decimals)}')
    print(f'tool quaternion (x, y, z, w) = {_fmt(quaternion_from_rotation(T_tool[:3, :3]), 6)}')
    print('tool euler_xyz_intrinsic [rad] = '
          f'{_fmt(euler_xyz_intrinsic_from_rotation(T_tool[:3, :3]), 6)}')
    sol = solve_inverse_differential(J, np.zeros(6))
    print(f'Jacobian singular values = {_fmt(sol.singular_values, 6)}  '
          f'(condition number {sol.condition_number:.4g})')
    return 0


def ik_main(argv: list[str] | None = None) -> int:
    """Entry point of ``ik``: print every joint solution of a tool pose. Returns the exit code."""
    parser = argparse.ArgumentParser(
        prog='ik', description='UR10 analytic inverse kinematics: all solutions of a tool pose.')
    parser.add_argument('position', nargs=3, type=float, metavar=('X', 'Y', 'Z'),
                        help='tool point in the base frame, m')
    orient = parser.add_mutually_exclusive_group(required=True)
    orient.add_argument('--quaternion', nargs=4, type=float, metavar=('QX', 'QY', 'QZ', 'QW'),
                        help='orientation as a unit quaternion (x, y, z, w)')
    orient.add_argument('--euler-xyz-intrinsic', nargs=3, type=_angle,
                        metavar=('A', 'B', 'G'),
                        help='R = Rx(A) Ry(B) Rz(G), rad (CoppeliaSim Euler angles)')
    orient.add_argument('--rpy', nargs=3, type=_angle, metavar=('ROLL', 'PITCH', 'YAW'),
                        help='R = Rz(YAW) Ry(PITCH) Rx(ROLL), rad (ROS rpy)')
    parser.add_argument('--model', choices=sorted(MODEL_PRESETS), default='report',
                        help='DH preset of the printed angles (default: report)')
    parser.add_argument('--reference', nargs=6, type=_angle, default=None,
                        help='sort solutions by distance to these joint angles (rad)')
    args = parser.parse_args(argv)
    try:
        if args.quaternion is not None:
            R = rotation_from_quaternion(args.quaternion)
        elif args.euler_xyz_intrinsic is not None:
            R = rotation_from_euler_xyz_intrinsic(*args.euler_xyz_intrinsic)
        else:
            R = rotation_from_rpy(*args.rpy)
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = args.position
        solutions = inverse_kinematics(T, args.model, q_ref=args.reference)
    except KinematicsError as err:
        print(f'ik: error: {err}', file=sys.stderr)
        return 2
    print(f'model: {args.model}   {len(solutions)} solution(s), rad, closest to the reference '
          'first:')
    for i, q in enumerate(solutions):
        cond = solve_inverse_differential(geometric_jacobian(q, args.model),
                                          np.zeros(6)).condition_number
        print(f'  {i}: {np.array2string(q, precision=6, floatmode="fixed")}   cond(J) = '
              f'{cond:.4g}')
    return 0
