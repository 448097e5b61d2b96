"""Metrics of a recorded run (ROS-free): tracking errors, joint speeds, singularity, timing.

Second stage of the replay analysis: :func:`compute_metrics` takes the :class:`BagData` of
:func:`ur10_analysis.bag_reader.read_bag` and returns the derived time series (for the plots)
and the run's numbers, a :class:`ur10_analysis.run_metrics.RunMetrics` (written as
``metrics.json``). Definitions:

* actual pose: ``tcp_pose`` when recorded, else forward kinematics of ``joint_states`` with
  the model preset (the ground truth; both are reported, with their mutual difference);
* tracking error: controller_node's own ep (m) and eo (rad), from its ``controller_state``
  topic, when recorded; otherwise desired_pose (interpolated at the actual poses' stamps,
  held after its last sample) against the actual pose. The error against FK(joint_states)
  is always given.
  Orientation error = Siciliano's ``|eo|`` and the angle of ``R_act^T R_des`` (rad);
* saturation: a command with some ``|q_dot_i| >= qd_max_i`` of the model; each command lasts
  until the next one (the last one a median interval);
* command latency: commands carry no stamp, so latency = bag log time of the command minus the
  header stamp of the latest joint_states logged before it (needs the publisher and the
  recorder on one clock: both wall time, or both /clock);
* gaps: per topic, the largest interval between consecutive log times against the median.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ur10_analysis.bag_reader import BagData, PoseSeries
from ur10_analysis.program_timing import (
    primitive_errors,
    recorded_goals,
    recorded_plan,
    RecordedPlan,
    tcp_speed,
)
from ur10_analysis.run_metrics import (
    CommandsPerJointState,
    ErrorValues,
    Intervals,
    JointStatesAnswered,
    JointStatesTiming,
    JointVelocity,
    Motion,
    Percentiles,
    Program,
    RunMetrics,
    Saturation,
    SigmaMin,
    Stats,
    TcpPoseVsFk,
    TopicStats,
)
from ur10_analysis.so3 import interpolate_poses, relative_angle
from ur10_kinematics import forward_kinematics_and_jacobian, get_model, orientation_error
from ur10_ros.topics import status_node_name

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ErrorSeries:
    """A tracking-error time series.

    Attributes:
        t: s (since the bag's t0).
        ep: (N, 3) position error ``p_des - p_act``, m, base axes.
        eo: (N, 3) Siciliano orientation error, rad, base axes.
        angle: (N,) rotation angle of ``R_act^T R_des``, rad (NaN when unknown, e.g. from the
            controller_state topic).
        source: where it comes from.
    """

    t: Array
    ep: Array
    eo: Array
    angle: Array
    source: str

    @property
    def position_norm(self) -> Array:
        """|ep|, m."""
        out: Array = np.linalg.norm(self.ep, axis=1)
        return out

    @property
    def orientation_norm(self) -> Array:
        """|eo|, rad."""
        out: Array = np.linalg.norm(self.eo, axis=1)
        return out


@dataclass(frozen=True)
class PoseTrack:
    """Poses at times ``t``: ``p`` (N, 3) m, ``R`` (N, 3, 3), base frame."""

    t: Array
    p: Array
    R: Array
    source: str


def _no_samples() -> Array:
    return np.zeros(0)


@dataclass
class Metrics:
    """Output of :func:`compute_metrics`: the run's numbers and the derived series.

    Times are s since the bag's t0; poses and errors are in the base frame (m, rad). A pose
    track or error is None when its topics are missing; an array series is then empty.

    Attributes:
        run: the numbers (:class:`RunMetrics`, written as metrics.json).
        desired: desired_pose.
        actual: tcp_pose when recorded, else ``fk`` (the same object).
        fk: forward kinematics of joint_states at its stamps.
        sigma_min: (N,) smallest singular value of the geometric Jacobian at ``fk``'s times.
        error: the tracking error reported: controller_state's ep and eo when recorded, else
            ``error_computed``.
        error_computed: desired against actual, computed here.
        error_fk: desired against ``fk`` (``error_computed`` when actual is fk).
        latency: (M,) command latency, s: command log time - header stamp of the latest
            joint_states logged before it.
        plan: the planner's timing table of the plan in force at the end (None: not in the
            bag's /diagnostics).
    """

    run: RunMetrics
    desired: PoseTrack | None = None
    actual: PoseTrack | None = None
    fk: PoseTrack | None = None
    sigma_min: Array = field(default_factory=_no_samples)
    error: ErrorSeries | None = None
    error_computed: ErrorSeries | None = None
    error_fk: ErrorSeries | None = None
    latency: Array = field(default_factory=_no_samples)
    plan: RecordedPlan | None = None

    @property
    def values(self) -> dict[str, Any]:
        """The metrics.json dictionary of :attr:`run`."""
        return self.run.to_json()


def _stats(x: Array) -> Stats:
    """Final / max / RMS of a non-negative series (NaN-free part)."""
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return Stats()
    return Stats(float(x[-1]), float(np.max(x)), float(np.sqrt(np.mean(x * x))))


def error_between(desired: PoseTrack, actual: PoseTrack, source: str) -> ErrorSeries | None:
    """Tracking error of ``actual`` against ``desired`` resampled at the actual's times.

    Args:
        desired: the desired poses (times increasing).
        actual: the actual poses.
        source: label of the result.

    Returns:
        The error at the actual's times from the first desired sample on; None when empty.
    """
    if len(desired.t) == 0 or len(actual.t) == 0:
        return None
    p_des, R_des, valid = interpolate_poses(desired.t, desired.p, desired.R, actual.t)
    if not np.any(valid):
        return None
    p_act, R_act = actual.p[valid], actual.R[valid]
    return ErrorSeries(actual.t[valid], p_des[valid] - p_act,
                       orientation_error(R_des[valid], R_act),
                       relative_angle(R_act, R_des[valid]), source)


def _error_values(err: ErrorSeries | None) -> ErrorValues | None:
    if err is None:
        return None
    return ErrorValues(err.source, int(len(err.t)), _stats(err.position_norm),
                       _stats(err.orientation_norm),
                       _stats(err.angle) if np.any(np.isfinite(err.angle)) else None)


def _intervals(t: Array) -> Intervals | None:
    if len(t) < 3:
        return None
    dt = np.diff(t)
    med = float(np.median(dt))
    dev = np.abs(dt - med)
    return Intervals(float((len(t) - 1) / (t[-1] - t[0])) if t[-1] > t[0] else float('nan'),
                     med * 1e3, float(np.std(dt)) * 1e3, float(np.percentile(dev, 99)) * 1e3,
                     float(np.max(dt)) * 1e3)


def _pose_track(series: PoseSeries, source: str) -> PoseTrack:
    order = np.argsort(series.t_stamp, kind='stable')
    return PoseTrack(series.t_stamp[order], series.p[order], series.R[order], source)


def reported_models(data: BagData) -> dict[str, str]:
    """The model preset (joint convention) each node reported in the bag's /diagnostics.

    Returns:
        Node name (``'sim_node'``, ``'controller_node'``, ``'planner_node'``) -> the last
        ``model`` value it reported; nodes that reported none are left out.
    """
    models: dict[str, str] = {}
    for status in data.diagnostics:
        value = status.values.get('model')
        if value:
            models[status_node_name(status.name)] = str(value).strip("'")
    return models


def compute_metrics(data: BagData, model: str | None = None) -> Metrics:
    """Compute every metric of a recorded run.

    Args:
        data: the bag's series.
        model: kinematic preset of the joint angles in the bag (``'report'`` or ``'ur'``);
            None: the one sim_node reported in the bag's /diagnostics, else ``'ur'`` (what a
            real UR driver publishes). A node that reported another one is named in
            ``warnings``: poses computed from the angles are then wrong.

    Returns:
        A :class:`Metrics`; its ``run`` has every section of :class:`RunMetrics` that the
        bag's topics give.

    Raises:
        UnknownModelError: unknown preset.
    """
    models = reported_models(data)
    dh = get_model(models.get('sim_node', 'ur') if model is None else model)
    v = RunMetrics(str(data.path), dh.name, models, data.tf_prefix, data.duration,
                   list(data.warnings))
    disagree = {node: m for node, m in models.items() if m != dh.name}
    if disagree:
        v.warnings.append(
            f"the joint angles are read in the '{dh.name}' convention, but "
            + ', '.join(f"{node} reported '{m}'" for node, m in sorted(disagree.items()))
            + ': poses computed from them are wrong; give every node the same model')
    m = Metrics(run=v)
    js = data.joint_states
    if js is not None and len(js.t_log):
        T, J = forward_kinematics_and_jacobian(js.q, dh)
        T = T.reshape(-1, 4, 4)
        m.fk = PoseTrack(js.t_stamp, T[:, :3, 3], T[:, :3, :3], f'FK(joint_states, {dh.name})')
        sv = np.linalg.svd(J.reshape(-1, 6, 6), compute_uv=False)
        sigma: Array = np.asarray(sv[:, -1], dtype=np.float64)
        m.sigma_min = sigma
        k = int(np.argmin(sigma))
        v.sigma_min = SigmaMin(float(sigma[k]), float(js.t_stamp[k]), float(sigma[-1]))
        v.joint_states_timing = JointStatesTiming(int(len(js.t_log)), _intervals(js.t_stamp),
                                                  _intervals(js.t_log))
    if data.desired_pose is not None:
        m.desired = _pose_track(data.desired_pose, 'desired_pose')
    if data.tcp_pose is not None:
        m.actual = _pose_track(data.tcp_pose, 'tcp_pose')
    elif m.fk is not None:
        m.actual = m.fk
    if m.fk is not None and data.tcp_pose is not None:
        p_fk, R_fk, ok = interpolate_poses(m.fk.t, m.fk.p, m.fk.R, m.actual.t)  # type: ignore
        if np.any(ok):
            assert m.actual is not None
            dp = np.linalg.norm(p_fk[ok] - m.actual.p[ok], axis=1)
            da = relative_angle(m.actual.R[ok], R_fk[ok])
            v.tcp_pose_vs_fk = TcpPoseVsFk(float(np.max(dp)), float(np.max(da)))
    if m.desired is not None and m.actual is not None:
        m.error_computed = error_between(m.desired, m.actual,
                                         f'desired_pose vs {m.actual.source}')
        if m.fk is not None and m.actual is not m.fk:
            m.error_fk = error_between(m.desired, m.fk, f'desired_pose vs {m.fk.source}')
        else:
            m.error_fk = m.error_computed
    m.error = m.error_computed
    if data.tracking_error is not None and len(data.tracking_error.t_stamp):
        te = data.tracking_error
        order = np.argsort(te.t_stamp, kind='stable')
        m.error = ErrorSeries(te.t_stamp[order], te.linear[order], te.angular[order],
                              np.full(len(order), np.nan), 'controller_state topic')
        v.tracking_error_computed = _error_values(m.error_computed)
    v.tracking_error = _error_values(m.error)
    v.tracking_error_fk = _error_values(m.error_fk)
    span = motion_span(data)
    if span is not None:
        v.motion = Motion(span[0], span[1], 'first to last desired_twist sample that is not zero')
        if m.error_fk is not None:
            e = m.error_fk
            sel = (e.t >= span[0]) & (e.t <= span[1])
            if np.any(sel):
                v.tracking_error_fk_motion = _error_values(ErrorSeries(
                    e.t[sel], e.ep[sel], e.eo[sel], e.angle[sel], f'{e.source}, during motion'))
    _joint_speed_metrics(data, dh.velocity_limits, v)
    _diagnostic_metrics(data, v)
    m.plan = recorded_plan(data)
    if m.plan is not None:
        v.program = _program_values(m)
    v.goals = recorded_goals(data) or None
    m.latency = _latency_metrics(data, v)
    v.topics = _topic_metrics(data)
    return m


def _program_values(m: Metrics) -> Program:
    """The recorded plan's primitives with the tracking error (vs FK) and TCP speed in each."""
    assert m.plan is not None
    blends = [{'after': b.after, 't_start_s': b.t_start, 't_end_s': b.t_end,
               'waypoint_m': list(b.waypoint), 'radius_m': b.radius} for b in m.plan.blends]
    primitives: list[dict[str, Any]] = []
    if m.error_fk is not None:
        t_v, v_act = tcp_speed(m.fk.t, m.fk.p) if m.fk is not None else (None, None)
        e = m.error_fk
        primitives = primitive_errors(m.plan, e.t, e.ep, e.eo, t_v, v_act)
    return Program(m.plan.source, primitives, blends)


