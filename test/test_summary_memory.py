"""A run's summary reads its bag one topic at a time, each Float64MultiArray topic into one float64 array: the
same rows and figures as reading every message object, and a peak memory that grows with the samples it uses
at a small multiple of their size."""
import gc
import math
import tracemalloc

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from robust_control_ros.bags import (BagError, BagRecoveredWarning, BagWriter, RecordedBag, multiarray_from_cdr,
                                     read_bag)
from robust_control_ros.pmsm import topics as pmsm_topics
from robust_control_ros.pmsm.report import log_from_rows
from robust_control_ros.records import (SAMPLES_LABEL, SampleTable, as_table, controller_faults, labelled_rows,
                                        missing_periods, node_loop_statistics, sample_table)
from robust_control_ros.scenario import load_scenario

pytestmark = pytest.mark.slow

STORE = get_typestore(Stores.ROS2_KILTED)
ARRAY = 'std_msgs/msg/Float64MultiArray'
Array = STORE.types[ARRAY]
Layout = STORE.types['std_msgs/msg/MultiArrayLayout']
Dim = STORE.types['std_msgs/msg/MultiArrayDimension']
NS = '/pmsm'
PLANT, CONTROLLER = f'{NS}/plant_state', f'{NS}/controller_state'
TAU = 1.25e-4
STALE = pmsm_topics.FAULT_CODES['stale_measurement']
REJECTED = pmsm_topics.FAULT_CODES['rejected_measurement']


# ------------------------------------------------------------------ a recorded PMSM run, written in the test
def _batch(labels, rows):
    """A Float64MultiArray as the composed loop sends it: ``samples`` × entries (one row: one sample's layout)."""
    rows = np.asarray(rows, dtype=float).reshape(-1, len(labels))
    if len(rows) == 1:
        dims = [Dim(label=','.join(labels), size=len(labels), stride=len(labels))]
    else:
        dims = [Dim(label=SAMPLES_LABEL, size=len(rows), stride=rows.size),
                Dim(label=','.join(labels), size=len(labels), stride=len(labels))]
    return Array(layout=Layout(dim=dims, data_offset=0), data=rows.ravel())


