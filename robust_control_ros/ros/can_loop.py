"""The CAN bridge as the plant of a composed loop: one bus cycle per tick, in the loop's own process.

In separate execution the ``can_bridge`` node runs the bus cycle in its own loop and the controller's command
crosses DDS to reach it (:mod:`robust_control_ros.nodes.can_bridge`).  In composed execution the loop process
(:mod:`robust_control_ros.ros.loop_worker`) owns the bus, with the simulated devices beside it when
``can.simulate`` is set (python-can's ``virtual`` bus connects the buses of one process only); with
``can.simulate: process`` they run in the ``sim_drives`` process (:mod:`robust_control_ros.can.device_host`),
which publishes the plant's rows, and this loop only talks to them over the bus.  Each tick is the
``can_bridge`` node's cycle with the controller in the middle, as in a ros2_control controller manager:

* read: the command staged in the last tick goes out with this SYNC (:meth:`CanBridge.cycle`), and the feedback
  of this SYNC comes back, the measurement of t_k;
* update: the controller answers that measurement;
* write: its command is staged for the next SYNC.  As in separate execution, the command computed from the
  feedback of SYNC k acts from SYNC k+1 (the CAN path's one period of delay); no command is ever late.

No rclpy here: the ``can_bridge`` node of the ``control_loop`` process keeps the services, the parameters, the
lifecycle and the device and bus statuses on /diagnostics, fed by :meth:`CanLoopPlant.status`.
"""
import math
import time

import numpy as np

from robust_control_ros.can.bridge import CanBridge
from robust_control_ros.can.config import scenario_bus_config
from robust_control_ros.errors import CommandError
from robust_control_ros.can.fault_injection import inject_fault
from robust_control_ros.ros.plants.can_common import can_model, remember_stamp
from robust_control_ros.ros.timing import RunHistogram

__all__ = ['bus_config_for', 'configure_bridge', 'CanLoopPlant']


def bus_config_for(values, period):
    """The bus configuration of the CAN node parameters ``values`` with the SYNC period ``period`` (s):
    :func:`robust_control_ros.can.config.scenario_bus_config`."""
    return scenario_bus_config(values, period)


def configure_bridge(bridge, values, clock_offset_ns):
    """Configure ``bridge`` for the node parameters ``values``: with ``can.stamps: bus`` it sends its epoch (ROS
    time now, ``clock_offset_ns`` = ROS minus monotonic time) in a TIME frame; with ``can.devices: process`` it
    waits up to ``sim.device_wait`` for the devices' process to answer.  Returns the device statuses."""
    epoch_ns = None
    if values.get('can.stamps') == 'bus':
        epoch_ns = time.monotonic_ns() + int(clock_offset_ns)
    wait = values.get('sim.device_wait', 0.0) if values.get('can.devices') == 'process' else 0.0
    return bridge.configure(epoch_ns=epoch_ns, wait=wait)


