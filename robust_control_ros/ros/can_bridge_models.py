"""What the ``can_bridge`` node puts on the plant topics of each system (:mod:`robust_control_ros.nodes.can_bridge`).

A model maps the bridge's :class:`~robust_control_ros.can.bridge.Feedback` (SI units, device order) onto the
``joint_states`` the system's controller reads, decodes the controller's ``commands`` into one value per
device, and — with ``can.simulate`` — builds the simulated devices with the scenario's plant behind them and
publishes that plant's ground truth on ``plant_state`` with the labels of ``robust_control_ros.<system>.topics``,
so the run summaries of ``plant_simulator`` runs work unchanged.

The simulated devices step their plant in their own receive thread (one period per SYNC or board command).
The plant is wrapped (:mod:`robust_control_ros.can.device_host`) so that every step leaves a record (plant time
t_k before the step, the state at t_k, what was applied over [t_k, t_k + T)); the node pairs a record with the
stamp of the ``joint_states`` that carried the measurement of the same t_k and publishes it after the cycle, as
``plant_simulator`` does.

Models hold ``period``, ``command_timeout``, ``safe_command``, ``names`` (device order) and
``describe()``, ``decode_command(msg)``, ``joint_row(feedback)`` (the ``joint_states`` sample, flat),
``controller_input(feedback)``, ``joint_state(feedback, stamp_ns)``, ``simulated_devices(bus_config)``,
``reset()``, ``plant_state_rows(stamps)``.

With ``can.simulate: process`` the devices run in the ``sim_drives`` process
(:class:`~robust_control_ros.can.device_host.DeviceHost`): the bridge's model then simulates nothing and
publishes no ``plant_state``.
"""
import numpy as np

from robust_control_ros import systems
from robust_control_ros.can.device_host import PlantRecorder, RecordingBarrierPlant, RecordingRaPkmPlant
from robust_control_ros.config_values import unflatten
from robust_control_ros.errors import ConfigError
from robust_control_ros.ros.conversions import from_multiarray, ns_to_stamp, to_joint_state


def time_key(t):
    """Plant time t (s) as an integer key in ns (a record and a measurement of the same t_k meet on it)."""
    return int(round(t * 1e9))


def remember_stamp(stamps, recorder, stamp_ns):
    """Pair the plant time of the devices' last sample (``recorder.measured_t``) with the stamp of the measurement
    that carried it, in ``stamps`` (time key -> stamp, s; the oldest half dropped beyond 1000 entries)."""
    measured_t = recorder.measured_t
    if measured_t is None:
        return
    stamps[time_key(measured_t)] = stamp_ns * 1e-9
    if len(stamps) > 1000:
        for key in sorted(stamps)[:500]:
            del stamps[key]


class RaPkmCanModel:
    """The RA-PKM through three CiA 402 drives named ``actuator_1..3``: command c (3, N·m), safe command zero torque.

    The drives' scaling quantises the torque (rated torque / 1000 per unit) and the encoder angle (2π / counts per
    rev); ``plant.quantization`` and ``plant.offset`` of the scenario act inside the simulated plant as on
    ``plant_simulator``.
    """

    def __init__(self, node, values):
        from robust_control_ros.ra_pkm import topics
        from robust_control_ros.ra_pkm.configure import build_plant, resolve_plant
        self.topics = topics
        self.names = topics.JOINT_NAMES
        self.model = unflatten(values, 'model')
        self.config = resolve_plant(unflatten(values, 'plant'))
        self.period = self.config['Ts']
        self.command_timeout = self.config['command_timeout']
        self.command_wait = self.config['command_wait']
        self.safe_command = np.zeros(3)
        self._build = lambda: build_plant(self.model, self.config)
        self.recorder = PlantRecorder()
        self.plant = None
        self._sim = None

    def describe(self):
        return (f'RA-PKM behind three CiA 402 drives (RK4, {self.config["n_sub"]} steps per period, encoder offsets '
                f'{list(self.config["offset"])} rad)')

    def check_bus(self, bus_config):
        """The bus must carry the three actuated joints as drives, in order (ConfigError naming ``can.config``)."""
        names = tuple(d.name for d in bus_config.drives)
        if names != tuple(self.names) or bus_config.boards:
            raise ConfigError('can.config', f'the RA-PKM needs the drives {", ".join(self.names)} and no board, '
                                            f'the bus has {", ".join(bus_config.device_names) or "no devices"}')

    def simulated_devices(self, bus_config):
        """:class:`~robust_control_ros.can.sim_drive.SimulatedDrives` with the scenario's plant behind them."""
        from robust_control_ros.can.sim_drive import SimulatedDrives
        self.plant = self._build()
        self.plant.step(np.zeros(3), self.period)          # compile the integrator (numba) before the loop
        self.plant.reset(self.config['x0'])
        self._sim = SimulatedDrives(bus_config, plant=RecordingRaPkmPlant(self.plant, self.recorder))
        return self._sim

    def reset(self):
        """End-effector back to ``plant.x0`` at rest, t = 0 (between two SYNCs: under the drives' lock)."""
        if self._sim is None:
            return 'no simulated plant in this process (can.simulate is false or process): nothing to reset'
        with self._sim._lock:
            self.plant.reset(self.config['x0'])
            self._sim.plant_error = None
            self.recorder.clear()
        return f'end-effector back to x0 = {list(self.config["x0"])} m at rest, t = 0'

    def decode_command(self, msg):
        """c (3, N·m) of a ``commands`` message; CommandError for a wrong size or a non-finite entry.  The
        drives' torque limit is the bridge's to check (a command beyond it faults that drive)."""
        return from_multiarray(msg, len(self.topics.COMMAND_LABELS), field='commands')

    def joint_row(self, feedback):
        """The ``joint_states`` sample of ``feedback``: positions, velocities, efforts of the three joints."""
        return (*feedback.positions, *feedback.velocities, *feedback.efforts)

    def controller_input(self, feedback):
        """What the controller core reads of ``feedback``: [q (3), q̇ (3)]."""
        return np.concatenate((feedback.positions, feedback.velocities))

    def joint_state(self, feedback, stamp_ns):
        return to_joint_state(ns_to_stamp(stamp_ns), self.names, position=feedback.positions,
                              velocity=feedback.velocities, effort=feedback.efforts)

    def plant_state_rows(self, stamps):
        """``plant_state`` rows (:data:`robust_control_ros.ra_pkm.topics.PLANT_STATE_LABELS`) of the steps since
        the last call whose measurement was published (``stamps``: time key → stamp s, entries used are removed)."""
        out = []
        for t, row in self.recorder.take():
            stamp = stamps.pop(time_key(t), None)
            if stamp is not None:
                out.append([stamp, *row])
        return out, self.topics.PLANT_STATE_LABELS


