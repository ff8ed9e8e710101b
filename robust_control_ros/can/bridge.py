"""Pure core of the ``can_bridge`` node: lifecycle, one SYNC cycle, commands in SI, feedback in SI, faults.

The lifecycle follows ros2_control's hardware interfaces: :meth:`CanBridge.configure` opens
the bus, reads the EDS files, configures and maps every drive over SDO and starts NMT; :meth:`activate`
enables operation; :meth:`deactivate` quick-stops; :meth:`cleanup` returns the drives to NMT PRE-OPERATIONAL
and closes the bus.  In between, a fixed-rate loop calls :meth:`cycle` once per control period::

    bridge.configure(); bridge.activate()
    feedback = bridge.cycle()                   # SYNC 0
    while running:                              # at the SYNC rate
        command = controller.update(t, feedback.positions, ...)
        feedback = bridge.cycle(command)        # RPDOs + SYNC, then wait for the TPDOs of this SYNC

One cycle: process what arrived since the last one (heartbeats, EMCY, late frames, error frames), check the
heartbeat consumers, send each device its frame (RPDO1 = controlword + target, or the board's command),
send the SYNC, then read until every TPDO / reply of this SYNC is in or ``master.feedback_timeout`` has
passed.  The drives apply the targets at that SYNC and sample their actual values there, so the feedback
of cycle k is the state at t_k and the command sent in cycle k acts over [t_k, t_k+1): a controller that
computes its command from the feedback of cycle k−1 sees one period of delay (the CAN path's delay that a
lock-step simulator does not have).

No thread runs outside :meth:`configure` (a python-can ``Notifier`` serves the SDO transfers there and is
stopped before it returns): everything else happens in the caller's thread, so the later lifecycle node
can call the core from its timer callback.

Faults (:mod:`robust_control_ros.can.faults`) stop commanding the device (quick stop; a board's enable off),
are reported in :class:`DeviceStatus`, and with ``on_fault: stop_all`` hold every other device too; nothing
restarts until :meth:`recover` is called.
"""
import math
import time
from dataclasses import dataclass

import can
import numpy as np

from robust_control_ros.can import objects as od
from robust_control_ros.can.bus import TIME_COB_ID, open_bus, time_frame
from robust_control_ros.can.cia402 import Cia402Drive
from robust_control_ros.can.config import BusConfig, bus_load
from robust_control_ros.can.dbc import DbcBoard
from robust_control_ros.can.faults import DeviceError, LifecycleError, decode_error_frame
from robust_control_ros.errors import CommandError, ConfigError

__all__ = ['LIFECYCLE_STATES', 'DeviceStatus', 'BusStatus', 'Feedback', 'CanBridge']

#: Lifecycle states of the bridge (ROS 2 managed-node names).
LIFECYCLE_STATES = ('unconfigured', 'inactive', 'active')


@dataclass(frozen=True)
class DeviceStatus:
    """What ``/diagnostics`` reports of one device.

    Attributes
    ----------
    name, kind : str
        Device name and ``'cia402'`` or ``'dbc'``.
    nmt_state : str or None
        NMT state from the last heartbeat (drives), None for boards or before any heartbeat.
    state : str
        CiA 402 state of the last statusword, or the board's state.
    enabled : bool
        The device is being commanded (in operation, no fault, not held).
    last_emcy : int or None
        Error code of the last EMCY (0 after an error reset).
    fault : Fault or None
        The fault that stopped the device, until :meth:`CanBridge.recover`.
    held : bool
        Stopped because another device faulted (``on_fault: stop_all``).
    missed_cycles, bad_frames : int
        Cycles without complete feedback, frames of the wrong length (totals since configure).
    dropped_sdo_responses : int
        Frames on the drive's SDO response COB-ID that answered no request of the bridge (since configure).
    """

    name: str
    kind: str
    nmt_state: str
    state: str
    enabled: bool
    last_emcy: int
    fault: object
    held: bool
    missed_cycles: int
    bad_frames: int
    dropped_sdo_responses: int = 0


