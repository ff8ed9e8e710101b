"""The RA-PKM controller object: configuration estimate (``estimation.py``) + one of the laws of chapter Secs. 3–4,
switchable at run time, with a torque limit and a signals vector for the node (EE pose and error, antagonistic torque,
prestress).

``update(t, measurement, reference) -> c``:

* measurement: 6 numbers (q̃_a rad, q̃̇_a rad/s), or a (2, 3) array;
* reference: 6 numbers (x^d m, ẋ^d m/s, ẍ^d m/s²), or 2 (a setpoint);
* returns the torques c (3), N·m, |c_i| ≤ torque_limit, always finite.

It raises :class:`~robust_control_ros.errors.CommandError` (state untouched; the node outputs zero torque) for
a non-finite or wrong-size input, a reference out of reach, measured angles that cannot be reconciled with
one closed configuration of the model's working mode, a configuration next to a limb singularity, or a
singular minimal-coordinate model.
"""
import math

import numpy as np

from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.ra_pkm import control_step as cs
from robust_control_ros.ra_pkm import laws
from robust_control_ros.ra_pkm.control_step import N_SIGNALS, SIGNAL_LAYOUT
from robust_control_ros.ra_pkm.controller_config import ControllerConfig, load_controller_config
from robust_control_ros.ra_pkm.params import MechanismParams

__all__ = ['RaPkmController']

_MESSAGES = {
    cs.BAD_MEASUREMENT: 'measurement must be finite (got {v})',
    cs.BAD_REFERENCE: 'reference must be finite (got {v})',
    cs.REFERENCE_OUT_OF_REACH: 'reference position is out of reach',
    cs.REFERENCE_SINGULAR: 'reference position is next to a limb singularity (|sin| = {v:.3g})',
    cs.ESTIMATE_OUT_OF_REACH: 'measured angles match no reachable configuration',
    cs.ESTIMATE_NOT_FINITE: 'configuration estimate failed (singular normal equations)',
    cs.NOT_RECONCILED: ('measured angles cannot be reconciled with one closed configuration: residual {v:.3g} rad '
                        '> max_residual (working-mode flip or encoder fault?)'),
    cs.ESTIMATE_SINGULAR: 'estimated configuration is next to a limb singularity (|sin| = {v:.3g})',
    cs.LAW_SINGULAR: 'singular model at this configuration (cond(J_1) = {v:.3g})',
}


def _array(value, sizes, what):
    try:
        v = np.ascontiguousarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise CommandError(f'{what} must be numbers, got {value!r}') from None
    if v.size not in sizes:
        raise CommandError(f'{what} must have {" or ".join(map(str, sizes))} entries, got {v.size}')
    return v


