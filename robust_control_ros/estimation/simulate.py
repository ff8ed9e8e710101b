"""Batch runs of the estimation scenarios S1–S5: experiment → bad-input injection → estimations →
criteria.

``check('estimation_s1')`` runs every case and seed of a scenario and evaluates its criteria; each criterion
must hold for every seed it applies to, and its reported value is the worst over the seeds.  Experiments are
simulated by :mod:`~robust_control_ros.estimation.rig` (DC gear-motor) and
:mod:`~robust_control_ros.estimation.pmsm_experiment` (PMSM at imposed speed); estimations are the offline
:func:`~robust_control_ros.estimation.offline.fit_record` and the online estimator fed sample by sample
(:func:`~robust_control_ros.estimation.online.run_online`), the path a node uses.
"""
import math
from dataclasses import dataclass, field

import numpy as np

from robust_control_ros.criteria import CriterionResult
from robust_control_ros.estimation import codes
from robust_control_ros.estimation.config import estimator_config
from robust_control_ros.estimation.offline import fit_record
from robust_control_ros.estimation.online import make_online_estimator, run_online
from robust_control_ros.estimation.pmsm_experiment import (CurrentLoop, DqMotor, injection_schedule,
                                                           simulate_imposed_speed)
from robust_control_ros.estimation.rig import RigMotor, random_steps, simulate_rig, staircase
from robust_control_ros.estimation.scenarios import _merge, load_estimation_scenario
from robust_control_ros.estimation.signals import default_fields, roles_from_record

__all__ = ['NOISE_SEED_OFFSET', 'build_record', 'corrupt_record', 'RunResult', 'run_estimations', 'metric_value',
           'run_case', 'check']

#: Offset of the noise seed from the experiment seed (independent streams per run).
NOISE_SEED_OFFSET = 7919


# ------------------------------------------------------------------------------------------- experiments
def _dc_voltage(exc, Ts, rng):
    kind = exc.get('kind', 'random_steps')
    if kind == 'random_steps':
        lo, hi = exc.get('levels', [2.0, 12.0])
        u = random_steps(rng, float(lo), float(hi), tuple(exc.get('dwells', [5e-3, 10e-3, 20e-3])),
                         float(exc.get('duration', 2.0)), Ts)
        off = float(exc.get('off_fraction', 0.0))
        if off > 0.0:
            # blocks of the record commanded to 0 V (a unidirectional driver then freewheels): S5.7
            n = u.size
            target = int(off * n)
            block = int(round(20e-3 / Ts))
            starts = rng.permutation(np.arange(1, n - block, block))
            done = 0
            for s in starts:
                if done >= target:
                    break
                u[s:s + block] = 0.0
                done += block
        return u
    if kind == 'staircase':
        return staircase(exc['levels'], float(exc.get('dwell', 0.25)), Ts)
    if kind == 'constant':
        n = int(round(float(exc.get('duration', 2.0)) / Ts))
        return np.full(n + 1, float(exc['level']))
    raise ValueError(f'unknown excitation kind {kind!r}')


def build_record(experiment, seed):
    """``(record, truth)`` of one experiment and seed.

    ``record`` holds labelled arrays (barrier or PMSM plant_state labels); ``truth`` maps estimate names to
    the true values (``delay`` is the acquisition delay Δ of the rig).
    """
    kind = experiment['kind']
    rng = np.random.default_rng(seed)
    noise_seed = seed + NOISE_SEED_OFFSET
    if kind == 'dc_rig':
        motor = RigMotor(**{k: float(v) for k, v in experiment['motor'].items()})
        Ts = float(experiment['sample_time'])
        u = _dc_voltage(experiment.get('excitation', {}), Ts, rng)
        rec = simulate_rig(motor, u, Ts, setup=experiment.get('setup', 'locked'),
                           model=experiment.get('model', 'full'), delay=float(experiment.get('delay', 0.0)),
                           noise=experiment.get('noise'), encoder_cpr=experiment.get('encoder_cpr'),
                           driver=experiment.get('driver', 'lab'), seed=noise_seed)
        if experiment.get('voltage_channel', 'measured') == 'commanded':
            rec['u_a_mean'] = rec['u_cmd'].copy()
        discard = int(round(float(experiment.get('discard', 0.0)) / Ts))
        if discard:
            rec = {k: v[discard:] for k, v in rec.items()}
        truth = {'R_a': motor.R_a, 'L_a': motor.L_a, 'k_t': motor.k_t, 'b_mg': motor.b, 'J_mg': motor.J,
                 'tau_c': motor.tau_c, 'delay': float(experiment.get('delay', 0.0))}
        return rec, truth
    motor = DqMotor(**{k: (int(v) if k == 'p' else float(v)) for k, v in experiment['motor'].items()})
    loop = CurrentLoop(**{k: float(v) for k, v in experiment.get('loop', {}).items()})
    Ts = float(experiment['sample_time'])
    duration = float(experiment['duration'])
    refs = experiment.get('references', {})
    levels = tuple(float(v) for v in refs.get('i_d_levels', [-30.0, 10.0]))
    id_ref = injection_schedule(rng, levels, tuple(refs.get('dwells', [5e-3, 10e-3, 20e-3])), duration, Ts)
    speed = experiment.get('speed', {})
    rec = simulate_imposed_speed(motor, loop, Ts, duration, omega_final=float(speed.get('final', 1497.5)),
                                 ramp_time=float(speed.get('ramp_time', 1.5)), id_ref=id_ref,
                                 iq_ref=float(refs.get('i_q', 100.0)), noise=experiment.get('noise'),
                                 n_sub=int(experiment.get('n_sub', 10)), seed=noise_seed)
    truth = {'R_s': motor.R, 'L_d': motor.L_d, 'L_q': motor.L_q, 'Phi': motor.psi, 'L_dq': motor.L_q}
    return rec, truth


