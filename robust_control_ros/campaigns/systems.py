"""One sample of a campaign: the perturbed scenario through the system's own batch path and criteria.

Each system builds its scenario from the perturbed mapping with its own schema (so a sample is a scenario the
nodes would accept), runs the batch simulation the nodes' core objects make, and judges it with the
scenario's criteria (:mod:`robust_control_ros.criteria`):

============  ==========================================================================================
barrier       :class:`~robust_control_ros.barrier.evaluation.EvaluationCase` with the frozen design, every
              campaign controller on the same plant (``case.run``), criteria on ``ClosedLoopLog.metrics()``
pmsm          :func:`robust_control_ros.pmsm.simulate.check` on the case that runs
ra_pkm        :func:`robust_control_ros.ra_pkm.simulate.build` / ``simulate`` with plant-only mechanism
              changes, :func:`robust_control_ros.ra_pkm.metrics.evaluate`
visual_servo  :func:`robust_control_ros.visual_servo.simulate.check`
estimation    :func:`robust_control_ros.estimation.simulate.check` on the case that runs, for its seeds
============  ==========================================================================================

:func:`run_sample` returns plain data (lists of numbers and strings) that a Dask worker sends back.
"""
from pathlib import Path

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros.campaigns.stats import margin
from robust_control_ros.criteria import Criterion
from robust_control_ros.errors import ConfigError

__all__ = ['DEFAULT_BARRIER_CONTROLLERS', 'build_scenario', 'run_sample', 'check_campaign', 'check_path',
           'parameter_section', 'barrier_controller_keys', 'barrier_criteria']

#: Barrier controllers of a campaign that names none: the proposed LMI (20, π/6) point and the baseline.
DEFAULT_BARRIER_CONTROLLERS = ('lmi_20_pi6', 'baseline')
_BARRIER_OPS = ('le', 'lt', 'ge', 'gt')

#: Per worker process: the barrier's frozen designs by directory (loaded once, then every sample reuses it).
_DESIGNS = {}


def parameter_section(system, prefix, base):
    """The parameter mapping a ``<prefix>.`` path perturbs (RA-PKM ``mechanism``: params.yaml and its variant)."""
    from robust_control_ros.resources import config_path
    raw = cv.read_yaml_file(config_path('ra_pkm', 'params.yaml'), 'params.yaml')
    mapping = dict(raw['mechanism'])
    variant = (base.get('model') or {}).get('variant')
    if variant is not None:
        mapping.update((raw.get('variants') or {}).get(variant) or {})
    return mapping


def check_path(system, path, where):
    """Refuse a path the system cannot perturb as a plant-only change."""
    if system == 'barrier' and (path == 'params' or path.startswith('params.')):
        raise ConfigError(where, 'the controllers keep the frozen design of the nominal params; perturb the plant '
                                 f'with plant.params_override.{path[len("params."):] or "<name>"} instead')


def barrier_controller_keys(keys):
    """Checked barrier controller keys (default :data:`DEFAULT_BARRIER_CONTROLLERS`)."""
    from robust_control_ros.barrier.evaluation import paper_controllers
    known = [c.key for c in paper_controllers()]
    if keys is None:
        return DEFAULT_BARRIER_CONTROLLERS
    if not isinstance(keys, list) or not keys:
        raise ConfigError('controllers', f'must be a non-empty list of {", ".join(known)}; got {keys!r}')
    for i, key in enumerate(keys):
        if key not in known:
            raise ConfigError(f'controllers[{i}]', f'must be one of {", ".join(known)}; got {key!r}')
    if len(set(keys)) != len(keys):
        raise ConfigError('controllers', f'names a controller twice: {keys!r}')
    return tuple(keys)


def barrier_criteria(items):
    """Barrier criteria ``{metric: impact_speed_bar, le: 0.05, note: ...}`` on ``ClosedLoopLog.metrics()``.

    Default: the package's impact target (docs/evaluation.md: stop contact at most 0.05 rad/s, no contact counts
    as 0).
    """
    from robust_control_ros.barrier.metrics import IMPACT_SPEED_LIMIT
    if items is None:
        items = [{'metric': 'impact_speed_bar', 'le': IMPACT_SPEED_LIMIT, 'note': 'impact target (docs/evaluation.md)'}]
    out = []
    for i, item in enumerate(items):
        where = f'criteria[{i}]'
        if not isinstance(item, dict):
            raise ConfigError(where, f'must be a mapping such as {{metric: impact_speed_bar, le: 0.05}}, got {item!r}')
        cv.section(item, where, required=('metric',), optional=_BARRIER_OPS + ('note',))
        ops = [op for op in _BARRIER_OPS if op in item]
        if len(ops) != 1:
            raise ConfigError(where, f'needs exactly one of {", ".join(_BARRIER_OPS)}')
        if not isinstance(item['metric'], str):
            raise ConfigError(f'{where}.metric', f'must be a metric name, got {item["metric"]!r}')
        out.append(Criterion(item['metric'], ops[0], cv.number(item[ops[0]], f'{where}.{ops[0]}'),
                             note=str(item.get('note', ''))))
    return tuple(out)


