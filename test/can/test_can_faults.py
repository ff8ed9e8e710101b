"""Every CAN fault of docs/faults.md on the virtual bus: the bridge stops commanding the device (quick stop),
reports it, keeps the others safe (held with on_fault: stop_all, still commanded with isolate) and recovers
only on an explicit request."""
import can
from can.interfaces.virtual import VirtualBus
import numpy as np
import pytest

from can_rig import bus_mapping, drive_entry, drive_rig, drives_config, injector, run_until
from robust_control_ros.can.bridge import CanBridge
from robust_control_ros.can.config import bus_config_from_mapping
from robust_control_ros.can.faults import CAN_ERR_BUSOFF, CAN_ERR_CNT, CAN_ERR_CRTL, CAN_ERR_CRTL_TX_PASSIVE, LifecycleError
from robust_control_ros.can.sim_drive import SimDriveOptions
from robust_control_ros.errors import CommandError, ConfigError

ZERO = [0.0, 0.0, 0.0]


def _settled(bridge, n=8, commands=ZERO):
    for _ in range(n):
        fb = bridge.cycle(commands)
    return fb


def _assert_stopped(fb, sim, names):
    for status in fb.devices:
        if status.name in names:
            assert not status.enabled
            assert sim.drive(status.name).state in ('SWITCH ON DISABLED', 'FAULT', 'QUICK STOP ACTIVE')


def _recover_and_check(bridge, sim, name=None):
    bridge.recover(name)
    fb = _settled(bridge)
    assert all(s.fault is None and not s.held and s.enabled for s in fb.devices), fb.devices
    assert [d.state for d in sim.drives] == ['OPERATION ENABLED'] * 3
    return fb


# ------------------------------------------------------------------ bus off / bus error
def test_bus_off_error_frame_faults_every_drive_until_recover(channel):
    with drive_rig(drives_config(channel)) as (bridge, sim):
        with injector(channel) as bus:
            bus.send(can.Message(arbitration_id=CAN_ERR_BUSOFF, is_error_frame=True, data=bytes(8)))
        fb = _settled(bridge, 3)
        assert fb.bus.state == 'bus_off' and fb.bus.error_frames == 1
        assert [s.fault.kind for s in fb.devices] == ['bus_off'] * 3
        cycles = sim.cycles
        fb = _settled(bridge, 5)
        assert sim.cycles == cycles                  # nothing is sent on a bus-off controller, not even SYNC
        assert not fb.complete and not any(s.enabled for s in fb.devices)
        fb = _recover_and_check(bridge, sim)
        assert fb.bus.state == 'ok'


def test_error_passive_is_a_bus_error_and_quick_stops_every_drive(channel):
    with drive_rig(drives_config(channel)) as (bridge, sim):
        data = bytes([0, CAN_ERR_CRTL_TX_PASSIVE, 0, 0, 0, 0, 130, 5])
        with injector(channel) as bus:
            bus.send(can.Message(arbitration_id=CAN_ERR_CRTL | CAN_ERR_CNT, is_error_frame=True, data=data))
        fb = _settled(bridge)
        assert fb.bus.state == 'error_passive' and (fb.bus.tx_errors, fb.bus.rx_errors) == (130, 5)
        assert [s.fault.kind for s in fb.devices] == ['bus_error'] * 3
        _assert_stopped(fb, sim, {'j0', 'j1', 'j2'})
        _recover_and_check(bridge, sim)


class FailingBus(VirtualBus):
    """A virtual bus whose sends fail once ``fail`` is set, as a bus-off SocketCAN controller's do."""

    fail = False

    def send(self, msg, timeout=None):
        if self.fail:
            raise can.CanOperationError('No buffer space available [Error Code 105]')
        super().send(msg, timeout)


def test_a_frame_that_cannot_be_sent_is_bus_off(channel):
    buses = []

    def factory(settings):
        buses.append(FailingBus(channel=settings.channel))
        return buses[-1]

    with drive_rig(drives_config(channel), bus_factory=factory) as (bridge, sim):
        buses[0].fail = True
        fb = bridge.cycle(ZERO)
        assert fb.bus.send_failures == 1 and fb.bus.state == 'bus_off'
        assert [s.fault.kind for s in fb.devices] == ['bus_off'] * 3
        buses[0].fail = False
        _recover_and_check(bridge, sim)


