"""The CiA 402 state machine: statusword decoding, the master's controlword choice, the simulated drive's
transitions (CiA 402-2 §6.3, transitions 1-16), and both sides together on the virtual bus."""
import numpy as np
import pytest

from can_rig import drive_rig, drives_config
from robust_control_ros.can.cia402 import next_controlword, state_of
from robust_control_ros.can.sim_drive import STATUSWORD_BITS, RigidJoints, SimDriveOptions, SimulatedDrive

SHUTDOWN, SWITCH_ON, ENABLE, DISABLE_VOLTAGE, QUICK_STOP, DISABLE_OPERATION, FAULT_RESET = (
    0x06, 0x07, 0x0F, 0x00, 0x02, 0x07, 0x80)


@pytest.mark.parametrize('state', list(STATUSWORD_BITS))
def test_statusword_of_every_state_decodes_to_it(state):
    word = STATUSWORD_BITS[state]
    assert state_of(word) == state
    assert state_of(word | 0x1E10) == state        # bits 4 (voltage), 9-12 (remote, target, limit, follows) ignored


@pytest.mark.parametrize('state, cw', [
    ('NOT READY TO SWITCH ON', DISABLE_VOLTAGE), ('SWITCH ON DISABLED', SHUTDOWN), ('READY TO SWITCH ON', SWITCH_ON),
    ('SWITCHED ON', ENABLE), ('OPERATION ENABLED', ENABLE), ('QUICK STOP ACTIVE', ENABLE),
    ('FAULT REACTION ACTIVE', DISABLE_VOLTAGE), ('FAULT', DISABLE_VOLTAGE)])
def test_enabling_takes_one_transition_per_controlword(state, cw):
    assert next_controlword(state, 'enabled', False, 0) == cw


def test_fault_reset_only_on_request_and_as_a_rising_edge():
    assert next_controlword('FAULT', 'enabled', False, 0) == DISABLE_VOLTAGE
    assert next_controlword('FAULT', 'enabled', True, 0) == FAULT_RESET
    assert next_controlword('FAULT', 'enabled', True, FAULT_RESET) == DISABLE_VOLTAGE   # low again for the next edge


@pytest.mark.parametrize('state, cw', [('OPERATION ENABLED', QUICK_STOP), ('QUICK STOP ACTIVE', QUICK_STOP),
                                       ('SWITCHED ON', DISABLE_VOLTAGE), ('FAULT', DISABLE_VOLTAGE)])
def test_stop_is_a_quick_stop_in_operation_and_disable_voltage_elsewhere(state, cw):
    assert next_controlword(state, 'stop', True, 0) == cw
    assert next_controlword(state, 'disabled', True, 0) == DISABLE_VOLTAGE


# ------------------------------------------------------------------ the simulated drive alone
@pytest.fixture
def drive(channel):
    return SimulatedDrive(drives_config(channel, n=1).drives[0], SimDriveOptions())


def _apply(drive, *controlwords):
    for cw in controlwords:
        drive.controlword = cw
        drive.latch()
    return drive.state


def test_drive_boots_to_switch_on_disabled_and_enables_in_three_steps(drive):
    assert drive.state == 'NOT READY TO SWITCH ON'
    assert _apply(drive, DISABLE_VOLTAGE) == 'SWITCH ON DISABLED'                            # 1
    assert _apply(drive, SHUTDOWN) == 'READY TO SWITCH ON'                                   # 2
    assert _apply(drive, SWITCH_ON) == 'SWITCHED ON'                                         # 3
    assert _apply(drive, ENABLE) == 'OPERATION ENABLED'                                      # 4


@pytest.mark.parametrize('path, command, end', [
    ((SHUTDOWN, SWITCH_ON, ENABLE), DISABLE_OPERATION, 'SWITCHED ON'),                      # 5
    ((SHUTDOWN, SWITCH_ON), SHUTDOWN, 'READY TO SWITCH ON'),                                # 6
    ((SHUTDOWN,), DISABLE_VOLTAGE, 'SWITCH ON DISABLED'),                                   # 7
    ((SHUTDOWN,), QUICK_STOP, 'SWITCH ON DISABLED'),                                        # 7
    ((SHUTDOWN, SWITCH_ON, ENABLE), SHUTDOWN, 'READY TO SWITCH ON'),                        # 8
    ((SHUTDOWN, SWITCH_ON, ENABLE), DISABLE_VOLTAGE, 'SWITCH ON DISABLED'),                 # 9
    ((SHUTDOWN, SWITCH_ON), DISABLE_VOLTAGE, 'SWITCH ON DISABLED'),                         # 10
    ((SHUTDOWN, SWITCH_ON, ENABLE), QUICK_STOP, 'QUICK STOP ACTIVE'),                       # 11
    ((SHUTDOWN, SWITCH_ON, ENABLE, QUICK_STOP), DISABLE_VOLTAGE, 'SWITCH ON DISABLED'),     # 12
])
def test_drive_transitions(drive, path, command, end):
    _apply(drive, DISABLE_VOLTAGE, *path)
    assert _apply(drive, command) == end


