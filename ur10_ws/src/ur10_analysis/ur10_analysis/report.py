"""One page putting the numbers and the figures of a run together: report.md and report.html.

Last stage of the replay analysis (ROS-free): takes the run's
:class:`~ur10_analysis.run_metrics.RunMetrics` and the figure files and writes a Markdown
page and the same content as a standalone HTML page (figures referenced by relative path,
next to the page).
"""

from __future__ import annotations

from collections.abc import Sequence
import html
from pathlib import Path
from typing import Any

from ur10_analysis.run_metrics import ErrorValues, Percentiles, RunMetrics
from ur10_analysis.verdict import behind_note, overall, verdicts

Row = tuple[str, str]


def percentiles_ms(stats: Percentiles, fmt: Any) -> str:
    """``'p50 / p99 / max ms'`` of a latency summary (ms), each value written by ``fmt``."""
    return f'{fmt(stats.p50)} / {fmt(stats.p99)} / {fmt(stats.max)} ms'


def _fmt(x: Any, unit: str = '', scale: float = 1.0, digits: int = 4) -> str:
    if x is None:
        return 'n/a'
    if isinstance(x, float):
        return f'{x * scale:.{digits}g}{(" " + unit) if unit else ""}'
    return f'{x}{(" " + unit) if unit else ""}'


def summary_rows(v: RunMetrics) -> list[Row]:
    """The key numbers of a run as (label, value) rows."""
    rows: list[Row] = [('bag', v.bag), ('model preset', v.model),
                       ('duration', _fmt(v.duration_s, 's'))]
    if v.tf_prefix:
        rows.insert(2, ('tf_prefix', v.tf_prefix))
    errors: tuple[tuple[ErrorValues | None, str], ...] = (
        (v.tracking_error_fk, 'tracking error (desired at the joint-state stamps vs FK)'),
        (v.tracking_error, "controller's view (controller_state topic)"))
    for err, label in errors:
        if err:
            rows.append((f'{label}: source', err.source))
            for q in ('final', 'max', 'rms'):
                rows.append((f'{label}: position {q}',
                             _fmt(getattr(err.position_m, q), 'mm', 1e3)))
            for q in ('final', 'max', 'rms'):
                rows.append((f'{label}: orientation |eo| {q}',
                             _fmt(getattr(err.orientation_eo_rad, q), 'mrad', 1e3)))
            if err.orientation_angle_rad is not None:
                rows.append((f'{label}: orientation angle max',
                             _fmt(err.orientation_angle_rad.max, 'mrad', 1e3)))
    if v.tcp_pose_vs_fk:
        rows.append(('tcp_pose vs FK: max position difference',
                     _fmt(v.tcp_pose_vs_fk.position_max_m, 'mm', 1e3)))
    rows.append(('max joint speed',
                 _fmt(v.joint_velocity.max_abs_rad_s if v.joint_velocity else None, 'rad/s')))
    if v.saturation:
        rows.append(('time with a joint at its speed limit',
                     _fmt(v.saturation.time_saturated_s, 's')))
    if v.sigma_min:
        rows.append(('smallest singular value of J',
                     f'{_fmt(v.sigma_min.min)} at t = {_fmt(v.sigma_min.t_s, "s")}'))
    timing = v.joint_states_timing.stamp if v.joint_states_timing else None
    if timing:
        rows.append(('joint_states rate', _fmt(timing.rate_hz, 'Hz')))
        rows.append(('joint_states jitter (std / p99)',
                     f'{_fmt(timing.jitter_std_ms, "ms")} / {_fmt(timing.jitter_p99_ms, "ms")}'))
    if v.controller_latency_ms:
        rows.append(("controller's own answer latency p50 / p99 / max (stamp to command sent)",
                     percentiles_ms(v.controller_latency_ms, _fmt)))
    if v.command_latency_ms:
        rows.append(('command latency p50 / p99 / max',
                     percentiles_ms(v.command_latency_ms, _fmt)))
    ans, cpj = v.joint_states_answered, v.command_per_joint_state
    if ans:
        rows.append(('joint_states answered by exactly one command (stamp-matched)',
                     f"{_fmt(ans.exactly_one * 100.0, '%')} of {ans.joint_states} "
                     f'({ans.missing} missing)'))
        rows.append(('answer latency p50 / p99 / max', percentiles_ms(ans.latency_ms, _fmt)))
    elif cpj:
        rows.append(('one command per joint_states interval (log times)',
                     _fmt(cpj.exactly_one * 100.0, '%')))
    cmp_ = v.comparison
    if cmp_:
        rows.append(('vs reference: position max / rms',
                     f"{_fmt(cmp_['position_m']['max'], 'mm', 1e3)} / "
                     f"{_fmt(cmp_['position_m']['rms'], 'mm', 1e3)}"))
        rows.append(('vs reference: orientation max',
                     _fmt(cmp_['orientation_rad']['max'], 'mrad', 1e3)))
        rows.append(('vs reference: joints max', _fmt(cmp_['joints_rad']['max'], 'rad')))
    return rows


