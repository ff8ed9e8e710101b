"""Closed-loop visual-servo runs without ROS: the plant, camera, tracker, reconstruction and controller objects a
node uses (the scenarios of docs/scenarios.md).

Discrete time (every scenario but S0), per frame k at t_k = k·T_s:

1. the true features of the plant camera (possibly rolled, S11) at q(t_k), with the markers on the true arm (its
   link lengths may differ from the nominal geometry the reconstruction assumes); a frame with a feature outside the
   320×240 image is counted (about 30 frames in S1, in every mode: the
   tip leaves the bottom of the frame during the transients);
2. the measurement: ``ideal`` φ = q; otherwise either the features with noise and quantisation, or, with the
   image path, render → track (:mod:`~robust_control_ros.visual_servo.image`,
   :mod:`~robust_control_ros.visual_servo.tracking`), then the ``exact`` or ``affine`` reconstruction;
3. a lost feature (the tracker refuses): with ``use_elbow`` (default) and the elbow still seen, the exact
   reconstruction solves φ1, φ2 from it alone (the package's extension); otherwise the last valid φ is held
   (``on_lost='hold'``, default) or the controller's safe output is applied without updating it (``'safe'``);
4. latency: the controller gets φ_{k−d} (φ_0 for k < d);
5. τ_k = controller.update(t_k, φ, φ_d(t_k)), held over the frame while the plant integrates (RK4, n_sub).

Continuous time (S0): plant and filter (18) in one ODE with the continuous law, DOP853 at tight tolerance,
sampled on a grid of ``frame_rate`` (1 kHz) points.
"""
import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.integrate import solve_ivp

from robust_control_ros.errors import CommandError
from robust_control_ros.visual_servo import metrics
from robust_control_ros.visual_servo.camera import PinholeCamera
from robust_control_ros.visual_servo.controller import ImageSpaceController, continuous_law
from robust_control_ros.visual_servo.image import MarkerRenderer
from robust_control_ros.visual_servo.kinematics import feature_points
from robust_control_ros.visual_servo.measurement import FeatureImperfections, Latency
from robust_control_ros.visual_servo.plant import ArmPlant, PlantDiverged, compiled_accel
from robust_control_ros.visual_servo.reconstruction import make_reconstruction
from robust_control_ros.visual_servo.run_config import RunConfig
from robust_control_ros.visual_servo.scenarios import load_visual_servo_scenario, run_config
from robust_control_ros.visual_servo.tracking import FeatureLost, MarkerTracker

__all__ = ['VisualServoLog', 'simulate', 'run', 'check', 'check_all']


@dataclass(frozen=True, eq=False)
class VisualServoLog:
    """Per-frame record of a run; arrays have one row per frame k (continuous runs: per grid point).

    Attributes
    ----------
    t : ndarray (N,)
        s.
    q, qd : ndarray (N, 3)
        True joint angles (rad) and speeds (rad/s) at t_k.
    phi : ndarray (N, 3)
        φ the controller used (after latency and the lost-feature policy), rad.
    phi_rec : ndarray (N, 3)
        Reconstruction of this frame before latency, rad (NaN on a lost frame).
    phi_d : ndarray (N, 3)
        rad.
    tau : ndarray (N, 3)
        Torque held over [t_k, t_{k+1}), V.
    z : ndarray (N, 3)
        Filter output z_k = w_k + φ_k used by the law, rad (NaN on a lost frame under ``'safe'``).
    features : ndarray (N, 4)
        True features [y_E, z_E, y_T, z_T] of the plant camera, px.
    outside : ndarray (N,) bool
        A true feature lies outside the image.
    lost : ndarray (N,) bool
        The tracker refused (image path only).
    lost_reasons : dict
        reason → frame count.
    config : RunConfig
    diverged : bool
    stop_reason : str
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    phi: np.ndarray
    phi_rec: np.ndarray
    phi_d: np.ndarray
    tau: np.ndarray
    z: np.ndarray
    features: np.ndarray
    outside: np.ndarray
    lost: np.ndarray
    config: RunConfig
    lost_reasons: dict = field(default_factory=dict)
    diverged: bool = False
    stop_reason: str = ''

    @property
    def error(self):
        """φ̃ = φ − φ_d as the controller saw it, rad."""
        return self.phi - self.phi_d

    @property
    def true_error(self):
        """q − φ_d, rad."""
        return self.q - self.phi_d

    def windows(self):
        """The run's windows, s."""
        return self.config.windows()

    def metrics(self):
        """Headline figures, see :func:`robust_control_ros.visual_servo.metrics.summary`."""
        return metrics.summary(self)