# ------------------------------------------------------------------------------------------- bad input
def corrupt_record(record, corrupt, plant_model, seed):
    """Inject bad samples (S5.3–S5.5: NaN, dropped, saturated): ``(record, injected counts by warning code)``.

    ``nan``: the field gets NaN on a fraction of samples; ``drop``: samples removed (sequence numbers keep
    the gaps); ``saturate``: the (voltage) field multiplied by ``gain`` and VOLTAGE_SATURATED set;
    ``shuffle``: adjacent samples swapped (each swap: one gap and one out-of-order sample).
    """
    kind = corrupt.get('kind', 'none')
    n = len(record['t'])
    out = {k: np.array(v, dtype=float, copy=True) for k, v in record.items()}
    out['seq'] = np.arange(n, dtype=float)
    out['flags'] = np.zeros(n)
    if kind == 'none':
        return out, {}
    rng = np.random.default_rng(int(corrupt.get('seed', 0)) + 104729 * (seed + 1))
    m = max(1, int(round(float(corrupt.get('fraction', 0.01)) * n)))
    fields = default_fields(plant_model)
    label = fields.get(corrupt.get('field', 'current'), corrupt.get('field', 'current'))
    candidates = np.arange(10, n - 10)
    if kind == 'nan':
        idx = rng.choice(candidates, m, replace=False)
        out[label][idx] = np.nan
        return out, {codes.NONFINITE_INPUT: m}
    if kind == 'saturate':
        idx = rng.choice(candidates, m, replace=False)
        out[label][idx] *= float(corrupt.get('gain', 1.2))
        out['flags'][idx] = codes.FLAG_VOLTAGE_SATURATED
        out['corrupted'] = np.zeros(n, bool)
        out['corrupted'][idx] = True
        return out, {codes.SATURATION: m}
    if kind == 'drop':
        idx = np.sort(rng.choice(candidates, m, replace=False))
        gaps = 1 + int(np.count_nonzero(np.diff(idx) > 1))
        keep = np.ones(n, bool)
        keep[idx] = False
        return {k: v[keep] for k, v in out.items()}, {codes.GAP: gaps}
    if kind == 'shuffle':
        starts = rng.choice(np.arange(10, n - 10, 4), m, replace=False)
        order = np.arange(n)
        for s in starts:
            order[s], order[s + 1] = order[s + 1], order[s]
        return {k: v[order] for k, v in out.items()}, {codes.OUT_OF_ORDER: m, codes.GAP: m}
    raise ValueError(f'unknown corruption {kind!r}')


# ------------------------------------------------------------------------------------------- runs
@dataclass(eq=False)
class RunResult:
    """One estimation of one record: an OfflineResult (batch) or the online final estimate and history."""

    name: str
    kind: str
    offline: object = None
    final: object = None
    history: list = field(default_factory=list)

    def names(self):
        return self.final.names if self.kind == 'online' else tuple(self.offline.estimate.names) + (
            ('Phi',) if self.offline.flux else ())

    def value(self, name, window=None):
        if self.kind == 'batch':
            return self.offline.value(name)
        if window is None:
            return self.final.value(name)
        v = self.series(name, window)
        return float(np.mean(v)) if v.size else math.nan

    def std(self, name):
        return self.offline.std(name) if self.kind == 'batch' else self.final.std(name)

    def series(self, name, window=None):
        t = np.array([h.t for h in self.history])
        j = self.history[0].names.index(name)
        v = np.array([h.values[j] for h in self.history])
        if window is not None:
            m = (t >= window[0]) & (t < window[1])
            return v[m]
        return v

    def times(self):
        return np.array([h.t for h in self.history])

    def warnings(self):
        return self.offline.warnings if self.kind == 'batch' else self.final.warnings

    def rejected(self):
        return self.offline.estimate.rejected if self.kind == 'batch' else self.final.rejected


