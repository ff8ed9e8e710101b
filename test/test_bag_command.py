"""``robust-control bag info|repair`` and reading damaged bags, without ROS.

The bags are written by :class:`robust_control_ros.bags.BagWriter`, the writer of the recorder, with a chunk
closed every few messages as the recorder's ``chunk_flush_period_s`` does, and then damaged the ways a killed
recording or a careless user leaves them: cut at several points, metadata.yaml deleted or invalid, a zero-byte
or random file.  Every command gives one line naming the bag and the fault (exit 2) or a repaired bag with the
recovered counts; never a traceback, never partial output, and the damaged original stays as it was.
"""
import os
import random
import re
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from robust_control_ros.bags import (
    BagError, BagRecoveredWarning, BagWriter, McapScan, bag_topics, inspect_bag, read_bag, repair_bag, ros_distro)
from robust_control_ros.cli import main as cli_main

A, B = '/t/array', '/t/joints'
N = 120           # messages per topic
PER_CHUNK = 20    # messages per chunk (both topics)
T0 = 1_766_000_000_000_000_000
PERIOD = 10_000_000   # 100 Hz


def _qos(reliability):
    infinite = QosTime(9223372036, 854775807)
    return Qos(QosHistory.UNKNOWN, 0, reliability, QosDurability.VOLATILE, infinite, infinite,
               QosLiveliness.AUTOMATIC, infinite, False)


def _write_bag(path, n=N):
    """A bag like the recorder's: two topics at 100 Hz, a chunk closed every PER_CHUNK messages."""
    store = get_typestore(Stores.ROS2_KILTED)
    Array = store.types['std_msgs/msg/Float64MultiArray']
    Layout = store.types['std_msgs/msg/MultiArrayLayout']
    Joint = store.types['sensor_msgs/msg/JointState']
    Header = store.types['std_msgs/msg/Header']
    Stamp = store.types['builtin_interfaces/msg/Time']
    with BagWriter(path) as writer:
        ca = writer.add_connection(A, Array.__msgtype__, typestore=store,
                                   offered_qos_profiles=[_qos(QosReliability.RELIABLE)])
        cb = writer.add_connection(B, Joint.__msgtype__, typestore=store,
                                   offered_qos_profiles=[_qos(QosReliability.BEST_EFFORT)])
        written = 0
        for i in range(n):
            t = T0 + i * PERIOD
            a = Array(layout=Layout(dim=[], data_offset=0), data=np.array([float(i), -float(i)]))
            writer.write(ca, t, store.serialize_cdr(a, Array.__msgtype__))
            j = Joint(header=Header(stamp=Stamp(sec=i, nanosec=0), frame_id='base'), name=['q'],
                      position=np.array([0.1 * i]), velocity=np.array([]), effort=np.array([]))
            writer.write(cb, t + PERIOD // 2, store.serialize_cdr(j, Joint.__msgtype__))
            written += 2
            if written % PER_CHUNK == 0:
                writer.storage.close_chunk()
    return path


def _raw(path):
    """``{topic: [cdr bytes, ...]}`` in file order, read with rosbags."""
    out = {}
    with Reader(path) as reader:
        for connection, _, raw in reader.messages():
            out.setdefault(connection.topic, []).append(bytes(raw))
    return out


@pytest.fixture(scope='module')
def good_bag(tmp_path_factory):
    return _write_bag(tmp_path_factory.mktemp('good') / 'bag')


def _copy(good_bag, tmp_path, name='bag'):
    target = tmp_path / name
    shutil.copytree(good_bag, target)
    return target


def _mcap(bag):
    return next(bag.glob('*.mcap'))


def _cli(capsys, *argv):
    status = cli_main(list(argv))
    out = capsys.readouterr()
    return status, out.out, out.err


def _snapshot(directory):
    return {p.relative_to(directory): p.read_bytes() for p in sorted(directory.rglob('*')) if p.is_file()}


# -- healthy bags ----------------------------------------------------------------------------------

def test_info_prints_what_ros2_bag_info_prints_with_rates(good_bag, capsys):
    status, out, err = _cli(capsys, 'bag', 'info', str(good_bag))
    assert status == 0, err
    lines = out.splitlines()
    fields = {line.split(':')[0]: line[19:] for line in lines if line and not line.startswith(' ')}
    assert fields['Files'] == 'bag.mcap'
    assert fields['Bag size'].endswith('KiB')
    assert fields['Storage id'] == 'mcap'
    assert fields['ROS Distro'] == ros_distro()
    assert fields['Duration'] == f'{((N - 1) * PERIOD + PERIOD // 2) / 1e9:.3f}s'
    assert fields['Start'].endswith(f'({T0 // 10**9}.000)')
    assert fields['Messages'] == str(2 * N)
    topic_lines = [line[19:] for line in lines if 'Topic: ' in line]
    assert topic_lines == [
        f'Topic: {A} | Type: std_msgs/msg/Float64MultiArray | Count: {N} | Rate: 100.00 Hz | '
        'Serialization Format: cdr',
        f'Topic: {B} | Type: sensor_msgs/msg/JointState | Count: {N} | Rate: 100.00 Hz | '
        'Serialization Format: cdr']


def test_bag_metadata_names_the_ros_distribution(tmp_path, monkeypatch):
    monkeypatch.delenv('ROS_DISTRO', raising=False)
    assert ros_distro() == 'kilted'      # rclpy 9.x of the wheels
    bag = _write_bag(tmp_path / 'kilted', n=3)
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['ros_distro'] == 'kilted'
    scan = McapScan(_mcap(bag))
    list(scan.messages())
    assert scan.fault is None
    assert 'ros_distro: kilted' in scan.metadata['rosbag2']['serialized_metadata']
    with Reader(bag) as reader:
        assert reader.ros_distro == 'kilted'
    monkeypatch.setenv('ROS_DISTRO', 'rolling')
    bag = _write_bag(tmp_path / 'rolling', n=3)
    assert yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information'][
        'ros_distro'] == 'rolling'


