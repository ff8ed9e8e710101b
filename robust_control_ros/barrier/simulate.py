"""Closed-loop opening without ROS: the same plant, controller and reference objects the nodes use.

One controller update per period at t_k = kT (Sec. VI-B): measure, sample the reference, compute δ_k,
integrate the period. Used for batch scenario runs and for the tests of the mathematics.
"""
from dataclasses import dataclass

import numpy as np

from robust_control_ros.barrier.metrics import opening_metrics

__all__ = ['ClosedLoopLog', 'simulate_opening']


@dataclass(frozen=True, eq=False)
class ClosedLoopLog:
    """Per-period record of a closed-loop run; every array has one entry per period k.

    Attributes
    ----------
    t : ndarray
        Period start t_k, s.
    delta : ndarray
        Duty cycle commanded at t_k.
    delta_applied : ndarray
        Duty cycle applied in period k (differs from ``delta`` with an actuation delay).
    theta_m, omega_m, theta_bar : ndarray
        True motor angle (rad), motor speed (rad/s) and bar angle (rad) at t_k.
    theta_m_meas, omega_m_meas : ndarray
        Sensed values the controller used, rad and rad/s.
    theta_m_ref, omega_ref : ndarray
        Reference θ_m* (rad) and r = ω_m* (rad/s) at t_k.
    i_mean, i_max, u_a_mean : ndarray
        Period-mean and peak current (A) and mean terminal voltage (V) of period k.
    u, u_s, u_ff, u_fb : ndarray
        Controller's requested, saturated, feed-forward and feedback voltages, V.
    impact : Impact or None
        First contact with the open stop.
    params : BarrierParams
        Parameters of the plant that produced the log.
    """

    t: np.ndarray
    delta: np.ndarray
    delta_applied: np.ndarray
    theta_m: np.ndarray
    omega_m: np.ndarray
    theta_bar: np.ndarray
    theta_m_meas: np.ndarray
    omega_m_meas: np.ndarray
    theta_m_ref: np.ndarray
    omega_ref: np.ndarray
    i_mean: np.ndarray
    i_max: np.ndarray
    u_a_mean: np.ndarray
    u: np.ndarray
    u_s: np.ndarray
    u_ff: np.ndarray
    u_fb: np.ndarray
    impact: object
    params: object

    def metrics(self):
        """The figures of merit, see :func:`~robust_control_ros.barrier.metrics.opening_metrics`."""
        return opening_metrics(self.t, self.omega_m, self.omega_ref, self.theta_bar, self.i_mean, self.i_max,
                               self.delta, self.impact, self.params)


_COLUMNS = ('t', 'delta', 'delta_applied', 'theta_m', 'omega_m', 'theta_bar', 'theta_m_meas', 'omega_m_meas',
            'theta_m_ref', 'omega_ref', 'i_mean', 'i_max', 'u_a_mean', 'u', 'u_s', 'u_ff', 'u_fb')


def simulate_opening(plant, controller, reference, duration=5.0):
    """Run the opening manoeuvre in closed loop for ``duration`` seconds from the plant's current state.

    Parameters
    ----------
    plant : BarrierPlant
        Normally freshly built or reset (bar at rest on the closed stop).
    controller : FeedbackLinearisingPD or ProductionPD
        Any object with ``update(t, measurement, ref) -> BarrierCommand``.
    reference : BarrierReference
        Sampled at each period start (held beyond its end).
    duration : float
        Simulated time, s; round(duration/T) periods are run (500 for the 5 s of the paper's OCP horizon).

    Returns
    -------
    ClosedLoopLog
    """
    n = int(round(duration / plant.T))
    log = {name: np.empty(n) for name in _COLUMNS}
    for k in range(n):
        t = plant.t
        measurement = plant.measure()
        ref = reference.sample(t)
        command = controller.update(t, measurement, ref)
        record = plant.step(command.delta)
        row = (t, command.delta, record.delta_applied, record.theta_m, record.omega_m, record.theta_bar,
               measurement.theta_m, measurement.omega_m, ref.theta_m, ref.omega_m, record.i_mean, record.i_max,
               record.u_a_mean, command.u, command.u_s, command.u_ff, command.u_fb)
        for name, value in zip(_COLUMNS, row):
            log[name][k] = value
    return ClosedLoopLog(impact=plant.first_open_contact, params=plant.params, **log)
