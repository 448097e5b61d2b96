"""Verdicts of a run against its criteria: tracking, convergence and the loop's health.

Part of the replay analysis (ROS-free): :func:`verdicts` reads the
:class:`~ur10_analysis.run_metrics.RunMetrics` of :func:`ur10_analysis.metrics.compute_metrics`
(or of a metrics.json, read back with ``RunMetrics.from_json``) and says, criterion by criterion,
whether the run met it, with the measured value and the bound, and (:func:`behind_note`) when
the real-time loop fell behind, by how much and what to do about it. The bounds are the
project's targets for the report's experiment; a lockstep run is judged on tracking and
convergence only (its rate and latency are simulated time, and exact by construction).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

from ur10_analysis.run_metrics import ErrorValues, RunMetrics

MAX_ERROR_MOTION_M = 1e-3
"""Largest position error while the desired pose moves, m."""
MAX_ERROR_MOTION_RAD = 1e-3
"""Largest orientation error |eo| while the desired pose moves, rad."""
FINAL_ERROR_M = 1e-6
"""Position error at the end of the run, m."""
FINAL_ERROR_RAD = 1e-6
"""Orientation error |eo| at the end of the run, rad."""
MIN_RATE_FRACTION = 0.99
"""joint_states rate, as a fraction of the sim's configured rate (its /diagnostics; without
them, of the rate its median interval gives)."""
MIN_ANSWERED = 0.999
"""Share of the joint states answered by exactly one command."""
MAX_LATENCY_P99_MS = 2.0
"""99th percentile of the answer latency, ms (the controller's own measure when recorded)."""


@dataclass(frozen=True)
class Verdict:
    """One criterion: ``passed`` is None when the bag cannot tell (topic missing, lockstep)."""

    criterion: str
    passed: bool | None
    measured: str
    bound: str

    @property
    def word(self) -> str:
        """'PASS', 'FAIL' or 'n/a'."""
        return {True: 'PASS', False: 'FAIL', None: 'n/a'}[self.passed]


@dataclass(frozen=True)
class LoopHealth:
    """The real-time loop's figures (None: not in the bag).

    Attributes:
        rate_hz: joint_states rate on their stamps.
        nominal_hz: the sim's configured rate (its /diagnostics), else the rate of the joint
            states' median interval.
        answered: share of the joint states answered by exactly one command.
        latency_p99_ms: the controller's own answer latency p99 (joint-state stamp to
            command sent, its /diagnostics) when the bag has it, else the recorder's view
            (receipt of the answer).
    """

    rate_hz: float | None
    nominal_hz: float | None
    answered: float | None
    latency_p99_ms: float | None


def loop_health(run: RunMetrics) -> LoopHealth:
    """The loop's figures of a run (see :class:`LoopHealth`)."""
    timing = run.joint_states_timing.stamp if run.joint_states_timing else None
    nominal = run.sim_rate_hz
    if nominal is None and timing is not None and timing.median_interval_ms:
        nominal = 1e3 / timing.median_interval_ms
    answered = run.joint_states_answered
    latency = run.controller_latency_ms.p99 if run.controller_latency_ms else None
    if latency is None and answered is not None:
        latency = answered.latency_ms.p99
    return LoopHealth(timing.rate_hz if timing else None, nominal,
                      answered.exactly_one if answered else None, latency)


def verdicts(run: RunMetrics) -> list[Verdict]:
    """Judge a run's metrics against the criteria (see the module constants).

    Args:
        run: the run's metrics.

    Returns:
        One :class:`Verdict` per criterion: tracking (position, orientation), convergence
        (position, orientation), and for real-time runs the loop's rate, answered share and
        latency.
    """
    out: list[Verdict] = []
    motion = run.tracking_error_fk_motion or run.tracking_error_fk
    final = run.tracking_error_fk

    def check(name: str, x: float | None, bound: float, scale: float, unit: str,
              below: bool = True) -> None:
        if x is None or (isinstance(x, float) and math.isnan(x)):
            out.append(Verdict(name, None, 'not in the bag', _bound(bound, scale, unit, below)))
            return
        ok = x <= bound if below else x >= bound
        out.append(Verdict(name, ok, f'{x * scale:.4g} {unit}'.strip(),
                           _bound(bound, scale, unit, below)))

    check('tracking: position error during the motion',
          _of(motion, 'position_m', 'max'), MAX_ERROR_MOTION_M, 1e3, 'mm')
    check('tracking: orientation error during the motion',
          _of(motion, 'orientation_eo_rad', 'max'), MAX_ERROR_MOTION_RAD, 1e3, 'mrad')
    check('convergence: final position error',
          _of(final, 'position_m', 'final'), FINAL_ERROR_M, 1.0, 'm')
    check('convergence: final orientation error',
          _of(final, 'orientation_eo_rad', 'final'), FINAL_ERROR_RAD, 1.0, 'rad')
    if run.lockstep:
        out.append(Verdict('loop health', None, 'lockstep run: every joint state answered '
                           'in sim time by construction', '-'))
        return out
    h = loop_health(run)
    rate_bound = MIN_RATE_FRACTION * h.nominal_hz if h.nominal_hz else math.nan
    check('loop health: joint_states rate', h.rate_hz, rate_bound, 1.0, 'Hz', below=False)
    check('loop health: joint states answered by exactly one command', h.answered,
          MIN_ANSWERED, 100.0, '%', below=False)
    check('loop health: answer latency p99', h.latency_p99_ms, MAX_LATENCY_P99_MS, 1.0, 'ms')
    return out


def _of(error: ErrorValues | None, kind: str, which: str) -> float | None:
    """``error.<kind>.<which>`` (e.g. position_m.max), None without the error."""
    return None if error is None else getattr(getattr(error, kind), which)


def overall(judged: list[Verdict]) -> str:
    """One line: how many criteria passed, and which failed."""
    failed = [j.criterion for j in judged if j.passed is False]
    known = sum(j.passed is not None for j in judged)
    if not known:
        return 'n/a: the bag holds nothing to judge'
    if failed:
        return f'FAIL: {len(failed)} of {known} criteria not met ({"; ".join(failed)})'
    return f'PASS: all {known} criteria met'


def verdict_lines(run: RunMetrics) -> list[str]:
    """The verdict as text lines: one per criterion, the overall line, the note if any."""
    judged = verdicts(run)
    lines = [f'  {j.word:4s}  {j.criterion}: {j.measured} (bound {j.bound})' for j in judged]
    lines.append(f'verdict: {overall(judged)}')
    note = behind_note(run)
    if note:
        lines.append(note)
    return lines


def _bound(bound: float, scale: float, unit: str, below: bool) -> str:
    if math.isnan(bound):
        return 'n/a'
    return f'{"<=" if below else ">="} {bound * scale:.4g} {unit}'.strip()


def behind_note(run: RunMetrics) -> str | None:
    """A sentence when the real-time loop fell behind (None when it kept up or in lockstep)."""
    if run.lockstep:
        return None
    failed = [v for v in verdicts(run)
              if v.criterion.startswith('loop health') and v.passed is False]
    if not failed:
        return None
    h = loop_health(run)
    parts = []
    if h.answered is not None:
        parts.append(f'{(1.0 - h.answered) * 100:.2f} % of the joint states unanswered')
    if h.rate_hz is not None and h.nominal_hz:
        parts.append(f'joint_states at {h.rate_hz:.1f} Hz of {h.nominal_hz:.0f}')
    if h.latency_p99_ms is not None:
        parts.append(f'answer latency p99 {h.latency_p99_ms:.2f} ms')
    return ('The loop fell behind (' + ', '.join(parts) + '): the machine could not keep the '
            'real-time loop fed, so the tracking figures include scheduling delays. For '
            'exact numbers run ./run_experiment.sh --lockstep (deterministic, equal to the '
            'offline simulation); for real time, stop other work on the machine or keep the '
            'loop composed in one process (the default).')