def _scenario_path(campaign):
    return Path(campaign.scenario)


def build_scenario(campaign, raw):
    """The system's scenario object of a perturbed mapping (ConfigError naming the field if refused)."""
    system, path = campaign.system, _scenario_path(campaign)
    raw = {k: v for k, v in raw.items() if k != 'mechanism'}
    where = path.stem
    if system == 'barrier':
        from robust_control_ros.scenario import scenario_from_mapping
        return scenario_from_mapping(raw, path=path)
    if system == 'pmsm':
        from robust_control_ros.pmsm.scenarios import pmsm_scenario_from_mapping
        return pmsm_scenario_from_mapping(raw, where=where, path=path)
    if system == 'ra_pkm':
        from robust_control_ros.ra_pkm.scenarios import ra_pkm_scenario_from_mapping
        return ra_pkm_scenario_from_mapping(raw, where=where, path=path)
    if system == 'visual_servo':
        from robust_control_ros.visual_servo.scenarios import visual_servo_scenario_from_mapping
        return visual_servo_scenario_from_mapping(raw, where=where, path=path)
    from robust_control_ros.estimation.scenarios import estimation_scenario_from_mapping
    return estimation_scenario_from_mapping(raw, where=where, path=path)


def _scalar(value):
    """A metric as one float (the largest magnitude of a vector; None -> NaN)."""
    if value is None:
        return float('nan')
    a = np.asarray(value, dtype=float)
    if a.size == 0:
        return float('nan')
    return float(a.flat[np.argmax(np.abs(a))]) if a.size > 1 else float(a.flat[0])


def _outcome(label, criterion, value, passed, controller=''):
    return {'label': label, 'text': str(criterion), 'controller': controller, 'value': _scalar(value),
            'margin': margin(criterion, value), 'passed': bool(passed)}


def _collect(names, figures, where='metrics'):
    out = {}
    for i, name in enumerate(names):
        if name not in figures:
            raise ConfigError(f'{where}[{i}]', f'{name!r} is not a metric of this run (known: '
                                               f'{", ".join(sorted(map(str, figures)))})')
        out[name] = _scalar(figures[name])
    return out


def _barrier(campaign, raw):
    from robust_control_ros.barrier.evaluation import EvaluationCase, frozen_design, paper_controllers
    from robust_control_ros.barrier.params import BarrierParams
    scenario = build_scenario(campaign, raw)
    design_dir = scenario.sections['reference'].get('design')
    if design_dir not in _DESIGNS:
        _DESIGNS[design_dir] = frozen_design(design_dir)
    case = EvaluationCase(scenario.name, scenario, BarrierParams.from_mapping(scenario.sections['params']),
                          _DESIGNS[design_dir])
    controllers = {c.key: c for c in paper_controllers()}
    criteria = barrier_criteria(None if campaign.criteria is None else list(campaign.criteria))
    plant = case.build_plant()
    outcomes, figures = [], {}
    for key in campaign.controllers:
        m = case.run(controllers[key], plant).metrics()
        for i, crit in enumerate(criteria):
            if crit.metric not in m:
                raise ConfigError(f'criteria[{i}].metric', f'{crit.metric!r} is not a barrier metric (known: '
                                                           f'{", ".join(sorted(m))})')
            value = m[crit.metric]
            if crit.metric == 'impact_speed_bar' and value is None:
                value = 0.0                                   # no stop contact: nothing hits the stop
            outcomes.append(_outcome(f'{key}/k{i}_{crit.metric}', crit, value, crit.check(value), key))
        figures.update({f'{key}/{k}': v for k, v in _collect(campaign.metrics, m).items()})
    return outcomes, figures


