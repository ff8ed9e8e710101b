"""CAN bus configuration: one YAML file per bus, a ``bus.yml`` in spirit (ros2_canopen), read strictly.

Schema (``can:`` section; SI units, times in s, arithmetic strings such as ``"pi/2"`` allowed)::

    can:
      bus:        {interface: virtual | socketcan | udp_multicast | ..., channel: can0, bitrate: 1000000}
                                 # udp_multicast: channel = an IPv4 multicast group (robust_control_ros.can.bus)
      master:
        period: 0.001            # s, SYNC period = control period; written to 0x1006 of every drive
        feedback_timeout: 0.0008 # s after the SYNC within which every TPDO / board reply must arrive
        max_missed_cycles: 3     # consecutive cycles without feedback before the device is faulted
        enable_timeout: 0.1      # s for a drive to reach OPERATION ENABLED after activate / recover
        stop_timeout: 0.5        # s for the quick stop of deactivate to complete
        on_fault: stop_all       # stop_all: a fault stops every device; isolate: only the faulty one
      drives:                    # CiA 402 drives, in the order of the command / joint vectors
        - name: actuator_1
          node_id: 1
          eds: sim_drive.eds     # EDS or DCF; relative paths are under config/can/
          mode: cst              # cst | csv | csp (cyclic synchronous torque / velocity / position)
          scaling: {counts_per_rev: 4096, gear_ratio: 1, rated_torque: 0.086,
                    velocity_unit: counts_per_s, position_offset: 0}
          limits: {position: [-pi, pi], velocity: 50, torque: 1.0}   # joint rad, rad/s, N m
          heartbeat: {producer: 0.02, consumer: 0.1}                  # s
          quick_stop_option: 2   # 0x605A
      boards:                    # DBC boards after the drives (see robust_control_ros.can.dbc)
        - name: motor
          dbc: barrier_board.dbc
          command_message: BARRIER_CMD
          feedback_message: BARRIER_FB
          torque_constant: 0.07  # N m/A: effort on joint_states = k_t i_a
          limits: {duty: [0, 1]}
          timeout: 0.05          # s without a reply before the board is faulted

Every error names the field (``can.drives[1].scaling.rated_torque``), as the other loaders of the package do.
"""
import math
from dataclasses import dataclass, replace
from pathlib import Path

from robust_control_ros import config_values as cv
from robust_control_ros.can import objects as od
from robust_control_ros.can.scaling import INT16_MAX, INT32_MAX, DriveScaling
from robust_control_ros.errors import ConfigError
from robust_control_ros.resources import config_path

__all__ = ['BITRATES', 'FAULT_REACTIONS', 'QUICK_STOP_OPTIONS', 'BusSettings', 'MasterSettings', 'DriveLimits',
           'HeartbeatTimes', 'DriveConfig', 'BoardConfig', 'BusConfig', 'load_bus_config', 'bus_config_from_mapping',
           'bus_load', 'bus_settings_from_mapping', 'scenario_bus_config']

#: CANopen bit rates (CiA 301 §7.1): bit/s.
BITRATES = (10000, 20000, 50000, 125000, 250000, 500000, 800000, 1000000)

#: Fault reactions of the bus: every device stops, or only the faulty one.
FAULT_REACTIONS = ('stop_all', 'isolate')

#: Quick stop option codes 0x605A the simulated drive implements (CiA 402-2 §6.3.3): 0 disable at once,
#: 1-4 stop then SWITCH ON DISABLED, 5-8 stop and stay in QUICK STOP ACTIVE.
QUICK_STOP_OPTIONS = tuple(range(0, 9))


@dataclass(frozen=True)
class BusSettings:
    """python-can bus: interface name, channel, bit rate (bit/s)."""

    interface: str
    channel: str
    bitrate: int


