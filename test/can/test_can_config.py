"""Bus configuration files: the examples load, every bad entry is refused naming its field, bus load."""
import copy
import math

import pytest

from robust_control_ros.can.config import bus_config_from_mapping, bus_load, load_bus_config
from robust_control_ros.errors import ConfigError
from robust_control_ros.resources import config_path
from robust_control_ros.scenario import load_scenario
from can_rig import BOARD, bus_mapping, drive_entry

def test_ra_pkm_example_has_three_cst_drives_at_1khz():
    c = load_bus_config('ra_pkm_drives')
    assert c.device_names == ('actuator_1', 'actuator_2', 'actuator_3')
    assert [d.node_id for d in c.drives] == [1, 2, 3]
    assert {d.mode for d in c.drives} == {'cst'}
    assert c.master.period == 0.001 and c.master.period_us == 1000
    assert c.master.on_fault == 'stop_all'
    d = c.drives[0]
    assert d.limits.position_min == pytest.approx(-math.pi) and d.limits.torque == 1.0
    assert d.scaling.rated_torque_mnm == 86 and d.heartbeat.producer_ms == 20
    assert d.eds == config_path('can', 'sim_drive.eds')


def test_barrier_example_is_one_board_at_the_mains_half_wave():
    c = load_bus_config('barrier_board')
    assert c.device_names == ('motor',) and c.drives == ()
    b = c.boards[0]
    assert c.master.period == 0.01
    assert (b.duty_min, b.duty_max, b.torque_constant) == (0.0, 1.0, 0.07)


def test_bus_load_of_three_drives_at_1khz_is_85_percent():
    # SYNC (47) + 3 x (RPDO1 4 B: 79, TPDO1 8 B: 111, TPDO2 4 B: 79) = 854 bits per 1000-bit period
    load = bus_load(load_bus_config('ra_pkm_drives'))
    assert load['bits_per_cycle'] == 47 + 3 * (79 + 111 + 79) == 854
    assert load['nominal'] == pytest.approx(0.854)
    assert load['worst_case'] > 1.0


def test_a_period_the_bus_cannot_carry_is_refused(channel):
    raw = bus_mapping(channel, [drive_entry(i) for i in range(3)], period=0.0005)
    with pytest.raises(ConfigError) as info:
        bus_config_from_mapping(raw)
    assert info.value.field == 'can.master.period'


def _drives(channel):
    return bus_mapping(channel, [drive_entry(0), drive_entry(1)])


@pytest.mark.parametrize('edit, field', [
    (lambda r: r['drives'][1].update(node_id=1), 'can.drives[1].node_id'),
    (lambda r: r['drives'][1].update(name='j0'), 'can.drives[1].name'),
    (lambda r: r['drives'][0].update(node_id=128), 'can.drives[0].node_id'),
    (lambda r: r['drives'][0].update(mode='pp'), 'can.drives[0].mode'),
    (lambda r: r['drives'][0].update(eds='missing.eds'), 'can.drives[0].eds'),
    (lambda r: r['drives'][0].update(colour='red'), 'can.drives[0].colour'),
    (lambda r: r['drives'][0].pop('heartbeat'), 'can.drives[0].heartbeat'),
    (lambda r: r['drives'][0]['scaling'].update(rated_torque=0.0855), 'can.drives[0].scaling.rated_torque'),
    (lambda r: r['drives'][0]['scaling'].update(counts_per_rev=0), 'can.drives[0].scaling.counts_per_rev'),
    (lambda r: r['drives'][0]['scaling'].update(velocity_unit='deg_s'), 'can.drives[0].scaling.velocity_unit'),
    (lambda r: r['drives'][0]['limits'].update(torque=3.0), 'can.drives[0].limits.torque'),     # > 32767 per mille
    (lambda r: r['drives'][0]['limits'].update(position=[1, -1]), 'can.drives[0].limits.position'),
    (lambda r: r['drives'][0]['limits'].update(velocity=-1), 'can.drives[0].limits.velocity'),
    (lambda r: r['drives'][0]['heartbeat'].update(consumer=0.005), 'can.drives[0].heartbeat.consumer'),
    (lambda r: r['drives'][0]['heartbeat'].update(producer=0.0105), 'can.drives[0].heartbeat.producer'),
    (lambda r: r['drives'][0].update(quick_stop_option=9), 'can.drives[0].quick_stop_option'),
    (lambda r: r['master'].update(period=0.0010005), 'can.master.period'),
    (lambda r: r['master'].update(on_fault='ignore'), 'can.master.on_fault'),
    (lambda r: r['master'].update(max_missed_cycles=0), 'can.master.max_missed_cycles'),
    (lambda r: r['bus'].update(bitrate=300000), 'can.bus.bitrate'),
    (lambda r: r['bus'].update(interface='carrier_pigeon'), 'can.bus.interface'),
    (lambda r: r.update(drives=[], boards=[]), 'can.drives'),
])
def test_bad_entries_name_their_field(channel, edit, field):
    raw = _drives(channel)
    edit(raw)
    with pytest.raises(ConfigError) as info:
        bus_config_from_mapping(raw)
    assert info.value.field == field