# ------------------------------------------------------------------ heartbeat, NMT, feedback
def test_heartbeat_loss_faults_that_drive_and_holds_the_others(channel):
    entries = [drive_entry(i, producer=0.01, consumer=0.1 if i == 1 else 1.0) for i in range(3)]
    config = bus_config_from_mapping(bus_mapping(channel, entries))
    with drive_rig(config) as (bridge, sim):
        sim.mute_heartbeat('j1')
        fb = run_until(bridge, lambda f: f.devices[1].fault is not None, commands=ZERO)
        j0, j1, j2 = fb.devices
        assert j1.fault.kind == 'heartbeat_lost'
        assert j0.fault is None and j0.held and j2.fault is None and j2.held
        fb = _settled(bridge)
        _assert_stopped(fb, sim, {'j0', 'j2'})
        sim.mute_heartbeat('j1', False)
        _recover_and_check(bridge, sim, 'j1')


def test_a_rebooted_drive_is_an_nmt_fault(channel):
    with drive_rig(drives_config(channel)) as (bridge, sim):
        sim.reboot('j0')
        fb = run_until(bridge, lambda f: f.devices[0].fault is not None, commands=ZERO)
        assert fb.devices[0].fault.kind == 'nmt_state'
        assert fb.devices[0].nmt_state in ('BOOT-UP', 'PRE-OPERATIONAL')
        _recover_and_check(bridge, sim, 'j0')
        fb = run_until(bridge, lambda f: f.devices[0].nmt_state == 'OPERATIONAL', commands=ZERO)
        assert fb.devices[0].nmt_state == 'OPERATIONAL' and fb.devices[0].fault is None and fb.devices[0].enabled


def test_missing_tpdos_are_counted_then_feedback_lost(channel):
    config = drives_config(channel, master={'feedback_timeout': 0.1, 'max_missed_cycles': 3})
    with drive_rig(config) as (bridge, sim):
        sim.mute_pdos('j2')
        fbs = [bridge.cycle(ZERO) for _ in range(3)]
        assert [bool(f.fresh[2]) for f in fbs] == [False] * 3 and not any(f.complete for f in fbs)
        assert [f.devices[2].missed_cycles for f in fbs] == [1, 2, 3]
        assert [f.devices[2].fault is None for f in fbs] == [True, True, False]
        assert fbs[-1].devices[2].fault.kind == 'feedback_lost'
        assert fbs[-1].devices[0].held
        sim.mute_pdos('j2', False)
        _recover_and_check(bridge, sim, 'j2')


# ------------------------------------------------------------------ EMCY, frames, enabling
def test_emcy_faults_the_drive_with_its_code(channel):
    with drive_rig(drives_config(channel)) as (bridge, sim):
        sim.inject_fault('j2', 0x4310)
        fb = _settled(bridge, 3)
        j2 = fb.devices[2]
        assert j2.fault.kind == 'emcy' and j2.fault.code == 0x4310 and j2.last_emcy == 0x4310
        assert j2.state == 'FAULT' and fb.devices[0].held and fb.devices[1].held
        _assert_stopped(_settled(bridge), sim, {'j0', 'j1', 'j2'})
        _recover_and_check(bridge, sim, 'j2')


@pytest.mark.parametrize('can_id, length, what', [(0x181, 7, 'TPDO1'), (0x281, 2, 'TPDO2'), (0x081, 5, 'EMCY'),
                                                  (0x701, 2, 'heartbeat')])
def test_a_frame_of_the_wrong_length_faults_its_drive(channel, can_id, length, what):
    with drive_rig(drives_config(channel, on_fault='isolate')) as (bridge, sim):
        with injector(channel) as bus:
            bus.send(can.Message(arbitration_id=can_id, data=bytes(length), is_extended_id=False))
        fb = _settled(bridge, 3)
        j0 = fb.devices[0]
        assert j0.fault.kind == 'bad_frame' and what in j0.fault.detail and j0.bad_frames == 1
        assert not j0.enabled and fb.devices[1].enabled and fb.devices[2].enabled     # isolate: the others go on
        _recover_and_check(bridge, sim, 'j0')


