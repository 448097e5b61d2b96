"""Verdicts per criterion, and the note when the loop fell behind."""

from __future__ import annotations

import copy
from typing import Any

import pytest

from ur10_analysis import verdict
from ur10_analysis.run_metrics import RunMetrics
from ur10_analysis.verdict import overall, Verdict


# The tests write runs as metrics.json dictionaries: each is read back as the typed metrics
# (RunMetrics.from_json), as a metrics.json of an earlier run would be.
def verdicts(values: dict[str, Any]) -> list[Verdict]:
    return verdict.verdicts(RunMetrics.from_json(values))


def behind_note(values: dict[str, Any]) -> str | None:
    return verdict.behind_note(RunMetrics.from_json(values))


def verdict_lines(values: dict[str, Any]) -> list[str]:
    return verdict.verdict_lines(RunMetrics.from_json(values))


def good_run() -> dict[str, Any]:
    """A metrics dictionary of a real-time run that meets every criterion."""
    return {
        'lockstep': False,
        'tracking_error_fk_motion': {'position_m': {'max': 0.16e-3, 'final': 0.1e-3},
                                     'orientation_eo_rad': {'max': 0.06e-3, 'final': 1e-5}},
        'tracking_error_fk': {'position_m': {'max': 0.16e-3, 'final': 2e-8},
                              'orientation_eo_rad': {'max': 0.06e-3, 'final': 1e-12}},
        'joint_states_timing': {'stamp': {'rate_hz': 499.7, 'median_interval_ms': 2.0}},
        'joint_states_answered': {'exactly_one': 1.0, 'latency_ms': {'p99': 1.4}},
        'controller_latency_ms': {'p99': 0.8},
    }


def by_name(values: dict[str, Any]) -> dict[str, bool | None]:
    return {v.criterion: v.passed for v in verdicts(values)}


def test_a_good_run_passes_every_criterion_and_needs_no_note():
    judged = verdicts(good_run())
    assert len(judged) == 7 and all(v.passed for v in judged)
    assert overall(judged) == 'PASS: all 7 criteria met'
    assert behind_note(good_run()) is None
    assert verdict_lines(good_run())[-1] == 'verdict: PASS: all 7 criteria met'


@pytest.mark.parametrize('path, value, criterion', [
    (('tracking_error_fk_motion', 'position_m', 'max'), 1.2e-3, 'tracking: position'),
    (('tracking_error_fk_motion', 'orientation_eo_rad', 'max'), 2e-3, 'tracking: orientation'),
    (('tracking_error_fk', 'position_m', 'final'), 3e-6, 'convergence: final position'),
    (('tracking_error_fk', 'orientation_eo_rad', 'final'), 2e-6,
     'convergence: final orientation'),
])
def test_each_error_bound_fails_on_its_own(path, value, criterion):
    run = good_run()
    node = run
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    failed = [name for name, ok in by_name(run).items() if ok is False]
    assert len(failed) == 1 and failed[0].startswith(criterion), failed
    assert behind_note(run) is None  # the loop kept up: no note about it


def test_a_loop_that_fell_behind_fails_and_says_by_how_much_and_what_to_do():
    run = good_run()
    run['joint_states_timing']['stamp']['rate_hz'] = 342.0
    run['joint_states_answered']['exactly_one'] = 0.64
    run['controller_latency_ms']['p99'] = 23.0
    names = by_name(run)
    assert names['loop health: joint_states rate'] is False
    assert names['loop health: joint states answered by exactly one command'] is False
    assert names['loop health: answer latency p99'] is False
    note = behind_note(run)
    assert note is not None
    assert '36.00 % of the joint states unanswered' in note
    assert '342.0 Hz of 500' in note and '23.00 ms' in note and '--lockstep' in note
    assert overall(verdicts(run)).startswith('FAIL: 3 of 7')


def test_the_rate_is_judged_against_the_sims_configured_rate():
    run = good_run()
    run['joint_states_timing']['stamp'].update(rate_hz=400.0, median_interval_ms=2.5)
    # Steadily slow: its own median interval would call 400 Hz nominal.
    assert by_name(run)['loop health: joint_states rate'] is True
    run['sim_rate_hz'] = 500.0
    assert by_name(run)['loop health: joint_states rate'] is False
    assert 'of 500' in behind_note(run)


def test_the_recorder_latency_is_used_without_the_controllers_own():
    run = good_run()
    del run['controller_latency_ms']
    run['joint_states_answered']['latency_ms']['p99'] = 5.0
    assert by_name(run)['loop health: answer latency p99'] is False


def test_lockstep_is_judged_on_tracking_and_convergence_only():
    run = good_run()
    run['lockstep'] = True
    run['joint_states_answered']['latency_ms']['p99'] = 900.0  # sim time: meaningless
    judged = verdicts(run)
    assert [v.passed for v in judged] == [True, True, True, True, None]
    assert behind_note(run) is None


def test_missing_topics_are_not_a_pass():
    judged = verdicts({'lockstep': False})
    assert all(v.passed is None for v in judged)
    assert all(v.measured == 'not in the bag' for v in judged)
    assert overall(judged) == 'n/a: the bag holds nothing to judge'
    run = copy.deepcopy(good_run())
    del run['tracking_error_fk_motion']  # falls back to the whole run's maximum
    assert by_name(run)['tracking: position error during the motion'] is True
