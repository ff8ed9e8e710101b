"""Achieved topic rates of a bag (robust_control_ros.topic_rates), without ROS, and the doc's "Measured rates".

The bags are written by the recorder's writer (:class:`robust_control_ros.bags.BagWriter`) with known message
counts, batch sizes (docs/interfaces.md, "Batched samples"), sample stamps and receive times, so each figure
follows from how the bag was built.
"""
import importlib
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from robust_control_ros.bags import BagError, BagRecoveredWarning, BagWriter
from robust_control_ros.rates_bench import RATE_RUNS, format_topic_rates
from robust_control_ros.records import SAMPLES_LABEL
from robust_control_ros.scenario import load_scenario
from robust_control_ros.topic_rates import format_rates, main, message_samples, topic_rates

DOC = Path(__file__).resolve().parents[1] / 'docs' / 'interfaces.md'
STORE = get_typestore(Stores.ROS2_KILTED)
Array = STORE.types['std_msgs/msg/Float64MultiArray']
Layout = STORE.types['std_msgs/msg/MultiArrayLayout']
Dim = STORE.types['std_msgs/msg/MultiArrayDimension']
Joint = STORE.types['sensor_msgs/msg/JointState']
Header = STORE.types['std_msgs/msg/Header']
Stamp = STORE.types['builtin_interfaces/msg/Time']

T0 = 1_766_000_000_000_000_000    # receive time of the first message, ns
PLANT0 = 1_766_000_000.0          # plant time of the first sample, s
NS = 1_000_000_000


def _array(labels, rows):
    """A labelled Float64MultiArray: one sample as in separate execution, or a batch of several."""
    rows = np.atleast_2d(np.asarray(rows, dtype=float))
    n, m = rows.shape
    if n == 1:
        dims = [Dim(label=','.join(labels), size=m, stride=m)]
    else:
        dims = [Dim(label=SAMPLES_LABEL, size=n, stride=n * m), Dim(label=','.join(labels), size=m, stride=m)]
    return Array(layout=Layout(dim=dims, data_offset=0), data=rows.ravel())


def _joints(stamp_s, names, n):
    """A JointState batch of n samples of ``names`` (the names repeated n times), stamped with the first."""
    sec = int(stamp_s)
    return Joint(header=Header(stamp=Stamp(sec=sec, nanosec=int(round((stamp_s - sec) * NS))), frame_id=''),
                 name=list(names) * n, position=np.arange(n * len(names), dtype=float),
                 velocity=np.array([]), effort=np.array([]))


#: What the bag holds, topic by topic (every figure of the tests follows from these numbers).
COMMANDS = dict(topic='/s/commands', count=50, every_ns=10_000_000, gap_after=20, gap_ns=35_000_000)
STATE = dict(topic='/s/controller_state', count=30, batch=10, tau=1e-3, every_ns=20_000_000)   # slower than plant
JOINTS = dict(topic='/s/joint_states', count=40, batch=8, names=('a', 'b', 'c'), tau=1.25e-4, every_ns=10_000_000)
PLANT = dict(topic='/s/plant_state', count=60, tau=0.01, missing=(17, 18, 40), every_ns=10_000_000)
FEATURES = dict(topic='/s/camera_features', count=25, tau=0.02, every_ns=20_000_000)
UNSTAMPED = dict(topic='/s/unstamped_joints', count=12, every_ns=50_000_000)
SINGLE = dict(topic='/s/once', count=1)
TAIL = dict(topic='/s/with_tail', count=41, every_ns=10_000_000, tail_ns=3_000_000_000)   # last one 3 s late


