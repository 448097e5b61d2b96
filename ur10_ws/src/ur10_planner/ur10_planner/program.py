"""Motion programs: sequences of LIN, CIRC and PTP primitives, as data and as YAML files.

A :class:`MotionProgram` is what an engineer writes (the file format below, the action goal,
a parameter goal, a ``goal_pose``): each :class:`Motion` names a primitive, its target, how it
is timed and whether it blends into the next one. Nothing here plans: the planner
(:func:`ur10_planner.planning.plan_program`) turns a program and the arm's joints into a
timed trajectory, and refuses what the arm cannot do. This module checks only what a program
says on its own: known keys, numbers where numbers belong, one target per primitive, blends
where blending is possible.

Primitives (targets in the program's ``frame_id``, m and rad):

* ``lin``: straight line to ``position``; orientation by the axis-angle of start -> goal on
  the same path parameter.
* ``circ``: circular arc to ``position`` through ``interim_position`` or about ``center``;
  orientation as for lin, on the arc's parameter.
* ``ptp``: joint-space motion, all joints starting and ending together, to ``joints`` (rad,
  the planner's joint convention, UR joint order) or to the pose ``position`` + orientation.

A lin or circ without an orientation keeps the orientation it starts with. Timing: a
``duration`` (s: the report's quintic time law, from rest to rest) or the limits
(``max_linear_speed`` m/s, ``max_linear_acceleration`` m/s^2, ``max_linear_jerk`` m/s^3,
``max_angular_speed`` rad/s, ``max_angular_acceleration`` rad/s^2, ``max_angular_jerk``
rad/s^3, ``max_joint_speed`` rad/s and ``max_joint_acceleration`` rad/s^2, one value or one
per joint), each from the motion, else the program's ``defaults``, else the planner's
parameters. ``blend_radius`` (m) on any lin or circ but the last makes it leave its path that
far before its end and join the next one as far after it, without stopping; a blend needs
limit timing on both sides (a duration-timed primitive starts and ends at rest) and is not
offered for ptp (a joint-space path has no TCP distance to blend over).

File format (YAML)::

    frame_id: base            # or base_link (ur_description's, half a turn about z)
    defaults: {max_linear_speed: 0.25, max_linear_acceleration: 1.0}
    motions:
      - {type: lin, position: [x, y, z], orientation_xyzw: [x, y, z, w], blend_radius: 0.05}
      - {type: circ, interim_position: [x, y, z], position: [x, y, z], euler: [a, b, c],
         euler_convention: xyz_intrinsic, max_linear_speed: 0.1}
      - {type: ptp, joints: [q1, q2, q3, q4, q5, q6], duration: 4.0}

Unknown keys, missing targets and bad numbers are refused with the file, the line and the
reason (:class:`ProgramError`), for the whole file before anything moves.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
import difflib
import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ur10_kinematics import EULER_CONVENTIONS, KinematicsError, normalize_quaternion
from ur10_kinematics.rotations import quaternion_from_rotation, rotation_from_euler
from ur10_planner.errors import PlannerError

MOTION_TYPES = ('lin', 'circ', 'ptp')
"""The primitives a program may hold."""

LIMIT_KEYS = ('max_linear_speed', 'max_linear_acceleration', 'max_linear_jerk',
              'max_angular_speed', 'max_angular_acceleration', 'max_angular_jerk',
              'max_joint_speed', 'max_joint_acceleration')
"""Timing limits a motion or the program's defaults may set (see the module docstring)."""

JOINT_LIMIT_KEYS = ('max_joint_speed', 'max_joint_acceleration')
"""The limits given as one value or one per joint."""

_TARGET_KEYS = {
    'lin': ('position', 'orientation_xyzw', 'euler', 'euler_convention'),
    'circ': ('position', 'orientation_xyzw', 'euler', 'euler_convention', 'interim_position',
             'center'),
    'ptp': ('position', 'orientation_xyzw', 'euler', 'euler_convention', 'joints'),
}
_COMMON_KEYS = ('type', 'name', 'blend_radius', 'duration') + LIMIT_KEYS
_PROGRAM_KEYS = ('frame_id', 'defaults', 'motions')
_DEFAULT_KEYS = LIMIT_KEYS + ('euler_convention',)


