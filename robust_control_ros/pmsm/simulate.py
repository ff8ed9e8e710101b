"""Closed-loop PMSM runs without ROS: the plant, reference and controller objects a node uses (docs/scenarios.md).

One controller sample per period t_k = kτ: measure, sample the reference, compute (u_d, u_q), hold them
over [t_k, t_{k+1}) while the plant integrates (RK4, n_sub sub-steps). Every signal is logged at
the samples (t, θ, θ_ref, Ω, i_d, i_q, u_d, u_q, the differentiator state, x̃2, x̃3, x̃4, T_l, T̃_l).
A run stops early when the plant diverges or the controller refuses to compute (singular decoupling).
"""
from dataclasses import dataclass

import numpy as np

from robust_control_ros.errors import CommandError
from robust_control_ros.pmsm import metrics
from robust_control_ros.pmsm.controller_a import SchemeAController
from robust_control_ros.pmsm.controller_b import SchemeBController
from robust_control_ros.pmsm.params import default_motor_params, load_gain_preset, perturbed
from robust_control_ros.pmsm.plant import NoLoad, PlantDiverged, PmsmPlant, StepLoad, TrapezoidLoad
from robust_control_ros.pmsm.reference import cos_squared_reference
from robust_control_ros.pmsm.torque_estimator import CHAPTER_LAMBDAS, TorqueEstimator

__all__ = ['PmsmLog', 'load_profile', 'build', 'simulate', 'run', 'check']

_NAN = float('nan')


@dataclass(frozen=True, eq=False)
class PmsmLog:
    """Per-sample record of a closed-loop run; every array has one entry per controller sample k.

    Attributes
    ----------
    t : ndarray
        Sample time t_k, s.
    theta, omega, i_d, i_q : ndarray
        True state at t_k: rad, rad/s, A, A.
    theta_ref : ndarray
        θ_ref(t_k), rad.
    u_d, u_q : ndarray
        Voltages held over [t_k, t_{k+1}), V.
    z : ndarray, shape (N, n+1)
        Pre-update state of the differentiator on s2 used by the law.
    x2_hat, x3_hat, x4_hat : ndarray
        Speed (rad/s) and current (A) estimates; x3_hat, x4_hat NaN for scheme A.
    T_l, tl_hat : ndarray
        True load and its estimate, N·m (tl_hat NaN without an estimator).
    diverged : bool
        True if the run stopped before the end (see ``stop_reason``).
    stop_reason : str
        Empty for a complete run.
    """

    t: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    i_d: np.ndarray
    i_q: np.ndarray
    theta_ref: np.ndarray
    u_d: np.ndarray
    u_q: np.ndarray
    z: np.ndarray
    x2_hat: np.ndarray
    x3_hat: np.ndarray
    x4_hat: np.ndarray
    T_l: np.ndarray
    tl_hat: np.ndarray
    diverged: bool
    stop_reason: str = ''

    def metrics(self):
        """Headline figures, see :func:`robust_control_ros.pmsm.metrics.summary`."""
        return metrics.summary(self)


def load_profile(spec):
    """Load-torque object (trapezoid or step) from a scenario's ``load`` mapping."""
    kind = spec['kind']
    if kind == 'none':
        return NoLoad()
    if kind == 'step':
        return StepLoad(spec['T_L'], spec['t_on'], spec['t_off'])
    return TrapezoidLoad(spec['T_L'], spec['t_on'], spec['t_off'], spec['t_r'])


def build(scenario, case=None, *, tau=None, gains=None):
    """Plant, controller and reference of one scenario case.

    Parameters
    ----------
    scenario : PmsmScenario
    case : str or PmsmCase, optional
        Default: the first case.
    tau : float, optional
        Override of the controller period (e.g. 1 ms for a ROS-rate study), s; the plant's RK4
        sub-step stays that of the scenario (n_sub scales with τ).
    gains : GainPreset or str, optional
        Override of the scenario's preset, or a preset name (e.g. ``'scheme_a_1khz'`` for τ = 1 ms).

    Returns
    -------
    (PmsmPlant, controller, reference, tau)
    """
    if not hasattr(case, 'dR'):
        case = scenario.case(case)
    p_nom = default_motor_params(scenario.motor_variant)
    p_true = perturbed(p_nom, case.dR, case.dLd, case.dLq, case.dB)
    tau = scenario.tau if tau is None else tau
    # a slower controller keeps the plant's integration step: n_sub grows with tau
    n_sub = max(scenario.n_sub, int(round(scenario.n_sub * tau / scenario.tau)))
    plant = PmsmPlant(p_true, n_sub=n_sub, load=load_profile(scenario.load), x0=scenario.x0)
    c = scenario.controller
    preset = gains if gains is not None else c['gains']
    if isinstance(preset, str):
        preset = load_gain_preset(preset)
    if c['scheme'] == 'A':
        est = None
        if c['torque_estimator']:
            est = TorqueEstimator(p_nom, preset.estimator_lambdas or CHAPTER_LAMBDAS, c['discretization'])
        ctrl = SchemeAController(p_nom, preset, tau, c['tl_comp'], torque_estimator=est,
                                 discretization=c['discretization'])
    else:
        oil = c['observer_in_loop'] if case.observer_in_loop is None else case.observer_in_loop
        ctrl = SchemeBController(p_nom, preset, tau, oil, discretization=c['discretization'])
    ref = cos_squared_reference(scenario.reference['A'], scenario.reference['omega'])
    return plant, ctrl, ref, tau


