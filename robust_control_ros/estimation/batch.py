"""Batch (offline) fit of one plant model on an aligned record.

Rows are built per contiguous valid segment and stacked; LS is solved by QR, ``iv`` is the iterated IV
(instruments from the noise-free output simulated with the current θ, 3 iterations) for the DC
problems and the delayed-regressor IV for the PMSM, ``oe`` refines the IV result by
Gauss–Newton on the simulated output.  The physical covariance is the delta method on the regression
covariance plus the contribution of known parameters (k_t and R_a in [BB] eq. (12)).
"""
import math
from dataclasses import dataclass, field

import numpy as np

from robust_control_ros.estimation import codes
from robust_control_ros.estimation.persistency import correlation_pe, windowed_pe
from robust_control_ros.estimation.regression import (SingularRegression, instrumental_variables,
                                                      least_squares, nrmse, output_error, psd_clip)

__all__ = ['BatchEstimate', 'stacked_rows', 'fit_batch']


@dataclass(frozen=True, eq=False)
class BatchEstimate:
    """Result of a batch fit.

    Attributes
    ----------
    plant_model, method : str
    names, units : tuple of str
    values, std_dev : numpy.ndarray
        Physical values and standard deviations (NaN if the fit failed).
    covariance : numpy.ndarray
    raw_theta, raw_covariance : numpy.ndarray
        Regression parameters, normalised units (see the model's ``column_names``).
    status : str
        CONVERGED (a usable estimate), POOR_EXCITATION (usable but poorly excited), INVALID.
    residual_rms : float
        Equation-error rms in the units of the output, over the rows used.
    n_rows : int
    segments : int
    pe : dict
        ``min_eig``, ``condition`` (record), ``window_min``, ``window_median``.
    nrmse : float
        Validation NRMSE of the simulated model output ([BB] eq. 39), NaN if not computed.
    warnings : tuple of str
    rejected : dict
        Rejection code -> count.
    delay : int
        Input delay d used.
    fit : LinearFit or None
    rows : dict
        ``t``, ``y``, ``y_model`` (physical units) of the rows for plots.
    extra : dict
        Plant-model diagnostics (b share, steady levels, …).
    """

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
    residual_rms: float
    n_rows: int
    segments: int
    pe: dict
    nrmse: float
    warnings: tuple
    rejected: dict
    delay: int
    fit: object = None
    rows: dict = field(default_factory=dict, repr=False)
    extra: dict = field(default_factory=dict)

    def value(self, name):
        return float(self.values[self.names.index(name)])

    def std(self, name):
        return float(self.std_dev[self.names.index(name)])

    @property
    def usable(self):
        return self.status != 'INVALID'

    def as_dict(self):
        return {'plant_model': self.plant_model, 'method': self.method, 'status': self.status,
                'values': {n: float(v) for n, v in zip(self.names, self.values)},
                'std_dev': {n: float(v) for n, v in zip(self.names, self.std_dev)},
                'units': dict(zip(self.names, self.units)),
                'covariance': np.asarray(self.covariance, dtype=float).tolist(),
                'raw_theta': np.asarray(self.raw_theta, dtype=float).tolist(),
                'residual_rms': self.residual_rms, 'rows': self.n_rows, 'segments': self.segments,
                'pe': dict(self.pe), 'nrmse': self.nrmse, 'warnings': list(self.warnings),
                'rejected': {k: int(v) for k, v in self.rejected.items() if v}, 'input_delay_samples': self.delay,
                'extra': dict(self.extra)}


def stacked_rows(model, record):
    """``(Y, X, k, segments)`` of all segments of an aligned record (segments too short are skipped)."""
    Ys, Xs, ks, used = [], [], [], []
    for seg in record.segments:
        if seg[1] - seg[0] <= model.batch_lag + 1:
            continue
        y, X, k = model.rows(record.data, seg)
        Ys.append(y)
        Xs.append(X)
        ks.append(k)
        used.append(seg)
    if not Ys:
        return np.zeros(0), np.zeros((0, len(model.column_names))), np.zeros(0, int), []
    return np.concatenate(Ys), np.vstack(Xs), np.concatenate(ks), used


def _instruments(model, theta, record, segments):
    return np.vstack([model.instruments(theta, record.data, seg) for seg in segments])


def _simulated(model, theta, record, segments):
    return np.concatenate([model.simulate(theta, record.data, seg) for seg in segments])


