"""Faults injected into the simulated CAN devices (the ``can_bridge`` node's ``sim.fault`` parameter).

The injections act where the simulated devices run: in the ``can_bridge`` process in separate execution, in the
composed loop's process in composed execution (python-can's ``virtual`` bus connects the buses of one process
only), so both call :func:`inject_fault` there.
"""
import can

from robust_control_ros.can import objects as od
from robust_control_ros.can.faults import CAN_ERR_BUSOFF, CAN_ERR_CNT, CAN_ERR_CRTL, CAN_ERR_CRTL_TX_PASSIVE
from robust_control_ros.errors import ConfigError

__all__ = ['FAULT_INJECTIONS', 'inject_fault']

#: ``sim.fault`` values: ``"<kind> [device] [argument]"``.  What each does to the simulated devices.
FAULT_INJECTIONS = {
    'bus_off': 'an error frame "controller bus-off" on the bus (every device faults)',
    'error_passive': 'an error frame "controller error passive", counters tx 130 / rx 0 (every device faults)',
    'heartbeat_loss': '<drive>: the drive stops its heartbeat (the bridge\'s consumer times out)',
    'heartbeat_restore': '<drive>: the drive sends its heartbeat again',
    'emcy': '<drive> [code]: the drive faults and sends EMCY code (default 0x2310, over-current)',
    'bad_frame': '<drive> [TPDO1|TPDO2|EMCY|heartbeat]: a frame of that COB-ID with the wrong length '
                 '(default TPDO1); for the board: its feedback frame',
    'refuse_enable': '<drive>: the drive stays in SWITCH ON DISABLED when asked to enable (e.g. STO open)',
    'accept_enable': '<drive>: the drive enables again when asked',
    'board_fault': '<board>: the board latches a fault (its status bit)',
}

_WRONG_LENGTH = {'TPDO1': (od.TPDO1_BASE, 7), 'TPDO2': (od.TPDO2_BASE, 2), 'EMCY': (od.EMCY_BASE, 5),
                 'HEARTBEAT': (od.HEARTBEAT_BASE, 2)}


def inject_fault(text, sim, bus_config, bridge):
    """Apply one ``sim.fault`` (:data:`FAULT_INJECTIONS`) to the simulated devices ``sim`` of ``bus_config``.

    Raises
    ------
    ConfigError
        Naming ``sim.fault``, for an unknown fault or device, or without simulated devices and a bridge.
    """
    if sim is None or bridge is None:
        raise ConfigError('sim.fault', 'fault injection needs can.simulate and a configured bridge')
    words = text.split()
    kind, args = words[0], words[1:]
    if kind not in FAULT_INJECTIONS:
        raise ConfigError('sim.fault', f'unknown fault {kind!r} (faults: {", ".join(FAULT_INJECTIONS)})')
    channel = bus_config.bus.channel
    if kind in ('bus_off', 'error_passive'):
        if kind == 'bus_off':
            frame = can.Message(arbitration_id=CAN_ERR_BUSOFF, is_error_frame=True, data=bytes(8))
        else:
            frame = can.Message(arbitration_id=CAN_ERR_CRTL | CAN_ERR_CNT, is_error_frame=True,
                                data=bytes([0, CAN_ERR_CRTL_TX_PASSIVE, 0, 0, 0, 0, 130, 0]))
        _send(channel, frame)
        return
    if not args:
        raise ConfigError('sim.fault', f'{kind} needs a device: {FAULT_INJECTIONS[kind]}')
    name = args[0]
    drives = {d.name: d for d in bus_config.drives}
    boards = {b.name for b in bus_config.boards}
    if name in boards:
        if kind == 'board_fault':
            sim.inject_fault()
        elif kind == 'bad_frame':
            _send(channel, can.Message(arbitration_id=bridge.devices[-1].feedback_id, data=bytes(3),
                                       is_extended_id=False))
        else:
            raise ConfigError('sim.fault', f'{kind} is not a fault of the board {name} (board_fault, bad_frame)')
        return
    if name not in drives:
        raise ConfigError('sim.fault', f'unknown device {name!r} (devices: {", ".join(bus_config.device_names)})')
    if kind == 'heartbeat_loss':
        sim.mute_heartbeat(name)
    elif kind == 'heartbeat_restore':
        sim.mute_heartbeat(name, False)
    elif kind == 'emcy':
        try:
            code = int(args[1], 0) if len(args) > 1 else 0x2310
        except ValueError:
            raise ConfigError('sim.fault', f'EMCY code must be an integer such as 0x4310, got {args[1]!r}') from None
        sim.inject_fault(name, code)
    elif kind == 'bad_frame':
        which = args[1].upper() if len(args) > 1 else 'TPDO1'
        if which not in _WRONG_LENGTH:
            raise ConfigError('sim.fault', f'bad_frame takes TPDO1, TPDO2, EMCY or heartbeat, got {args[1]!r}')
        base, length = _WRONG_LENGTH[which]
        _send(channel, can.Message(arbitration_id=base + drives[name].node_id, data=bytes(length),
                                   is_extended_id=False))
    elif kind in ('refuse_enable', 'accept_enable'):
        sim.set_refuse_enable(name, kind == 'refuse_enable')
    else:
        raise ConfigError('sim.fault', f'{kind} is not a fault of the drive {name}')


def _send(channel, frame):
    """Put one frame on the virtual channel from a bus of its own (as another node on the bus would)."""
    with can.Bus(interface='virtual', channel=channel) as bus:
        bus.send(frame)
