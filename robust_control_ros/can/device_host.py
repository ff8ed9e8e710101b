"""The simulated CAN devices of a scenario with its plant behind them, as "the hardware" of a process of its own.

A :class:`DeviceHost` joins the scenario's bus (:func:`robust_control_ros.can.bus.open_bus`; ``udp_multicast``
between processes of this host) with the simulated CiA 402 drives (RA-PKM:
:class:`~robust_control_ros.can.sim_drive.SimulatedDrives`) or the DBC board (barrier:
:class:`~robust_control_ros.can.sim_board.SimulatedBoard`), and the scenario's plant behind them, so that the
``can_bridge`` process talks to them as it would to real devices, and ``candump``-like tools
(``python -m can.logger -i udp_multicast -c 239.74.163.2``) see every frame.  The ``sim_drives`` node
(:mod:`robust_control_ros.nodes.sim_drives`) is its thin ROS adapter: ``plant_state`` and ``~/reset``.

Every plant step leaves a row of the plant's ground truth (the labels of ``robust_control_ros.<system>.topics``
``PLANT_STATE_LABELS``: the state at t_k and what was applied over [t_k, t_k + T)).  Stamps (the ``stamp``
column), by the bus time of :mod:`robust_control_ros.can.bus`: the bridge sends its epoch E in a TIME frame at
configure, before its first SYNC, and stamps the feedback of its k-th SYNC (the k-th board command) with
E + k·T.  The host takes E from that frame, counts the SYNCs (commands) from it, and stamps the row of the
plant's state sampled at the k-th with the same E + k·T: the ``joint_states`` sample that carried the
measurement of t_k, the controller's row that answered it and the plant's row of t_k share one stamp, as with a
plant simulator, though they come from two processes.  Rows sampled before any TIME frame carry no stamp and are
not published.  Both counts hold as long as no frame is lost between the processes (the loopback) and the bridge
is configured once per run; a bridge configured again sends a new TIME frame and both counts restart.

No rclpy here.
"""
import collections
import math
import threading

import numpy as np

from robust_control_ros.can.bus import TIME_COB_ID, epoch_of
from robust_control_ros.config_values import unflatten
from robust_control_ros.errors import CommandError, ConfigError

__all__ = ('PlantRecorder', 'RecordingRaPkmPlant', 'RecordingBarrierPlant', 'DeviceHost', 'HOSTED_SYSTEMS')


class PlantRecorder:
    """Rows of the plant's steps, written by the simulated devices' receive thread, taken by the host's user.

    Parameters
    ----------
    period : float, optional
        The SYNC (command) period T, s: with it, a sample taken after a TIME frame is stamped with the bus time
        E + k·T (see the module docstring).

    Attributes
    ----------
    measured_t : float or None
        Plant time of the devices' last sample, s.
    epoch_ns : int or None
        E of the last TIME frame, ns.
    cycle : int
        Samples (SYNCs, board commands) since that frame.
    """

    def __init__(self, period=None):
        self._lock = threading.Lock()
        self._rows = collections.deque(maxlen=10000)
        self.period_ns = None if period is None else int(round(period * 1e9))
        self.measured_t = None
        self.epoch_ns = None
        self.cycle = 0
        self._stamp_ns = None

    def on_time(self, can_id, data, timestamp):
        """A TIME frame: the bus time starts again at its epoch (a listener of the devices' receive thread)."""
        try:
            epoch = epoch_of(data)
        except ValueError:
            return
        self.epoch_ns = epoch
        self.cycle = 0
        self._stamp_ns = None

    def sampled(self, t):
        """The devices sampled the plant at plant time ``t`` (s): one more SYNC (command) of the bus time."""
        self.measured_t = t
        if self.epoch_ns is not None and self.period_ns is not None:
            self.cycle += 1
            self._stamp_ns = self.epoch_ns + self.cycle * self.period_ns

    def add(self, row):
        """Keep ``(t, values)`` of one step, with the bus-time stamp of the sample it started from."""
        with self._lock:
            self._rows.append((row[0], row[1], self._stamp_ns))

    def take(self):
        """``[(t, values), ...]`` since the last call (the bridge pairs them with its own stamps)."""
        with self._lock:
            rows = [(t, values) for t, values, _ in self._rows]
            self._rows.clear()
        return rows

    def take_stamped(self):
        """``plant_state`` rows ``[stamp s, *values]`` since the last call; rows without a bus time are dropped."""
        with self._lock:
            rows = [[stamp * 1e-9, *values] for _, values, stamp in self._rows if stamp is not None]
            self._rows.clear()
        return rows

    def clear(self):
        with self._lock:
            self._rows.clear()


