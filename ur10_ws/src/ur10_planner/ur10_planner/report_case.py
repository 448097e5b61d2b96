"""The report's section 3.3 trajectory test case (requirements section 4), as data.

``t`` from 0 to 20 s, 100 samples, from ``xi = (0, 0, 0)``, ``Ri = I`` to
``xf = (0.2, 0.1, 0.5)`` and ``Rf`` below. The report prints Rf to 4 digits (and mislabels it
Ri), so it is off SO(3) by 7e-5: the planner repairs it (see :mod:`ur10_planner.segment`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

REPORT_DURATION = 20.0
"""tf of the report's test (s)."""

REPORT_SAMPLES = 100
"""Number of samples the report's part2.py takes over [0, tf]."""

REPORT_XI = np.array([0.0, 0.0, 0.0])
"""Start position (m)."""

REPORT_XF = np.array([0.2, 0.1, 0.5])
"""Goal position (m)."""

REPORT_RI = np.eye(3)
"""Start orientation."""

REPORT_RF = np.array([[0.433, -0.75, 0.5],
                      [0.6495, -0.125, -0.75],
                      [0.625, 0.6495, 0.433]])
"""Goal orientation as printed (4 digits, only nearly orthonormal)."""


def report_poses() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return ``(T_start, T_goal)``, the (4, 4) poses of the report's test (as printed)."""
    T_start = np.eye(4)
    T_start[:3, :3] = REPORT_RI
    T_start[:3, 3] = REPORT_XI
    T_goal = np.eye(4)
    T_goal[:3, :3] = REPORT_RF
    T_goal[:3, 3] = REPORT_XF
    return T_start, T_goal


def report_times() -> NDArray[np.float64]:
    """Return the report's 100 sample times over [0, 20] s."""
    return np.linspace(0.0, REPORT_DURATION, REPORT_SAMPLES)
