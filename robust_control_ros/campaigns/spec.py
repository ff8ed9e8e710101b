"""The campaign file: which scenario, which perturbations, how many samples, which criteria (docs/campaigns.md).

Schema (every key is checked; an unknown key is an error)::

    system: pmsm                       # required: barrier, pmsm, ra_pkm, visual_servo, estimation
    scenario: pmsm_s4                  # required: a name of config/scenarios/ or a path
    description: text                  # optional
    case: "++++"                       # optional: the case of the scenario that runs (default: its first)
    seed: 0                            # optional, default 0 (an integer >= 0)
    n: 200                             # samples; with a grid, the grid's size (n may be left out)
    chunk: 10                          # optional: samples per Dask task (default 10)
    worst: 5                           # optional: worst samples reported and written as scenario files
    overrides: {...}                   # optional: merged onto the scenario first; its key `case` merges into
                                       # the case that runs
    parameters:                        # random perturbations: dotted path -> distribution
      case.delta.R: {dist: uniform, low: -0.5, high: 0.5}
      plant.params_override.k_t: {dist: uniform, low: 0.8, high: 1.2, scale: true}   # x nominal
    grid:                              # a full grid of values (optional, with or without parameters)
      controller.g_bar: [8.0, 9.81, 12.0]
    controllers: [lmi_20_pi6, baseline]   # barrier only: the controllers run on each sample; the first judges
    criteria: [...]                    # optional: the system's own criterion syntax (default: the scenario's)
    metrics: [nrmse_window]            # optional: figures of the run's metrics() kept per sample

A path names an entry of the scenario file (after ``extends`` and ``overrides``): ``plant.mismatch.J_scale``,
``plant.offset.0`` (an element of a list), ``case.delta.R`` (the case that runs).  Two prefixes reach the
parameters behind a scenario where the scenario has no field for them, as plant-only changes: ``mechanism.``
(RA-PKM, ``config/ra_pkm/params.yaml``).  A path that is not there, or a value the scenario's own schema
refuses, is a :class:`~robust_control_ros.errors.ConfigError` naming the field.
"""
import copy
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

from robust_control_ros import config_values as cv
from robust_control_ros import systems as registry
from robust_control_ros.campaigns.sampling import distribution_from_mapping, draw_sample, grid_point
from robust_control_ros.errors import ConfigError

__all__ = ['SYSTEMS', 'Campaign', 'load_campaign', 'campaign_from_mapping', 'get_path', 'set_path',
           'default_campaign_path']

#: Systems with campaigns (the registry of systems, :func:`robust_control_ros.systems.campaign_systems`).
SYSTEMS = registry.campaign_systems()
_REQUIRED = ('system', 'scenario')
_OPTIONAL = ('description', 'case', 'seed', 'n', 'chunk', 'worst', 'overrides', 'parameters', 'grid',
             'controllers', 'criteria', 'metrics')
MAX_SAMPLES = 1_000_000
#: Prefixes of paths into a system's parameter files rather than its scenario.
PARAMETER_PREFIXES = {'ra_pkm': ('mechanism',)}


def default_campaign_path(system):
    """``config/campaigns/<system>.yaml``."""
    from robust_control_ros.resources import config_path
    return config_path('campaigns', f'{system}.yaml')


def _key(part):
    return int(part) if part.lstrip('-').isdigit() else part


def get_path(mapping, path, where):
    """The value at dotted ``path`` of ``mapping``; ConfigError naming ``where`` if it is not there."""
    node = mapping
    for i, part in enumerate(path.split('.')):
        key = _key(part)
        if isinstance(node, dict) and part in node:
            node = node[part]
        elif isinstance(node, list) and isinstance(key, int) and -len(node) <= key < len(node):
            node = node[key]
        else:
            prefix = '.'.join(path.split('.')[:i + 1])
            raise ConfigError(where, f'{prefix} does not exist in the scenario')
    return node


def set_path(mapping, path, value):
    """Set the (existing) entry at dotted ``path`` of ``mapping`` in place."""
    parts = path.split('.')
    node = mapping
    for part in parts[:-1]:
        node = node[part] if isinstance(node, dict) else node[_key(part)]
    last = parts[-1]
    if isinstance(node, dict):
        node[last] = value
    else:
        node[_key(last)] = value


