"""Reading, writing and repairing the package's rosbag2 bags (MCAP storage) without ROS.

The recorder (:mod:`robust_control_ros.ros.bag`, rclpy) stores full message definitions and type hashes with
every connection, so these readers need no ROS install: the batch ``robust-control identify``, the run summaries,
``robust-control bag info`` and the tests read bags with rosbags alone.

A recording that was never closed (SIGKILL, the OOM killer, two quick Ctrl-Cs of a runner) leaves an MCAP file
without its summary and footer and no ``metadata.yaml``, which no reader accepts.  Everything up to the last
complete chunk is still in the file: :func:`inspect_bag` says what is wrong with a bag and what can be
recovered, :func:`repair_bag` (``robust-control bag repair``) copies the recoverable messages into a new,
complete bag, and :func:`read_bag` reads them directly, with a :class:`BagRecoveredWarning` that says so.
A damaged bag is never modified.

Bags written here say which ROS distribution wrote them (:func:`ros_distro`), as ``ros2 bag record`` does.
"""
import importlib.metadata
import os
import re
import shutil
import struct
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from rosbags.rosbag2 import Reader, ReaderError, StoragePlugin, Writer
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, TypesysError, get_types_from_msg, get_typestore

from robust_control_ros.errors import ConfigError

__all__ = ['TYPESTORE', 'DEFAULT_ROS_DISTRO', 'RCLPY_DISTROS', 'BagError', 'BagRecoveredWarning', 'ros_distro',
           'BagWriter', 'read_bag', 'MULTIARRAY_TYPE', 'multiarray_from_cdr', 'RecordedBag', 'bag_topics',
           'iter_raw_messages', 'bag_typestore', 'TopicState', 'BagState', 'inspect_bag', 'McapChannel', 'McapScan',
           'RepairResult', 'repair_bag', 'salvage_bag']

#: Message definitions come from this rosbags typestore (the ROS distribution of the wheels).
TYPESTORE = Stores.ROS2_KILTED

#: ROS distribution written into a bag's metadata when neither ``ROS_DISTRO`` nor the rclpy version tells.
DEFAULT_ROS_DISTRO = 'kilted'

#: Major version of rclpy -> ROS 2 distribution that ships it.
RCLPY_DISTROS = {3: 'humble', 4: 'iron', 7: 'jazzy', 9: 'kilted'}

_MCAP_MAGIC = b'\x89MCAP0\r\n'
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
_OP_METADATA = 0x0C
_RECORD_NAMES = {0x01: 'header', 0x02: 'footer', 0x03: 'schema', 0x04: 'channel', 0x05: 'message',
                 0x06: 'chunk', 0x07: 'message index', 0x08: 'chunk index', 0x09: 'attachment',
                 0x0A: 'attachment index', 0x0B: 'statistics', 0x0C: 'metadata', 0x0D: 'metadata index',
                 0x0E: 'summary offset', 0x0F: 'data end'}


class BagError(ConfigError):
    """A path is not a readable bag; the message names the path and what is wrong with it.

    Parameters
    ----------
    path : str or pathlib.Path
        The bag directory or file.
    message : str
        The fault, and what can be done about it.
    """

    def __init__(self, path, message):
        self.path = Path(path)
        super().__init__(str(path), message)


class BagRecoveredWarning(UserWarning):
    """A damaged bag was read from its complete chunks; the message says what was recovered."""


# -- the ROS distribution a bag records ----------------------------------------------------------

def ros_distro():
    """Name of the ROS 2 distribution this process runs with, for a bag's metadata.

    Returns
    -------
    str
        ``ROS_DISTRO`` from the environment when set (a sourced ROS install); else the distribution of
        the installed rclpy (the PyPI wheels set no ``ROS_DISTRO``; rclpy 9.x is Kilted, see
        ``RCLPY_DISTROS``); else ``DEFAULT_ROS_DISTRO``.  Read without importing rclpy.
    """
    name = os.environ.get('ROS_DISTRO', '').strip()
    if name:
        return name
    for dist in ('ros-rclpy', 'rclpy'):
        try:
            major = int(importlib.metadata.version(dist).split('.')[0])
        except (importlib.metadata.PackageNotFoundError, ValueError):
            continue
        if major in RCLPY_DISTROS:
            return RCLPY_DISTROS[major]
    return DEFAULT_ROS_DISTRO


def _with_distro(text, distro):
    return re.sub(r'^(\s*ros_distro:) rosbags$', rf'\1 {distro}', text, flags=re.MULTILINE)