def _diagnostic_metrics(data: BagData, v: RunMetrics) -> None:
    """From /diagnostics: lockstep or not, the sim's rate, the controller's own latency."""
    sim = [d for d in data.diagnostics if status_node_name(d.name) == 'sim_node']
    v.lockstep = any('lockstep_sim_time_s' in d.values for d in sim)
    rates = [d.values['rate_hz'] for d in sim if 'rate_hz' in d.values]
    if rates:
        try:
            v.sim_rate_hz = float(rates[-1])
        except ValueError:
            pass
    for d in reversed(data.diagnostics):
        if status_node_name(d.name) == 'controller_node' and 'answer_latency_p99_ms' in d.values:
            try:
                v.controller_latency_ms = Percentiles(
                    float(d.values['answer_latency_p50_ms']),
                    float(d.values['answer_latency_p99_ms']),
                    float(d.values['answer_latency_max_ms']),
                    "controller_node's own: joint-state stamp to command sent, over the "
                    'whole run (its last /diagnostics)')
            except (KeyError, ValueError):
                pass
            break


def motion_span(data: BagData) -> tuple[float, float] | None:
    """Stamps (s) of the first and the last desired_twist that is not zero: the motion."""
    tw = data.desired_twist
    if tw is None or len(tw.t_stamp) == 0:
        return None
    moving = (np.linalg.norm(tw.linear, axis=1) + np.linalg.norm(tw.angular, axis=1)) > 1e-12
    if not np.any(moving):
        return None
    t = tw.t_stamp[moving]
    return float(np.min(t)), float(np.max(t))


