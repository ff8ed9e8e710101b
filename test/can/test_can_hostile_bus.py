"""A hostile bus: 29-bit, remote and random frames with the devices' identifiers, stray SDO responses, and random
frames at full bus load.  Nothing of it may be taken as a device's frame, pile up, or stop a thread; every
fault it causes is reported and clears on recover."""
import os
import random
import struct
import threading
import time
from collections import Counter

import can
import pytest

from can_rig import BOARD, bus_mapping, drive_rig, drives_config, injector, run_until
from robust_control_ros.can.bridge import CanBridge
from robust_control_ros.can.config import bus_config_from_mapping
from robust_control_ros.can.faults import CAN_ERR_BUSOFF
from robust_control_ros.can.flood_soak import FloodRig, RandomFrames, flood_config, soak
from robust_control_ros.can.sim_board import DcMotor, SimulatedBoard

ZERO = [0.0, 0.0, 0.0]
#: An 11-bit identifier nobody on the test buses uses: a frame on it is foreign before and after any change.
UNUSED_ID = 0x7E5


def _settled(bridge, n=8, commands=ZERO):
    for _ in range(n):
        fb = bridge.cycle(commands)
    return fb


def _send(channel, frames):
    with injector(channel) as bus:
        for frame in frames:
            bus.send(frame)


def _all_enabled(fb):
    return all(s.enabled and s.fault is None and not s.held for s in fb.devices)


# ------------------------------------------------------------------ 29-bit and remote frames
def test_29_bit_and_remote_frames_with_a_drives_identifiers_are_foreign(channel):
    with drive_rig(drives_config(channel)) as (bridge, sim):
        before = _settled(bridge).bus.foreign_frames
        frames = [
            can.Message(arbitration_id=0x181, is_extended_id=True, data=struct.pack('<HiH', 0x0008, 0, 0)),  # FAULT
            can.Message(arbitration_id=0x181, is_extended_id=True, data=bytes(3)),       # TPDO1 of a wrong length
            can.Message(arbitration_id=0x281, is_extended_id=True, data=bytes(2)),       # TPDO2 of a wrong length
            can.Message(arbitration_id=0x081, is_extended_id=True, data=bytes([0x10, 0x23, 1, 0, 0, 0, 0, 0])),
            can.Message(arbitration_id=0x701, is_extended_id=True, data=bytes([0x04])),  # heartbeat: STOPPED
            can.Message(arbitration_id=0x181, is_extended_id=False, is_remote_frame=True, dlc=8),
            can.Message(arbitration_id=0x701, is_extended_id=False, is_remote_frame=True, dlc=1),
        ]
        _send(channel, frames)
        fb = run_until(bridge, lambda fb: fb.bus.foreign_frames >= before + len(frames), 10.0, ZERO)
        fb = _settled(bridge)
        assert fb.bus.foreign_frames == before + len(frames)
        assert _all_enabled(fb), fb.devices
        assert [s.bad_frames for s in fb.devices] == [0, 0, 0] and fb.devices[0].last_emcy is None
        assert [d.state for d in sim.drives] == ['OPERATION ENABLED'] * 3


def test_29_bit_frames_with_canopen_identifiers_do_not_reach_the_simulated_drives(channel):
    with drive_rig(drives_config(channel)) as (bridge, sim):
        before = _settled(bridge).bus.foreign_frames
        frames = [can.Message(arbitration_id=0x000, is_extended_id=True, data=bytes([0x02, 0])),   # NMT stop all
                  can.Message(arbitration_id=0x201, is_extended_id=True, data=bytes(2)),          # RPDO1, too short
                  can.Message(arbitration_id=UNUSED_ID, is_extended_id=False, data=bytes(1))]
        _send(channel, frames)
        fb = run_until(bridge, lambda fb: fb.bus.foreign_frames >= before + len(frames), 10.0, ZERO)
        fb = _settled(bridge)
        assert fb.bus.foreign_frames == before + len(frames)
        assert _all_enabled(fb), fb.devices
        assert sim.drive('j0').emcy_sent == [] and [d.node.nmt.state for d in sim.drives] == ['OPERATIONAL'] * 3


