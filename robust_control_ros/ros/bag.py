"""Recording topics into rosbag2 bags (MCAP storage); :mod:`robust_control_ros.bags` reads them back.

The recorder writes the serialized CDR bytes it receives straight into the bag: no message is
deserialized on the receive path, so a 1 kHz control stream costs one callback and one buffer
copy per message.  The connections carry full message definitions and RIHS01 type hashes from
the rosbags ROS 2 Kilted typestore, so the bag can be read without ROS (``robust_control_ros.bags.read_bag``) and,
with the publishers' offered QoS profiles stored per topic, replayed by ``ros2 bag play`` on a
full ROS 2 install.

Closing is what makes a bag complete: ``BagRecorder.close`` writes the last chunk, the MCAP
summary and footer, and ``metadata.yaml``.  Nodes call it from their shutdown path, which
``robust_control_ros.ros.node_main.run_node`` reaches on SIGINT and SIGTERM alike.  Against a
killed process (SIGKILL, the OOM killer) the recorder closes and flushes an MCAP chunk every
``chunk_flush_period_s``; ``robust-control bag repair`` (``robust_control_ros.bags.repair_bag``) turns what
reached the file into a readable bag.  The file is flushed to the operating system, not fsynced: a crash of the
machine itself can still lose what was in the page cache.

The bag's metadata names the ROS distribution (``robust_control_ros.bags.ros_distro``: ``ROS_DISTRO``, else the
distribution of the installed rclpy), as ``ros2 bag record`` writes it.
"""
import functools
import importlib
import os
import sys
import threading
import time
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import (
    Nodetype, Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime)
from rosbags.rosbag2 import WriterError
from rosbags.typesys import TypesysError, get_types_from_msg, get_typestore

from robust_control_ros.bags import TYPESTORE, BagWriter
from robust_control_ros.errors import ConfigError

__all__ = ['DEFAULT_EXCLUDE', 'SHARED_TOPICS', 'DEFAULT_QOS_DEPTH', 'default_bag_path', 'subscription_qos', 'bag_qos',
           'BagRecorder']

#: Topics every ROS 2 node publishes for its own plumbing; not recorded unless named explicitly.
DEFAULT_EXCLUDE = ('/rosout', '/parameter_events')
#: Topics outside a namespace that a recorder limited to one (``within``) still records.
SHARED_TOPICS = ('/diagnostics', '/clock')

#: Receive-queue depth of each recording subscription: 1 s of a 1 kHz stream, so that a
#: discovery pass or a chunk flush on the executor thread never costs a message.
DEFAULT_QOS_DEPTH = 1000



def default_bag_path(out_dir):
    """Return a fresh bag directory name under ``out_dir``.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        Directory that holds the bags of a run (created by the writer if missing).

    Returns
    -------
    pathlib.Path
        ``out_dir / 'bag_YYYYmmdd_HHMMSS'`` (local time), with a ``_<n>`` suffix when that
        name exists already: a recorder never writes into an existing bag.
    """
    out_dir = Path(out_dir)
    stem = 'bag_' + datetime.now().strftime('%Y%m%d_%H%M%S')
    candidate = out_dir / stem
    n = 1
    while candidate.exists():
        candidate = out_dir / f'{stem}_{n}'
        n += 1
    return candidate