def _joint_speed_metrics(data: BagData, qd_max: Array, v: RunMetrics) -> None:
    from_js = from_fd = from_cmd = None
    js = data.joint_states
    if js is not None and np.any(np.isfinite(js.qd)):
        from_js = np.nanmax(np.abs(js.qd), axis=0).tolist()
    if js is not None and len(js.t_stamp) > 2:
        dt = np.diff(js.t_stamp)
        good = dt > 0
        if np.any(good):
            fd = np.abs(np.diff(js.q, axis=0)[good] / dt[good, None])
            from_fd = fd.max(axis=0).tolist()
    cmd = data.commands
    if cmd is not None and len(cmd.t_log):
        from_cmd = np.max(np.abs(cmd.qd), axis=0).tolist()
        sat = np.any(np.abs(cmd.qd) >= qd_max * (1.0 - 1e-9), axis=1)
        dt = np.diff(cmd.t_log)
        last = float(np.median(dt)) if len(dt) else 0.0
        hold = np.append(dt, last)
        v.saturation = Saturation(int(np.sum(sat)), float(np.sum(hold[sat])),
                                  float(np.mean(sat)))
    peak = float(max((max(x) for x in (from_js, from_cmd) if x is not None),
                     default=float('nan')))
    v.joint_velocity = JointVelocity(qd_max.tolist(), peak, from_js, from_fd, from_cmd)