class RaPkmController:
    """Decentralised PD, PD + antagonism filter, APD, CTC (redundant coordinates) and minimal-coordinate CTC.

    Parameters
    ----------
    params : MechanismParams
        The controller's model of the mechanism (it may differ from the plant's).
    config : ControllerConfig, optional
        Default: ``config/ra_pkm/controller.yaml``.

    Notes
    -----
    Every mode runs the configuration estimate, so the EE pose, error and prestress signals exist in all modes
    and a switch finds a warm estimator. A mode switch (:meth:`set_mode`) is bumpless: at the first update
    after the switch the difference δ = c_last − c_new is taken over and faded out linearly over
    ``switch_time``, so the torque step between samples is at most |δ| Ts/switch_time plus the law's own
    change. Switching again during a fade restarts it from the torque then applied.
    """

    def __init__(self, params, config=None):
        if not isinstance(params, MechanismParams):
            raise ConfigError('params', f'must be a MechanismParams, got {type(params).__name__}')
        self.params = params
        self.config = load_controller_config() if config is None else config
        if not isinstance(self.config, ControllerConfig):
            raise ConfigError('config', f'must be a ControllerConfig, got {type(self.config).__name__}')
        self._p = params.vector()
        cfg = self.config
        self._torque_limit = cfg.torque_limit
        self._gains = {m: tuple(np.array(g, dtype=float) for g in cfg.gains_of(m)) for m in laws.MODES}
        self._out = np.empty(3)
        self._sig = np.empty(N_SIGNALS)
        self._blend_new = np.empty(cs.N_BLEND)
        self._mode = laws.MODES.index(cfg.mode)
        self.reset()

    # ------------------------------------------------------------------------------------------ state
    def reset(self):
        """Forget the estimator warm start, the last output and any mode fade (the mode itself is kept)."""
        self._x_hat = np.zeros(2)
        self._has_start = False
        self._c_last = np.zeros(3)
        self._pending_switch = False
        self._blend = np.zeros(cs.N_BLEND)
        self._signals = np.full(N_SIGNALS, np.nan)
        self._signals[SIGNAL_LAYOUT['mode'][0]] = self._mode

    @property
    def mode(self):
        """Current mode name (one of :data:`~robust_control_ros.ra_pkm.laws.MODES`)."""
        return laws.MODES[self._mode]

    def set_mode(self, mode):
        """Switch the control law; the torque stays continuous (see the class notes).

        Raises
        ------
        ConfigError
            Naming ``mode`` for an unknown name (the current mode is kept).
        """
        if mode not in laws.MODES:
            raise ConfigError('mode', f'must be one of {", ".join(laws.MODES)}; got {mode!r}')
        code = laws.MODES.index(mode)
        if code != self._mode:
            self._mode = code
            self._pending_switch = self._has_start

    @property
    def torque_limit(self):
        """|c_i| limit, N·m."""
        return self._torque_limit

    def set_torque_limit(self, limit):
        """Change the torque limit (N·m, > 0). Raises ConfigError naming ``torque_limit`` otherwise."""
        if isinstance(limit, bool) or not isinstance(limit, (int, float)) or not (0.0 < limit < math.inf):
            raise ConfigError('torque_limit', f'must be a positive finite number of N m, got {limit!r}')
        self._torque_limit = float(limit)

    @property
    def x_hat(self):
        """Committed EE estimate (2), m, or None before the first update."""
        return self._x_hat.copy() if self._has_start else None

    # ------------------------------------------------------------------------------------------ update
    def update(self, t, measurement, reference):
        """One control sample; see the module docstring for the layouts.

        Returns
        -------
        numpy.ndarray (3)
            Torques, N·m.

        Raises
        ------
        CommandError
            See the module docstring; the controller's state is unchanged.
        """
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise CommandError(f'time must be a number, got {t!r}') from None
        if not math.isfinite(t):
            raise CommandError(f'time must be finite, got {t}')
        m = _array(measurement, (6,), 'measurement (q_a, qd_a)')
        r = _array(reference, (2, 6), 'reference (x, xd, xdd)')
        cfg = self.config
        kp, kd = self._gains[laws.MODES[self._mode]]
        status, value = cs.control_step(
            self._p, self._mode, kp, kd, cfg.af_form == 'command', cfg.pinv == 'svd', cfg.minimal_pair,
            cfg.iterations, cfg.tolerance, cfg.max_residual, cfg.min_limb_sine, cfg.prestress, self._torque_limit,
            cfg.switch_time, t, m, r, self._x_hat, self._has_start, self._c_last, self._pending_switch, self._blend,
            self._blend_new, self._out, self._sig)
        if status != cs.OK:
            raise CommandError(f'{self.mode}: ' + _MESSAGES[status].format(v=value))
        # commit
        self._signals, self._sig = self._sig, self._signals
        self._blend, self._blend_new = self._blend_new, self._blend
        self._x_hat[0] = self._signals[0]
        self._x_hat[1] = self._signals[1]
        self._has_start = True
        self._c_last[:] = self._out
        self._pending_switch = False
        return self._out.copy()

    # ------------------------------------------------------------------------------------------ signals
    @property
    def signal_vector(self):
        """Copy of the signals of the last successful update (layout :data:`SIGNAL_LAYOUT`; NaN before it)."""
        return self._signals.copy()

    @property
    def signals(self):
        """The signals of the last successful update as a dict (arrays for vectors, floats for scalars)."""
        out = {}
        for name, (i, n) in SIGNAL_LAYOUT.items():
            out[name] = float(self._signals[i]) if n == 1 else self._signals[i:i + n].copy()
        out['mode'] = laws.MODES[int(out['mode'])]
        return out