@dataclass(frozen=True)
class MasterSettings:
    """Timing and fault policy of the bridge (see the module docstring for each entry)."""

    period: float
    feedback_timeout: float
    max_missed_cycles: int
    enable_timeout: float
    stop_timeout: float
    on_fault: str

    @property
    def period_us(self):
        """The SYNC period as object 0x1006 holds it, µs."""
        return int(round(self.period * 1e6))

    def cycles(self, seconds):
        """Whole SYNC cycles in ``seconds`` (at least 1)."""
        return max(1, int(math.ceil(seconds / self.period - 1e-9)))


@dataclass(frozen=True)
class DriveLimits:
    """Joint limits of a drive: position range (rad), speed (rad/s) and torque (N·m) magnitudes.

    A command beyond them faults the drive in the bridge; the drive enforces them too (0x607D, 0x6080,
    0x6072, written at configure time).
    """

    position_min: float
    position_max: float
    velocity: float
    torque: float


@dataclass(frozen=True)
class HeartbeatTimes:
    """Producer time written to 0x1017 of the drive and the bridge's consumer (watchdog) time, s."""

    producer: float
    consumer: float

    @property
    def producer_ms(self):
        """Producer heartbeat time as 0x1017 holds it, ms."""
        return int(round(self.producer * 1000.0))


@dataclass(frozen=True)
class DriveConfig:
    """One CiA 402 drive on the bus."""

    name: str
    node_id: int
    eds: Path
    mode: str
    scaling: DriveScaling
    limits: DriveLimits
    heartbeat: HeartbeatTimes
    quick_stop_option: int

    @property
    def mode_code(self):
        """Value of 0x6060 for :attr:`mode`."""
        return od.MODES[self.mode][0]

    def cob_ids(self):
        """COB-IDs this drive uses in the pre-defined connection set: EMCY, TPDO1, RPDO1, TPDO2, SDO, heartbeat."""
        n = self.node_id
        return {od.EMCY_BASE + n, od.TPDO1_BASE + n, od.RPDO1_BASE + n, od.TPDO2_BASE + n,
                od.SDO_TX_BASE + n, od.SDO_RX_BASE + n, od.HEARTBEAT_BASE + n}


@dataclass(frozen=True)
class BoardConfig:
    """One board driven through a DBC profile (:mod:`robust_control_ros.can.dbc`)."""

    name: str
    dbc: Path
    command_message: str
    feedback_message: str
    torque_constant: float
    duty_min: float
    duty_max: float
    timeout: float


@dataclass(frozen=True)
class BusConfig:
    """A whole bus: python-can settings, master timing, drives then boards (the order of the vectors)."""

    bus: BusSettings
    master: MasterSettings
    drives: tuple
    boards: tuple = ()

    @property
    def device_names(self):
        """Names of the devices in command / feedback order: drives, then boards."""
        return tuple(d.name for d in self.drives) + tuple(b.name for b in self.boards)

    def with_channel(self, channel, interface=None):
        """The same bus on another channel (and interface): tests give every run its own virtual channel."""
        bus = replace(self.bus, channel=str(channel), interface=interface or self.bus.interface)
        return replace(self, bus=bus)

    def with_bus(self, where='can.bus', **changes):
        """The same devices on another bus (``interface``, ``channel``, ``bitrate``), checked like the file's
        (ConfigError naming ``<where>.<field>``)."""
        merged = {**self.bus.__dict__, **{k: v for k, v in changes.items() if v not in (None, '')}}
        return replace(self, bus=bus_settings_from_mapping(merged, where))

    def with_master(self, **changes):
        """The same bus with some master settings changed (checked like the file's)."""
        merged = {**self.master.__dict__, **changes}
        return replace(self, master=_master(merged, 'master'))

    def with_watchdogs_at_least(self, seconds):
        """The same bus with every drive's heartbeat consumer time and every board's reply timeout at least
        ``seconds`` (s): for devices simulated in the bridge's own process, whose heartbeats and replies stop
        whenever that process is held up, so a short watchdog there measures the interpreter, not the device."""
        drives = tuple(replace(d, heartbeat=replace(d.heartbeat, consumer=max(seconds, d.heartbeat.consumer)))
                       for d in self.drives)
        boards = tuple(replace(b, timeout=max(seconds, b.timeout)) for b in self.boards)
        return replace(self, drives=drives, boards=boards)


