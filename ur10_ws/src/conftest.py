"""Test tiers for every package: each test is marked ``unit``, ``node`` or ``graph``.

* ``graph``: the module starts a graph of node processes (it uses ur10_bringup's
  graph_harness, or runs run_graph.sh / run_experiment.sh);
* ``node``: it needs ROS 2 itself (rclpy nodes in the test process or node processes);
* ``unit``: neither (numpy cores, ROS-free runtimes, schemas, files, bags written and read
  back without DDS).

The mark follows from what the module's source uses, so a new test file is placed without
anyone listing it. ``./run_tests.sh --fast`` runs the ``unit`` tier (``pytest -m unit``).
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
import re

import pytest

_GRAPH = re.compile(r'^(from|import) graph_harness|run_graph\.sh|run_experiment\.sh', re.M)
_NODE = re.compile(r'^(import rclpy|from rclpy|from test_\w+_node import)|rclpy\.init\('
                   r'|testing_node|ros_env\(', re.M)


@cache
def tier_of(path: str) -> str:
    """The tier of the test module at ``path`` (see the module docstring)."""
    text = Path(path).read_text(errors='replace')
    if _GRAPH.search(text):
        return 'graph'
    if _NODE.search(text):
        return 'node'
    return 'unit'


def pytest_configure(config: pytest.Config) -> None:
    """Declare the tiers (pytest --markers lists them)."""
    for name, what in (('unit', 'needs no ROS 2 graph (runs in ./run_tests.sh --fast)'),
                       ('node', 'starts rclpy nodes or node processes'),
                       ('graph', 'starts a graph of node processes')):
        config.addinivalue_line('markers', f'{name}: {what}')


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark every collected test with its module's tier."""
    for item in items:
        item.add_marker(getattr(pytest.mark, tier_of(str(item.path))))
