"""CiA 402 drives emulated with ``canopen.LocalNode`` on a python-can bus, with a plant model behind them.

Each :class:`SimulatedDrive` has the object dictionary and SDO server of its EDS (``config/can/sim_drive.eds``),
an NMT slave with heartbeat producer (canopen's ``NmtSlave``), the CiA 402 state machine (CiA 402-2 §6.3,
transitions 0-16), the cyclic synchronous modes CST / CSV / CSP with the drive's own velocity and position
loops, its limits (max torque 0x6072 clamps; software position limits 0x607D and max motor speed 0x6080
fault), and an EMCY producer.  :class:`SimulatedDrives` puts the drives of one bus configuration on one
``canopen.Network`` with its own bus object and receive thread (it is "the hardware") and steps one plant
for all of them at every SYNC:

1. latch each drive's last RPDO (controlword, target) and apply the controlword (one transition);
2. sample the plant (``plant.measure()`` = [q_1..q_n, q̇_1..q̇_n]) into encoder counts, check the limits;
3. send the TPDOs (statusword, position, last applied torque; velocity);
4. compute each drive's joint torque from its mode and state, and ``plant.step(torques, dt)`` with
   dt = 0x1006, the communication cycle period the master wrote.

So the command a master sends before SYNC k acts over [t_k, t_k+1) and the feedback of SYNC k is the state
at t_k: the simulated time advances by exactly one period per SYNC, whatever the wall clock does, and a run
is deterministic.  Any plant with ``step(torques, dt)`` and ``measure()`` in that layout plugs in — the
RA-PKM plant (three drives = three actuated joints of one mechanism) does as it is; :class:`RigidJoints` is
the default.
"""
import math
import threading
from dataclasses import dataclass

import numpy as np
from canopen.network import MessageListener
from canopen.objectdictionary import datatypes

from robust_control_ros import config_values as cv
from robust_control_ros.can import objects as co
from robust_control_ros.can.cia402 import layout_struct
from robust_control_ros.errors import CommandError, ConfigError

__all__ = ['STATUSWORD_BITS', 'SW_VOLTAGE_ENABLED', 'SW_REMOTE', 'SW_TARGET_REACHED', 'SW_INTERNAL_LIMIT',
           'SW_FOLLOWS_COMMAND', 'EMCY_PDO_LENGTH', 'EMCY_VELOCITY', 'EMCY_POSITION_LIMIT', 'EMCY_PLANT_FAILED',
           'EMCY_OVERCURRENT', 'error_register_of', 'RigidJoints', 'SimDriveOptions', 'SimulatedDrive',
           'StandardFrameListener', 'SimulatedDrives']

_INTEGER_TYPES = frozenset(datatypes.INTEGER_TYPES)

#: Statusword (low byte) of each CiA 402 state (CiA 402-2 Table 30), before bits 4, 9-12.
STATUSWORD_BITS = {
    'NOT READY TO SWITCH ON': 0x0000,
    'SWITCH ON DISABLED': 0x0040,
    'READY TO SWITCH ON': 0x0021,
    'SWITCHED ON': 0x0023,
    'OPERATION ENABLED': 0x0027,
    'QUICK STOP ACTIVE': 0x0007,
    'FAULT REACTION ACTIVE': 0x000F,
    'FAULT': 0x0008,
}
SW_VOLTAGE_ENABLED = 1 << 4
SW_REMOTE = 1 << 9
SW_TARGET_REACHED = 1 << 10
SW_INTERNAL_LIMIT = 1 << 11
SW_FOLLOWS_COMMAND = 1 << 12
_POWERED = ('READY TO SWITCH ON', 'SWITCHED ON', 'OPERATION ENABLED', 'QUICK STOP ACTIVE')