# ------------------------------------------------------------------ loading
def load_bus_config(source):
    """Read a bus configuration.

    Parameters
    ----------
    source : str or Path
        A file path, or the name of a file under ``config/can/`` without ``.yaml``
        (e.g. ``'ra_pkm_drives'``).

    Returns
    -------
    BusConfig

    Raises
    ------
    ConfigError
        Naming the field for a missing file, invalid YAML, or any bad entry.
    """
    path = Path(source)
    if not path.suffix:
        path = config_path('can', f'{source}.yaml')
    raw = cv.read_yaml_file(path, 'can', section='can')
    return bus_config_from_mapping(raw, base_dir=path.parent)


def bus_config_from_mapping(mapping, where='can', base_dir=None):
    """Build a :class:`BusConfig` from the ``can:`` mapping; relative EDS/DBC paths are under ``base_dir``
    (default ``config/can/``)."""
    base_dir = Path(base_dir) if base_dir is not None else config_path('can')
    cv.section(mapping, where, required=('bus', 'master'), optional=('drives', 'boards'))
    bus = bus_settings_from_mapping(mapping['bus'], f'{where}.bus')
    master = _master(mapping['master'], f'{where}.master')
    drives_raw = mapping.get('drives') or []
    boards_raw = mapping.get('boards') or []
    if not isinstance(drives_raw, list):
        raise ConfigError(f'{where}.drives', 'must be a list of drives')
    if not isinstance(boards_raw, list):
        raise ConfigError(f'{where}.boards', 'must be a list of boards')
    if not drives_raw and not boards_raw:
        raise ConfigError(f'{where}.drives', 'the bus needs at least one drive or board')
    drives = tuple(_drive(d, f'{where}.drives[{i}]', base_dir) for i, d in enumerate(drives_raw))
    boards = tuple(_board(b, f'{where}.boards[{i}]', base_dir) for i, b in enumerate(boards_raw))
    _check_unique(drives, boards, where)
    config = BusConfig(bus, master, drives, boards)
    load = bus_load(config)
    if load['nominal'] > 1.0:
        raise ConfigError(f'{where}.master.period',
                          f'{config.master.period:g} s is too short for {bus.bitrate} bit/s: one cycle needs '
                          f'{load["bits_per_cycle"]} bits, {100 * load["nominal"]:.0f} % of the bus')
    return config


def bus_load(config):
    """Share of the bit rate one control cycle uses (SYNC, RPDO1, TPDO1, TPDO2 per drive, command and reply
    per board).

    Returns
    -------
    dict
        ``bits_per_cycle`` (without stuff bits), ``nominal`` (that share of the bits the period allows) and
        ``worst_case`` (with the largest number of stuff bits, :func:`objects.frame_bits`).
    """
    frames = [0]                                       # SYNC without counter
    for d in config.drives:
        frames += [od.pdo_bytes(od.rpdo1_layout(d.mode)), od.pdo_bytes(od.TPDO1_LAYOUT),
                   od.pdo_bytes(od.TPDO2_LAYOUT)]
    from robust_control_ros.can.dbc import load_profile
    for b in config.boards:
        profile = load_profile(b.dbc, b.command_message, b.feedback_message)
        frames += [profile.command_length, profile.feedback_length]
    nominal = sum(od.frame_bits(n) for n in frames)
    worst = sum(od.frame_bits(n, worst_case_stuffing=True) for n in frames)
    capacity = config.bus.bitrate * config.master.period
    return {'bits_per_cycle': nominal, 'nominal': nominal / capacity, 'worst_case': worst / capacity}