def run_estimations(case, record):
    """Every run of ``case`` on ``record``: ``{run name: RunResult}``."""
    settings = dict(case.estimator)
    plant_model = settings.pop('plant_model')
    Ts = float(case.experiment['sample_time'])
    out = {}
    for run in case.runs:
        cfg = estimator_config(plant_model, _merge(_merge(settings, run.estimator or {}), {'sample_time': Ts}))
        if run.kind == 'batch':
            res = fit_record(record, plant_model, cfg, method=run.method, delay_scan=run.delay_scan)
            out[run.name] = RunResult(run.name, 'batch', offline=res)
        else:
            kwargs = {'extra_flux_gains': run.extra_flux_gains} if plant_model == 'pmsm_dq' else {}
            est = make_online_estimator(cfg, **kwargs)
            t, signals, flags, seq = roles_from_record(record, plant_model, pole_pairs=cfg.get('known.pole_pairs', 1))
            final, history = run_online(est, t, signals, flags=flags, seq=seq)
            out[run.name] = RunResult(run.name, 'online', final=final, history=history)
    return out


# ------------------------------------------------------------------------------------------- metrics
def _first_time(times, flags):
    hit = np.nonzero(flags)[0]
    return float(times[hit[0]]) if hit.size else math.inf


def metric_value(criterion, runs, truth, injected, record):
    """Value of one criterion's metric on the runs of one record (NaN when it cannot be formed)."""
    c = criterion
    param, code, status, window = c.arg('param'), c.arg('code'), c.arg('status'), c.window
    r = runs[c.arg('run')]
    m = c.metric
    if m in ('rel_error', 'signed_rel_error', 'abs_error', 'coverage'):
        v = r.value(param, window)
        true = truth[param]
        if m == 'abs_error':
            return abs(v - true)
        err = v / true - 1.0
        if m == 'rel_error':
            return abs(err)
        if m == 'signed_rel_error':
            return err
        return abs(v - true) / max(c.arg('tol') * abs(true), 3.0 * r.std(param))
    if m == 'std':
        return r.std(param)
    if m == 'max_rel_error_after':
        t = r.times()
        v = r.series(param)
        sel = t >= c.arg('t_from')
        return float(np.max(np.abs(v[sel] / truth[param] - 1.0))) if np.any(sel) else math.nan
    if m == 'time_to_status':
        return _first_time(r.times(), [h.status == status for h in r.history])
    if m == 'status_count':
        return float(sum(h.status == status for h in r.history))
    if m == 'time_to_warning':
        return _first_time(r.times(), [code in h.warnings for h in r.history])
    if m == 'has_warning':
        return 1.0 if code in r.warnings() else 0.0
    if m == 'selected_delay':
        return float(r.offline.selected_delay)
    if m == 'counter':
        return float(r.rejected().get(code, 0))
    if m == 'counter_mismatch':
        return float(abs(r.rejected().get(code, 0) - injected.get(code, 0)))
    if m == 'segments_mismatch':
        return float(abs(len(r.offline.record.segments) - _expected_segments(record, r.offline.selected_delay)))
    if m == 'ripple':
        v = r.series(param, window)
        return float(np.std(v) / abs(truth[param])) if v.size else math.nan
    if m in ('extra_flux_rel_error', 'extra_flux_ripple'):
        t = r.times()
        sel = (t >= window[0]) & (t < window[1]) if window else np.ones(t.size, bool)
        if m == 'extra_flux_rel_error':
            # the mean of the per-sample estimates: the window means the estimator keeps (every sample)
            means = np.array([h.extra['Phi_extra_mean'][c.arg('k_app')] for h in r.history])
            step = max(1, int(round(_window_of(r) / _refresh(r))))
            return abs(float(np.mean(means[sel][::step])) / truth['Phi'] - 1.0)
        v = np.array([h.extra['Phi_extra'][c.arg('k_app')] for h in r.history])
        return float(np.std(v[sel]) / truth['Phi'])
    if m == 'online_vs_batch':
        return abs(r.value(param) / runs[c.arg('ref')].value(param) - 1.0)
    if m == 'nonfinite_outputs':
        if r.kind == 'online':
            return float(sum(int(np.count_nonzero(~np.isfinite(h.values))) for h in r.history))
        return float(np.count_nonzero(~np.isfinite(r.offline.estimate.values)))
    if m == 'pe_min_eig':
        return float(r.final.pe_min_eig) if r.kind == 'online' else float(r.offline.estimate.pe['min_eig'])
    if m == 'corrupted_rows_used':
        return _corrupted_rows_used(r, record)
    if m == 'published_out_of_bounds':
        lo, hi = c.arg('bounds')
        j = r.history[0].names.index(param)
        return float(sum(1 for h in r.history if h.status != 'INVALID' and not (lo <= h.values[j] <= hi)))
    raise ValueError(f'unknown metric {m!r}')