def test_fault_needs_a_rising_edge_of_bit_7(drive):
    _apply(drive, DISABLE_VOLTAGE, SHUTDOWN, SWITCH_ON, ENABLE)
    drive.trip(0x2310)
    assert drive.state == 'FAULT REACTION ACTIVE' and drive.error_code == 0x2310
    assert _apply(drive, ENABLE) == 'FAULT'                                                  # 14
    assert _apply(drive, FAULT_RESET | ENABLE) == 'SWITCH ON DISABLED'                       # 15
    assert drive.error_code == 0
    drive.trip(0x2310)
    _apply(drive, FAULT_RESET)                    # bit 7 already high: no edge
    assert _apply(drive, FAULT_RESET) == 'FAULT'
    assert _apply(drive, DISABLE_VOLTAGE, FAULT_RESET) == 'SWITCH ON DISABLED'


def test_quick_stop_option_6_stays_and_returns_to_operation(channel):
    d = SimulatedDrive(drives_config(channel, n=1, quick_stop_option=6).drives[0], SimDriveOptions())
    d.quick_stop_option = 6
    _apply(d, DISABLE_VOLTAGE, SHUTDOWN, SWITCH_ON, ENABLE, QUICK_STOP)
    d.torque(0.0, 0.0)                            # at rest: the stop is finished at once
    assert _apply(d, QUICK_STOP) == 'QUICK STOP ACTIVE'
    assert _apply(d, ENABLE) == 'OPERATION ENABLED'                                          # 16


def test_a_refusing_drive_stays_switch_on_disabled(channel):
    d = SimulatedDrive(drives_config(channel, n=1).drives[0], SimDriveOptions(refuse_enable=True))
    assert _apply(d, DISABLE_VOLTAGE, SHUTDOWN, SWITCH_ON, ENABLE, SHUTDOWN) == 'SWITCH ON DISABLED'


# ------------------------------------------------------------------ master and drives on the bus
def test_bridge_enables_three_drives_in_three_cycles_after_boot(channel):
    with drive_rig(drives_config(channel), activate=False) as (bridge, sim):
        bridge.activate(settle=False)
        states = []
        for _ in range(6):
            fb = bridge.cycle()
            states.append(fb.devices[0].state)
        # cycle 1 leaves NOT READY (automatic), then shutdown, switch on, enable operation
        assert states[:4] == ['SWITCH ON DISABLED', 'READY TO SWITCH ON', 'SWITCHED ON', 'OPERATION ENABLED']
        assert all(s.state == 'OPERATION ENABLED' and s.enabled for s in fb.devices)
        assert [d.state for d in sim.drives] == ['OPERATION ENABLED'] * 3


def test_deactivate_quick_stops_a_moving_drive_then_switch_on_disabled(channel):
    plant = RigidJoints(1e-3, qd0=[5.0, 0.0, 0.0])
    with drive_rig(drives_config(channel), plant=plant) as (bridge, sim):
        bridge.deactivate(settle=True)
        fb = bridge.cycle()
        assert [s.state for s in fb.devices] == ['SWITCH ON DISABLED'] * 3
        assert abs(plant.measure()[3]) < SimDriveOptions().stop_speed     # braked, not coasting at 5 rad/s
        assert not any(s.enabled for s in fb.devices)


def test_a_fault_is_not_reset_until_recover(channel):
    with drive_rig(drives_config(channel, on_fault='isolate')) as (bridge, sim):
        sim.inject_fault('j1')
        for _ in range(30):
            fb = bridge.cycle([0.0, 0.0, 0.0])
        j1 = fb.devices[1]
        assert j1.state == 'FAULT' and j1.fault.kind == 'emcy' and j1.fault.code == 0x2310
        assert sim.drive('j1').state == 'FAULT'
        bridge.recover('j1')
        for _ in range(6):
            fb = bridge.cycle([0.0, 0.0, 0.0])
        assert fb.devices[1].state == 'OPERATION ENABLED' and fb.devices[1].fault is None
        assert fb.devices[1].last_emcy == 0                            # the drive's error reset EMCY
        assert np.all(fb.fresh)


@pytest.mark.parametrize('option, state, still_moving', [(6, 'QUICK STOP ACTIVE', False),
                                                         (0, 'SWITCH ON DISABLED', True)])
def test_quick_stop_option_codes_on_the_bus(channel, option, state, still_moving):
    plant = RigidJoints(1e-3, qd0=[5.0, 0.0, 0.0])
    with drive_rig(drives_config(channel, quick_stop_option=option), plant=plant) as (bridge, sim):
        statuses = bridge.deactivate(settle=True)
        assert statuses[0].state == state and not statuses[0].enabled
        moving = abs(plant.measure()[3]) > 4.0              # option 0 lets the motor coast
        assert moving == still_moving
        if option == 6:
            assert bridge.read_feedback().devices[0].state == 'QUICK STOP ACTIVE'
            assert sim.drive('j0').statusword & (1 << 10)  # target reached: the stop is complete


def test_cleanup_returns_the_drives_to_pre_operational(channel):
    config = drives_config(channel, n=2)
    with drive_rig(config, activate=False) as (bridge, sim):
        bridge.cleanup()
        import time
        time.sleep(0.02)
        assert [d.node.nmt.state for d in sim.drives] == ['PRE-OPERATIONAL'] * 2
        assert bridge.state == 'unconfigured'
