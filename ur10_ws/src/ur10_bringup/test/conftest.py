"""The ur10_bringup tests import their harness (graph_harness.py, next to this file) as a
plain module: this directory goes on ``sys.path`` before pytest collects them."""

from __future__ import annotations

from pathlib import Path
import sys

sys.path.insert(0, str(Path(__file__).parent))