class _BoardRig:
    """The barrier board alone on a bus with the bridge (period 10 ms)."""

    def __init__(self, channel):
        self.config = bus_config_from_mapping(bus_mapping(channel, boards=[BOARD], period=0.01))
        self.board = SimulatedBoard(self.config.boards[0], self.config.bus, self.config.master.period,
                                    plant=DcMotor())
        self.bridge = CanBridge(self.config)

    def __enter__(self):
        self.bridge.configure()
        self.bridge.activate()
        return self

    def __exit__(self, *exc):
        try:
            self.bridge.shutdown()
        finally:
            self.board.stop()


def test_29_bit_frames_with_the_boards_identifiers_are_foreign_on_both_sides(channel):
    with _BoardRig(channel) as rig:
        bridge, board = rig.bridge, rig.board
        before = _settled(bridge, commands=[0.1]).bus.foreign_frames
        profile = bridge.devices[0].profile
        fault = profile.encode_feedback(0.0, 0.0, 0.0, ready=True, enabled=False, fault=True, overcurrent=True,
                                        counter=bridge.devices[0].counter + 1)
        frames = [can.Message(arbitration_id=profile.feedback_id, is_extended_id=True, data=fault),
                  can.Message(arbitration_id=profile.feedback_id, is_extended_id=True, data=bytes(2)),
                  can.Message(arbitration_id=profile.command_id, is_extended_id=True, data=bytes(1)),
                  can.Message(arbitration_id=profile.feedback_id, is_extended_id=False, is_remote_frame=True, dlc=8)]
        _send(channel, frames)
        fb = run_until(bridge, lambda fb: fb.bus.foreign_frames >= before + len(frames), 10.0, [0.1])
        fb = _settled(bridge, commands=[0.1])
        assert fb.bus.foreign_frames == before + len(frames)
        assert _all_enabled(fb) and fb.devices[0].bad_frames == 0, fb.devices
        assert not board.fault and board.enabled


def test_a_board_command_beyond_the_duty_range_faults_the_board_and_recovers(channel):
    with _BoardRig(channel) as rig:
        bridge, board = rig.bridge, rig.board
        _settled(bridge, commands=[0.1])
        command_id = bridge.devices[0].command_id
        _send(channel, [can.Message(arbitration_id=command_id, is_extended_id=False, data=bytes([0xFF, 0xFF, 0x01]))])
        fb = run_until(bridge, lambda fb: fb.devices[0].fault is not None, 10.0, [0.1])
        assert fb.devices[0].fault.kind == 'board_fault', fb.devices
        assert board._notifier.exception is None
        bridge.recover()
        fb = run_until(bridge, _all_enabled, 10.0, [0.1])
        assert _all_enabled(fb), fb.devices


def test_a_bus_off_after_every_device_had_faulted_clears_on_recover(channel):
    with drive_rig(drives_config(channel)) as (bridge, sim):
        for drive in sim.drives:
            sim.inject_fault(drive.name)
        fb = run_until(bridge, lambda fb: all(s.fault is not None for s in fb.devices), 10.0, ZERO)
        assert [s.fault.kind for s in fb.devices] == ['emcy'] * 3
        _send(channel, [can.Message(arbitration_id=CAN_ERR_BUSOFF, is_error_frame=True, data=bytes(8))])
        fb = run_until(bridge, lambda fb: fb.bus.state == 'bus_off', 10.0, ZERO)
        assert fb.bus.state == 'bus_off' and [s.fault.kind for s in fb.devices] == ['emcy'] * 3
        bridge.recover()
        fb = run_until(bridge, _all_enabled, 10.0, ZERO)
        assert _all_enabled(fb) and fb.bus.state == 'ok', (fb.bus, fb.devices)


