"""The status and log lines of every runtime, in one ROS-free form.

:class:`Severity` numbers are diagnostic_msgs/DiagnosticStatus's levels (OK 0, WARN 1,
ERROR 2), so a :class:`Status` goes onto /diagnostics as it is, and the node's logger maps a
:class:`LogLine`'s severity to info, warning and error (:func:`ur10_ros.ros_node.log_line`).
The runtimes (controller, planner, sim) return these; only their nodes touch ROS.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import Any


class Severity(IntEnum):
    """OK, WARN or ERROR: a status's level on /diagnostics, or a log line's."""

    OK = 0
    WARN = 1
    ERROR = 2


@dataclass(frozen=True, slots=True)
class Status:
    """A node's ``/diagnostics`` status.

    Attributes:
        stamp_ns: the header stamp (ns: the node's clock, or sim time in lockstep).
        level: its severity.
        message: one line: the state and, when not OK, why.
        values: key -> value details (each runtime documents its own keys).
    """

    stamp_ns: int
    level: Severity
    message: str
    values: dict[str, Any]


@dataclass(frozen=True, slots=True)
class LogLine:
    """A line for the node's logger.

    Attributes:
        level: its severity (info, warning, error).
        text: the line.
        throttle_s: s; > 0: at most one such line per this period (wall time).
    """

    level: Severity
    text: str
    throttle_s: float = 0.0
