"""robust_control_ros.can.bus: one place that opens a bus; udp_multicast between processes without the bus's own
echoes (as SocketCAN), frames of other buses in order; the bus time's TIME frame.

Each test takes a random IPv4 multicast group of its own, so concurrent runs on this host never cross."""
import random
import time

import can
import pytest

from robust_control_ros.can.bus import (DEFAULT_GROUP, OwnFramesDropped, epoch_of, multicast_group_error,
                                        open_bus, time_frame)
from robust_control_ros.can.config import BusSettings, bus_config_from_mapping, load_bus_config
from robust_control_ros.errors import ConfigError

from can_rig import bus_mapping, drive_entry


@pytest.fixture
def group():
    """A multicast group (239.x.y.z) of this test only."""
    rng = random.SystemRandom()
    return f'239.{rng.randint(1, 254)}.{rng.randint(1, 254)}.{rng.randint(1, 254)}'


def _udp(group):
    return open_bus(BusSettings('udp_multicast', group, 1000000))


def _frames(bus, count, timeout=5.0):
    """Up to ``count`` frames of ``bus`` (waiting at most ``timeout`` s in all)."""
    out = []
    deadline = time.monotonic() + timeout
    while len(out) < count:
        msg = bus.recv(max(0.0, deadline - time.monotonic()))
        if msg is None:
            break
        out.append(msg)
    return out


def _msg(can_id, data=b'', **flags):
    return can.Message(arbitration_id=can_id, data=data, is_extended_id=False, **flags)


def test_a_udp_bus_does_not_receive_its_own_frames_but_another_buses_in_order(group):
    a, b = _udp(group), _udp(group)
    try:
        assert isinstance(a, OwnFramesDropped)
        sent = [_msg(0x080), *(_msg(0x201 + i, bytes([i, 0x0F, 0, 0])) for i in range(3)), _msg(0x080)]
        for msg in sent:
            a.send(msg)
        seen = _frames(b, len(sent))
        assert [(m.arbitration_id, bytes(m.data)) for m in seen] == [(m.arbitration_id, bytes(m.data)) for m in sent]
        assert a.recv(0.3) is None                      # none of its own five came back
        assert a.echoes_dropped == len(sent) and a.echoes_lost == 0
    finally:
        a.shutdown()
        b.shutdown()


def test_a_foreign_frame_between_own_echoes_is_delivered_and_a_drain_goes_past_echoes(group):
    """Own frames sent before and after another bus's frame: only that one is received, and a zero-timeout drain
    (the bridge's) reads past the echoes queued in front of it."""
    a, b = _udp(group), _udp(group)
    try:
        a.send(_msg(0x080))
        a.send(_msg(0x201, b'\x0f\x00\x01\x00'))
        b.send(_msg(0x181, b'\x27\x02\x00\x00\x10\x00\x00\x00'))
        a.send(_msg(0x080))
        time.sleep(0.3)                                 # everything is in a's socket
        got = []
        while True:
            msg = a.recv(0.0)
            if msg is None:
                break
            got.append(msg)
        assert [(m.arbitration_id, bytes(m.data)) for m in got] == [(0x181, b'\x27\x02\x00\x00\x10\x00\x00\x00')]
        assert a.echoes_dropped == 3
    finally:
        a.shutdown()
        b.shutdown()


def test_a_frame_that_differs_from_an_own_frame_only_in_a_flag_is_foreign(group):
    """Echoes match exactly (id, data, flags): another bus's 29-bit frame with the id and data of an own 11-bit
    frame is received."""
    a, b = _udp(group), _udp(group)
    try:
        a.send(_msg(0x080))
        b.send(can.Message(arbitration_id=0x080, data=b'', is_extended_id=True))
        got = _frames(a, 2, timeout=1.0)
        assert [(m.arbitration_id, m.is_extended_id) for m in got] == [(0x080, True)]
    finally:
        a.shutdown()
        b.shutdown()


def test_a_third_listener_sees_both_directions(group):
    """A bus that only listens (can.logger's view) sees every bus's frames."""
    a, b, listener = _udp(group), _udp(group), _udp(group)
    try:
        a.send(_msg(0x080))
        b.send(_msg(0x701, b'\x05'))
        got = _frames(listener, 2)
        assert sorted(m.arbitration_id for m in got) == [0x080, 0x701]
    finally:
        for bus in (a, b, listener):
            bus.shutdown()


def test_udp_multicast_needs_a_multicast_group_naming_the_channel(group):
    assert multicast_group_error(DEFAULT_GROUP) is None
    assert multicast_group_error(group) is None
    for bad in ('can0', '10.0.0.1', 'ff02::1'):
        assert multicast_group_error(bad) is not None
    entry = drive_entry(0)
    mapping = bus_mapping('can0', [entry])
    mapping['bus']['interface'] = 'udp_multicast'
    with pytest.raises(ConfigError) as info:
        bus_config_from_mapping(mapping)
    assert info.value.field == 'can.bus.channel'
    mapping['bus']['channel'] = group
    assert bus_config_from_mapping(mapping).bus.channel == group


def test_with_bus_rechecks_the_override_naming_the_field(group):
    config = load_bus_config('ra_pkm_drives')
    assert config.with_bus(interface='udp_multicast', channel=group).bus == BusSettings('udp_multicast', group,
                                                                                        config.bus.bitrate)
    with pytest.raises(ConfigError) as info:
        config.with_bus(interface='udp_multicast')            # the file's channel ra_pkm is no group
    assert info.value.field == 'can.bus.channel'


def test_the_time_frame_carries_the_epoch_in_whole_milliseconds():
    epoch_ns = 1_766_581_234_567_891_234                     # 2025-12-24, with sub-ms digits
    data = time_frame(epoch_ns)
    assert len(data) == 6
    assert epoch_of(data) == epoch_ns // 1_000_000 * 1_000_000
    with pytest.raises(ValueError):
        epoch_of(data[:5])


class _LoopbackWithLoss:
    """A bus that hands back what the test queues (echoes it chooses to lose, foreign frames between them)."""

    channel_info = 'test loopback'

    def __init__(self):
        self.queue = []

    def send(self, msg, timeout=None):
        pass

    def recv(self, timeout=None):
        return self.queue.pop(0) if self.queue else None

    def shutdown(self):
        pass


def test_an_echo_after_lost_ones_gives_those_up_and_a_foreign_frame_still_comes_through():
    inner = _LoopbackWithLoss()
    bus = OwnFramesDropped(inner)
    own = [_msg(0x080), _msg(0x201, b'\x0f\x00\x00\x00'), _msg(0x080)]
    for msg in own:
        bus.send(msg)
    foreign = _msg(0x181, b'\x27\x02\x00\x00\x10\x00\x00\x00')
    inner.queue = [foreign, own[1], own[2]]          # the first SYNC's echo was lost
    got = []
    while True:
        msg = bus.recv(0.0)
        if msg is None:
            break
        got.append(msg)
    assert [(m.arbitration_id, bytes(m.data)) for m in got] == [(0x181, bytes(foreign.data))]
    assert (bus.echoes_dropped, bus.echoes_lost) == (2, 1)
    bus.shutdown()

