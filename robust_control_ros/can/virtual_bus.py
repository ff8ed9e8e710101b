"""python-can's in-process ``virtual`` bus, with each frame copied by its fields, and devices that answer at once.

python-can's :class:`~can.interfaces.virtual.VirtualBus` hands every receiver a ``copy.deepcopy`` of the frame
sent.  On this package's 1 kHz CAN loop (a SYNC, three RPDOs and six TPDOs per period between the bridge and its
simulated drives) those deep copies were about half of the simulated drives' time per SYNC, which is the time
from SYNC to the last feedback frame (docs/performance.md, "CAN at 1 kHz").  :class:`FramesCopiedBus` makes the
same copy (every field of a :class:`can.Message`, the data as new bytes) with one constructor call, and is
otherwise python-can's bus: the same channels, so it talks to any ``can.Bus(interface='virtual')`` of the process.

A bus of simulated devices may also :meth:`~FramesCopiedBus.receive_inline`: every frame another bus sends is then
handed to the devices' listener in the sender's thread, during the sender's ``send``, instead of waiting in a
queue for the devices' receive thread.  A device with a processor of its own answers a SYNC without waiting for
anyone; in one interpreter, a receive thread has to wait for the interpreter lock, and that hand-over (twice per
cycle) was most of the rest of the SYNC-to-feedback time.
"""
import logging
import queue
import threading
import time

import can
from can.interfaces.virtual import VirtualBus, channels_lock

__all__ = ['FramesCopiedBus', 'InlineReceiver']

_LOG = logging.getLogger(__name__)


class InlineReceiver:
    """Stands in a virtual channel's list of receive queues for a bus that :meth:`~FramesCopiedBus.receive_inline`:
    ``put`` hands the frame to the listener at once, one frame at a time whatever the sending thread.

    A listener's exception is counted (``errors``, the last in ``last_error``) and logged, and the sender goes on, as
    a receive thread would have gone on to the next frame.
    """

    def __init__(self, listener):
        self.listener = listener
        self.errors = 0
        self.last_error = None
        self._lock = threading.RLock()

    def put(self, frame, block=True, timeout=None):
        with self._lock:
            try:
                self.listener.on_message_received(frame)
            except Exception as exc:  # noqa: BLE001 (any listener failure: counted, the bus goes on)
                self.errors += 1
                self.last_error = exc
                _LOG.warning('inline receiver: %s', exc)


class FramesCopiedBus(VirtualBus):
    """A :class:`~can.interfaces.virtual.VirtualBus` whose :meth:`send` copies frames field by field, and which may
    :meth:`receive_inline`."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.inline = None

    def receive_inline(self, listener):
        """From now on hand every frame other buses send on this channel to ``listener.on_message_received`` in the
        sender's thread (:class:`InlineReceiver`); :meth:`recv` then receives nothing.  Returns the receiver."""
        receiver = InlineReceiver(listener)
        with channels_lock:
            index = next(i for i, q in enumerate(self.channel) if q is self.queue)
            self.channel[index] = receiver
        self.inline = receiver
        return receiver

    def shutdown(self):
        """Leave the channel (the queue back in place of an inline receiver first), as python-can's bus does."""
        if self.inline is not None:
            with channels_lock:
                index = next((i for i, q in enumerate(self.channel) if q is self.inline), None)
                if index is not None:
                    self.channel[index] = self.queue
            self.inline = None
        super().shutdown()

    def send(self, msg, timeout=None):
        """Put a copy of ``msg`` into the queue of every other bus on the channel (and of this one if it receives
        its own frames), stamped as python-can's bus stamps it.

        Raises
        ------
        can.CanOperationError
            If a receiver's queue stayed full for ``timeout`` s.
        """
        self._check_if_open()
        timestamp = msg.timestamp if self.preserve_timestamps else time.time()
        data = bytes(msg.data)
        all_sent = True
        for bus_queue in tuple(self.channel):
            if (bus_queue is self.queue or bus_queue is self.inline) and not self.receive_own_messages:
                continue
            frame = can.Message(timestamp=timestamp, arbitration_id=msg.arbitration_id,
                                is_extended_id=msg.is_extended_id, is_remote_frame=msg.is_remote_frame,
                                is_error_frame=msg.is_error_frame, channel=self.channel_id, dlc=msg.dlc, data=data,
                                is_fd=msg.is_fd, is_rx=bus_queue is not self.queue and bus_queue is not self.inline,
                                bitrate_switch=msg.bitrate_switch,
                                error_state_indicator=msg.error_state_indicator, check=False)
            try:
                bus_queue.put(frame, block=True, timeout=timeout)
            except queue.Full:
                all_sent = False
        if not all_sent:
            raise can.CanOperationError('Could not send message to one or more recipients')