#: EMCY error codes the simulated drive sends (CiA 301 Table 21, CiA 402-2 Table 2).
EMCY_PDO_LENGTH = 0x8210          # PDO not processed due to length error
EMCY_VELOCITY = 0x8400            # velocity (speed controller): above the max motor speed 0x6080
EMCY_POSITION_LIMIT = 0x8612      # reference limit: outside the software position limits 0x607D
EMCY_PLANT_FAILED = 0xFF01        # device specific: the simulated plant raised
EMCY_OVERCURRENT = 0x2310         # continuous over-current (for fault injection)


def error_register_of(code):
    """Error register 0x1001 bits for an EMCY code: generic, plus current / voltage / temperature /
    communication / profile / manufacturer by the code's class (CiA 301 §7.5.2.2)."""
    register = 0x01
    group = code >> 12
    if group == 0x2:
        register |= 0x02
    elif group == 0x3:
        register |= 0x04
    elif group == 0x4:
        register |= 0x08
    elif code & 0xFF00 in (0x8100, 0x8200):
        register |= 0x10
    elif group == 0x8:
        register |= 0x20
    elif code & 0xFF00 == 0xFF00:
        register |= 0x80
    return register


class RigidJoints:
    """n decoupled joints J_i q̈_i = τ_i − b_i q̇_i, the generic "torque in, position / velocity out" plant.

    The step is the exact solution with the torque held (zero-order hold), so a reference loop that uses
    this class reproduces the simulated drives to rounding.

    Parameters
    ----------
    inertia : float or sequence
        J_i > 0, kg·m².
    damping : float or sequence
        b_i ≥ 0, N·m·s/rad.
    q0, qd0 : float or sequence
        Initial angles (rad) and rates (rad/s).
    n : int, optional
        Number of joints when every argument is a scalar.
    """

    def __init__(self, inertia, damping=0.0, q0=0.0, qd0=0.0, n=None):
        sizes = [np.size(x) for x in (inertia, damping, q0, qd0) if np.ndim(x) > 0]
        n = n if n is not None else (sizes[0] if sizes else 1)
        self.n = cv.integer(n, 'n', lo=1, hi=64)
        self.inertia = self._vector(inertia, 'inertia', lo=0.0, lo_open=True)
        self.damping = self._vector(damping, 'damping', lo=0.0)
        self._q = self._vector(q0, 'q0')
        self._qd = self._vector(qd0, 'qd0')
        self.t = 0.0

    def _vector(self, value, field, lo=None, lo_open=False):
        v = np.array(np.broadcast_to(np.asarray(value, dtype=float), (self.n,)), dtype=float)
        for i, x in enumerate(v):
            cv.number(float(x), f'{field}[{i}]', lo=lo, lo_open=lo_open)
        return v

    def step(self, torques, dt):
        """Hold ``torques`` (n, N·m) over ``dt`` s."""
        tau = np.asarray(torques, dtype=float).reshape(-1)
        if tau.shape != (self.n,) or not np.all(np.isfinite(tau)):
            raise CommandError(f'torques must be {self.n} finite numbers, got {torques!r}')
        if not (dt > 0.0 and math.isfinite(dt)):
            raise CommandError(f'dt must be a positive finite number of seconds, got {dt}')
        for i in range(self.n):
            J, b, q, qd, u = self.inertia[i], self.damping[i], self._q[i], self._qd[i], tau[i]
            if b == 0.0:
                self._q[i] = q + qd * dt + 0.5 * u / J * dt * dt
                self._qd[i] = qd + u / J * dt
            else:
                a = b / J
                decay = math.exp(-a * dt)
                v_inf = u / b
                self._q[i] = q + v_inf * dt + (qd - v_inf) * (1.0 - decay) / a
                self._qd[i] = v_inf + (qd - v_inf) * decay
        self.t += dt

    def measure(self):
        """[q_1..q_n, q̇_1..q̇_n] (rad, rad/s)."""
        return np.concatenate((self._q, self._qd))