class BagWriter(Writer):
    """rosbags' rosbag2 writer (version 9, MCAP storage) that records the real ROS distribution.

    rosbags writes ``ros_distro: rosbags`` into ``metadata.yaml`` and into the MCAP file's metadata
    record; this writes :func:`ros_distro` into both instead.  Everything else is rosbags'
    ``Writer``.

    Parameters
    ----------
    path : str or pathlib.Path
        Bag directory to create; it must not exist.
    """

    def __init__(self, path):
        super().__init__(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.ros_distro = ros_distro()

    def close(self):
        """Write the last chunk, the MCAP summary and footer, and ``metadata.yaml``."""
        storage = self.storage
        if storage is not None:
            close_storage = storage.close
            storage.close = lambda version, metadata: close_storage(
                version, _with_distro(metadata, self.ros_distro))
        super().close()
        text = self.metapath.read_text()
        fixed = _with_distro(text, self.ros_distro)
        if fixed != text:
            tmp = self.metapath.with_suffix('.yaml.tmp')
            tmp.write_text(fixed)
            tmp.replace(self.metapath)


# -- reading -------------------------------------------------------------------------------------

def read_bag(path, topics=None, *, recover=True):
    """Read a rosbag2 bag into deserialized messages, without ROS.

    Parameters
    ----------
    path : str or pathlib.Path
        Bag directory (with ``metadata.yaml``), or its ``.mcap`` file.
    topics : iterable of str, optional
        Topics to read; None reads all.
    recover : bool
        What to do with a damaged bag (no footer, no or invalid ``metadata.yaml``): True reads the
        messages of its complete chunks and warns with a :class:`BagRecoveredWarning` that names the
        fault and the counts; False raises :class:`BagError` with the same facts.

    Returns
    -------
    dict of str to list of (int, object)
        Per topic, ``(log_time_ns, message)`` in log-time order; messages are rosbags
        dataclasses with the fields of the ROS message (numeric arrays as numpy arrays).

    Raises
    ------
    BagError
        ``path`` is no bag, or nothing in it can be recovered, or it is damaged and ``recover`` is False.
    KeyError
        A requested topic is not in the bag (the message lists the topics it holds).

    Notes
    -----
    Types are taken from the definitions stored in the bag; the Kilted typestore is the
    fallback for a bag that carries none.
    """
    state = inspect_bag(path, times=False)
    if not state.healthy:
        _accept_damaged(state, recover)
    wanted = _wanted_topics(state, topics)
    try:
        return _deserialized(state, wanted)
    except ReaderError:  # the index read, a message did not: read what is complete
        state = _damaged_state(state.path, state.files, None)
        _accept_damaged(state, recover)
        return _deserialized(state, _wanted_topics(state, topics))


def _deserialized(state, wanted):
    store = bag_typestore(state)
    out = {topic: [] for topic in sorted(wanted)}
    for topic, msgtype, stamp, raw in iter_raw_messages(state, topics=wanted):
        out[topic].append((stamp, store.deserialize_cdr(raw, msgtype)))
    for messages in out.values():
        messages.sort(key=lambda m: m[0])
    return out


#: Type of the recorded topics that :meth:`RecordedBag.table` reads as sample tables.
MULTIARRAY_TYPE = 'std_msgs/msg/Float64MultiArray'


def multiarray_from_cdr(raw):
    """Layout and numbers of a serialized ``std_msgs/msg/Float64MultiArray``, without building the message.

    Parameters
    ----------
    raw : bytes
        The message as stored in a bag: CDR (XCDR1) with its 4-byte encapsulation header.

    Returns
    -------
    (list of (str, int), numpy.ndarray)
        ``(label, size)`` of each layout dimension, and the data as float64 (a read-only view on ``raw``).

    Raises
    ------
    ValueError
        ``raw`` is not plain little- or big-endian CDR, or ends inside the message.
    """
    if len(raw) < 12 or raw[0] != 0 or raw[1] not in (0, 1):
        raise ValueError('not a plain CDR message')
    order = '<' if raw[1] == 1 else '>'
    u32, u32_pair = struct.Struct(order + 'I'), struct.Struct(order + 'II')
    try:
        ndim, = u32.unpack_from(raw, 4)
        pos, dims = 8, []
        for _ in range(ndim):
            length, = u32.unpack_from(raw, pos)         # the label's bytes and its NUL
            pos += 4
            if length < 1 or pos + length > len(raw):
                raise ValueError('a layout label ends past the message')
            label = bytes(raw[pos:pos + length - 1]).decode()
            pos += length
            pos += -(pos - 4) % 4                          # CDR aligns from the end of the header
            size, _ = u32_pair.unpack_from(raw, pos)      # size, stride
            pos += 8
            dims.append((label, int(size)))
        count, = u32.unpack_from(raw, pos + 4)          # after data_offset
        pos += 8
    except struct.error as exc:
        raise ValueError(f'the layout ends past the message ({exc})') from None
    if count:
        pos += -(pos - 4) % 8
    if pos + 8 * count > len(raw):
        raise ValueError('the data ends past the message')
    return dims, np.frombuffer(raw, dtype=order + 'f8', count=count, offset=pos)


class RecordedBag:
    """A bag read one topic at a time, for a run's summary: counts from its index, tables, streamed messages.

    Unlike :func:`read_bag`, nothing is read until a topic is asked for, and a Float64MultiArray topic is
    decoded straight into one float64 array (:meth:`table`), so a summary holds about the size of the numbers
    it uses, not message objects.

    Parameters
    ----------
    path : str or pathlib.Path
        Bag directory (with ``metadata.yaml``), or its ``.mcap`` file.
    recover : bool
        As in :func:`read_bag`: a damaged bag is read from its complete chunks with a
        :class:`BagRecoveredWarning`, or refused with :class:`BagError`.

    Raises
    ------
    BagError
        As :func:`read_bag`.

    Notes
    -----
    Messages come in log-time order, as :func:`read_bag` gives them.  Tables are kept until :meth:`drop`.
    """

    def __init__(self, path, *, recover=True):
        self.recover = recover
        self.state = inspect_bag(path, times=False)
        if not self.state.healthy:
            _accept_damaged(self.state, recover)
        self._store = None
        self._tables = {}

    @property
    def path(self):
        """pathlib.Path: the bag directory."""
        return self.state.path

    @property
    def counts(self):
        """dict of str to int: messages per topic, topics in name order (recoverable ones when damaged)."""
        return {t.name: t.count for t in self.state.topics}

    def __contains__(self, topic):
        return any(t.name == topic for t in self.state.topics)

    def msgtype(self, topic):
        """The message type of ``topic`` (KeyError if the bag lacks it)."""
        for t in self.state.topics:
            if t.name == topic:
                return t.msgtype
        raise KeyError(topic)

    def table(self, topic):
        """The samples of a Float64MultiArray ``topic`` as a :class:`~robust_control_ros.records.SampleTable`.

        An empty table when the bag lacks the topic.  Kept for the next call until :meth:`drop`.
        """
        from robust_control_ros.records import SampleTable
        if topic in self._tables:
            return self._tables[topic]
        if topic not in self:
            return SampleTable.empty()
        try:
            table = self._read_table(topic)
        except ReaderError:   # the index read, a message did not: read what is complete
            self._fall_back()
            table = self._read_table(topic)
        self._tables[topic] = table
        return table

    def drop(self, topic):
        """Forget the table of ``topic`` (its memory is freed once no one else holds it)."""
        self._tables.pop(topic, None)

    def _read_table(self, topic):
        from robust_control_ros.records import SampleTableBuilder, multiarray_samples
        msgtype = self.msgtype(topic)
        if msgtype != MULTIARRAY_TYPE:
            raise TypeError(f'{topic} carries {msgtype}, not {MULTIARRAY_TYPE}')
        builder = SampleTableBuilder()
        for stamp, raw in self._raw(topic, ordered=False):   # the builder puts the messages in order
            try:
                dims, data = multiarray_from_cdr(raw)
            except ValueError:   # another encoding: the typestore reads it
                msg = self._typestore().deserialize_cdr(raw, msgtype)
                dims, data = [(d.label, int(d.size)) for d in msg.layout.dim], np.asarray(msg.data, dtype=float)
            labels, samples = multiarray_samples(dims, data)
            builder.add(stamp, labels, samples)
        return builder.table()

    def messages(self, topic):
        """Yield ``(log_time_ns, message)`` of ``topic`` in log-time order, deserialized one at a time.

        Nothing when the bag lacks the topic.  Messages are rosbags dataclasses, as in :func:`read_bag`.
        """
        if topic not in self:
            return
        msgtype, done = self.msgtype(topic), 0
        try:
            for stamp, raw in self._raw(topic):
                yield stamp, self._typestore().deserialize_cdr(raw, msgtype)
                done += 1
            return
        except ReaderError:
            self._fall_back()
        for k, (stamp, raw) in enumerate(self._raw(topic)):
            if k >= done:
                yield stamp, self._typestore().deserialize_cdr(raw, msgtype)

    def read(self, topics):
        """``{topic: [(log_time_ns, message), ...]}`` of ``topics`` the bag holds, as :func:`read_bag` gives it."""
        return {topic: list(self.messages(topic)) for topic in sorted(set(topics)) if topic in self}

    def _raw(self, topic, ordered=True):
        """``(log_time_ns, cdr)`` of one topic: in log-time order (a healthy bag's reader merges its chunks by
        time; a damaged bag's file order is sorted, stably), or, with ``ordered`` False, as stored."""
        messages = ((stamp, raw) for _, _, stamp, raw in iter_raw_messages(self.state, topics={topic}))
        if self.state.healthy or not ordered:
            yield from messages
            return
        held = sorted(messages, key=lambda m: m[0])
        held.reverse()
        while held:            # each message is let go of once yielded
            yield held.pop()

    def _typestore(self):
        if self._store is None:
            self._store = bag_typestore(self.state)
        return self._store

    def _fall_back(self):
        self.state = _damaged_state(self.state.path, self.state.files, None)
        _accept_damaged(self.state, self.recover)


def bag_topics(path, *, recover=True):
    """Topics of a bag with their type and message count.

    Parameters
    ----------
    path : str or pathlib.Path
        Bag directory (with ``metadata.yaml``), or its ``.mcap`` file.
    recover : bool
        As in :func:`read_bag`: a damaged bag gives the counts of its recoverable messages (with a
        warning), or raises.

    Returns
    -------
    dict of str to (str, int)
        ``{topic: (msgtype, count)}``, e.g.
        ``{'/barrier/commands': ('std_msgs/msg/Float64MultiArray', 500)}``.
    """
    state = inspect_bag(path, times=False)
    if not state.healthy:
        _accept_damaged(state, recover)
    return {t.name: (t.msgtype, t.count) for t in state.topics}


def iter_raw_messages(state, topics=None, start=None):
    """Serialized messages of a bag in the order they are stored.

    Parameters
    ----------
    state : BagState
        From :func:`inspect_bag`; a damaged bag yields what its complete chunks hold.
    topics : collection of str, optional
        Topics to yield; None yields all.
    start : int, optional
        Yield only messages logged at or after this time, ns (healthy bags).

    Yields
    ------
    (str, str, int, bytes)
        Topic, message type, log time in ns, CDR bytes.
    """
    if state.healthy:
        with Reader(state.path) as reader:
            connections = [c for c in reader.connections if topics is None or c.topic in topics]
            if not connections:
                return
            for connection, stamp, raw in reader.messages(connections=connections, start=start):
                yield connection.topic, connection.msgtype, stamp, bytes(raw)
        return
    for file in state.files:
        scan = McapScan(file)
        for cid, stamp, raw in scan.messages():
            channel = scan.channels.get(cid)
            if channel is None or channel.msgtype is None:
                continue
            if (topics is None or channel.topic in topics) and (start is None or stamp >= start):
                yield channel.topic, channel.msgtype, stamp, raw


def _wanted_topics(state, topics):
    available = {t.name for t in state.topics}
    wanted = available if topics is None else set(topics)
    missing = wanted - available
    if missing:
        raise KeyError(f'topics {sorted(missing)} not in bag {state.path}; it holds {sorted(available)}')
    return wanted


def bag_typestore(state):
    """Typestore of a bag: the definitions stored with its topics, Kilted's for a topic that has none.

    Parameters
    ----------
    state : BagState

    Returns
    -------
    rosbags.typesys.store.Typestore
        Knows every topic's type and the types it nests.
    """
    store, kilted = get_typestore(Stores.EMPTY), None
    for topic in state.topics:
        if topic.msgdef:
            try:
                store.register(get_types_from_msg(topic.msgdef, topic.msgtype))
            except Exception:  # noqa: BLE001 - an unreadable or conflicting definition: Kilted's below
                pass
        if topic.msgtype not in store.fielddefs:
            kilted = kilted or get_typestore(TYPESTORE)
            if topic.msgtype in kilted.fielddefs:
                text, _ = kilted.generate_msgdef(topic.msgtype, ros_version=2)
                store.register(get_types_from_msg(text, topic.msgtype))
    return store


def _accept_damaged(state, recover):
    """Warn about (``recover``) or refuse a damaged bag; refuse one with nothing to recover."""
    count = sum(t.count for t in state.topics)
    if count == 0:
        raise BagError(state.path, f'{state.fault}; no complete message to recover')
    recovered = f'{count} messages on {len(state.topics)} topics recoverable from its complete chunks'
    if not recover:
        raise BagError(state.path, f'{state.fault}; {recovered}: run `robust-control bag repair '
                                   f'{state.path}` and use the repaired bag')
    warnings.warn(BagRecoveredWarning(
        f'{state.path}: {state.fault}; read {recovered} ({state.recovered_summary()})'), stacklevel=3)


# -- what a bag holds, and what is wrong with it -------------------------------------------------

@dataclass
class TopicState:
    """One topic of a bag: type, count, first and last log time, QoS and definition."""

    name: str
    msgtype: str
    count: int = 0
    first_ns: int = None
    last_ns: int = None
    serialization_format: str = 'cdr'
    offered_qos_profiles: list = field(default_factory=list)
    msgdef: str = ''

    @property
    def rate_hz(self):
        """float or None: mean message rate between the first and the last message, Hz."""
        if self.count < 2 or self.first_ns is None or self.last_ns <= self.first_ns:
            return None
        return (self.count - 1) * 1e9 / (self.last_ns - self.first_ns)

    def add(self, stamp):
        self.count += 1
        self.first_ns = stamp if self.first_ns is None else min(self.first_ns, stamp)
        self.last_ns = stamp if self.last_ns is None else max(self.last_ns, stamp)


@dataclass
class BagState:
    """A bag as found on disk: its files, metadata, topics and, when damaged, what is wrong.

    Attributes
    ----------
    path : pathlib.Path
        The bag directory.
    files : list of pathlib.Path
        Its storage files.
    healthy : bool
        rosbags reads it as it is (``metadata.yaml`` valid, every file complete).
    fault : str or None
        What is wrong when not healthy, e.g. ``'bag.mcap ends without its MCAP footer (cut inside a
        chunk record at byte 5310); metadata.yaml is missing'``.
    topics : list of TopicState
        Healthy: from the bag's index and a pass over its messages; damaged: what can be recovered.
    storage_id, ros_distro : str
    """

    path: Path
    files: list
    healthy: bool
    fault: str = None
    topics: list = field(default_factory=list)
    storage_id: str = 'mcap'
    ros_distro: str = ''

    @property
    def message_count(self):
        """int: messages in the bag (recoverable ones when damaged)."""
        return sum(t.count for t in self.topics)

    @property
    def start_ns(self):
        """int or None: log time of the first message, ns."""
        firsts = [t.first_ns for t in self.topics if t.first_ns is not None]
        return min(firsts) if firsts else None

    @property
    def end_ns(self):
        """int or None: log time of the last message, ns."""
        lasts = [t.last_ns for t in self.topics if t.last_ns is not None]
        return max(lasts) if lasts else None

    @property
    def size_bytes(self):
        """int: size of the storage files, bytes."""
        return sum(f.stat().st_size for f in self.files if f.is_file())

    def recovered_summary(self):
        """``'/a: 200, /b: 199'``: messages per topic."""
        return ', '.join(f'{t.name}: {t.count}' for t in self.topics) or 'no topics'


def inspect_bag(path, *, times=True):
    """Find what a bag holds and whether rosbags can read it as it is.

    Parameters
    ----------
    path : str or pathlib.Path
        Bag directory, or a ``.mcap`` file.
    times : bool
        Also find each topic's first and last log time (one pass over the messages of a healthy
        bag); False takes the counts from the bag's index alone.

    Returns
    -------
    BagState
        For a damaged bag (``healthy`` False): ``fault`` says what is wrong, ``topics`` what the
        complete records of its MCAP files hold.

    Raises
    ------
    BagError
        ``path`` does not exist, or is neither a bag directory nor an MCAP file.
    """
    path = Path(path)
    if not path.exists():
        raise BagError(path, 'does not exist')
    if path.is_file():
        if path.suffix != '.mcap':
            raise BagError(path, 'is not a bag (a rosbag2 bag is a directory with metadata.yaml and an '
                                 '.mcap file)')
        return _healthy_state(path, [path], None, times) or _damaged_state(path, [path], None)
    metadata, meta_fault = _read_metadata(path)
    files = _storage_files(path, metadata)
    if not files:
        if metadata is None:
            other = sorted(p.name for p in path.iterdir() if p.suffix in ('.db3', '.zstd'))
            found = f' (found {", ".join(other)}: only MCAP storage is read here)' if other else ''
            raise BagError(path, f'is not a bag: no metadata.yaml and no .mcap file{found}')
        if metadata.get('storage_identifier', 'mcap') == 'mcap':
            listed = ', '.join(str(f) for f in metadata.get('relative_file_paths') or []) or 'no file'
            raise BagError(path, f'metadata.yaml lists {listed}, which is not in the directory')
    if meta_fault is None:
        healthy = _healthy_state(path, files, metadata, times)
        if healthy is not None:
            return healthy
    return _damaged_state(path, files, meta_fault)


def _read_metadata(bag_dir):
    """``(rosbag2_bagfile_information or None, fault or None)`` of a bag directory."""
    meta = bag_dir / 'metadata.yaml'
    if not meta.is_file():
        return None, 'metadata.yaml is missing'
    try:
        raw = yaml.safe_load(meta.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        where = getattr(exc, 'problem_mark', None)
        line = f' (line {where.line + 1})' if where is not None else ''
        return None, f'metadata.yaml is not valid YAML{line}'
    info = raw.get('rosbag2_bagfile_information') if isinstance(raw, dict) else None
    if not isinstance(info, dict) or not isinstance(info.get('relative_file_paths', []), list):
        return None, 'metadata.yaml is not rosbag2 metadata (no rosbag2_bagfile_information mapping)'
    return info, None


def _storage_files(bag_dir, metadata):
    """Storage files of a bag: those ``metadata.yaml`` lists and that exist, else every ``*.mcap``."""
    if metadata is not None:
        listed = [bag_dir / str(name) for name in metadata.get('relative_file_paths') or []]
        present = [p for p in listed if p.is_file()]
        if present and len(present) == len(listed):
            return present
    return sorted(bag_dir.glob('*.mcap'))


def _healthy_state(path, files, metadata, times):
    """The state of a bag rosbags reads as it is, or None when it cannot."""
    try:
        with Reader(path) as reader:
            topics = {}
            for c in reader.connections:
                topic = topics.setdefault(c.topic, TopicState(
                    c.topic, c.msgtype, serialization_format=c.ext.serialization_format,
                    offered_qos_profiles=list(c.ext.offered_qos_profiles), msgdef=c.msgdef.data))
                if not times:
                    topic.count += c.msgcount
            if times:
                for connection, stamp, _ in reader.messages(connections=reader.connections):
                    topics[connection.topic].add(stamp)
            distro = getattr(reader, 'ros_distro', None) or ''
    except Exception:  # noqa: BLE001 - rosbags raises many types for a damaged file; diagnosed next
        return None
    storage = (metadata or {}).get('storage_identifier', 'mcap')
    return BagState(path, files, True, topics=[topics[k] for k in sorted(topics)], storage_id=str(storage),
                    ros_distro=distro)


def _damaged_state(bag_dir, files, meta_fault):
    """What the complete records of ``files`` hold, and what is wrong with the bag."""
    faults, topics = [], {}
    for file in files:
        scan = McapScan(file)
        for cid, stamp, _ in scan.messages():
            channel = scan.channels.get(cid)
            if channel is None or channel.msgtype is None:
                continue
            topic = topics.get(channel.topic)
            if topic is None:
                topic = topics[channel.topic] = TopicState(
                    channel.topic, channel.msgtype, serialization_format=channel.encoding,
                    offered_qos_profiles=channel.offered_qos(), msgdef=channel.msgdef)
            topic.add(stamp)
        if scan.fault is not None:
            faults.append(f'{file.name} {scan.fault}')
    if meta_fault is not None:
        faults.append(meta_fault)
    if not faults:
        faults.append('rosbags cannot read it although its files are complete')
    return BagState(bag_dir, files, False, fault='; '.join(faults),
                    topics=[topics[k] for k in sorted(topics)], ros_distro='')


# -- the MCAP records of a file, complete ones only ------------------------------------------------

@dataclass
class McapChannel:
    """A channel of an MCAP file with its schema (message type and definition)."""

    topic: str
    encoding: str
    metadata: dict
    msgtype: str = None
    msgdef: str = ''

    def offered_qos(self):
        """list of rosbags.interfaces.Qos: the publishers' QoS stored with the channel ([] if unreadable)."""
        try:
            return parse_qos(self.metadata.get('offered_qos_profiles', ''))
        except Exception:  # noqa: BLE001 - a damaged entry loses the QoS, not the messages
            return []


class McapScan:
    """Walk the records of one MCAP file and stop at the first that is incomplete or corrupt.

    Parameters
    ----------
    path : pathlib.Path
        The ``.mcap`` file.

    Attributes
    ----------
    channels : dict of int to McapChannel
        Channels met so far (complete after :meth:`messages` has run).
    fault : str or None
        After :meth:`messages`: None for a complete file (header to footer), else what is wrong,
        e.g. ``'ends without its MCAP footer (cut inside a chunk record at byte 5310)'``.
    metadata : dict of str to dict
        MCAP metadata records by name (``'rosbag2'``: the serialized bag metadata).
    """

    def __init__(self, path):
        self.path = Path(path)
        self.channels = {}
        self.schemas = {}
        self.metadata = {}
        self.fault = None

    def messages(self):
        """Yield ``(channel_id, log_time_ns, data)`` of every complete message, in file order.

        A chunk counts only when it is complete and its data valid (size and, when stored,
        CRC); reading stops at the first truncated or corrupt record and sets ``fault``.
        """
        self.fault = None
        try:
            size = self.path.stat().st_size
            stream = self.path.open('rb')
        except OSError as exc:
            self.fault = f'cannot be read ({exc.strerror})'
            return
        with stream:
            if size == 0:
                self.fault = 'is empty (0 bytes): nothing reached the disk'
                return
            if stream.read(8) != _MCAP_MAGIC:
                self.fault = 'is not an MCAP file (it does not start with the MCAP magic)'
                return
            pos, footer = 8, False
            while pos < size:
                head = stream.read(9)
                if len(head) < 9:
                    self.fault = f'ends without its MCAP footer (cut inside a record header at byte {pos})'
                    return
                op, length = head[0], struct.unpack_from('<Q', head, 1)[0]
                kind = _RECORD_NAMES.get(op, f'0x{op:02x}')
                if length > size - pos - 9:
                    self.fault = f'ends without its MCAP footer (cut inside a {kind} record at byte {pos})'
                    return
                body = stream.read(length)
                try:
                    yield from self._record(op, body)
                except _Corrupt as exc:
                    self.fault = f'has a corrupt {kind} record at byte {pos} ({exc}); read up to there'
                    return
                pos += 9 + length
                if op == _OP_FOOTER:
                    footer = True
                    break
            if not footer:
                self.fault = f'ends without its MCAP footer (at byte {pos})'
            elif stream.read(8) != _MCAP_MAGIC:
                self.fault = 'ends without the closing MCAP magic after its footer'

    def _record(self, op, body):
        try:
            if op == _OP_SCHEMA:
                sid, = struct.unpack_from('<H', body)
                name, p = _string(body, 2)
                _, p = _string(body, p)
                data, _ = _string(body, p)
                self.schemas[sid] = (name, data)
            elif op == _OP_CHANNEL:
                cid, sid = struct.unpack_from('<HH', body)
                topic, p = _string(body, 4)
                encoding, p = _string(body, p)
                metadata, _ = _string_map(body, p)
                name, data = self.schemas.get(sid, (None, ''))
                self.channels[cid] = McapChannel(topic, encoding, metadata, name, data)
            elif op == _OP_MESSAGE:
                cid, _, log_time, _ = struct.unpack_from('<HIQQ', body)
                yield cid, log_time, bytes(body[22:])
            elif op == _OP_CHUNK:
                yield from self._chunk(body)
            elif op == _OP_METADATA:
                name, p = _string(body, 0)
                self.metadata[name], _ = _string_map(body, p)
        except (struct.error, UnicodeDecodeError, IndexError, ValueError) as exc:
            raise _Corrupt(f'{type(exc).__name__}: {exc}') from None

    def _chunk(self, body):
        from rosbags.rosbag2.storage_mcap import decompress
        _, _, uncompressed_size, crc = struct.unpack_from('<QQQI', body)
        compression, p = _string(body, 28)
        size, = struct.unpack_from('<Q', body, p)
        if p + 8 + size > len(body):
            raise _Corrupt('records extend past the chunk')
        try:
            inner = decompress(bytes(body[p + 8:p + 8 + size]), compression, uncompressed_size, crc)
        except Exception as exc:  # noqa: BLE001 - rosbags' ReaderError, a decompressor's error
            raise _Corrupt(str(exc).rstrip('.')) from None
        pos, messages = 0, []   # all of a chunk or nothing
        while pos + 9 <= len(inner):
            op, length = inner[pos], struct.unpack_from('<Q', inner, pos + 1)[0]
            if pos + 9 + length > len(inner):
                raise _Corrupt('a record extends past the chunk')
            messages.extend(self._record(op, inner[pos + 9:pos + 9 + length]))
            pos += 9 + length
        yield from messages


class _Corrupt(Exception):
    """A record whose content does not parse."""


def _string(buf, pos):
    size, = struct.unpack_from('<I', buf, pos)
    if pos + 4 + size > len(buf):
        raise ValueError('string extends past its record')
    return bytes(buf[pos + 4:pos + 4 + size]).decode(), pos + 4 + size


def _string_map(buf, pos):
    size, = struct.unpack_from('<I', buf, pos)
    pos, end, out = pos + 4, pos + 4 + size, {}
    while pos < end:
        key, pos = _string(buf, pos)
        out[key], pos = _string(buf, pos)
    return out, end


# -- repair ----------------------------------------------------------------------------------------

@dataclass
class RepairResult:
    """What :func:`repair_bag` did.

    Attributes
    ----------
    path : pathlib.Path or None
        The repaired bag (None when the bag was complete already).
    fault : str or None
        What was wrong with the original.
    counts : dict of str to int
        Messages recovered per topic.
    backup : pathlib.Path or None
        With ``in_place``: where the damaged original was moved.
    skipped : list of str
        Topics whose definition could not be read (their messages are not in the repaired bag).
    """

    path: Path
    fault: str
    counts: dict
    backup: Path = None
    skipped: list = field(default_factory=list)


def repair_bag(path, out=None, *, in_place=False):
    """Rebuild a complete bag (MCAP summary and footer, ``metadata.yaml``) from a damaged one.

    Parameters
    ----------
    path : str or pathlib.Path
        The damaged bag directory (or its ``.mcap`` file).
    out : str or pathlib.Path, optional
        Directory of the repaired bag; default ``<bag>.repaired`` beside it.  Must not exist.
    in_place : bool
        Put the repaired bag at ``path`` itself and keep the damaged original as ``<bag>.damaged``.

    Returns
    -------
    RepairResult
        ``path`` None if the bag was complete already (nothing is written then).

    Raises
    ------
    BagError
        ``path`` is no bag, nothing in it is recoverable, or an output path exists already.

    Notes
    -----
    The damaged original is never modified: the new bag is written inside a hidden directory beside
    the target and renamed into place only when complete, so an error or Ctrl-C leaves no partial output.
    Messages keep their log times and file order; topics keep their offered QoS profiles.
    """
    state = inspect_bag(path)
    if state.healthy:
        return RepairResult(None, None, {t.name: t.count for t in state.topics})
    bag_dir = state.path
    if in_place and bag_dir.is_file():
        raise BagError(path, '--in-place repairs a bag directory; give the directory')
    if state.message_count == 0:
        raise BagError(bag_dir, f'{state.fault}; no complete message to recover')
    stem = bag_dir if bag_dir.is_dir() else bag_dir.with_suffix('')
    final = bag_dir if in_place else Path(out) if out is not None else stem.with_name(stem.name + '.repaired')
    backup = bag_dir.with_name(bag_dir.name + '.damaged') if in_place else None
    for target in ([backup] if in_place else [final]):
        if target.exists():
            raise BagError(target, 'exists already; a repair never overwrites (remove it or give --output)')
    staging = final.with_name(f'.{final.name}.partial-{os.getpid()}')
    staging.mkdir(parents=True)
    try:
        built = staging / final.name   # the MCAP file is named after the bag directory
        counts, skipped = _copy_recoverable(state, built)
        if in_place:
            bag_dir.rename(backup)
        built.rename(final)
        staging.rmdir()
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        if in_place and backup.exists() and not bag_dir.exists():
            backup.rename(bag_dir)   # put the original back where it was
        raise
    return RepairResult(final, state.fault, counts, backup, skipped)


def _copy_recoverable(state, target):
    """Write the complete messages of a damaged bag into a new bag ``target``."""
    counts, skipped = {}, []
    with BagWriter(target) as writer:
        connections = {}
        for topic in state.topics:
            try:
                store = get_typestore(Stores.EMPTY)
                store.register(get_types_from_msg(topic.msgdef, topic.msgtype))
                digest = store.hash_rihs01(topic.msgtype)
            except (TypesysError, KeyError, ValueError):
                skipped.append(topic.name)
                continue
            connections[topic.name] = writer.add_connection(
                topic.name, topic.msgtype, msgdef=topic.msgdef, rihs01=digest,
                serialization_format=topic.serialization_format,
                offered_qos_profiles=topic.offered_qos_profiles)
            counts[topic.name] = 0
        for name, _, stamp, raw in iter_raw_messages(state, topics=set(connections)):
            writer.write(connections[name], stamp, raw)
            counts[name] += 1
    return counts, skipped


def salvage_bag(path, out=None):
    """Rebuild a readable bag from the MCAP file of a recording that was never closed.

    A process killed by SIGKILL leaves ``<path>/<name>.mcap`` without summary and footer and
    no ``metadata.yaml``, which no reader accepts.  Everything up to the last complete chunk
    (see ``robust_control_ros.ros.bag.BagRecorder``, ``chunk_flush_period_s``) is still in the file;
    this copies it into a new bag (:func:`repair_bag`).  The damaged bag is left untouched.

    Parameters
    ----------
    path : str or pathlib.Path
        Directory of the unfinished bag.
    out : str or pathlib.Path, optional
        Directory of the bag to create; default ``<path>_salvaged``.  Must not exist.

    Returns
    -------
    pathlib.Path
        The new bag directory (``path`` itself if the bag was complete).

    Raises
    ------
    BagError
        ``path`` holds no MCAP file, nothing in it is recoverable, or ``out`` exists.
    """
    path = Path(path)
    result = repair_bag(path, out if out is not None else path.with_name(path.name + '_salvaged'))
    return result.path if result.path is not None else path