SEGMENT_HEADER = ('#', 'primitive', 'span', 'max position error', 'rms position error',
                  'max orientation error', 'peak TCP speed', 'limit', 'stretched')
"""Columns of the per-primitive table of a recorded motion program."""


def segment_rows(v: RunMetrics) -> list[tuple[str, ...]]:
    """Per primitive of the recorded program: its span, errors and TCP speed against limit."""
    rows: list[tuple[str, ...]] = []
    for p in v.program.primitives if v.program else []:
        stretch = p.get('stretch')
        rows.append((str(p['index']), p['label'], f"{_fmt(p['t_start_s'], 's', digits=3)} - "
                     f"{_fmt(p['t_end_s'], 's', digits=3)}",
                     _fmt(p['position_max_m'], 'mm', 1e3), _fmt(p['position_rms_m'], 'mm', 1e3),
                     _fmt(p['orientation_max_rad'], 'mrad', 1e3),
                     _fmt(p.get('peak_tcp_speed_m_s'), 'm/s'),
                     _fmt(p.get('linear_speed_limit_m_s'), 'm/s'),
                     '-' if stretch is None else f'{stretch:.2f}x'))
    return rows


GOAL_HEADER = ('goal', 'result', 'came at', 'ended at', 'motions', 'final position error',
               'final orientation error', 'message')
"""Columns of the table of execute_motion goals."""


def goal_rows(v: RunMetrics) -> list[tuple[str, ...]]:
    """Per execute_motion goal of the run: id, result, times, final errors, message."""
    return [(g['id'][:8], g['code'], _fmt(g['accepted_s'], 's', digits=3),
             _fmt(g['end_s'], 's', digits=3), str(g['motions']),
             _fmt(g.get('final_position_error_m'), 'mm', 1e3),
             _fmt(g.get('final_orientation_error_rad'), 'mrad', 1e3), g['message'])
            for g in v.goals or []]


def topic_rows(v: RunMetrics) -> list[tuple[str, ...]]:
    """Per-topic rows: name, type, count, rate, largest gap, gap / median."""
    return [(t.name, t.type, str(t.count), _fmt(t.rate_hz, 'Hz'), _fmt(t.largest_gap_ms, 'ms'),
             _fmt(t.gap_over_median)) for t in v.topics.values()]


HEADLINE_FIGURES = ('position_error', 'orientation_error', 'path_3d', 'tcp_speed',
                    'latency_histogram', 'joint_velocities')
"""The figures shown right after the verdict, the first five of these that the run has."""

VERDICT_COLOURS = {'PASS': '#c6efce', 'FAIL': '#ffc7ce'}
"""Background of a verdict cell in report.html ('n/a' stays white)."""