@dataclass(frozen=True)
class SimDriveOptions:
    """Behaviour of one simulated drive beyond its object dictionary.

    Attributes
    ----------
    velocity_gain : float
        k_v, N·m·s/rad at the joint: CSV torque k_v (q̇_ref − q̇); also the quick-stop brake −k_v q̇.
    position_gain : float
        k_p, 1/s: CSP velocity reference k_p (q_ref − q).
    stop_speed : float
        |q̇| below which a quick stop has finished, rad/s.
    refuse_enable : bool
        The drive never leaves SWITCH ON DISABLED (as with safe torque off active, or no DC link).
    """

    velocity_gain: float = 0.05
    position_gain: float = 30.0
    stop_speed: float = 0.01
    refuse_enable: bool = False


class SimulatedDrive:
    """One emulated drive (see the module docstring). Built by :class:`SimulatedDrives`.

    Attributes
    ----------
    node : canopen.LocalNode
    state : str
        CiA 402 state.
    """

    def __init__(self, config, options, eds=None):
        import canopen
        self.config = config
        self.name = config.name
        self.options = options
        self.scaling = config.scaling
        self.node = canopen.LocalNode(config.node_id, str(eds or config.eds))
        self._od = self.node.object_dictionary
        self._store(co.MOTOR_RATED_TORQUE, 0, config.scaling.rated_torque_mnm)
        self.node.add_write_callback(self._on_write)
        self.node.add_read_callback(self._on_read)
        self.state = 'NOT READY TO SWITCH ON'
        self.mode = 0
        self.period = self._od[co.COMMUNICATION_CYCLE_PERIOD].default * 1e-6
        self.max_torque = self._od[co.MAX_TORQUE].default
        self.position_limits = (0, 0)
        self.max_speed_rpm = self._od[co.MAX_MOTOR_SPEED].default
        self.quick_stop_option = self._od[co.QUICK_STOP_OPTION_CODE].default
        self.controlword = 0
        self._last_controlword = 0
        self.targets = {co.TARGET_TORQUE: 0, co.TARGET_VELOCITY: 0, co.TARGET_POSITION: 0}
        self.position_counts = 0
        self.velocity_units = 0
        self.applied_torque = 0.0
        self.applied_units = 0
        self.statusword = 0
        self.error_code = 0
        self.error_register = 0
        self.limited = False
        self.stopped = False
        self.heartbeat_muted = False
        self.pdos_muted = False
        self.emcy_sent = []
        self._rpdos = {}          # cob id -> (struct, mapped indices)
        self._rpdo_data = {}      # cob id -> bytes of the last RPDO
        self._tpdos = []          # (cob id, struct, indices, transmission type)
        self._operational = False
        self._sync_count = 0

    # ------------------------------------------------------------------ object dictionary access
    def _store(self, index, subindex, value):
        entry = self._od[index]
        if hasattr(entry, 'subindices'):
            entry = entry[subindex]
        self.node.data_store.setdefault(index, {})[subindex] = entry.encode_raw(value)

    def _value(self, index, subindex=0):
        entry = self._od[index]
        if hasattr(entry, 'subindices'):
            entry = entry[subindex]
        return entry.decode_raw(self.node.get_data(index, subindex))

    def _on_read(self, index, subindex, od=None):
        live = {co.STATUSWORD: self.statusword, co.POSITION_ACTUAL: self.position_counts,
                co.VELOCITY_ACTUAL: self.velocity_units, co.TORQUE_ACTUAL: self.applied_units,
                co.MODES_OF_OPERATION_DISPLAY: self.mode, co.ERROR_CODE: self.error_code,
                co.ERROR_REGISTER: self.error_register}
        return live.get(index)

    def _on_write(self, index, subindex, od, data):
        """Validate and take over an SDO write (raise SdoAbortedError to refuse it)."""
        from canopen.sdo import SdoAbortedError
        value = od.decode_raw(data) if od.data_type in _INTEGER_TYPES else None
        if co.RPDO_MAPPING <= index < co.RPDO_MAPPING + 0x200 or co.TPDO_MAPPING <= index < co.TPDO_MAPPING + 0x200:
            transmit = index >= co.TPDO_MAPPING
            if subindex == 0:
                bits = 0
                for s in range(1, value + 1):
                    bits += self._value(index, s) & 0xFF
                if bits > 64:
                    raise SdoAbortedError(0x06040042)          # PDO length exceeded
            elif value:
                if not self._mappable(value, transmit):
                    raise SdoAbortedError(0x06040041)          # object cannot be mapped
        elif index == co.MODES_OF_OPERATION:
            if value not in (0,) + tuple(m[0] for m in co.MODES.values()):
                raise SdoAbortedError(0x06090030)              # value range exceeded
            self.mode = value
        elif index == co.COMMUNICATION_CYCLE_PERIOD:
            if value <= 0:
                raise SdoAbortedError(0x06090030)
            self.period = value * 1e-6
        elif index == co.MAX_TORQUE:
            self.max_torque = value
        elif index == co.SOFTWARE_POSITION_LIMIT and subindex in (1, 2):
            lo, hi = self.position_limits
            self.position_limits = (value, hi) if subindex == 1 else (lo, value)
        elif index == co.MAX_MOTOR_SPEED:
            self.max_speed_rpm = value
        elif index == co.QUICK_STOP_OPTION_CODE:
            if not 0 <= value <= 8:
                raise SdoAbortedError(0x06090030)
            self.quick_stop_option = value
        elif index == co.MOTOR_RATED_TORQUE:
            raise SdoAbortedError(0x06010002)                  # the motor's rated torque is not writable here

    def _mappable(self, entry, transmit):
        index, subindex, bits = entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF
        if index not in self._od:
            return False
        obj = self._od[index]
        if hasattr(obj, 'subindices'):
            if subindex not in obj:
                return False
            obj = obj[subindex]
        if not obj.pdo_mappable or len(obj) != bits:
            return False
        return obj.readable if transmit else obj.writable

    # ------------------------------------------------------------------ NMT and PDO set-up
    def on_nmt(self, can_id, data, timestamp):
        """After canopen's NMT slave took a command: (re)load the PDO mapping on entering OPERATIONAL."""
        if len(data) < 2 or data[1] not in (0, self.config.node_id):
            return
        operational = self.node.nmt.state == 'OPERATIONAL'
        if operational and not self._operational:
            self._load_pdos()
        self._operational = operational

    def _load_pdos(self):
        network = self.node.network
        for cob in list(self._rpdos):
            network.unsubscribe(cob, self.on_rpdo)
        self._rpdos, self._rpdo_data, self._tpdos = {}, {}, []
        for number in range(4):
            for base_com, base_map, transmit in ((co.RPDO_COMMUNICATION, co.RPDO_MAPPING, False),
                                                 (co.TPDO_COMMUNICATION, co.TPDO_MAPPING, True)):
                if base_com + number not in self._od:
                    continue
                cob = self._value(base_com + number, 1)
                if cob & co.PDO_INVALID:
                    continue
                trans_type = self._value(base_com + number, 2)
                layout = []
                for s in range(1, self._value(base_map + number, 0) + 1):
                    entry = self._value(base_map + number, s)
                    layout.append((entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF))
                codec = layout_struct(self._od, layout)
                indices = [i for i, _, _ in layout]
                cob &= 0x7FF
                if transmit:
                    self._tpdos.append((cob, codec, indices, trans_type))
                else:
                    self._rpdos[cob] = (codec, indices)
                    network.subscribe(cob, self.on_rpdo)

    def on_rpdo(self, can_id, data, timestamp):
        """Keep the RPDO for the next SYNC; a wrong length is an EMCY 0x8210 and a fault."""
        codec, _ = self._rpdos[can_id]
        if len(data) != codec.size:
            self.trip(EMCY_PDO_LENGTH)
            return
        self._rpdo_data[can_id] = bytes(data)

    # ------------------------------------------------------------------ faults
    def trip(self, code):
        """Enter FAULT REACTION ACTIVE with EMCY ``code`` (no new EMCY while already faulted)."""
        if self.state in ('FAULT', 'FAULT REACTION ACTIVE'):
            return
        self.state = 'FAULT REACTION ACTIVE'
        self.error_code = code
        self.error_register = error_register_of(code)
        self.emcy_sent.append(code)
        if self.node.has_network():
            self.node.emcy.send(code, self.error_register)

    # ------------------------------------------------------------------ one SYNC
    def latch(self):
        """Apply the RPDOs received since the last SYNC and one state-machine transition."""
        if self._operational:
            for cob, data in self._rpdo_data.items():
                codec, indices = self._rpdos[cob]
                for index, value in zip(indices, codec.unpack(data)):
                    if index == co.CONTROLWORD:
                        self.controlword = value
                    elif index == co.MODES_OF_OPERATION:
                        self.mode = value
                    elif index in self.targets:
                        self.targets[index] = value
        self._transition(self.controlword)
        self._last_controlword = self.controlword

    def _transition(self, cw):
        s = self.state
        option = self.quick_stop_option
        if s == 'NOT READY TO SWITCH ON':
            self.state = 'SWITCH ON DISABLED'                        # 1 (self test done)
            return
        if s == 'FAULT REACTION ACTIVE':
            self.state = 'FAULT'                                     # 14
            return
        if s == 'FAULT':
            if cw & 0x80 and not self._last_controlword & 0x80:
                self.state = 'SWITCH ON DISABLED'                    # 15 fault reset
                self.error_code = 0
                self.error_register = 0
                if self.node.has_network():
                    self.node.emcy.reset()
            return
        if cw & 0x80:
            return                                                   # fault reset bit outside FAULT: no command
        disable_voltage = not cw & 0x02
        quick_stop = (cw & 0x06) == 0x02
        shutdown = (cw & 0x07) == 0x06
        switch_on = (cw & 0x07) == 0x07
        enable = (cw & 0x0F) == 0x0F
        if s == 'SWITCH ON DISABLED':
            if shutdown and not self.options.refuse_enable:
                self.state = 'READY TO SWITCH ON'                    # 2
        elif s == 'READY TO SWITCH ON':
            if disable_voltage or quick_stop:
                self.state = 'SWITCH ON DISABLED'                    # 7
            elif switch_on:
                self.state = 'SWITCHED ON'                           # 3
        elif s == 'SWITCHED ON':
            if disable_voltage or quick_stop:
                self.state = 'SWITCH ON DISABLED'                    # 10
            elif shutdown:
                self.state = 'READY TO SWITCH ON'                    # 6
            elif enable:
                self.state = 'OPERATION ENABLED'                     # 4
                self._enter_operation()
        elif s == 'OPERATION ENABLED':
            if disable_voltage:
                self.state = 'SWITCH ON DISABLED'                    # 9
            elif quick_stop:
                self.state = 'SWITCH ON DISABLED' if option == 0 else 'QUICK STOP ACTIVE'   # 11 (+12 at once)
                self.stopped = False
            elif shutdown:
                self.state = 'READY TO SWITCH ON'                    # 8
            elif switch_on and not enable:
                self.state = 'SWITCHED ON'                           # 5
        elif s == 'QUICK STOP ACTIVE':
            if disable_voltage:
                self.state = 'SWITCH ON DISABLED'                    # 12
            elif enable and option >= 5 and not quick_stop:
                self.state = 'OPERATION ENABLED'                     # 16
                self._enter_operation()
            elif self.stopped and option <= 4:
                self.state = 'SWITCH ON DISABLED'                    # 12 after the stop

    def _enter_operation(self):
        # a CSP drive starts from where it is, whatever target it last had
        self.targets[co.TARGET_POSITION] = self.position_counts if self.mode == 8 else self.targets[co.TARGET_POSITION]

    def sample(self, q, qd):
        """Encoder and speed at the SYNC; limit checks in operation; the statusword."""
        s = self.scaling
        self.position_counts = s.position_counts(q)
        self.velocity_units = s.velocity_units(qd)
        if self.state in ('OPERATION ENABLED', 'QUICK STOP ACTIVE'):
            lo, hi = self.position_limits
            if lo < hi and not lo <= self.position_counts <= hi:
                self.trip(EMCY_POSITION_LIMIT)
            elif self.max_speed_rpm and s.motor_speed_rpm(qd) > self.max_speed_rpm:
                self.trip(EMCY_VELOCITY)
        word = STATUSWORD_BITS[self.state] | SW_REMOTE
        if self.state in _POWERED:
            word |= SW_VOLTAGE_ENABLED
        if self.state == 'QUICK STOP ACTIVE' and self.stopped:
            word |= SW_TARGET_REACHED
        if self.state == 'OPERATION ENABLED' and self.mode in (8, 9, 10):
            word |= SW_FOLLOWS_COMMAND
        if self.limited:
            word |= SW_INTERNAL_LIMIT
        self.statusword = word

    def tpdo_frames(self):
        """(COB-ID, data) of the TPDOs due at this SYNC (only in NMT OPERATIONAL)."""
        if not self._operational or self.pdos_muted:
            return []
        self._sync_count += 1
        values = {co.STATUSWORD: self.statusword, co.POSITION_ACTUAL: self.position_counts,
                  co.VELOCITY_ACTUAL: self.velocity_units, co.TORQUE_ACTUAL: self.applied_units,
                  co.MODES_OF_OPERATION_DISPLAY: self.mode, co.ERROR_CODE: self.error_code,
                  co.ERROR_REGISTER: self.error_register}
        frames = []
        for cob, codec, indices, trans_type in self._tpdos:
            if 1 <= trans_type <= 240 and self._sync_count % trans_type == 0:
                frames.append((cob, codec.pack(*(values.get(i, 0) for i in indices))))
        return frames

    def torque(self, q, qd):
        """Joint torque this drive applies over the coming period (N·m) for its state and mode."""
        s, opt = self.scaling, self.options
        limit = self.max_torque * s.torque_resolution
        tau = 0.0
        self.limited = False
        if self.state == 'OPERATION ENABLED' and self._operational:
            if self.mode == 10:
                units = self.targets[co.TARGET_TORQUE]
                clamped = max(-self.max_torque, min(self.max_torque, units))
                self.limited = clamped != units
                self.applied_units = clamped
                self.applied_torque = clamped * s.torque_resolution
                return self.applied_torque
            q_meas = s.position(self.position_counts)
            qd_meas = s.velocity(self.velocity_units)
            if self.mode == 9:
                qd_ref = s.velocity(self.targets[co.TARGET_VELOCITY])
            elif self.mode == 8:
                qd_ref = opt.position_gain * (s.position(self.targets[co.TARGET_POSITION]) - q_meas)
            else:
                qd_ref = qd_meas
            tau = opt.velocity_gain * (qd_ref - qd_meas)
        elif self.state == 'QUICK STOP ACTIVE':
            tau = -opt.velocity_gain * qd
            if abs(qd) < opt.stop_speed:
                self.stopped = True
        if abs(tau) > limit:
            tau = math.copysign(limit, tau)
            self.limited = True
        self.applied_torque = tau
        self.applied_units = s.torque_units(tau) if math.isfinite(tau) else 0
        return tau


