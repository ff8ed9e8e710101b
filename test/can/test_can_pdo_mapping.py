"""PDO mapping at configure time (written over SDO with canopen, read back from the drive's object
dictionary) and scaling round trips through the bus in both directions."""
import math

import numpy as np
import pytest

from can_rig import drive_rig, drives_config
from robust_control_ros.can import objects as od
from robust_control_ros.can.bridge import CanBridge
from robust_control_ros.can.faults import DeviceError
from robust_control_ros.can.sim_drive import RigidJoints, SimulatedDrives
from robust_control_ros.errors import ConfigError
from robust_control_ros.resources import config_path


def _od(drive, index, subindex=0):
    return drive._value(index, subindex)


@pytest.mark.parametrize('mode, target', [('cst', 0x60710010), ('csv', 0x60FF0020), ('csp', 0x607A0020)])
def test_configure_maps_the_pdos_of_the_mode(channel, mode, target):
    with drive_rig(drives_config(channel, n=2, mode=mode), activate=False) as (bridge, sim):
        for i, drive in enumerate(sim.drives):
            n = i + 1
            assert [_od(drive, 0x1600, s) for s in range(3)] == [2, 0x60400010, target]
            assert [_od(drive, 0x1A00, s) for s in range(4)] == [3, 0x60410010, 0x60640020, 0x60770010]
            assert [_od(drive, 0x1A01, s) for s in range(2)] == [1, 0x606C0020]
            assert _od(drive, 0x1400, 1) == 0x200 + n and _od(drive, 0x1400, 2) == 1
            assert _od(drive, 0x1800, 1) == 0x180 + n and _od(drive, 0x1801, 1) == 0x280 + n
            for index in (0x1401, 0x1402, 0x1403, 0x1802, 0x1803):      # every other PDO switched off
                assert _od(drive, index, 1) & od.PDO_INVALID
            assert drive.mode == od.MODES[mode][0]
            assert _od(drive, od.COMMUNICATION_CYCLE_PERIOD) == 1000
            assert _od(drive, od.PRODUCER_HEARTBEAT_TIME) == 10


def test_configure_writes_the_limits_in_drive_units(channel):
    config = drives_config(channel, n=1, torque=0.5, velocity=20.0, position=('-1', '2'), counts_per_rev=4096,
                           gear_ratio=4, rated_torque=0.1)
    with drive_rig(config, activate=False) as (bridge, sim):
        d = sim.drives[0]
        s = config.drives[0].scaling
        assert d.max_torque == round(0.5 / (4 * 0.1 / 1000)) == 1250
        assert d.position_limits == (s.position_counts(-1.0), s.position_counts(2.0)) == (-2608, 5215)
        assert d.max_speed_rpm == math.ceil(20.0 * 4 * 60 / (2 * math.pi)) == 764
        assert d.quick_stop_option == 2


def test_a_drive_that_refuses_a_mapping_fails_configure_naming_it(channel, tmp_path):
    eds = config_path('can', 'sim_drive.eds').read_text()
    # the drive's 0x6071 is not PDO-mappable: the RPDO1 mapping write is aborted
    start = eds.index('[6071]')
    eds = eds[:start] + eds[start:].replace('PDOMapping=1', 'PDOMapping=0', 1)
    (tmp_path / 'no_map.eds').write_text(eds)
    config = drives_config(channel, n=1)
    sim = SimulatedDrives(config, start=False)
    from robust_control_ros.can.sim_drive import SimDriveOptions, SimulatedDrive
    sim.drives = (SimulatedDrive(config.drives[0], SimDriveOptions(), eds=tmp_path / 'no_map.eds'),)
    sim._by_name = {'j0': sim.drives[0]}
    sim.start()
    bridge = CanBridge(config)
    try:
        with pytest.raises(DeviceError) as info:
            bridge.configure()
        assert info.value.device == 'j0' and 'RxPDO1' in str(info.value)
        assert bridge.state == 'unconfigured'
    finally:
        sim.stop()


def test_a_rated_torque_other_than_the_drives_is_a_config_error(channel):
    config = drives_config(channel, n=1)
    sim = SimulatedDrives(drives_config(channel, n=1, rated_torque=0.1))
    try:
        with pytest.raises(ConfigError) as info:
            CanBridge(config).configure()
        assert info.value.field == 'can.drives[0].scaling.rated_torque'
    finally:
        sim.stop()


def test_no_drive_on_the_bus_is_a_device_error(channel):
    bridge = CanBridge(drives_config(channel, n=1))
    with pytest.raises(DeviceError) as info:
        bridge.configure()
    assert info.value.device == 'j0' and bridge.state == 'unconfigured'


@pytest.mark.parametrize('unit', ['counts_per_s', 'rpm'])
def test_feedback_is_the_plant_state_quantised_by_the_drive(channel, unit):
    q0, qd0 = [0.3, -1.2, 2.9], [0.7, -3.3, 0.0]
    plant = RigidJoints(1e-3, q0=q0, qd0=qd0)
    config = drives_config(channel, velocity_unit=unit)
    with drive_rig(config, plant=plant, activate=False) as (bridge, sim):
        fb = bridge.cycle()                   # the first SYNC samples the plant at t = 0
        s = config.drives[0].scaling
        for i in range(3):
            assert fb.positions[i] == s.position(s.position_counts(q0[i]))
            assert fb.velocities[i] == s.velocity(s.velocity_units(qd0[i]))
            assert abs(fb.positions[i] - q0[i]) <= 0.5 * s.position_resolution + 1e-15
            assert abs(fb.velocities[i] - qd0[i]) <= 0.5 * s.velocity_resolution + 1e-12
        assert fb.cycle == 1 and fb.t == pytest.approx(0.001) and fb.complete and np.all(fb.fresh)


def test_commanded_torque_reaches_the_plant_quantised_to_one_per_mille(channel):
    config = drives_config(channel)
    plant = RigidJoints(1e-3, n=3)
    with drive_rig(config, plant=plant) as (bridge, sim):
        tau = [0.01234, -0.5, 0.0004]
        s = config.drives[0].scaling
        bridge.cycle(tau)
        fb = bridge.cycle(tau)
        expected = [s.torque(s.torque_units(x)) for x in tau]
        assert [d.applied_torque for d in sim.drives] == pytest.approx(expected, abs=1e-15)
        # the torque actual value reported at the next SYNC is the torque applied over the period before
        assert fb.efforts == pytest.approx(expected, abs=1e-15)
        assert max(abs(a - b) for a, b in zip(expected, tau)) <= 0.5 * s.torque_resolution


def test_an_eds_without_an_object_the_bridge_needs_is_a_config_error(channel, tmp_path):
    eds = config_path('can', 'sim_drive.eds').read_text()
    start = eds.index('[6077]')
    end = eds.index('[607A]')
    (tmp_path / 'no_torque.eds').write_text(eds[:start] + eds[end:])
    config = drives_config(channel, n=1)
    from dataclasses import replace
    config = replace(config, drives=(replace(config.drives[0], eds=tmp_path / 'no_torque.eds'),))
    with pytest.raises(ConfigError) as info:
        CanBridge(config).configure()
    assert info.value.field == 'can.drives[0].eds' and '0x6077' in info.value.reason
