"""``robust-control identify BAG [BAG ...] --plant barrier|pmsm --out DIR``: parameters from recorded experiments.

Reads the ``plant_state`` rows of each bag (rosbag2, read without ROS by :func:`robust_control_ros.bags.read_bag`),
keeps the experiment's samples — those the ``excitation_source`` marked active on ``excitation_state``, with a
few rest samples before and the response after (a bag without that topic is used whole) — and fits them
offline (batch IV, the delay scan, PE metrics, validation NRMSE of [BB] eq. (39)):

* ``barrier`` — the two experiments of [BB] §IV-B, told apart by the speed (a locked rotor's rms speed stays
  below :data:`LOCKED_SPEED_RMS`): R_a, L_a from the locked-rotor steps; k_t (extension, or the base set's
  with ``--k-t known``), b_mg, J_mg, τ_c from the staircase
  (:func:`~robust_control_ros.estimation.barrier_identification.identify_barrier`).  Writes ``params.yaml``
  (accepted by ``robust-control design barrier --params``), ``report.yaml`` and ``fit_*.png``.
* ``pmsm`` — the d-axis injection run: R_s, L_d, L_q (Mode B, delayed-regressor IV) and the flux (M-32c);
  writes ``params.yaml`` in the form of ``config/pmsm/params.yaml`` (P, B, J from the base), the report and
  the fit plot.

No rclpy here: the module reads bags with rosbags only.
"""
import math
from pathlib import Path

import numpy as np
import yaml

from robust_control_ros.errors import CommandError, ConfigError

__all__ = ['PLANTS', 'LOCKED_SPEED_RMS', 'PRE_ROLL', 'TAIL', 'experiment_record', 'is_locked_rotor',
           'write_pmsm_params', 'pmsm_estimator_overrides', 'fit_pmsm', 'run_identify', 'fit_experiment_bag', 'main']

PLANTS = ('barrier', 'pmsm')
#: rms speed below which a barrier record is the locked-rotor test, rad/s (speed noise of the rig: 0.5)
LOCKED_SPEED_RMS = 2.0
#: rest samples kept before the first active one (the regressions look one sample back)
PRE_ROLL = 5
#: response kept after the last active sample, s
TAIL = 0.02


def _plant_state_topic(bag, namespace=None):
    if namespace:
        topic = f'{namespace.rstrip("/")}/plant_state'
        if topic not in bag:
            raise ConfigError('bag', f'has no {topic} (topics: {", ".join(sorted(bag))})')
        return topic
    found = sorted(t for t in bag if t.endswith('/plant_state'))
    if len(found) != 1:
        raise ConfigError('bag', f'must hold exactly one */plant_state topic (pass --namespace); found {found}')
    return found[0]


def _rows_to_record(rows):
    from robust_control_ros.records import SampleTable
    if isinstance(rows, SampleTable):           # the runner's arrays: the columns as they are
        return {k: rows.column(k).copy() for k in rows.labels}
    labels = list(rows[0])
    return {k: np.array([r.get(k, math.nan) for r in rows], dtype=float) for k in labels}


def experiment_record(bag, namespace=None):
    """The experiment's plant_state rows of a bag as ``{label: array}``, and how they were selected.

    Parameters
    ----------
    bag : dict or str or Path
        ``read_bag`` output (topic -> [(log time, message)]) or a bag directory.
    namespace : str, optional
        Namespace of the plant topics; default: the one ``*/plant_state`` of the bag.

    Returns
    -------
    (dict, dict)
        The record and ``{'topic', 'rows', 'selected', 'window'}``.
    """
    from robust_control_ros.records import labelled_rows
    if not isinstance(bag, dict):
        from robust_control_ros.bags import read_bag
        path = Path(bag)
        if not (path / 'metadata.yaml').is_file() and not any(path.glob('*.mcap')):
            raise ConfigError('bag', f'{path} is not a rosbag2 directory')
        bag = read_bag(path, recover=False)   # a damaged bag: one line naming it, the fault and `bag repair`
    topic = _plant_state_topic(bag, namespace)
    rows = labelled_rows(bag[topic])
    if len(rows) < 10:
        raise ConfigError('bag', f'{topic} has {len(rows)} rows; an experiment needs more')
    record = _rows_to_record(rows)
    info = {'topic': topic, 'rows': len(rows), 'window': 'all'}
    ex_topic = topic[:-len('plant_state')] + 'excitation_state'
    if ex_topic in bag and 'stamp' in record:
        ex = labelled_rows(bag[ex_topic])
        active = [r['stamp'] for r in ex if r.get('active') == 1.0]
        if active:
            first, last = min(active), max(active)
            stamp = record['stamp']
            idx = np.flatnonzero((stamp >= first) & (stamp <= last + TAIL))
            if idx.size:
                a = max(0, int(idx[0]) - PRE_ROLL)
                b = int(idx[-1]) + 1
                record = {k: v[a:b] for k, v in record.items()}
                info['window'] = [float(first), float(last)]
    info['selected'] = int(record['t'].size)
    return record, info