# ------------------------------------------------------------------ stray SDO responses
def test_stray_sdo_responses_are_dropped_and_counted_and_configure_works_after(channel):
    config = drives_config(channel)
    with drive_rig(config) as (bridge, sim):
        fb = _settled(bridge)
        rng = random.Random(14)
        garbage = [can.Message(arbitration_id=0x581, is_extended_id=False, data=rng.randbytes(rng.randint(0, 8)))
                   for _ in range(5000)]
        marker = can.Message(arbitration_id=UNUSED_ID, is_extended_id=False, data=bytes(1))
        before = fb.bus.foreign_frames
        _send(channel, garbage + [marker])                # frames arrive in order: the marker comes last
        fb = run_until(bridge, lambda fb: fb.bus.foreign_frames > before, 30.0, ZERO)
        assert fb.bus.foreign_frames == before + 1
        assert bridge.devices[0].node.sdo.responses.empty()
        assert [s.dropped_sdo_responses for s in fb.devices] == [5000, 0, 0]
        assert _all_enabled(fb), fb.devices
        bridge.recover()
        assert _all_enabled(_settled(bridge))
        bridge.deactivate()
        bridge.cleanup()
        bridge.configure()
        statuses = bridge.activate()
        assert all(s.enabled and s.fault is None for s in statuses), statuses
        assert [d.mode for d in sim.drives] == [c.mode_code for c in config.drives]


class _SdoGarbage:
    """A thread that keeps sending random 8-byte frames on the drives' SDO response identifiers."""

    def __init__(self, channel, ids, seed=0):
        self.channel, self.ids = channel, ids
        self.sent = 0
        self._random = random.Random(seed)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(5.0)

    def _run(self):
        with can.Bus(interface='virtual', channel=self.channel) as bus:
            while not self._stop.is_set():
                for can_id in self.ids:
                    bus.send(can.Message(arbitration_id=can_id, is_extended_id=False, data=self._random.randbytes(8)))
                    self.sent += 1
                time.sleep(0.001)


def test_configure_succeeds_while_stray_sdo_responses_keep_arriving(channel):
    config = drives_config(channel)
    with _SdoGarbage(channel, [0x580 + d.node_id for d in config.drives]) as garbage:
        while garbage.sent < 30:                          # the garbage is on the bus before the first transfer
            time.sleep(0.01)
        with drive_rig(config) as (bridge, sim):
            fb = _settled(bridge)
            assert _all_enabled(fb), fb.devices
            assert all(s.dropped_sdo_responses > 0 for s in fb.devices)
            assert [d.mode for d in sim.drives] == [c.mode_code for c in config.drives]
            assert [d.max_torque for d in sim.drives] == [round(c.limits.torque / c.scaling.torque_resolution)
                                                          for c in config.drives]


# ------------------------------------------------------------------ random frames at full bus load
@pytest.mark.slow
def test_random_frames_at_full_bus_load_are_survived_reported_and_recovered(channel):
    bitrate = 250000
    with FloodRig(flood_config(channel, bitrate)) as rig:
        fb = rig.run(0.3)
        assert _all_enabled(fb), fb.devices
        faults = Counter()

        def note(feedback):
            for status in feedback.devices:
                if status.fault is not None:
                    faults[status.fault.kind] += 1

        def seen_enough():
            bus, devices = rig.bridge.bus_status(), rig.bridge.status()
            return (bus.foreign_frames > 0 and sum(s.bad_frames for s in devices) > 0 and faults
                    and any(s.dropped_sdo_responses for s in devices))

        with RandomFrames(channel, bitrate, seed=3) as flood:
            start = time.perf_counter()
            while time.perf_counter() - start < 15.0 and (time.perf_counter() - start < 3.0 or not seen_enough()):
                rig.run(1.0, note)
                rig.bridge.recover()                      # recover while the flood goes on: must not raise
            flood_alive = flood.alive
        assert flood.failure is None and flood_alive and flood.total > 0
        assert seen_enough(), (rig.bridge.bus_status(), rig.bridge.status(), faults)
        assert rig.threads_alive() == {'drives': True, 'board': True}
        statuses = rig.recover_all(15.0)
        assert all(s.enabled and s.fault is None and not s.held for s in statuses), statuses
        assert [d.state for d in rig.sim.drives] == ['OPERATION ENABLED'] * 3 and rig.board.enabled
        assert rig.threads_alive() == {'drives': True, 'board': True}



@pytest.mark.skipif(not os.environ.get('CAN_FLOOD_SOAK_MINUTES'),
                    reason='the long flood runs with CAN_FLOOD_SOAK_MINUTES=10 (or python -m robust_control_ros.can.flood_soak)')
def test_flood_soak(channel):
    report = soak(float(os.environ['CAN_FLOOD_SOAK_MINUTES']) * 60.0, channel=channel)
    print('\n'.join(report.lines()))
    assert report.recovered and all(report.alive.values()) and not report.errors, report.lines()
