"""Master side of one CiA 402 drive: configuration over SDO, PDO mapping, the state machine, and the
per-SYNC process data.

The object dictionary, the SDO client, the PDO mapping objects and the statusword / controlword tables are
canopen's (``BaseNode402``, ``PdoMap``, ``State402``).  What canopen does *not* give is a state machine that
a fixed-rate loop can drive: ``BaseNode402.state = ...`` blocks and polls until the drive answers.  Here the
drive advances by at most one transition per SYNC: every cycle the controlword is chosen from the last
statusword (:func:`next_controlword`), the drive applies it at the next SYNC (CiA 301 synchronous RPDO), and
its TPDO at that SYNC shows the result.  Enabling from SWITCH ON DISABLED therefore takes three cycles
(shutdown → switch on → enable operation; CiA 402-2 §6.3, transitions 2, 3, 4).

The hot path does not go through canopen's per-variable decoding: the mapped objects of each PDO are packed
with one precompiled :class:`struct.Struct` built from the mapping canopen wrote (:func:`pdo_struct`).
"""
import struct

from canopen.objectdictionary import datatypes
from canopen.profiles.p402 import BaseNode402, State402
from canopen.sdo import SdoAbortedError, SdoCommunicationError

from robust_control_ros.can import objects as od
from robust_control_ros.can.device import Device
from robust_control_ros.can.faults import DeviceError
from robust_control_ros.can.sdo_gate import SdoResponseGate
from robust_control_ros.errors import ConfigError

__all__ = ['STATES', 'OPERATION_ENABLED', 'QUICK_STOP_ACTIVE', 'FAULT_STATES', 'CW_DISABLE_VOLTAGE', 'CW_QUICK_STOP',
           'CW_FAULT_RESET', 'SW_TARGET_REACHED', 'INTENTS', 'state_of', 'next_controlword', 'pdo_struct',
           'layout_struct', 'required_objects', 'Cia402Drive']

#: CiA 402 states (statusword decoding of canopen's ``State402.SW_MASK``).
STATES = tuple(State402.SW_MASK)
OPERATION_ENABLED = 'OPERATION ENABLED'
QUICK_STOP_ACTIVE = 'QUICK STOP ACTIVE'
FAULT_STATES = ('FAULT', 'FAULT REACTION ACTIVE')

CW_DISABLE_VOLTAGE = State402.CW_DISABLE_VOLTAGE
CW_QUICK_STOP = State402.CW_QUICK_STOP
CW_FAULT_RESET = 0x0080
#: Statusword bit 10: target reached; in QUICK STOP ACTIVE it says the drive has stopped (CiA 402-2 §6.3.2).
SW_TARGET_REACHED = 1 << 10

#: What the master wants of a drive: switched off, in operation, or stopped.
INTENTS = ('disabled', 'enabled', 'stop')

_STRUCT_CODES = {datatypes.INTEGER8: 'b', datatypes.UNSIGNED8: 'B', datatypes.INTEGER16: 'h',
                 datatypes.UNSIGNED16: 'H', datatypes.INTEGER32: 'i', datatypes.UNSIGNED32: 'I'}


def state_of(statusword):
    """CiA 402 state name of a statusword (``'UNKNOWN'`` for a pattern no state has)."""
    for name, (mask, value) in State402.SW_MASK.items():
        if statusword & mask == value:
            return name
    return 'UNKNOWN'


def next_controlword(state, intent, reset_fault, last_controlword):
    """Controlword that moves a drive in ``state`` one transition towards ``intent``.

    Parameters
    ----------
    state : str
        Current CiA 402 state (:func:`state_of`).
    intent : str
        ``'enabled'`` (towards OPERATION ENABLED, canopen's transition table and indirect path),
        ``'stop'`` (quick stop while in operation, else disable voltage) or ``'disabled'``.
    reset_fault : bool
        Whether a fault may be reset: only after an explicit recover request.
    last_controlword : int
        The controlword sent last; a fault reset needs a rising edge of bit 7 (CiA 402-2 transition 15).

    Returns
    -------
    int
    """
    if intent == 'stop':
        return CW_QUICK_STOP if state in (OPERATION_ENABLED, QUICK_STOP_ACTIVE) else CW_DISABLE_VOLTAGE
    if intent == 'disabled':
        return CW_DISABLE_VOLTAGE
    if state == 'FAULT':
        if not reset_fault:
            return CW_DISABLE_VOLTAGE
        return CW_DISABLE_VOLTAGE if last_controlword & CW_FAULT_RESET else CW_FAULT_RESET
    if state == OPERATION_ENABLED:
        return State402.CW_OPERATION_ENABLED
    if (state, OPERATION_ENABLED) in State402.TRANSITIONTABLE:
        return State402.TRANSITIONTABLE[(state, OPERATION_ENABLED)]
    step = State402.next_state_indirect(state)
    return State402.TRANSITIONTABLE.get((state, step), CW_DISABLE_VOLTAGE)


