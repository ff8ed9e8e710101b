"""Online estimators: one sample in, the current estimate out (docs/interfaces.md, "Parameter estimation").

A node feeds samples one at a time with :meth:`OnlineEstimator.update` ``(t, sample) -> Estimate`` and offers
:meth:`reset` and :meth:`freeze` as services; a batch run feeds the recorded arrays through the same object
(:func:`run_online`).  Per sample the estimator aligns the input delay, rejects bad samples (counting each
reason), keeps the lag chain of contiguous valid entries, and updates RLS/RIV.  Every ``status_period`` it
recovers the physical values with their covariance, checks excitation, and runs the status machine:
INIT during the warm-up, CONVERGING, CONVERGED, POOR_EXCITATION (published values held at the last
well-excited ones, forgetting off), FROZEN (service), INVALID (implausible θ: last valid values held).
"""
import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.estimation import codes
from robust_control_ros.estimation.config import EstimatorConfig, estimator_config, flux_gain
from robust_control_ros.estimation.dc_motor import InServiceModel, LockedRotorModel, MechanicalModel
from robust_control_ros.estimation.persistency import SlidingMoments, SlidingStats
from robust_control_ros.estimation.pmsm_dq import FluxObserver, ModeAModel, ModeBModel
from robust_control_ros.estimation.recursive import OUTLIER, UPDATED, RecursiveEstimator
from robust_control_ros.estimation.regression import psd_clip
from robust_control_ros.estimation.samples import SampleGate
from robust_control_ros.estimation.signals import default_fields

__all__ = ['DC_MODELS', 'Estimate', 'OnlineEstimator', 'OnlineDcEstimator', 'OnlinePmsmEstimator',
           'make_online_estimator', 'run_online']

DC_MODELS = {'dc_locked_rotor': LockedRotorModel, 'dc_mechanical': MechanicalModel,
             'dc_motor_inservice': InServiceModel}


@dataclass(frozen=True, eq=False)
class Estimate:
    """What an estimator publishes (the fields of the ``estimates`` topic, docs/interfaces.md).

    Attributes
    ----------
    t : float
        Time of the last sample that went into it, s.
    plant_model, method : str
    names, units : tuple of str
    values, std_dev : numpy.ndarray
        Physical values and standard deviations (NaN: not identified).
    covariance : numpy.ndarray
        Physical covariance (symmetric PSD).
    raw_theta, raw_covariance : numpy.ndarray
        Regression parameters and their covariance, normalised units.
    status : str
        One of :data:`~robust_control_ros.estimation.codes.STATUSES`.
    pe_min_eig, pe_condition, residual_rms : float
        Excitation metrics of the last window and the equation-error rms in the units of y.
    samples_used, samples_rejected, gaps : int
    warnings : tuple of str
        Current warning codes.
    rejected : dict
        Rejection code -> count since the last reset.
    extra : dict
        Plant-model diagnostics (e.g. the PMSM coupling gate, Mode-A predictor error).
    samples_before_excitation : int
        Valid samples since the reset that came before the first excited one and so did not update (DC models,
        ``limits.u_start``).
    """

    t: float
    plant_model: str
    method: str
    names: tuple
    units: tuple
    values: np.ndarray
    std_dev: np.ndarray
    covariance: np.ndarray
    raw_theta: np.ndarray
    raw_covariance: np.ndarray
    status: str
    pe_min_eig: float
    pe_condition: float
    residual_rms: float
    samples_used: int
    samples_rejected: int
    gaps: int
    warnings: tuple
    rejected: dict
    extra: dict = field(default_factory=dict)
    samples_before_excitation: int = 0

    @property
    def status_code(self):
        return codes.STATUS_CODES[self.status]

    def value(self, name):
        return float(self.values[self.names.index(name)])

    def std(self, name):
        return float(self.std_dev[self.names.index(name)])

    def as_dict(self):
        """Plain-Python content (for reports and diagnostics)."""
        return {'t': self.t, 'plant_model': self.plant_model, 'method': self.method, 'status': self.status,
                'values': dict(zip(self.names, map(float, self.values))),
                'std_dev': dict(zip(self.names, map(float, self.std_dev))),
                'units': dict(zip(self.names, self.units)), 'pe_min_eig': self.pe_min_eig,
                'pe_condition': self.pe_condition, 'residual_rms': self.residual_rms,
                'samples_used': self.samples_used, 'samples_rejected': self.samples_rejected, 'gaps': self.gaps,
                'samples_before_excitation': self.samples_before_excitation,
                'warnings': list(self.warnings), 'rejected': dict(self.rejected), 'extra': dict(self.extra)}