class ProgramError(PlannerError):
    """A motion program is malformed; the message names the file, line and motion."""


@dataclass(frozen=True)
class Motion:
    """One primitive of a program, as written (validated, not yet planned).

    Attributes:
        kind: ``'lin'``, ``'circ'`` or ``'ptp'``.
        position: (3,) target tool position (m, program frame), or None (a ptp to joints).
        orientation_xyzw: (4,) unit target orientation, or None (lin / circ: keep the start's
            orientation; ptp to joints: none needed).
        interim_position: (3,) a point the circ's arc passes through (m), or None.
        center: (3,) the circ's centre (m), or None.
        joints: (6,) ptp target joints (rad, planner's convention), or None.
        blend_radius: m; 0 stops at the target.
        duration: s (quintic from rest to rest), or None: timed by the limits.
        limits: the limits this motion sets itself (names of :data:`LIMIT_KEYS`; joint ones
            as 6-tuples).
        name: a label for messages and tables ('' : ``'<kind> <index>'``).
        line: line of the motion in its file (0: not from a file).
        pose: the exact (4, 4) goal pose as rows, when the goal came as a pose (the goal
            parameters, a goal_pose): a lin then ends exactly there (position and
            orientation_xyzw are derived from it); None otherwise.
    """

    kind: str
    position: tuple[float, ...] | None = None
    orientation_xyzw: tuple[float, ...] | None = None
    interim_position: tuple[float, ...] | None = None
    center: tuple[float, ...] | None = None
    joints: tuple[float, ...] | None = None
    blend_radius: float = 0.0
    duration: float | None = None
    limits: Mapping[str, Any] = field(default_factory=dict)
    name: str = ''
    line: int = 0
    pose: tuple[tuple[float, ...], ...] | None = None


@dataclass(frozen=True)
class MotionProgram:
    """A sequence of motions with the frame of their targets and default limits.

    Attributes:
        motions: the primitives, in order (at least one).
        frame_id: frame of every target ('' : the planner's frame_id).
        defaults: limits for every motion that does not set them (names of
            :data:`LIMIT_KEYS`).
        source: where the program came from (a file name, ``'goal_pose'``), for messages.
    """

    motions: tuple[Motion, ...]
    frame_id: str = ''
    defaults: Mapping[str, Any] = field(default_factory=dict)
    source: str = ''

    def label(self, index: int) -> str:
        """Return how messages name motion ``index``: ``'motion 2 (circ 'around')'``."""
        m = self.motions[index]
        name = f" '{m.name}'" if m.name else ''
        where = f', line {m.line}' if m.line else ''
        return f'motion {index} ({m.kind}{name}{where})'


def single_lin_program(position: Sequence[float], orientation_xyzw: Sequence[float],
                       duration: float | None, source: str, frame_id: str = '') -> MotionProgram:
    """Return the one-lin program of a goal (the parameter goal, a ``goal_pose``).

    Args:
        position: (3,) goal position (m).
        orientation_xyzw: (4,) unit goal quaternion.
        duration: s, or None for limit timing.
        source: what the goal came from, for messages.
        frame_id: the goal's frame ('' : the planner's).

    Raises:
        ProgramError: a non-finite position, a bad quaternion or duration.
    """
    motion = Motion('lin', position=_vector(position, 3, 'position'),
                    orientation_xyzw=_quaternion(orientation_xyzw, 'orientation_xyzw'),
                    duration=None if duration is None else _positive(duration, 'duration'))
    return MotionProgram((motion,), frame_id=frame_id, source=source)