def test_a_drive_that_refuses_to_enable_faults_after_the_enable_timeout(channel):
    config = drives_config(channel)
    options = {'j1': SimDriveOptions(refuse_enable=True)}
    with drive_rig(config, options=options, activate=False) as (bridge, sim):
        statuses = bridge.activate()
        j1 = statuses[1]
        assert j1.fault.kind == 'enable_refused' and j1.state == 'SWITCH ON DISABLED'
        assert j1.fault.cycle >= config.master.cycles(config.master.enable_timeout)
        assert statuses[0].held and statuses[2].held
        sim.set_refuse_enable('j1', False)
        _recover_and_check(bridge, sim, 'j1')


def test_a_drive_that_leaves_operation_by_itself_is_faulted(channel):
    with drive_rig(drives_config(channel, on_fault='isolate')) as (bridge, sim):
        with sim._lock:
            sim.drive('j0').state = 'SWITCH ON DISABLED'      # e.g. its safe-torque-off input opened
        fb = _settled(bridge, 3)
        assert fb.devices[0].fault.kind == 'enable_lost' and fb.devices[1].enabled


# ------------------------------------------------------------------ commands
@pytest.mark.parametrize('mode, bad, limit_word', [('cst', 1.5, 'torque'), ('csv', -60.0, 'velocity'),
                                                   ('csp', 3.5, 'outside'), ('csp', 0.2, 'step')])
def test_a_command_beyond_the_limits_stops_only_that_drive(channel, mode, bad, limit_word):
    with drive_rig(drives_config(channel, mode=mode, on_fault='isolate')) as (bridge, sim):
        fb = _settled(bridge, 2, None)
        good = list(fb.positions) if mode == 'csp' else [0.01, 0.01, 0.01]
        fb = bridge.cycle([bad] + good[1:])
        j0 = fb.devices[0]
        assert j0.fault.kind == 'command_limit' and limit_word in j0.fault.detail
        assert fb.devices[1].enabled and fb.devices[2].enabled
        fb = _settled(bridge, 3, [0.0] + good[1:] if mode != 'csp' else good)
        _assert_stopped(fb, sim, {'j0'})
        assert sim.drive('j0').targets[0x6071] == 0 or mode != 'cst'


def test_a_non_finite_or_short_command_is_refused_and_changes_nothing(channel):
    with drive_rig(drives_config(channel)) as (bridge, sim):
        bridge.cycle([0.02, 0.0, 0.0])
        for bad in ([np.nan, 0.0, 0.0], [0.0, np.inf, 0.0], [0.0, 0.0], 'abc'):
            with pytest.raises(CommandError):
                bridge.write_commands(bad)
        fb = bridge.cycle()
        assert all(s.fault is None and s.enabled for s in fb.devices)
        assert sim.drive('j0').targets[0x6071] == round(0.02 / 0.086e-3)      # the last good command is kept


def test_write_safe_zeros_the_torque(channel):
    with drive_rig(drives_config(channel)) as (bridge, sim):
        bridge.cycle([0.02, 0.02, 0.02])
        bridge.write_safe()
        bridge.cycle()
        assert [d.targets[0x6071] for d in sim.drives] == [0, 0, 0]


# ------------------------------------------------------------------ recovery and lifecycle
def test_recover_of_an_unknown_device_names_it(channel):
    with drive_rig(drives_config(channel, n=1)) as (bridge, sim):
        with pytest.raises(ConfigError) as info:
            bridge.recover('elbow')
        assert info.value.field == 'name'


def test_a_recovered_drive_stays_held_while_another_is_faulted(channel):
    with drive_rig(drives_config(channel)) as (bridge, sim):
        sim.inject_fault('j0')
        sim.inject_fault('j1')
        _settled(bridge, 3)
        bridge.recover('j0')
        fb = _settled(bridge)
        assert fb.devices[0].fault is None and fb.devices[0].held and not fb.devices[0].enabled
        assert fb.devices[1].fault.kind == 'emcy'
        _recover_and_check(bridge, sim, 'j1')


def test_lifecycle_order_is_enforced(channel):
    config = drives_config(channel, n=1)
    bridge = CanBridge(config)
    with pytest.raises(LifecycleError):
        bridge.cycle()
    with pytest.raises(LifecycleError):
        bridge.activate()
    with drive_rig(config) as (bridge, sim):
        with pytest.raises(LifecycleError):
            bridge.configure()
        with pytest.raises(LifecycleError):
            bridge.cleanup()
        bridge.deactivate()
        bridge.cleanup()
        assert bridge.state == 'unconfigured'
        bridge.configure()
        statuses = bridge.activate()
        assert statuses[0].enabled
