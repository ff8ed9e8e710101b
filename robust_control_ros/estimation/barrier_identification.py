"""Identify the barrier's gear-motor from its two [BB] §IV-B experiments and write a parameter file.

Pipeline ([BB] §IV-B, with the package's extensions marked):

1. locked-rotor voltage steps → R_a, L_a (and Δ) by IV on (11) (``dc_locked_rotor``);
2. staircase on the free gear-motor → k_t by the in-service electrical regression (extension
   ``dc_motor_inservice``; [BB] takes k_t from the data sheet — ``k_t='known'`` does the same here);
3. the same staircase → b_mg, J_mg (and τ_c with the Coulomb extension) by IV on (12) with R_a and k_t
   from steps 1–2, their uncertainty propagated;
4. a parameter set in the form of ``config/barrier/params.yaml``: the identified entries replaced, every
   other entry copied from the base file, checked by ``BarrierParams.from_mapping``.

An entry whose estimate is unusable (INVALID, non-finite, outside the accepted range) keeps the base
value and is listed in ``kept`` with the reason — estimates are held and flagged, never corrupted.
"""
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from robust_control_ros import config_values as cv
from robust_control_ros.barrier.params import PARAMETER_RANGES, BarrierParams
from robust_control_ros.estimation.offline import fit_record

__all__ = ['IDENTIFIED', 'BarrierIdentification', 'identify_barrier', 'write_params_yaml', 'plot_fits',
           'validate_on_duty_staircase', 'write_identification']

#: Identified barrier parameter -> (offline result key, estimate name).
IDENTIFIED = {'R_a': ('locked_rotor', 'R_a'), 'L_a': ('locked_rotor', 'L_a'), 'k_t': ('inservice', 'k_t'),
              'b_mg': ('mechanical', 'b_mg'), 'J_mg': ('mechanical', 'J_mg'), 'tau_c': ('mechanical', 'tau_c')}


@dataclass(frozen=True, eq=False)
class BarrierIdentification:
    """Outcome of :func:`identify_barrier`.

    Attributes
    ----------
    results : dict
        ``'locked_rotor'``, ``'inservice'`` (if k_t was identified), ``'mechanical'`` -> OfflineResult.
    mapping : dict
        The parameter file content: every key of the base file, identified entries replaced.
    params : BarrierParams
        ``BarrierParams.from_mapping(mapping)``.
    identified : dict
        name -> (value, std) of the entries replaced.
    kept : dict
        name -> reason for identified entries that kept the base value.
    base_raw : dict
        The base file's entries as written (arithmetic strings kept).
    """

    results: dict
    mapping: dict
    params: BarrierParams
    identified: dict
    kept: dict
    base_raw: dict = field(default_factory=dict)

    def report(self):
        """Short report dict: identified values with std, PE, delay scans, NRMSE and warnings per experiment."""
        out = {'identified': {k: {'value': float(v), 'std': float(s)} for k, (v, s) in self.identified.items()},
               'kept': dict(self.kept), 'experiments': {}}
        for key, res in self.results.items():
            r = res.report()
            out['experiments'][key] = {k: r[k] for k in ('plant_model', 'method', 'status', 'values', 'std_dev',
                                                         'units', 'residual_rms', 'rows', 'segments', 'pe',
                                                         'nrmse', 'warnings', 'rejected', 'delay_scan',
                                                         'input_delay_samples', 'extra')}
        return out


def _base(base):
    """``(raw mapping as written, BarrierParams)`` of a base file path, a mapping or a BarrierParams."""
    if isinstance(base, BarrierParams):
        return base.to_mapping(), base
    if isinstance(base, dict):
        return dict(base), BarrierParams.from_mapping(base, where='base')
    path = Path(base)
    raw = cv.read_yaml_file(path, 'base')
    return dict(raw), BarrierParams.from_mapping(raw, where=path.name)


def _usable(res, name, key):
    if res is None:
        return False, 'experiment not run'
    est = res.estimate
    if not est.usable:
        return False, f'{est.plant_model} fit {est.status}'
    if name not in est.names:
        return False, f'{est.plant_model} does not estimate {name}'
    v = est.value(name)
    lo, hi, _, lo_open, *rest = PARAMETER_RANGES[key]
    hi_open = bool(rest and rest[0])
    if not math.isfinite(v) or (v <= lo if lo_open else v < lo) or (v >= hi if hi_open else v > hi):
        return False, f'estimate {v:g} outside the accepted range of {key}'
    return True, ''