def simulate(plant, controller, reference, tau, duration):
    """Run the closed loop for ``duration`` s from the plant's current state.

    Parameters
    ----------
    plant : PmsmPlant
    controller : SchemeAController or SchemeBController
        Anything with ``update(t, theta, (i_d, i_q), ref) -> (u_d, u_q)`` and ``signals``.
    reference : callable
        t ↦ (θ_ref, θ̇_ref, θ̈_ref, θ⃛_ref, θ_ref⁽⁴⁾).
    tau : float
        Controller period, s.
    duration : float
        Simulated time, s.

    Returns
    -------
    PmsmLog
    """
    n = int(round(duration / tau))
    scheme_b = isinstance(controller, SchemeBController)
    rows = []
    append = rows.append
    stop = ''
    t0 = plant.t
    for k in range(n):
        t = t0 + k * tau
        m = plant.measure()
        r = reference(t)
        x = plant.state
        try:
            u = controller.update(t, m.theta, (m.i_d, m.i_q), r)
        except CommandError as exc:
            stop = f'controller refused at t = {t:.6g} s: {exc}'
            break
        sg = controller.signals
        if scheme_b:
            zs = (sg.z02, sg.z12, sg.z22, sg.z32)
            est = (sg.x2_hat, sg.x3_hat, sg.x4_hat, _NAN)
        else:
            zs = (sg.z0, sg.z1, sg.z2)
            est = (sg.x2_hat, _NAN, _NAN, sg.tl_hat)
        append((t, x[0], x[1], x[2], x[3], r[0], u[0], u[1], plant.load_torque(t)) + zs + est)
        try:
            plant.step(u, tau)
        except PlantDiverged as exc:
            stop = str(exc)
            break
    width = 9 + (4 if scheme_b else 3) + 4
    a = np.array(rows, dtype=float).reshape(-1, width)
    nz = 4 if scheme_b else 3
    return PmsmLog(t=a[:, 0], theta=a[:, 1], omega=a[:, 2], i_d=a[:, 3], i_q=a[:, 4], theta_ref=a[:, 5],
                   u_d=a[:, 6], u_q=a[:, 7], T_l=a[:, 8], z=a[:, 9:9 + nz], x2_hat=a[:, 9 + nz],
                   x3_hat=a[:, 10 + nz], x4_hat=a[:, 11 + nz], tl_hat=a[:, 12 + nz],
                   diverged=bool(stop), stop_reason=stop)


def run(scenario, case=None, *, tau=None, gains=None, duration=None):
    """Simulate one case of a scenario at its rate (default τ = 125 µs, RK4 with N_s = 4).

    Parameters
    ----------
    scenario : PmsmScenario or str
        A scenario or its name (``'pmsm_s1'`` …), see :func:`~robust_control_ros.pmsm.scenarios.load_pmsm_scenario`.
    case : str, optional
        Case name (default: the first).
    tau, gains : optional
        Overrides, see :func:`build`.
    duration : float, optional
        Override of the scenario duration, s.

    Returns
    -------
    PmsmLog
    """
    if isinstance(scenario, str):
        from robust_control_ros.pmsm.scenarios import load_pmsm_scenario
        scenario = load_pmsm_scenario(scenario)
    plant, ctrl, ref, tau = build(scenario, case, tau=tau, gains=gains)
    return simulate(plant, ctrl, ref, tau, scenario.duration if duration is None else duration)


def check(scenario, case=None, **overrides):
    """Run one case and evaluate the scenario's criteria; returns (log, list of CriterionResult)."""
    if isinstance(scenario, str):
        from robust_control_ros.pmsm.scenarios import load_pmsm_scenario
        scenario = load_pmsm_scenario(scenario)
    log = run(scenario, case, **overrides)
    return log, metrics.evaluate(log, scenario.criteria)

