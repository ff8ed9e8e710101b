"""Closed-loop RA-PKM runs without ROS: the plant, reference and controller objects a node uses (docs/scenarios.md).

One controller sample per period t_k = k Ts: measure, sample the reference, compute c, hold it over
[t_k, t_{k+1}) while the plant integrates (RK4). Every signal is logged at the samples; a run stops early
when the controller refuses (CommandError) or the plant leaves its workspace.
"""
from dataclasses import dataclass

import numpy as np

from robust_control_ros.errors import CommandError
from robust_control_ros.ra_pkm import analysis
from robust_control_ros.ra_pkm import kinematics as kin
from robust_control_ros.ra_pkm import metrics
from robust_control_ros.ra_pkm.controller_config import load_controller_config
from robust_control_ros.ra_pkm.control_step import SIGNAL_LAYOUT
from robust_control_ros.ra_pkm.controllers import RaPkmController
from robust_control_ros.ra_pkm.jit import kernel
from robust_control_ros.ra_pkm.params import load_mechanism_params, load_motor_constants
from robust_control_ros.ra_pkm.plant import PlantLeftWorkspace, RaPkmPlant
from robust_control_ros.ra_pkm.trajectory import SetpointReference, TriangleReference

__all__ = ['C_T', 'C_QM', 'C_Q', 'C_QD', 'C_S', 'C_REF', 'C_QDES', 'C_XHAT', 'C_C', 'C_CRAW', 'C_NULL', 'C_NULL_EST',
           'C_PAIR', 'C_PAIR_DET', 'C_COND', 'C_MODE', 'C_ETA', 'WIDTH', 'S_XHAT', 'S_CRAW', 'S_NULL', 'S_PAIR',
           'S_PAIR_DET', 'S_COND', 'S_MODE', 'RaPkmLog', 'simulate', 'record_row', 'log_from_array', 'reference_of',
           'build', 'run', 'check']


# Column offsets of the per-sample record row (widths in the comments).
C_T = 0           # 1: t
C_QM = 1          # 6: measurement
C_Q = 7           # 6: true q
C_QD = 13         # 6: true q̇
C_S = 19          # 4: x, ẋ
C_REF = 23        # 6: reference
C_QDES = 29       # 3: q_a^d
C_XHAT = 32       # 2: x̂
C_C = 34          # 3: c
C_CRAW = 37       # 3: c before the limit
C_NULL = 40       # 1: η̂(q)ᵀc
C_NULL_EST = 41   # 1: η̂(q̂)ᵀc
C_PAIR = 42       # 1
C_PAIR_DET = 43   # 1
C_COND = 44       # 1
C_MODE = 45       # 1
C_ETA = 46        # 3: η̂(q)
WIDTH = 49

S_XHAT = SIGNAL_LAYOUT['x_hat'][0]
S_CRAW = SIGNAL_LAYOUT['c_raw'][0]
S_NULL = SIGNAL_LAYOUT['null_torque'][0]
S_PAIR = SIGNAL_LAYOUT['pair'][0]
S_PAIR_DET = SIGNAL_LAYOUT['pair_det'][0]
S_COND = SIGNAL_LAYOUT['cond_J1'][0]
S_MODE = SIGNAL_LAYOUT['mode'][0]


@kernel
def _record_into(pp, pm, t, m, q, qd, s, r, sig, c, row):
    """Write one sample's row: measurement, true state, reference, q_a^d (model IK), controller signals and
    η̂ at the true q (plant parameters)."""
    row[C_T] = t
    for a in range(6):
        row[C_QM + a] = m[a]
        row[C_Q + a] = q[a]
        row[C_QD + a] = qd[a]
        row[C_REF + a] = r[a]
    for a in range(4):
        row[C_S + a] = s[a]
    qdes = np.empty(6)
    kin.inverse_kinematics_into(pm, r, qdes)
    eta = np.empty(3)
    kin.null_direction_into(pp, q, eta)
    for i in range(3):
        row[C_QDES + i] = qdes[i]
        row[C_C + i] = c[i]
        row[C_CRAW + i] = sig[S_CRAW + i]
        row[C_ETA + i] = eta[i]
    row[C_XHAT] = sig[S_XHAT]
    row[C_XHAT + 1] = sig[S_XHAT + 1]
    row[C_NULL] = eta[0] * c[0] + eta[1] * c[1] + eta[2] * c[2]
    row[C_NULL_EST] = sig[S_NULL]
    row[C_PAIR] = sig[S_PAIR]
    row[C_PAIR_DET] = sig[S_PAIR_DET]
    row[C_COND] = sig[S_COND]
    row[C_MODE] = sig[S_MODE]