def test_info_and_repair_import_no_rclpy(good_bag, tmp_path):
    damaged = _copy(good_bag, tmp_path)
    (damaged / 'metadata.yaml').unlink()
    code = ('import sys\nfrom robust_control_ros.cli import main\n'
            f'assert main(["bag", "info", {str(good_bag)!r}]) == 0\n'
            f'assert main(["bag", "repair", {str(damaged)!r}]) == 0\n'
            'assert not [m for m in sys.modules if m.startswith("rclpy")], "rclpy imported"\n')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert 'Topic information:' in result.stdout and 'recovered 240 messages' in result.stdout


def test_repair_of_a_complete_bag_writes_nothing(good_bag, tmp_path, capsys):
    bag = _copy(good_bag, tmp_path)
    status, out, _ = _cli(capsys, 'bag', 'repair', str(bag))
    assert status == 0 and 'nothing to repair' in out
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bag']


# -- damaged bags ----------------------------------------------------------------------------------

def _cut(at):
    def damage(bag):
        (bag / 'metadata.yaml').unlink()   # as a killed recorder leaves it
        mcap = _mcap(bag)
        data = mcap.read_bytes()
        mcap.write_bytes(data[:at(data)])
    return damage


def _chunk_offsets(data):
    """Byte offsets of the top-level chunk records of an MCAP file."""
    pos, out = 8, []
    while pos + 9 <= len(data):
        if data[pos] == 0x06:
            out.append(pos)
        if data[pos] in (0x0F, 0x02):
            break
        pos += 9 + int.from_bytes(data[pos + 1:pos + 9], 'little')
    return out


def _write(name, content):
    def damage(bag):
        (bag / name).write_bytes(content) if isinstance(content, bytes) else (bag / name).write_text(content)
    return damage


def _replace_mcap(content):
    def damage(bag):
        _mcap(bag).write_bytes(content)
    return damage