def _discrete(cfg):
    Ts = cfg.Ts
    n = cfg.frames
    plant = ArmPlant(cfg.arm, n_sub=cfg.n_sub, q0=cfg.q0)
    plant_cam = PinholeCamera(cfg.plant_camera)
    model_cam = PinholeCamera(cfg.camera)
    ctrl = ImageSpaceController(cfg.gains, Ts)
    # affine calibration images the real scene with the real camera; exact assumes the model camera; both take the
    # nominal link lengths (cfg.geometry), whatever the true arm's (cfg.true_geometry)
    recon = make_reconstruction(cfg.mode, plant_cam if cfg.mode == 'affine' else model_cam, cfg.geometry, cfg.q0)
    imperf = FeatureImperfections(cfg.quant, cfg.noise, cfg.seed)
    latency = Latency(cfg.delay)
    renderer = tracker = None
    if cfg.image:
        renderer = MarkerRenderer(plant_cam, cfg.true_geometry, cfg.markers)
        tracker = MarkerTracker(cfg.plant_camera, cfg.markers)
    ideal = cfg.mode == 'ideal'
    true_geometry = cfg.true_geometry                 # the markers sit on the true arm
    arrays = {k: np.full((n, w), math.nan) for k, w in (('q', 3), ('qd', 3), ('phi', 3), ('phi_rec', 3),
                                                       ('phi_d', 3), ('tau', 3), ('z', 3), ('features', 4))}
    t_arr = np.full(n, math.nan)
    outside = np.zeros(n, dtype=bool)
    lost = np.zeros(n, dtype=bool)
    reasons = {}
    phi_valid = np.asarray(cfg.q0, dtype=float).copy()
    stop = ''
    done = 0
    for k in range(n):
        t = k * Ts
        q = plant.q
        f_true = plant_cam.features(q, true_geometry)
        phi_d = cfg.reference(t)
        is_lost = False
        partial = None
        if ideal:
            phi_k = q
        else:
            if cfg.image:
                try:
                    f_meas = tracker.track(renderer.render(q))
                except FeatureLost as exc:
                    is_lost = True
                    reasons[exc.reason] = reasons.get(exc.reason, 0) + 1
                    partial = exc.partial
            else:
                f_meas = imperf.apply(f_true) if imperf.active else f_true
            if is_lost:
                phi_k = None
                if (cfg.use_elbow and partial is not None and partial[0] == 'elbow'
                        and hasattr(recon, 'reconstruct_elbow')):
                    try:
                        phi_k = phi_valid = recon.reconstruct_elbow(partial[1])
                    except CommandError:                  # frame 0: the elbow alone cannot start
                        phi_k = None
                if phi_k is None:
                    phi_k = phi_valid
                    recon.mark_lost()
            else:
                phi_k = recon.reconstruct(f_meas)
                phi_valid = phi_k
        phi_used = latency.push(phi_k)
        if is_lost and cfg.on_lost == 'safe':
            tau = ctrl.safe_output
            z = np.full(3, math.nan)
        else:
            try:
                tau = ctrl.update(t, phi_used, phi_d)
            except CommandError as exc:
                stop = f'controller refused at t = {t:.6g} s: {exc}'
                break
            z = ctrl.z
        t_arr[k] = t
        arrays['q'][k] = q
        arrays['qd'][k] = plant.qd
        arrays['phi'][k] = phi_used
        arrays['phi_rec'][k] = math.nan if is_lost else phi_k
        arrays['phi_d'][k] = phi_d
        arrays['tau'][k] = tau
        arrays['z'][k] = z
        arrays['features'][k] = f_true
        outside[k] = not plant_cam.in_frame(f_true)
        lost[k] = is_lost
        done = k + 1
        try:
            plant.step(tau, Ts)
        except PlantDiverged as exc:
            stop = str(exc)
            break
    cut = {k: v[:done] for k, v in arrays.items()}
    return VisualServoLog(t=t_arr[:done], outside=outside[:done], lost=lost[:done], config=cfg,
                          lost_reasons=reasons, diverged=bool(stop), stop_reason=stop, **cut)