@dataclass(frozen=True, eq=False)
class RaPkmLog:
    """Per-sample record of a closed-loop run; arrays have one row per controller sample k.

    Attributes
    ----------
    t : ndarray (N)
        Sample time, s.
    q_meas : ndarray (N, 6)
        Measurement [q̃_a (rad), q̃̇_a (rad/s)] given to the controller.
    q, qd : ndarray (N, 6)
        True joint angles (rad) and rates (rad/s).
    x, xd : ndarray (N, 2)
        True EE position (m) and velocity (m/s).
    ref : ndarray (N, 6)
        Reference (x^d, ẋ^d, ẍ^d).
    q_des : ndarray (N, 3)
        Desired actuator angles q_a^d = IK_model(x^d), rad.
    ee_error : ndarray (N, 2)
        x − x^d (true), m.
    x_hat : ndarray (N, 2)
        The controller's EE estimate, m.
    c, c_raw : ndarray (N, 3)
        Applied torques and the torques before the limit, N·m (held over [t_k, t_{k+1})).
    null_torque : ndarray (N)
        η̂(q)ᵀc at the true q (signed), N·m; ``c_null`` = η̂ η̂ᵀ c (N, 3); ``prestress`` = |η̂ᵀc|.
    null_torque_est : ndarray (N)
        η̂(q̂)ᵀc at the controller's estimate, N·m.
    pair, pair_det, cond_J1, mode : ndarray (N)
        Controller diagnostics (see ``control_step.SIGNAL_LAYOUT``).
    dq_a : ndarray (N, 3)
        Wrapped actuator angle change over [t_k, t_{k+1}), rad (for the mechanical work).
    Ts, R_a, k_t : float
        Sample period (s) and the motor constants of the energy proxy (Ω, N·m/A).
    prediction : ndarray (3) or None
        First-order rest torque of decentralised PD at the final setpoint (chapter (13)–(14), corrected), N·m.
    failed : bool
        True if the run stopped early; ``stop_reason`` says why.
    """

    t: np.ndarray
    q_meas: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    ref: np.ndarray
    q_des: np.ndarray
    ee_error: np.ndarray
    x_hat: np.ndarray
    c: np.ndarray
    c_raw: np.ndarray
    null_torque: np.ndarray
    c_null: np.ndarray
    prestress: np.ndarray
    null_torque_est: np.ndarray
    pair: np.ndarray
    pair_det: np.ndarray
    cond_J1: np.ndarray
    mode: np.ndarray
    dq_a: np.ndarray
    Ts: float
    R_a: float
    k_t: float
    prediction: object = None
    failed: bool = False
    stop_reason: str = ''

    def metrics(self):
        """Headline figures, see :func:`robust_control_ros.ra_pkm.metrics.summary`."""
        return metrics.summary(self)


def simulate(plant, controller, reference, Ts, duration, *, switches=(), motor=None, prediction=None):
    """Run the closed loop for ``duration`` s from the plant's current state.

    Parameters
    ----------
    plant : RaPkmPlant
    controller : RaPkmController
    reference : callable
        t ↦ (x^d, ẋ^d, ẍ^d) (6 numbers).
    Ts : float
        Sample period, s.
    duration : float
        Simulated time, s.
    switches : sequence of (float, str)
        Mode switches (time in s, mode name), applied before the first sample at or after that time.
    motor : MotorConstants, optional
        For the energy proxy (default ``config/ra_pkm/params.yaml``).
    prediction : ndarray (3), optional
        Stored in the log for ``rest_torque_prediction_error``.

    Returns
    -------
    RaPkmLog
    """
    motor = load_motor_constants() if motor is None else motor
    n = int(round(duration / Ts))
    pp = plant.params.vector()
    pm = controller.params.vector()
    rows = np.full((n, WIDTH), np.nan)
    pending = sorted(switches)
    stop = ''
    t0 = plant.t
    k_done = 0
    q_end = None
    for k in range(n):
        t = t0 + k * Ts
        while pending and pending[0][0] <= t + 1e-12:
            controller.set_mode(pending.pop(0)[1])
        m = plant.measure()
        r = reference(t)
        try:
            c = controller.update(t, m, r)
        except CommandError as exc:
            stop = f'controller refused at t = {t:.6g} s: {exc}'
            break
        _record_into(pp, pm, t, m, plant.q, plant.qd, plant.state, r, controller.signal_vector, c, rows[k])
        k_done = k + 1
        try:
            plant.step(c, Ts)
        except PlantLeftWorkspace as exc:
            stop = str(exc)
            q_end = None          # the failed step did no work
            break
        q_end = plant.q
    return log_from_array(rows[:k_done], q_end, Ts, motor, prediction, stop)


def record_row(plant_params, model_params, t, measurement, q, qd, s, reference, signals, c):
    """One sample's record row (layout ``C_*``) from what the plant and the controller know at t_k.

    The plant side gives the true q, q̇ (6 each) and EE state s (4); the controller side the measurement (6),
    the reference (6), its signal vector and the torque c (3).  Used by the batch loop and, on recorded
    topics, by the ROS run report, so both give the same log.
    """
    row = np.full(WIDTH, np.nan)
    _record_into(plant_params.vector(), model_params.vector(), float(t), np.ascontiguousarray(measurement, float),
                 np.ascontiguousarray(q, float), np.ascontiguousarray(qd, float), np.ascontiguousarray(s, float),
                 np.ascontiguousarray(reference, float), np.ascontiguousarray(signals, float),
                 np.ascontiguousarray(c, float), row)
    return row