def subscription_qos(offered, depth=DEFAULT_QOS_DEPTH):
    """QoS with which a recorder subscribes to a topic, given what its publishers offer.

    Parameters
    ----------
    offered : sequence of rclpy.qos.QoSProfile
        Profiles of the publishers currently on the topic (``get_publishers_info_by_topic``).
    depth : int
        Keep-last depth of the subscription's receive queue, > 0.

    Returns
    -------
    rclpy.qos.QoSProfile
        Reliable if every publisher is reliable, best effort otherwise; transient local if
        every publisher is transient local, volatile otherwise.

    Notes
    -----
    A reliable reader matches only reliable writers, a best-effort reader matches both.
    Best effort for everything would match every publisher but gives up retransmission from
    reliable ones, so a message lost on the wire would be missing from the bag.  Choosing
    per topic keeps the delivery guarantee the publishers offer and still records best-effort
    streams (sensor data).  Durability follows the same rule: a transient-local reader gets
    the samples a latched publisher sent before the recorder joined, but matches only
    transient-local writers.  This is the adaptive rule of ``ros2 bag record``.
    """
    offered = list(offered)
    reliable = bool(offered) and all(
        p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=int(depth),
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def bag_qos(profile):
    """Convert an rclpy QoS profile into the rosbags record stored as an offered QoS profile.

    Parameters
    ----------
    profile : rclpy.qos.QoSProfile
        A publisher's profile as reported by discovery.

    Returns
    -------
    rosbags.interfaces.Qos
        Same policies, durations split into (sec, nsec); an infinite duration becomes
        (9223372036, 854775807), the value of ``RMW_DURATION_INFINITE`` that rosbag2 writes.
    """
    def enum(target, policy):
        return target.__members__.get(policy.name, target.UNKNOWN)

    def duration(d):
        sec, nsec = divmod(int(d.nanoseconds), 1_000_000_000)
        return QosTime(sec, nsec)

    return Qos(
        history=enum(QosHistory, profile.history),
        depth=int(profile.depth),
        reliability=enum(QosReliability, profile.reliability),
        durability=enum(QosDurability, profile.durability),
        deadline=duration(profile.deadline),
        lifespan=duration(profile.lifespan),
        liveliness=enum(QosLiveliness, profile.liveliness),
        liveliness_lease_duration=duration(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


@dataclass
class _Track:
    """One recorded topic: its bag connection and the subscription feeding it."""

    topic: str
    msgtype: str
    connection: object
    subscription: object
    reliable: bool


class BagRecorder:
    """Record ROS 2 topics into a new rosbag2 bag with MCAP storage.

    Parameters
    ----------
    node : rclpy.node.Node
        Node that owns the subscriptions and timers; its executor must be spun by the owner.
    path : str or pathlib.Path
        Bag directory to create; it must not exist (the bag file is ``<path>/<name>.mcap``).
    topics : iterable of str, optional
        Topics to record (relative names are resolved in the node's namespace).  None records
        every topic that is discovered, now or later.  A named topic is subscribed as soon as a
        publisher announces its type.
    exclude : iterable of str
        Topics never recorded, in addition to ``DEFAULT_EXCLUDE`` when ``topics`` is None.
    within : str, optional
        With ``topics`` None: record only the topics under this namespace (``'/barrier'``) and
        ``SHARED_TOPICS``, so that a run never records another run's topics on the same domain.
    discovery_period_s : float
        Period of the graph query that finds new topics and publishers, in (0, 60] s.
    qos_depth : int
        Receive-queue depth per subscription, >= 1 (see ``DEFAULT_QOS_DEPTH``).
    chunk_flush_period_s : float or None
        Period after which the pending MCAP chunk is written and flushed to the file, in s,
        > 0; None keeps rosbags' behaviour (a chunk is written when it reaches 1 MiB).  This
        bounds what a hard crash can lose (see ``salvage_bag``); it costs one chunk index
        entry per period.

    Raises
    ------
    FileExistsError
        ``path`` exists already.
    robust_control_ros.errors.ConfigError
        A topic name is invalid, or a period or depth is out of range.

    Notes
    -----
    Timestamps are receive times on the node's ROS clock in ns (simulated time when
    ``use_sim_time`` is set), taken in the subscription callback.  Messages arrive as
    serialized CDR (``raw=True``) and are written unchanged.  Writes are serialized by a lock,
    so a multi-threaded executor is safe too.
    """

    def __init__(self, node, path, *, topics=None, exclude=(), discovery_period_s=0.2,
                 qos_depth=DEFAULT_QOS_DEPTH, chunk_flush_period_s=1.0, within=None):
        if not 0.0 < float(discovery_period_s) <= 60.0:
            raise ConfigError('discovery_period_s',
                              f'must be in (0, 60] s, got {discovery_period_s}')
        if int(qos_depth) < 1:
            raise ConfigError('qos_depth', f'must be >= 1, got {qos_depth}')
        if chunk_flush_period_s is not None and not float(chunk_flush_period_s) > 0.0:
            raise ConfigError('chunk_flush_period_s',
                              f'must be > 0 s or None, got {chunk_flush_period_s}')
        path = Path(path)
        if path.exists():
            raise FileExistsError(f'{path} exists already; a bag is never written into an '
                                  'existing directory')
        self._node = node
        self._path = path
        self._depth = int(qos_depth)
        self._wanted = None if topics is None else {self._resolve('topics', t) for t in topics}
        self._exclude = {self._resolve('exclude', t) for t in exclude}
        if topics is None:
            self._exclude.update(DEFAULT_EXCLUDE)
        self._within = None if within is None else '/' + str(within).strip('/') + '/'
        self._typestore = get_typestore(TYPESTORE)
        self._tracks = {}
        self._counts = {}
        self._skipped = set()
        self._lock = threading.Lock()
        self._writer = BagWriter(path)
        try:
            self._writer.open()
        except WriterError as exc:  # created by someone else since the check above
            raise FileExistsError(str(exc)) from None
        self._timers = [node.create_timer(float(discovery_period_s), self.discover)]
        if chunk_flush_period_s is not None:
            self._timers.append(node.create_timer(float(chunk_flush_period_s), self.flush))
        self.discover()

    @property
    def path(self):
        """pathlib.Path: the bag directory."""
        return self._path

    @property
    def counts(self):
        """dict of str to int: messages written so far per recorded topic (0 until the first)."""
        with self._lock:
            return dict(self._counts)

    @property
    def closed(self):
        """bool: True once ``close`` has run."""
        return self._writer is None

    def discover(self):
        """Subscribe to topics that appeared since the last pass; adapt QoS to new publishers.

        Called by the discovery timer; callable directly to record at once after construction.
        A topic whose publishers became best effort after it was subscribed reliably is
        re-subscribed best effort (a new reliable reader would not match them); the new
        subscription is created before the old one is destroyed, so no message is lost while
        switching, at the price of possible duplicates in that instant.
        """
        if self._writer is None:
            return
        for topic, types in self._node.get_topic_names_and_types():
            if not self._selected(topic) or not types:
                continue
            track = self._tracks.get(topic)
            if track is not None and not track.reliable:
                continue  # a best-effort reader already matches every publisher
            publishers = self._node.get_publishers_info_by_topic(topic)
            offered = [info.qos_profile for info in publishers]
            if track is None:
                if publishers and (topic, types[0]) not in self._skipped:
                    self._start(topic, types, publishers)
            elif any(p.reliability != ReliabilityPolicy.RELIABLE for p in offered):
                self._node.get_logger().warning(
                    f'{topic}: a best-effort publisher joined; '
                    'recording it best effort from now on')
                old = track.subscription
                track.subscription = self._subscribe(track, offered)
                track.reliable = False
                self._node.destroy_subscription(old)

    def flush(self):
        """Write the pending MCAP chunk and flush the file, so a hard crash cannot lose it.

        Notes
        -----
        rosbags (0.11) has no public flush: its MCAP writer keeps messages in an in-memory
        chunk of up to 1 MiB and writes the summary only on close.  This closes that chunk
        through the storage object when it holds messages; with another rosbags version that
        lacks these attributes it does nothing, and only ``close`` makes data durable.
        """
        with self._lock:
            storage = getattr(self._writer, 'storage', None)
            chunk = getattr(storage, 'chunk', None)
            close_chunk = getattr(storage, 'close_chunk', None)
            stream = getattr(storage, 'bio', None)
            if close_chunk is None or stream is None or not getattr(chunk, 'msgs', None):
                return
            close_chunk()
            stream.flush()

    def drain(self, executor, quiet_s=0.05, max_s=1.0):
        """Spin ``executor`` until no message has arrived for ``quiet_s`` (at most ``max_s``).

        Parameters
        ----------
        executor : rclpy.executors.Executor
            The executor the recorder's node is added to.
        quiet_s : float
            Wait per spin in s; two consecutive spins without a message end the drain.
        max_s : float
            Upper bound of the whole drain in s, so a stop stays prompt on a busy topic.

        Notes
        -----
        Called between a stop request and ``close``: a message the DDS layer has already
        acknowledged to its publisher may still sit in the receive queue, and without this it
        would be missing from the bag although it reached the process before the signal.
        """
        for timer in self._timers:
            timer.cancel()
        deadline = time.monotonic() + float(max_s)
        idle = 0
        while idle < 2 and time.monotonic() < deadline:
            before = self._total()
            executor.spin_once(timeout_sec=float(quiet_s))
            idle = idle + 1 if self._total() == before else 0

    def close(self):
        """Stop recording and complete the bag (last chunk, MCAP summary, ``metadata.yaml``).

        Idempotent: later calls do nothing.  Subscriptions and timers are destroyed first, so
        no callback can write into a closed bag.
        """
        if self._writer is None:
            return
        for timer in self._timers:
            self._node.destroy_timer(timer)
        self._timers = []
        for track in self._tracks.values():
            self._node.destroy_subscription(track.subscription)
        with self._lock:
            writer, self._writer = self._writer, None
            writer.close()

    # -- internals -------------------------------------------------------------------------

    def _resolve(self, field, topic):
        try:
            return self._node.resolve_topic_name(str(topic))
        except Exception as exc:  # rclpy raises several types for malformed names
            raise ConfigError(field, f'invalid topic name {topic!r}: {exc}') from None

    def _selected(self, topic):
        if topic in self._exclude:
            return False
        if self._wanted is not None:
            return topic in self._wanted
        if self._within is not None and not (topic.startswith(self._within) or topic in SHARED_TOPICS):
            return False    # another run's (or anyone's) namespace
        return not any(part.startswith('_') for part in topic.split('/'))  # hidden topics

    def _total(self):
        with self._lock:
            return sum(self._counts.values())

    def _start(self, topic, types, publishers):
        log = self._node.get_logger()
        msgtype = types[0]
        if len(types) > 1:
            log.warning(f'{topic} is published with several types {types}; recording {msgtype}')
        try:
            _message_class(msgtype)
            self._ensure_definition(msgtype)
        except (ImportError, AttributeError, LookupError, OSError, ValueError,
                TypesysError) as exc:
            log.warning(f'{topic}: cannot record {msgtype} ({type(exc).__name__}: {exc})')
            self._skipped.add((topic, msgtype))
            return
        digest = self._typestore.hash_rihs01(msgtype)
        live = {str(info.topic_type_hash) for info in publishers if info.topic_type == msgtype}
        if live - {digest}:
            log.warning(f'{topic}: publishers use type hash {sorted(live)} but the stored '
                        f'definition of {msgtype} hashes to {digest}; readers may misparse it')
        offered = [info.qos_profile for info in publishers]
        with self._lock:
            if self._writer is None:
                return
            connection = self._writer.add_connection(
                topic, msgtype, typestore=self._typestore,
                offered_qos_profiles=[bag_qos(p) for p in offered])
            self._counts[topic] = 0
        track = _Track(topic, msgtype, connection, None, False)
        track.subscription = self._subscribe(track, offered)
        track.reliable = track.subscription.qos_profile.reliability == ReliabilityPolicy.RELIABLE
        self._tracks[topic] = track
        log.info(f'recording {topic} [{msgtype}]')

    def _subscribe(self, track, offered):
        return self._node.create_subscription(
            _message_class(track.msgtype), track.topic, functools.partial(self._on_message, track),
            subscription_qos(offered, self._depth), raw=True)

    def _on_message(self, track, data):
        stamp = self._node.get_clock().now().nanoseconds
        with self._lock:
            if self._writer is None:
                return
            self._writer.write(track.connection, stamp, data)
            self._counts[track.topic] += 1

    def _ensure_definition(self, msgtype):
        """Make ``msgtype`` and the types it nests known to the recorder's typestore.

        Types missing from the Kilted store (a user's own packages) are read from the
        ``share/<package>/msg/<Name>.msg`` file that every ROS 2 interface package installs.
        """
        pending = [msgtype]
        while pending:
            name = pending.pop()
            if name in self._typestore.fielddefs:
                continue
            text = _installed_definition(name)
            types = get_types_from_msg(text, name)
            self._typestore.register(types)
            for _, fields in types.values():
                pending.extend(_nested_types(fields))
        self._typestore.generate_msgdef(msgtype, ros_version=2)


def _message_class(msgtype):
    """Python class of ``'pkg/msg/Name'`` (rclpy needs it for the type support even when raw)."""
    package, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def _installed_definition(msgtype):
    """Text of ``share/<package>/msg/<Name>.msg`` under an ament prefix or ``sys.prefix``.

    The PyPI ROS wheels install interface files under ``sys.prefix/share`` without setting
    ``AMENT_PREFIX_PATH``; a sourced ROS install lists its prefixes there.
    """
    package, kind, name = msgtype.split('/')
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    for prefix in [*prefixes, sys.prefix]:
        candidate = Path(prefix) / 'share' / package / kind / f'{name}.msg'
        if candidate.is_file():
            return candidate.read_text()
    raise FileNotFoundError(f'{package}/{kind}/{name}.msg in none of {[*prefixes, sys.prefix]}')


def _nested_types(fields):
    for _, desc in fields:
        while desc[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            desc = desc[1][0]
        if desc[0] == Nodetype.NAME:
            yield desc[1]
