"""The DBC board on the bus: enabling, the counter echo, and the faults of docs/faults.md (CAN) for a board."""
import can
import pytest

from can_rig import BOARD, bus_mapping, drive_entry, injector, run_until
from robust_control_ros.can.bridge import CanBridge
from robust_control_ros.can.config import bus_config_from_mapping
from robust_control_ros.can.sim_board import DcMotor, SimulatedBoard
from robust_control_ros.can.sim_drive import SimulatedDrives


class BoardRig:
    def __init__(self, channel, drives=0, timeout=1.0, **master):
        board = {**BOARD, 'timeout': timeout}
        self.config = bus_config_from_mapping(bus_mapping(channel, [drive_entry(i) for i in range(drives)],
                                                          boards=[board], period=0.01, **master))
        self.sim = SimulatedDrives(self.config) if drives else None
        self.board = SimulatedBoard(self.config.boards[0], self.config.bus, self.config.master.period,
                                    plant=DcMotor(), current_limit=15.0)
        self.bridge = CanBridge(self.config)

    def __enter__(self):
        self.bridge.configure()
        return self

    def __exit__(self, *exc):
        try:
            self.bridge.shutdown()
        finally:
            self.board.stop()
            if self.sim:
                self.sim.stop()

    def run(self, n, commands):
        for _ in range(n):
            fb = self.bridge.cycle(commands)
        return fb


def test_board_enables_in_one_cycle_and_takes_the_duty(channel):
    with BoardRig(channel) as rig:
        statuses = rig.bridge.activate()
        assert statuses[0].enabled and statuses[0].state == 'ENABLED' and statuses[0].kind == 'dbc'
        fb = rig.run(3, [0.25])
        assert rig.board.duties[-1] == pytest.approx(0.25, abs=1e-4)
        assert fb.complete and fb.fresh[0] and fb.positions[0] > 0.0


def test_a_reply_with_another_counter_is_not_this_cycles_feedback(channel):
    with BoardRig(channel) as rig:
        rig.bridge.activate()
        fb = rig.run(2, [0.1])
        board = rig.bridge.devices[0]
        before = board.feedback
        board.begin_cycle()
        data = board.profile.encode_feedback(9.0, 9.0, 1.0, ready=True, enabled=True, fault=False,
                                             overcurrent=False, counter=board.counter + 5)
        assert board.on_feedback(can.Message(arbitration_id=0x6E1, data=data), 0.0) is None
        assert not board.complete and board.feedback is before and fb.positions[0] < 9.0
        data = board.profile.encode_feedback(9.0, 9.0, 1.0, ready=True, enabled=True, fault=False,
                                             overcurrent=False, counter=board.counter)
        board.on_feedback(can.Message(arbitration_id=0x6E1, data=data), 0.0)
        assert board.complete and board.position() == pytest.approx(9.0, abs=1e-3)


def test_board_fault_bit_stops_the_board_until_recover(channel):
    with BoardRig(channel) as rig:
        rig.bridge.activate()
        rig.run(2, [0.3])
        rig.board.inject_fault()
        fb = rig.run(3, [0.3])
        s = fb.devices[0]
        assert s.fault.kind == 'board_fault' and s.state == 'FAULT' and not s.enabled
        assert list(rig.board.duties)[-1] == 0.0
        rig.bridge.recover('motor')
        fb = rig.run(3, [0.3])
        assert fb.devices[0].enabled and not rig.board.fault
        assert rig.board.duties[-1] == pytest.approx(0.3, abs=1e-4)


def test_overcurrent_is_reported_as_such(channel):
    with BoardRig(channel) as rig:
        rig.bridge.activate()
        fb = rig.run(3, [1.0])           # 24 V into 0.8 Ohm at stall: above the 15 A limit
        assert fb.devices[0].fault.kind == 'board_fault' and 'overcurrent' in fb.devices[0].fault.detail


def test_a_board_that_is_not_ready_refuses_to_enable(channel):
    with BoardRig(channel) as rig:
        rig.board.ready = False
        statuses = rig.bridge.activate()
        assert statuses[0].fault.kind == 'enable_refused' and statuses[0].state == 'NOT READY'


def test_a_silent_board_is_lost(channel):
    with BoardRig(channel, timeout=0.05, feedback_timeout=0.005, max_missed_cycles=1000) as rig:
        rig.bridge.activate()
        rig.board.muted = True
        fb = run_until(rig.bridge, lambda f: f.devices[0].fault is not None, commands=[0.1])
        assert fb.devices[0].fault.kind == 'heartbeat_lost'       # the board's 0.05 s timeout


def test_a_feedback_frame_of_the_wrong_length_faults_the_board(channel):
    with BoardRig(channel) as rig:
        rig.bridge.activate()
        with injector(channel) as bus:
            bus.send(can.Message(arbitration_id=0x6E1, data=bytes(6), is_extended_id=False))
        fb = rig.run(2, [0.1])
        assert fb.devices[0].fault.kind == 'bad_frame' and fb.devices[0].bad_frames == 1


def test_a_duty_beyond_the_limits_stops_the_board(channel):
    with BoardRig(channel) as rig:
        rig.bridge.activate()
        fb = rig.run(1, [1.2])
        assert fb.devices[0].fault.kind == 'command_limit'
        assert rig.run(1, [0.2]).devices[0].enabled is False


def test_on_a_mixed_bus_a_board_fault_holds_the_drive(channel):
    with BoardRig(channel, drives=1) as rig:
        rig.bridge.activate()
        assert [s.enabled for s in rig.bridge.status()] == [True, True]
        rig.board.inject_fault()
        fb = rig.run(3, [0.0, 0.2])
        drive, board = fb.devices
        assert board.fault.kind == 'board_fault' and drive.held and not drive.enabled
        rig.bridge.recover('motor')
        fb = rig.run(5, [0.0, 0.2])
        assert [s.enabled for s in fb.devices] == [True, True]


def test_a_pause_without_cycles_does_not_lose_the_board(channel):
    import time
    with BoardRig(channel, timeout=0.05) as rig:
        time.sleep(0.12)                 # configured, nobody cycling: the board is silent because it is not asked
        statuses = rig.bridge.activate()
        assert statuses[0].fault is None and statuses[0].enabled