class CanLoopPlant:
    """The bridge, configured and active, and its simulated devices: the plant core of a composed CAN loop.

    Parameters
    ----------
    values : dict
        The ``can_bridge`` node's flat parameters (``plant.*``, ``can.*``, ``sim.feedback_timeout``,
        ``sim.watchdog_min``).
    report : callable
        ``report(key, text)``: a warning for the ``can_bridge`` node's /diagnostics.
    clock_offset_ns : int
        ROS time minus monotonic time, ns (the stamp of a measurement with ``can.stamps: sync``).
    bus_config : BusConfig, optional
        The configuration the ``can_bridge`` node built and checked from its parameters (:func:`bus_config_for`),
        so that the loop process runs the bus the node describes without reading ``can.config`` again; default:
        built here from ``values``.

    Notes
    -----
    The loop calls :meth:`measure` (the bus cycle), :meth:`check_command` and :meth:`step` each tick; the
    ``can_bridge`` node's services come here between two ticks (``reset_requested``, :meth:`recover`,
    :meth:`inject`, :meth:`activate`, :meth:`deactivate`).  A device fault stops commanding that device (and with
    ``on_fault: stop_all`` the others) inside the bridge, whatever the controller sends, until :meth:`recover`.
    """

    many_rows = True        # step() returns the plant_state rows that are complete, none or several per tick

    def __init__(self, values, report, clock_offset_ns, bus_config=None):
        self.model = can_model(None, values)
        self.period = self.model.period
        self.simulate = bool(values.get('can.simulate', True))
        self.plant_clock = values['can.stamps'] == 'plant'
        self.bus_clock = values['can.stamps'] == 'bus'
        if bus_config is None:
            bus_config = bus_config_for(values, self.period)
            self.model.check_bus(bus_config)
        self.bus_config = bus_config
        self.safe = np.asarray(self.model.safe_command, dtype=float)
        self._report = report
        self._clock_offset_ns = int(clock_offset_ns)
        self._period_ns = int(round(self.period * 1e9))
        self.sim = self.model.simulated_devices(self.bus_config) if self.simulate else None
        self.bridge = CanBridge(self.bus_config)
        try:
            configure_bridge(self.bridge, values, clock_offset_ns)
            self.bridge.activate()
        except Exception:
            self.close()
            raise
        self.reset_requested = False
        self._pending = None                # the command staged for the next SYNC
        self._stamps = {}                   # plant time key -> stamp (s) of the measurement of that t_k
        self._feedback = None
        self._latency = RunHistogram()      # SYNC -> last feedback frame, us, over the run
        self._incomplete = 0

    # -- the tick ----------------------------------------------------------------------------------------------
    def measure(self, stamp_ns):
        """One bus cycle: the staged command (or none) leaves with this SYNC; the feedback of this SYNC.

        Returns
        -------
        (Feedback, int, bool)
            The bridge's feedback, the stamp of the measurement (ns: ``stamp_ns``, the loop's plant time, with
            ``can.stamps: plant``; the bridge's epoch + k periods for SYNC k with ``bus``; the instant the SYNC
            went out with ``sync``) and whether a reset took effect.
        """
        reset = False
        if self.reset_requested:
            self.reset_requested = False
            self.model.reset()
            self._stamps.clear()
            reset = True
        pending, self._pending = self._pending, None
        feedback = self.bridge.cycle(pending)
        if self.bus_clock:          # the devices' process stamps the plant's rows of this SYNC alike
            stamp_ns = self.bridge.epoch_ns + feedback.cycle * self._period_ns
        elif not self.plant_clock:
            stamp_ns = int(round(feedback.sync_time * 1e9)) + self._clock_offset_ns
        if math.isfinite(feedback.latency):
            self._latency.add(feedback.latency * 1e6)
        if not feedback.complete:
            self._incomplete += 1
        if self.simulate:
            remember_stamp(self._stamps, self.model.recorder, stamp_ns)
        self._feedback = feedback
        return feedback, stamp_ns, reset

    def check_command(self, command):
        """The controller's command as one finite value per device (CommandError otherwise); the devices' limits
        are the bridge's to enforce (a command beyond a drive's limit faults that drive)."""
        values = np.asarray(command, dtype=float)
        if values.shape != self.safe.shape or not np.all(np.isfinite(values)):
            raise CommandError(f'commands: need {self.safe.size} finite values, got {values.tolist()}')
        return values

    def step(self, command, stamp_ns):
        """Stage ``command`` for the next SYNC; the plant_state rows completed since the last tick (simulated)."""
        self._pending = command
        if not self.simulate:
            return []
        rows, _ = self.model.plant_state_rows(self._stamps)
        return rows

    # -- between ticks -----------------------------------------------------------------------------------------
    def status(self):
        """What the ``can_bridge`` node reports: the device statuses, the bus status and the SYNC latency."""
        feedback = self._feedback
        if feedback is None:
            return {'devices': tuple(self.bridge.status()), 'bus': None, 'latency': {}, 'incomplete': 0}
        latency = {}
        if self._latency.count:
            latency = {'sync_feedback_latency_run_p50_us': self._latency.percentile(50.0),
                       'sync_feedback_latency_run_p99_us': self._latency.percentile(99.0),
                       'sync_feedback_latency_run_max_us': self._latency.percentile(100.0)}
        return {'devices': feedback.devices, 'bus': feedback.bus, 'latency': latency,
                'incomplete': self._incomplete}

    def recover(self, name=None):
        """Clear the fault of ``name`` (or of every device); the names of the devices recovered."""
        return [status.name for status in self.bridge.recover(name)]

    def inject(self, text):
        """One ``sim.fault`` into the simulated devices (:func:`robust_control_ros.can.fault_injection.inject_fault`)."""
        inject_fault(text, self.sim, self.bus_config, self.bridge)

    def activate(self):
        """Enable every device again (after :meth:`deactivate`); their statuses."""
        return [status.name for status in self.bridge.activate()]

    def deactivate(self):
        """Quick-stop every device; their statuses."""
        return [status.name for status in self.bridge.deactivate()]

    def close(self):
        """Quick stop, close the bus, stop the simulated devices (the end of the loop)."""
        try:
            if self.bridge.state != 'unconfigured':
                self.bridge.shutdown()
        finally:
            if self.sim is not None:
                self.sim.stop()
                self.sim = None
