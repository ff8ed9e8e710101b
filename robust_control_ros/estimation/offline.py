"""Offline identification from recorded arrays: fits, delay scan, flux, reports.

:func:`fit_record` runs one plant model on a record (a mapping of labelled arrays as the plants publish
them, see :mod:`~robust_control_ros.estimation.signals`): validation and alignment (the bad-sample rules), the batch fit
(LS/IV/OE), the delay scan over ``offline.delay_scan`` (the residual-minimising d is used and
DELAY_MISMATCH is raised when it differs from the configured one), PE metrics and the validation NRMSE.
For ``pmsm_dq`` it also estimates the flux from the q-axis equation (M-32c) by least squares over the
samples above the speed gate.
"""
import math
from dataclasses import dataclass, field

import numpy as np

from robust_control_ros.errors import ConfigError
from robust_control_ros.estimation import codes
from robust_control_ros.estimation.batch import BatchEstimate, fit_batch
from robust_control_ros.estimation.config import EstimatorConfig, estimator_config
from robust_control_ros.estimation.dc_motor import (InServiceModel, LockedRotorModel, MechanicalModel,
                                                    distinct_levels, transitions)
from robust_control_ros.estimation.pmsm_dq import ModeBModel, algebraic_flux
from robust_control_ros.estimation.samples import align_record
from robust_control_ros.estimation.signals import roles_from_record

__all__ = ['BATCH_MODELS', 'OfflineResult', 'fit_record', 'pmsm_params_mapping']

BATCH_MODELS = {'dc_locked_rotor': LockedRotorModel, 'dc_mechanical': MechanicalModel,
                'dc_motor_inservice': InServiceModel, 'pmsm_dq': ModeBModel}


@dataclass(frozen=True, eq=False)
class OfflineResult:
    """One plant model fitted on one record.

    Attributes
    ----------
    estimate : BatchEstimate
        The fit at the selected input delay (names, values, std, status, PE, NRMSE, warnings …).
    delay_scan : dict
        d -> residual rms (units of the output) of the same fit at that delay.
    configured_delay, selected_delay : int
    config : EstimatorConfig
    record : AlignedRecord
        The record aligned with the selected delay.
    flux : dict
        ``pmsm_dq`` only: ``value`` (Wb), ``std``, ``samples``.
    """

    estimate: BatchEstimate
    delay_scan: dict
    configured_delay: int
    selected_delay: int
    config: EstimatorConfig
    record: object
    flux: dict = field(default_factory=dict)

    @property
    def warnings(self):
        out = list(self.estimate.warnings)
        if self.selected_delay != self.configured_delay:
            out.append(codes.DELAY_MISMATCH)
        return tuple(dict.fromkeys(out))

    def value(self, name):
        if name == 'Phi' and self.flux:
            return self.flux['value']
        return self.estimate.value(name)

    def std(self, name):
        if name == 'Phi' and self.flux:
            return self.flux['std']
        return self.estimate.std(name)

    def report(self):
        """Plain-data report (parameters, std, covariance, PE, delay scan, NRMSE, warnings)."""
        out = self.estimate.as_dict()
        out['warnings'] = list(self.warnings)
        out['delay_scan'] = {int(d): float(r) for d, r in self.delay_scan.items()}
        out['input_delay_samples'] = {'configured': self.configured_delay, 'selected': self.selected_delay}
        out['sample_time'] = self.config.sample_time
        if self.flux:
            out['flux'] = dict(self.flux)
        return out


def _config(plant_model, config, t):
    if isinstance(config, EstimatorConfig):
        cfg = config
    else:
        cfg = estimator_config(plant_model, config or {})
    if cfg.plant_model != plant_model:
        raise ConfigError('estimator.plant_model', f'is {cfg.plant_model!r}, expected {plant_model!r}')
    if cfg['sample_time'] is None:
        t = np.asarray(t, dtype=float)
        dt = np.diff(t[np.isfinite(t)])
        if dt.size == 0:
            raise ConfigError('record.t', 'needs at least two finite sample times to infer the sample time')
        cfg = cfg.with_values(sample_time=float(np.median(dt)))
    return cfg


def _align(model, cfg, t, signals, flags, seq, delay):
    limits = {k: cfg.get(f'limits.{k}') for k in ('u_sat', 'i_clip')}
    return align_record(t, signals, sample_time=cfg.sample_time, tolerance=cfg['sample_time_tolerance'],
                        delay=delay, roles=[r for r in model.roles if r in signals], limits=limits, flags=flags,
                        seq=seq, model_rules=model.model_rules())