def single_lin_pose_program(T_goal: Any, duration: float | None, source: str,
                            frame_id: str = '') -> MotionProgram:
    """Return the one-lin program of a goal pose, ending exactly at it (see Motion.pose).

    Args:
        T_goal: (4, 4) goal pose (m, orthonormal rotation) in frame_id ('' : the planner's).
        duration: s, or None for limit timing.
        source: what the goal came from, for messages.
        frame_id: the goal's frame ('' : the planner's).

    Raises:
        ProgramError: a non-finite pose or a bad duration.
    """
    T = np.asarray(T_goal, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ProgramError(f'{source}: the goal pose must be a finite (4, 4) matrix')
    try:
        d = None if duration is None else _positive(duration, 'duration')
    except ValueError as err:
        raise ProgramError(f'{source}: {err}') from err
    motion = Motion('lin', position=tuple(T[:3, 3].tolist()),
                    orientation_xyzw=tuple(quaternion_from_rotation(T[:3, :3]).tolist()),
                    duration=d, pose=tuple(tuple(row) for row in T.tolist()))
    return MotionProgram((motion,), frame_id=frame_id, source=source)


def _vector(value: Any, n: int, key: str) -> tuple[float, ...]:
    """``value`` as n finite floats; a ValueError naming ``key`` otherwise."""
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Sequence) and not (
            isinstance(value, np.ndarray)):
        raise ValueError(f'{key} must be a list of {n} numbers, got {value!r}')
    values = list(value)
    if len(values) != n:
        raise ValueError(f'{key} must have {n} numbers, got {len(values)}: {values!r}')
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
            raise ValueError(f'{key} must hold numbers, got {v!r} in {values!r}')
        if not math.isfinite(float(v)):
            raise ValueError(f'{key} must be finite, got {values!r}')
        out.append(float(v))
    return tuple(out)


def _number(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f'{key} must be a number, got {value!r}')
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f'{key} must be finite, got {value!r}')
    return x


def _positive(value: Any, key: str) -> float:
    x = _number(value, key)
    if x <= 0.0:
        raise ValueError(f'{key} must be > 0, got {value!r}')
    return x


def _quaternion(value: Any, key: str) -> tuple[float, ...]:
    q = _vector(value, 4, key)
    try:
        return tuple(float(v) for v in normalize_quaternion(q, key))
    except KinematicsError as err:
        raise ValueError(str(err)) from err


def parse_limits(values: Mapping[str, Any], where: str = 'limits') -> dict[str, Any]:
    """Check a mapping of limits (names of :data:`LIMIT_KEYS`): numbers > 0, joint ones 1 or 6.

    Returns the limits as floats (joint limits as 6-tuples).

    Raises:
        ValueError: an unknown name or a bad value, naming it.
    """
    out: dict[str, Any] = {}
    for key, value in values.items():
        if key not in LIMIT_KEYS:
            raise ValueError(_unknown(key, LIMIT_KEYS, where))
        if key in JOINT_LIMIT_KEYS:
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                value = [value]
            if isinstance(value, Sequence) and len(value) == 1:
                value = list(value) * 6
            vec = _vector(value, 6, key)
            if min(vec) <= 0.0:
                raise ValueError(f'{key} must be > 0 for every joint, got {list(vec)}')
            out[key] = vec
        else:
            out[key] = _positive(value, key)
    return out


def _unknown(key: str, known: Sequence[str], where: str) -> str:
    close = difflib.get_close_matches(key, known, n=1)
    hint = f"; did you mean '{close[0]}'?" if close else ''
    return f"unknown key '{key}' in {where} (known: {', '.join(known)}){hint}"


def _orientation(spec: Mapping[str, Any], default_convention: str) -> tuple[float, ...] | None:
    """The orientation of a motion mapping (quaternion or Euler angles), or None."""
    quat, euler = spec.get('orientation_xyzw'), spec.get('euler')
    convention = spec.get('euler_convention', default_convention)
    if 'euler_convention' in spec and euler is None:
        raise ValueError('euler_convention is set but euler is not')
    if quat is not None and euler is not None:
        raise ValueError('give orientation_xyzw or euler, not both')
    if quat is not None:
        return _quaternion(quat, 'orientation_xyzw')
    if euler is None:
        return None
    if convention not in EULER_CONVENTIONS:
        raise ValueError(f'euler_convention must be one of {list(EULER_CONVENTIONS)}, got '
                         f'{convention!r}')
    angles = _vector(euler, 3, 'euler')
    R = rotation_from_euler(np.array(angles), convention)
    return tuple(float(v) for v in quaternion_from_rotation(R))