@pytest.mark.parametrize('edit, field', [
    (lambda b: b.update(feedback_message='NOPE'), 'can.boards[0].feedback_message'),
    (lambda b: b.update(command_message='BARRIER_FB'), 'can.boards[0].command_message'),  # lacks DUTY...
    (lambda b: b.update(dbc='missing.dbc'), 'can.boards[0].dbc'),
    (lambda b: b['limits'].update(duty=[0.5, 0.2]), 'can.boards[0].limits.duty'),
    (lambda b: b['limits'].update(duty=[0, 1.5]), 'can.boards[0].limits.duty[1]'),
    (lambda b: b.update(timeout=0), 'can.boards[0].timeout'),
])
def test_bad_board_entries_name_their_field(channel, edit, field):
    board = copy.deepcopy(BOARD)
    edit(board)
    with pytest.raises(ConfigError) as info:
        bus_config_from_mapping(bus_mapping(channel, boards=[board]))
    assert info.value.field == field


def test_a_board_id_that_collides_with_a_drive_cob_id_is_refused(channel, tmp_path):
    # BARRIER_CMD moved to 0x205 = RPDO1 of node 5
    text = config_path('can', 'barrier_board.dbc').read_text().replace('BO_ 1760 BARRIER_CMD', 'BO_ 517 BARRIER_CMD')
    (tmp_path / 'board.dbc').write_text(text.replace('1760', '517'))
    board = {**copy.deepcopy(BOARD), 'dbc': str(tmp_path / 'board.dbc')}
    raw = bus_mapping(channel, [drive_entry(4)], boards=[board])
    with pytest.raises(ConfigError) as info:
        bus_config_from_mapping(raw)
    assert info.value.field == 'can.boards[0].command_message'


def test_arithmetic_strings_and_mixed_buses_are_accepted(channel):
    raw = bus_mapping(channel, [drive_entry(0, position=('-pi/2', '3*pi/4'))], boards=[BOARD], period='1/500')
    c = bus_config_from_mapping(raw)
    assert c.device_names == ('j0', 'motor')
    assert c.master.period == 0.002
    assert c.drives[0].limits.position_max == pytest.approx(0.75 * math.pi)


def test_missing_file_and_missing_section_name_can(tmp_path):
    with pytest.raises(ConfigError) as info:
        load_bus_config(tmp_path / 'none.yaml')
    assert info.value.field == 'can'
    (tmp_path / 'x.yaml').write_text('other: {}\n')
    with pytest.raises(ConfigError) as info:
        load_bus_config(tmp_path / 'x.yaml')
    assert info.value.field == 'can'


def test_with_master_rechecks_the_values(channel):
    c = bus_config_from_mapping(_drives(channel))
    assert c.with_master(feedback_timeout=0.3).master.feedback_timeout == 0.3
    with pytest.raises(ConfigError) as info:
        c.with_master(on_fault='maybe')
    assert info.value.field == 'master.on_fault'


def test_a_scenarios_can_stamps_default_to_the_devices_clock_and_bad_ones_are_refused():
    """``can.stamps``: plant time for simulated devices, the SYNC instant for real ones; plant time on real
    devices (they run on the wall clock) and unknown values are refused, naming the field."""
    assert load_scenario('barrier_open_can').can['stamps'] == 'plant'
    assert load_scenario('barrier_open_can', {'can': {'simulate': False}}).can['stamps'] == 'sync'
    assert load_scenario('barrier_open_can', {'can': {'stamps': 'sync'}}).can['stamps'] == 'sync'
    with pytest.raises(ConfigError, match=r"can\.stamps.*needs simulated devices"):
        load_scenario('barrier_open_can', {'can': {'simulate': False, 'stamps': 'plant'}})
    with pytest.raises(ConfigError, match=r"can\.stamps.*must be one of plant, sync; got 'wall'"):
        load_scenario('barrier_open_can', {'can': {'stamps': 'wall'}})