class OnlineEstimator:
    """Base of the online estimators: sample gate, lag chain, RLS/RIV, counters and the status machine.

    Use :func:`make_online_estimator` to build the one of a plant model.
    """

    #: physical values that take part in the convergence test (names)
    convergence_names = ()

    def __init__(self, config, model, *, fields=None, backend='numba'):
        self.config = config
        self.model = model
        self.plant_model = config.plant_model
        self.Ts = config.sample_time
        self.roles = model.roles
        self.fields = default_fields(self.plant_model)
        self.fields.update(fields or {})
        self._keys = [self.fields.get(r, r) for r in self.roles]
        self._optional = [r not in model.required_roles for r in self.roles]
        limits = {k: config.get(f'limits.{k}') for k in ('u_sat', 'i_clip')}
        self.gate = SampleGate(self.roles, self.Ts, config['sample_time_tolerance'], config['input_delay_samples'],
                               limits)
        self.hist = deque(maxlen=model.online_lag + 1)
        self.lam = config.forgetting
        self.warmup = config.samples('warmup_time')
        self.status_every = config.samples('status_period')
        self.window = config.samples('pe.window')
        self.backend = backend
        for name in config['bounds']:
            if name not in self.names:
                raise ConfigError(f'estimator.bounds.{name}', f'is not a parameter of {self.plant_model} '
                                                              f'(names: {", ".join(self.names)})')
        self.rec = RecursiveEstimator(model.initial_theta(), config['p0'], forgetting=self.lam,
                                      trace_max=config['trace_max'], outlier_sigma=config['outlier_sigma'],
                                      instrumental=config['estimator'] == 'riv', backend=backend)
        self.reset()

    # ------------------------------------------------------------------ identity
    @property
    def names(self):
        return tuple(self.model.names)

    @property
    def units(self):
        return tuple(self.model.units)

    @property
    def method(self):
        return self.config['estimator']

    # ------------------------------------------------------------------ services
    def reset(self):
        """Back to the guesses: θ, P, buffers, counters and status (the node's ``~/reset``)."""
        self.rec.reset()
        self.gate.reset()
        self.hist.clear()
        self.frozen = False
        self.rejected = {code: 0 for code in codes.REJECTIONS}
        self.samples_used = 0
        self.samples_rejected = 0
        self.samples_before_excitation = 0
        self.n_samples = 0
        self._poor = False
        self._pe = (0.0, math.inf)
        self._pe_codes = ()
        self._rate = SlidingStats(1, self.window)
        self._moments = SlidingMoments(len(self.model.mandatory), self.window)
        self._history = deque()
        self._good = None            # last published (values, std, cov) with good status
        self._status = 'INIT'
        self._t = math.nan
        self._reset_model()
        self._estimate = self._build(math.nan, *self._recovered(), 'INIT', ())

    def _reset_model(self):
        pass

    def freeze(self, on=True):
        """Stop (True) or resume (False) updating; the estimate keeps being returned (the node's ``~/freeze``)."""
        self.frozen = bool(on)
        self._refresh(self._t)
        return self._estimate

    @property
    def estimate(self):
        return self._estimate

    # ------------------------------------------------------------------ input
    def _parse(self, sample):
        if isinstance(sample, dict):
            values = []
            for key, optional in zip(self._keys, self._optional):
                if key in sample:
                    v = sample[key]
                elif optional:
                    v = 0.0
                else:
                    raise CommandError(f'sample has no {key!r} (needs {", ".join(self._keys)})')
                values.append(v)
            flags = sample.get('flags', 0)
            seq = sample.get('seq')
        else:
            values = list(sample)
            if len(values) != len(self.roles):
                raise CommandError(f'sample must have {len(self.roles)} entries {self.roles}, got {len(values)}')
            flags, seq = 0, None
        try:
            values = tuple(float(v) for v in values)
            flags = int(flags) if flags is not None and math.isfinite(float(flags)) else codes.FLAG_INVALID
            seq = None if seq is None else int(seq)
        except (TypeError, ValueError):
            raise CommandError(f'sample entries must be numbers, got {sample!r}') from None
        return values, flags, seq

    def update(self, t, sample):
        """Process one sample; returns the current :class:`Estimate` (refreshed every ``status_period``).

        Parameters
        ----------
        t : float
            Sample time, s (strictly increasing; otherwise OUT_OF_ORDER).
        sample : dict or sequence
            ``{label: value}`` with the labels of :mod:`~robust_control_ros.estimation.signals` (optional
            ``flags``, ``seq``), or the values in the order of :attr:`roles`.

        Raises
        ------
        CommandError
            For a sample that is not numbers or lacks a required signal; nothing changes then.
            Non-finite values are not an error: the sample is rejected and counted (NONFINITE_INPUT).
        """
        values, flags, seq = self._parse(sample)
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise CommandError(f'sample time must be a number, got {t!r}') from None
        if not math.isfinite(t):
            raise CommandError(f'sample time must be finite, got {t!r}')
        if self.frozen:
            return self._estimate
        entry, ok, reasons, gap = self.gate.push(t, values, flags, seq)
        if entry is None:
            self.rejected[codes.OUT_OF_ORDER] += 1
            self.samples_rejected += 1
            return self._estimate
        self._t = t
        self.n_samples += 1
        if gap:
            self.hist.clear()
            self._on_gap()
        bad = False
        for r in reasons:
            self.rejected[r] += 1
            if r != codes.GAP:
                bad = True
        if ok:
            own = self.model.online_reasons(entry)
            for r in own:
                self.rejected[r] += 1
                bad = True
            ok = not own
        if bad:
            self.samples_rejected += 1
        self._rate.push((1.0 if bad else 0.0,))
        if ok:
            self.hist.append(entry)
            self._on_entry(t, entry)
            if self._before_excitation(entry):
                self.samples_before_excitation += 1
            elif len(self.hist) == self.hist.maxlen:
                self._update_row()
        else:
            self.hist.clear()
            self._on_gap()
        if self.n_samples % self.status_every == 0:
            self._refresh(t)
        return self._estimate

    def _on_gap(self):
        pass

    def _on_entry(self, t, entry):
        pass

    def _before_excitation(self, entry):
        """True while the experiment has not begun: the sample joins the lag chain but does not update."""
        return False

    def _row(self):
        return self.model.online_row(self.hist)

    def _active(self):
        return None

    def _update_row(self):
        y, phi, z = self._row()
        warm = self.rec.n_updates < self.warmup
        self.rec.outlier_test = not warm
        if warm or not self.rec.instrumental:
            z = None            # RLS (and RLS during the Mode B warm-up; θ, P carried over)
        code = self.rec.update(y, phi, z, forgetting=1.0 if self._poor else self.lam, active=self._active())
        if code == UPDATED:
            self.samples_used += 1
            self._moments.push(phi)
            self._after_update(y, phi, z)
        elif code == OUTLIER:
            self.rejected[codes.OUTLIER] += 1
            self.samples_rejected += 1

    def _after_update(self, y, phi, z):
        pass

    # ------------------------------------------------------------------ status
    def _pe_state(self):
        """``(poor, codes, pe_min_eig, pe_condition)`` over the last window (plant model specific)."""
        min_eig, cond = self._moments.pe(self.model.mandatory)
        if not self._moments.full:
            return False, (), min_eig, cond
        poor = min_eig < self.config['pe.min_eig'] or cond > self.config['pe.max_cond']
        return poor, ((codes.POOR_EXCITATION,) if poor else ()), min_eig, cond

    def _recovered(self):
        """``(values, std, cov, ok)`` of the current θ in the names of this estimator."""
        values, J, ok = self.model.recover(self.rec.theta)
        if not ok:
            n = len(values)
            return values, np.full(n, np.nan), np.full((n, n), np.nan), False
        cov = J @ self.rec.covariance() @ J.T + self.model.extra_covariance(self.rec.theta)
        cov, _ = psd_clip(cov)
        return values, np.sqrt(np.diag(cov)), cov, True

    def _in_bounds(self, values):
        for name, (lo, hi) in self.config['bounds'].items():
            v = values[self.names.index(name)]
            if (lo is not None and v < lo) or (hi is not None and v > hi):
                return False
        return True

    def _model_warnings(self, values, std):
        return ()

    def _converged(self, t, values, std):
        """Converged: relative change over ``convergence.window`` and relative std below their limits."""
        window = self.config['convergence.window']
        self._history.append((t, values.copy()))
        while self._history and self._history[0][0] < t - window - 1e-12:
            self._history.popleft()
        if self._history[0][0] > t - window + self.Ts * self.status_every * 0.5:
            return False  # not a full window of history yet
        idx = [self.names.index(n) for n in self.convergence_names if np.isfinite(std[self.names.index(n)])]
        if not idx:
            return False
        now = values[idx]
        if not np.all(np.isfinite(now)) or np.any(now == 0.0):
            return False
        past = np.array([v for _, v in self._history])[:, idx]
        change = float(np.max(np.abs(past - now) / np.abs(now)))
        rel_std = float(np.max(std[idx] / np.abs(now)))
        return change < self.config['convergence.rel_change'] and rel_std < self.config['convergence.rel_std']

    def _refresh(self, t):
        values, std, cov, ok = self._recovered()
        poor, pe_codes, min_eig, cond = self._pe_state()
        self._poor = poor
        self._pe = (min_eig, cond)
        warnings = list(pe_codes)
        if ok and not self._in_bounds(values):
            ok = False
        if self._rate.full and self._rate.mean()[0] > self.config['high_rejection_rate']:
            warnings.append(codes.HIGH_REJECTION_RATE)
        if self.frozen:
            status = 'FROZEN'
            warnings.append(codes.FROZEN)
        elif self.rec.n_updates < self.warmup:
            status = 'INIT'
        elif not ok:
            status = 'INVALID'
            warnings.append(codes.INVALID_PARAMETERS)
        elif poor:
            status = 'POOR_EXCITATION'
        else:
            status = 'CONVERGED' if self._converged(t, values, std) else 'CONVERGING'
        if ok and status in ('CONVERGING', 'CONVERGED', 'INIT'):
            self._good = (values, std, cov)
        if status in ('CONVERGING', 'CONVERGED') or self._good is None or (status == 'INIT' and ok):
            pub = (values, std, cov)
        else:
            pub = self._good
        self._status = status
        warnings.extend(self._model_warnings(pub[0], pub[1]))
        self._estimate = self._build(t, *pub, ok, status=status, warnings=tuple(dict.fromkeys(warnings)))

    def _extra(self):
        return {}

    def _residual_rms(self):
        return math.sqrt(self.rec.sigma2) * self._y_unit()

    def _y_unit(self):
        return 1.0

    def _build(self, t, values, std, cov, ok, status='INIT', warnings=()):
        return Estimate(t=t, plant_model=self.plant_model, method=self.method, names=self.names, units=self.units,
                        values=np.array(values, dtype=float), std_dev=np.array(std, dtype=float),
                        covariance=np.array(cov, dtype=float), raw_theta=self.rec.theta.copy(),
                        raw_covariance=self.rec.covariance(), status=status, pe_min_eig=float(self._pe[0]),
                        pe_condition=float(self._pe[1]), residual_rms=self._residual_rms(),
                        samples_used=self.samples_used, samples_rejected=self.samples_rejected,
                        gaps=self.rejected[codes.GAP], warnings=tuple(warnings), rejected=dict(self.rejected),
                        extra=self._extra(), samples_before_excitation=self.samples_before_excitation)