def _continuous(cfg, rtol=1e-11, atol=1e-13):
    """S0: plant + filter + continuous law integrated together (DOP853), sampled on the frame grid."""
    if cfg.mode != 'ideal' or cfg.image or cfg.delay:
        raise ValueError('continuous runs use the ideal measurement without latency (scenario S0)')
    accel = compiled_accel()
    p = cfg.arm.vector()
    gains = cfg.gains

    def rhs(_t, x, phi_d):
        q, qd, w = x[:3], x[3:6], x[6:]
        tau, wdot = continuous_law(q, w, phi_d, gains)
        a = accel(q[1], q[2], qd[0], qd[1], qd[2], tau[0], tau[1], tau[2], p)
        return np.concatenate([qd, a, wdot])

    n = cfg.frames
    t_grid = np.arange(n) / cfg.frame_rate
    x = np.concatenate([cfg.q0, np.zeros(3), -np.asarray(cfg.q0)])        # w(0) = −φ(0): z(0) = 0
    states = np.full((n, 9), math.nan)
    for t0, t1 in cfg.windows():
        phi_d = cfg.reference(t0)
        sel = (t_grid >= t0 - 1e-12) & (t_grid < t1 - 1e-12)
        sol = solve_ivp(rhs, (t0, t1), x, method='DOP853', t_eval=t_grid[sel], rtol=rtol, atol=atol,
                        args=(phi_d,), dense_output=True)
        if not sol.success:
            raise RuntimeError(f'continuous run failed on [{t0}, {t1}]: {sol.message}')
        states[sel] = sol.y.T
        x = sol.sol(t1)
    q, qd, w = states[:, :3], states[:, 3:6], states[:, 6:]
    phi_d = np.array([cfg.reference(t) for t in t_grid])
    tau = continuous_law(q, w, phi_d, gains)[0]
    cam = PinholeCamera(cfg.plant_camera)
    features = cam.project(feature_points(q, cfg.true_geometry)).reshape(n, 4)
    uv = cam.to_pixels(features).reshape(n, 2, 2)
    p = cfg.plant_camera
    outside = ~np.all((uv[..., 0] >= 0) & (uv[..., 0] < p.width) & (uv[..., 1] >= 0) & (uv[..., 1] < p.height),
                      axis=1)
    return VisualServoLog(t=t_grid, q=q, qd=qd, phi=q.copy(), phi_rec=q.copy(), phi_d=phi_d, tau=tau, z=w + q,
                          features=features, outside=outside, lost=np.zeros(n, dtype=bool), config=cfg)


def simulate(cfg):
    """Run one closed loop.

    Parameters
    ----------
    cfg : RunConfig

    Returns
    -------
    VisualServoLog
    """
    return _continuous(cfg) if cfg.time == 'continuous' else _discrete(cfg)


def _scenario(scenario):
    if isinstance(scenario, str):
        return load_visual_servo_scenario(scenario)
    return scenario


def run(scenario, case=None, **overrides):
    """Simulate one case of a scenario.

    Parameters
    ----------
    scenario : VisualServoScenario or str
        A scenario or its name (``'visual_servo_s1'`` …).
    case : str, optional
        Case name (default: the first).
    **overrides
        Fields of :class:`RunConfig` to replace (e.g. ``image=True``, ``duration=6.0``).

    Returns
    -------
    VisualServoLog
    """
    cfg = run_config(_scenario(scenario), case)
    if overrides:
        cfg = replace(cfg, **overrides)
    return simulate(cfg)


def check(scenario, case=None, **overrides):
    """Run one case and evaluate the scenario's criteria that apply to it.

    Returns
    -------
    (VisualServoLog, list of CriterionResult)
        ``log.metrics()`` gives settle times, final errors, torque peaks and lost-feature frames;
        ``all(r.passed for r in results)`` is the scenario verdict for this case.
    """
    scenario = _scenario(scenario)
    case_name = scenario.case(case).name
    log = run(scenario, case_name, **overrides)
    return log, metrics.evaluate(log, [c for c in scenario.criteria if c.applies_to(case_name)])


def check_all(scenario):
    """:func:`check` for every case: ``{case name: (log, results)}``."""
    scenario = _scenario(scenario)
    return {c.name: check(scenario, c.name) for c in scenario.cases}