def identify_barrier(locked_rotor, staircase, base, *, locked_config=None, mechanical_config=None,
                     inservice_config=None, k_t='identify', coulomb=True, method='iv'):
    """Identify R_a, L_a, k_t, b_mg, J_mg (, τ_c) and build a barrier parameter set.

    Parameters
    ----------
    locked_rotor, staircase : dict
        Records (labelled arrays, keys of the barrier plant_state: ``t``, ``u_a_mean``, ``i_mean``,
        ``omega_m``) of the two experiments.
    base : str, Path, dict or BarrierParams
        The parameter set the result starts from (e.g. ``config/barrier/params.yaml``).
    locked_config, mechanical_config, inservice_config : dict, optional
        Estimator overrides per experiment.
    k_t : {'identify', 'known'}
        From the staircase (extension) or the base set's k_t (as [BB]).
    coulomb : bool
        Identify τ_c with (12) (extension); otherwise the base τ_c is kept and (12) is fitted without it.
    method : {'ls', 'iv', 'oe'}

    Returns
    -------
    BarrierIdentification

    Raises
    ------
    ConfigError
        For a bad base file, a missing signal, or a resulting parameter set that
        ``BarrierParams.from_mapping`` refuses.
    """
    k_t = cv.choice(k_t, 'k_t', ('identify', 'known'))
    raw, base_params = _base(base)
    results = {'locked_rotor': fit_record(locked_rotor, 'dc_locked_rotor', locked_config or {}, method=method)}
    lr = results['locked_rotor'].estimate
    R_a, R_a_std = (lr.value('R_a'), lr.std('R_a')) if lr.usable else (base_params.R_a, 0.0)
    if k_t == 'identify':
        results['inservice'] = fit_record(staircase, 'dc_motor_inservice', inservice_config or {}, method=method)
        ins = results['inservice'].estimate
        k_t_value, k_t_std = (ins.value('k_t'), ins.std('k_t')) if ins.usable else (base_params.k_t, 0.0)
    else:
        k_t_value, k_t_std = base_params.k_t, 0.0
    mech_cfg = dict(mechanical_config or {})
    mech_cfg['known'] = dict(mech_cfg.get('known', {}), k_t=k_t_value, k_t_std=k_t_std, R_a=R_a, R_a_std=R_a_std)
    mech_cfg['coulomb'] = bool(coulomb)
    results['mechanical'] = fit_record(staircase, 'dc_mechanical', mech_cfg, method=method)
    mapping = dict(raw)
    identified, kept = {}, {}
    for key, (exp, name) in IDENTIFIED.items():
        if exp == 'inservice' and k_t == 'known':
            continue
        if name == 'tau_c' and not coulomb:
            continue
        res = results.get(exp)
        ok, why = _usable(res, name, key)
        if ok:
            mapping[key] = float(res.estimate.value(name))
            identified[key] = (float(res.estimate.value(name)), float(res.estimate.std(name)))
        else:
            kept[key] = why
    params = BarrierParams.from_mapping(mapping, where='identified')
    return BarrierIdentification(results, mapping, params, identified, kept, raw)


def write_params_yaml(identification, path, *, source=''):
    """Write the identified parameter set as a flat YAML file that ``load_barrier_params`` reads back.

    Entries keep the order and the written form of the base file (arithmetic strings stay strings); the
    identified ones carry their standard deviation as a comment.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = ['# Boom barrier parameters identified by robust_control_ros.estimation (the two experiments',
             '# of [BB] §IV-B); entries without a comment are copied from the base parameter set.']
    if source:
        lines.append(f'# source: {source}')
    for key in identification.mapping:
        value = identification.mapping[key]
        text = yaml.safe_dump(value, default_flow_style=True).strip()
        if text.endswith('...'):
            text = text[:-3].strip()
        if key in identification.identified:
            v, s = identification.identified[key]
            lines.append(f'{key}: {v!r}    # identified, std {s:.3g}')
        else:
            lines.append(f'{key}: {text}')
    for key, why in identification.kept.items():
        lines.append(f'# {key}: base value kept ({why})')
    path.write_text('\n'.join(lines) + '\n')
    return path


def plot_fits(identification, out_dir):
    """Fit-vs-data PNGs, one per experiment (:func:`~robust_control_ros.estimation.plots.plot_fit`)."""
    from robust_control_ros.estimation.plots import plot_fit
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for key, res in identification.results.items():
        path = plot_fit(res, out_dir / f'fit_{key}.png', title=key)
        if path is not None:
            written.append(path)
    return written


def validate_on_duty_staircase(plant_params, model_params, **kwargs):
    """[BB] Fig. 5 right: the plant and a model (built from ``model_params``) under the same duty staircase.

    Returns
    -------
    dict
        ``nrmse_speed`` and ``nrmse_current`` of the model's ω_m and period-mean current against the plant's
        ([BB] eq. 39), and both records.
    """
    from robust_control_ros.estimation.barrier_experiments import duty_staircase
    from robust_control_ros.estimation.regression import nrmse
    plant = duty_staircase(plant_params, **kwargs)
    model = duty_staircase(model_params, **kwargs)
    return {'nrmse_speed': nrmse(plant['omega_m'], model['omega_m']),
            'nrmse_current': nrmse(plant['i_mean'], model['i_mean']), 'plant': plant, 'model': model}


def write_identification(identification, out_dir, *, source=''):
    """``params.yaml``, ``report.yaml`` and the fit plots into ``out_dir``; returns the paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [write_params_yaml(identification, out_dir / 'params.yaml', source=source)]
    report = _plain(identification.report())
    (out_dir / 'report.yaml').write_text(yaml.safe_dump(report, sort_keys=False))
    paths.append(out_dir / 'report.yaml')
    paths += plot_fits(identification, out_dir)
    return paths


def _plain(obj):
    """Floats, lists and dicts only (NaN and inf as strings), for YAML."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else str(v)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    return obj
