"""The severity of a status or a log line, one type for every runtime (no ROS).

The numbers are diagnostic_msgs/DiagnosticStatus's levels (OK 0, WARN 1, ERROR 2), so a
severity goes onto /diagnostics as it is, and the node's logger maps it to info, warning and
error (:func:`ur10_ros.ros_node.log_line`).
"""

from __future__ import annotations

from enum import IntEnum


class Severity(IntEnum):
    """OK, WARN or ERROR: a status's level on /diagnostics, or a log line's."""

    OK = 0
    WARN = 1
    ERROR = 2