def pdo_struct(pdo_map):
    """Little-endian :class:`struct.Struct` of the objects mapped in a canopen ``PdoMap``.

    Raises
    ------
    ValueError
        For an object that is not a whole-byte integer (the layouts here never map one).
    """
    codes = []
    for var in pdo_map.map:
        code = _STRUCT_CODES.get(var.od.data_type)
        if code is None or var.length != 8 * struct.calcsize(code):
            raise ValueError(f'0x{var.index:04X} is not a whole-byte integer of its own length')
        codes.append(code)
    return struct.Struct('<' + ''.join(codes))


def layout_struct(object_dictionary, layout):
    """The :class:`struct.Struct` of a PDO ``layout`` of (index, subindex, bits), from the data types of
    ``object_dictionary`` (the simulated drive reads its own mapping with it)."""
    codes = []
    for index, subindex, bits in layout:
        entry = object_dictionary[index]
        if subindex or not hasattr(entry, 'data_type'):
            entry = entry[subindex]
        code = _STRUCT_CODES.get(entry.data_type)
        if code is None or bits != 8 * struct.calcsize(code):
            raise ValueError(f'0x{index:04X}:{subindex} cannot be mapped with {bits} bits')
        codes.append(code)
    return struct.Struct('<' + ''.join(codes))


def required_objects(mode):
    """Object indices the bridge uses on a drive in ``mode``."""
    return (od.DEVICE_TYPE, od.COMMUNICATION_CYCLE_PERIOD, od.PRODUCER_HEARTBEAT_TIME, od.RPDO_COMMUNICATION,
            od.RPDO_MAPPING, od.TPDO_COMMUNICATION, od.TPDO_COMMUNICATION + 1, od.TPDO_MAPPING,
            od.TPDO_MAPPING + 1, od.CONTROLWORD, od.STATUSWORD, od.QUICK_STOP_OPTION_CODE, od.MODES_OF_OPERATION,
            od.MODES_OF_OPERATION_DISPLAY, od.POSITION_ACTUAL, od.VELOCITY_ACTUAL, od.TORQUE_ACTUAL, od.MAX_TORQUE,
            od.MOTOR_RATED_TORQUE, od.SOFTWARE_POSITION_LIMIT, od.MAX_MOTOR_SPEED, od.SUPPORTED_DRIVE_MODES,
            od.MODES[mode][1])