def _model_checks(model, cfg, record, estimate):
    """Plant-model excitation checks and the b-share warning of ``dc_mechanical``."""
    out = []
    extra = {}
    if model.plant_model == 'dc_locked_rotor':
        n_tr = transitions(record.data['voltage'][record.valid], 0.05 * model.U_n)
        extra['transitions'] = n_tr
        if n_tr < cfg['min_transitions']:
            out += [codes.POOR_EXCITATION, codes.FEW_TRANSITIONS]
    if model.plant_model == 'dc_mechanical':
        n_lv = distinct_levels(record.data['voltage'][record.valid], 0.05 * model.U_n,
                               max(1, int(0.05 / cfg.sample_time)))
        extra['levels'] = n_lv
        if n_lv < 3:
            out += [codes.POOR_EXCITATION, codes.FEW_LEVELS]
        if estimate.usable and np.isfinite(estimate.values[0]):
            share = float(model.b_share(estimate.values[0]))
            extra['b_share'] = share
            if share < cfg['b_share_min']:
                out.append(codes.B_SHARE_LOW)
    if model.plant_model == 'pmsm_dq':
        i_d = record.data['i_d'][record.valid]
        std_id = float(np.std(i_d)) if i_d.size else 0.0
        extra['std_i_d'] = std_id
        sigma_i = cfg['noise.current'] or 0.0
        if std_id < max(0.02 * model.I_n, 5.0 * sigma_i):
            out += [codes.POOR_EXCITATION, codes.NO_D_AXIS_EXCITATION]
    return out, extra


def _pmsm_flux(model, cfg, record, estimate):
    """Least-squares flux of (M-32c) over the samples above the speed gate.

    Φ = Σ ω r / Σ ω² with r = u_q − R i_q − ω L_d i_d − L_q di_q/dt (per sample, :func:`algebraic_flux`),
    i.e. the per-sample estimates weighted by ω², since their error scales as 1/ω ([M] Remark 4).
    """
    if not estimate.usable:
        return {}
    R, L_d, L_q = estimate.values[:3]
    d = record.data
    omega_n = cfg['flux.omega_n']
    w_min = cfg['flux.omega_min_ratio'] * omega_n if omega_n else 0.0
    num = den = 0.0
    n = 0
    for a, b in record.segments:
        if b - a < 3:
            continue
        sl = slice(a, b)
        phi_k = algebraic_flux(d['u_q'][sl], d['i_d'][sl], d['i_q'][sl], d['omega_el'][sl], R, L_d, L_q, model.Ts)
        w = d['omega_el'][sl]
        w_m = np.concatenate(([np.nan], 0.5 * (w[1:] + w[:-1])))
        ok = np.isfinite(phi_k) & (np.abs(w_m) >= max(w_min, 1e-9)) & (d['t'][sl] >= cfg['flux.enable_after']) \
            if 't' in d else np.isfinite(phi_k) & (np.abs(w_m) >= max(w_min, 1e-9))
        num += float(np.sum(w_m[ok] ** 2 * phi_k[ok]))
        den += float(np.sum(w_m[ok] ** 2))
        n += int(np.count_nonzero(ok))
    if den <= 0.0:
        return {'value': math.nan, 'std': math.nan, 'samples': 0}
    value = num / den
    # spread of the per-sample estimates (weighted) and the propagated R, L_d uncertainty (delta method)
    i_q_m = float(np.mean(d['i_q'][record.valid]))
    i_d_m = float(np.mean(d['i_d'][record.valid]))
    w_mean = float(np.mean(np.abs(d['omega_el'][record.valid])))
    var_prop = (i_q_m / w_mean) ** 2 * estimate.std_dev[0] ** 2 + i_d_m ** 2 * estimate.std_dev[1] ** 2
    return {'value': value, 'std': math.sqrt(var_prop), 'samples': n}