@dataclass(frozen=True)
class Campaign:
    """A checked campaign file.

    Attributes
    ----------
    system, scenario : str
        The system and the scenario file (resolved path as text).
    base : dict
        The scenario mapping every sample starts from (extends and overrides applied, the case selected; the case
        that runs is ``base['cases'][0]`` where the scenario has cases), plus ``mechanism`` etc. where a
        parameter file is perturbed.
    parameters : dict
        Dotted path -> :class:`~robust_control_ros.campaigns.sampling.Distribution`.
    grid : dict
        Dotted path -> tuple of values.
    n, seed, chunk, worst : int
    controllers, criteria, metrics : tuple
    document : dict
        The campaign file as read (what a worker receives, and what ``campaign.yaml`` in --out holds).
    """

    system: str
    scenario: str
    base: dict = field(repr=False)
    parameters: dict
    grid: dict
    n: int
    seed: int = 0
    chunk: int = 10
    worst: int = 5
    case: str = None
    description: str = ''
    controllers: tuple = ()
    criteria: tuple = None
    metrics: tuple = ()
    document: dict = field(default=None, repr=False)

    @property
    def paths(self):
        """Every perturbed path, grid first."""
        return tuple(self.grid) + tuple(p for p in self.parameters if p not in self.grid)

    def digest(self):
        """Hash of the campaign document: a resumed campaign must be the same campaign."""
        return hashlib.sha256(json.dumps(self.document, sort_keys=True, default=str).encode()).hexdigest()[:16]

    def values(self, index):
        """``{path: value}`` of sample ``index`` (the grid point, then the random draws)."""
        return dict(grid_point(self.grid, index), **draw_sample(self.parameters, self.seed, index))

    def mapping(self, values):
        """The scenario mapping (and parameter sections) with ``values`` set: a new dict."""
        raw = copy.deepcopy(self.base)
        for path, value in values.items():
            target = _alias(path)
            if path in self.parameters and self.parameters[path].scale:
                value = cv.number(get_path(raw, target, path), path) * value
            set_path(raw, target, value)
        return raw

    def chunks(self):
        """``[(chunk id, range of sample indices), ...]`` of the whole campaign."""
        return [(k, range(start, min(start + self.chunk, self.n))) for k, start in
                enumerate(range(0, self.n, self.chunk))]


def _alias(path):
    """``case.x`` -> ``cases.0.x`` (the one case of the base mapping)."""
    return 'cases.0' + path[len('case'):] if path == 'case' or path.startswith('case.') else path


def _read_scenario(name):
    """The scenario mapping of ``name`` with ``extends`` resolved, and its path."""
    from robust_control_ros.scenario import scenario_path
    path = scenario_path(name)
    raw = cv.read_yaml_mapping(path, 'scenario')
    depth = 0
    while 'extends' in raw:
        depth += 1
        if depth > 8:
            raise ConfigError('scenario', f'more than 8 levels of extends from {path.name}')
        base_name = raw['extends']
        local = path.parent / str(base_name)
        base = scenario_path(local if local.suffix in ('.yaml', '.yml') and local.exists() else base_name)
        raw = cv.merged(cv.read_yaml_mapping(base, 'scenario'), {k: v for k, v in raw.items() if k != 'extends'})
    return raw, path


def _select_case(raw, case, system):
    cases = raw.get('cases')
    if not isinstance(cases, list) or not cases:
        if case is not None:
            raise ConfigError('case', f'the {system} scenario {raw.get("name")} has no cases')
        return raw
    names = [c.get('name') if isinstance(c, dict) else None for c in cases]
    name = names[0] if case is None else case
    if name not in names:
        raise ConfigError('case', f'must be one of {", ".join(map(str, names))}; got {case!r}')
    out = dict(raw, cases=[copy.deepcopy(cases[names.index(name)])])
    if isinstance(raw.get('criteria'), list):        # criteria of the other cases go with them
        out['criteria'] = [c for c in raw['criteria'] if not isinstance(c, dict) or _applies(c, name)]
    return out


def _applies(criterion, name):
    cases = criterion.get('cases', criterion.get('case'))
    if cases is None:
        return True
    return name in cases if isinstance(cases, list) else cases == name


