"""A visual-servo run as the user looks at it: the log rebuilt from the recorded topics, the scenario's verdict,
plots.

The plant's ground truth (``plant_state``), the tracker's record of each frame (``features``) and the controller's
(``controller_state``) carry the stamp of the frame they belong to; joined on it they give the same
:class:`~robust_control_ros.visual_servo.simulate.VisualServoLog` a batch run gives, with the controller's frame
time as the time axis, so one set of metrics (:mod:`robust_control_ros.visual_servo.metrics`) serves both.
"""
import math
from pathlib import Path

import numpy as np

from robust_control_ros.plots import FigureWriter
from robust_control_ros.visual_servo import metrics, topics
from robust_control_ros.visual_servo.simulate import VisualServoLog

__all__ = ['PLOTS', 'log_from_rows', 'measured_pixels', 'jsonable', 'verdict', 'plot_run']

#: Plots of :func:`plot_run`: file -> what it shows.
PLOTS = {
    'image_trajectories.png': 'marker trajectories (true and measured) drawn over a camera frame',
    'phi_error.png': 'φ̃ = φ − φ_d per joint over time, lost frames marked',
    'torques.png': 'τ per joint over time',
    'lyapunov.png': 'V(t) of (23) corrected, from the true state and the filter output',
}
_REASON_NAMES = {code: name for name, code in topics.LOST_REASONS.items()}
_DEG = 180.0 / math.pi


def _key(stamp):
    return int(round(float(stamp) * 1e6))  # µs: every topic carries the stamp as float seconds


def _vec(row, names):
    return [row[n] for n in names]


def log_from_rows(plant_rows, controller_rows, feature_rows, config, duration=None):
    """Join the three record streams of a run into a :class:`VisualServoLog` over the frames of the run.

    Parameters
    ----------
    plant_rows, controller_rows, feature_rows : list of dict
        Labelled rows (:mod:`robust_control_ros.visual_servo.topics`) of ``plant_state``, ``controller_state`` and
        ``features``.
    config : RunConfig
        The run's configuration (:func:`robust_control_ros.visual_servo.configure.ros_run_config`): windows,
        plant and gains for the metrics.
    duration : float, optional
        Frames with t_ref ≥ duration are left out; default the config's.

    Returns
    -------
    (VisualServoLog or None, dict)
        The log over the frames where the controller ran and the plant recorded the frame — q, q̇ and the torque
        applied from the plant; φ, φ_d and z from the controller (on a frame without φ the log carries the last φ
        the controller used, as a batch run holds it); φ_rec and the lost flag from the tracker — and bookkeeping:
        frames joined, frames with a safe output, frames where the torque applied differs from the one sent
        (a late reply). None for the log if no frame was recorded.
    """
    duration = config.duration if duration is None else duration
    plant = {_key(r['stamp']): r for r in plant_rows}
    features = {_key(r['stamp']): r for r in feature_rows}
    joined = []
    safe = 0
    for c in controller_rows:
        if c.get('active', 0.0) != 1.0 or not c['t_ref'] < duration - 1e-9:   # NaN: a watchdog row
            continue
        key = _key(c['stamp'])
        p = plant.get(key)
        if p is None:
            continue
        if c.get('fault', 0.0) != 0.0:
            safe += 1
        joined.append((c['t_ref'], c, p, features.get(key)))
    info = {'frames': len(joined), 'safe_output_frames': safe,
            'active_controller_frames': sum(1 for c in controller_rows
                                            if c.get('active', 0.0) == 1.0 and math.isfinite(c['t_ref'])),
            'frames_without_tracker_record': sum(1 for j in joined if j[3] is None)}
    if not joined:
        return None, info
    joined.sort(key=lambda j: j[0])
    n = len(joined)
    u0, v0 = config.plant_camera.u0, config.plant_camera.v0
    t = np.array([j[0] for j in joined])
    q = np.array([_vec(p, ('q1', 'q2', 'q3')) for _, _, p, _ in joined])
    qd = np.array([_vec(p, ('qd1', 'qd2', 'qd3')) for _, _, p, _ in joined])
    tau = np.array([_vec(p, topics.TORQUE_LABELS) for _, _, p, _ in joined])
    sent = np.array([_vec(c, topics.TORQUE_LABELS) for _, c, _, _ in joined])
    phi = np.array([_vec(c, ('phi1', 'phi2', 'phi3')) for _, c, _, _ in joined])
    phi_d = np.array([_vec(c, ('phi_d1', 'phi_d2', 'phi_d3')) for _, c, _, _ in joined])
    z = np.array([_vec(c, ('z1', 'z2', 'z3')) for _, c, _, _ in joined])
    uv = np.array([_vec(p, ('u_elbow', 'v_elbow', 'u_tip', 'v_tip')) for _, _, p, _ in joined])
    nan3 = [math.nan] * 3
    phi_rec = np.array([_vec(f, ('phi_rec1', 'phi_rec2', 'phi_rec3')) if f else nan3 for _, _, _, f in joined])
    lost = np.array([(f['status'] if f else c['feature_status']) != topics.FEATURE_STATUS['ok']
                     for _, c, _, f in joined])
    reasons = {}
    for (_, _, _, f), is_lost in zip(joined, lost):
        if is_lost and f is not None:
            name = _REASON_NAMES.get(f['reason'], 'unknown')
            reasons[name] = reasons.get(name, 0) + 1
    held = np.asarray(config.q0, dtype=float).copy()
    for k in range(n):                       # the φ the controller used last (batch runs hold it the same way)
        if np.all(np.isfinite(phi[k])):
            held = phi[k]
        else:
            phi[k] = held
    info['late_or_refused_torques'] = int(np.count_nonzero(np.any(np.abs(tau - sent) > 0.0, axis=1)))
    features_yz = np.stack([uv[:, 0] - u0, v0 - uv[:, 1], uv[:, 2] - u0, v0 - uv[:, 3]], axis=1)
    outside = np.array([p['outside'] != 0.0 for _, _, p, _ in joined])
    diverged_at = np.flatnonzero([p['diverged'] != 0.0 for _, _, p, _ in joined])
    stop = ''
    cut = n
    if diverged_at.size:
        cut = int(diverged_at[0])
        stop = f'the plant diverged at t = {t[cut]:.4g} s'
    log = VisualServoLog(t=t[:cut], q=q[:cut], qd=qd[:cut], phi=phi[:cut], phi_rec=phi_rec[:cut],
                         phi_d=phi_d[:cut], tau=tau[:cut], z=z[:cut], features=features_yz[:cut],
                         outside=outside[:cut], lost=lost[:cut], config=config, lost_reasons=reasons,
                         diverged=bool(stop), stop_reason=stop)
    return log, info


