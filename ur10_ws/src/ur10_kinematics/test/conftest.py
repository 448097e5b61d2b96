"""Shared fixtures of the ur10_kinematics tests: a seeded generator and random configurations."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator: every run draws the same 'random' configurations."""
    return np.random.default_rng(20240611)
