"""The one registry of the package's systems: what each one is made of, and the contracts its parts keep.

Every place that used to keep its own list of systems (the scenario reader, the command line, the plant
simulator, the CAN bridge, the nodes' default scenarios, the runner's output files) reads :data:`SYSTEMS`.
Adding a system means a folder ``robust_control_ros/<system>/`` with the modules the contracts below name,
and one :class:`System` line here (docs/adding_a_system.md).

No rclpy here: the record holds dotted names (``'module:attribute'``), imported only when used.
"""
import importlib
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional, Protocol, Sequence, Tuple, runtime_checkable

__all__ = ['System', 'SYSTEMS', 'system', 'ros_systems', 'composed_systems',
           'batch_only_systems', 'campaign_systems', 'plant_models', 'can_models', 'node_default_scenarios', 'run_outputs',
           'PLANT_NODES', 'node_reader', 'configure', 'resolve', 'Configure', 'Runspec', 'PlantModel', 'CanModel']


@runtime_checkable
class Configure(Protocol):
    """``robust_control_ros.<system>.configure``: what reads the system's scenario files (every ROS system).

    ``NODES`` lists the executables a separate run starts; ``load_detail`` checks the file once (every
    error a :class:`~robust_control_ros.errors.ConfigError` naming the field); ``ros_settings`` reads its
    ``ros:`` section (namespace, execution, ...); ``node_parameters`` gives each node's ROS parameters;
    ``NODE_READERS`` maps a node to the reader of its nested parameter sections (what the node accepts: a node
    started with a complete parameter file is checked by it, without reading the scenario file again).
    """

    NODES: Sequence[str]
    NODE_READERS: Mapping[str, Any]

    def load_detail(self, raw: Mapping[str, Any], where: str, path: Any) -> Any: ...

    def ros_settings(self, section: Optional[Mapping[str, Any]], detail: Any, where: str) -> dict: ...

    def node_parameters(self, detail: Any, ros: Mapping[str, Any]) -> dict: ...


@runtime_checkable
class Runspec(Protocol):
    """``robust_control_ros.<system>.runspec``: what a run of the system starts, records and reports.

    See :func:`robust_control_ros.ros.bringup.runspec` for the optional ``START_SIGNAL``, ``READY_SIGNALS``
    and ``aggregate``.
    """

    START_SERVICES: Sequence[str]
    RECORDED_TOPICS: Sequence[str]

    def period(self, scenario: Any) -> float: ...

    def start_time(self, plant_rows: Sequence[Sequence[float]]) -> Optional[float]: ...

    def progress_text(self, scenario: Any, plant_row: Sequence[float]) -> str: ...

    def summarise(self, scenario: Any, out_dir: Any, bag: Mapping[str, Any], summary: dict) -> dict: ...


class PlantModel(Protocol):
    """The plant simulator's model of a system (``robust_control_ros/ros/plants/<system>.py``).

    Built as ``Model(node, values)``; it creates its own publishers and services on the node.
    """

    def describe(self) -> str: ...

    def decode_command(self, msg: Any) -> Any: ...

    def publish_measurement(self, stamp_ns: int) -> None: ...

    def step(self, command: Any, stamp_ns: int) -> None: ...


class CanModel(Protocol):
    """The CAN bridge's model of a system (``robust_control_ros/ros/plants/<system>.py``): how the plant's
    topics map onto the CiA 402 drives or the DBC board; built as ``Model(node, values)``."""