class OnlineDcEstimator(OnlineEstimator):
    """Online ``dc_locked_rotor`` / ``dc_mechanical`` / ``dc_motor_inservice`` ([BB] eqs. (11), (12) in RLS/RIV)."""

    def __init__(self, config, *, fields=None, backend='numba'):
        model = DC_MODELS[config.plant_model](config)
        u_start = config.get('limits.u_start')
        #: V; the first sample with |u| above it after a reset begins the experiment (estimator.yaml)
        self.u_start = 0.05 * model.U_n if u_start is None else u_start
        super().__init__(config, model, fields=fields, backend=backend)

    @property
    def convergence_names(self):
        return tuple(n for n in self.names if n != 'delay')

    def _reset_model(self):
        self._steps = SlidingStats(1, self.window)
        self._last_u = None
        self._excited = False

    def _before_excitation(self, entry):
        if not self._excited and abs(entry[0]) > self.u_start:
            self._excited = True
        return not self._excited

    def _on_gap(self):
        self._last_u = None

    def _on_entry(self, t, entry):
        u = entry[0]
        step = self._last_u is not None and abs(u - self._last_u) > 0.05 * self.model.U_n
        self._steps.push((1.0 if step else 0.0,))
        self._last_u = u

    def _pe_state(self):
        poor, pe_codes, min_eig, cond = super()._pe_state()
        if self.plant_model == 'dc_locked_rotor' and self._steps.full:
            steps = self._steps.mean()[0] * self._steps.count
            if steps < self.config['min_transitions'] - 0.5:
                poor = True
                pe_codes = tuple(dict.fromkeys(pe_codes + (codes.POOR_EXCITATION, codes.FEW_TRANSITIONS)))
        return poor, pe_codes, min_eig, cond

    def _y_unit(self):
        return self.model._y_scale()

    def _model_warnings(self, values, std):
        if self.plant_model == 'dc_mechanical' and np.isfinite(values[0]):
            if self.model.b_share(values[0]) < self.config['b_share_min']:
                return (codes.B_SHARE_LOW,)
        return ()