def _write(path, *, chunk_every=None):
    with BagWriter(path) as writer:
        def connection(topic, msgtype):
            return writer.add_connection(topic, msgtype, typestore=STORE)

        def put(conn, t_ns, msg):
            writer.write(conn, t_ns, STORE.serialize_cdr(msg, type(msg).__msgtype__))
            if chunk_every and put.count % chunk_every == chunk_every - 1:
                writer.storage.close_chunk()
            put.count += 1
        put.count = 0

        c = connection(COMMANDS['topic'], Array.__msgtype__)
        for k in range(COMMANDS['count']):
            late = COMMANDS['gap_ns'] - COMMANDS['every_ns'] if k > COMMANDS['gap_after'] else 0
            put(c, T0 + k * COMMANDS['every_ns'] + late, _array(['delta'], [[0.5]]))
        c = connection(STATE['topic'], Array.__msgtype__)
        for k in range(STATE['count']):
            first = k * STATE['batch']
            rows = [[PLANT0 + (first + i) * STATE['tau'], float(i)] for i in range(STATE['batch'])]
            put(c, T0 + k * STATE['every_ns'], _array(['stamp', 'x'], rows))
        c = connection(JOINTS['topic'], Joint.__msgtype__)
        for k in range(JOINTS['count']):
            stamp = PLANT0 + k * JOINTS['batch'] * JOINTS['tau']
            put(c, T0 + k * JOINTS['every_ns'], _joints(stamp, JOINTS['names'], JOINTS['batch']))
        c = connection(PLANT['topic'], Array.__msgtype__)
        for k in range(PLANT['count']):
            if k in PLANT['missing']:
                continue
            put(c, T0 + k * PLANT['every_ns'], _array(['stamp', 't', 'x'], [[PLANT0 + k * PLANT['tau'], k, 0.0]]))
        c = connection(FEATURES['topic'], Array.__msgtype__)
        for k in range(FEATURES['count']):
            stamp = int(PLANT0 * NS) + int(round(k * FEATURES['tau'] * NS))
            put(c, T0 + k * FEATURES['every_ns'],
                _array(['stamp_sec', 'stamp_nanosec', 'u'], [[stamp // NS, stamp % NS, 1.0]]))
        c = connection(UNSTAMPED['topic'], Joint.__msgtype__)
        for k in range(UNSTAMPED['count']):
            put(c, T0 + k * UNSTAMPED['every_ns'], _joints(0.0, ('q',), 1))
        c = connection(SINGLE['topic'], Array.__msgtype__)
        put(c, T0, _array(['a', 'b'], [[1.0, 2.0]]))
        c = connection(TAIL['topic'], Array.__msgtype__)
        for k in range(TAIL['count']):
            late = TAIL['tail_ns'] if k == TAIL['count'] - 1 else 0
            put(c, T0 + k * TAIL['every_ns'] + late, _array(['stamp', 'v'], [[PLANT0 + k * 0.01, 0.0], [0.0, 0.0]]))
    return path


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    return _write(tmp_path_factory.mktemp('rates') / 'bag')


@pytest.fixture(scope='module')
def rates(bag):
    return topic_rates(bag)


# -- the figures -------------------------------------------------------------------------------------------

def test_every_topic_is_measured(rates):
    assert set(rates.topics) == {d['topic'] for d in (COMMANDS, STATE, JOINTS, PLANT, FEATURES, UNSTAMPED, SINGLE,
                                                      TAIL)}


def test_steady_rates_leave_out_a_shutdown_tail(rates):
    r = rates.topics[TAIL['topic']]
    span_s = ((TAIL['count'] - 1) * TAIL['every_ns'] + TAIL['tail_ns']) / NS
    assert r.messages_per_s == pytest.approx((TAIL['count'] - 1) / span_s)
    assert r.max_gap_s == pytest.approx((TAIL['every_ns'] + TAIL['tail_ns']) / NS)
    assert r.steady_messages_per_s == pytest.approx(NS / TAIL['every_ns'])
    assert r.steady_max_gap_s == pytest.approx(TAIL['every_ns'] / NS)
    assert r.steady_samples_per_s == pytest.approx(2 * NS / TAIL['every_ns'])     # two rows a message
    assert r.samples_per_message == (2, 2)
    assert r.stamp_rate_hz == pytest.approx(100.0, rel=1e-5)   # the rows stamped 0 (no stamp) are not counted


def test_steady_rates_equal_the_whole_span_rates_for_a_regular_stream(rates):
    r = rates.topics[STATE['topic']]
    assert r.steady_messages_per_s == pytest.approx(r.messages_per_s)
    assert r.steady_samples_per_s == pytest.approx(r.samples_per_s)


def test_single_samples_messages_rate_and_largest_gap(rates):
    r = rates.topics[COMMANDS['topic']]
    span_ns = (COMMANDS['count'] - 1) * COMMANDS['every_ns'] + COMMANDS['gap_ns'] - COMMANDS['every_ns']
    assert r.messages == r.samples == COMMANDS['count']
    assert r.samples_per_message == (1, 1)
    assert r.span_s == pytest.approx(span_ns / NS)
    assert r.messages_per_s == pytest.approx((COMMANDS['count'] - 1) * NS / span_ns)
    assert r.samples_per_s == pytest.approx(r.messages_per_s)
    assert r.max_gap_s == pytest.approx(COMMANDS['gap_ns'] / NS)
    assert r.max_gap_after_s == pytest.approx(COMMANDS['gap_after'] * COMMANDS['every_ns'] / NS)
    assert r.steady_max_gap_s == pytest.approx(COMMANDS['gap_ns'] / NS)      # a stall inside the run stays in
    assert r.stamp_rate_hz is None and r.stamp_span_s is None     # a [delta] command carries no stamp


def test_batched_array_samples_and_stamp_rate(rates):
    r = rates.topics[STATE['topic']]
    span_s = (STATE['count'] - 1) * STATE['every_ns'] / NS
    assert r.messages == STATE['count']
    assert r.samples == STATE['count'] * STATE['batch']
    assert r.samples_per_message == (STATE['batch'], STATE['batch'])
    assert r.messages_per_s == pytest.approx((STATE['count'] - 1) / span_s)
    assert r.samples_per_s == pytest.approx((STATE['count'] - 1) * STATE['batch'] / span_s)
    # the plant-time stamps are tau apart whatever the receive times did
    assert r.stamp_rate_hz == pytest.approx(1.0 / STATE['tau'], rel=1e-5)
    assert r.stamp_span_s == pytest.approx((STATE['count'] * STATE['batch'] - 1) * STATE['tau'], rel=1e-5)
    assert r.samples_per_s < r.stamp_rate_hz                          # delivered slower than plant time


def test_batched_joint_states_are_counted_by_joint_sets(rates):
    r = rates.topics[JOINTS['topic']]
    assert r.messages == JOINTS['count']
    assert r.samples == JOINTS['count'] * JOINTS['batch']
    assert r.samples_per_message == (JOINTS['batch'], JOINTS['batch'])
    span_s = (JOINTS['count'] - 1) * JOINTS['every_ns'] / NS
    assert r.samples_per_s == pytest.approx((JOINTS['count'] - 1) * JOINTS['batch'] / span_s)
    # header stamps of the first samples only: the rate follows without knowing the period
    assert r.stamp_rate_hz == pytest.approx(1.0 / JOINTS['tau'], rel=1e-5)
    assert r.stamp_span_s == pytest.approx((JOINTS['count'] - 1) * JOINTS['batch'] * JOINTS['tau'], rel=1e-5)


def test_missing_samples_lower_the_stamp_rate(rates):
    r = rates.topics[PLANT['topic']]
    present = PLANT['count'] - len(PLANT['missing'])
    assert r.messages == r.samples == present
    assert r.stamp_span_s == pytest.approx((PLANT['count'] - 1) * PLANT['tau'], rel=1e-5)
    assert r.stamp_rate_hz == pytest.approx((present - 1) / ((PLANT['count'] - 1) * PLANT['tau']), rel=1e-5)
    assert r.max_gap_s == pytest.approx((19 - 16) * PLANT['every_ns'] / NS)   # 17 and 18 lost: 16 -> 19


def test_second_and_nanosecond_stamp_entries(rates):
    r = rates.topics[FEATURES['topic']]
    assert r.samples == FEATURES['count']
    assert r.stamp_rate_hz == pytest.approx(1.0 / FEATURES['tau'], rel=1e-5)


def test_zero_header_stamps_give_no_stamp_rate(rates):
    r = rates.topics[UNSTAMPED['topic']]
    assert r.samples == UNSTAMPED['count']
    assert r.messages_per_s == pytest.approx(NS / UNSTAMPED['every_ns'])
    assert r.stamp_rate_hz is None


def test_one_message_has_counts_but_no_rates(rates):
    r = rates.topics[SINGLE['topic']]
    assert (r.messages, r.samples) == (1, 1)
    assert r.messages_per_s is None and r.samples_per_s is None and r.max_gap_s is None and r.span_s is None


def test_recording_duration_spans_all_topics(rates):
    last = max((COMMANDS['count'] - 1) * COMMANDS['every_ns'] + COMMANDS['gap_ns'] - COMMANDS['every_ns'],
               (STATE['count'] - 1) * STATE['every_ns'], (JOINTS['count'] - 1) * JOINTS['every_ns'],
               (PLANT['count'] - 1) * PLANT['every_ns'], (FEATURES['count'] - 1) * FEATURES['every_ns'],
               (UNSTAMPED['count'] - 1) * UNSTAMPED['every_ns'],
               (TAIL['count'] - 1) * TAIL['every_ns'] + TAIL['tail_ns'])
    assert rates.duration_s == pytest.approx(last / NS)


def test_selected_topics_only(bag):
    picked = topic_rates(bag, topics=[STATE['topic']])
    assert list(picked.topics) == [STATE['topic']]
    with pytest.raises(KeyError, match='/s/none'):
        topic_rates(bag, topics=['/s/none'])


def test_message_samples_of_one_sample_and_a_batch():
    count, stamps = message_samples(_array(['stamp', 'v'], [[3.5, 1.0]]))
    assert count == 1 and list(stamps) == [3_500_000_000]
    count, stamps = message_samples(_array(['stamp', 'v'], [[1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]))
    assert count == 3 and list(stamps) == [NS, 2 * NS, 3 * NS]
    count, stamps = message_samples(_joints(7.25, ('x', 'y'), 4))
    assert count == 4 and list(stamps) == [7_250_000_000]
    # one sample whose joint list repeats a name (not a whole repetition) is one sample
    odd = Joint(header=Header(stamp=Stamp(sec=1, nanosec=0), frame_id=''), name=['a', 'b', 'a'],
                position=np.zeros(3), velocity=np.array([]), effort=np.array([]))
    assert message_samples(odd)[0] == 1


def test_table_and_json_of_a_bag(bag, capsys):
    text = format_rates(topic_rates(bag))
    assert all(name in text for name in (COMMANDS['topic'], STATE['topic'], JOINTS['topic']))
    assert main([str(bag), '--json']) == 0
    out = capsys.readouterr().out
    assert f'"{STATE["topic"]}"' in out and '"stamp_rate_hz"' in out


def test_bench_table_prints_each_run():
    results = {'x/separate': {'nominal_hz': 100.0, 'passed': True, 'error': None, 'realtime_factor': 0.5,
                              'bag_duration_s': 2.0, 'topics': {'/x/a': {
                                  'messages_per_s': 50.0, 'samples_per_s': 500.0, 'samples_per_message': [10, 10],
                                  'steady_messages_per_s': 60.0, 'steady_samples_per_s': 600.0,
                                  'stamp_rate_hz': 1000.0, 'max_gap_s': 0.03, 'steady_max_gap_s': 0.02}}}}
    text = format_topic_rates(results)
    assert 'x/separate: nominal 100 Hz, PASS, rtf 0.500' in text
    assert re.search(r'/x/a\s+50\.0\s+60\.0\s+500\.0\s+600\.0\s+10\s+1000\.0\s+30\.0\s+20\.0', text)


# -- bad input ---------------------------------------------------------------------------------------------

def _one_line_naming(exc, path):
    text = str(exc)
    assert '\n' not in text and str(path) in text
    return text


def test_not_a_bag_is_one_line_naming_it(tmp_path, capsys):
    junk = tmp_path / 'notes.txt'
    junk.write_text('not a bag\n')
    with pytest.raises(BagError) as caught:
        topic_rates(junk)
    _one_line_naming(caught.value, junk)
    empty = tmp_path / 'empty_dir'
    empty.mkdir()
    with pytest.raises(BagError) as caught:
        topic_rates(empty)
    _one_line_naming(caught.value, empty)
    assert main([str(junk)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(junk) in err[0]


def test_missing_path_is_one_line(tmp_path):
    with pytest.raises(BagError) as caught:
        topic_rates(tmp_path / 'nowhere')
    _one_line_naming(caught.value, tmp_path / 'nowhere')


@pytest.fixture
def damaged_bag(tmp_path):
    """A killed recording: the MCAP file cut inside its last chunk, no metadata.yaml."""
    path = _write(tmp_path / 'killed', chunk_every=20)
    (path / 'metadata.yaml').unlink()
    mcap = next(path.glob('*.mcap'))
    data = mcap.read_bytes()
    mcap.write_bytes(data[:int(len(data) * 0.6)])
    return path


def test_damaged_bag_is_refused_with_the_repair_command(damaged_bag, capsys):
    with pytest.raises(BagError) as caught:
        topic_rates(damaged_bag)
    assert 'bag repair' in _one_line_naming(caught.value, damaged_bag)
    assert main([str(damaged_bag)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(damaged_bag) in err[0]


def test_damaged_bag_with_recover_measures_the_complete_chunks(damaged_bag):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        rates = topic_rates(damaged_bag, recover=True)
    assert any(issubclass(w.category, BagRecoveredWarning) for w in caught)
    total = sum(r.messages for r in rates.topics.values())
    full = (COMMANDS['count'] + STATE['count'] + JOINTS['count'] + PLANT['count'] - len(PLANT['missing'])
            + FEATURES['count'] + UNSTAMPED['count'] + SINGLE['count'] + TAIL['count'])
    assert 0 < total < full
    for r in rates.topics.values():
        assert r.samples >= r.messages


# -- docs/interfaces.md, "Measured rates" ------------------------------------------------------------------

def _measured_section():
    text = DOC.read_text()
    match = re.search(r'^## Measured rates\n(.*?)(?=^## |\Z)', text, flags=re.MULTILINE | re.DOTALL)
    assert match, 'docs/interfaces.md has no "## Measured rates" section'
    return match.group(1)


def _system_parts(section):
    """``{heading: text}`` of the section's ``###`` subsections."""
    parts = re.split(r'^### (.*)$', section, flags=re.MULTILINE)
    return {parts[i].strip(): parts[i + 1] for i in range(1, len(parts) - 1, 2)}


def _tables(text):
    """Each markdown table of ``text`` as (header cells, rows of cells)."""
    tables, current = [], []
    for line in text.splitlines() + ['']:
        if line.startswith('|'):
            current.append([cell.strip() for cell in line.strip().strip('|').split('|')])
        elif current:
            tables.append((current[0], [row for row in current[2:]]))
            current = []
    return tables


def _number(cell):
    return re.match(r'[≈~]?\s*[0-9]', cell.strip()) is not None


MEASURED_SYSTEMS = sorted({(load_scenario(name).system, load_scenario(name).namespace) for name, _, _ in RATE_RUNS})


@pytest.mark.parametrize('system,namespace', MEASURED_SYSTEMS, ids=[s for s, _ in MEASURED_SYSTEMS])
def test_doc_lists_every_recorded_topic_in_both_modes(system, namespace):
    parts = {h: t for h, t in _system_parts(_measured_section()).items() if f'`{namespace}`' in h}
    assert parts, f'no "### ... (`{namespace}`)" subsection in "Measured rates"'
    recorded = importlib.import_module(f'robust_control_ros.{system}.runspec').RECORDED_TOPICS
    both = {}
    for text in parts.values():
        for header, rows in _tables(text):
            columns = [c.lower() for c in header]
            separate = [i for i, c in enumerate(columns) if c.startswith('separate')]
            composed = [i for i, c in enumerate(columns) if c.startswith('composed')]
            if not separate or not composed:
                continue
            for row in rows:
                topic = row[0].strip('` ')
                if all(_number(row[i]) for i in separate + composed if i < len(row)) and len(row) == len(header):
                    both[topic] = row
    missing = [t for t in recorded if t not in both]
    assert not missing, f'{system}: "Measured rates" gives no separate and composed figures for {missing}'