def bus_settings_from_mapping(raw, where='can.bus'):
    """:class:`BusSettings` of a ``bus:`` mapping (``interface``, ``channel``, ``bitrate``), every field checked.

    ``udp_multicast`` needs an IPv4 multicast group as its channel (:mod:`robust_control_ros.can.bus`).
    """
    settings = _bus(raw, where)
    if settings.interface == 'udp_multicast':
        from robust_control_ros.can.bus import multicast_group_error
        reason = multicast_group_error(settings.channel)
        if reason is not None:
            raise ConfigError(f'{where}.channel', reason)
    return settings


def scenario_bus_config(values, period, devices_side=False):
    """The bus configuration of a scenario's CAN node parameters, with the SYNC period ``period`` (s).

    ``values`` are the flat parameters of ``can_bridge`` or ``sim_drives``: ``can.config``, ``can.bus.interface``
    and ``can.bus.channel`` (empty: the file's), ``can.simulate`` / ``can.devices``, ``sim.feedback_timeout`` and
    ``sim.watchdog_min``.  The feedback timeout keeps its share of the period (0.8 ms of 1 ms in
    ``ra_pkm_drives.yaml`` becomes 3.2 ms of 4 ms); with simulated devices (in the bridge's process or in one
    of their own on this host) it is ``sim.feedback_timeout`` (they share this host's CPUs and answer as soon as
    they run), and the heartbeat consumer and board reply times are at least ``sim.watchdog_min``
    (:meth:`BusConfig.with_watchdogs_at_least`).  ``devices_side``: the configuration as the simulated devices'
    own process needs it (their ids, files, scaling and period; the master's timeouts are the bridge's, and
    the ``sim.*`` values are not needed).
    """
    config = load_bus_config(values['can.config'])
    interface, channel = values.get('can.bus.interface', ''), values.get('can.bus.channel', '')
    if interface or channel:
        config = config.with_bus(interface=interface, channel=channel)
    master = config.master
    if abs(master.period - period) > 1e-12:
        share = min(master.feedback_timeout / master.period, 0.9)
        config = config.with_master(period=period, feedback_timeout=share * period)
    if not devices_side and (values.get('can.simulate', True) or values.get('can.devices') == 'process'):
        config = config.with_master(feedback_timeout=values['sim.feedback_timeout'])
        config = config.with_watchdogs_at_least(values['sim.watchdog_min'])
    return config


def _bus(raw, where):
    import can
    cv.section(raw, where, required=('interface', 'channel', 'bitrate'))
    interface = raw['interface']
    if interface not in can.interfaces.VALID_INTERFACES:
        raise ConfigError(f'{where}.interface',
                          f'must be a python-can interface (virtual, socketcan, udp_multicast, ...), got {interface!r}')
    channel = raw['channel']
    if isinstance(channel, bool) or not isinstance(channel, (str, int)) or str(channel) == '':
        raise ConfigError(f'{where}.channel', f'must be a channel name such as can0, got {channel!r}')
    bitrate = raw['bitrate']
    if bitrate not in BITRATES:
        raise ConfigError(f'{where}.bitrate', f'must be one of {", ".join(map(str, BITRATES))} bit/s, '
                                              f'got {bitrate!r}')
    return BusSettings(interface, str(channel), int(bitrate))


