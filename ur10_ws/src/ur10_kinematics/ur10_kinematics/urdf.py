"""URDF of the UR10 generated from a DH model preset, for robot_state_publisher and RViz.

Data flow: ``joint_states`` (sim_node or a real UR driver) -> robot_state_publisher with this
URDF as ``robot_description`` -> TF and RViz's RobotModel show the arm. The generated files are
committed under the package's ``urdf/`` folder and installed to ``share/ur10_kinematics/urdf/``;
a test regenerates them and compares the text, so they never go stale.

The tree and names are Universal Robots' (ur_description)::

    base_link --fixed, rpy (0, 0, pi)--> base            (UR's 'base': the DH base frame)
    base_link --shoulder_pan_joint--> shoulder_link --shoulder_lift_joint--> upper_arm_link
      --elbow_joint--> forearm_link --wrist_1_joint--> wrist_1_link --wrist_2_joint-->
      wrist_2_link --wrist_3_joint--> wrist_3_link --fixed--> flange --fixed--> tool0

The DH base frame of every preset is UR's ``base``, which ur_description puts at ``base_link``
turned by pi about z; so here too ``base_link -> base`` is that rotation, and the forward
kinematics of the URDF from ``base`` to ``tool0`` equals :func:`forward_kinematics`. Poses
that the nodes publish in the DH base frame should carry ``frame_id: base`` to line up with
this TF tree.

Joint angles: the URDF's joint angle is the joint angle of the preset it was generated from.
``ur10.urdf`` (preset ``'ur'``) takes what a real UR controller publishes; its link frames are
exactly ur_description's (same joint origins). ``ur10_report.urdf`` (preset ``'report'``, the
default of sim_node) takes the report's angles: the joint offsets of the report's modified DH
table are folded into the joint origins, and its link frames are the report's DH frames
(what ``fk`` prints). Both show the same physical arm for ``q_ur = q_report + offset``.

Joint origins from the DH table, with link i the frame of joint i after its rotation:

* modified DH (Craig): link i = DH frame i; origin_i = TransX(a_{i-1}) RotX(alpha_{i-1})
  TransZ(d_i) RotZ(theta_offset_i); tool0 = link 6 * T_flange_tool.
* standard DH: link i = DH frame i-1 * TransZ(d_i) RotZ(theta_i) (as ur_description); the
  same formula with a_{i-1}, alpha_{i-1} taken from the previous row; tool0 = link 6 *
  TransX(a_6) RotX(alpha_6) * T_flange_tool.

Visuals are plain cylinders (no meshes, no inertia: for display, not for dynamics).
This module is ROS-free (numpy and the standard library).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import math
from pathlib import Path
import sys
from xml.sax.saxutils import quoteattr

import numpy as np
from numpy.typing import NDArray

from ur10_kinematics.errors import InvalidInputError
from ur10_kinematics.model import DHModel, get_model, MODEL_PRESETS
from ur10_kinematics.names import check_tf_prefix, with_tf_prefix
from ur10_kinematics.rotations import (
    rotation_from_axis_angle,
    rotation_from_rpy,
    rpy_from_rotation,
)

LINK_NAMES: tuple[str, ...] = (
    'shoulder_link', 'upper_arm_link', 'forearm_link',
    'wrist_1_link', 'wrist_2_link', 'wrist_3_link',
)
"""Child link of each joint, in joint order (ur_description's names)."""

EFFORT_LIMITS: tuple[float, ...] = (330.0, 330.0, 150.0, 56.0, 56.0, 56.0)
"""UR10 joint torque limits, N m (ur_description's joint_limits.yaml of the UR10)."""

URDF_FILE_NAMES: dict[str, str] = {'ur': 'ur10.urdf', 'report': 'ur10_report.urdf'}
"""File name of the generated URDF of each preset."""

R_BASE_LINK_BASE: NDArray[np.float64] = np.array(
    [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]])
"""Orientation of UR's ``base`` in ``base_link``: RotZ(pi) (ur_description)."""

_RPY_FLANGE_TOOL0 = (math.pi / 2, 0.0, math.pi / 2)
"""ur_description's flange -> tool0 rotation (flange: x along the tool axis, ROS-I)."""

