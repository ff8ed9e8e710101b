"""Reading the package's rosbag2 bags (MCAP storage) without ROS, and salvaging one that was never closed.

The recorder (:mod:`robust_control_ros.ros.bag`, rclpy) stores full message definitions and type hashes with
every connection, so these readers need no ROS install: the batch ``robust-control identify``, the run summaries
and the tests read bags with rosbags alone.  ``salvage_bag`` rebuilds a readable bag from the MCAP file of a
recording killed before it could close (SIGKILL, the OOM killer).
"""
import struct
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

#: Message definitions come from this rosbags typestore (the ROS distribution of the wheels).
TYPESTORE = Stores.ROS2_KILTED

_MCAP_MAGIC = b'\x89MCAP0\r\n'
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x03, 0x04, 0x05, 0x06


def read_bag(path, topics=None):
    """Read a rosbag2 bag into deserialized messages, without ROS.

    Parameters
    ----------
    path : str or pathlib.Path
        Bag directory (with ``metadata.yaml``).
    topics : iterable of str, optional
        Topics to read; None reads all.

    Returns
    -------
    dict of str to list of (int, object)
        Per topic, ``(log_time_ns, message)`` in log-time order; messages are rosbags
        dataclasses with the fields of the ROS message (numeric arrays as numpy arrays).

    Raises
    ------
    KeyError
        A requested topic is not in the bag (the message lists the topics it holds).

    Notes
    -----
    Types are taken from the definitions stored in the bag; the Kilted typestore is the
    fallback for a bag that carries none.
    """
    with AnyReader([Path(path)], default_typestore=get_typestore(TYPESTORE)) as reader:
        available = {c.topic for c in reader.connections}
        wanted = available if topics is None else set(topics)
        missing = wanted - available
        if missing:
            raise KeyError(f'topics {sorted(missing)} not in bag {path}; '
                           f'it holds {sorted(available)}')
        connections = [c for c in reader.connections if c.topic in wanted]
        out = {topic: [] for topic in sorted(wanted)}
        for connection, stamp, raw in reader.messages(connections=connections):
            out[connection.topic].append((stamp, reader.deserialize(raw, connection.msgtype)))
    return out


def bag_topics(path):
    """Topics of a bag with their type and message count.

    Parameters
    ----------
    path : str or pathlib.Path
        Bag directory (with ``metadata.yaml``).

    Returns
    -------
    dict of str to (str, int)
        ``{topic: (msgtype, count)}``, e.g.
        ``{'/barrier/commands': ('std_msgs/msg/Float64MultiArray', 500)}``.
    """
    with AnyReader([Path(path)], default_typestore=get_typestore(TYPESTORE)) as reader:
        return {name: (info.msgtype, info.msgcount) for name, info in reader.topics.items()}


def salvage_bag(path, out=None):
    """Rebuild a readable bag from the MCAP file of a recording that was never closed.

    A process killed by SIGKILL leaves ``<path>/<name>.mcap`` without summary and footer and
    no ``metadata.yaml``, which no reader accepts.  Everything up to the last complete chunk
    (see ``robust_control_ros.ros.bag.BagRecorder``, ``chunk_flush_period_s``) is still in the file; this copies it into a new
    bag.  The damaged bag is left untouched.

    Parameters
    ----------
    path : str or pathlib.Path
        Directory of the unfinished bag.
    out : str or pathlib.Path, optional
        Directory of the bag to create; default ``<path>_salvaged``.  Must not exist.

    Returns
    -------
    pathlib.Path
        The new bag directory.

    Raises
    ------
    FileNotFoundError
        ``path`` holds no ``.mcap`` file.
    ValueError
        The file is not an MCAP file, or uses chunk compression (the recorder writes none).
    """
    path = Path(path)
    files = sorted(path.glob('*.mcap'))
    if not files:
        raise FileNotFoundError(f'no .mcap file in {path}')
    out = Path(out) if out is not None else path.with_name(path.name + '_salvaged')
    schemas, channels, messages = _complete_records(files[0].read_bytes())
    with Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {}
        for cid, (schema_id, topic, encoding, metadata) in sorted(channels.items()):
            msgtype, msgdef = schemas[schema_id]
            store = get_typestore(Stores.EMPTY)
            store.register(get_types_from_msg(msgdef, msgtype))
            connections[cid] = writer.add_connection(
                topic, msgtype, msgdef=msgdef, rihs01=store.hash_rihs01(msgtype),
                serialization_format=encoding,
                offered_qos_profiles=parse_qos(metadata.get('offered_qos_profiles', '')))
        for cid, stamp, data in messages:
            if cid in connections:
                writer.write(connections[cid], stamp, data)
    return out


def _complete_records(blob):
    """Schemas, channels and messages of every complete record of an MCAP byte string.

    Reading stops at the first truncated record; a chunk counts only when complete.
    """
    if not blob.startswith(_MCAP_MAGIC):
        raise ValueError('not an MCAP file (bad magic)')
    schemas, channels, messages = {}, {}, []

    def parse(buf, pos, end):
        while pos + 9 <= end:
            op, length = buf[pos], struct.unpack_from('<Q', buf, pos + 1)[0]
            body_start, body_end = pos + 9, pos + 9 + length
            if body_end > end:
                return  # truncated by the crash
            body = memoryview(buf)[body_start:body_end]
            if op == _OP_SCHEMA:
                sid, = struct.unpack_from('<H', body)
                name, p = _string(body, 2)
                _, p = _string(body, p)
                data, _ = _string(body, p)
                schemas[sid] = (name, data)
            elif op == _OP_CHANNEL:
                cid, sid = struct.unpack_from('<HH', body)
                topic, p = _string(body, 4)
                encoding, p = _string(body, p)
                size, = struct.unpack_from('<I', body, p)
                p, meta_end, metadata = p + 4, p + 4 + size, {}
                while p < meta_end:
                    key, p = _string(body, p)
                    metadata[key], p = _string(body, p)
                channels[cid] = (sid, topic, encoding, metadata)
            elif op == _OP_MESSAGE:
                cid, _, log_time, _ = struct.unpack_from('<HIQQ', body)
                messages.append((cid, log_time, bytes(body[22:])))
            elif op == _OP_CHUNK:
                compression, p = _string(body, 28)  # after start/end time, size, crc
                if compression:
                    raise ValueError(f'compressed chunks ({compression}) are not supported')
                size, = struct.unpack_from('<Q', body, p)
                inner = bytes(body[p + 8:p + 8 + size])
                parse(inner, 0, len(inner))
            pos = body_end

    parse(blob, len(_MCAP_MAGIC), len(blob))
    messages.sort(key=lambda m: m[1])
    return schemas, channels, messages


def _string(buf, pos):
    size, = struct.unpack_from('<I', buf, pos)
    return bytes(buf[pos + 4:pos + 4 + size]).decode(), pos + 4 + size
