"""Helpers for the tests that run the installed nodes over DDS on loopback.

A node test starts the installed executable as a process in a ROS domain of its own and talks
to it from an rclpy node in the test process. These helpers are that common part: the
domain and localhost-only discovery for the test process (:func:`ros_context`) and reading
the /diagnostics statuses a test collected (:func:`statuses`); a node process is stopped as
Ctrl-C does with :func:`ur10_ros.processes.stop_piped`. The bringup graph tests have a
larger harness of their own (ur10_bringup/test/graph_harness.py); these are for one node at a
time.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
import contextlib
import os

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.context import Context

DISCOVERY_ENV = ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')
"""The variables :func:`ros_context` sets for the test process (and restores after)."""


def node_env(domain: int | str) -> dict[str, str]:
    """The environment of a node process: this one's, in ``domain``, discovery on localhost."""
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')


@contextlib.contextmanager
def ros_context(domain: int | str) -> Iterator[Context]:
    """An initialised rclpy Context in ``domain`` with localhost-only discovery.

    rclpy reads the domain and the discovery range from the environment when the context is
    initialised, so both are set for the test process meanwhile and restored afterwards: a
    test module's domain does not leak into the next module's.
    """
    saved = {k: os.environ.get(k) for k in DISCOVERY_ENV}
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def statuses(arrays: Iterable[DiagnosticArray], node: str = ''
             ) -> list[tuple[int, str, dict[str, str]]]:
    """(level 0..3, message, values) of every status in ``arrays``, in order.

    ``node``: only the statuses named ``'<...>/<node>: ...'`` (any namespace); '' for all.
    """
    out = []
    for array in arrays:
        for status in array.status:
            if node and not status.name.split(':')[0].endswith(f'/{node}'):
                continue
            level = (status.level[0] if isinstance(status.level, bytes)
                     else int(status.level))
            out.append((level, status.message, {kv.key: kv.value for kv in status.values}))
    return out
