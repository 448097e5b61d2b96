"""One description per node parameter: type, default, unit, range, meaning, live or not.

A node's :class:`ParameterSchema` is the only place its parameters are written down. The node
declares its ROS parameters from it (:func:`ur10_ros.ros_node.declare_schema`), the configs parse
plain mappings with it (params files, scenario files, unit tests, the offline simulation), and
``docs/parameters.md`` and each node's ``config/<node>.yaml`` are generated from it
(``python -m ur10_bringup.param_docs --write``); a test fails when they are stale. This module
imports no rclpy, so ROS-free code validates parameters exactly as the nodes do.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
import difflib
import math
from typing import Any

KINDS = ('bool', 'int', 'float', 'str', 'float[]', 'str[]', 'float|float[]')
"""Parameter kinds: ROS types, and ``float|float[]`` for a number or a list of numbers."""

IGNORED = frozenset({'use_sim_time', 'start_type_description_service'})
"""Parameters every rclpy node declares itself: accepted in a mapping, never parsed."""


def closest_name(name: str, known: Iterable[str]) -> str:
    """The known name a typo most likely meant ('' for none).

    The closest by difflib's ratio; failing that, a known name the typo starts with or that
    starts with it (``kp_typo`` -> ``kp``), the longest such.
    """
    names = list(known)
    close = difflib.get_close_matches(name, names, n=1)
    if close:
        return close[0]
    stems = [k for k in names if name.startswith(k) or k.startswith(name)]
    return max(stems, key=len) if stems else ''


class ParameterError(ValueError):
    """A parameter value is of the wrong type, out of range, or the name is unknown."""


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


@dataclass(frozen=True)
class Param:
    """One parameter: its name, default, unit and meaning, and the values it accepts.

    Attributes:
        name: the ROS parameter name.
        default: the value in force when none is given (a tuple for array kinds).
        unit: SI unit of the value (``''`` for none), shown in the docs and descriptors.
        description: one sentence: what it is and what it changes.
        kind: one of :data:`KINDS`; inferred from ``default`` when left empty.
        low: inclusive lower bound of a number (of every element of an array).
        high: inclusive upper bound.
        choices: the accepted strings of a ``str`` parameter (empty: any).
        lengths: the accepted lengths of an array (empty: any).
        live: settable while the node runs; else read once at start (read-only).
    """

    name: str
    default: Any
    unit: str
    description: str
    kind: str = ''
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    lengths: tuple[int, ...] = ()
    live: bool = False

    def __post_init__(self) -> None:
        """Infer the kind from the default and check the default against the rules."""
        if not self.kind:
            d = self.default
            kind = ('bool' if isinstance(d, bool) else 'int' if isinstance(d, int) else
                    'float' if isinstance(d, float) else 'str' if isinstance(d, str) else
                    'str[]' if d and all(isinstance(v, str) for v in d) else 'float[]')
            object.__setattr__(self, 'kind', kind)
        if self.kind not in KINDS:
            raise ValueError(f'{self.name}: unknown kind {self.kind!r}')
        object.__setattr__(self, 'default', self.parse(self.default))

    def parse(self, value: Any) -> Any:
        """Return ``value`` checked; ints of a float kind become floats, arrays tuples.

        Raises:
            ParameterError: naming the parameter, what was given and what is accepted.
        """
        kind = self.kind
        if kind == 'float|float[]':
            kind = 'float' if _is_number(value) else 'float[]'
        if kind == 'bool':
            if not isinstance(value, bool):
                raise self._error(value, 'true or false')
            return value
        if kind == 'str':
            if not isinstance(value, str):
                raise self._error(value, 'a string')
            if self.choices and value not in self.choices:
                raise self._error(value, f'one of {list(self.choices)}')
            return value
        if kind == 'str[]':
            if isinstance(value, str) or not isinstance(value, Iterable) or not all(
                    isinstance(v, str) for v in value):
                raise self._error(value, 'a list of strings')
            return self._length(tuple(value))
        if kind == 'int':
            if not isinstance(value, int) or isinstance(value, bool):
                raise self._error(value, 'an integer' + self._range())
            return int(self._bounded(value, value))
        if kind == 'float':
            if not _is_number(value):
                raise self._error(value, 'a number' + self._range())
            return self._bounded(value, float(value))
        if isinstance(value, str) or not isinstance(value, Iterable) or not all(
                _is_number(v) for v in value):
            raise self._error(value, 'a list of numbers' + self._range())
        return self._length(tuple(self._bounded(value, float(v)) for v in value))

    def _bounded(self, given: Any, v: float) -> float:
        nan_ok = self.low is None and self.high is None
        if (math.isnan(v) and not nan_ok) or (self.low is not None and v < self.low) or (
                self.high is not None and v > self.high):
            raise self._error(given, 'values' + self._range())
        return v

    def _length(self, values: tuple[Any, ...]) -> tuple[Any, ...]:
        if self.lengths and len(values) not in self.lengths:
            allowed = ' or '.join(str(n) for n in self.lengths)
            raise self._error(list(values), f'{allowed} values')
        return values

    def _range(self) -> str:
        if self.low is None and self.high is None:
            return ''
        return f' in [{_fmt(self.low, "-inf")}, {_fmt(self.high, "inf")}]'

    def _error(self, value: Any, wanted: str) -> ParameterError:
        shown = list(value) if isinstance(value, tuple) else value
        return ParameterError(f'parameter {self.name!r} must be {wanted}, got {shown!r}')

    def ros_description(self) -> str:
        """The descriptor's text: meaning, unit, and ``(live)`` when settable while running."""
        unit = f' [{self.unit}]' if self.unit else ''
        return f'{self.description}{unit}' + (' (live)' if self.live else '')

    def accepted(self) -> str:
        """What values it accepts, for the docs: range, choices, lengths."""
        parts = []
        if self.choices:
            parts.append(' / '.join(f'`{c}`' for c in self.choices))
        if self.low is not None or self.high is not None:
            parts.append(f'[{_fmt(self.low, "-inf")}, {_fmt(self.high, "inf")}]')
        if self.lengths:
            parts.append(' or '.join(str(n) for n in self.lengths) + ' values')
        return ', '.join(parts)