class BarrierCanModel:
    """The boom barrier through its DBC motor board named ``motor``: command δ ∈ [0, 1], safe command 0.

    ``joint_states`` as on ``plant_simulator``: the motor shaft from the board (θ_m, ω_m, k_t i_a of the period
    just ended) and the bar through the gear (θ_m N_g, ω_m N_g, k_t i_a η / N_g).
    """
    safe_command = np.zeros(1)

    def __init__(self, node, values):
        from robust_control_ros.barrier import topics
        from robust_control_ros.barrier.configure import build_plant, resolve_plant
        from robust_control_ros.barrier.params import BarrierParams
        self.topics = topics
        self.names = ('motor',)
        self.params = BarrierParams.from_mapping(unflatten(values, 'params'), where='params')
        self.config = resolve_plant(unflatten(values, 'plant'))
        self.period = self.params.T
        self.command_timeout = self.config['command_timeout']
        self.command_wait = self.config['command_wait']
        self._build = lambda: build_plant(self.params, self.config)
        self.recorder = PlantRecorder()
        self._board = None

    def describe(self):
        return f'barrier behind its DBC board ({self.config["mode"]}, {self.config["n_sub"]} sub-steps)'

    def check_bus(self, bus_config):
        if bus_config.drives or tuple(b.name for b in bus_config.boards) != self.names:
            raise ConfigError('can.config', f'the barrier needs one board named motor and no drive, the bus has '
                                            f'{", ".join(bus_config.device_names) or "no devices"}')

    def simulated_devices(self, bus_config):
        """:class:`~robust_control_ros.can.sim_board.SimulatedBoard` with the scenario's barrier behind it."""
        from robust_control_ros.can.sim_board import SimulatedBoard
        plant = self._build()
        self._build().step(0.0)                  # compile the integrator (numba) now
        self.plant = plant
        self._board = SimulatedBoard(bus_config.boards[0], bus_config.bus, bus_config.master.period,
                                     plant=RecordingBarrierPlant(plant, self.recorder, self.topics))
        return self._board

    def reset(self):
        return 'the barrier has no reset: the bar starts closed and the controller opens it'

    def decode_command(self, msg):
        """δ of a ``commands`` message; the board's duty limits are the bridge's to check."""
        return from_multiarray(msg, len(self.topics.COMMAND_LABELS), field='commands')

    def joint_row(self, feedback):
        """The ``joint_states`` sample of ``feedback``: positions, velocities, efforts of the motor and the bar."""
        theta, omega, torque = float(feedback.positions[0]), float(feedback.velocities[0]), float(feedback.efforts[0])
        n_g = self.params.N_g
        return theta, theta * n_g, omega, omega * n_g, torque, torque * self.params.eta / n_g

    def controller_input(self, feedback):
        """What the controller core reads of ``feedback``: (θ_m, ω_m)."""
        return float(feedback.positions[0]), float(feedback.velocities[0])

    def joint_state(self, feedback, stamp_ns):
        row = self.joint_row(feedback)
        return to_joint_state(ns_to_stamp(stamp_ns), self.topics.JOINT_NAMES, position=row[0:2],
                              velocity=row[2:4], effort=row[4:6])

    def plant_state_rows(self, stamps):
        out = []
        for t, row in self.recorder.take():
            stamp = stamps.pop(time_key(t), None)
            if stamp is not None:
                out.append([stamp, *row])
        return out, self.topics.PLANT_STATE_LABELS


def can_model(node, values):
    """The bridge model of the scenario's ``plant.model`` (ConfigError naming it if the bridge has none).

    Which system has which bridge model is the registry's (:func:`robust_control_ros.systems.can_models`).
    """
    name = values.get('plant.model')
    models = systems.can_models()
    if name not in models:
        raise ConfigError('plant.model', f'the CAN bridge has no model for {name!r} (available: {", ".join(models)})')
    return systems.resolve(models[name])(node, values)