def _invalid(model, record, method, warnings, n_rows=0, segments=0, pe=None):
    n = len(model.names)
    nan = np.full(n, np.nan)
    return BatchEstimate(model.plant_model, method, tuple(model.names), tuple(model.units), nan, nan,
                         np.full((n, n), np.nan), np.full(len(model.column_names), np.nan),
                         np.full((len(model.column_names),) * 2, np.nan), 'INVALID', math.nan, n_rows, segments,
                         pe or {}, math.nan, tuple(warnings), dict(record.rejected), record.delay)


def fit_batch(model, record, method='iv', *, iterations=3, pe_window=None, pe_min_eig=5e-4, pe_max_cond=1e4):
    """Fit ``model`` on an aligned record.

    Parameters
    ----------
    model : a plant model of :mod:`~robust_control_ros.estimation.dc_motor` or
        :mod:`~robust_control_ros.estimation.pmsm_dq` (Mode B)
    record : AlignedRecord
    method : {'ls', 'iv', 'oe'}
    iterations : int
        IV iterations (DC: simulated-output instruments need several; PMSM: 1 suffices).
    pe_window : int, optional
        Rows per window of the per-window PE metric.
    pe_min_eig, pe_max_cond : float
        Record-level thresholds of POOR_EXCITATION (the estimate is still produced).

    Returns
    -------
    BatchEstimate
    """
    Y, X, k, segments = stacked_rows(model, record)
    warnings = []
    n_theta = X.shape[1]
    if Y.size <= n_theta:
        return _invalid(model, record, method, [codes.NO_DATA], Y.size, len(segments))
    M = X.T @ X / Y.size
    min_eig, cond = correlation_pe(M, model.mandatory)
    w = pe_window or max(n_theta + 1, Y.size // 10)
    w_min, w_med, _ = windowed_pe(X, min(w, Y.size), model.mandatory)
    pe = {'min_eig': min_eig, 'condition': cond, 'window_min': w_min, 'window_median': w_med}
    poor = min_eig < pe_min_eig or cond > pe_max_cond
    if poor:
        warnings.append(codes.POOR_EXCITATION)
    try:
        fit = least_squares(X, Y)
        if method in ('iv', 'oe'):
            theta = fit.theta
            n_it = iterations if hasattr(model, 'simulate') and model.plant_model != 'pmsm_dq' else 1
            for it in range(n_it):
                if model.plant_model != 'pmsm_dq' and not abs(theta[0]) < 1.0:
                    raise SingularRegression('the LS model is unstable: no simulated instruments')
                Z = _instruments(model, theta, record, segments)
                fit = instrumental_variables(X, Z, Y, iterations=it + 1)
                theta = fit.theta
            if method == 'oe':
                fit = output_error(lambda th: _simulated(model, th, record, segments), theta, Y)
    except SingularRegression:
        warnings += [codes.POOR_EXCITATION, codes.INVALID_PARAMETERS]
        return _invalid(model, record, method, warnings, Y.size, len(segments), pe)
    values, J, ok = model.recover(fit.theta)
    if not ok:
        warnings.append(codes.INVALID_PARAMETERS)
        n = len(values)
        std = np.full(n, np.nan)
        cov = np.full((n, n), np.nan)
    else:
        cov = J @ fit.covariance @ J.T + model.extra_covariance(fit.theta)
        cov, clipped = psd_clip(cov)
        if clipped:
            warnings.append(codes.COVARIANCE_CLIPPED)
        std = np.sqrt(np.diag(cov))
    y_scale = model.output_scale()
    if abs(fit.theta[0]) < 1.0:                  # the pole: simulate only a stable model
        with np.errstate(over='ignore', invalid='ignore'):
            y_model = _simulated(model, fit.theta, record, segments)
        fit_nrmse = nrmse(Y, y_model) if np.all(np.isfinite(y_model)) else math.nan
    else:
        y_model = np.full(Y.size, np.nan)
        fit_nrmse = math.nan
    status = 'INVALID' if not ok else ('POOR_EXCITATION' if poor else 'CONVERGED')
    rows = {'t': record.t[k], 'y': Y * y_scale, 'y_model': y_model * y_scale, 'y_name': model.output_role}
    return BatchEstimate(model.plant_model, method, tuple(model.names), tuple(model.units), np.asarray(values),
                         std, cov, fit.theta, fit.covariance, status, fit.residual_rms * y_scale, Y.size,
                         len(segments), pe, fit_nrmse, tuple(warnings), dict(record.rejected), record.delay, fit,
                         rows)