class StandardFrameListener(MessageListener):
    """canopen's bus listener for a node that uses 11-bit identifiers: 29-bit and CAN FD frames are not for it
    (canopen's own listener already ignores error and remote frames)."""

    def on_message_received(self, msg):
        if msg.is_extended_id or msg.is_fd:
            return
        super().on_message_received(msg)


class SimulatedDrives:
    """The simulated drives of a bus configuration and the plant behind them, on their own bus object.

    Parameters
    ----------
    config : BusConfig
        The same configuration the bridge uses: node ids, EDS files, scaling, limits.
    plant : object, optional
        ``step(torques, dt)`` and ``measure() -> [q (n), q̇ (n)]`` for the n drives in configuration order;
        default :class:`RigidJoints` with J = 1e-3 kg·m², no damping, at rest at 0.
    options : SimDriveOptions or dict, optional
        For every drive, or by drive name.
    start : bool
        Connect and boot the drives now (NMT boot-up, PRE-OPERATIONAL); else call :meth:`start`.

    Notes
    -----
    The receive thread (python-can ``Notifier``) and the heartbeat producers (python-can periodic send
    tasks) are the simulated hardware's own; :meth:`stop` (or ``with``) ends them.
    """

    def __init__(self, config, plant=None, options=None, *, start=True):
        if not config.drives:
            raise ConfigError('config.drives', 'the bus configuration has no drives to simulate')
        self.config = config
        n = len(config.drives)
        self.plant = plant if plant is not None else RigidJoints(1e-3, n=n)
        try:
            size = np.size(self.plant.measure())
        except Exception as exc:  # any failure of the plant's own measure()
            raise ConfigError('plant', f'measure() failed: {exc}') from None
        if size != 2 * n:
            raise ConfigError('plant', f'measure() must give [q (n), qd (n)] for the {n} drives, got {size} values')
        if isinstance(options, dict):
            unknown = set(options) - {d.name for d in config.drives}
            if unknown:
                raise ConfigError('options', f'unknown drives {sorted(unknown)}')
            opts = [options.get(d.name, SimDriveOptions()) for d in config.drives]
        else:
            opts = [options or SimDriveOptions()] * n
        self.drives = tuple(SimulatedDrive(d, o) for d, o in zip(config.drives, opts))
        self._by_name = {d.name: d for d in self.drives}
        self._lock = threading.RLock()
        self._network = None
        self._notifier = None
        self._listeners = []
        self.cycles = 0
        self.t = 0.0
        self.plant_error = None
        if start:
            self.start()

    def subscribe(self, can_id, callback):
        """Also call ``callback(can_id, data, timestamp)`` for every frame of ``can_id``, in the drives' receive
        thread and in bus order with the SYNCs (a device host's TIME frame); from the next :meth:`start` on if
        the drives are not on the bus yet."""
        self._listeners.append((can_id, callback))
        if self._network is not None:
            self._network.subscribe(can_id, callback)

    @property
    def lock(self):
        """The lock a SYNC is handled under: hold it to change the plant between two SYNCs."""
        return self._lock

    def drive(self, name):
        """The :class:`SimulatedDrive` named ``name``."""
        return self._by_name[name]

    # ------------------------------------------------------------------ hardware on / off
    def start(self):
        """Open a bus on the configured channel, attach the nodes and boot them (boot-up, PRE-OPERATIONAL)."""
        import can
        import canopen
        from robust_control_ros.can.bus import open_bus
        from robust_control_ros.can.virtual_bus import FramesCopiedBus
        bus = open_bus(self.config.bus)
        network = canopen.Network(bus)
        for drive in self.drives:
            network.add_node(drive.node)
            network.subscribe(co.NMT_COB_ID, drive.on_nmt)
        network.subscribe(co.SYNC_COB_ID, self._on_sync)
        for can_id, callback in self._listeners:
            network.subscribe(can_id, callback)
        self._network = network
        if isinstance(bus, FramesCopiedBus):    # in the bridge's process: the drives answer in the sender's thread
            bus.receive_inline(StandardFrameListener(network))
            self._notifier = None
        else:
            self._notifier = can.Notifier(bus, [StandardFrameListener(network)], timeout=0.02)
        for drive in self.drives:
            drive.node.nmt.send_command(0x81)       # reset: boot-up message
            drive.node.nmt.send_command(0x80)       # to PRE-OPERATIONAL, heartbeat per 0x1017

    def receiving(self):
        """Whether the drives still take frames: their receive thread alive, no exception having ended it; on an
        in-process bus that hands frames over inline, no frame having failed in a handler."""
        if self._network is None:
            return False
        if self._notifier is None:
            inline = getattr(self._network.bus, 'inline', None)
            return inline is not None and inline.errors == 0
        threads = [t for t in getattr(self._notifier, '_readers', ()) if isinstance(t, threading.Thread)]
        return self._notifier.exception is None and all(t.is_alive() for t in threads)

    def stop(self):
        """Stop the heartbeats and the receive thread, close the bus."""
        if self._network is None:
            return
        for drive in self.drives:
            drive.node.nmt.stop_heartbeat()
        if self._notifier is not None:
            self._notifier.stop(1.0)
        self._network.bus.shutdown()
        self._network = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()

    # ------------------------------------------------------------------ fault injection
    def inject_fault(self, name, code=EMCY_OVERCURRENT):
        """Make a drive fault as a real one would (FAULT REACTION ACTIVE, EMCY ``code``)."""
        with self._lock:
            self.drive(name).trip(code)

    def mute_heartbeat(self, name, muted=True):
        """Stop (or restart) a drive's heartbeat producer, as if it had fallen off the bus for it."""
        drive = self.drive(name)
        with self._lock:
            drive.heartbeat_muted = muted
            if muted:
                drive.node.nmt.stop_heartbeat()
            else:
                drive.node.nmt.start_heartbeat(self._heartbeat_ms(drive))

    def mute_pdos(self, name, muted=True):
        """Stop (or restart) a drive's TPDOs while its heartbeat goes on."""
        with self._lock:
            self.drive(name).pdos_muted = muted

    def set_refuse_enable(self, name, refuse=True):
        """Let a drive refuse (or accept again) to leave SWITCH ON DISABLED."""
        drive = self.drive(name)
        with self._lock:
            drive.options = SimDriveOptions(**{**drive.options.__dict__, 'refuse_enable': refuse})

    def reboot(self, name):
        """Reset a drive (boot-up message, PRE-OPERATIONAL); it keeps its parameters, as a drive that
        stored them would."""
        drive = self.drive(name)
        with self._lock:
            drive.node.nmt.send_command(0x81)
            drive.node.nmt.send_command(0x80)
            drive._operational = False
            drive.state = 'NOT READY TO SWITCH ON'

    def _heartbeat_ms(self, drive):
        return drive._value(co.PRODUCER_HEARTBEAT_TIME)

    # ------------------------------------------------------------------ the SYNC
    def _on_sync(self, can_id, data, timestamp):
        with self._lock:
            drives = self.drives
            for drive in drives:
                drive.latch()
            n = len(drives)
            try:
                m = np.asarray(self.plant.measure(), dtype=float)
                q, qd = m[:n], m[n:2 * n]
                for i, drive in enumerate(drives):
                    drive.sample(float(q[i]), float(qd[i]))
            except Exception as exc:  # the plant cannot be read: every drive faults
                self._plant_failed(exc)
                q = qd = np.zeros(n)
            for drive in drives:
                for cob, payload in drive.tpdo_frames():
                    self._network.send_message(cob, payload)
            torques = np.array([drive.torque(float(q[i]), float(qd[i])) for i, drive in enumerate(drives)])
            dt = drives[0].period
            if self.plant_error is None:
                try:
                    self.plant.step(torques, dt)
                except Exception as exc:  # any plant failure: every drive faults, the plant stays frozen
                    self._plant_failed(exc)
            self.cycles += 1
            self.t += dt

    def _plant_failed(self, exc):
        self.plant_error = exc
        for drive in self.drives:
            drive.trip(EMCY_PLANT_FAILED)