def write_report(values: RunMetrics, figures: dict[str, Path], out_dir: Path,
                 animation: Path | None = None) -> tuple[Path, Path]:
    """Write ``report.md`` and ``report.html`` into ``out_dir``.

    The page opens with what a reader looks for first: the verdict table (one row per
    criterion, PASS / FAIL coloured in the HTML page), then five headline figures
    (:data:`HEADLINE_FIGURES`), then the summary numbers, the per-primitive and per-goal
    tables, the topics and the other figures.

    Args:
        values: the run's metrics.
        figures: figure name -> PNG path (inside ``out_dir``).
        out_dir: destination folder.
        animation: the GIF / MP4, if any.

    Returns:
        ``(report_md, report_html)``.
    """
    rows = summary_rows(values)
    topics = topic_rows(values)
    header = ('topic', 'type', 'messages', 'rate', 'largest gap', 'gap / median')
    rel = {k: p.name for k, p in figures.items()}
    headline = [k for k in HEADLINE_FIGURES if k in rel][:5]
    others = [k for k in rel if k not in headline]
    judged = verdicts(values)
    note = behind_note(values)
    segments = segment_rows(values)
    goals = goal_rows(values)

    def cell(text: str) -> str:
        return text.replace('|', '\\|')  # a bare pipe would split the Markdown cell

    def md_table(head: Sequence[str], body: Sequence[Sequence[str]]) -> list[str]:
        return (['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
                + ['| ' + ' | '.join(cell(c) for c in r) + ' |' for r in body])

    def md_figures(names: Sequence[str]) -> list[str]:
        out: list[str] = []
        for name in names:
            out += [f'### {name.replace("_", " ")}', '', f'![{name}]({rel[name]})', '']
        return out

    verdict_rows = [(j.criterion, j.word, j.measured, j.bound) for j in judged]
    md = ['# UR10 run report', '', f'Bag: `{values.bag}`', '',
          f'**{overall(judged)}**', '', '## Verdict', '']
    md += md_table(('criterion', 'result', 'measured', 'bound'),
                   [(c, f'**{w}**', m, b) for c, w, m, b in verdict_rows])
    if note:
        md += ['', f'> {note}']
    md += ['', '## Headline figures', ''] + md_figures(headline)
    md += ['## Summary', ''] + md_table(('metric', 'value'), rows)
    if segments:
        md += ['', '## Motion program: errors per primitive (vs FK of joint_states)', '']
        md += md_table(SEGMENT_HEADER, segments)
    if goals:
        md += ['', '## Goals (execute_motion)', ''] + md_table(GOAL_HEADER, goals)
    md += ['', '## Topics', ''] + md_table(header, topics)
    for w in values.warnings:
        md.append(f'\n> warning: {w}')
    md += ['', '## More figures', ''] + md_figures(others)
    if animation is not None:
        md += ['### animation', '', f'![animation]({animation.name})', '']
    md += ['Definitions: see `metrics.json` and the ur10_analysis.metrics module docstring '
           '(latency = command log time - header stamp of the latest joint_states logged '
           'before it; Euler angles: R = Rz(yaw) Ry(pitch) Rx(roll)).', '']
    md_path = out_dir / 'report.md'
    md_path.write_text('\n'.join(md), encoding='utf-8')

    def table(head: Sequence[str], body: Sequence[Sequence[str]],
              colour_column: int | None = None) -> str:
        th = ''.join(f'<th>{html.escape(h)}</th>' for h in head)

        def td(k: int, c: str) -> str:
            colour = VERDICT_COLOURS.get(c) if k == colour_column else None
            style = f' style="background:{colour};font-weight:bold"' if colour else ''
            return f'<td{style}>{html.escape(c)}</td>'
        trs = ''.join('<tr>' + ''.join(td(k, c) for k, c in enumerate(r)) + '</tr>'
                      for r in body)
        return f'<table><tr>{th}</tr>{trs}</table>'

    def imgs(names: Sequence[str]) -> str:
        return ''.join(f'<h3>{html.escape(n.replace("_", " "))}</h3>'
                       f'<img src="{html.escape(rel[n])}">' for n in names)

    anim = ''
    if animation is not None:
        anim = (f'<h3>animation</h3><video controls src="{animation.name}"></video>'
                if animation.suffix == '.mp4' else
                f'<h3>animation</h3><img src="{animation.name}">')
    warn = ''.join(f'<p><b>warning:</b> {html.escape(w)}</p>'
                   for w in values.warnings)
    note_html = f'<p><b>{html.escape(note)}</b></p>' if note else ''
    word = overall(judged).split(':', 1)[0]
    headline_colour = VERDICT_COLOURS.get(word, '#eeeeee')
    page = ('<!DOCTYPE html><html><head><meta charset="utf-8"><title>UR10 run report</title>'
            '<style>body{font-family:sans-serif;max-width:900px;margin:auto}'
            'table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:2px 6px}'
            'img{max-width:100%}</style></head><body><h1>UR10 run report</h1>'
            f'<p>Bag: <code>{html.escape(values.bag)}</code></p>'
            f'<p style="background:{headline_colour};padding:6px"><b>'
            f'{html.escape(overall(judged))}</b></p>'
            f'<h2>Verdict</h2>'
            f'{table(("criterion", "result", "measured", "bound"), verdict_rows, 1)}'
            f'{note_html}<h2>Headline figures</h2>{imgs(headline)}'
            f'<h2>Summary</h2>{table(("metric", "value"), rows)}'
            + (f'<h2>Motion program: errors per primitive</h2>'
               f'{table(SEGMENT_HEADER, segments)}' if segments else '')
            + (f'<h2>Goals (execute_motion)</h2>{table(GOAL_HEADER, goals)}' if goals else '')
            + f'<h2>Topics</h2>{table(header, topics)}{warn}'
            f'<h2>More figures</h2>{imgs(others)}{anim}</body></html>')
    html_path = out_dir / 'report.html'
    html_path.write_text(page, encoding='utf-8')
    return md_path, html_path