def motion_from_mapping(spec: Mapping[str, Any], default_convention: str = 'xyz_intrinsic',
                        line: int = 0) -> Motion:
    """Return the :class:`Motion` of one entry of a program's ``motions`` list.

    Raises:
        ValueError: an unknown key, a missing or doubled target, a bad number (the caller
            adds where).
    """
    kind = spec.get('type')
    if kind not in MOTION_TYPES:
        raise ValueError(f"type must be one of {', '.join(MOTION_TYPES)}, got {kind!r}")
    known = _COMMON_KEYS + _TARGET_KEYS[kind]
    for key in spec:
        if key not in known:
            raise ValueError(_unknown(str(key), known, f'a {kind} motion'))
    position = None if spec.get('position') is None else _vector(spec['position'], 3,
                                                                 'position')
    orientation = _orientation(spec, default_convention)
    blend = _number(spec.get('blend_radius', 0.0), 'blend_radius')
    if blend < 0.0:
        raise ValueError(f'blend_radius must be >= 0 m, got {blend!r}')
    duration = None if spec.get('duration') is None else _positive(spec['duration'],
                                                                   'duration')
    limits = parse_limits({k: spec[k] for k in LIMIT_KEYS if k in spec}, f'a {kind} motion')
    name = spec.get('name', '')
    if not isinstance(name, str):
        raise ValueError(f'name must be a string, got {name!r}')
    interim = center = joints = None
    if kind == 'ptp':
        if spec.get('joints') is not None:
            joints = _vector(spec['joints'], 6, 'joints')
            if position is not None or orientation is not None:
                raise ValueError('a ptp takes joints or a pose (position + orientation), '
                                 'not both')
        elif position is None or orientation is None:
            raise ValueError('a ptp needs joints, or position and an orientation '
                             '(orientation_xyzw or euler)')
        if blend > 0.0:
            raise ValueError('blend_radius is not offered for a ptp (a joint-space path has '
                             'no TCP distance to blend over); it stops at its target')
    else:
        if position is None:
            raise ValueError(f'a {kind} needs a position')
        if kind == 'circ':
            has_interim, has_center = (spec.get('interim_position') is not None,
                                       spec.get('center') is not None)
            if has_interim == has_center:
                raise ValueError('a circ needs interim_position or center (exactly one)')
            if has_interim:
                interim = _vector(spec['interim_position'], 3, 'interim_position')
            else:
                center = _vector(spec['center'], 3, 'center')
    if blend > 0.0 and duration is not None:
        raise ValueError('blend_radius needs limit timing: a motion with a duration starts '
                         'and ends at rest (remove duration, or blend_radius)')
    return Motion(kind, position=position, orientation_xyzw=orientation,
                  interim_position=interim, center=center, joints=joints, blend_radius=blend,
                  duration=duration, limits=limits, name=name, line=line)


def check_blends(program: MotionProgram) -> None:
    """Refuse blends the program alone rules out.

    Those are a blend on the last motion, and one into a ptp or a duration-timed motion.

    Geometry (radius against segment lengths) is checked by the planner, which knows the
    start pose.

    Raises:
        ProgramError: naming the motions.
    """
    motions = program.motions
    where = f'{program.source}: ' if program.source else ''
    if motions and motions[-1].blend_radius > 0.0:
        raise ProgramError(f'{where}{program.label(len(motions) - 1)}: the last motion cannot '
                           'blend (blend_radius must be 0: there is nothing to blend into)')
    for k in range(len(motions) - 1):
        if motions[k].blend_radius <= 0.0:
            continue
        nxt = motions[k + 1]
        if nxt.kind == 'ptp':
            raise ProgramError(f'{where}{program.label(k)} blends into '
                               f'{program.label(k + 1)}: blending into a ptp is not offered '
                               '(set blend_radius 0)')
        if nxt.duration is not None:
            raise ProgramError(f'{where}{program.label(k)} blends into '
                               f'{program.label(k + 1)}, which has a duration: a blend needs '
                               'limit timing on both sides')