_SNAP = 1e-12
"""Numbers closer than this to zero are written as 0 (no 6e-17 noise in the file)."""

# Visual sizes (m): (radius, length) of the cylinder along each joint axis.
_JOINT_CYLINDERS = ((0.075, 0.18), (0.075, 0.18), (0.06, 0.14), (0.045, 0.12), (0.045, 0.12),
                    (0.045, 0.1))
_BASE_CYLINDER = (0.09, 0.05)
_FLANGE_DISC = (0.0315, 0.01)


def _translation(x: float, y: float, z: float) -> NDArray[np.float64]:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def _rot_x(angle: float) -> NDArray[np.float64]:
    T = np.eye(4)
    c, s = math.cos(angle), math.sin(angle)
    T[1:3, 1:3] = ((c, -s), (s, c))
    return T


def _rot_z(angle: float) -> NDArray[np.float64]:
    T = np.eye(4)
    c, s = math.cos(angle), math.sin(angle)
    T[:2, :2] = ((c, -s), (s, c))
    return T


def joint_origins(model: str | DHModel = 'ur') -> tuple[list[NDArray[np.float64]],
                                                         NDArray[np.float64]]:
    """Return the URDF joint origins of a DH model.

    Args:
        model: preset name or :class:`DHModel`.

    Returns:
        ``(origins, T_link6_tool0)``: six (4, 4) transforms, origin i being the pose of joint
        i's frame (at zero joint angle) in its parent link (``base`` for joint 1, i.e. the DH
        base frame, not ``base_link``), and the (4, 4) pose of ``tool0`` in ``wrist_3_link``.
        With these, ``base -> tool0 = prod_i (origin_i RotZ(q_i)) T_link6_tool0`` equals
        ``forward_kinematics(q, model)``.

    Raises:
        UnknownModelError: unknown preset name.
    """
    m = get_model(model)
    origins = []
    for i in range(6):
        if m.convention == 'modified':
            a_prev, alpha_prev = m.a[i], m.alpha[i]
        elif i == 0:
            a_prev, alpha_prev = 0.0, 0.0
        else:
            a_prev, alpha_prev = m.a[i - 1], m.alpha[i - 1]
        origins.append(_translation(a_prev, 0.0, 0.0) @ _rot_x(alpha_prev)
                       @ _translation(0.0, 0.0, m.d[i]) @ _rot_z(m.theta_offset[i]))
    T_link6_tool0 = m.tool_matrix
    if m.convention == 'standard':
        T_link6_tool0 = _translation(m.a[5], 0.0, 0.0) @ _rot_x(m.alpha[5]) @ T_link6_tool0
    return origins, T_link6_tool0


def _snap(values: NDArray[np.float64]) -> NDArray[np.float64]:
    out: NDArray[np.float64] = np.where(np.abs(values) < _SNAP, 0.0, values)
    return out


def _num(value: float) -> str:
    """A number as written in the URDF: 12 significant digits, no negative zero."""
    v = 0.0 if abs(value) < _SNAP else float(value)
    return f'{v:.12g}'


def _origin(T: NDArray[np.float64]) -> str:
    """The ``<origin xyz rpy>`` element of a (4, 4) rigid transform."""
    xyz = ' '.join(_num(v) for v in T[:3, 3])
    rpy = ' '.join(_num(v) for v in rpy_from_rotation(_snap(T[:3, :3])))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def _cylinder(radius: float, length: float, T_link_visual: NDArray[np.float64],
              material: str) -> list[str]:
    return [
        '    <visual>',
        f'      {_origin(T_link_visual)}',
        f'      <geometry><cylinder radius="{_num(radius)}" length="{_num(length)}"/></geometry>',
        f'      <material name="{material}"/>',
        '    </visual>',
    ]


def _segment(p_link_end: NDArray[np.float64], radius: float, material: str) -> list[str]:
    """A cylinder from the link origin to the point ``p_link_end`` (m, link frame)."""
    length = float(np.linalg.norm(p_link_end))
    if length < 1e-3:
        return []
    direction = p_link_end / length
    axis = np.cross((0.0, 0.0, 1.0), direction)
    angle = math.atan2(float(np.linalg.norm(axis)), float(direction[2]))
    T = np.eye(4)
    if np.linalg.norm(axis) > 1e-9:
        T[:3, :3] = rotation_from_axis_angle(axis, angle)
    elif direction[2] < 0.0:
        T[:3, :3] = np.diag((1.0, -1.0, -1.0))
    T[:3, 3] = 0.5 * p_link_end
    return _cylinder(radius, length, T, material)