class RecordingRaPkmPlant:
    """:class:`robust_control_ros.ra_pkm.plant.RaPkmPlant` behind the simulated drives, recording every step.

    ``measure()`` gives the encoder angles and rates of the three actuated joints (what the drives sample);
    ``step(torques, dt)`` records (t, q, q̇, EE state, torques, left_workspace) before integrating.  A plant that
    leaves its workspace raises on (the drives fault with a device-specific EMCY) after its row, flagged 1,
    is recorded.
    """

    def __init__(self, plant, recorder):
        self.plant = plant
        self.recorder = recorder

    def measure(self):
        self.recorder.sampled(self.plant.t)
        return self.plant.measure()

    def step(self, torques, dt):
        from robust_control_ros.ra_pkm.plant import PlantLeftWorkspace
        p = self.plant
        t, q, qd, s = p.t, np.array(p.q), np.array(p.qd), np.array(p.state)
        applied = np.asarray(torques, dtype=float).copy()
        try:
            p.step(applied, dt)
        except PlantLeftWorkspace:
            self.recorder.add((t, [t, *q, *qd, *s, *applied, 1.0]))
            raise
        self.recorder.add((t, [t, *q, *qd, *s, *applied, 0.0]))


class RecordingBarrierPlant:
    """The barrier plant behind the simulated board (:class:`~robust_control_ros.can.sim_board.BarrierPlantAdapter`
    protocol: ``step(duty, dt)``, ``measure() -> (θ_m, ω_m, i_a)``), recording every period."""

    def __init__(self, plant, recorder, topics):
        self.plant = plant
        self.recorder = recorder
        self.topics = topics
        self.i_mean = 0.0

    def measure(self):
        self.recorder.sampled(self.plant.state.t)
        m = self.plant.measure()
        return m.theta_m, m.omega_m, self.i_mean

    def step(self, duty, dt):
        if abs(dt - self.plant.T) > 1e-9:
            raise CommandError(f'the barrier plant steps one period of {self.plant.T:g} s, asked for {dt:g} s')
        s = self.plant.state
        record = self.plant.step(duty)
        self.i_mean = record.i_mean
        impact = record.impact
        self.recorder.add((s.t, [
            s.t, s.theta_m, s.omega_m, s.theta_bar, s.omega_bar, record.delta_applied, record.i_mean, record.i_max,
            record.u_a_mean, record.e_a, self.topics.CONTACT_CODES[s.contact],
            impact.t if impact is not None else math.nan, impact.omega_bar if impact is not None else math.nan]))


class _RaPkmDevices:
    """Three simulated CiA 402 drives ``actuator_1..3`` and the RA-PKM of the scenario."""

    def __init__(self, values):
        from robust_control_ros.ra_pkm import topics
        from robust_control_ros.ra_pkm.configure import build_plant, resolve_plant
        self.topics = topics
        self.model = unflatten(values, 'model')
        self.config = resolve_plant(unflatten(values, 'plant'))
        self.period = self.config['Ts']
        self._build = lambda: build_plant(self.model, self.config)

    def check_bus(self, bus_config):
        names = tuple(d.name for d in bus_config.drives)
        if names != tuple(self.topics.JOINT_NAMES) or bus_config.boards:
            raise ConfigError('can.config', f'the RA-PKM needs the drives {", ".join(self.topics.JOINT_NAMES)} and '
                                            f'no board, the bus has {", ".join(bus_config.device_names) or "no devices"}')

    def build(self, bus_config, recorder):
        from robust_control_ros.can.sim_drive import SimulatedDrives
        self.plant = self._build()
        self.plant.step(np.zeros(3), self.period)          # compile the integrator (numba) before the first SYNC
        self.plant.reset(self.config['x0'])
        return SimulatedDrives(bus_config, plant=RecordingRaPkmPlant(self.plant, recorder), start=False)

    def reset(self, devices):
        self.plant.reset(self.config['x0'])
        devices.plant_error = None
        return f'end-effector back to x0 = {list(self.config["x0"])} m at rest, t = 0'

    def describe(self):
        return f'three simulated CiA 402 drives and the RA-PKM (RK4, {self.config["n_sub"]} steps per period)'


