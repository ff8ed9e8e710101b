"""Open-loop excitation of the identification experiments, as plain controller objects.

``update(t, measurement, reference) -> command`` answers the measurement of t_k with the command held on
(t_k, t_{k+1}] (ARCHITECTURE.md); ``start()`` begins the schedule at the next update, ``reset()`` returns to
idle.  Idle, a source sends its rest command (0 V; for the PMSM the current loops hold i_d* = 0 at zero
speed), so the plant stays at rest before the experiment and after it.

* :class:`VoltageSchedule` — the rig voltages u[1..n] of the locked-rotor steps or the staircase ([BB]
  §IV-B, Fig. 5 left; :func:`~robust_control_ros.identification.scenarios.voltage_schedule`).
* :class:`InjectionLoop` — the d-axis injection run on the PMSM (without d-axis
  excitation R is not identifiable): PI current loops with
  decoupling and back-EMF feed-forward from a deliberately wrong model, an outer speed PI on a speed ramp
  setting i_q*, and the i_d* square wave (the law of
  :func:`robust_control_ros.estimation.pmsm_experiment.injection_run`).  The PMSM measures the encoder angle
  and the two currents only, so the speed is the angle differenced over one period (half a period late,
  well inside the 3 Hz speed loop).
"""
import math

import numpy as np

from robust_control_ros.errors import CommandError

__all__ = ['VoltageSchedule', 'injection_references', 'InjectionLoop']


class VoltageSchedule:
    """The rig voltage of each sample of an experiment, V.

    Parameters
    ----------
    voltage : array_like
        u[0..n] (u[0] the rest value before t_0, as the batch schedules of
        :mod:`robust_control_ros.estimation.rig`); the updates after :meth:`start` send u[1], …, u[n].
    rest : float
        Command while idle and after the schedule, V.
    """

    def __init__(self, voltage, rest=0.0):
        u = np.asarray(voltage, dtype=float)
        if u.ndim != 1 or u.size < 2 or not np.all(np.isfinite(u)):
            raise CommandError('the voltage schedule must be a finite 1-D array of at least 2 samples')
        self._u = u
        self.rest = float(rest)
        self.reset()

    @property
    def length(self):
        return self._u.size - 1

    def reset(self):
        """Idle (rest command), schedule back at its start."""
        self.k = 0
        self.active = False
        self.finished = False

    def start(self):
        """Begin the schedule with the next update."""
        self.k = 0
        self.active = True
        self.finished = False

    def update(self, t, measurement=None, reference=None):
        """The voltage to hold on (t_k, t_{k+1}], V (the measurement is not used: open loop)."""
        if not self.active:
            return self.rest
        self.k += 1
        if self.k >= self._u.size:
            self.active = False
            self.finished = True
            return self.rest
        return float(self._u[self.k])


def injection_references(excitation):
    """i_d* per sample of the injection run (A): alternating ``id_levels``, dwells drawn from ``dwells``."""
    from robust_control_ros.estimation.pmsm_experiment import injection_schedule
    rng = np.random.default_rng(excitation['seed'])
    return injection_schedule(rng, excitation['id_levels'], excitation['dwells'], excitation['duration'],
                              excitation['tau'])


class InjectionLoop:
    """dq current control with d-axis injection on a speed ramp, commands (u_d, u_q) in V.

    Parameters
    ----------
    motor : robust_control_ros.pmsm.params.MotorParams
        The nominal machine; the loop's model is it times (1 + ``model_error``) (wrong on purpose, as in
        scenario S3, so the estimator cannot profit from a perfect decoupling).
    excitation : dict
        Checked ``d_injection`` section (:mod:`robust_control_ros.identification.scenarios`).
    """

    def __init__(self, motor, excitation):
        self.motor = motor
        self.ex = dict(excitation)
        self.T = float(excitation['tau'])
        f = 1.0 + excitation['model_error']
        self.R_c, self.L_dc, self.L_qc, self.psi_c = motor.R * f, motor.Ld * f, motor.Lq * f, motor.psi_f * f
        wb = 2.0 * math.pi * excitation['current_bandwidth_hz']
        self.kp_d, self.kp_q, self.ki = wb * self.L_dc, wb * self.L_qc, wb * self.R_c
        ws = 2.0 * math.pi * excitation['speed_bandwidth_hz']
        self.kp_w = ws * motor.J / (motor.P * motor.psi_f)
        self.ki_w = self.kp_w * ws / 4.0
        self.id_ref = injection_references(excitation)
        self.reset()

    @property
    def length(self):
        return self.id_ref.size

    def reset(self):
        self.k = 0
        self.active = False
        self.finished = False
        self._int_d = self._int_q = self._int_w = 0.0
        self._theta_prev = None
        self._omega = 0.0
        self._t_start = 0.0
        self._omega_hold = 0.0

    def start(self):
        self.k = 0
        self.active = True
        self.finished = False

    def update(self, t, measurement, reference=None):
        """(u_d, u_q) for the measurement (θ rad mechanical, i_d A, i_q A) of t_k.

        Raises
        ------
        CommandError
            For a non-finite or wrong-size measurement; the loop state is then unchanged.
        """
        try:
            theta, i_d, i_q = (float(v) for v in measurement)
        except (TypeError, ValueError):
            raise CommandError(f'measurement must be (theta, i_d, i_q), got {measurement!r}') from None
        if not (math.isfinite(theta) and math.isfinite(i_d) and math.isfinite(i_q)):
            raise CommandError(f'measurement must be finite, got {(theta, i_d, i_q)}')
        T = self.T
        if self._theta_prev is not None:
            self._omega = (theta - self._theta_prev) / T
        self._theta_prev = theta
        ex = self.ex
        if self.active:
            tk = self.k * T
            w_ref = ex['speed_final'] * min(tk / ex['ramp_time'], 1.0) if ex['ramp_time'] > 0 else ex['speed_final']
            id_ref = float(self.id_ref[self.k])
            self.k += 1
            if self.k >= self.id_ref.size:
                self.active = False
                self.finished = True
            self._omega_hold = w_ref
        else:
            w_ref = self._omega_hold if self.finished else 0.0
            id_ref = 0.0
        lim = ex['iq_limit']
        ew = w_ref - self._omega
        self._int_w += T * ew
        iq_ref = kp = self.kp_w * ew + self.ki_w * self._int_w
        if abs(kp) > lim:                       # clamp, and stop integrating into the limit (anti-windup)
            iq_ref = math.copysign(lim, kp)
            self._int_w -= T * ew
        ed = id_ref - i_d
        eq = iq_ref - i_q
        self._int_d += T * ed
        self._int_q += T * eq
        we = self.motor.P * self._omega
        u_d = self.kp_d * ed + self.ki * self._int_d - we * self.L_qc * i_q
        u_q = self.kp_q * eq + self.ki * self._int_q + we * self.L_dc * i_d + we * self.psi_c
        return (u_d, u_q)