def log_from_array(a, q_end, Ts, motor, prediction=None, stop=''):
    """The :class:`RaPkmLog` of record rows ``a`` (N, WIDTH).

    Parameters
    ----------
    a : ndarray (N, WIDTH)
        Rows of :func:`record_row`, one per sample.
    q_end : ndarray (6) or None
        True q after the last held step (None: the last step did no work, e.g. it failed).
    Ts : float
        Sample period, s.
    motor : MotorConstants
    prediction : ndarray (3), optional
    stop : str
        Why the run stopped early ('' for a complete run).
    """
    q = a[:, C_Q:C_Q + 6]
    # angle change over each held step (for the exact ZOH work); the step that failed did no work
    q_next = np.vstack((q[1:, :3], (q[-1:, :3] if q_end is None else np.asarray(q_end)[None, :3])))
    dq = (q_next - q[:, :3] + np.pi) % (2 * np.pi) - np.pi
    null = a[:, C_NULL]
    x = a[:, C_S:C_S + 2]
    ref = a[:, C_REF:C_REF + 6]
    return RaPkmLog(t=a[:, C_T], q_meas=a[:, C_QM:C_QM + 6], q=q, qd=a[:, C_QD:C_QD + 6], x=x, xd=a[:, C_S + 2:C_S + 4],
                    ref=ref, q_des=a[:, C_QDES:C_QDES + 3], ee_error=x - ref[:, :2], x_hat=a[:, C_XHAT:C_XHAT + 2],
                    c=a[:, C_C:C_C + 3], c_raw=a[:, C_CRAW:C_CRAW + 3], null_torque=null,
                    c_null=a[:, C_ETA:C_ETA + 3] * null[:, None], prestress=np.abs(null),
                    null_torque_est=a[:, C_NULL_EST], pair=a[:, C_PAIR], pair_det=a[:, C_PAIR_DET],
                    cond_J1=a[:, C_COND], mode=a[:, C_MODE], dq_a=dq, Ts=float(Ts), R_a=motor.R_a, k_t=motor.k_t,
                    prediction=prediction, failed=bool(stop), stop_reason=stop)




def reference_of(spec):
    """Reference object of a scenario's ``reference`` mapping (already checked by the scenario loader)."""
    if spec['kind'] == 'setpoint':
        return SetpointReference(spec['x'])
    return TriangleReference(spec['radius'], spec['t_start'], spec['motion_time'])


def build(scenario, case=None):
    """Plant, controller, reference, Ts, switches and PD rest prediction of one scenario case.

    Returns
    -------
    dict
        ``plant``, ``controller``, ``reference``, ``Ts``, ``duration``, ``switches``, ``prediction``.
    """
    if not hasattr(case, 'plant'):
        case = scenario.case(case)
    model = load_mechanism_params(variant=scenario.model_variant)
    pl = case.plant
    plant_params = model if pl['base_offsets'] is None else model.with_base_offsets(pl['base_offsets'])
    reference = reference_of(scenario.reference)
    x0 = reference(0.0)[:2] if scenario.initial is None else np.asarray(scenario.initial)
    plant = RaPkmPlant(plant_params, x0, n_sub=pl['n_sub'], offset=pl['offset'], quantization=pl['quantization'])
    config = load_controller_config(case.controller)
    controller = RaPkmController(model, config)
    final_mode = case.switches[-1][1] if case.switches else config.mode
    prediction = None
    if final_mode == 'pd':
        x_end = reference(scenario.duration)[:2]
        prediction = analysis.linear_rest_prestress(model.vector(), x_end, config.gains_of('pd')[0], pl['offset'],
                                                    plant_params.vector())['c']
    return {'plant': plant, 'controller': controller, 'reference': reference, 'Ts': config.Ts,
            'duration': scenario.duration, 'switches': case.switches, 'prediction': prediction}


def run(scenario, case=None):
    """Simulate one case of a scenario (name, path or RaPkmScenario); returns its RaPkmLog."""
    if isinstance(scenario, str):
        from robust_control_ros.ra_pkm.scenarios import load_ra_pkm_scenario
        scenario = load_ra_pkm_scenario(scenario)
    b = build(scenario, case)
    return simulate(b['plant'], b['controller'], b['reference'], b['Ts'], b['duration'], switches=b['switches'],
                    prediction=b['prediction'])


def check(scenario):
    """Run every case of a scenario and evaluate its criteria.

    Returns
    -------
    (dict, list of CriterionResult)
        Case name -> RaPkmLog, and the results (pass/fail per criterion and case).
    """
    if isinstance(scenario, str):
        from robust_control_ros.ra_pkm.scenarios import load_ra_pkm_scenario
        scenario = load_ra_pkm_scenario(scenario)
    logs = {case.name: run(scenario, case) for case in scenario.cases}
    return logs, metrics.evaluate(logs, scenario.criteria)