def is_locked_rotor(record):
    """True if a barrier record is the locked-rotor test (no speed channel, or rms speed below the bound)."""
    w = record.get('omega_m')
    if w is None:
        return True
    w = w[np.isfinite(w)]
    return w.size == 0 or float(np.sqrt(np.mean(w ** 2))) < LOCKED_SPEED_RMS


def _barrier_records(records):
    locked = [r for r in records if is_locked_rotor(r)]
    free = [r for r in records if not is_locked_rotor(r)]
    if len(locked) != 1 or len(free) != 1:
        raise ConfigError('bags', f'barrier identification needs one locked-rotor and one staircase record; got '
                                  f'{len(locked)} locked and {len(free)} free')
    return locked[0], free[0]


def write_pmsm_params(result, base, path, *, source=''):
    """``params.yaml`` in the form of ``config/pmsm/params.yaml``: R, Ld, Lq, psi_f identified, P, B, J from base."""
    from robust_control_ros.estimation.offline import pmsm_params_mapping
    mapping = pmsm_params_mapping(result, base)
    ident = {'R': 'R_s', 'Ld': 'L_d', 'Lq': 'L_q', 'psi_f': 'Phi'}
    lines = ['# PMSM parameters identified by robust_control_ros.estimation (decoupling estimator of [M], Mode B);',
             '# P, B, J copied from the base parameter set.']
    if source:
        lines.append(f'# source: {source}')
    lines.append('motor:')
    for key, value in mapping.items():
        if key in ident and result.estimate.usable:
            lines.append(f'  {key}: {float(value)!r}    # identified, std {result.std(ident[key]):.3g}')
        else:
            lines.append(f'  {key}: {value!r}')
    Path(path).write_text('\n'.join(lines) + '\n')
    return Path(path)


def pmsm_estimator_overrides(base, omega_n):
    """Estimator overrides for a PMSM fit: pole pairs, the salient model (unless L_d, L_q are within 10 %),
    initial values of the base motor, and the nominal electrical speed ``omega_n`` (rad/s) of the flux gate."""
    return {'known': {'pole_pairs': int(base.P)}, 'flux': {'omega_n': float(omega_n)},
            'pmsm': {'isotropic': abs(base.Ld / base.Lq - 1.0) < 0.1},
            'initial': {'R0': base.R, 'L0': base.Ld, 'Lq0': base.Lq, 'Phi0': base.psi_f},
            'scale': {'current': 10.0, 'voltage': 100.0, 'coupling': 1.0e3}}


def fit_pmsm(record, base):
    """Offline pmsm_dq fit of an injection record (:func:`~robust_control_ros.estimation.offline.fit_record`)."""
    from robust_control_ros.estimation.offline import fit_record
    if 'omega' not in record:
        raise ConfigError('record.omega', 'is required for the PMSM fit (mechanical speed, rad/s)')
    w = np.abs(np.asarray(record['omega'], dtype=float))
    w = w[np.isfinite(w)]
    omega_n = int(base.P) * float(np.percentile(w, 95)) if w.size else 0.0   # the run's top speed, electrical
    if omega_n <= 0.0:
        raise ConfigError('record.omega', 'the motor never turned: no flux can be identified')
    return fit_record(record, 'pmsm_dq', pmsm_estimator_overrides(base, omega_n), pole_pairs=int(base.P))


