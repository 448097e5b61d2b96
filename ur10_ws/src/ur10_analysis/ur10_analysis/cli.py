"""Command-line tools: ``analyze_bag`` (replay analysis) and ``salvage_bag`` (killed bags).

Thin argparse shells over :func:`ur10_analysis.analyze.analyze` and
:func:`ur10_analysis.salvage.salvage_bag`; ROS-free.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ur10_analysis.errors import AnalysisError
from ur10_analysis.report import percentiles_ms


def _num(x: Any, scale: float = 1.0, unit: str = '') -> str:
    if x is None:
        return 'n/a'
    return f'{x * scale:.4g}{unit}'


def analyze_main(argv: list[str] | None = None) -> int:
    """Run ``analyze_bag``: metrics.json, series.csv, PNGs, animation, report.

    Usage: ``analyze_bag BAG_DIR --output-dir DIR [--model report|ur] [--no-animation]
    [--reference-csv FILE] [--namespace NS] [--tf-prefix P]``; returns the exit code (1 on
    an unreadable bag or CSV).
    """
    parser = argparse.ArgumentParser(
        prog='analyze_bag', description='Analyze a UR10 bag: metrics, plots, report.')
    parser.add_argument('bag', help='rosbag2 bag folder')
    parser.add_argument('--output-dir', '-o', required=True, help='folder for the outputs')
    parser.add_argument('--model', choices=('report', 'ur'), default=None,
                        help='kinematic preset of the joint angles in the bag (default: the '
                        "one sim_node reported in the bag's /diagnostics, else ur)")
    parser.add_argument('--no-animation', action='store_true', help='skip the animation')
    parser.add_argument('--mp4', action='store_true',
                        help='animation as MP4 when ffmpeg is on PATH (default GIF)')
    parser.add_argument('--reference-csv', help='CSV (t,x,y,z,qx,qy,qz,qw,q1..q6) to compare')
    parser.add_argument('--namespace', default='', help="graph namespace in the bag ('/ns')")
    parser.add_argument('--tf-prefix', default=None,
                        help="the arm's tf_prefix of its joint names ('arm1_'; default: found "
                        "from the joint names in the bag, else its nodes' /diagnostics)")
    args = parser.parse_args(argv)
    from ur10_analysis.analyze import analyze
    try:
        res = analyze(args.bag, args.output_dir, args.model, not args.no_animation,
                      args.reference_csv, args.namespace,
                      progress=lambda m: print(f'[analyze_bag] {m}', file=sys.stderr,
                                               flush=True),
                      mp4=args.mp4, tf_prefix=args.tf_prefix)
    except AnalysisError as err:
        print(f'analyze_bag: error: {err}', file=sys.stderr)
        return 1
    v = res.run
    for error in (v.tracking_error_fk, v.tracking_error):
        if error:
            print(f'tracking error ({error.source}): position final '
                  f"{_num(error.position_m.final, 1e3, ' mm')}, max "
                  f"{_num(error.position_m.max, 1e3, ' mm')}; orientation |eo| final "
                  f"{_num(error.orientation_eo_rad.final, 1e3, ' mrad')}, max "
                  f"{_num(error.orientation_eo_rad.max, 1e3, ' mrad')}")
    ans, lockstep = v.joint_states_answered, v.lockstep
    if ans:
        latency = ('' if lockstep else
                   f'; answer latency p50 / p99 / max {percentiles_ms(ans.latency_ms, _num)}')
        print(f'joint_states answered by exactly one command: {ans.exactly_one * 100:.2f} % '
              f'of {ans.joint_states} ({ans.missing} missing){latency}')
    if v.controller_latency_ms and not lockstep:
        print("controller's own answer latency (stamp to command sent) p50 / p99 / max: "
              f'{percentiles_ms(v.controller_latency_ms, _num)}')
    timing = v.joint_states_timing.stamp if v.joint_states_timing else None
    if timing:
        print(f"joint_states: {_num(timing.rate_hz, 1, ' Hz')}, jitter std "
              f"{_num(timing.jitter_std_ms, 1, ' ms')}")
    if v.command_latency_ms and not lockstep:
        print(f'command latency p50 / p99 / max: {percentiles_ms(v.command_latency_ms, _num)}')
    if lockstep:
        print('lockstep run: latencies are in sim time and not shown')
    if v.comparison:
        c = v.comparison
        print(f"vs reference: position max {_num(c['position_m']['max'], 1e3, ' mm')}, "
              f"orientation max {_num(c['orientation_rad']['max'], 1e3, ' mrad')}")
    for w in v.warnings:
        print(f'warning: {w}')
    print(f'wrote {res.metrics_json}, {res.report_md}, {res.report_html}, '
          f'{len(res.figures)} figures'
          + (f', {res.animation}' if res.animation else '') + f' ({res.seconds:.1f} s)')
    from ur10_analysis.verdict import verdict_lines
    print('criteria:')
    print('\n'.join(verdict_lines(v)))
    return 0


def salvage_main(argv: list[str] | None = None) -> int:
    """``salvage_bag BAG [--output OUT]``: rewrite a killed recording as a valid bag."""
    parser = argparse.ArgumentParser(
        prog='salvage_bag',
        description='Recover the readable messages of a bag whose recorder was killed '
                    '(no metadata.yaml, truncated MCAP) into a new, valid bag.')
    parser.add_argument('bag', help='damaged bag folder (or one .mcap file)')
    parser.add_argument('--output', '-o', help='new bag folder (default <bag>_salvaged)')
    args = parser.parse_args(argv)
    from ur10_analysis.salvage import salvage_bag
    try:
        rep = salvage_bag(args.bag, args.output)
    except AnalysisError as err:
        print(f'salvage_bag: error: {err}', file=sys.stderr)
        return 1
    total = sum(rep.counts.values())
    span = (rep.last_ns - rep.first_ns) * 1e-9 if total else 0.0
    print(f'salvaged {total} messages ({span:.2f} s) into {rep.output}; source '
          f'{"intact" if rep.source_complete else "truncated"}, {rep.bytes_lost} bytes '
          'unreadable')
    for topic, count in sorted(rep.counts.items()):
        print(f'  {topic}: {count}')
    return 0


if __name__ == '__main__':
    sys.exit(analyze_main())
