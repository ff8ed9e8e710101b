"""What can go wrong on the bus and in a device, as the bridge reports it.

Every fault stops commanding the device it belongs to (quick stop, or the board's enable bit off) and stays
until an explicit :meth:`CanBridge.recover <robust_control_ros.can.bridge.CanBridge.recover>`; the bus-wide
ones (bus off, error passive) fault every device.  Error frames are read the way Linux SocketCAN reports
them (``linux/can/error.h``): the error class in the identifier, the controller status in data byte 1 and
the transmit / receive error counters in bytes 6 and 7.
"""
from dataclasses import dataclass

__all__ = ['FAULT_KINDS', 'SILENT_KINDS', 'CAN_ERR_CRTL', 'CAN_ERR_BUSOFF', 'CAN_ERR_RESTARTED', 'CAN_ERR_CNT',
           'CAN_ERR_CRTL_RX_WARNING', 'CAN_ERR_CRTL_TX_WARNING', 'CAN_ERR_CRTL_RX_PASSIVE', 'CAN_ERR_CRTL_TX_PASSIVE',
           'DeviceError', 'LifecycleError', 'Fault', 'ErrorFrame', 'decode_error_frame']

#: Fault kinds and what they mean.
FAULT_KINDS = {
    'bus_off': 'the CAN controller went bus-off, or a frame could not be sent',
    'bus_error': 'the CAN controller is error passive (many transmit or receive errors)',
    'heartbeat_lost': 'no heartbeat (drive) or no reply (board) within the consumer time',
    'nmt_state': 'the drive left NMT OPERATIONAL (e.g. it rebooted: boot-up message)',
    'emcy': 'the drive sent an emergency message',
    'drive_fault': 'the statusword shows FAULT or FAULT REACTION ACTIVE',
    'board_fault': "the board's status shows a fault",
    'bad_frame': 'a frame of the device had the wrong length',
    'enable_refused': 'the device did not reach operation within the enable timeout',
    'enable_lost': 'the device left operation by itself',
    'command_limit': "a command beyond the device's limits",
    'feedback_lost': 'no feedback for max_missed_cycles consecutive cycles',
}

#: Faults after which the device is not expected to answer a SYNC (the bridge does not wait for it).
SILENT_KINDS = frozenset({'bus_off', 'heartbeat_lost', 'nmt_state', 'feedback_lost'})

# SocketCAN error classes (identifier bits) and controller status bits (data[1]).
CAN_ERR_CRTL = 0x004
CAN_ERR_BUSOFF = 0x040
CAN_ERR_RESTARTED = 0x100
CAN_ERR_CNT = 0x200
CAN_ERR_CRTL_RX_WARNING = 0x04
CAN_ERR_CRTL_TX_WARNING = 0x08
CAN_ERR_CRTL_RX_PASSIVE = 0x10
CAN_ERR_CRTL_TX_PASSIVE = 0x20


class DeviceError(RuntimeError):
    """A device failed while the bus was being configured (no SDO answer, wrong profile, no NMT start).

    Attributes
    ----------
    device : str
        Name of the device from the bus configuration.
    """

    def __init__(self, device, message):
        self.device = device
        super().__init__(f'{device}: {message}')


class LifecycleError(RuntimeError):
    """A bridge method was called in a lifecycle state that does not allow it."""


@dataclass(frozen=True)
class Fault:
    """One fault of a device.

    Attributes
    ----------
    kind : str
        A key of :data:`FAULT_KINDS`.
    detail : str
        What was seen, for the log and ``/diagnostics``.
    cycle : int
        Bridge cycle in which it was detected.
    code : int or None
        EMCY error code (``emcy``), else None.
    """

    kind: str
    detail: str
    cycle: int
    code: int = None


@dataclass(frozen=True)
class ErrorFrame:
    """The content of one error frame: bus off, error passive, warning, restart, error counters."""

    bus_off: bool
    passive: bool
    warning: bool
    restarted: bool
    tx_errors: int
    rx_errors: int


def decode_error_frame(msg):
    """:class:`ErrorFrame` of a python-can error frame (SocketCAN layout; a shorter frame reads as zeros)."""
    error_class = msg.arbitration_id
    data = bytes(msg.data) + bytes(8 - len(msg.data)) if len(msg.data) < 8 else bytes(msg.data)
    status = data[1] if error_class & CAN_ERR_CRTL else 0
    counters = error_class & CAN_ERR_CNT
    return ErrorFrame(
        bus_off=bool(error_class & CAN_ERR_BUSOFF),
        passive=bool(status & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)),
        warning=bool(status & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)),
        restarted=bool(error_class & CAN_ERR_RESTARTED),
        tx_errors=data[6] if counters else 0,
        rx_errors=data[7] if counters else 0)