def _window_of(run):
    """The PE window of an online run's estimator, s (its window statistics cover this span)."""
    return run.final.extra.get('window_s', 0.2)


def _refresh(run):
    t = run.times()
    return float(np.median(np.diff(t))) if t.size > 1 else 1.0


def _expected_segments(record, delay):
    """Blocks of consecutive sequence numbers that hold a usable entry: longer than the input delay d
    (the first d entries after a gap lack their voltage).  S5.4: one segment per gap."""
    seq = np.asarray(record['seq'])
    breaks = np.nonzero(np.diff(seq) != 1)[0]
    lengths = np.diff(np.concatenate(([0], breaks + 1, [seq.size])))
    return int(np.count_nonzero(lengths > delay))


def _corrupted_rows_used(run, record):
    """Regression rows of a batch fit whose voltage came from a corrupted (flagged) sample (S5.5)."""
    if 'corrupted' not in record or run.kind != 'batch':
        return math.nan
    res = run.offline
    d = res.selected_delay
    seq = record['seq'].astype(int)
    bad_seq = set(seq[record['corrupted']].tolist())
    rec = res.record
    # entry k of the aligned record holds the voltage of sample k - d; its rows use entries k-1 and k (DC)
    # or k - lag … k (PMSM): count entries marked valid whose voltage sample is corrupted
    valid_idx = np.nonzero(rec.valid)[0]
    t_to_seq = dict(zip(np.round(record['t'], 12).tolist(), seq.tolist()))
    used = 0
    for k in valid_idx:
        if k - d < 0:
            continue
        s = t_to_seq.get(round(float(rec.t[k - d]), 12))
        if s in bad_seq:
            used += 1
    return float(used)


# ------------------------------------------------------------------------------------------- check
def run_case(scenario, case_name, seeds=None):
    """Run one case for its seeds; returns ``[(seed, runs, truth, injected, record), …]``."""
    case = scenario.case(case_name)
    plant_model = case.estimator['plant_model']
    out = []
    for seed in (seeds or case.seeds):
        record, truth = build_record(case.experiment, seed)
        record, injected = corrupt_record(record, case.corrupt, plant_model, seed)
        runs = run_estimations(case, record)
        out.append((seed, runs, truth, injected, record))
    return out


def check(scenario, cases=None, seeds=None):
    """Run a scenario's cases and evaluate its criteria.

    Parameters
    ----------
    scenario : str or EstimationScenario
    cases : sequence of str, optional
        Default: every case.
    seeds : sequence of int, optional
        Replace each case's seeds (e.g. more seeds for a Monte-Carlo check).

    Returns
    -------
    (dict, list of CriterionResult)
        ``{case: [(seed, runs, truth, injected, record), …]}`` and one result per (criterion, case).
    """
    if isinstance(scenario, str):
        scenario = load_estimation_scenario(scenario)
    names = list(cases or [c.name for c in scenario.cases])
    outcomes = {name: run_case(scenario, name, seeds) for name in names}
    results = []
    for crit in scenario.criteria:
        for name in names:
            if not crit.applies_to(name):
                continue
            if crit.arg('run') not in [r.name for r in scenario.case(name).runs]:
                continue
            values = [metric_value(crit, runs, truth, injected, record)
                      for _, runs, truth, injected, record in outcomes[name]]
            passed = all(crit.check(v) for v in values)
            worst = _worst(crit, values)
            results.append(CriterionResult(crit, worst, passed, case=name, values=values))
    return outcomes, results


def _worst(crit, values):
    finite = [v for v in values if v == v]
    if len(finite) < len(values):
        return math.nan
    if crit.op in ('le',):
        return max(values)
    if crit.op in ('ge', 'gt'):
        return min(values)
    return max(values, key=lambda v: abs(v - crit.limit))
