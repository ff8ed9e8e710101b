"""robust_control_ros.can.device_host: the simulated devices and plant of a scenario as another bus member.

In-process: a DeviceHost and a CanBridge on a udp_multicast group of the test's own, as the sim_drives and
can_bridge processes meet on the bus; plus the scenario's ``can.simulate: process`` section."""
import random

import numpy as np
import pytest

from robust_control_ros.can.bridge import CanBridge
from robust_control_ros.can.config import scenario_bus_config
from robust_control_ros.can.device_host import DeviceHost, PlantRecorder
from robust_control_ros.errors import ConfigError
from robust_control_ros.scenario import load_scenario

EPOCH_NS = 1_766_581_234_567_000_000


@pytest.fixture
def group():
    rng = random.SystemRandom()
    return f'239.{rng.randint(1, 254)}.{rng.randint(1, 254)}.{rng.randint(1, 254)}'


def _values(group):
    scenario = load_scenario('ra_pkm_s1_can_udp', {'can': {'bus': {'channel': group}}})
    values = dict(scenario.node_parameters()['sim_drives'])
    values.update({'sim.feedback_timeout': 0.5, 'sim.watchdog_min': 2.0})
    return values


def test_the_recorder_stamps_the_rows_by_bus_time_from_the_time_frame():
    from robust_control_ros.can.bus import time_frame
    recorder = PlantRecorder(period=0.004)
    recorder.sampled(0.0)
    recorder.add((0.0, [0.0, 1.0]))                     # before any TIME frame: no bus time, not published
    recorder.on_time(0x100, time_frame(EPOCH_NS), 0.0)
    for k in range(3):
        recorder.sampled(k * 0.004)
        recorder.add((k * 0.004, [k * 0.004, 2.0]))
    rows = recorder.take_stamped()
    assert [round((row[0] * 1e9 - EPOCH_NS) / 4e6) for row in rows] == [1, 2, 3]      # SYNC 1, 2, 3 after E
    assert [row[1] for row in rows] == [0.0, 0.004, 0.008]
    assert recorder.take_stamped() == []


def test_the_host_and_the_bridge_stamp_each_sync_alike_and_see_no_foreign_frames(group):
    """Bridge and host on one udp_multicast group: the bridge configures the host's drives over SDO and runs
    SYNCs; no frame of either comes back to it as foreign (the echoes are dropped), and every plant row the
    host stamps carries E + k T of the SYNC whose feedback the bridge got, at plant time (k - 1 - k_reset) T."""
    values = _values(group)
    with DeviceHost(values) as host:
        period = host.period
        bridge = CanBridge(scenario_bus_config(values, period))
        bridge.configure(epoch_ns=EPOCH_NS + 123_456, wait=20.0)
        try:
            assert bridge.epoch_ns == EPOCH_NS
            bridge.activate()
            host.take_rows()
            assert 'end-effector back to x0' in host.reset()
            stamps = {}
            for _ in range(20):
                feedback = bridge.cycle(np.zeros(3))
                assert feedback.complete
                # the stamp as the controller's row carries it (s, from the ns of the joint_states stamp)
                stamps[feedback.cycle] = (EPOCH_NS + feedback.cycle * int(round(period * 1e9))) * 1e-9
            bus = bridge.bus_status()
            assert bus.foreign_frames == 0 and bus.error_frames == 0
            assert all(s.fault is None and s.state == 'OPERATION ENABLED' for s in bridge.status())
        finally:
            bridge.shutdown()
        rows = host.take_rows()
    by_stamp = {row[0]: row for row in rows}
    assert set(stamps.values()) <= set(by_stamp)
    first = min(stamps)
    for cycle, stamp in stamps.items():
        assert by_stamp[stamp][1] == pytest.approx((cycle - first) * period, abs=1e-9)    # t restarts at the reset
    assert len(host.labels) == len(rows[0])


def test_a_host_refuses_a_model_without_simulated_devices(group):
    values = dict(_values(group), **{'plant.model': 'pmsm'})
    with pytest.raises(ConfigError) as info:
        DeviceHost(values, start=False)
    assert info.value.field == 'plant.model'


def test_simulate_process_puts_sim_drives_last_and_makes_it_the_plant_node():
    """Last: the runner stops the nodes in order, so the bridge stops the drives before they leave the bus."""
    scenario = load_scenario('ra_pkm_s1_can_udp')
    assert scenario.nodes == ('can_bridge', 'ra_pkm_controller', 'sim_drives')
    assert scenario.plant_node == 'sim_drives' and scenario.outside_loop_nodes == ('sim_drives',)
    params = scenario.node_parameters()
    assert params['can_bridge']['can.simulate'] is False and params['can_bridge']['can.devices'] == 'process'
    assert params['sim_drives']['can.bus.interface'] == 'udp_multicast'
    assert params['can_bridge']['can.stamps'] == 'bus'
    in_process = load_scenario('ra_pkm_s1_can')
    assert in_process.plant_node == 'can_bridge' and in_process.outside_loop_nodes == ()
    assert in_process.node_parameters()['can_bridge']['can.devices'] == 'bridge'


@pytest.mark.parametrize('can_section, field', [
    ({'simulate': 'elsewhere'}, 'can.simulate'),
    ({'simulate': 'process', 'bus': {'interface': 'virtual'}}, 'can.bus.interface'),
    ({'bus': {'interface': 'udp_multicast', 'channel': 'ra_pkm'}}, 'can.bus.channel'),
    ({'bus': {'bitrate': 500000}}, 'can.bus.bitrate'),
    ({'simulate': 'process', 'stamps': 'plant'}, 'can.stamps'),
])
def test_bad_can_keys_name_the_field(can_section, field):
    with pytest.raises(ConfigError) as info:
        load_scenario('ra_pkm_s1_can_udp', {'can': can_section})
    assert info.value.field == field
    assert '\n' not in str(info.value)
