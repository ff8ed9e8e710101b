"""The package's in-process virtual bus: python-can's channels with frames copied by their fields, and simulated
devices that take each frame in the sender's thread."""
import threading
import time

import can

from robust_control_ros.can.bus import open_bus
from robust_control_ros.can.config import BusSettings
from robust_control_ros.can.virtual_bus import FramesCopiedBus


def _channel():
    return f'copied_{time.monotonic_ns()}'


def test_a_virtual_bus_opened_by_the_package_hands_on_equal_frames_to_plain_python_can_buses():
    channel = _channel()
    sender = open_bus(BusSettings(interface='virtual', channel=channel, bitrate=1000000))
    listener = can.Bus(interface='virtual', channel=channel)
    try:
        assert isinstance(sender, FramesCopiedBus)
        sent = can.Message(arbitration_id=0x181, data=bytearray(b'\x01\x02\x03'), is_extended_id=False)
        sender.send(sent)
        got = listener.recv(5.0)
        sent.data[0] = 0xFF                      # the receiver's frame is a copy, not the sender's object
        assert got is not None and got.arbitration_id == 0x181 and bytes(got.data) == b'\x01\x02\x03'
        assert got.is_rx and got.channel == channel and not got.is_extended_id and got.dlc == 3
        assert sender.recv(0.05) is None         # its own frame is not echoed back
        listener.send(can.Message(arbitration_id=0x201, data=b'\x07', is_extended_id=False))
        assert sender.recv(5.0).arbitration_id == 0x201
    finally:
        sender.shutdown()
        listener.shutdown()


class _Recorder(can.Listener):
    def __init__(self, fail_on=None):
        self.frames, self.threads, self.fail_on = [], [], fail_on

    def on_message_received(self, msg):
        if msg.arbitration_id == self.fail_on:
            raise ValueError('a handler failed')
        self.frames.append(msg.arbitration_id)
        self.threads.append(threading.get_ident())


def test_an_inline_receiver_takes_every_frame_in_the_senders_thread_and_not_its_own():
    channel = _channel()
    devices = FramesCopiedBus(channel=channel)
    master = can.Bus(interface='virtual', channel=channel)
    recorder = _Recorder(fail_on=0x666)
    receiver = devices.receive_inline(recorder)
    try:
        for can_id in (0x201, 0x666, 0x80):
            master.send(can.Message(arbitration_id=can_id, data=b'\x00', is_extended_id=False))
        # handled during send, in this thread, in bus order; the failed one counted, the next one still taken
        assert recorder.frames == [0x201, 0x80] and set(recorder.threads) == {threading.get_ident()}
        assert receiver.errors == 1 and 'failed' in str(receiver.last_error)
        devices.send(can.Message(arbitration_id=0x181, data=b'\x01', is_extended_id=False))
        assert master.recv(5.0).arbitration_id == 0x181
        assert recorder.frames == [0x201, 0x80], 'its own frame is not handed to its receiver'
        assert devices.recv(0.05) is None
    finally:
        devices.shutdown()
    master.send(can.Message(arbitration_id=0x202, data=b'\x00', is_extended_id=False))
    assert recorder.frames == [0x201, 0x80], 'after shutdown the receiver is off the channel'
    master.shutdown()