def _latency_metrics(data: BagData, v: RunMetrics) -> Array:
    js, cmd = data.joint_states, data.commands
    if js is None or cmd is None or len(js.t_log) == 0 or len(cmd.t_log) == 0:
        return _no_samples()
    order = np.argsort(js.t_log, kind='stable')
    t_js_log, t_js_stamp = js.t_log[order], js.t_stamp[order]
    idx = np.searchsorted(t_js_log, cmd.t_log, side='right') - 1
    ok = idx >= 0
    lat: Array = cmd.t_log[ok] - t_js_stamp[idx[ok]]
    if len(lat):
        v.command_latency_ms = Percentiles(
            float(np.percentile(lat, 50)) * 1e3, float(np.percentile(lat, 99)) * 1e3,
            float(np.max(lat)) * 1e3,
            'command log time - header stamp of the latest joint_states logged before it',
            int(len(lat)), float(np.min(lat)) * 1e3)
    # commands per joint_states interval [t_i, t_{i+1}) (log times), while the controller runs
    if len(t_js_log) > 1:
        cmd_idx = np.searchsorted(t_js_log, cmd.t_log, side='right') - 1
        counts = np.bincount(cmd_idx[cmd_idx >= 0], minlength=len(t_js_log))
        first, last = max(int(cmd_idx[0]), 0), min(int(cmd_idx[-1]), len(t_js_log) - 2)
        per = counts[first:last + 1]
        if len(per):
            v.command_per_joint_state = CommandsPerJointState(
                int(len(per)), float(np.mean(per == 1)), float(np.mean(per == 0)),
                float(np.mean(per > 1)))
    _answer_metrics(data, v)
    return lat