DAMAGE = {
    # cut: inside the MCAP header, inside the first chunk, right after it, inside the third, in the summary
    'cut_in_header': (_cut(lambda d: 12), 0),
    'cut_in_first_chunk': (_cut(lambda d: _chunk_offsets(d)[0] + 100), 0),
    'cut_after_first_chunk': (_cut(lambda d: _chunk_offsets(d)[1]), PER_CHUNK // 2),
    'cut_in_third_chunk': (_cut(lambda d: _chunk_offsets(d)[2] + 50), PER_CHUNK),
    'cut_in_summary': (_cut(lambda d: len(d) - 30), N),
    'truncated_with_metadata_kept': (lambda bag: _mcap(bag).write_bytes(
        _mcap(bag).read_bytes()[:_chunk_offsets(_mcap(bag).read_bytes())[3]]), 3 * PER_CHUNK // 2),
    'metadata_deleted': (lambda bag: (bag / 'metadata.yaml').unlink(), N),
    'metadata_not_yaml': (_write('metadata.yaml', 'rosbag2_bagfile_information: {version: [9\n'), N),
    'metadata_not_rosbag2': (_write('metadata.yaml', 'just a string\n'), N),
    'metadata_wrong_structure': (_write('metadata.yaml', 'rosbag2_bagfile_information:\n  version: 9\n'
                                                         '  relative_file_paths: 7\n'), N),
    'zero_bytes': (_replace_mcap(b''), 0),
    'random_bytes': (_replace_mcap(random.Random(1).randbytes(5000)), 0),
    'random_after_magic': (_replace_mcap(b'\x89MCAP0\r\n' + random.Random(2).randbytes(5000)), 0),
}


@pytest.mark.parametrize('case', sorted(DAMAGE))
def test_damaged_bag_commands_name_the_file_and_the_fault(good_bag, tmp_path, capsys, case):
    damage, recoverable = DAMAGE[case]
    bag = _copy(good_bag, tmp_path)
    damage(bag)
    before = _snapshot(bag)
    original = _raw(good_bag)

    status, out, err = _cli(capsys, 'bag', 'info', str(bag))
    assert status == 2 and out == ''
    assert len(err.splitlines()) == 1 and str(bag) in err, err
    assert ('recoverable' if recoverable else 'no complete message') in err

    status, out, err = _cli(capsys, 'bag', 'repair', str(bag))
    if recoverable:
        assert status == 0, err
        repaired = tmp_path / 'bag.repaired'
        assert f'recovered {2 * recoverable} messages on 2 topics into {repaired}' in out
        assert re.search(rf'^  {A} +{recoverable}$', out, re.M) and re.search(rf'^  {B} +{recoverable}$', out, re.M)
        recovered = _raw(repaired)             # a complete bag rosbags reads as it is
        assert {t: len(v) for t, v in recovered.items()} == {A: recoverable, B: recoverable}
        for topic, messages in recovered.items():
            assert messages == original[topic][:recoverable]   # same bytes, same order: a prefix
        assert inspect_bag(repaired).healthy
        assert yaml.safe_load((repaired / 'metadata.yaml').read_text())[
            'rosbag2_bagfile_information']['message_count'] == 2 * recoverable
    else:
        assert status == 2 and out == ''
        assert len(err.splitlines()) == 1 and str(bag) in err, err
    leftovers = sorted(p.name for p in tmp_path.iterdir())
    assert leftovers == (['bag', 'bag.repaired'] if recoverable else ['bag'])

    out_dir = tmp_path / 'identified'
    status, out, err = _cli(capsys, 'identify', str(bag), '--plant', 'barrier', '--out', str(out_dir))
    assert status == 2
    said = (out + err).strip().splitlines()
    assert len(said) == 1 and str(bag) in said[0], said
    assert not out_dir.exists()
    assert 'Traceback' not in out + err

    if recoverable:
        with pytest.warns(BagRecoveredWarning, match=f'{recoverable * 2} messages on 2 topics'):
            content = read_bag(bag)
        assert [len(content[t]) for t in (A, B)] == [recoverable, recoverable]
        assert [m.data.tolist() for _, m in content[A]] == [[float(i), -float(i)] for i in range(recoverable)]
        with pytest.raises(BagError, match='bag repair'):
            read_bag(bag, recover=False)
    else:
        with pytest.raises(BagError, match='no complete message'):
            read_bag(bag)
    assert _snapshot(bag) == before, 'the damaged original must stay as it was'


def test_repair_in_place_keeps_the_damaged_original_as_backup(good_bag, tmp_path, capsys):
    bag = _copy(good_bag, tmp_path)
    _cut(lambda d: _chunk_offsets(d)[2] + 50)(bag)
    before = _snapshot(bag)
    status, out, err = _cli(capsys, 'bag', 'repair', str(bag), '--in-place')
    assert status == 0, err
    assert f'kept as {tmp_path / "bag.damaged"}' in out
    assert _snapshot(tmp_path / 'bag.damaged') == before
    assert bag_topics(bag) == {A: ('std_msgs/msg/Float64MultiArray', PER_CHUNK),
                               B: ('sensor_msgs/msg/JointState', PER_CHUNK)}
    # a second in-place repair would overwrite the backup: refused, nothing changes
    _cut(lambda d: len(d) - 30)(bag)
    status, _, err = _cli(capsys, 'bag', 'repair', str(bag), '--in-place')
    assert status == 2 and 'bag.damaged' in err and 'exists already' in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bag', 'bag.damaged']


def test_repair_never_overwrites_an_existing_output(good_bag, tmp_path, capsys):
    bag = _copy(good_bag, tmp_path)
    (bag / 'metadata.yaml').unlink()
    taken = tmp_path / 'mine'
    taken.mkdir()
    (taken / 'keep.txt').write_text('user data')
    status, _, err = _cli(capsys, 'bag', 'repair', str(bag), '-o', str(taken))
    assert status == 2 and str(taken) in err and len(err.splitlines()) == 1
    assert [p.name for p in taken.iterdir()] == ['keep.txt']


def test_a_salvaged_bag_is_the_repaired_one(good_bag, tmp_path):
    from robust_control_ros.bags import salvage_bag
    bag = _copy(good_bag, tmp_path)
    _cut(lambda d: len(d) - 30)(bag)
    salvaged = salvage_bag(bag)
    assert salvaged == tmp_path / 'bag_salvaged'
    assert _raw(salvaged) == _raw(good_bag)


@pytest.mark.parametrize('kind', ['missing', 'plain_file', 'empty_dir', 'zero_byte_file', 'db3_only'])
def test_a_path_that_is_not_a_bag_gives_one_line(tmp_path, capsys, kind):
    path = tmp_path / 'thing'
    if kind == 'plain_file':
        path.write_text('not a bag\n')
    elif kind == 'zero_byte_file':
        path.write_bytes(b'')
    elif kind == 'empty_dir':
        path.mkdir()
    elif kind == 'db3_only':
        path.mkdir()
        (path / 'thing_0.db3').write_bytes(b'SQLite format 3\x00')
    for verb in ('info', 'repair', 'play'):
        status, out, err = _cli(capsys, 'bag', verb, str(path))
        assert status == 2 and out == '', (verb, out)
        assert len(err.splitlines()) == 1 and str(path) in err, (verb, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ([] if kind == 'missing' else ['thing'])


def test_play_refuses_a_damaged_bag_or_an_unknown_topic_before_starting_ros(good_bag, tmp_path, capsys):
    bag = _copy(good_bag, tmp_path)
    status, _, err = _cli(capsys, 'bag', 'play', str(bag), '--topics', '/nosuch')
    assert status == 2 and '/nosuch' in err and str(bag) in err
    (bag / 'metadata.yaml').unlink()
    status, _, err = _cli(capsys, 'bag', 'play', str(bag))
    assert status == 2 and 'bag repair' in err and len(err.splitlines()) == 1
    status, _, err = _cli(capsys, 'bag', 'play', str(good_bag), '--rate', '0')
    assert status == 2 and '--rate' in err


def test_reading_a_healthy_bag_warns_about_nothing(good_bag):
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        content = read_bag(good_bag, topics=[B])
    assert list(content) == [B] and len(content[B]) == N
    assert content[B][3][1].header.stamp.sec == 3
    with pytest.raises(KeyError, match='/missing'):
        read_bag(good_bag, topics=['/missing'])


def test_record_needs_topics_or_all(capsys, tmp_path):
    status, _, err = _cli(capsys, 'bag', 'record', '-o', str(tmp_path / 'x'))
    assert status == 2 and '-a' in err
    existing = tmp_path / 'existing'
    existing.mkdir()
    status, _, err = _cli(capsys, 'bag', 'record', '-a', '-o', str(existing))
    assert status == 2 and 'exists already' in err
    assert os.listdir(existing) == []


def test_help_texts_name_the_ros2_bag_options(capsys):
    for verb, options in {'info': ['bag_path'], 'repair': ['--in-place', '--output'],
                          'record': ['--all', '--output', '--max-duration', 'topics'],
                          'play': ['--rate', '--topics', '--loop', '--start-offset', '--clock']}.items():
        with pytest.raises(SystemExit) as done:
            cli_main(['bag', verb, '--help'])
        assert done.value.code == 0
        text = capsys.readouterr().out
        for option in options:
            assert option in text, (verb, option)


def test_recovered_channels_keep_their_offered_qos(good_bag, tmp_path):
    bag = _copy(good_bag, tmp_path)
    (bag / 'metadata.yaml').unlink()
    result = repair_bag(bag)
    with Reader(result.path) as reader:
        qos = {c.topic: [q.reliability for q in c.ext.offered_qos_profiles] for c in reader.connections}
    assert qos == {A: [QosReliability.RELIABLE], B: [QosReliability.BEST_EFFORT]}
    assert Path(result.path).name == 'bag.repaired'