def measured_pixels(controller_rows, feature_rows, duration):
    """[u_E, v_E, u_T, v_T] the tracker measured at the frames the controller ran (t_ref < duration), in frame
    order, px (NaN where it found no marker)."""
    features = {_key(r['stamp']): r for r in feature_rows}
    out = []
    for c in sorted((c for c in controller_rows if c.get('active', 0.0) == 1.0 and c['t_ref'] < duration - 1e-9),
                    key=lambda c: c['t_ref']):
        f = features.get(_key(c['stamp']))
        if f is not None:
            out.append(_vec(f, ('u_elbow', 'v_elbow', 'u_tip', 'v_tip')))
    return np.array(out, dtype=float).reshape(-1, 4)


def jsonable(value):
    """``value`` with numpy numbers and arrays as Python floats and lists, NaN and ±inf as None."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [jsonable(v) for v in (value.tolist() if isinstance(value, np.ndarray) else value)]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def verdict(log, scenario, case):
    """Headline metrics and the scenario's criteria for ``case`` on ``log``: a JSON-ready dict with ``passed``
    (criterion values per joint where the metric has one per joint)."""
    criteria = [c for c in scenario.criteria if c.applies_to(case)]
    results = metrics.evaluate(log, criteria)
    return {'metrics': jsonable(metrics.summary(log)),
            'criteria': [{'criterion': str(r.criterion), 'value': jsonable(r.value), 'passed': bool(r.passed)}
                         for r in results],
            'expect': scenario.expect,
            'passed': all(r.passed for r in results)}


def plot_run(log, out_dir, background=None, measured_uv=None, title=''):
    """Write the plots of :data:`PLOTS` (PNG) for ``log`` into ``out_dir``; return the paths written.

    Parameters
    ----------
    log : VisualServoLog
    out_dir : str or pathlib.Path
    background : numpy.ndarray (height, width) uint8, optional
        The camera frame the marker trajectories are drawn over (default: a blank frame).
    measured_uv : numpy.ndarray (N, 4), optional
        What the tracker measured at each frame of the log, px (NaN where it found no marker).
    title : str
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from robust_control_ros.visual_servo.camera import PinholeCamera
    from robust_control_ros.visual_servo.lyapunov import lyapunov_trajectory

    out_dir = Path(out_dir)
    cfg = log.config
    cam = cfg.plant_camera
    save = FigureWriter(out_dir, title)
    written = save.written

    # marker trajectories over a camera frame
    fig, ax = plt.subplots(figsize=(7.0, 5.6), dpi=110)
    frame = background if background is not None else np.full((cam.height, cam.width), cfg.markers.background,
                                                              dtype=np.uint8)
    ax.imshow(frame, cmap='gray', vmin=0, vmax=255, extent=(-0.5, cam.width - 0.5, cam.height - 0.5, -0.5))
    uv = np.stack([cam.u0 + log.features[:, 0], cam.v0 - log.features[:, 1], cam.u0 + log.features[:, 2],
                   cam.v0 - log.features[:, 3]], axis=1)
    for i, (name, color) in enumerate((('elbow', 'tab:orange'), ('tip', 'tab:cyan'))):
        ax.plot(uv[:, 2 * i], uv[:, 2 * i + 1], color=color, lw=1.0, label=f'{name} (true)')
        if measured_uv is not None and len(measured_uv):
            ax.plot(measured_uv[:, 2 * i], measured_uv[:, 2 * i + 1], '.', color=color, ms=1.5, alpha=0.6,
                    label=f'{name} (measured)')
    model = PinholeCamera(cam)
    targets = np.unique(np.round(log.phi_d, 9), axis=0)
    for j, phi_d in enumerate(targets):
        f = model.to_pixels(model.features(phi_d, cfg.geometry))
        ax.plot(f[[0, 2]], f[[1, 3]], 'x', color='tab:red', ms=8, mew=2, label='set-point markers' if j == 0 else None)
    ax.plot([-0.5, cam.width - 0.5, cam.width - 0.5, -0.5, -0.5], [-0.5, -0.5, cam.height - 0.5, cam.height - 0.5,
                                                                  -0.5], color='0.5', lw=0.8)
    lo_u, hi_u = min(-0.5, np.nanmin(uv[:, ::2]) - 5), max(cam.width - 0.5, np.nanmax(uv[:, ::2]) + 5)
    lo_v, hi_v = min(-0.5, np.nanmin(uv[:, 1::2]) - 5), max(cam.height - 0.5, np.nanmax(uv[:, 1::2]) + 5)
    ax.set_xlim(lo_u, hi_u)
    ax.set_ylim(hi_v, lo_v)
    ax.set_xlabel('u [px]')
    ax.set_ylabel('v [px]')
    ax.legend(loc='upper right', fontsize=7)
    ax.set_title(f'{int(np.count_nonzero(log.outside))} frames with a marker outside the image, '
                 f'{int(np.count_nonzero(log.lost))} with a lost feature', fontsize=8)
    save(fig, 'image_trajectories.png')

    t = log.t
    lost_t = t[log.lost]
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 6.4), dpi=110, sharex=True)
    err = _DEG * log.error
    for j, ax in enumerate(axes):
        ax.plot(t, err[:, j], lw=0.9, label='φ̃ measured')
        ax.plot(t, _DEG * log.true_error[:, j], lw=0.7, ls='--', label='q − φ_d (true)')
        if lost_t.size:
            ax.plot(lost_t, err[log.lost, j], '|', color='tab:red', ms=6, label='lost feature')
        ax.set_ylabel(f'φ̃{j + 1} [deg]')
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc='best', fontsize=7)
    axes[-1].set_xlabel('t [s]')
    save(fig, 'phi_error.png')

    fig, ax = plt.subplots(figsize=(7.0, 3.8), dpi=110)
    for j in range(3):
        ax.plot(t, log.tau[:, j], lw=0.9, label=f'τ{j + 1}')
    ax.set_ylabel('torque [V]')
    ax.set_xlabel('t [s]')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize=8)
    save(fig, 'torques.png')

    fig, ax = plt.subplots(figsize=(7.0, 3.8), dpi=110)
    v = lyapunov_trajectory(log.q, log.qd, log.z, log.phi_d, cfg.arm, cfg.gains)
    ax.semilogy(t, np.where(v > 0, v, np.nan), lw=0.9)
    ax.set_ylabel('V [V rad]')
    ax.set_xlabel('t [s]')
    ax.grid(True, which='both', alpha=0.3)
    ax.set_title('V = ½q̇ᵀMq̇ + P1(q) − P1(φ_d) + ΣΨ2(z) (gaps: frames without the law)', fontsize=8)
    save(fig, 'lyapunov.png')
    return written