def _ra_pkm_logs(campaign, raw, scenario):
    """Logs of the case that runs; ``mechanism.`` changes reach the plant only (the controller keeps the model)."""
    from robust_control_ros.ra_pkm import simulate
    from robust_control_ros.ra_pkm.params import load_mechanism_params
    from robust_control_ros.ra_pkm.plant import RaPkmPlant
    case = scenario.cases[0]
    built = simulate.build(scenario, case)
    changes = {k: v for k, v in raw['mechanism'].items() if campaign.base['mechanism'].get(k) != v}
    if changes:
        pl = case.plant
        truth = load_mechanism_params(variant=scenario.model_variant, overrides=changes)
        truth = truth if pl['base_offsets'] is None else truth.with_base_offsets(pl['base_offsets'])
        x0 = built['reference'](0.0)[:2] if scenario.initial is None else np.asarray(scenario.initial)
        built['plant'] = RaPkmPlant(truth, x0, n_sub=pl['n_sub'], offset=pl['offset'], quantization=pl['quantization'])
    log = simulate.simulate(built['plant'], built['controller'], built['reference'], built['Ts'], built['duration'],
                            switches=built['switches'], prediction=built['prediction'])
    return {case.name: log}


def run_sample(campaign, values):
    """Run one sample with ``values`` (``{path: value}``).

    Returns
    -------
    dict
        ``outcomes``: one ``{label, text, controller, value, margin, passed}`` per criterion (and controller);
        ``metrics``: ``{name: float}`` of the campaign's ``metrics``.
    """
    raw = campaign.mapping(values)
    system = campaign.system
    if system == 'barrier':
        outcomes, figures = _barrier(campaign, raw)
        return {'outcomes': outcomes, 'metrics': figures}
    scenario = build_scenario(campaign, raw)
    case = scenario.cases[0].name
    figures = {}
    if system == 'pmsm':
        from robust_control_ros.pmsm import simulate
        log, results = simulate.check(scenario, case)
        figures = log.metrics()
    elif system == 'ra_pkm':
        from robust_control_ros.ra_pkm import metrics
        logs = _ra_pkm_logs(campaign, raw, scenario)
        results = metrics.evaluate(logs, scenario.criteria)
        figures = logs[case].metrics()
    elif system == 'visual_servo':
        from robust_control_ros.visual_servo import simulate
        log, results = simulate.check(scenario, case)
        figures = log.metrics()
    else:
        from robust_control_ros.estimation import simulate
        if campaign.metrics:
            raise ConfigError('metrics', 'estimation runs have no metrics() figures; collect them as criteria')
        _, results = simulate.check(scenario, cases=[case])
    outcomes = [_outcome(f'k{i}_{r.criterion.metric}', r.criterion, r.value, r.passed)
                for i, r in enumerate(results)]
    return {'outcomes': outcomes, 'metrics': _collect(campaign.metrics, figures)}


def check_campaign(campaign):
    """Build the scenario with a typical value of every parameter; run it once where figures must be known.

    Raises
    ------
    ConfigError
        Naming the campaign field (``parameters.<path>``, ``grid.<path>``, ``criteria``...) the system refuses.
    """
    from robust_control_ros.campaigns.sampling import grid_point
    typical = dict(grid_point(campaign.grid, 0), **{p: d.typical() for p, d in campaign.parameters.items()})
    for path in campaign.paths:
        probe = dict(typical)
        where = f'grid.{path}' if path in campaign.grid else f'parameters.{path}'
        if path in campaign.grid:
            values = campaign.grid[path]
        else:
            d = campaign.parameters[path]
            values = [v for v in (d.low, d.high) if v is not None] or [d.typical()]
            values = [int(v) for v in values] if d.kind == 'integer' else values
        for value in values:
            probe[path] = value
            try:
                raw = campaign.mapping(probe)
                if path.startswith('mechanism.'):
                    from robust_control_ros.ra_pkm.params import load_mechanism_params
                    load_mechanism_params(overrides={k: v for k, v in raw['mechanism'].items()})
                build_scenario(campaign, raw)
            except ConfigError as exc:
                raise ConfigError(where, f'{value!r} is refused by the scenario: {exc}') from None
    scenario = build_scenario(campaign, campaign.mapping(typical))
    if campaign.system == 'barrier':
        barrier_criteria(None if campaign.criteria is None else list(campaign.criteria))
    elif not scenario.criteria:
        raise ConfigError('criteria', f'the scenario {Path(campaign.scenario).stem} has no criteria for this case')
    if campaign.metrics or campaign.system == 'barrier':
        run_sample(campaign, campaign.values(0))
    return scenario

