"""The schema of metrics.json as typed dataclasses; JSON only at the edge (ROS-free).

:func:`ur10_analysis.metrics.compute_metrics` fills a :class:`RunMetrics`; the verdict, the
report and the command line read its fields, and :meth:`RunMetrics.to_json` writes the
``metrics.json`` dictionary (a field that is None is left out, as a section the bag cannot
give). :meth:`RunMetrics.from_json` reads such a dictionary back, so a metrics.json of an
earlier run is judged and reported by the same code. Units are in the field names (``_m``,
``_rad``, ``_s``, ``_ms``, ``_hz``); times ``_s`` are s since the bag's first log time;
poses and errors are in the base frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, is_dataclass
import math
import types
import typing
from typing import Any, TypeVar, Union

T = TypeVar('T')


@dataclass(frozen=True)
class Stats:
    """Final, largest and RMS value of a non-negative series.

    All three are NaN when the series is empty (no sample to take them from).
    """

    final: float = math.nan
    max: float = math.nan
    rms: float = math.nan


@dataclass(frozen=True)
class ErrorValues:
    """A tracking error: where it comes from, its samples, |ep| (m) and |eo| (rad).

    ``orientation_angle_rad``: the angle of ``R_act^T R_des`` (None when the source gives eo
    only, the controller's own report).
    """

    source: str = ''
    samples: int = 0
    position_m: Stats = field(default_factory=Stats)
    orientation_eo_rad: Stats = field(default_factory=Stats)
    orientation_angle_rad: Stats | None = None


@dataclass(frozen=True)
class Intervals:
    """Rate (Hz) and intervals (ms) of a series of times: median, jitter std / p99, largest."""

    rate_hz: float = math.nan
    median_interval_ms: float = math.nan
    jitter_std_ms: float = math.nan
    jitter_p99_ms: float = math.nan
    max_interval_ms: float = math.nan


@dataclass(frozen=True)
class JointStatesTiming:
    """joint_states: how many, and the intervals of their stamps and of their log times."""

    count: int = 0
    stamp: Intervals | None = None
    log: Intervals | None = None


@dataclass(frozen=True)
class SigmaMin:
    """The smallest singular value of the geometric Jacobian at the joint states.

    ``min`` over the run, ``t_s`` when it occurred (s since the bag's start), ``final`` at
    the last joint state.
    """

    min: float = math.nan
    t_s: float = math.nan
    final: float = math.nan


@dataclass(frozen=True)
class TcpPoseVsFk:
    """Largest difference of tcp_pose from FK of the joint states: position m, angle rad."""

    position_max_m: float = math.nan
    angle_max_rad: float = math.nan


@dataclass(frozen=True)
class Motion:
    """The motion's span (s): first to last desired twist that is not zero."""

    start_s: float = math.nan
    end_s: float = math.nan
    definition: str = ''


@dataclass(frozen=True)
class Saturation:
    """Commands with a joint at its speed limit: count, time (s), share of the commands."""

    commands_saturated: int = 0
    time_saturated_s: float = 0.0
    fraction_of_commands: float = 0.0


@dataclass(frozen=True)
class JointVelocity:
    """Largest |q_dot| per joint (rad/s) by source, the limits, and the largest of all."""

    limit_rad_s: list[float] = field(default_factory=list)
    max_abs_rad_s: float = math.nan
    max_abs_joint_states_rad_s: list[float] | None = None
    max_abs_finite_difference_rad_s: list[float] | None = None
    max_abs_command_rad_s: list[float] | None = None


@dataclass(frozen=True)
class Percentiles:
    """p50 / p99 / max of a latency, ms; ``definition`` says what was measured."""

    p50: float = math.nan
    p99: float = math.nan
    max: float = math.nan
    definition: str | None = None
    count: int | None = None
    min: float | None = None


@dataclass(frozen=True)
class CommandsPerJointState:
    """Commands per joint_states interval (log times): shares with one, none, more."""

    intervals: int = 0
    exactly_one: float = math.nan
    none: float = math.nan
    more_than_one: float = math.nan


@dataclass(frozen=True)
class JointStatesAnswered:
    """Joint states answered by exactly one command, matched on stamps (controller_state)."""

    definition: str = ''
    joint_states: int = 0
    exactly_one: float = math.nan
    missing: int = 0
    more_than_one: int = 0
    latency_ms: Percentiles = field(default_factory=Percentiles)


@dataclass(frozen=True)
class TopicStats:
    """One topic of the bag: resolved name, type, count, rate and its largest gap."""

    name: str = ''
    type: str = ''
    count: int = 0
    rate_hz: float | None = None
    median_interval_ms: float | None = None
    largest_gap_ms: float | None = None
    largest_gap_at_s: float | None = None
    gap_over_median: float | None = None


@dataclass(frozen=True)
class Program:
    """The recorded motion program: where its plan came from, per primitive and per blend.

    Each primitive and blend is a row of :mod:`ur10_analysis.program_timing` (its keys are
    documented there).
    """

    source: str = ''
    primitives: list[dict[str, Any]] = field(default_factory=list)
    blends: list[dict[str, Any]] = field(default_factory=list)


@dataclass
class RunMetrics:
    """Every number of a recorded run: the ``metrics.json`` schema (see the module docstring).

    A section is None when the bag cannot give it (its topics are missing).
    """

    bag: str = ''
    model: str = ''
    reported_models: dict[str, str] = field(default_factory=dict)
    tf_prefix: str = ''
    duration_s: float = 0.0
    warnings: list[str] = field(default_factory=list)
    sigma_min: SigmaMin | None = None
    joint_states_timing: JointStatesTiming | None = None
    tcp_pose_vs_fk: TcpPoseVsFk | None = None
    tracking_error_computed: ErrorValues | None = None
    """Desired against the actual pose, computed here (when the controller's own is given)."""
    tracking_error: ErrorValues | None = None
    """The controller's own view when recorded, else ``tracking_error_computed``'s."""
    tracking_error_fk: ErrorValues | None = None
    """Desired interpolated at the joint-state stamps against FK of the joint states."""
    motion: Motion | None = None
    tracking_error_fk_motion: ErrorValues | None = None
    """``tracking_error_fk`` during :attr:`motion`."""
    joint_velocity: JointVelocity | None = None
    saturation: Saturation | None = None
    lockstep: bool = False
    sim_rate_hz: float | None = None
    controller_latency_ms: Percentiles | None = None
    """controller_node's own: joint-state stamp to command sent (its last /diagnostics)."""
    program: Program | None = None
    goals: list[dict[str, Any]] | None = None
    """The execute_motion goals (:func:`ur10_analysis.program_timing.recorded_goals` rows)."""
    command_latency_ms: Percentiles | None = None
    command_per_joint_state: CommandsPerJointState | None = None
    joint_states_answered: JointStatesAnswered | None = None
    topics: dict[str, TopicStats] = field(default_factory=dict)
    comparison: dict[str, Any] | None = None
    """Against a reference run (:func:`ur10_analysis.compare.compare_series`'s dictionary)."""

    def to_json(self) -> dict[str, Any]:
        """The metrics.json dictionary (None sections left out, non-finite numbers null)."""
        out: dict[str, Any] = _to_json(self)
        return out

    @classmethod
    def from_json(cls, values: dict[str, Any]) -> RunMetrics:
        """Read a metrics.json dictionary (keys it does not know are ignored).

        Raises:
            ValueError: a section has the wrong shape (e.g. a number where a table belongs).
        """
        return _from_json(cls, values, 'metrics')


def _to_json(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None  # JSON has no NaN nor infinity
    if is_dataclass(x) and not isinstance(x, type):
        return {f.name: _to_json(getattr(x, f.name)) for f in fields(x)
                if getattr(x, f.name) is not None}
    if isinstance(x, dict):
        return {k: _to_json(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_to_json(v) for v in x]
    return x


def _from_json(cls: type[T], values: Any, where: str) -> T:
    if not isinstance(values, dict):
        raise ValueError(f'{where}: expected a table, got {type(values).__name__}')
    hints = typing.get_type_hints(cls)
    kwargs = {f.name: _value(hints[f.name], values[f.name], f'{where}.{f.name}')
              for f in fields(cls)  # type: ignore[arg-type]
              if f.name in values}
    return cls(**kwargs)


def _value(hint: Any, value: Any, where: str) -> Any:
    """``value`` read as the type ``hint`` (dataclasses recursively, None where optional)."""
    origin = typing.get_origin(hint)
    if origin in (Union, types.UnionType):
        if value is None:  # a number written as null is NaN (to_json writes NaN so)
            return math.nan if float in typing.get_args(hint) else None
        (hint,) = [h for h in typing.get_args(hint) if h is not type(None)]
        origin = typing.get_origin(hint)
    if isinstance(hint, type) and is_dataclass(hint):
        return _from_json(hint, value, where)
    if origin is dict:
        _, item = typing.get_args(hint)
        if not isinstance(value, dict):
            raise ValueError(f'{where}: expected a table, got {type(value).__name__}')
        return {k: _value(item, v, f'{where}.{k}') for k, v in value.items()}
    if value is None and hint is float:
        return math.nan  # metrics.json writes NaN as null
    return value