def run_identify(bags, plant, out, *, base=None, namespace=None, k_t='identify', coulomb=True, method='iv',
                 plots=True):
    """Identify ``plant`` from recorded experiments and write the parameter file, report and plots.

    Parameters
    ----------
    bags : sequence of str or Path (or one)
        Bag directories (barrier: the locked-rotor run and the staircase run, in any order).
    plant : {'barrier', 'pmsm'}
    out : str or Path
        Output directory (created).
    base : str or Path, optional
        Base parameter file (default ``config/barrier/params.yaml`` / ``config/pmsm/params.yaml``).
    namespace : str, optional
    k_t, coulomb, method :
        Barrier options of :func:`~robust_control_ros.estimation.barrier_identification.identify_barrier`.

    Returns
    -------
    dict
        ``params`` (path), ``report`` (path), ``plots`` (paths), ``identified`` (name -> (value, std)),
        ``kept``, ``selection`` (per bag).

    Raises
    ------
    ConfigError
        For a bad bag, plant or base file.
    """
    from robust_control_ros import config_values as cv
    from robust_control_ros.resources import config_path
    plant = cv.choice(plant, 'plant', PLANTS)
    bags = [bags] if isinstance(bags, (str, Path)) else list(bags)
    if not bags:
        raise ConfigError('bags', 'at least one bag is required')
    out = Path(out)
    recs, selection = [], {}
    for b in bags:
        r, info = experiment_record(b, namespace)
        recs.append(r)
        selection[str(b)] = info
    out.mkdir(parents=True, exist_ok=True)   # only once every bag has been read
    source = ', '.join(str(b) for b in bags)
    if plant == 'barrier':
        from robust_control_ros.estimation.barrier_identification import identify_barrier, write_identification
        locked, free = _barrier_records(recs)
        ident = identify_barrier(locked, free, base or config_path('barrier', 'params.yaml'), k_t=k_t,
                                 coulomb=coulomb, method=method)
        paths = write_identification(ident, out, source=source) if plots else None
        if paths is None:
            from robust_control_ros.estimation.barrier_identification import write_params_yaml
            paths = [write_params_yaml(ident, out / 'params.yaml', source=source)]
        report = yaml.safe_load((out / 'report.yaml').read_text()) if (out / 'report.yaml').exists() else {}
        report['selection'] = selection
        (out / 'report.yaml').write_text(yaml.safe_dump(report, sort_keys=False))
        return {'params': out / 'params.yaml', 'report': out / 'report.yaml',
                'plots': [p for p in paths if str(p).endswith('.png')], 'identified': dict(ident.identified),
                'kept': dict(ident.kept), 'selection': selection, 'identification': ident}
    from robust_control_ros.estimation.barrier_identification import _plain
    from robust_control_ros.pmsm.params import default_motor_params, load_motor_params
    if len(recs) != 1:
        raise ConfigError('bags', f'pmsm identification reads one injection run; got {len(recs)} bags')
    base_params = load_motor_params(base) if base else default_motor_params()
    result = fit_pmsm(recs[0], base_params)
    write_pmsm_params(result, base_params, out / 'params.yaml', source=source)
    report = _plain({'experiments': {'injection': result.report()}, 'selection': selection})
    (out / 'report.yaml').write_text(yaml.safe_dump(report, sort_keys=False))
    plot_paths = []
    if plots:
        from robust_control_ros.estimation.plots import plot_fit
        p = plot_fit(result, out / 'fit_injection.png', title='pmsm d-axis injection')
        plot_paths = [p] if p is not None else []
    identified = {}
    if result.estimate.usable:
        identified = {n: (result.value(n), result.std(n)) for n in ('R_s', 'L_d', 'L_q')}
        if result.flux:
            identified['Phi'] = (result.value('Phi'), result.std('Phi'))
    return {'params': out / 'params.yaml', 'report': out / 'report.yaml', 'plots': plot_paths,
            'identified': identified, 'kept': {}, 'selection': selection, 'result': result}


def fit_experiment_bag(bag, detail, namespace):
    """Offline fit of one identification run (the run summary): ``values``, ``std``, ``status``, ``samples``.

    The barrier's locked-rotor run gives R_a, L_a; its staircase run k_t, R_a, L_a (in-service regression)
    and b_mg, J_mg, τ_c by (12) with that R_a and k_t; the PMSM run R_s, L_d, L_q and the flux.
    """
    from robust_control_ros.estimation.offline import fit_record
    record, info = experiment_record(bag, namespace)
    values, std, status = {}, {}, {}

    def take(res, names, key):
        status[key] = res.estimate.status
        if res.estimate.usable:
            for n in names:
                values[n], std[n] = res.value(n), res.std(n)

    if detail.experiment == 'locked_rotor':
        take(fit_record(record, 'dc_locked_rotor'), ('R_a', 'L_a'), 'dc_locked_rotor')
    elif detail.experiment == 'staircase':
        ins = fit_record(record, 'dc_motor_inservice')
        take(ins, ('k_t',), 'dc_motor_inservice')
        if ins.estimate.usable:
            known = {'k_t': ins.value('k_t'), 'k_t_std': ins.std('k_t'), 'R_a': ins.value('R_a'),
                     'R_a_std': ins.std('R_a')}
            take(fit_record(record, 'dc_mechanical', {'known': known, 'coulomb': True}),
                 ('b_mg', 'J_mg', 'tau_c'), 'dc_mechanical')
    else:
        from robust_control_ros.pmsm.params import default_motor_params
        res = fit_pmsm(record, default_motor_params(detail.machine['variant']))
        take(res, ('R_s', 'L_d', 'L_q'), 'pmsm_dq')
        if res.flux and math.isfinite(res.flux.get('value', math.nan)):
            values['Phi'], std['Phi'] = res.value('Phi'), res.std('Phi')
    return {'values': {k: float(v) for k, v in values.items()}, 'std': {k: float(v) for k, v in std.items()},
            'status': status, 'samples': info['selected']}


def main(args):
    """CLI entry (argparse namespace: ``bags``, ``plant``, ``out``, ``base``, ``namespace``, ``k_t``,
    ``no_coulomb``, ``method``); prints the identified values; returns the exit status."""
    try:
        res = run_identify(args.bags, args.plant, args.out, base=args.base, namespace=args.namespace,
                           k_t=args.k_t, coulomb=not args.no_coulomb, method=args.method)
    except (ConfigError, CommandError) as exc:
        print(f'identify: {exc}')
        return 2
    for name, (v, s) in res['identified'].items():
        print(f'{name:>6} = {v:.6g}  (std {s:.3g})')
    for name, why in res['kept'].items():
        print(f'{name:>6}: base value kept ({why})')
    print(f'parameters: {res["params"]}\nreport: {res["report"]}')
    return 0