@dataclass(frozen=True)
class BusStatus:
    """Bus health: controller state, error frames and counters, send failures, timing of the last cycle.

    Attributes
    ----------
    state : str
        ``'ok'``, ``'error_passive'`` or ``'bus_off'``.
    error_frames, send_failures, foreign_frames : int
        Error frames received, frames that could not be sent, frames nobody on this bus config sends
        (including every 29-bit, remote and CAN FD frame: the devices here send 11-bit data frames only).
    tx_errors, rx_errors : int
        The controller's error counters from the last error frame that carried them.
    cycles : int
        SYNC cycles since configure.
    latency : float
        SYNC sent → last feedback frame of that cycle in, s (NaN if the cycle was incomplete).
    bus_load : float
        Share of the bit rate one cycle needs at the configured period (without stuff bits).
    """

    state: str
    error_frames: int
    tx_errors: int
    rx_errors: int
    send_failures: int
    foreign_frames: int
    cycles: int
    latency: float
    bus_load: float


@dataclass(frozen=True)
class Feedback:
    """Result of one cycle, in SI units and device order (drives, then boards).

    Attributes
    ----------
    cycle : int
        Index of the SYNC this feedback answers (1 for the first).
    t : float
        Bus time ``cycle * master.period``, s.
    names : tuple of str
    positions, velocities, efforts : numpy.ndarray
        Joint angle (rad), rate (rad/s), torque (N·m); a board gives θ_m, ω_m and k_t i_a.
    fresh : numpy.ndarray of bool
        The device's feedback arrived in this cycle (else the values are the last ones received).
    complete : bool
        Every expected device answered within the feedback timeout.
    latency : float
        SYNC → last feedback frame, s (NaN if incomplete).
    sync_time : float
        ``time.perf_counter()`` when the cycle's frames went out, s: the instant the devices sampled (a CiA 402
        drive on the SYNC, a board on its command frame), which stamps the measurement, not its arrival.
    devices : tuple of DeviceStatus
    bus : BusStatus
    """

    cycle: int
    t: float
    names: tuple
    positions: np.ndarray
    velocities: np.ndarray
    efforts: np.ndarray
    fresh: np.ndarray
    complete: bool
    latency: float
    sync_time: float
    devices: tuple
    bus: BusStatus