class Cia402Drive(Device):
    """One drive as the bridge sees it: configuration, state machine, process data, status and faults.

    Parameters
    ----------
    config : DriveConfig
    master : MasterSettings
    where : str
        Field prefix of this drive in the bus configuration (``'can.drives[0]'``), for errors.

    Raises
    ------
    ConfigError
        Naming ``f'{where}.eds'`` for an EDS canopen cannot read or that lacks an object of
        :func:`required_objects`.
    """

    kind = 'cia402'

    def __init__(self, config, master, where='drive'):
        self.config = config
        self.name = config.name
        self.master = master
        self.where = where
        try:
            self.node = BaseNode402(config.node_id, str(config.eds))
        except Exception as exc:  # configparser / canopen raise several types
            raise ConfigError(f'{where}.eds', f'cannot read {config.eds.name}: {exc}') from None
        self.sdo_gate = SdoResponseGate(self.node.sdo)     # before the node joins the network
        missing = [i for i in required_objects(config.mode) if i not in self.node.object_dictionary]
        if missing:
            raise ConfigError(f'{where}.eds', f'{config.eds.name} lacks the objects '
                                              f'{", ".join(f"0x{i:04X}" for i in missing)}')
        n = config.node_id
        self.rpdo_id = od.RPDO1_BASE + n
        self.tpdo1_id = od.TPDO1_BASE + n
        self.tpdo2_id = od.TPDO2_BASE + n
        self.emcy_id = od.EMCY_BASE + n
        self.heartbeat_id = od.HEARTBEAT_BASE + n
        self.sdo_response_id = od.SDO_TX_BASE + n
        self._rpdo = layout_struct(self.node.object_dictionary, od.rpdo1_layout(config.mode))
        self._tpdo1 = layout_struct(self.node.object_dictionary, od.TPDO1_LAYOUT)
        self._tpdo2 = layout_struct(self.node.object_dictionary, od.TPDO2_LAYOUT)
        self.reset_runtime()

    # ------------------------------------------------------------------ state
    def reset_runtime(self):
        """Forget everything learnt from the bus (before configure)."""
        self.reset_common()
        self.statusword = 0
        self.state = 'UNKNOWN'
        self.position_counts = 0
        self.velocity_units = 0
        self.torque_units = 0
        self.nmt_state = None
        self.last_heartbeat = None
        self.heartbeat_armed = False
        self.nmt_watch = False
        self.nmt_grace_until = None
        self.last_emcy = None
        self.controlword = CW_DISABLE_VOLTAGE
        self.target_units = 0
        self._got1 = self._got2 = False

    @property
    def in_operation(self):
        """The statusword shows OPERATION ENABLED."""
        return self.state == OPERATION_ENABLED

    @property
    def stopped(self):
        """True once a stop or disable has taken effect (not in operation; quick stop finished)."""
        if self.state == OPERATION_ENABLED:
            return False
        if self.state == QUICK_STOP_ACTIVE:
            return bool(self.statusword & SW_TARGET_REACHED)
        return True

    @property
    def expects_feedback(self):
        """Whether the bridge waits for this drive's TPDOs after a SYNC (NMT OPERATIONAL and alive)."""
        return self.nmt_state == od.NMT_OPERATIONAL and self.alive

    @property
    def complete(self):
        """Both TPDOs of this cycle arrived."""
        return self._got1 and self._got2

    @property
    def dropped_sdo_responses(self):
        """Frames on the SDO response COB-ID that answered no outstanding request (see :mod:`.sdo_gate`)."""
        return self.sdo_gate.dropped

    # ------------------------------------------------------------------ configuration (SDO)
    def configure(self, period_us):
        """Write the drive's communication and drive parameters and map its PDOs over SDO.

        The drive must be in NMT PRE-OPERATIONAL (CiA 301: PDO mapping is changed there only).

        Raises
        ------
        ConfigError
            If the drive is not a CiA 402 device, does not support the configured mode, or reports another
            rated torque than the configuration (named fields).
        DeviceError
            If an SDO transfer fails (no answer, abort), naming the object.
        """
        c = self.config
        device_type = self._read(od.DEVICE_TYPE)
        if device_type & 0xFFFF != od.PROFILE_402:
            raise ConfigError(f'{self.where}.node_id', f'node {c.node_id} is not a CiA 402 drive '
                                                       f'(device type 0x{device_type:08X})')
        supported = self._read(od.SUPPORTED_DRIVE_MODES)
        if not supported & od.MODES[c.mode][3]:
            raise ConfigError(f'{self.where}.mode', f'the drive does not support {c.mode} '
                                                    f'(supported drive modes 0x{supported:08X})')
        rated = self._read(od.MOTOR_RATED_TORQUE)
        if rated != c.scaling.rated_torque_mnm:
            raise ConfigError(f'{self.where}.scaling.rated_torque',
                              f'the drive reports {rated} mN m (0x6076), the configuration {c.scaling.rated_torque_mnm}')
        s, lim = c.scaling, c.limits
        self._write(od.COMMUNICATION_CYCLE_PERIOD, period_us)
        self._write(od.QUICK_STOP_OPTION_CODE, c.quick_stop_option)
        self._write(od.MODES_OF_OPERATION, c.mode_code)
        self._write(od.MAX_TORQUE, min(65535, int(round(lim.torque / s.torque_resolution))))
        self._write(od.SOFTWARE_POSITION_LIMIT, s.position_counts(lim.position_min), 1)
        self._write(od.SOFTWARE_POSITION_LIMIT, s.position_counts(lim.position_max), 2)
        self._write(od.MAX_MOTOR_SPEED, s.motor_speed_rpm(lim.velocity))
        self._map(self.node.rpdo, 1, od.rpdo1_layout(c.mode), self.rpdo_id)
        self._map(self.node.tpdo, 1, od.TPDO1_LAYOUT, self.tpdo1_id)
        self._map(self.node.tpdo, 2, od.TPDO2_LAYOUT, self.tpdo2_id)
        for pdos, used, base in ((self.node.rpdo, (1,), od.RPDO_COMMUNICATION),
                                 (self.node.tpdo, (1, 2), od.TPDO_COMMUNICATION)):
            for number in pdos.map:
                if number not in used:
                    cob = pdos.map[number].predefined_cob_id or 0
                    self._write(base + number - 1, od.PDO_INVALID | cob, 1)
        display = self._read(od.MODES_OF_OPERATION_DISPLAY)
        if display != c.mode_code:
            raise DeviceError(self.name, f'mode of operation display 0x6061 is {display}, expected {c.mode_code}')
        self._write(od.PRODUCER_HEARTBEAT_TIME, c.heartbeat.producer_ms)

    def _map(self, pdos, number, layout, cob_id):
        pdo_map = pdos.map[number]
        pdo_map.clear()
        for index, subindex, bits in layout:
            pdo_map.add_variable(index, subindex, bits)
        pdo_map.cob_id = cob_id
        pdo_map.trans_type = od.SYNCHRONOUS_EVERY_SYNC
        pdo_map.enabled = True
        try:
            pdo_map.save()
        except (SdoAbortedError, SdoCommunicationError) as exc:
            raise DeviceError(self.name, f'mapping {pdo_map.name} failed: {exc}') from None
        if pdo_struct(pdo_map).size != od.pdo_bytes(layout):
            raise DeviceError(self.name, f'{pdo_map.name} mapped {pdo_map.length} bits')

    def _read(self, index, subindex=None):
        try:
            entry = self.node.sdo[index] if subindex is None else self.node.sdo[index][subindex]
            return entry.raw
        except (SdoAbortedError, SdoCommunicationError) as exc:
            raise DeviceError(self.name, f'SDO read of 0x{index:04X} failed: {exc}') from None

    def _write(self, index, value, subindex=None):
        try:
            entry = self.node.sdo[index] if subindex is None else self.node.sdo[index][subindex]
            entry.raw = value
        except (SdoAbortedError, SdoCommunicationError) as exc:
            raise DeviceError(self.name, f'SDO write of 0x{index:04X} = {value} failed: {exc}') from None

    # ------------------------------------------------------------------ frames from the drive
    def frame_handlers(self):
        """CAN id -> handler(msg, now) of every frame this drive sends during operation; a handler returns
        None or a fault (kind, detail, code)."""
        return {self.tpdo1_id: self.on_tpdo1, self.tpdo2_id: self.on_tpdo2, self.emcy_id: self.on_emcy,
                self.heartbeat_id: self.on_heartbeat}

    def on_tpdo1(self, msg, now):
        """Statusword, position, torque: store them, or fault the drive for a frame of the wrong length."""
        if len(msg.data) != self._tpdo1.size:
            return self._bad_frame('TPDO1', msg)
        self.statusword, self.position_counts, self.torque_units = self._tpdo1.unpack(msg.data)
        self._got1 = True
        self._maybe_complete(now)
        return None

    def on_tpdo2(self, msg, now):
        """Velocity: store it, or fault the drive for a frame of the wrong length."""
        if len(msg.data) != self._tpdo2.size:
            return self._bad_frame('TPDO2', msg)
        self.velocity_units, = self._tpdo2.unpack(msg.data)
        self._got2 = True
        self._maybe_complete(now)
        return None

    def _maybe_complete(self, now):
        if self._got1 and self._got2 and self.complete_time is None:
            self.complete_time = now

    def on_emcy(self, msg, now):
        """EMCY consumer (CiA 301 §7.2.7): any error code other than 0x00xx (error reset) faults the drive."""
        if len(msg.data) != 8:
            return self._bad_frame('EMCY', msg)
        code, register = struct.unpack_from('<HB', msg.data)
        self.last_emcy = code
        if code & 0xFF00:
            return ('emcy', f'EMCY 0x{code:04X}, error register 0x{register:02X}', code)
        return None

    def on_heartbeat(self, msg, now):
        """Heartbeat consumer (CiA 301 §7.2.8.3.2): remember the NMT state and the time."""
        if len(msg.data) != 1:
            return self._bad_frame('heartbeat', msg)
        self.nmt_state = msg.data[0] & 0x7F
        self.last_heartbeat = now
        if self.nmt_state == od.NMT_OPERATIONAL and self.nmt_grace_until is not None:
            self.nmt_watch, self.nmt_grace_until = True, None      # back after an NMT start
        if self.nmt_watch and self.nmt_state != od.NMT_OPERATIONAL:
            name = od.NMT_STATE_NAMES.get(self.nmt_state, f'0x{self.nmt_state:02X}')
            return ('nmt_state', f'heartbeat reports {name}', None)
        return None

    def _bad_frame(self, what, msg):
        self.bad_frames += 1
        return ('bad_frame', f'{what} (0x{msg.arbitration_id:03X}) with {len(msg.data)} bytes', None)

    # ------------------------------------------------------------------ per cycle
    def begin_cycle(self):
        """Forget which TPDOs arrived: a new SYNC follows."""
        self._got1 = self._got2 = False
        self.complete_time = None

    def check_command(self, value):
        """Units of the command ``value`` (SI, finite) for this drive's mode, or the reason it is beyond
        the limits (a str)."""
        c, lim = self.config, self.config.limits
        if c.mode == 'cst':
            if abs(value) > lim.torque:
                return f'torque {value:g} N m beyond the limit {lim.torque:g} N m'
            return c.scaling.torque_units(value)
        if c.mode == 'csv':
            if abs(value) > lim.velocity:
                return f'velocity {value:g} rad/s beyond the limit {lim.velocity:g} rad/s'
            return c.scaling.velocity_units(value)
        if not lim.position_min <= value <= lim.position_max:
            return f'position {value:g} rad outside [{lim.position_min:g}, {lim.position_max:g}] rad'
        step = abs(value - c.scaling.position(self.target_units))
        largest = lim.velocity * self.master.period + c.scaling.position_resolution
        if step > largest:
            return (f'position step {step:g} rad in one period exceeds the speed limit '
                    f'({lim.velocity:g} rad/s x {self.master.period:g} s)')
        return c.scaling.position_counts(value)

    def control_frame(self):
        """(CAN id, data) of this cycle's RPDO1: the controlword of the state machine and the target."""
        return self.rpdo_id, self.rpdo_data()

    def rpdo_data(self):
        """RPDO1 data of this cycle: controlword and target (the command, or the safe target)."""
        intent = self.effective_intent
        cw = next_controlword(self.state, intent, self.reset_pending, self.controlword)
        if self.commanding and self.command_units is not None:
            target = self.command_units
        else:
            self.command_units = None                # a device that stops being commanded forgets the command
            target = self.position_counts if self.config.mode == 'csp' else 0   # CSP holds where it is
        self.controlword = cw
        self.target_units = target
        return self._rpdo.pack(cw, target)

    def end_cycle(self, cycle):
        """After the feedback window: count a missed cycle, follow the state machine, detect the faults the
        statusword shows. Returns a list of (kind, detail, code) of new faults."""
        self.fresh = self.complete
        found = [self.count_missed()]
        if self._got1:
            self.state = state_of(self.statusword)
        if self.state in FAULT_STATES and not self.reset_pending:
            found.append(('drive_fault', f'statusword 0x{self.statusword:04X} ({self.state})', self.last_emcy))
        found.append(self.follow_enable(cycle, self.state))
        return [f for f in found if f is not None]

    def restart_nmt(self, now):
        """After the bridge sent NMT start again (recover): heartbeats that still say PRE-OPERATIONAL are not a
        fault until the consumer time has passed (they may have been sent before the command arrived)."""
        self.nmt_watch = False
        self.nmt_grace_until = now + self.config.heartbeat.consumer
        self.last_heartbeat = now

    def check_timeout(self, now):
        """Heartbeat consumer timeout, or no return to OPERATIONAL after an NMT start: (kind, detail, code)
        or None."""
        if self.nmt_grace_until is not None and now > self.nmt_grace_until:
            self.nmt_grace_until = None
            self.nmt_watch = True
            name = od.NMT_STATE_NAMES.get(self.nmt_state, str(self.nmt_state))
            return ('nmt_state', f'still {name} {self.config.heartbeat.consumer:g} s after the NMT start', None)
        if not self.heartbeat_armed or self.last_heartbeat is None:
            return None
        silence = now - self.last_heartbeat
        if silence > self.config.heartbeat.consumer:
            return ('heartbeat_lost', f'no heartbeat for {silence:.3f} s '
                                      f'(consumer time {self.config.heartbeat.consumer:g} s)', None)
        return None

    # ------------------------------------------------------------------ feedback in SI
    def position(self):
        """Joint angle, rad."""
        return self.config.scaling.position(self.position_counts)

    def velocity(self):
        """Joint rate, rad/s."""
        return self.config.scaling.velocity(self.velocity_units)

    def effort(self):
        """Joint torque, N·m."""
        return self.config.scaling.torque(self.torque_units)

    def status_fields(self):
        """NMT state, CiA 402 state and last EMCY code for :class:`~robust_control_ros.can.bridge.DeviceStatus`."""
        nmt = None if self.nmt_state is None else od.NMT_STATE_NAMES.get(self.nmt_state, f'0x{self.nmt_state:02X}')
        return nmt, self.state, self.last_emcy
