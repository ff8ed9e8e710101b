"""Where every python-can bus of the package is opened, and the bus time the bridge gives its devices.

:func:`open_bus` is the one call that turns :class:`~robust_control_ros.can.config.BusSettings` into a python-can
bus, for the bridge (:mod:`robust_control_ros.can.bridge`) and the simulated devices
(:mod:`robust_control_ros.can.sim_drive`, :mod:`robust_control_ros.can.sim_board`) alike.

Interfaces:

* ``virtual``: python-can's in-process bus (the buses of one process only), its frames copied field by field
  (:class:`~robust_control_ros.can.virtual_bus.FramesCopiedBus`);
* ``udp_multicast``: a bus between processes of this host.  ``channel`` is an IPv4 multicast group
  (python-can's default :data:`DEFAULT_GROUP`), the port :data:`UDP_PORT`.  The multicast TTL is 0, so no frame
  leaves the host (the kernel still loops it back to every socket of the group here).  A multicast socket
  receives what it sent itself, which SocketCAN does not deliver by default; canopen and the bridge would take
  their own SYNC and RPDOs for foreign traffic, so the bus is wrapped in :class:`OwnFramesDropped`, which drops
  exactly those echoes.  Anyone can watch the traffic as ``candump`` does on SocketCAN:
  ``python -m can.logger -i udp_multicast -c 239.74.163.2`` (or ``python -m can.viewer``);
* anything else python-can knows (``socketcan``, ...): opened as python-can opens it, with the bit rate.

Bus time (:func:`time_frame`, :func:`epoch_of`): with ``can.stamps: bus`` the bridge stamps the feedback of
SYNC k with E + k·T, E its epoch and T the SYNC period.  It tells its devices E once per configure in a CANopen
TIME frame (COB-ID 0x100, TIME_OF_DAY, CiA 301 §7.2.6: ms after midnight, days since 1984-01-01) sent before
its first SYNC, so a device host in another process (:mod:`robust_control_ros.can.device_host`) stamps the
plant's state at that SYNC with the same E + k·T.  E is a whole number of ms, as TIME_OF_DAY holds it.
"""
import collections
import ipaddress
import struct
import threading
import time

import can

__all__ = ('DEFAULT_GROUP', 'UDP_PORT', 'TIME_COB_ID', 'MAX_PENDING_ECHOES', 'OwnFramesDropped', 'open_bus',
           'multicast_group_error', 'time_frame', 'epoch_of', 'frame_key')

#: python-can's default IPv4 group of the ``udp_multicast`` interface.
DEFAULT_GROUP = '239.74.163.2'
#: UDP port of the ``udp_multicast`` interface (python-can's default).
UDP_PORT = 43113
#: CANopen TIME object COB-ID (CiA 301 pre-defined connection set).
TIME_COB_ID = 0x100
#: Frames remembered while their echoes are awaited (beyond it the oldest is given up as lost).
MAX_PENDING_ECHOES = 4096

_DAY_MS = 86400 * 1000
#: 1984-01-01T00:00Z, the TIME_OF_DAY day 0, in ns of the Unix (ROS) epoch.
_TIME_OF_DAY_ORIGIN_NS = 441763200 * 1_000_000_000


def frame_key(msg):
    """What two frames must share to be the same frame on the wire: id, data and every flag."""
    return (msg.arbitration_id, msg.is_extended_id, msg.is_remote_frame, msg.is_error_frame, msg.is_fd,
            msg.bitrate_switch, msg.error_state_indicator, msg.dlc, bytes(msg.data))