MODELS = ('report', 'ur')
"""The joint conventions (DH presets) a node can read or publish joint states in."""


def model_param(what: str) -> Param:
    """The ``model`` parameter every loop node has: the joint convention of ``what``."""
    return Param('model', 'ur', '', f"joint convention (DH preset) of {what}: 'ur' (UR's, as "
                 "ur_robot_driver) or 'report' (the report's); every node of a graph must "
                 'agree', choices=MODELS)


def tf_prefix_param() -> Param:
    """The ``tf_prefix`` parameter of every node that names joints or frames.

    ur_robot_driver's parameter of that name and meaning.
    """
    return Param('tf_prefix', '', '', "prefix of the joint and frame names, as ur_robot_driver's "
                 "tf_prefix (e.g. 'arm1_': arm1_shoulder_pan_joint, arm1_base, arm1_tool0); "
                 'every node of one arm must agree')


def hardware_id_param(role: str) -> Param:
    """The ``hardware_id`` parameter of a node's /diagnostics status: the arm it ``role``."""
    return Param('hardware_id', 'ur10', '', f'hardware_id of the /diagnostics status (the arm '
                 f'{role})')


WRITER_CLEAR_TIME_S = 0.5
"""s a topic must be back within its allowance before the node resumes (default)."""


def writer_clear_time_param() -> Param:
    """The ``writer_clear_time`` parameter of every loop node (s)."""
    return Param('writer_clear_time', WRITER_CLEAR_TIME_S, 's',
                 'a second publisher on a loop topic stops this node; it resumes once the '
                 'extra publisher has been gone this long (docs/security.md)',
                 low=0.0, high=60.0)


def loop_node_params(reads: str, role: str) -> list[Param]:
    """The parameters every loop node shares, in the order the reference lists them.

    ``model`` (the joint convention of what the node ``reads``), ``tf_prefix``,
    ``hardware_id`` (the arm the node ``role``) and ``writer_clear_time``.
    """
    return [model_param(reads), tf_prefix_param(), hardware_id_param(role),
            writer_clear_time_param()]


def _fmt(bound: float | None, missing: str) -> str:
    return missing if bound is None else f'{bound:g}'