def program_from_mapping(doc: Any, source: str = '') -> MotionProgram:
    """Return the :class:`MotionProgram` of a parsed program document (see the module format).

    Line numbers are those of a document read by :func:`parse_program` (0 otherwise).

    Raises:
        ProgramError: ``'<source>:<line>: <what>: <reason>'`` for the first problem.
    """
    prefix = source or 'program'

    def fail(line: int, text: str) -> ProgramError:
        return ProgramError(f'{prefix}:{line}: {text}' if line else f'{prefix}: {text}')

    if not isinstance(doc, Mapping):
        raise fail(0, 'a program must be a mapping with motions (and optionally frame_id, '
                   'defaults)')
    lines = getattr(doc, 'key_lines', {})
    for key in doc:
        if key not in _PROGRAM_KEYS:
            raise fail(lines.get(key, 0), _unknown(str(key), _PROGRAM_KEYS, 'the program'))
    frame_id = doc.get('frame_id', '')
    if not isinstance(frame_id, str):
        raise fail(lines.get('frame_id', 0), f'frame_id must be a string, got {frame_id!r}')
    defaults_doc = doc.get('defaults') or {}
    if not isinstance(defaults_doc, Mapping):
        raise fail(lines.get('defaults', 0), 'defaults must be a mapping of limits')
    convention = defaults_doc.get('euler_convention', 'xyz_intrinsic')
    try:
        for key in defaults_doc:
            if key not in _DEFAULT_KEYS:
                raise ValueError(_unknown(str(key), _DEFAULT_KEYS, 'defaults'))
        if convention not in EULER_CONVENTIONS:
            raise ValueError(f'euler_convention must be one of {list(EULER_CONVENTIONS)}, got '
                             f'{convention!r}')
        defaults = parse_limits({k: v for k, v in defaults_doc.items()
                                 if k != 'euler_convention'}, 'defaults')
    except ValueError as err:
        raise fail(getattr(defaults_doc, 'line', lines.get('defaults', 0)),
                   f'defaults: {err}') from err
    entries = doc.get('motions')
    if not isinstance(entries, Sequence) or isinstance(entries, str) or not entries:
        raise fail(lines.get('motions', 0), 'motions must be a non-empty list of motions')
    motions = []
    for i, entry in enumerate(entries):
        line = getattr(entry, 'line', 0)
        if not isinstance(entry, Mapping):
            raise fail(line or lines.get('motions', 0),
                       f'motions[{i}] must be a mapping with a type, got {entry!r}')
        try:
            motions.append(motion_from_mapping(entry, convention, line))
        except ValueError as err:
            kind = entry.get('type', '?')
            raise fail(line, f'motions[{i}] ({kind}): {err}') from err
    program = MotionProgram(tuple(motions), frame_id=frame_id, defaults=defaults,
                            source=source)
    check_blends(program)
    return program


class _LineMap(dict):  # type: ignore[type-arg]
    """A YAML mapping that remembers its line and the line of each key (1-based)."""

    line: int = 0
    key_lines: dict[Any, int]


class _LineLoader(yaml.SafeLoader):  # type: ignore[misc]
    """yaml.SafeLoader whose mappings are :class:`_LineMap` (line numbers for messages)."""


def _construct_mapping(loader: _LineLoader, node: yaml.MappingNode) -> _LineMap:
    loader.flatten_mapping(node)
    out = _LineMap()
    out.line = node.start_mark.line + 1
    out.key_lines = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        if key in out:
            raise yaml.constructor.ConstructorError(
                None, None, f'duplicate key {key!r}', key_node.start_mark)
        out[key] = loader.construct_object(value_node, deep=True)
        out.key_lines[key] = key_node.start_mark.line + 1
    return out


_LineLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def parse_program(text: str, source: str = '') -> MotionProgram:
    """Return the program of a YAML text (see the module docstring's format).

    Raises:
        ProgramError: unreadable YAML (with its line) or any problem of
            :func:`program_from_mapping`.
    """
    try:
        doc = yaml.load(text, Loader=_LineLoader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.YAMLError as err:
        mark = getattr(err, 'problem_mark', None)
        where = f'{source or "program"}:{mark.line + 1}' if mark else source or 'program'
        problem = getattr(err, 'problem', None) or str(err)
        raise ProgramError(f'{where}: not valid YAML: {problem}') from err
    return program_from_mapping(doc, source)


def load_program(path: str | Path) -> MotionProgram:
    """Read and check a program file.

    Raises:
        ProgramError: the file cannot be read, or see :func:`parse_program`.
    """
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as err:
        raise ProgramError(f'cannot read program file {p}: {err}') from err
    return parse_program(text, str(p))