def _answer_metrics(data: BagData, v: RunMetrics) -> None:
    """Exact matching: controller_node stamps controller_state with the joint state it answers.

    Over the joint states from the first to the last answered one, counts how many were
    answered exactly once, never, or more than once, and the answer latency (controller_state
    log time - joint_states stamp; it is published right after the command). The watchdog's
    stops answer no joint state and are left out.
    """
    js, cs = data.joint_states, data.controller_state
    if js is None or cs is None or len(js.t_stamp) == 0 or not np.any(cs.answers):
        return
    js_ns = js.t_stamp_ns
    te_ns = cs.t_stamp_ns[cs.answers]
    window = (js_ns >= te_ns.min()) & (js_ns <= te_ns.max())
    stamps, counts = np.unique(te_ns, return_counts=True)
    pos = np.searchsorted(stamps, js_ns[window])
    pos = np.minimum(pos, len(stamps) - 1)
    found = stamps[pos] == js_ns[window]
    n_answers = np.where(found, counts[pos], 0)
    lat = cs.t_log[cs.answers] - cs.t_stamp[cs.answers]
    total = int(window.sum())
    v.joint_states_answered = JointStatesAnswered(
        'joint_states whose stamp appears in controller_state (controller_node stamps it with '
        'the joint state it answers), between the first and the last answered one',
        total, float(np.mean(n_answers == 1)) if total else float('nan'),
        int(np.sum(n_answers == 0)), int(np.sum(n_answers > 1)),
        Percentiles(float(np.percentile(lat, 50)) * 1e3, float(np.percentile(lat, 99)) * 1e3,
                    float(np.max(lat)) * 1e3))


def _topic_metrics(data: BagData) -> dict[str, TopicStats]:
    out: dict[str, TopicStats] = {}
    for rel, info in sorted(data.topics.items()):
        entry = TopicStats(info.name, info.msgtype, info.count)
        if info.count >= 3:
            dt = np.diff(info.t_log)
            k = int(np.argmax(dt))
            med = float(np.median(dt))
            entry = TopicStats(
                info.name, info.msgtype, info.count,
                float((info.count - 1) / (info.t_log[-1] - info.t_log[0]))
                if info.t_log[-1] > info.t_log[0] else float('nan'),
                med * 1e3, float(dt[k]) * 1e3, float(info.t_log[k]),
                float(dt[k] / med) if med > 0 else float('inf'))
        out[rel] = entry
    return out