def _master(raw, where):
    cv.section(raw, where, required=('period',),
               optional=('feedback_timeout', 'max_missed_cycles', 'enable_timeout', 'stop_timeout', 'on_fault'))
    period = cv.number(raw['period'], f'{where}.period', lo=1e-4, hi=1.0, unit='s')
    if abs(period * 1e6 - round(period * 1e6)) > 1e-6:
        raise ConfigError(f'{where}.period', f'must be a whole number of µs (object 0x1006), got {period:g} s')
    timeout = cv.number(raw.get('feedback_timeout', 0.8 * period), f'{where}.feedback_timeout', lo=0.0, hi=10.0,
                        unit='s', lo_open=True)
    missed = raw.get('max_missed_cycles', 3)
    missed = cv.integer(missed, f'{where}.max_missed_cycles', lo=1, hi=10000)
    enable = cv.number(raw.get('enable_timeout', 0.1), f'{where}.enable_timeout', lo=0.0, hi=60.0, unit='s',
                       lo_open=True)
    stop = cv.number(raw.get('stop_timeout', 0.5), f'{where}.stop_timeout', lo=0.0, hi=60.0, unit='s',
                     lo_open=True)
    on_fault = cv.choice(raw.get('on_fault', 'stop_all'), f'{where}.on_fault', FAULT_REACTIONS)
    return MasterSettings(period, timeout, missed, enable, stop, on_fault)


def _name(raw, where):
    name = raw.get('name')
    if not isinstance(name, str) or not name.isidentifier():
        raise ConfigError(f'{where}.name', f'must be a name of letters, digits and _, got {name!r}')
    return name


def _file(value, where, base_dir, suffixes):
    if not isinstance(value, str) or not value:
        raise ConfigError(where, f'must be a file name, got {value!r}')
    path = Path(value)
    if not path.is_absolute():
        path = base_dir / path
    if path.suffix.lower() not in suffixes:
        raise ConfigError(where, f'must be a {" or ".join(suffixes)} file, got {value!r}')
    if not path.is_file():
        raise ConfigError(where, f'file not found: {path}')
    return path


def _drive(raw, where, base_dir):
    cv.section(raw, where, required=('name', 'node_id', 'eds', 'mode', 'scaling', 'limits', 'heartbeat'),
               optional=('quick_stop_option',))
    name = _name(raw, where)
    node_id = cv.integer(raw['node_id'], f'{where}.node_id', lo=1, hi=127)
    eds = _file(raw['eds'], f'{where}.eds', base_dir, ('.eds', '.dcf'))
    mode = cv.choice(raw['mode'], f'{where}.mode', tuple(od.MODES))
    scaling = DriveScaling.from_mapping(raw['scaling'], f'{where}.scaling')
    limits = _limits(raw['limits'], f'{where}.limits', scaling)
    heartbeat = _heartbeat(raw['heartbeat'], f'{where}.heartbeat')
    option = cv.integer(raw.get('quick_stop_option', 2), f'{where}.quick_stop_option', lo=0, hi=8)
    return DriveConfig(name, node_id, eds, mode, scaling, limits, heartbeat, option)


def _limits(raw, where, scaling):
    cv.section(raw, where, required=('position', 'velocity', 'torque'))
    span = raw['position']
    if not isinstance(span, list) or len(span) != 2:
        raise ConfigError(f'{where}.position', f'must be [min, max] in rad, got {span!r}')
    lo = cv.number(span[0], f'{where}.position[0]', unit='rad')
    hi = cv.number(span[1], f'{where}.position[1]', unit='rad')
    if not lo < hi:
        raise ConfigError(f'{where}.position', f'min must be below max, got [{lo:g}, {hi:g}]')
    for field, q in ((f'{where}.position[0]', lo), (f'{where}.position[1]', hi)):
        if abs((q - scaling.position_offset) / scaling.position_resolution) > INT32_MAX:
            raise ConfigError(field, f'{q:g} rad is beyond the INTEGER32 position count of this scaling')
    velocity = cv.number(raw['velocity'], f'{where}.velocity', lo=0.0, hi=1e6, unit='rad/s', lo_open=True)
    if velocity / scaling.velocity_resolution > INT32_MAX:
        raise ConfigError(f'{where}.velocity', f'{velocity:g} rad/s is beyond the INTEGER32 velocity value')
    torque = cv.number(raw['torque'], f'{where}.torque', lo=0.0, hi=1e5, unit='N m', lo_open=True)
    if torque / scaling.torque_resolution > INT16_MAX:
        raise ConfigError(f'{where}.torque', f'{torque:g} N m is beyond the INTEGER16 torque value '
                                             f'({INT16_MAX} per mille of the rated torque times the gear ratio)')
    return DriveLimits(lo, hi, velocity, torque)