class _BarrierDevices:
    """The simulated DBC board ``motor`` and the boom barrier of the scenario."""

    def __init__(self, values):
        from robust_control_ros.barrier import topics
        from robust_control_ros.barrier.configure import build_plant, resolve_plant
        from robust_control_ros.barrier.params import BarrierParams
        self.topics = topics
        self.params = BarrierParams.from_mapping(unflatten(values, 'params'), where='params')
        self.config = resolve_plant(unflatten(values, 'plant'))
        self.period = self.params.T
        self._build = lambda: build_plant(self.params, self.config)

    def check_bus(self, bus_config):
        if bus_config.drives or tuple(b.name for b in bus_config.boards) != ('motor',):
            raise ConfigError('can.config', f'the barrier needs one board named motor and no drive, the bus has '
                                            f'{", ".join(bus_config.device_names) or "no devices"}')

    def build(self, bus_config, recorder):
        from robust_control_ros.can.sim_board import SimulatedBoard
        self._build().step(0.0)                  # compile the integrator (numba) now
        self.plant = self._build()
        return SimulatedBoard(bus_config.boards[0], bus_config.bus, bus_config.master.period,
                              plant=RecordingBarrierPlant(self.plant, recorder, self.topics), start=False)

    def reset(self, devices):
        return 'the barrier has no reset: the bar starts closed and the controller opens it'

    def describe(self):
        return f'the simulated DBC board and the barrier ({self.config["mode"]}, {self.config["n_sub"]} sub-steps)'


#: ``plant.model`` -> the devices and plant a host runs for it.
HOSTED_SYSTEMS = {'ra_pkm': _RaPkmDevices, 'barrier': _BarrierDevices}


class DeviceHost:
    """The simulated devices of a scenario's bus and its plant, on the bus, stamping the plant's rows by bus time.

    Parameters
    ----------
    values : dict
        The flat node parameters of ``sim_drives`` (those of ``can_bridge``: ``plant.*``, ``model.*`` or
        ``params.*``, ``can.*``, ``sim.feedback_timeout``, ``sim.watchdog_min``).
    bus_config : BusConfig, optional
        Default: :func:`robust_control_ros.can.config.scenario_bus_config` of ``values``.
    start : bool
        Join the bus now (drives: boot-up and PRE-OPERATIONAL; they wait for the bridge's configuration).

    Raises
    ------
    ConfigError
        For a ``plant.model`` without simulated devices, or a bus that does not carry the system's devices.
    """

    def __init__(self, values, bus_config=None, *, start=True):
        from robust_control_ros.can.config import scenario_bus_config
        name = values.get('plant.model')
        if name not in HOSTED_SYSTEMS:
            raise ConfigError('plant.model', f'no simulated CAN devices for {name!r} (available: '
                                             f'{", ".join(HOSTED_SYSTEMS)})')
        self.system = HOSTED_SYSTEMS[name](values)
        self.period = self.system.period
        self.labels = self.system.topics.PLANT_STATE_LABELS
        self.bus_config = bus_config if bus_config is not None else scenario_bus_config(values, self.period, devices_side=True)
        self.system.check_bus(self.bus_config)
        self.recorder = PlantRecorder(self.period)
        self.devices = self.system.build(self.bus_config, self.recorder)
        self.devices.subscribe(TIME_COB_ID, self.recorder.on_time)
        self.started = False
        if start:
            self.start()

    def start(self):
        """Join the bus with the devices (their receive thread and heartbeats start)."""
        if not self.started:
            self.devices.start()
            self.started = True

    def stop(self):
        """Leave the bus."""
        if self.started:
            self.devices.stop()
            self.started = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()

    def reset(self):
        """The plant back to its initial state at t = 0, between two SYNCs (commands); what was done, in words."""
        with self.devices.lock:
            message = self.system.reset(self.devices)
            self.recorder.clear()
        return message

    def take_rows(self):
        """The ``plant_state`` rows (:attr:`labels`) stamped since the last call."""
        return self.recorder.take_stamped()

    @property
    def cycles(self):
        """SYNCs (board commands) handled since the devices joined the bus."""
        return self.devices.cycles

    def describe(self):
        """The devices and plant, and the bus, in words."""
        bus = self.bus_config.bus
        return f'{self.system.describe()} on {bus.interface}:{bus.channel}'