class OwnFramesDropped(can.BusABC):
    """A python-can bus that does not receive the frames it sent itself (as SocketCAN by default).

    Parameters
    ----------
    bus : can.BusABC
        A bus that receives its own frames back, in the order it sent them (``udp_multicast``).

    Notes
    -----
    Every frame sent is remembered (id, data, flags) in send order; a received frame equal to the oldest one
    remembered is its echo and is dropped, anything else is delivered.  The echoes come back in send order, so
    a received frame equal to a later one remembered means that the echoes before it were lost (a full socket
    buffer): they are given up, and that frame is dropped as its echo.  However long the reader was held up,
    nothing is given up for time alone.  A foreign frame identical to an own one still awaiting its echo would be
    taken for the echo (and the echo then delivered in its place): nothing tells the two apart on this
    interface, and on a bus with one master the ids differ (SYNC, RPDOs, SDO requests from the master; TPDOs,
    heartbeats, EMCY, SDO responses from the devices).  ``echoes_dropped`` counts the echoes dropped,
    ``echoes_lost`` those given up.
    """

    def __init__(self, bus, **kwargs):
        self.bus = bus
        self.channel_info = f'{getattr(bus, "channel_info", bus)}, own frames dropped'
        self._pending = collections.deque()         # keys of the frames sent, in send order
        self._lock = threading.Lock()
        self.echoes_dropped = 0
        self.echoes_lost = 0
        super().__init__(channel=getattr(bus, 'channel', None), **kwargs)

    def send(self, msg, timeout=None):
        """Send ``msg`` and remember it, under one lock: the order remembered is the order on the wire."""
        with self._lock:
            if len(self._pending) >= MAX_PENDING_ECHOES:
                self._pending.popleft()
                self.echoes_lost += 1
            self._pending.append(frame_key(msg))
            try:
                self.bus.send(msg, timeout)
            except BaseException:
                self._pending.pop()
                raise

    def _is_echo(self, msg):
        with self._lock:
            pending = self._pending
            if not pending:
                return False
            key = frame_key(msg)
            if pending[0] == key:
                pending.popleft()
                self.echoes_dropped += 1
                return True
            try:
                index = pending.index(key)
            except ValueError:
                return False
            for _ in range(index):                  # their echoes were lost: this one came after them
                pending.popleft()
            pending.popleft()
            self.echoes_lost += index
            self.echoes_dropped += 1
            return True

    def _recv_internal(self, timeout):
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            msg = self.bus.recv(remaining)
            if msg is None:
                return None, False
            if not self._is_echo(msg):
                return msg, False
            if deadline is not None and remaining <= 0.0:
                # an echo read with no time left: look once more without waiting (a drain goes on)
                deadline = time.monotonic()

    def fileno(self):
        return self.bus.fileno()

    def shutdown(self):
        try:
            super().shutdown()
        finally:
            self.bus.shutdown()


def multicast_group_error(channel):
    """Why ``channel`` is not an IPv4 multicast group (the reason in words), or None if it is one."""
    try:
        address = ipaddress.ip_address(str(channel))
    except ValueError:
        return f'must be an IPv4 multicast group such as {DEFAULT_GROUP}, got {channel!r}'
    if address.version != 4 or not address.is_multicast:
        return f'must be an IPv4 multicast group (224.0.0.0/4) such as {DEFAULT_GROUP}, got {channel!r}'
    return None


def open_bus(settings):
    """A python-can bus for :class:`~robust_control_ros.can.config.BusSettings`.

    ``udp_multicast`` opens the group of ``channel`` on :data:`UDP_PORT` with TTL 0 (this host only) and drops the
    bus's own echoes (:class:`OwnFramesDropped`); ``virtual`` is python-can's in-process bus with frames copied by
    their fields (:class:`~robust_control_ros.can.virtual_bus.FramesCopiedBus`); any other interface is opened with
    the bit rate.
    """
    if settings.interface == 'udp_multicast':
        bus = can.Bus(interface='udp_multicast', channel=settings.channel, port=UDP_PORT, hop_limit=0)
        return OwnFramesDropped(bus)
    if settings.interface == 'virtual':
        from robust_control_ros.can.virtual_bus import FramesCopiedBus
        return FramesCopiedBus(channel=settings.channel, bitrate=settings.bitrate)
    return can.Bus(interface=settings.interface, channel=settings.channel, bitrate=settings.bitrate)


def time_frame(epoch_ns):
    """The TIME_OF_DAY data (6 bytes) of ``epoch_ns`` (ns since the Unix epoch, whole ms: lower digits dropped)."""
    ms_total = (int(epoch_ns) - _TIME_OF_DAY_ORIGIN_NS) // 1_000_000
    days, ms = divmod(ms_total, _DAY_MS)
    if not 0 <= days <= 0xFFFF:
        raise ValueError(f'{epoch_ns} ns is outside the TIME_OF_DAY range (1984 to 2163)')
    return struct.pack('<IH', ms & 0x0FFFFFFF, days)


def epoch_of(data):
    """ns since the Unix epoch of TIME_OF_DAY ``data`` (6 bytes); ValueError for another length."""
    if len(data) != 6:
        raise ValueError(f'a TIME frame has 6 bytes, got {len(data)}')
    ms, days = struct.unpack('<IH', bytes(data))
    return _TIME_OF_DAY_ORIGIN_NS + (days * _DAY_MS + (ms & 0x0FFFFFFF)) * 1_000_000