def fit_record(record, plant_model, config=None, *, fields=None, method=None, pole_pairs=None,
               delay_scan=True):
    """Identify ``plant_model`` from a recorded run.

    Parameters
    ----------
    record : dict
        label -> array (``t`` and the plant's labels; optional ``flags``, ``seq``).
    plant_model : str
        ``'dc_locked_rotor'``, ``'dc_mechanical'``, ``'dc_motor_inservice'`` or ``'pmsm_dq'`` (Mode B).
    config : EstimatorConfig or dict, optional
        Settings (overrides of the defaults); ``sample_time`` is inferred from ``t`` when not given.
    fields : dict, optional
        role -> label overrides.
    method : {'ls', 'iv', 'oe'}, optional
        Default ``offline.estimator`` of the plant model (``iv``; the PMSM uses its delayed-regressor IV).
    pole_pairs : int, optional
        PMSM: overrides ``known.pole_pairs`` to form ω_el from the mechanical ``omega``.
    delay_scan : bool
        Run the delay scan (and use its best d).

    Returns
    -------
    OfflineResult

    Raises
    ------
    ConfigError
        For a missing signal or bad settings.
    """
    if plant_model not in BATCH_MODELS:
        raise ConfigError('plant_model', f'must be one of {", ".join(BATCH_MODELS)}; got {plant_model!r}')
    label_t = (fields or {}).get('t', 't')
    if label_t not in record:
        raise ConfigError(f'record.{label_t}', 'is required (sample times, s)')
    cfg = _config(plant_model, config, record[label_t])
    if plant_model == 'pmsm_dq' and pole_pairs is not None:
        cfg = cfg.with_values(**{'known.pole_pairs': int(pole_pairs)})
    model = BATCH_MODELS[plant_model](cfg)
    t, signals, flags, seq = roles_from_record(record, plant_model, fields, cfg.get('known.pole_pairs', 1),
                                               required=model.required_roles)
    method = method or cfg['offline.estimator'] or 'iv'
    if plant_model == 'pmsm_dq' and method == 'oe':
        raise ConfigError('method', 'pmsm_dq offline supports ls and iv')
    d0 = cfg['input_delay_samples']
    scan = sorted(set(cfg['offline.delay_scan']) | {d0}) if delay_scan else [d0]
    results = {}
    for d in scan:
        rec = _align(model, cfg, t, signals, flags, seq, d)
        if plant_model == 'pmsm_dq':
            rec.data['t'] = rec.t
        results[d] = (rec, fit_batch(model, rec, method, iterations=cfg.get('iv_iterations', 3) or 3,
                                     pe_window=cfg.samples('pe.window'), pe_min_eig=cfg['pe.min_eig'],
                                     pe_max_cond=cfg['pe.max_cond']))
    residuals = {d: (r[1].residual_rms if r[1].usable else math.inf) for d, r in results.items()}
    best = min(residuals, key=lambda d: (residuals[d], d != d0))
    if best != d0 and residuals[best] > (1.0 - cfg['offline.delay_margin']) * residuals[d0]:
        best = d0       # the data do not tell the delays apart: keep the configured one
    rec, est = results[best]
    extra_warnings, extra = _model_checks(model, cfg, rec, est)
    rejected = sum(v for k, v in rec.rejected.items() if k != codes.GAP)
    extra['rejected_share'] = rejected / max(rec.n_samples, 1)
    if extra['rejected_share'] > cfg['high_rejection_rate']:
        extra_warnings.append(codes.HIGH_REJECTION_RATE)
    status = est.status
    if status == 'CONVERGED' and codes.POOR_EXCITATION in extra_warnings:
        status = 'POOR_EXCITATION'
    est = BatchEstimate(**{**est.__dict__, 'status': status,
                           'warnings': tuple(dict.fromkeys(est.warnings + tuple(extra_warnings))),
                           'extra': {**est.extra, **extra}})
    flux = _pmsm_flux(model, cfg, rec, est) if plant_model == 'pmsm_dq' else {}
    return OfflineResult(est, residuals, d0, best, cfg, rec, flux)


def pmsm_params_mapping(result, base):
    """``config/pmsm/params.yaml``-style ``motor`` mapping: R, Ld, Lq, psi_f identified, P, B, J from ``base``.

    Parameters
    ----------
    result : OfflineResult
        A ``pmsm_dq`` fit.
    base : robust_control_ros.pmsm.params.MotorParams
    """
    m = base.to_mapping()
    if result.estimate.usable:
        R, L_d, L_q = result.estimate.values[:3]
        m.update(R=float(R), Ld=float(L_d), Lq=float(L_q))
        if result.flux and math.isfinite(result.flux.get('value', math.nan)):
            m['psi_f'] = float(result.flux['value'])
    return m