def _link(name: str, visuals: list[str]) -> list[str]:
    if not visuals:
        return [f'  <link name="{name}"/>']
    return [f'  <link name="{name}">', *visuals, '  </link>']


def _fixed_joint(name: str, parent: str, child: str, T: NDArray[np.float64]) -> list[str]:
    return [
        f'  <joint name="{name}" type="fixed">',
        f'    <parent link="{parent}"/>',
        f'    <child link="{child}"/>',
        f'    {_origin(T)}',
        '  </joint>',
    ]


def urdf_from_model(model: str | DHModel = 'ur', robot_name: str = 'ur10',
                    tf_prefix: str = '') -> str:
    """Return the URDF (XML text) of the arm described by a DH model.

    Args:
        model: preset name (``'ur'``: UR's joint convention, ``'report'``: the report's) or a
            :class:`DHModel`; the URDF's joint angles are this model's joint angles.
        robot_name: the ``<robot name>``.
        tf_prefix: put in front of every link and joint name (``'arm1_'``: ``arm1_base``,
            ``arm1_shoulder_pan_joint``), as ur_description's tf_prefix does.

    Returns:
        The URDF document; ``base -> tool0`` equals ``forward_kinematics(q, model)``, joint
        names and limits (position and speed from the model, effort of the UR10).

    Raises:
        UnknownModelError: unknown preset name.
        InvalidInputError: an empty robot name.

    Example: ``urdf_from_model('ur')`` is the text of ``share/ur10_kinematics/urdf/ur10.urdf``.
    """
    m = with_tf_prefix(get_model(model), tf_prefix)
    if not robot_name:
        raise InvalidInputError('robot_name must not be empty')
    link_names = [tf_prefix + name for name in LINK_NAMES]
    base_link, base, flange, tool0 = (tf_prefix + name
                                      for name in ('base_link', 'base', 'flange', 'tool0'))
    origins, T_link6_tool0 = joint_origins(m)
    T_base_link_base = np.eye(4)
    T_base_link_base[:3, :3] = R_BASE_LINK_BASE
    R_flange_tool0 = np.eye(4)
    R_flange_tool0[:3, :3] = rotation_from_rpy(*_RPY_FLANGE_TOOL0)
    lines = [
        '<?xml version="1.0"?>',
        # No ': ' and no ' #' in the text, so that it survives being passed as
        # `-p robot_description:="$(cat FILE)"` (ROS parses -p values as YAML).
        f'<!-- UR10 generated by ur10_kinematics generate_urdf from the {m.name!r} DH preset '
        f'({m.convention} DH); do not edit, regenerate.',
        f"     Joint angles in the {m.name!r} convention; base = the DH base frame (UR's base);",
        '     base_link -> base is RotZ(pi) as in ur_description; tool0 = the tool point. -->',
        f'<robot name={quoteattr(robot_name)}>',
        '  <material name="ur10_grey"><color rgba="0.7 0.7 0.7 1"/></material>',
        '  <material name="ur10_blue"><color rgba="0.2 0.45 0.75 1"/></material>',
        '  <material name="ur10_black"><color rgba="0.15 0.15 0.15 1"/></material>',
    ]
    # base_link: a base plate and a column up to the shoulder joint's origin.
    T_base_link_shoulder = T_base_link_base @ origins[0]
    radius, length = _BASE_CYLINDER
    lines += _link(base_link, _cylinder(radius, length, _translation(0.0, 0.0, length / 2),
                                          'ur10_black')
                   + _segment(T_base_link_shoulder[:3, 3], 0.06, 'ur10_grey'))
    lines += _link(base, [])
    lines += _fixed_joint(f'{base_link}-base_fixed_joint', base_link, base, T_base_link_base)
    parents = (base_link, *link_names[:5])
    for i in range(6):
        # The child's cylinder along its own axis, and a segment to the next joint's origin.
        T_next = origins[i + 1] if i < 5 else T_link6_tool0
        radius, length = _JOINT_CYLINDERS[i]
        material = 'ur10_blue' if i in (0, 1, 3, 4) else 'ur10_grey'
        T_visual = np.eye(4)
        if i == 5:
            # The last body ends at the flange face (tool0 lies on the wrist 3 axis).
            T_visual[2, 3] = T_link6_tool0[2, 3] - length / 2
        visuals = _cylinder(radius, length, T_visual, material)
        visuals += _segment(T_next[:3, 3], min(radius, 0.06) * 0.8, 'ur10_grey')
        lines += _link(link_names[i], visuals)
        T_origin = T_base_link_shoulder if i == 0 else origins[i]
        lines += [
            f'  <joint name="{m.joint_names[i]}" type="revolute">',
            f'    <parent link="{parents[i]}"/>',
            f'    <child link="{link_names[i]}"/>',
            f'    {_origin(T_origin)}',
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{_num(m.q_min[i])}" upper="{_num(m.q_max[i])}" '
            f'effort="{_num(EFFORT_LIMITS[i])}" velocity="{_num(m.qd_max[i])}"/>',
            '  </joint>',
        ]
    # flange (ROS-I: x along the tool axis) and tool0 (z along the tool axis) as
    # ur_description: wrist_3_link -> flange -> tool0.
    radius, length = _FLANGE_DISC
    lines += _link(flange, [])
    lines += _fixed_joint(f'{tf_prefix}wrist_3-flange', link_names[5], flange,
                          T_link6_tool0 @ np.linalg.inv(R_flange_tool0))
    lines += _link(tool0, _cylinder(radius, length, _translation(0.0, 0.0, -length / 2),
                                      'ur10_black'))
    lines += _fixed_joint(f'{flange}-tool0', flange, tool0, R_flange_tool0)
    lines.append('</robot>')
    return '\n'.join(lines) + '\n'