def _run_samples(n, twists):
    """Plant and controller rows of ``n`` periods of 125 µs; with ``twists``: warm-up rows, lost and repeated
    plant rows, faults, NaN estimates."""
    k = np.arange(n)
    t = k * TAU
    stamp = 1000.0 + t
    start = 20 if twists else 0
    plant = np.column_stack([stamp, t, np.sin(t), np.cos(t), 0.01 * k % 3, -0.5 * np.sin(3 * t), np.sin(5 * t),
                             np.cos(5 * t), np.zeros(n), np.zeros(n)])
    active = (k >= start).astype(float)
    t_ref = np.where(active > 0, (k - start) * TAU, np.nan)
    fault = np.zeros(n)
    z3 = np.full(n, np.nan)
    if twists:
        fault[[3, 40, 41, 42, n - 5]] = [STALE, STALE, REJECTED, STALE, 99.0]   # 3: before the start
        z3[n // 2:] = 0.25
    controller = np.column_stack([stamp, t_ref, active, np.sin(t) + 1e-3, np.cos(t), np.sin(t), 1e-3 * np.ones(n),
                                  np.sin(5 * t), np.cos(5 * t), fault, np.cos(t) * 0.9, 0.01 * k % 3,
                                  -0.5 * np.sin(3 * t), np.zeros(n), np.sin(t), np.cos(t), -np.sin(t), z3])
    if twists:
        lost = np.zeros(n, dtype=bool)
        lost[[100, 101, 102, n - 30]] = True
        plant = plant[~lost]
        plant = np.insert(plant, 300, plant[300] + np.r_[0.0, 0.0, 1.0, np.zeros(7)], axis=0)   # repeated stamp
    return plant, controller


def _write_run_bag(path, n, *, batch=80, twists=False, chunk_every=None):
    """A bag like a composed PMSM run's: batched plant_state and controller_state, /diagnostics, joint_states.

    Returns the float64 bytes of the two record streams."""
    plant, controller = _run_samples(n, twists)
    with BagWriter(path) as writer:
        conns = {topic: writer.add_connection(topic, ARRAY, typestore=STORE) for topic in (PLANT, CONTROLLER)}
        diag = writer.add_connection('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', typestore=STORE)
        joints = writer.add_connection(f'{NS}/joint_states', 'sensor_msgs/msg/JointState', typestore=STORE)
        messages = []
        for topic, rows, labels in ((PLANT, plant, pmsm_topics.PLANT_STATE_LABELS),
                                    (CONTROLLER, controller, pmsm_topics.CONTROLLER_STATE_LABELS)):
            sizes = [batch, 1, batch // 2 + 3] if twists else [batch]
            i, j = 0, 0
            while i < len(rows):
                size = sizes[j % len(sizes)]
                chunk = rows[i:i + size]
                log_ns = int(round(chunk[-1, 0] * 1e9)) + 50_000
                messages.append((log_ns, topic, _batch(labels, chunk)))
                i, j = i + size, j + 1
        if twists:   # a message the recorder logged before the one that precedes it
            m = [k for k, item in enumerate(messages) if item[1] == PLANT][5]
            messages[m] = (messages[m - 1][0] - 10, PLANT, messages[m][2])
        Status = STORE.types['diagnostic_msgs/msg/DiagnosticStatus']
        KeyValue = STORE.types['diagnostic_msgs/msg/KeyValue']
        DiagArray = STORE.types['diagnostic_msgs/msg/DiagnosticArray']
        Header = STORE.types['std_msgs/msg/Header']
        Time = STORE.types['builtin_interfaces/msg/Time']
        JointState = STORE.types['sensor_msgs/msg/JointState']
        for s in range(4):
            status = [Status(level=0, name='control_loop: loop', message='ok', hardware_id='',
                             values=[KeyValue(key='loop.period_us', value='125.0'),
                                     KeyValue(key='loop.ticks', value=str(1000 * (s + 1))),
                                     KeyValue(key='loop.wait_policy', value='spin')]),
                      Status(level=0, name='/pmsm/plant_simulator: plant', message='ok', hardware_id='',
                             values=[KeyValue(key='late_commands', value='0'),
                                     KeyValue(key='realtime_factor', value=f'{0.99 + 0.001 * s}')])]
            msg = DiagArray(header=Header(stamp=Time(sec=1000 + s, nanosec=0), frame_id=''), status=status)
            messages.append((int((1000 + s * n * TAU / 4) * 1e9), '/diagnostics', msg))
        for s in range(3):
            msg = JointState(header=Header(stamp=Time(sec=1000, nanosec=s), frame_id=''), name=['rotor'],
                             position=np.array([0.1 * s]), velocity=np.array([0.0]), effort=np.array([0.0]))
            messages.append((int(1000e9) + s, f'{NS}/joint_states', msg))
        connection = dict(conns, **{'/diagnostics': diag, f'{NS}/joint_states': joints})
        for k, (log_ns, topic, msg) in enumerate(messages):
            writer.write(connection[topic], log_ns, STORE.serialize_cdr(msg, msg.__msgtype__))
            if chunk_every and (k + 1) % chunk_every == 0:
                writer.storage.close_chunk()
    return plant.nbytes + controller.nbytes


def _assert_same_rows(table, rows):
    """The table's rows are ``rows``: the same labels in the same order, the same values (NaN where NaN)."""
    assert len(table) == len(rows)
    got = [dict(row) for row in table]
    assert [list(r) for r in got] == [list(r) for r in rows]
    np.testing.assert_array_equal(np.array([list(r.values()) for r in got]),
                                  np.array([list(r.values()) for r in rows]))


# ------------------------------------------------------------------ the rows are those of the messages
@pytest.mark.parametrize('little_endian', [True, False])
def test_a_serialized_multiarray_decodes_to_the_layout_and_data_of_the_message(little_endian):
    cases = [_batch(('stamp', 't', 'x'), [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]),
             _batch(('stamp', 't', 'x'), [[1.0, 2.0, 3.0]]),
             Array(layout=Layout(dim=[], data_offset=0), data=np.array([0.5, -1.5])),
             Array(layout=Layout(dim=[Dim(label='odd', size=1, stride=1)], data_offset=3), data=np.zeros(0)),
             Array(layout=Layout(dim=[Dim(label='ab', size=2, stride=2), Dim(label='', size=0, stride=0)],
                                 data_offset=0), data=np.array([np.nan, np.inf, 1e300]))]
    for msg in cases:
        raw = STORE.serialize_cdr(msg, ARRAY, little_endian=little_endian)
        dims, data = multiarray_from_cdr(raw)
        back = STORE.deserialize_cdr(raw, ARRAY)
        assert dims == [(d.label, int(d.size)) for d in back.layout.dim]
        np.testing.assert_array_equal(data, back.data)
    with pytest.raises(ValueError):
        multiarray_from_cdr(STORE.serialize_cdr(cases[0], ARRAY)[:-8])


def test_a_topic_table_holds_the_labelled_rows_of_its_messages_in_log_time_order(tmp_path):
    _write_run_bag(tmp_path / 'bag', 700, batch=16, twists=True)
    messages = read_bag(tmp_path / 'bag')
    bag = RecordedBag(tmp_path / 'bag')
    assert bag.counts == {topic: len(items) for topic, items in messages.items()}
    for topic in (PLANT, CONTROLLER):
        table = bag.table(topic)
        assert isinstance(table, SampleTable) and table.data.dtype == np.float64
        _assert_same_rows(table, labelled_rows(messages[topic]))
        assert table.message_stamps.tolist() == [stamp for stamp, _ in messages[topic]]
        assert missing_periods(table) == missing_periods(messages[topic])
    stats = node_loop_statistics(bag.messages('/diagnostics'))
    assert stats == node_loop_statistics(messages['/diagnostics'])
    assert stats['control_loop: loop']['loop.ticks'] == 4000.0
    assert list(bag.messages('/nothing')) == [] and len(bag.table('/nothing')) == 0


def test_a_table_reads_as_the_rows_code_written_for_dict_rows_expects():
    rows = [{'stamp': 0.1, 'active': 0.0, 'x': 1.5}, {'stamp': 0.2, 'active': 1.0, 'x': -2.0}]
    table = as_table(rows)
    assert labelled_rows(table) is table and as_table(table) is table
    assert list(table) == rows and table[-1] == rows[-1] and table[1:] == rows[1:]
    assert table[1]['x'] == -2.0 and table[0].get('fault', 0.0) == 0.0 and 'fault' not in table[0]
    assert [k for k in table[0]] == ['stamp', 'active', 'x'] and dict(table[0]) == rows[0]
    np.testing.assert_array_equal(table.column('x'), [1.5, -2.0])
    np.testing.assert_array_equal(table.column('fault', 0.0), [0.0, 0.0])
    with pytest.raises(KeyError):
        table.column('fault')
    with pytest.raises(IndexError):
        table[2]
    assert not SampleTable.empty() and len(SampleTable.empty()) == 0


def test_a_damaged_bag_gives_the_rows_of_its_complete_chunks_as_read_bag_does(tmp_path):
    _write_run_bag(tmp_path / 'bag', 1500, batch=16, twists=True, chunk_every=10)
    mcap = next((tmp_path / 'bag').glob('*.mcap'))
    cut = tmp_path / 'cut'
    cut.mkdir()
    data = mcap.read_bytes()
    (cut / mcap.name).write_bytes(data[:len(data) * 2 // 3])     # no footer, no metadata.yaml: a killed run
    with pytest.warns(BagRecoveredWarning):
        messages = read_bag(cut)
    with pytest.warns(BagRecoveredWarning):
        bag = RecordedBag(cut)
    assert bag.counts == {topic: len(items) for topic, items in messages.items()}
    for topic in (PLANT, CONTROLLER):
        assert 0 < len(bag.table(topic)) < 1500
        _assert_same_rows(bag.table(topic), labelled_rows(messages[topic]))
        assert bag.table(topic).message_stamps.tolist() == [stamp for stamp, _ in messages[topic]]
    assert [s for s, _ in bag.messages('/diagnostics')] == [s for s, _ in messages.get('/diagnostics', [])]
    with pytest.raises(BagError):
        RecordedBag(cut, recover=False)


# ------------------------------------------------------------------ the figures are those of the dict rows
def _dict_join(plant_rows, controller_rows, duration):
    """The PMSM record join row by row over dicts (the summary's join before it read arrays): the log matrix."""
    key = lambda stamp: int(round(float(stamp) * 1e6))  # noqa: E731
    plant = {key(r['stamp']): r for r in plant_rows}
    rows, safe = [], 0
    for c in controller_rows:
        if c.get('active', 0.0) != 1.0 or c['t_ref'] >= duration - 1e-9:
            continue
        p = plant.get(key(c['stamp']))
        if p is None:
            continue
        safe += c.get('fault', 0.0) != 0.0
        rows.append((c['t_ref'], p['theta'], p['omega'], p['i_d'], p['i_q'], c['theta_ref'], p['u_d'], p['u_q'],
                     p['T_l'], c['z0'], c['z1'], c['z2'], c['z3'], c['speed_est'], c['i_d_est'], c['i_q_est'],
                     c['load_torque_est'], p['diverged'], p['t']))
    rows.sort(key=lambda r: r[0])
    return np.array(rows, dtype=float), safe


def _dict_faults(rows, codes):
    """Faults from the first active row on, counted row by row (the count before it read arrays)."""
    by_code = {round(float(code)): name for name, code in codes.items()}
    start = next((i for i, row in enumerate(rows) if row.get('active', 0.0) > 0.5), len(rows))
    seen = {}
    for row in rows[start:]:
        value = row.get('fault', 0.0)
        if math.isfinite(value) and round(value) != 0:
            name = by_code.get(round(value), f'code {round(value)}')
            seen[name] = seen.get(name, 0) + 1
    return seen


def test_the_pmsm_log_and_the_faults_equal_those_of_the_dict_rows(tmp_path):
    _write_run_bag(tmp_path / 'bag', 900, batch=16, twists=True)
    messages = read_bag(tmp_path / 'bag')
    bag = RecordedBag(tmp_path / 'bag')
    plant_rows, controller_rows = labelled_rows(messages[PLANT]), labelled_rows(messages[CONTROLLER])
    duration = 0.1
    log, info = log_from_rows(bag.table(PLANT), bag.table(CONTROLLER), duration=duration)
    a, safe = _dict_join(plant_rows, controller_rows, duration)
    assert info['samples'] == len(a) and info['safe_output_samples'] == safe == 3
    assert 0 < len(a) < len(controller_rows)
    np.testing.assert_array_equal(log.t, a[:, 0])
    np.testing.assert_array_equal(log.theta, a[:, 1])
    np.testing.assert_array_equal(log.u_q, a[:, 7])
    np.testing.assert_array_equal(log.z, a[:, 9:13])
    np.testing.assert_array_equal(log.tl_hat, a[:, 16])
    assert info['load_clock_offset_s'] == float(a[0, 18] - a[0, 0])
    assert log_from_rows(plant_rows, controller_rows, duration=duration)[1] == info   # dict rows still read
    faults = controller_faults(bag.table(CONTROLLER), pmsm_topics.FAULT_CODES)
    assert faults == _dict_faults(controller_rows, pmsm_topics.FAULT_CODES)
    assert faults == {'stale_measurement': 2, 'rejected_measurement': 1, 'code 99': 1}
    assert list(faults) == ['stale_measurement', 'rejected_measurement', 'code 99']   # in the order they occur


class _MessageBag:
    """The message path: every topic read into message objects (read_bag), tables built from them."""

    def __init__(self, path):
        self._messages = read_bag(path)
        self.counts = {topic: len(items) for topic, items in self._messages.items()}

    def __contains__(self, topic):
        return topic in self._messages

    def table(self, topic):
        return sample_table(self._messages.get(topic, []))

    def messages(self, topic):
        return iter(self._messages.get(topic, []))

    def drop(self, topic):
        pass


def test_a_pmsm_summary_equals_the_summary_of_the_message_path(tmp_path):
    from robust_control_ros.ros.bringup import runspec, summarise_run
    scenario = load_scenario('pmsm_s1_8khz', overrides={'duration': 0.2})
    _write_run_bag(tmp_path / 'run' / 'bag', 2000, twists=True)
    summary = summarise_run(scenario, tmp_path / 'run', t_start=0.0)
    base = {'scenario': summary['scenario'], 'messages': _MessageBag(tmp_path / 'run' / 'bag').counts}
    reference = runspec('pmsm').summarise(scenario, tmp_path / 'run', _MessageBag(tmp_path / 'run' / 'bag'),
                                          dict(base, loop_statistics=summary['loop_statistics'],
                                               realtime=summary['realtime']))
    assert summary['samples'] == reference['samples'] and summary['samples']['samples'] > 1000
    assert summary['metrics'] == reference['metrics'] and summary['criteria'] == reference['criteria']
    assert summary['messages'] == base['messages'] and summary['messages'][f'{NS}/joint_states'] == 3
    assert summary['recording'] == missing_periods(read_bag(tmp_path / 'run' / 'bag')[PLANT], 0.0)
    assert summary['recording']['missing'] >= 4 and summary['controller_faults'] == {'stale_measurement': 2}
    assert summary['realtime']['rate_hz'] == 8000.0 and summary['plots']


# ------------------------------------------------------------------ memory: a small multiple of the samples
def _peak(fn):
    gc.collect()
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def _array_summary(path):
    """What the runner's summary of a PMSM run reads and builds, on the arrays of the bag."""
    bag = RecordedBag(path)
    node_loop_statistics(bag.messages('/diagnostics'))
    missing_periods(bag.table(PLANT))
    log_from_rows(bag.table(PLANT), bag.table(CONTROLLER), duration=1e3)
    controller_faults(bag.table(CONTROLLER), pmsm_topics.FAULT_CODES)


def _message_summary(path):
    """The same on message objects and dict rows (the summary before it read arrays)."""
    bag = read_bag(path)
    node_loop_statistics(bag['/diagnostics'])
    plant_rows, controller_rows = labelled_rows(bag[PLANT]), labelled_rows(bag[CONTROLLER])
    _dict_join(plant_rows, controller_rows, 1e3)
    _dict_faults(controller_rows, pmsm_topics.FAULT_CODES)


#: Generous bound of a summary's peak: this many times the float64 size of the samples it reads, plus CONSTANT.
FACTOR = 4.0
CONSTANT = 8e6


def test_the_summary_peak_grows_with_the_samples_at_a_small_multiple_of_their_size(tmp_path):
    n = 20000
    raw = {size: _write_run_bag(tmp_path / f'bag{size}', size) for size in (n, 4 * n)}
    _array_summary(tmp_path / f'bag{n}')      # imports and type definitions once, outside the measurement
    peaks = {size: _peak(lambda: _array_summary(tmp_path / f'bag{size}')) for size in raw}
    for size, peak in peaks.items():
        assert peak <= FACTOR * raw[size] + CONSTANT, (size, peak / 1e6, raw[size] / 1e6)
    # four times the samples: at most four times their size more, whatever the constant
    assert peaks[4 * n] - peaks[n] <= FACTOR * (raw[4 * n] - raw[n])
    # reading message objects and dict rows breaks the same bound: it measures what it claims to
    _message_summary(tmp_path / f'bag{n}')
    old = _peak(lambda: _message_summary(tmp_path / f'bag{4 * n}'))
    assert old > FACTOR * raw[4 * n] + CONSTANT