class CanBridge:
    """The CAN bridge core for one bus.

    Parameters
    ----------
    config : BusConfig
    bus_factory : callable, optional
        ``bus_factory(config.bus) -> can.BusABC``; default :func:`robust_control_ros.can.bus.open_bus`.  Tests
        pass a wrapper to inject bus faults.

    Attributes
    ----------
    state : str
        One of :data:`LIFECYCLE_STATES`.
    names : tuple of str
        Device names in command / feedback order.
    epoch_ns : int or None
        The bus time's origin E sent in the TIME frame of the last :meth:`configure` (ns, whole ms), or None:
        SYNC k is at E + k·T (:mod:`robust_control_ros.can.bus`).
    """

    def __init__(self, config, *, bus_factory=None):
        if not isinstance(config, BusConfig):
            raise ConfigError('config', f'must be a BusConfig, got {type(config).__name__}')
        self.config = config
        self.names = config.device_names
        self.state = 'unconfigured'
        self._bus_factory = bus_factory or open_bus
        self._bus = None
        self._network = None
        self.devices = ()
        self._bus_load = bus_load(config)['nominal']
        self.epoch_ns = None
        self._reset_counters()

    def _reset_counters(self):
        self._cycle = 0
        self._sync_time = None
        self._bus_state = 'ok'
        self._error_frames = 0
        self._tx_errors = 0
        self._rx_errors = 0
        self._send_failures = 0
        self._foreign_frames = 0
        self._latency = math.nan
        self._feedback = None
        self._status_cache = {}

    # ------------------------------------------------------------------ lifecycle
    def configure(self, epoch_ns=None, wait=0.0):
        """Open the bus, read the EDS files, configure and map every drive, start NMT.

        Parameters
        ----------
        epoch_ns : int, optional
            The bus time's origin E (ns since the Unix epoch): sent, in whole ms, in a CANopen TIME frame after
            the NMT start and before the first SYNC, so that devices stamp SYNC k with E + k·T as the bridge does
            (:attr:`epoch_ns`).  None: no TIME frame.
        wait : float
            For devices that may still be booting (a device host started with the bridge), s: a drive that does
            not answer is asked again until this much time has passed, and every board is sent its safe command
            (enable off, duty 0) until it has answered once (a board speaks only when spoken to).

        Returns
        -------
        tuple of DeviceStatus

        Raises
        ------
        ConfigError
            For an EDS / DBC the configuration cannot use, or a drive that contradicts the configuration.
        DeviceError
            For a drive that does not answer, refuses an SDO, or does not reach NMT OPERATIONAL.
        LifecycleError
            If the bridge is already configured.

        On any error the bus is closed again and the bridge stays unconfigured.
        """
        self._require('unconfigured')
        deadline = time.perf_counter() + float(wait)
        while True:
            try:
                return self._configure(epoch_ns, ping_boards=wait > 0.0)
            except DeviceError:
                if time.perf_counter() >= deadline:
                    raise
            time.sleep(0.2)

    def _configure(self, epoch_ns, ping_boards=False):
        import canopen
        master = self.config.master
        drives = [Cia402Drive(d, master, f'can.drives[{i}]') for i, d in enumerate(self.config.drives)]
        boards = [DbcBoard(b, master, f'can.boards[{i}]') for i, b in enumerate(self.config.boards)]
        self.devices = tuple(drives) + tuple(boards)
        self._drives = tuple(drives)
        self._reset_counters()
        self._bus = self._bus_factory(self.config.bus)
        self._network = canopen.Network(self._bus)
        self._handlers = {}
        self._sdo_ids = set()
        for device in self.devices:
            for can_id, handler in device.frame_handlers().items():
                self._handlers[can_id] = (device, handler)
        for drive in drives:
            self._network.add_node(drive.node)
            self._sdo_ids.add(drive.sdo_response_id)
        notifier = can.Notifier(self._bus, [self._dispatch], timeout=0.01)
        try:
            for drive in drives:
                self._nmt(od.NMT_ENTER_PRE_OPERATIONAL, drive)
            for drive in drives:
                drive.configure(master.period_us)
            for drive in drives:
                drive.nmt_state = None          # only heartbeats after the start command count
                self._nmt(od.NMT_START, drive)
            self._wait_operational(drives)
            if ping_boards:
                self._ping(boards)
        except BaseException:
            notifier.stop()
            self._close()
            raise
        notifier.stop()
        self.epoch_ns = None
        if epoch_ns is not None:
            data = time_frame(epoch_ns)
            self.epoch_ns = int(epoch_ns) // 1_000_000 * 1_000_000
            try:
                self._bus.send(can.Message(arbitration_id=TIME_COB_ID, data=data, is_extended_id=False))
            except can.CanError as exc:
                self._close()
                raise DeviceError('bus', f'the TIME frame could not be sent: {exc}') from None
        for drive in drives:
            drive.nmt_watch = True
            drive.heartbeat_armed = True
        for board in boards:
            board.armed = True
        self.state = 'inactive'
        return self.status()

    def _wait_operational(self, drives):
        longest = max((2.0 * d.config.heartbeat.producer + d.config.heartbeat.consumer for d in drives), default=0.0)
        deadline = time.perf_counter() + longest + 0.1
        while True:
            waiting = [d for d in drives if d.nmt_state != od.NMT_OPERATIONAL]
            if not waiting:
                return
            if time.perf_counter() > deadline:
                d = waiting[0]
                seen = 'no heartbeat' if d.nmt_state is None else od.NMT_STATE_NAMES.get(d.nmt_state, d.nmt_state)
                raise DeviceError(d.name, f'did not report NMT OPERATIONAL after the start command ({seen})')
            time.sleep(0.001)

    def _ping(self, boards, seconds=0.5):
        """Send every board its safe command (enable off, duty 0) until each has answered once, for boards that
        may still be booting: a board speaks only when spoken to (DeviceError naming the first that did not)."""
        for board in boards:
            board.last_reply = None
        deadline = time.perf_counter() + seconds
        while True:
            waiting = [b for b in boards if b.last_reply is None]
            if not waiting:
                break
            if time.perf_counter() > deadline:
                raise DeviceError(waiting[0].name, f'did not answer its command within {seconds:g} s')
            for board in waiting:
                can_id, data = board.control_frame()
                self._bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))
            time.sleep(0.05)
        for board in boards:
            board.awaiting_since = None

    def activate(self, settle=True):
        """Enable operation of every device (CiA 402: shutdown → switch on → enable operation).

        Parameters
        ----------
        settle : bool
            Run cycles at the SYNC rate with safe commands until every device is in operation or faulted
            (a refusing device faults with ``enable_refused`` after ``master.enable_timeout``).  Without it
            the caller's own cycles carry the enabling; commands reach a device only once it is enabled.

        Returns
        -------
        tuple of DeviceStatus
        """
        self._require('inactive')
        for device in self.devices:
            device.request_enable(self._cycle)
        self.state = 'active'
        if settle:
            self.write_safe()
            self._settle(lambda: all(d.fault or d.held or d.in_operation for d in self.devices),
                         self.config.master.enable_timeout)
        return self.status()

    def deactivate(self, settle=True):
        """Quick-stop every device (boards: enable off) and stop commanding.

        With ``settle`` cycles run at the SYNC rate until every device has stopped or
        ``master.stop_timeout`` has passed.  Returns the device statuses.
        """
        self._require('active')
        for device in self.devices:
            device.intent = 'stop'
            device.command_units = None
        self.state = 'inactive'
        if settle:
            self._settle(lambda: all(d.stopped or not d.alive for d in self.devices), self.config.master.stop_timeout)
        return self.status()

    def cleanup(self):
        """Send the drives to NMT PRE-OPERATIONAL and close the bus."""
        self._require('inactive')
        for drive in self._drives:
            try:
                self._nmt(od.NMT_ENTER_PRE_OPERATIONAL, drive)
            except Exception:  # the bus may be gone; closing it is all that is left
                pass
        self._close()
        self.state = 'unconfigured'

    def shutdown(self):
        """Leave whatever state for unconfigured (deactivate with a quick stop, then clean up)."""
        if self.state == 'active':
            self.deactivate(settle=True)
        if self.state == 'inactive':
            self.cleanup()

    def _close(self):
        if self._bus is not None:
            try:
                self._bus.shutdown()
            finally:
                self._bus = None
                self._network = None

    def _require(self, *states):
        if self.state not in states:
            raise LifecycleError(f'not allowed in the {self.state} state (needs {" or ".join(states)})')

    def _settle(self, done, seconds):
        period = self.config.master.period
        n = self.config.master.cycles(seconds) + 2
        start = time.perf_counter()
        for k in range(n):
            self.cycle()
            if done():
                return True
            pause = start + (k + 1) * period - time.perf_counter()
            if pause > 0:
                time.sleep(pause)
        return False

    # ------------------------------------------------------------------ commands
    def write_commands(self, values):
        """Stage one command per device for the next SYNC, in SI units.

        Parameters
        ----------
        values : sequence of float
            Per device in :attr:`names` order: torque (N·m, CST), velocity (rad/s, CSV), position (rad,
            CSP) at the joint, or the duty cycle of a board.  A device that is not being commanded
            (enabling, faulted, held, inactive) ignores its entry.

        Raises
        ------
        CommandError
            For a wrong length or a non-finite entry; nothing is staged then.

        Notes
        -----
        An entry beyond the device's limits does not raise: it faults that device (``command_limit``),
        which stops being commanded, and the others take their entries.
        """
        self._require('inactive', 'active')
        n = len(self.devices)
        try:
            values = [float(v) for v in values]
        except (TypeError, ValueError):
            raise CommandError(f'commands must be {n} numbers, got {values!r}') from None
        if len(values) != n:
            raise CommandError(f'commands must be {n} numbers ({", ".join(self.names)}), got {len(values)}')
        for name, v in zip(self.names, values):
            if not math.isfinite(v):
                raise CommandError(f'command for {name} must be finite, got {v}')
        staged = []
        for device, v in zip(self.devices, values):
            staged.append(device.check_command(v) if device.commanding else None)
        for device, units in zip(self.devices, staged):
            if isinstance(units, str):
                device.command_units = None
                self._trip(device, 'command_limit', units)
            elif units is not None:
                device.command_units = units

    def write_safe(self):
        """Give every device its safe output at the next SYNC (zero torque / velocity, hold position, duty 0),
        e.g. when the controller's command is stale or was refused."""
        for device in self.devices:
            device.command_units = None

    # ------------------------------------------------------------------ one cycle
    def cycle(self, commands=None):
        """One control period: optionally :meth:`write_commands`, then :meth:`sync` and :meth:`collect`."""
        if commands is not None:
            self.write_commands(commands)
        self.sync()
        return self.collect()

    def sync(self):
        """Process what arrived, check the heartbeat consumers, send every device its frame, then the SYNC."""
        self._require('inactive', 'active')
        self._drain()
        now = time.perf_counter()
        for device in self.devices:
            reason = device.check_timeout(now)
            if reason is not None:
                self._trip(device, *reason)
        for device in self.devices:
            device.begin_cycle()
        frames = [device.control_frame() for device in self.devices]
        if self._drives:
            frames.append((od.SYNC_COB_ID, b''))
        self._cycle += 1
        self._sync_time = time.perf_counter()
        if self._bus_state == 'bus_off':
            return
        try:
            for can_id, data in frames:
                self._bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))
        except can.CanError as exc:
            self._send_failures += 1
            self._bus_state = 'bus_off'
            self._trip_all('bus_off', f'send failed: {exc}')

    def collect(self, timeout=None):
        """Read until every expected TPDO / reply of the last SYNC is in, or the timeout is over.

        Parameters
        ----------
        timeout : float, optional
            Seconds after the SYNC; default ``master.feedback_timeout``.

        Returns
        -------
        Feedback
        """
        self._require('inactive', 'active')
        if self._sync_time is None:
            raise LifecycleError('collect() needs a sync() first')
        deadline = self._sync_time + (self.config.master.feedback_timeout if timeout is None else timeout)
        waiting = [d for d in self.devices if d.expects_feedback]
        if self._bus_state != 'bus_off':
            while not all(d.complete for d in waiting):
                remaining = deadline - time.perf_counter()
                if remaining <= 0.0:
                    break
                msg = self._bus.recv(remaining)
                if msg is not None:
                    self._dispatch(msg)
        complete = bool(waiting) and all(d.complete for d in waiting)
        if complete:
            self._latency = max(d.complete_time for d in waiting) - self._sync_time
        else:
            self._latency = math.nan
        for device in self.devices:
            for fault in device.end_cycle(self._cycle):
                self._trip(device, *fault)
        self._feedback = self._make_feedback(complete)
        return self._feedback

    def read_feedback(self):
        """The feedback of the last cycle (None before the first)."""
        return self._feedback

    def _make_feedback(self, complete):
        devices = self.devices
        return Feedback(
            cycle=self._cycle, t=self._cycle * self.config.master.period, names=self.names,
            positions=np.array([d.position() for d in devices]),
            velocities=np.array([d.velocity() for d in devices]),
            efforts=np.array([d.effort() for d in devices]),
            fresh=np.array([d.fresh for d in devices], dtype=bool),
            complete=complete, latency=self._latency, sync_time=self._sync_time, devices=self.status(),
            bus=self.bus_status())

    # ------------------------------------------------------------------ recovery and status
    def recover(self, name=None):
        """Clear the fault of one device (``name``) or of all, the only way out of a fault.

        A drive in FAULT gets a fault reset (rising edge of controlword bit 7), a drive out of NMT OPERATIONAL
        an NMT start; while the bridge is active the device is enabled again (``enable_timeout`` applies).
        With ``on_fault: stop_all`` the held devices resume once no device has a fault.  A bus-off or
        error-passive state is taken as cleared by this request (the operator restarted the interface); if the
        bus is still bad the next frame faults every device again.

        Returns
        -------
        tuple of DeviceStatus
            Of the devices recovered.

        Raises
        ------
        ConfigError
            Naming ``name`` for an unknown device.
        """
        self._require('inactive', 'active')
        if name is None:
            targets = self.devices
        else:
            targets = tuple(d for d in self.devices if d.name == name)
            if not targets:
                raise ConfigError('name', f'unknown device {name!r} (devices: {", ".join(self.names)})')
        now = time.perf_counter()
        if self._bus_state != 'ok':
            # whatever fault the devices kept (the first one), a bus-off that came after it must not outlast
            # the request: the bridge sends nothing while bus-off, so no device could come back
            self._bus_state = 'ok'
        for device in targets:
            if device.fault is None:
                continue
            kind = device.fault.kind
            device.clear_fault(self._cycle)
            if device.kind == 'cia402':
                device.last_heartbeat = now
                if device.nmt_state != od.NMT_OPERATIONAL or kind == 'nmt_state':
                    device.restart_nmt(now)
                    self._nmt(od.NMT_START, device)
            else:
                device.last_reply = now
                device.awaiting_since = None
        self._apply_policy()
        return tuple(s for s in self.status() if s.name in {d.name for d in targets})

    def status(self):
        """:class:`DeviceStatus` of every device (the same objects as long as nothing changed: the status of
        every cycle costs a comparison, not a construction)."""
        out = []
        for i, d in enumerate(self.devices):
            nmt, state, emcy = d.status_fields()
            key = (nmt, state, d.commanding, emcy, d.fault, d.held, d.missed_cycles, d.bad_frames,
                   d.dropped_sdo_responses)
            cached = self._status_cache.get(i)
            if cached is None or cached[0] != key:
                cached = (key, DeviceStatus(d.name, d.kind, *key))
                self._status_cache[i] = cached
            out.append(cached[1])
        return tuple(out)

    def bus_status(self):
        """:class:`BusStatus` now."""
        return BusStatus(self._bus_state, self._error_frames, self._tx_errors, self._rx_errors, self._send_failures,
                         self._foreign_frames, self._cycle, self._latency, self._bus_load)

    # ------------------------------------------------------------------ receiving
    def _drain(self):
        while True:
            msg = self._bus.recv(0.0)
            if msg is None:
                return
            self._dispatch(msg)

    def _dispatch(self, msg):
        if msg.is_error_frame:
            self._on_error_frame(msg)
            return
        if msg.is_extended_id or msg.is_remote_frame or msg.is_fd:
            self._foreign_frames += 1          # no device of this bus sends one: never a PDO, EMCY, ...
            return
        entry = self._handlers.get(msg.arbitration_id)
        if entry is None:
            if msg.arbitration_id in self._sdo_ids and self._network is not None:
                self._network.notify(msg.arbitration_id, msg.data, msg.timestamp)
            else:
                self._foreign_frames += 1
            return
        device, handler = entry
        fault = handler(msg, time.perf_counter())
        if fault is not None:
            self._trip(device, *fault)

    def _on_error_frame(self, msg):
        error = decode_error_frame(msg)
        self._error_frames += 1
        if error.tx_errors or error.rx_errors:
            self._tx_errors, self._rx_errors = error.tx_errors, error.rx_errors
        if error.bus_off:
            self._bus_state = 'bus_off'
            self._trip_all('bus_off', 'error frame: the controller is bus-off')
        elif error.passive:
            if self._bus_state == 'ok':
                self._bus_state = 'error_passive'
            self._trip_all('bus_error', f'error frame: error passive (tx {error.tx_errors}, rx {error.rx_errors})')

    def _trip(self, device, kind, detail, code=None):
        if device.trip(kind, detail, self._cycle, code):
            self._apply_policy()

    def _trip_all(self, kind, detail):
        for device in self.devices:
            device.trip(kind, detail, self._cycle)
        self._apply_policy()

    def _apply_policy(self):
        """``stop_all``: while any device has a fault, hold every other one; release them (and enable them
        again if the bridge is active) once none has."""
        faulted = any(d.fault is not None for d in self.devices)
        for device in self.devices:
            hold = faulted and device.fault is None and self.config.master.on_fault == 'stop_all'
            if device.held and not hold and device.intent == 'enabled':
                device.request_enable(self._cycle)
            device.held = hold

    def _nmt(self, command, drive):
        self._network.send_message(od.NMT_COB_ID, bytes([command, drive.config.node_id]))