class OnlinePmsmEstimator(OnlineEstimator):
    """Online ``pmsm_dq``: Mode B (default) or Mode A, with the flux observer (M-50c).

    Parameters
    ----------
    config : EstimatorConfig
    extra_flux_gains : sequence of float
        Further k_app values (H) of flux observers run on the same data as diagnostics
        (S3 compares 2e-5 and 2); their Φ̂ are in ``estimate.extra['Phi_extra']``.
    """

    def __init__(self, config, *, fields=None, backend='numba', extra_flux_gains=()):
        self.mode_a = config['pmsm.method'] == 'mercorelli_faithful'
        model = ModeAModel(config) if self.mode_a else ModeBModel(config)
        self.pole_pairs = config['known.pole_pairs']
        self.isotropic = config['pmsm.isotropic']
        self.extra_flux_gains = tuple(float(k) for k in extra_flux_gains)
        omega_n = config['flux.omega_n']
        self.omega_min = config['flux.omega_min_ratio'] * omega_n if omega_n is not None else 0.0
        fields = dict(fields or {})
        super().__init__(config, model, fields=fields, backend=backend)
        if self.mode_a and config['estimator'] != 'rls':
            raise ConfigError('estimator.estimator', 'Mode A (mercorelli_faithful) is RLS: set estimator: rls')

    # ------------------------------------------------------------------ identity
    @property
    def names(self):
        base = ('R_s', 'L_d', 'L_q', 'Phi')
        return base + ('L_dq',) if self.isotropic else base

    @property
    def units(self):
        base = ('Ohm', 'H', 'H', 'Wb')
        return base + ('H',) if self.isotropic else base

    @property
    def method(self):
        return self.model.method

    @property
    def convergence_names(self):
        return ('R_s', 'L_d', 'L_q')

    # ------------------------------------------------------------------ per-sample parts
    def _parse(self, sample):
        if isinstance(sample, dict) and 'omega_el' not in sample:
            key = self.fields.get('omega', 'omega')
            if key in sample:
                sample = dict(sample)
                try:
                    sample['omega_el'] = float(sample[key]) * self.pole_pairs
                except (TypeError, ValueError):
                    raise CommandError(f'sample entry {key!r} must be a number') from None
        return super()._parse(sample)

    def _reset_model(self):
        c = self.config
        L_q0 = c['initial.Lq0'] if c['initial.Lq0'] is not None else c['initial.L0']
        k_app = flux_gain(c, L_q0)
        self.flux = FluxObserver(k_app, self.Ts, self.omega_min, c['initial.Phi0'])
        self.flux_extra = [FluxObserver(k, self.Ts, self.omega_min, c['initial.Phi0'])
                           for k in self.extra_flux_gains]
        self._flux_extra_stats = [SlidingStats(1, self.window) for _ in self.extra_flux_gains]
        self._flux_stats = SlidingStats(1, self.window)
        self._op_stats = SlidingStats(3, self.window)       # i_d, i_q, ω of accepted entries
        self._gate_stats = SlidingStats(3, self.window)     # c, i_q, ω
        self._cross = SlidingMoments(2, self.window, cross=True)
        self._gate_open = False
        self._gate_updates = 0
        self._phys = None            # (R, L_d, L_q) of the last plausible θ
        self._L_hat = c['initial.L0']
        self._pred = None
        self._pred_stats = SlidingStats(1, self.window)
        self._e_post = 0.0
        self._nominal = False

    def _on_gap(self):
        self.flux.eta = None
        for f in self.flux_extra:
            f.eta = None
        self._pred = None
        self._e_post = 0.0

    def _on_entry(self, t, entry):
        u_d, u_q, i_d, i_q, w = entry
        self._op_stats.push((i_d, i_q, w))
        if len(self.hist) >= 2:
            _, _, _, iq1, w1 = self.hist[-2]
            self._gate_stats.push((0.5 * (w * i_q + w1 * iq1), i_q, w))
        enabled = (t >= self.config['flux.enable_after'] and self._phys is not None
                   and self._estimate.status not in ('POOR_EXCITATION', 'INVALID'))
        if self._phys is not None:
            R, L_d, L_q = self._phys
            psi = self.flux.update(u_q, i_d, i_q, w, R, L_d, L_q, enabled)
            if self.flux.eta is not None:
                self._flux_stats.push((psi,))
            for f, st in zip(self.flux_extra, self._flux_extra_stats):
                f.update(u_q, i_d, i_q, w, R, L_d, L_q, enabled)
                if f.eta is not None:
                    st.push((f.psi,))

    def _row(self):
        return self._row_a() if self.mode_a else self._row_b()

    def _row_b(self):
        m = self.model
        h = self.hist
        L = m.lag
        u_d, _, i_d, i_q, w = h[-1]
        _, _, i_d1, i_q1, w1 = h[-2]
        c = 0.5 * (w * i_q + w1 * i_q1)
        phi = np.array([i_d1 / m.I_n, u_d / m.U_n, c / m.C_n])
        _, _, i_dL, i_qL, wL = h[-1 - L]
        _, _, _, i_qL1, wL1 = h[-2 - L]
        u_dL = h[-L][0]
        z = np.array([i_dL / m.I_n, u_dL / m.U_n, 0.5 * (wL * i_qL + wL1 * i_qL1) / m.C_n])
        return i_d / m.I_n, phi, z

    def _row_a(self):
        m = self.model
        u_d, _, i_d, i_q, w = self.hist[-1]
        _, _, i_d1, i_q1, w1 = self.hist[-2]
        c = 0.5 * (w * i_q + w1 * i_q1)
        v_d = u_d + c * self._L_hat          # virtual decoupling with L̂(k−1) ([M] eq. 12)
        cols = [i_d1 / m.I_n, v_d / m.U_n]
        if m.els:
            cols.append(self._e_post)
        self._v_d = v_d
        return i_d / m.I_n, np.array(cols), None

    def _active(self):
        if self.mode_a or self._gate_open:
            return None
        return _HOLD_COUPLING

    def _after_update(self, y, phi, z):
        zz = phi if z is None else z
        self._cross.push(phi[:2], zz[:2])
        if not self.mode_a and self._gate_open:
            self._gate_updates += 1
        if self.mode_a:
            th = self.rec.theta
            alpha, beta = th[0], th[1] * self.model.theta_scale()[1]
            e_post = y - float(phi @ th)
            self._e_post = e_post
            if 0.0 < alpha < 1.0 and beta > 0.0:
                L = (self.Ts * alpha / beta) if not self.model.recover_zoh else \
                    -((1.0 - alpha) / beta) * self.Ts / math.log(alpha)
                if L > 0.0:
                    self._L_hat = L
            i_d = y * self.model.I_n
            if self._pred is None:
                self._pred = i_d
            else:
                self._pred = alpha * self._pred + beta * self._v_d
            self._pred_stats.push((i_d - self._pred,))

    # ------------------------------------------------------------------ status
    def _gate(self):
        """Coupling gate (the package's rule: at standstill ω i_q is noise and L_q would echo its guess): rms_W(ω i_q) ≥
        k_c(σ_ω rms(i_q) + rms(ω) σ_i), else |ω| ≥ ω_min."""
        if self.mode_a or self._gate_stats.count == 0:
            return False
        ms = self._gate_stats.mean_square()
        rms_c, rms_iq, rms_w = (math.sqrt(v) for v in ms)
        s_i, s_w = self.config['noise.current'], self.config['noise.speed']
        if s_i is not None and s_w is not None:
            return rms_c >= self.config['pmsm.coupling_kc'] * (s_w * rms_iq + rms_w * s_i)
        return rms_w >= self.omega_min if self.omega_min > 0.0 else True

    def _pe_state(self):
        """NO_D_AXIS_EXCITATION from std_W(i_d), POOR from the predicted spread of R̂ (not the correlation metric)."""
        min_eig, cond = self._moments.pe(self.model.mandatory)
        if not self._op_stats.full:
            return False, (), min_eig, cond
        out = []
        std_id = float(self._op_stats.std()[0])
        sigma_i = self.config['noise.current'] or 0.0
        if std_id < max(0.02 * self.model.I_n, 5.0 * sigma_i):
            out += [codes.POOR_EXCITATION, codes.NO_D_AXIS_EXCITATION]
        if not self.mode_a and self._cross.full:
            rel = self.model.rel_std_R(self.rec.sigma2, self._cross.zp, self._cross.zz, self.rec.theta)
            if not rel <= self.config['pe.max_rel_std_R']:
                out.append(codes.POOR_EXCITATION)
        out = tuple(dict.fromkeys(out))
        return bool(out), out, min_eig, cond

    def _recovered(self):
        m = self.model
        th = self.rec.theta
        if self.mode_a:
            values2, J, ok = m.recover(th)
            R, L = values2
            cov2 = J @ self.rec.covariance() @ J.T if ok else np.full((2, 2), np.nan)
            phys = np.array([R, L, L])
            cov = np.full((3, 3), np.nan)
            if ok:
                cov = np.array([[cov2[0, 0], cov2[0, 1], cov2[0, 1]], [cov2[1, 0], cov2[1, 1], cov2[1, 1]],
                                [cov2[1, 0], cov2[1, 1], cov2[1, 1]]])
        else:
            phys, J, ok = m.recover(th)
            cov = J @ self.rec.covariance() @ J.T if ok else np.full((3, 3), np.nan)
        if ok:
            self._phys = tuple(float(v) for v in phys)
            cov, _ = psd_clip(cov)
        lq_identified = self.mode_a or self._gate_updates >= self.warmup
        self._gate_open = self._gate()
        psi = self.flux.psi
        # flux uncertainty: window ripple plus the propagated part (ī_q/ω̄)²σ_R² + ī_d²σ_Ld² (delta method)
        ripple = float(self._flux_stats.std()[0]) if self._flux_stats.count > 1 else math.nan
        i_d_m, i_q_m, w_m = self._op_stats.mean() if self._op_stats.count else (0.0, 0.0, 0.0)
        sR2, sL2 = (cov[0, 0], cov[1, 1]) if ok else (math.nan, math.nan)
        prop = (i_q_m / w_m) ** 2 * sR2 + i_d_m ** 2 * sL2 if abs(w_m) > 0.0 else math.nan
        s_psi = math.sqrt(ripple ** 2 + prop) if math.isfinite(ripple) and math.isfinite(prop) else math.nan
        n = len(self.names)
        values = np.full(n, np.nan)
        full = np.full((n, n), np.nan)
        values[:3] = phys
        values[3] = psi
        full[:3, :3] = cov
        full[3, 3] = s_psi ** 2 if math.isfinite(s_psi) else math.nan
        if not lq_identified:
            full[2, :] = np.nan
            full[:, 2] = np.nan
        if self.isotropic:
            src = 2 if (lq_identified and self._gate_open) else 1
            values[4] = values[src]
            full[4, 4] = full[src, src]
        std = np.sqrt(np.diag(full))
        return values, std, full, ok

    def _model_warnings(self, values, std):
        out = []
        lq_identified = self.mode_a or self._gate_updates >= self.warmup
        if not lq_identified:
            out.append(codes.LQ_NOT_IDENTIFIED)
        elif (self.isotropic and not self.mode_a and self._status == 'CONVERGED' and np.isfinite(values[1])
              and np.isfinite(values[2])):
            # a consistency check of converged estimates: during the transient L_d and L_q differ anyway
            if abs(values[1] - values[2]) / values[2] > self.config['pmsm.isotropy_tol']:
                out.append(codes.SALIENCY_OR_MODEL_MISMATCH)
        return tuple(out)

    def _y_unit(self):
        return self.model.I_n

    def _extra(self):
        out = {'coupling_gate_open': bool(self._gate_open), 'flux_updates': int(self.flux.updates),
               'k_app': float(self.flux.k_app), 'window_s': self.window * self.Ts}
        if self.flux_extra:
            # a fast observer's Φ̂ is noisy sample to sample: its window mean is what the scenarios compare
            out['Phi_extra'] = {f.k_app: float(f.psi) for f in self.flux_extra}
            out['Phi_extra_mean'] = {f.k_app: float(st.mean()[0]) if st.count else math.nan
                                     for f, st in zip(self.flux_extra, self._flux_extra_stats)}
        if self.mode_a and self._pred_stats.count:
            out['predictor_rms'] = float(math.sqrt(self._pred_stats.mean_square()[0]))
        return out