@dataclass(frozen=True)
class System:
    """One system of the package.

    Parameters
    ----------
    name : str
        The ``system:`` key of its scenario files and the name of its folder.
    ros : bool
        Its scenarios run over ROS 2 (``robust-control run``); False: batch only (see ``batch_call``).
    composed : bool
        Its plant and controller can run in one composed loop (``execution: composed``).
    loader : str, optional
        ``'module:function'`` that reads one of its scenario files strictly (``robust-control scenarios``).
    batch_call : str, optional
        For a batch-only system, the call that runs its scenarios.
    plant_models : mapping of str to str
        ``plant.model`` name -> ``'module:Class'`` of the plant simulator's model (:class:`PlantModel`).
    can_model : str, optional
        ``'module:Class'`` of the CAN bridge's model of the system (:class:`CanModel`), keyed by its name.
    node_defaults : mapping of str to str
        Node executable -> the scenario it takes its defaults from when started alone (``ros2 run``).
    outputs : tuple of str
        Files a run of the system writes into ``--out`` besides the common ones (plots, records).
    campaign : bool
        ``robust-control sweep <name>`` runs robustness campaigns of it (:mod:`robust_control_ros.campaigns`,
        a shipped campaign file in ``config/campaigns/<name>.yaml``).
    summary_table : str, optional
        ``'module:function'`` giving, from a run's ``summary.json`` content, the system's own table that
        ``robust-control run`` prints above the verdict (None: the verdict only).
    """

    name: str
    ros: bool = True
    composed: bool = False
    loader: Optional[str] = None
    batch_call: Optional[str] = None
    plant_models: Mapping[str, str] = field(default_factory=dict)
    can_model: Optional[str] = None
    node_defaults: Mapping[str, str] = field(default_factory=dict)
    outputs: Tuple[str, ...] = ()
    campaign: bool = False
    summary_table: Optional[str] = None


#: Every system, in the order the documentation lists them.
SYSTEMS = (
    System('barrier', composed=True,
           plant_models={'barrier': 'robust_control_ros.ros.plants.barrier:BarrierPlantModel'},
           can_model='robust_control_ros.ros.plants.barrier:BarrierCanModel',
           node_defaults={'plant_simulator': 'barrier_open', 'barrier_controller': 'barrier_open'},
           outputs=('design', 'angle.png', 'speed.png', 'current.png', 'duty.png'), campaign=True,
           summary_table='robust_control_ros.barrier.report:run_summary_table'),
    System('pmsm', composed=True, loader='robust_control_ros.pmsm.scenarios:load_pmsm_scenario',
           plant_models={'pmsm': 'robust_control_ros.ros.plants.pmsm:PmsmPlantModel'},
           node_defaults={'pmsm_hosm_controller': 'pmsm_s1'},
           outputs=('tracking.png', 'voltages.png', 'currents.png', 'load_torque.png'), campaign=True),
    System('ra_pkm', composed=True, loader='robust_control_ros.ra_pkm.scenarios:load_ra_pkm_scenario',
           plant_models={'ra_pkm': 'robust_control_ros.ros.plants.ra_pkm:RaPkmPlantModel'},
           can_model='robust_control_ros.ros.plants.ra_pkm:RaPkmCanModel',
           node_defaults={'ra_pkm_controller': 'ra_pkm_s1', 'can_bridge': 'ra_pkm_s1_can',
                          'sim_drives': 'ra_pkm_s1_can_udp'},
           outputs=('torques.png', 'ee_error.png', 'prestress.png', 'ee_path.png', 'prestress_cases.png',
                    'records.npz'), campaign=True),
    System('visual_servo', composed=True,
           loader='robust_control_ros.visual_servo.scenarios:load_visual_servo_scenario',
           plant_models={'visual_servo': 'robust_control_ros.ros.plants.visual_servo:VisualServoPlantModel'},
           node_defaults={'feature_tracker': 'visual_servo_s1', 'visual_servo_controller': 'visual_servo_s1'},
           outputs=('image_trajectories.png', 'phi_error.png', 'torques.png', 'lyapunov.png'), campaign=True),
    System('identification', composed=True, loader='robust_control_ros.identification.scenarios:load_identification_scenario',
           plant_models={'dc_rig': 'robust_control_ros.ros.plants.identification:RigPlantModel'},
           node_defaults={'excitation_source': 'identification_locked'}),
    System('estimation', ros=False, loader='robust_control_ros.estimation.scenarios:load_estimation_scenario',
           batch_call="robust_control_ros.estimation.simulate.check('estimation_s1')", campaign=True),
    System('pmsm_unit', ros=False, loader='robust_control_ros.pmsm.unit_scenarios:load_unit_scenario',
           batch_call='python -m robust_control_ros.pmsm.unit_scenarios pmsm_s7 pmsm_s8'),
)