def _heartbeat(raw, where):
    cv.section(raw, where, required=('producer', 'consumer'))
    producer = cv.number(raw['producer'], f'{where}.producer', lo=0.001, hi=65.535, unit='s')
    if abs(producer * 1000.0 - round(producer * 1000.0)) > 1e-6:
        raise ConfigError(f'{where}.producer', f'must be a whole number of ms (object 0x1017), got {producer:g} s')
    consumer = cv.number(raw['consumer'], f'{where}.consumer', lo=0.0, hi=600.0, unit='s', lo_open=True)
    if consumer <= producer:
        raise ConfigError(f'{where}.consumer', f'must exceed the producer time {producer:g} s, got {consumer:g} s')
    return HeartbeatTimes(producer, consumer)


def _board(raw, where, base_dir):
    cv.section(raw, where, required=('name', 'dbc', 'command_message', 'feedback_message', 'limits', 'timeout'),
               optional=('torque_constant',))
    name = _name(raw, where)
    dbc = _file(raw['dbc'], f'{where}.dbc', base_dir, ('.dbc',))
    from robust_control_ros.can.dbc import load_profile
    load_profile(dbc, raw['command_message'], raw['feedback_message'], where=where)
    k_t = cv.number(raw.get('torque_constant', 0.0), f'{where}.torque_constant', lo=0.0, hi=100.0, unit='N m/A')
    limits = raw['limits']
    cv.section(limits, f'{where}.limits', required=('duty',))
    span = limits['duty']
    if not isinstance(span, list) or len(span) != 2:
        raise ConfigError(f'{where}.limits.duty', f'must be [min, max] in [0, 1], got {span!r}')
    lo = cv.number(span[0], f'{where}.limits.duty[0]', lo=0.0, hi=1.0)
    hi = cv.number(span[1], f'{where}.limits.duty[1]', lo=0.0, hi=1.0)
    if not lo < hi:
        raise ConfigError(f'{where}.limits.duty', f'min must be below max, got [{lo:g}, {hi:g}]')
    timeout = cv.number(raw['timeout'], f'{where}.timeout', lo=0.0, hi=600.0, unit='s', lo_open=True)
    return BoardConfig(name, dbc, raw['command_message'], raw['feedback_message'], k_t, lo, hi, timeout)


def _check_unique(drives, boards, where):
    names = {}
    for kind, devices in (('drives', drives), ('boards', boards)):
        for i, device in enumerate(devices):
            if device.name in names:
                raise ConfigError(f'{where}.{kind}[{i}].name', f'{device.name!r} is used twice (also {names[device.name]})')
            names[device.name] = f'{where}.{kind}[{i}]'
    seen = {}
    for i, drive in enumerate(drives):
        if drive.node_id in seen:
            raise ConfigError(f'{where}.drives[{i}].node_id', f'{drive.node_id} is used by drives[{seen[drive.node_id]}] too')
        seen[drive.node_id] = i
    used = {od.NMT_COB_ID, od.SYNC_COB_ID}
    for drive in drives:
        used |= drive.cob_ids()
    if boards:
        from robust_control_ros.can.dbc import load_profile
    for i, board in enumerate(boards):
        profile = load_profile(board.dbc, board.command_message, board.feedback_message)
        for field, frame_id in (('command_message', profile.command_id), ('feedback_message', profile.feedback_id)):
            if frame_id in used:
                raise ConfigError(f'{where}.boards[{i}].{field}',
                                  f'CAN id 0x{frame_id:X} is already used on this bus (a drive COB-ID or another board)')
            used.add(frame_id)