def load_campaign(path, check=True):
    """Read and check a campaign file (see the module notes); ConfigError naming the field otherwise.

    ``check``: see :func:`campaign_from_mapping`.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError('--campaign', f'no campaign file {path}')
    raw = cv.read_yaml_mapping(path, 'campaign')
    return campaign_from_mapping(raw, base_dir=path.parent, check=check)


def _integer(raw, key, default, lo, hi):
    if key not in raw:
        return default
    return cv.integer(raw[key], key, lo=lo, hi=hi)


def campaign_from_mapping(raw, base_dir=None, check=True):
    """A :class:`Campaign` from a parsed campaign file.

    Parameters
    ----------
    raw : dict
    base_dir : Path, optional
        Directory against which a relative scenario path is resolved first.
    check : bool
        Build the scenario with a typical value of every parameter through the system's own schema (and its
        criteria and metrics), so that a value the system refuses is found before any sample runs.
    """
    from robust_control_ros.campaigns import systems
    cv.section(raw, '', required=_REQUIRED, optional=_OPTIONAL)
    system = cv.choice(raw['system'], 'system', SYSTEMS)
    scenario = raw['scenario']
    if not isinstance(scenario, str) or not scenario:
        raise ConfigError('scenario', f'must name a scenario, got {scenario!r}')
    if base_dir is not None and (Path(base_dir) / scenario).is_file():
        scenario = str((Path(base_dir) / scenario).resolve())
    base, scenario_file = _read_scenario(scenario)
    if base.get('system', 'barrier') != system:
        raise ConfigError('scenario', f'{scenario} is a {base.get("system")} scenario, not {system}')
    overrides = raw.get('overrides') or {}
    if not isinstance(overrides, dict):
        raise ConfigError('overrides', f'must be a mapping, got {overrides!r}')
    case = raw.get('case')
    if case is not None and not isinstance(case, str):
        raise ConfigError('case', f'must be a case name, got {case!r}')
    base = _select_case(cv.merged(base, {k: v for k, v in overrides.items() if k != 'case'}), case, system)
    if 'case' in overrides:
        if 'cases' not in base:
            raise ConfigError('overrides.case', f'the scenario {scenario} has no cases')
        base['cases'][0] = cv.merged(base['cases'][0], overrides['case'])
    if raw.get('criteria') is not None and system != 'barrier':
        base['criteria'] = raw['criteria']              # the system's own schema reads them with the scenario
    for prefix in PARAMETER_PREFIXES.get(system, ()):
        base[prefix] = systems.parameter_section(system, prefix, base)

    parameters = raw.get('parameters') or {}
    if not isinstance(parameters, dict):
        raise ConfigError('parameters', 'must be a mapping of dotted paths to distributions')
    parameters = {str(p): distribution_from_mapping(d, f'parameters.{p}') for p, d in parameters.items()}
    grid_raw = raw.get('grid') or {}
    if not isinstance(grid_raw, dict):
        raise ConfigError('grid', 'must be a mapping of dotted paths to lists of values')
    grid = {}
    for p, values in grid_raw.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f'grid.{p}', f'must be a non-empty list of values, got {values!r}')
        grid[str(p)] = tuple(values)
    for p in parameters:
        if p in grid:
            raise ConfigError(f'parameters.{p}', 'is also in grid (perturb a path one way)')
    if not parameters and not grid:
        raise ConfigError('parameters', 'a campaign needs parameters or a grid')
    for where, paths in (('grid', grid), ('parameters', parameters)):
        for p in paths:
            systems.check_path(system, p, f'{where}.{p}')
            value = get_path(base, _alias(p), f'{where}.{p}')
            if isinstance(value, (dict, list)):
                raise ConfigError(f'{where}.{p}', 'names a section, not a value (add the key or index of a value)')
            if where == 'parameters' and parameters[p].scale:
                cv.number(value, f'{where}.{p} (the nominal value that scale multiplies)')

    size = 1
    for values in grid.values():
        size *= len(values)
    if grid:
        if 'n' in raw and _integer(raw, 'n', None, 1, MAX_SAMPLES) != size:
            raise ConfigError('n', f'must equal the grid size {size} (or be left out), got {raw["n"]!r}')
        n = size
    elif 'n' not in raw:
        raise ConfigError('n', 'is required (the number of samples)')
    else:
        n = _integer(raw, 'n', None, 1, MAX_SAMPLES)
    controllers = raw.get('controllers')
    if controllers is not None and system != 'barrier':
        raise ConfigError('controllers', f'applies to the barrier only, not {system}')
    if system == 'barrier':
        controllers = systems.barrier_controller_keys(controllers)
    criteria = raw.get('criteria')
    if criteria is not None and (not isinstance(criteria, list) or not criteria):
        raise ConfigError('criteria', f'must be a non-empty list of criteria, got {criteria!r}')
    metrics = raw.get('metrics') or []
    if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
        raise ConfigError('metrics', f'must be a list of metric names, got {metrics!r}')
    campaign = Campaign(system=system, scenario=str(scenario_file), base=base, parameters=parameters, grid=grid, n=n,
                        seed=_integer(raw, 'seed', 0, 0, 2 ** 32 - 1), chunk=_integer(raw, 'chunk', 10, 1, 10000),
                        worst=_integer(raw, 'worst', 5, 0, 100), case=case,
                        description=str(raw.get('description', '')), controllers=tuple(controllers or ()),
                        criteria=None if criteria is None else tuple(criteria), metrics=tuple(metrics),
                        document=dict(raw, scenario=str(scenario_file)))
    if check:
        systems.check_campaign(campaign)
    return campaign