def write_urdf_files(output_dir: str | Path,
                     presets: Sequence[str] = tuple(URDF_FILE_NAMES)) -> list[Path]:
    """Write the URDF of each preset to ``output_dir/<URDF_FILE_NAMES[preset]>``.

    Args:
        output_dir: folder, created when missing.
        presets: preset names, each a key of :data:`URDF_FILE_NAMES`.

    Returns:
        The paths written.

    Raises:
        UnknownModelError: a preset without a URDF file name.
    """
    folder = Path(output_dir)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for preset in presets:
        if preset not in URDF_FILE_NAMES:
            get_model(preset)  # raises UnknownModelError for a wrong name
            raise InvalidInputError(f'no URDF file name for preset {preset!r}')
        path = folder / URDF_FILE_NAMES[preset]
        path.write_text(urdf_from_model(preset), encoding='utf-8')
        written.append(path)
    return written


def main(argv: Sequence[str] | None = None) -> int:
    """``generate_urdf``: print one preset's URDF, or write every preset's into a folder.

    ``generate_urdf --model report`` prints to stdout; ``generate_urdf --output-dir DIR``
    writes ``ur10.urdf`` and ``ur10_report.urdf`` (what ``share/ur10_kinematics/urdf/``
    holds).
    """
    parser = argparse.ArgumentParser(prog='generate_urdf', description=main.__doc__)
    parser.add_argument('--model', choices=sorted(MODEL_PRESETS), default=None,
                        help="print this preset's URDF to stdout")
    parser.add_argument('--tf-prefix', default='',
                        help="prefix of every link and joint name ('arm1_'), as the driver's "
                        'tf_prefix (printed URDF only)')
    parser.add_argument('--output-dir', default=None,
                        help='write the URDF of every preset (or of --model) into this folder')
    args = parser.parse_args(argv)
    try:
        check_tf_prefix(args.tf_prefix)
    except InvalidInputError as err:
        parser.error(str(err))
    if args.tf_prefix and args.output_dir is not None:
        parser.error('--tf-prefix applies to the printed URDF only; the files in share/ are '
                     'unprefixed (redirect the printed one to a file)')
    if args.output_dir is None:
        sys.stdout.write(urdf_from_model(args.model or 'ur', tf_prefix=args.tf_prefix))
        return 0
    presets = (args.model,) if args.model else tuple(URDF_FILE_NAMES)
    for path in write_urdf_files(args.output_dir, presets):
        print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