def _yaml_value(value: Any) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return f"'{value}'"
    if isinstance(value, float):
        return '.inf' if value == math.inf else repr(value)
    if isinstance(value, tuple):
        return '[' + ', '.join(_yaml_value(v) for v in value) + ']'
    return str(value)


class ParameterSchema:
    """The parameters of one node, in the order they are documented.

    Args:
        node: the node's default name (the params-file section).
        package: the package whose executable runs it (``ros2 run <package> <node>``).
        params: its parameters.
    """

    def __init__(self, node: str, package: str, params: Sequence[Param]) -> None:
        """Index the parameters by name (names must be unique)."""
        self.node = node
        self.package = package
        self.params = tuple(params)
        self._by_name = {p.name: p for p in self.params}
        if len(self._by_name) != len(self.params):
            raise ValueError(f'{node}: duplicate parameter names')

    def __getitem__(self, name: str) -> Param:
        """The parameter ``name`` (KeyError when unknown)."""
        return self._by_name[name]

    def __contains__(self, name: object) -> bool:
        """True when ``name`` is one of its parameters."""
        return name in self._by_name

    @property
    def names(self) -> tuple[str, ...]:
        """Every parameter name, in order."""
        return tuple(self._by_name)

    @property
    def live_names(self) -> tuple[str, ...]:
        """The names of the parameters settable while the node runs."""
        return tuple(p.name for p in self.params if p.live)

    def unknown_message(self, names: Iterable[str]) -> str:
        """Say which of ``names`` the node does not declare, with the closest known ones.

        The one check of unknown parameters: the scenario loader and the offline run apply it
        to a params file's node section, the nodes to what ``-p`` and their sections give.

        Returns:
            ``"<node>: unknown parameter(s) 'kp_typo' (did you mean 'kp'?); known: [...]"``,
            or '' when every name is known.
        """
        unknown = sorted(set(names) - set(self._by_name) - IGNORED)
        if not unknown:
            return ''
        parts = []
        for name in unknown:
            close = closest_name(name, self.names)
            parts.append(f"'{name}'" + (f" (did you mean '{close}'?)" if close else ''))
        return (f"{self.node}: unknown parameter(s) {', '.join(parts)}; known: "
                f'{list(self.names)}')

    def defaults(self) -> dict[str, Any]:
        """Name -> default value of every parameter."""
        return {p.name: p.default for p in self.params}

    def parse(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """Return every parameter's value: the given ones checked, the others their defaults.

        Args:
            values: parameter name -> value, as in a params file's ``ros__parameters``.

        Raises:
            ParameterError: an unknown name (listing the known ones) or a bad value.
        """
        message = self.unknown_message(values)
        if message:
            raise ParameterError(message)
        out = self.defaults()
        for name, value in values.items():
            if name in self._by_name:
                out[name] = self._by_name[name].parse(value)
        return out

    def markdown(self) -> str:
        """The parameter reference table of the node (Markdown)."""
        lines = [f'## {self.node} (`ros2 run {self.package} {self.node}`)', '',
                 '| parameter | type | default | unit | accepts | live | meaning |',
                 '|---|---|---|---|---|---|---|']
        for p in self.params:
            lines.append(f'| `{p.name}` | {p.kind} | `{_yaml_value(p.default)}` | {p.unit} | '
                         f'{p.accepted()} | {"yes" if p.live else ""} | {p.description} |')
        return '\n'.join(lines) + '\n'

    def yaml(self) -> str:
        """A params file with every default (``--ros-args --params-file <it>``)."""
        lines = [f'# {self.node}: every parameter at its default, generated from its schema '
                 f'(python -m ur10_bringup.param_docs --write).',
                 f'# ros2 run {self.package} {self.node} --ros-args --params-file <this file>',
                 f'{self.node}:', '  ros__parameters:']
        for p in self.params:
            unit = f' [{p.unit}]' if p.unit else ''
            lines.append(f'    # {p.description}{unit}')
            # A params file cannot type an empty list: an unset array stays a comment.
            unset = isinstance(p.default, tuple) and not p.default
            lines.append(f'    {"# " if unset else ""}{p.name}: {_yaml_value(p.default)}')
        return '\n'.join(lines) + '\n'
