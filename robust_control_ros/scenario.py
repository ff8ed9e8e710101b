"""Scenario files: one YAML per experiment, read by the runner, the launch files and batch mode alike.

A scenario holds every number of an experiment (plant parameters and mismatch, disturbances,
sensing, controller kind and gains, reference, duration).  This module checks the file's shape,
resolves number expressions, and hands each section to the system's own builders, so that a
scenario that loads here is one the nodes accept.  It never imports rclpy.
"""
import copy
from dataclasses import dataclass, field, replace
from pathlib import Path


from robust_control_ros import config_values as cv
from robust_control_ros import systems
from robust_control_ros.errors import ConfigError
from robust_control_ros.resources import config_path

__all__ = ['SYSTEMS', 'COMPOSED_SYSTEMS', 'BATCH_ONLY', 'Scenario', 'composed_parameters', 'scenario_path',
           'load_scenario', 'read_can_node_section', 'scenario_outline', 'scenario_from_mapping']

#: Systems whose scenarios run over ROS 2 (from the registry, :mod:`robust_control_ros.systems`).
SYSTEMS = systems.ros_systems()
#: Systems whose plant and controller run in a composed loop (``robust_control_ros.nodes.control_loop``).
COMPOSED_SYSTEMS = systems.composed_systems()
#: Systems whose scenarios run in batch only so far, with the call that runs them.
BATCH_ONLY = systems.batch_only_systems()
#: longest chain of ``extends`` followed before a file is taken to extend itself
_MAX_EXTENDS = 8


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Attributes
    ----------
    name, system, namespace, description : str
    duration : float
        Plant time recorded after the start request, s.
    sections : dict
        ``params``, ``plant``, ``controller``, ``reference``: mappings with every number resolved to
        a float/int/str/bool, in the form the nodes receive as ROS parameters.
    path : pathlib.Path or None
        The file it came from.
    nodes : tuple of str
        Executables of the scenario, in start order.
    detail : object
        The system's checked scenario (``load_detail`` of its ``configure``; the barrier's
        :class:`~robust_control_ros.barrier.configure.BarrierScenario`, PMSM's
        :class:`~robust_control_ros.pmsm.scenarios.PmsmScenario`, ...).
    ros : dict
        How a system with its own schema runs over ROS (PMSM: :func:`robust_control_ros.pmsm.configure.ros_settings`).
    """

    name: str
    system: str
    namespace: str
    duration: float
    sections: dict
    description: str = ''
    path: Path = None
    nodes: tuple = field(default=('plant_simulator', 'barrier_controller'))
    detail: object = None
    ros: dict = None
    can: dict = None

    @property
    def plant_node(self):
        """The node that holds the plant (its ``~/reset`` restarts the experiment): ``plant_simulator``;
        ``can_bridge`` with a ``can:`` section; ``sim_drives`` with ``can.simulate: process`` (the simulated
        devices and their plant in a process of their own)."""
        if not self.can:
            return 'plant_simulator'
        return 'sim_drives' if self.can['simulate'] == 'process' else 'can_bridge'

    @property
    def outside_loop_nodes(self):
        """Nodes that run in processes of their own in composed execution too (``sim_drives``: the devices the
        composed loop's bridge talks to over the bus)."""
        return ('sim_drives',) if self.can and self.can['simulate'] == 'process' else ()

    @property
    def cases(self):
        """Names of the scenario's cases (runs with different plant errors); one unnamed case for a system without
        cases (the barrier)."""
        return tuple(c.name for c in getattr(self.detail, 'cases', ())) or ('',)

    @property
    def case(self):
        """The case the nodes are configured for."""
        return (self.ros or {}).get('case', '')

    @property
    def execution(self):
        """``'separate'`` (a process per node, topics in the loop) or ``'composed'`` (one process, one loop)."""
        return (self.ros or {}).get('execution', 'separate')

    def with_execution(self, mode):
        """This scenario run in ``mode`` (``robust-control run --execution``).

        Raises
        ------
        ConfigError
            For an unknown mode, or ``composed`` for a system that does not run in a composed loop yet.
        """
        from robust_control_ros.lockstep import EXECUTIONS
        mode = cv.choice(mode, 'execution', EXECUTIONS)
        if mode == 'composed' and self.system not in COMPOSED_SYSTEMS:
            raise ConfigError('execution', f'{self.system} scenarios do not run in a composed loop yet (composed: '
                                           f'{", ".join(COMPOSED_SYSTEMS)}, on the plant simulator or the CAN '
                                           'bridge); use separate')
        if mode == self.execution:
            return self
        return replace(self, ros=dict(self.ros or {}, execution=mode))

    def with_case(self, name):
        """The same scenario configured for case ``name``."""
        if not getattr(self.detail, 'cases', ()):
            if name not in ('', None):
                raise ConfigError('case', f'scenario {self.name} has no cases')
            return self
        self.detail.case(name)
        return replace(self, ros=dict(self.ros, case=name))

    def node_parameters(self):
        """ROS parameters of every node of the scenario: ``{node_name: {dotted_name: value}}``.

        With a ``can:`` section the plant's parameters go to ``can_bridge`` (its simulated devices run the
        same plant model), with ``can.config``, ``can.simulate`` (devices simulated in the bridge's process),
        ``can.devices`` (``bridge``, ``process`` or ``hardware``), ``can.stamps`` and ``can.bus.interface`` /
        ``can.bus.channel`` (empty: the bus file's) added; with ``can.simulate: process`` ``sim_drives`` gets the
        same.
        """
        params = self._system_node_parameters()
        if not self.can:
            return params
        simulate = self.can['simulate']
        bus = self.can.get('bus') or {}
        can_values = {'can.config': self.can['config'], 'can.simulate': simulate is True,
                      'can.devices': 'process' if simulate == 'process' else ('bridge' if simulate else 'hardware'),
                      'can.stamps': self.can['stamps'], 'can.bus.interface': bus.get('interface', ''),
                      'can.bus.channel': bus.get('channel', '')}
        out = {}
        for node, values in params.items():
            if node == 'plant_simulator':
                if simulate == 'process':     # a copy: one params file holds both (no YAML aliases in it)
                    out['sim_drives'] = copy.deepcopy(dict(values, **can_values))
                out['can_bridge'] = dict(values, **can_values)
            else:
                out[node] = values
        return out

    def _system_node_parameters(self):
        if self.system not in SYSTEMS:
            raise ConfigError('system', f'unsupported system {self.system!r}')
        detail = self.detail
        if getattr(detail, 'sections', None) not in (None, self.sections):
            detail = replace(detail, sections=self.sections)     # sections replaced on this scenario (a sweep's plant)
        return systems.configure(self.system).node_parameters(detail, self.ros)

    def ros_parameters(self):
        """What each node is started with, by the runner and the launch files alike.

        The node's scenario entries plus ``scenario`` (this file's path), from which a node takes
        the defaults of anything not given.
        """
        return {node: dict(values, scenario=str(self.path))
                for node, values in self.node_parameters().items()}


def composed_parameters(scenario):
    """The params document of a composed run's one process: a section per node under its full name.

    ``{'/pmsm/plant_simulator': {'ros__parameters': {...}}, ..., '/pmsm/control_loop': {...}}``, as a ROS 2 params
    file holds it; both ``robust-control run`` and the launch files write it for ``control_loop``.
    """
    document = {f'{scenario.namespace}/{node}': {'ros__parameters': values}
                for node, values in scenario.ros_parameters().items()}
    document[f'{scenario.namespace}/control_loop'] = {'ros__parameters': {'scenario': str(scenario.path)}}
    return document


def scenario_path(name_or_path):
    """Resolve a scenario name (file in ``config/scenarios/``) or a path to a YAML file."""
    candidate = Path(name_or_path)
    if candidate.suffix in ('.yaml', '.yml') or candidate.exists():
        if not candidate.is_file():
            raise ConfigError('scenario', f'file not found: {candidate}')
        return candidate.resolve()
    named = config_path('scenarios', f'{name_or_path}.yaml')
    if not named.is_file():
        known = sorted(p.stem for p in config_path('scenarios').glob('*.yaml'))
        raise ConfigError('scenario', f'no scenario named {name_or_path!r} (known: {", ".join(known)})')
    return named


def load_scenario(name_or_path, overrides=None):
    """Read, check and resolve a scenario.

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        A name from ``config/scenarios/`` (``'barrier_open'``) or a path to a YAML file.
    overrides : dict, optional
        Merged on top of the file like an ``extends`` child (e.g. ``{'reference': {'design': DIR}}``).

    Returns
    -------
    Scenario

    Raises
    ------
    ConfigError
        For a missing file, invalid YAML (with the line), a missing/unknown key, or a bad value;
        the message names the field, e.g. ``controller.k_p: must be in [0, 1000] V/rad, got -1``.

    Notes
    -----
    A scenario may start from another one with ``extends: <name or path>`` and give only what
    differs: mappings are merged key by key (recursively), any other value replaces the base's.
    The scenarios of the paper's evaluation (S1–S10) are written this way on top of S0.
    """
    path = scenario_path(name_or_path)
    raw = _read_with_bases(path)
    if overrides:
        raw = cv.merged(raw, overrides)
    return scenario_from_mapping(raw, path=path)


def _can_section(raw):
    """The checked ``can:`` section (hardware bridge instead of the plant simulator), or None.

    ``config``: the bus/drive YAML (a path, or a name in ``config/can/``); ``simulate``: ``true`` runs the
    simulated devices (with the scenario's plant behind them) inside the bridge process (python-can's virtual
    bus), ``process`` in a process of their own (the ``sim_drives`` node, on a bus between processes such as
    ``udp_multicast``), ``false`` means real devices; ``bus``: ``{interface, channel}``, either or both,
    overriding the bus file's ``bus:`` (checked as it is, :func:`robust_control_ros.can.config.
    bus_settings_from_mapping`); ``stamps``: what stamps the measurements, ``plant`` (first cycle + k periods,
    the simulated devices' own time: their plant steps one period per cycle whatever the wall clock did),
    ``sync`` (the ROS time at which each cycle's frames went out, when real devices sample) or, with
    ``simulate: process``, ``bus`` (the bridge's epoch + k periods, sent to the devices' process in a CANopen
    TIME frame: :mod:`robust_control_ros.can.bus`); default ``plant`` when simulated in the bridge, ``bus`` in a
    process of their own, else ``sync``.
    """
    if raw is None:
        return None
    cv.section(raw, 'can', required=('config',), optional=('simulate', 'stamps', 'bus'))
    config = raw['config']
    if not isinstance(config, str) or not config:
        raise ConfigError('can.config', f'must name a bus configuration file, got {config!r}')
    candidate = Path(config)
    if not candidate.is_file():
        candidate = config_path('can', config)
        if not candidate.is_file():
            raise ConfigError('can.config', f'no such file: {config} (nor config/can/{config})')
    simulate = raw.get('simulate', True)
    if simulate != 'process':
        try:
            simulate = cv.flag(simulate, 'can.simulate')
        except ConfigError:
            raise ConfigError('can.simulate', 'must be true (devices simulated in the bridge process), process '
                                              f'(in a process of their own) or false (real devices), got '
                                              f'{simulate!r}') from None
    section = {'config': str(candidate.resolve()), 'simulate': simulate}
    if raw.get('bus') is not None:
        section['bus'] = _can_bus_override(raw['bus'], candidate)
    if simulate == 'process':
        interface = (section.get('bus') or {}).get('interface') or (
            cv.read_yaml_file(candidate, 'can.config', section='can').get('bus') or {}).get('interface')
        if interface == 'virtual':
            raise ConfigError('can.bus.interface', 'virtual connects the buses of one process only: devices in a '
                                                   'process of their own need udp_multicast (or socketcan)')
        section['stamps'] = cv.choice(raw.get('stamps', 'bus'), 'can.stamps', ('bus',))
        return section
    stamps = cv.choice(raw.get('stamps', 'plant' if simulate else 'sync'), 'can.stamps', ('plant', 'sync'))
    if stamps == 'plant' and not simulate:
        raise ConfigError('can.stamps', "'plant' needs simulated devices (real ones run on the wall clock: 'sync')")
    section['stamps'] = stamps
    return section


def read_can_node_section(can):
    """Check the ``can`` section of a CAN node's parameters (``can_bridge``, ``sim_drives``) as
    :meth:`Scenario.node_parameters` writes it: where the devices run and what stamps the measurements."""
    cv.section(can, 'can', required=('config', 'simulate', 'devices', 'stamps', 'bus'))
    devices = cv.choice(can['devices'], 'can.devices', ('bridge', 'process', 'hardware'))
    cv.choice(can['stamps'], 'can.stamps', ('bus',) if devices == 'process' else ('plant', 'sync'))
    cv.flag(can['simulate'], 'can.simulate')
    cv.section(can['bus'], 'can.bus', required=('interface', 'channel'))


def _can_bus_override(raw, config_file):
    """``can.bus`` of a scenario: interface and / or channel over the bus file's ``bus:``, checked together (the
    bit rate stays the file's: the drives' timing and the bus load are worked out from it)."""
    from robust_control_ros.can.config import bus_settings_from_mapping
    cv.section(raw, 'can.bus', optional=('interface', 'channel'))
    if not raw:
        raise ConfigError('can.bus', 'give interface, channel or both (or leave can.bus out)')
    base = cv.read_yaml_file(config_file, 'can.config', section='can').get('bus') or {}
    merged = dict(base, **raw)
    if 'channel' in raw and isinstance(raw['channel'], (str, int)) and not isinstance(raw['channel'], bool):
        merged['channel'] = str(raw['channel'])
    bus_settings_from_mapping(merged, 'can.bus')
    return {key: str(raw[key]) for key in ('interface', 'channel') if key in raw}


def _read_with_bases(path, depth=0):
    raw = cv.read_yaml_mapping(path, 'scenario')
    if 'extends' not in raw:
        return raw
    if depth >= _MAX_EXTENDS:
        raise ConfigError('extends', f'more than {_MAX_EXTENDS} levels of extends from {path.name} (a cycle?)')
    base_name = raw['extends']
    if not isinstance(base_name, str):
        raise ConfigError('extends', f'must name a scenario, got {base_name!r}')
    local = path.parent / base_name
    base_path = scenario_path(local if local.suffix in ('.yaml', '.yml') and local.exists() else base_name)
    merged = cv.merged(_read_with_bases(base_path, depth + 1), {k: v for k, v in raw.items() if k != 'extends'})
    return merged


def scenario_from_mapping(raw, path=None):
    """Build a :class:`Scenario` from an already-parsed mapping (see :func:`load_scenario`)."""
    if raw is None:
        raise ConfigError('scenario', 'file is empty')
    if isinstance(raw, dict) and 'can' in raw:
        can = _can_section(raw['can'])
        scenario = scenario_from_mapping({k: v for k, v in raw.items() if k != 'can'}, path=path)
        return replace(scenario, nodes=_nodes_with_can(scenario.nodes, can['simulate']), can=can)
    if isinstance(raw, dict) and raw.get('system') in BATCH_ONLY:
        system = raw['system']
        raise ConfigError('system', f'{system} scenarios run in batch mode ({BATCH_ONLY[system]}), not over ROS')
    if not isinstance(raw, dict):
        raise ConfigError('scenario', f'must be a mapping, got {type(raw).__name__}')
    if 'system' not in raw:
        raise ConfigError('system', 'is required but missing')
    return _system_scenario(raw, cv.choice(raw['system'], 'system', SYSTEMS), path)


def _nodes_with_can(nodes, simulate):
    """The executables of a scenario with a ``can:`` section: the bridge in place of the plant simulator, and with
    ``simulate: process`` the devices' own process last (the runner stops the nodes in this order, so the bridge
    quick-stops the drives before they leave the bus, and waits for them at start: can_bridge's
    ``sim.device_wait``)."""
    nodes = tuple('can_bridge' if n == 'plant_simulator' else n for n in nodes)
    return nodes + ('sim_drives',) if simulate == 'process' else nodes


def scenario_outline(name_or_path):
    """``(system, nodes)`` of a scenario (:attr:`Scenario.system`, :attr:`Scenario.nodes`) from its file's
    ``system`` and ``can`` entries alone, without checking the rest: for a node that takes its parameter file as
    the truth."""
    raw = _read_with_bases(scenario_path(name_or_path))
    system = cv.choice(raw.get('system'), 'system', SYSTEMS)
    nodes = tuple(systems.configure(system).NODES)
    can = raw.get('can')
    return system, (_nodes_with_can(nodes, can.get('simulate', True)) if isinstance(can, dict) else nodes)


def _system_scenario(raw, system, path):
    """A scenario file of ``system`` as a runnable :class:`Scenario`.

    The system's module ``robust_control_ros.<system>.configure`` reads it (the ``Configure`` contract of
    :mod:`robust_control_ros.systems`): ``load_detail(raw, where, path)`` (the checked scenario),
    ``ros_settings(section, detail, where)`` (its ``ros:`` section) and ``node_parameters(detail, ros)``;
    ``NODES`` lists the executables.
    """
    configure = systems.configure(system)
    where = path.stem if path is not None else 'scenario'
    detail = configure.load_detail(raw, where, path)
    ros = configure.ros_settings(raw.get('ros'), detail, where=f'{where}.ros')
    scenario = Scenario(name=detail.name, system=system, namespace=ros['namespace'], duration=detail.duration,
                        sections=getattr(detail, 'sections', {}), description=detail.description, path=path,
                        nodes=tuple(configure.NODES), detail=detail, ros=ros)
    if scenario.execution == 'composed':
        try:
            scenario.with_execution('composed')
        except ConfigError as exc:
            raise ConfigError(f'{where}.ros.execution', exc.reason) from None
    return scenario
