"""What the per-call benchmarks share: batch statistics, the machine record, table, JSON.

Imported by bench_kinematics.py, bench_controller.py, bench_planner.py and bench_budget.py
as ``bench_common`` (benchmarks/,
the folder of the script run, is on sys.path).
"""

from __future__ import annotations

from collections.abc import Mapping
import json
import os
from pathlib import Path
import platform
import statistics
import time
from typing import Any

import numpy as np


def batch_stats_us(samples: list[float]) -> dict[str, float]:
    """Median, p10 and p90 (us) of per-call times, one sample per batch of calls."""
    s = sorted(samples)
    return {'median_us': statistics.median(s), 'p10_us': s[len(s) // 10],
            'p90_us': s[(9 * len(s)) // 10]}


def environment(quick: bool) -> dict[str, Any]:
    """The machine and the moment of a run: versions, cores, OPENBLAS_CORETYPE, load."""
    return {
        'numpy': np.__version__, 'python': platform.python_version(),
        'machine': platform.machine(), 'cpu_count': os.cpu_count(),
        'OPENBLAS_CORETYPE_set': 'OPENBLAS_CORETYPE' in os.environ,
        'OPENBLAS_CORETYPE': os.environ.get('OPENBLAS_CORETYPE'),
        'load_average_1_5_15min': list(os.getloadavg()),
        'quick': quick, 'time': time.strftime('%Y-%m-%dT%H:%M:%S%z'),
    }


def print_table(title: str, results: Mapping[str, Mapping[str, Any]], decimals: int) -> None:
    """Print one row per benchmark: median, p10 and p90 in us with ``decimals`` decimals."""
    print(f'{title:42s} {"median":>10s} {"p10":>10s} {"p90":>10s}')
    for name, r in results.items():
        print(f'{name:42s}', *(f'{r[key]:8.{decimals}f}us'
                               for key in ('median_us', 'p10_us', 'p90_us')))


def write_results(path: Path, payload: Mapping[str, Any]) -> None:
    """Write ``payload`` as indented JSON to ``path`` (folders created) and say so."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=2) + '\n')
    print(f'wrote {path}')


def yardstick_us() -> float:
    """Median time (us) of forward_kinematics_and_jacobian for one configuration."""
    from ur10_kinematics import forward_kinematics_and_jacobian

    q = np.array([0.3, -0.8, 1.2, -0.5, 1.0, 0.2])
    for _ in range(2000):
        forward_kinematics_and_jacobian(q)
    rounds = []
    for _ in range(15):
        t0 = time.perf_counter()
        for _ in range(2000):
            forward_kinematics_and_jacobian(q)
        rounds.append((time.perf_counter() - t0) / 2000 * 1e6)
    return statistics.median(rounds)