#: Files every run writes into ``--out``, whatever its system.
COMMON_OUTPUTS = ('bag', 'summary.json', 'params', 'logs')
#: The scenario a node started alone takes its defaults from when its system's record names none.
DEFAULT_SCENARIO = 'barrier_open'

_BY_NAME = {s.name: s for s in SYSTEMS}


def system(name):
    """The :class:`System` called ``name`` (KeyError listing the systems if there is none)."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise KeyError(f'no system {name!r} (systems: {", ".join(_BY_NAME)})') from None


def ros_systems():
    """Names of the systems whose scenarios run over ROS 2."""
    return tuple(s.name for s in SYSTEMS if s.ros)


def composed_systems():
    """Names of the systems that run in a composed loop."""
    return tuple(s.name for s in SYSTEMS if s.composed)


def batch_only_systems():
    """Batch-only system name -> the call that runs its scenarios."""
    return {s.name: s.batch_call for s in SYSTEMS if not s.ros}


def plant_models():
    """``plant.model`` name -> ``'module:Class'`` of the plant simulator's model, over every system."""
    return {model: target for s in SYSTEMS for model, target in s.plant_models.items()}


def can_models():
    """``plant.model`` name -> ``'module:Class'`` of the CAN bridge's model (systems that have one)."""
    return {s.name: s.can_model for s in SYSTEMS if s.can_model}


def node_default_scenarios():
    """Node executable -> the scenario it takes its defaults from when started alone."""
    defaults = {}
    for s in SYSTEMS:
        for node, scenario in s.node_defaults.items():
            defaults.setdefault(node, scenario)
    return defaults


def campaign_systems():
    """Names of the systems with robustness campaigns (``robust-control sweep <name>``)."""
    return tuple(s.name for s in SYSTEMS if s.campaign)


def run_outputs():
    """Every name a run may write into ``--out``: the common files, then each system's own."""
    names = list(COMMON_OUTPUTS)
    for s in SYSTEMS:
        names.extend(n for n in s.outputs if n not in names)
    return tuple(names)


#: Nodes that hold a system's plant (the simulator, the CAN bridge's simulated devices, the devices' own process):
#: their ``plant.model`` parameter names the system.
PLANT_NODES = ('plant_simulator', 'can_bridge', 'sim_drives')


def node_reader(node, system):
    """The reader of one node's nested parameter sections in a scenario of ``system`` (``NODE_READERS`` of that
    system's ``configure``: only that module is imported), or None if it has none.  The plant nodes take the plant
    simulator's reader, after the ``plant.model`` check over every system's models and, on a CAN node, the ``can``
    section's."""
    reader = getattr(configure(system), 'NODE_READERS', {}).get('plant_simulator' if node in PLANT_NODES else node)
    if reader is None or node not in PLANT_NODES:
        return reader

    def read_plant_node(values):        # the simulator holds every system's model; CAN nodes add a can section
        from robust_control_ros import config_values as cv
        cv.choice(values['plant']['model'], 'plant.model', tuple(plant_models()))
        if 'can' in values:
            from robust_control_ros.scenario import read_can_node_section
            read_can_node_section(values['can'])
        reader({key: value for key, value in values.items() if key != 'can'})
    return read_plant_node


def configure(name):
    """``robust_control_ros.<name>.configure``: the module that reads system ``name``'s scenario files."""
    return importlib.import_module(f'robust_control_ros.{name}.configure')


def resolve(target):
    """Import ``'module:attribute'`` and return the attribute."""
    module, _, attribute = target.partition(':')
    return getattr(importlib.import_module(module), attribute)