_HOLD_COUPLING = np.array([1.0, 1.0, 0.0])


def make_online_estimator(config, *, fields=None, backend='numba', **kwargs):
    """The online estimator of ``config.plant_model`` (``config`` an EstimatorConfig or a plain mapping
    with ``plant_model`` and the overrides)."""
    if not isinstance(config, EstimatorConfig):
        if not isinstance(config, dict) or 'plant_model' not in config:
            raise ConfigError('estimator.plant_model', 'is required')
        raw = dict(config)
        config = estimator_config(raw.pop('plant_model'), raw)
    if config.plant_model == 'pmsm_dq':
        return OnlinePmsmEstimator(config, fields=fields, backend=backend, **kwargs)
    return OnlineDcEstimator(config, fields=fields, backend=backend)


def run_online(estimator, t, signals, flags=None, seq=None, record_every=None):
    """Feed recorded arrays through an online estimator sample by sample (batch use of the node's path).

    Parameters
    ----------
    estimator : OnlineEstimator
    t : array_like
        Sample times, s.
    signals : dict
        role -> array (the estimator's roles; see :func:`~robust_control_ros.estimation.signals.roles_from_record`).
    flags, seq : array_like, optional
    record_every : int, optional
        Keep every n-th returned estimate (default: every status refresh).

    Returns
    -------
    (Estimate, list of Estimate)
        The final estimate and the recorded history (one per refresh).
    """
    roles = estimator.roles
    cols = [np.asarray(signals[r], dtype=float) if r in signals else np.zeros(len(t)) for r in roles]
    n = len(t)
    history = []
    every = record_every or estimator.status_every
    rows = np.column_stack(cols) if cols else np.zeros((n, 0))
    last = None
    for k in range(n):
        sample = {key: rows[k, j] for j, key in enumerate(estimator._keys)}
        if flags is not None:
            sample['flags'] = flags[k]
        if seq is not None:
            sample['seq'] = seq[k]
        est = estimator.update(t[k], sample)
        if (k + 1) % every == 0 and est is not last:
            history.append(est)
            last = est
    return estimator.estimate, history
