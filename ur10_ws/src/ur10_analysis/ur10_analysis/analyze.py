"""The replay-analysis pipeline (ROS-free): bag -> metrics.json, CSV, PNGs, animation, report.

``analyze(bag_dir, out_dir)`` chains :func:`~ur10_analysis.bag_reader.read_bag`,
:func:`~ur10_analysis.metrics.compute_metrics`, the plots, the optional comparison with a
reference CSV, the animation and the report; the ``analyze_bag`` command is a thin CLI on it.
"""

from __future__ import annotations

from collections.abc import Callable
import dataclasses
from dataclasses import dataclass, field
import json
from pathlib import Path
import time

from ur10_analysis.animation import write_animation
from ur10_analysis.bag_reader import BagData, read_bag
from ur10_analysis.compare import compare_series, read_csv, TimeSeries, write_csv
from ur10_analysis.metrics import compute_metrics, Metrics
from ur10_analysis.plots import make_all_plots
from ur10_analysis.report import write_report
from ur10_analysis.run_metrics import RunMetrics
from ur10_analysis.verdict import verdict_lines, verdicts


@dataclass
class AnalysisResult:
    """Files written by :func:`analyze` and the metrics."""

    run: RunMetrics
    metrics_json: Path
    report_md: Path
    report_html: Path
    series_csv: Path | None
    figures: dict[str, Path] = field(default_factory=dict)
    animation: Path | None = None
    seconds: float = 0.0


def bag_time_series(data: BagData, metrics: Metrics) -> TimeSeries | None:
    """The bag's run as a :class:`TimeSeries`: FK of joint_states at their stamps."""
    if data.joint_states is None or metrics.fk is None or len(metrics.fk.t) < 2:
        return None
    return TimeSeries(metrics.fk.t, metrics.fk.p, metrics.fk.R, data.joint_states.q)


def analyze(bag_dir: str | Path, out_dir: str | Path, model: str | None = None,
            animation: bool = True, reference_csv: str | Path | None = None,
            namespace: str = '', progress: Callable[[str], None] | None = None,
            max_frames: int = 100, mp4: bool = False,
            tf_prefix: str | None = None) -> AnalysisResult:
    """Analyze a bag and write every output into ``out_dir`` (created if needed).

    Args:
        bag_dir: rosbag2 bag folder.
        out_dir: output folder.
        model: kinematic preset of the bag's joint angles; None: the one sim_node reported
            in the bag's /diagnostics, else ``'ur'`` (what a real UR driver publishes).
        animation: render the stick-figure animation.
        reference_csv: a CSV of :data:`ur10_analysis.compare.CSV_COLUMNS` to compare with.
        namespace: namespace of the graph in the bag ('' = any).
        progress: called with a short message at each stage.
        max_frames: animation frames.
        mp4: write the animation as MP4 when ffmpeg is on PATH (else GIF).
        tf_prefix: the arm's prefix of its joint names; None: found in the bag.

    Returns:
        An :class:`AnalysisResult`.

    Raises:
        BagReadError: unreadable bag.
        ComparisonError: unusable reference CSV.
    """
    say = progress or (lambda _msg: None)
    start = time.monotonic()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    say(f'reading {bag_dir}')
    data = read_bag(bag_dir, namespace, tf_prefix)
    say('computing metrics')
    metrics = compute_metrics(data, model)
    run = metrics.run
    model = run.model
    say(f"joint angles read in the '{model}' convention")
    series = bag_time_series(data, metrics)
    csv_path = None
    if series is not None:
        csv_path = out / 'series.csv'
        write_csv(series, csv_path)
    if reference_csv is not None:
        if series is None:
            run.warnings.append('no joint_states: nothing to compare')
        else:
            say(f'comparing with {reference_csv}')
            run.comparison = {**compare_series(series, read_csv(reference_csv)),
                              'reference': str(reference_csv)}
    say('plotting')
    figures = make_all_plots(metrics, data, out, model)
    anim_path = None
    if animation and data.joint_states is not None and len(data.joint_states.t_stamp) > 1:
        say('rendering animation')
        anim_path = write_animation(data.joint_states.t_stamp, data.joint_states.q,
                                    out / 'animation.gif', model, metrics.desired,
                                    max_frames=max_frames, use_mp4=mp4)
    # JSON at the edge: the run's schema, and the verdict it gives.
    values = run.to_json()
    values['verdict'] = [dataclasses.asdict(j) for j in verdicts(run)]
    metrics_json = out / 'metrics.json'
    metrics_json.write_text(json.dumps(values, indent=2), encoding='utf-8')
    (out / 'verdict.txt').write_text('\n'.join(verdict_lines(run)) + '\n', encoding='utf-8')
    say('writing report')
    md, page = write_report(run, figures, out, anim_path)
    return AnalysisResult(run, metrics_json, md, page, csv_path, figures, anim_path,
                          time.monotonic() - start)
