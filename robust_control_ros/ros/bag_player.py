"""Playing a rosbag2 bag back onto ROS 2 topics (``robust-control bag play``), as ``ros2 bag play`` does.

Every topic is republished with its recorded type and a QoS made from the publishers' offered profiles stored
in the bag (:func:`playback_qos`).  Messages go out as the serialized CDR bytes stored in the bag, unchanged,
in the bag's order, each at its recorded receive time (or header stamp, ``header_stamps``) relative to the
start of playback, scaled by ``rate``.  With ``clock_hz`` the player publishes ``/clock`` from the bag's time,
so nodes with ``use_sim_time`` follow the bag.

Example::

    robust-control bag play results/run1/bag --rate 0.5 --topics /barrier/joint_states --clock 100
"""
import struct
import time
from dataclasses import dataclass

from builtin_interfaces.msg import Time
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Nodetype
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock

from robust_control_ros.bags import bag_typestore, inspect_bag
from robust_control_ros.errors import ConfigError
from robust_control_ros.ros.bag import DEFAULT_QOS_DEPTH, _message_class
from robust_control_ros.ros.node_main import run_node

__all__ = ['PlayOptions', 'playback_qos', 'header_stamp_reader', 'BagPlayerNode', 'play']

#: An offered duration this long (``RMW_DURATION_INFINITE`` as rosbag2 stores it) means "no limit".
_INFINITE = (9223372036, 854775807)


@dataclass
class PlayOptions:
    """Options of ``bag play`` (see ``robust-control bag play --help``).

    Attributes
    ----------
    rate : float
        Playback speed factor, > 0 (2.0 plays twice as fast).
    topics : list of str or None
        Topics to play; None plays all.
    loop : bool
        Start again at the end, until stopped.
    start_offset_s : float
        Start this far into the bag, s.
    clock_hz : float or None
        Publish ``/clock`` at this rate from the bag's time; None publishes no clock.
    header_stamps : bool
        Time messages that have a ``std_msgs/Header`` first field by its stamp instead of the receive time.
    delay_s : float
        Sleep this long after creating the publishers, s.
    wait_for_subscribers_s : float
        Wait up to this long for every topic it publishes (``/clock`` too) to have a subscriber before
        playing, s.
    wait_for_all_acked_ms : float or None
        At the end, wait up to this long until reliable subscribers acknowledged everything, ms; -1 no limit.
    """

    rate: float = 1.0
    topics: list = None
    loop: bool = False
    start_offset_s: float = 0.0
    clock_hz: float = None
    header_stamps: bool = False
    delay_s: float = 0.0
    wait_for_subscribers_s: float = 0.0
    wait_for_all_acked_ms: float = None


def playback_qos(offered, depth=DEFAULT_QOS_DEPTH):
    """QoS of a player's publisher, from the publishers' profiles stored with the topic.

    Parameters
    ----------
    offered : sequence of rosbags.interfaces.Qos
        The offered QoS profiles recorded for the topic.
    depth : int
        Least keep-last depth of a volatile topic.

    Returns
    -------
    rclpy.qos.QoSProfile
        Best effort only if every recorded publisher was best effort, transient local only if every one was
        (a reliable, volatile publisher matches every subscriber, as ``ros2 bag play``'s default does);
        deadline and lifespan when all agree on a finite value.  Keep-last with at least ``depth`` samples, so
        a burst played at the recorded pace is not overwritten before reliable subscribers took it; a
        transient-local topic keeps its recorded depth, which is what late joiners receive.

    Notes
    -----
    DDS discovery does not report a publisher's history depth: bags recorded from the graph store depth 0
    (history unknown), and then a transient-local topic gets ``depth`` too, so a subscriber that joins
    late receives up to that many of the samples played before it.
    """
    offered = list(offered)
    best_effort = bool(offered) and all(q.reliability.name == 'BEST_EFFORT' for q in offered)
    latched = bool(offered) and all(q.durability.name == 'TRANSIENT_LOCAL' for q in offered)
    recorded = max((int(q.depth) for q in offered if q.history.name == 'KEEP_LAST'), default=0)
    profile = QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=(recorded or int(depth)) if latched else max(recorded, int(depth)),
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
    for name in ('deadline', 'lifespan'):
        values = {(getattr(q, name).sec, getattr(q, name).nsec) for q in offered}
        if len(values) == 1:
            sec, nsec = values.pop()
            if (sec, nsec) not in (_INFINITE, (0, 0)):
                setattr(profile, name, Duration(seconds=sec, nanoseconds=nsec))
    return profile


def header_stamp_reader(store, msgtype):
    """A function ``cdr_bytes -> stamp_ns`` for a type whose first field is a ``std_msgs/Header``, else None.

    The stamp is the first 8 bytes after the 4-byte CDR encapsulation header (``int32 sec``,
    ``uint32 nanosec``), in the byte order the encapsulation names.
    """
    fields = store.fielddefs.get(msgtype, ((), ()))[1]
    if not fields or fields[0][1] != (Nodetype.NAME, 'std_msgs/msg/Header'):
        return None

    def stamp(raw):
        order = '<' if raw[1] & 1 else '>'
        sec, nanosec = struct.unpack_from(order + 'iI', raw, 4)
        return sec * 1_000_000_000 + nanosec
    return stamp


@dataclass
class _Track:
    """One played topic."""

    msgtype: str
    publisher: object
    stamp: object  # header stamp reader or None


class BagPlayerNode(Node):
    """Node that publishes the messages of one bag (see the module docstring).

    Parameters
    ----------
    path : pathlib.Path
        A bag rosbags reads as it is (``robust_control_ros.bags.inspect_bag`` says so).
    options : PlayOptions
    """

    def __init__(self, path, options):
        super().__init__('bag_player')
        self._path = path
        self._options = options
        self._tracks = {}
        state = inspect_bag(path, times=False)
        store = bag_typestore(state)
        wanted = set(options.topics) if options.topics else None
        for topic in state.topics:
            if wanted is not None and topic.name not in wanted:
                continue
            try:
                msg_class = _message_class(topic.msgtype)
            except (ImportError, AttributeError, ValueError) as exc:
                self.get_logger().warning(f'{topic.name}: {topic.msgtype} is not installed, not played ({exc})')
                continue
            publisher = self.create_publisher(msg_class, topic.name, playback_qos(topic.offered_qos_profiles))
            stamp = header_stamp_reader(store, topic.msgtype) if options.header_stamps else None
            self._tracks[topic.name] = _Track(topic.msgtype, publisher, stamp)
        if not self._tracks:
            raise ConfigError('topics', f'nothing to play in {path}: no topic with an installed message type')
        self._clock = None
        if options.clock_hz:
            self._clock = self.create_publisher(
                Clock, '/clock', QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.played = 0

    def run(self, executor, stop):
        """Wait for subscribers as asked, play (in a loop if asked), then wait for acknowledgements."""
        log = self.get_logger()
        options = self._options
        self._wait_for_subscribers(stop)
        if options.delay_s > 0 and stop.wait(options.delay_s):
            return
        log.info(f'playing {self._path} ({len(self._tracks)} topics) at rate {options.rate:g}')
        while not stop.is_set():
            self._play_once(stop)
            if not options.loop:
                break
        if options.wait_for_all_acked_ms is not None and not stop.is_set():
            self._wait_for_acks(stop)
        log.info(f'played {self.played} messages')

    # -- internals -------------------------------------------------------------------------

    def _play_once(self, stop):
        options = self._options
        with Reader(self._path) as reader:
            connections = [c for c in reader.connections
                           if c.topic in self._tracks and c.msgtype == self._tracks[c.topic].msgtype]
            start_ns = reader.start_time + int(options.start_offset_s * 1e9)
            anchor, wall = None, time.monotonic()
            self._next_clock = wall
            for connection, stamp, raw in reader.messages(connections=connections, start=start_ns):
                track = self._tracks.get(connection.topic)
                if track is None:
                    continue
                raw = bytes(raw)
                t = track.stamp(raw) if track.stamp is not None else stamp
                if anchor is None:
                    anchor = t if options.header_stamps else start_ns
                due = wall + (t - anchor) / 1e9 / options.rate
                if not self._wait_until(due, stop, anchor, wall):
                    return
                track.publisher.publish(raw)
                self.played += 1

    def _wait_until(self, due, stop, anchor, wall):
        """Sleep until ``due`` (monotonic s), publishing ``/clock`` on the way; False if stopped."""
        while not stop.is_set():
            now = time.monotonic()
            wake = due
            if self._clock is not None:
                if now >= self._next_clock:
                    bag_ns = (anchor or 0) + int((now - wall) * self._options.rate * 1e9)
                    sec, nanosec = divmod(bag_ns, 1_000_000_000)
                    self._clock.publish(Clock(clock=Time(sec=sec, nanosec=nanosec)))
                    self._next_clock = max(self._next_clock + 1.0 / self._options.clock_hz, now)
                wake = min(due, self._next_clock)
            if now >= due:
                return True
            stop.wait(wake - now)
        return False

    def _wait_for_subscribers(self, stop):
        limit = self._options.wait_for_subscribers_s
        if limit <= 0:
            return
        deadline = time.monotonic() + limit
        publishers = [track.publisher for track in self._tracks.values()]
        publishers += [self._clock] if self._clock is not None else []
        while not stop.is_set():
            waiting = [p.topic_name for p in publishers if p.get_subscription_count() < 1]
            if not waiting:
                return
            if time.monotonic() > deadline:
                self.get_logger().warning(f'no subscriber after {limit:g} s on {", ".join(waiting)}; playing anyway')
                return
            stop.wait(0.05)

    def _wait_for_acks(self, stop):
        ms = self._options.wait_for_all_acked_ms
        deadline = time.monotonic() + ms / 1e3 if ms >= 0 else float('inf')
        pending = [track.publisher for track in self._tracks.values()]
        while pending and not stop.is_set():
            pending = [p for p in pending if not p.wait_for_all_acked(Duration(seconds=0.1))]
            if pending and time.monotonic() > deadline:
                self.get_logger().warning(
                    f'not all messages acknowledged on {", ".join(p.topic_name for p in pending)} after {ms:g} ms')
                return


def play(path, options):
    """Play the bag at ``path`` in this process until it ends (or, with ``loop``, Ctrl-C).

    Parameters
    ----------
    path : pathlib.Path
        A healthy bag.
    options : PlayOptions

    Returns
    -------
    int
        Exit status: 0, or 2 for a configuration error (nothing playable).
    """
    def bag_play():
        return BagPlayerNode(path, options)

    return run_node(bag_play, args=['robust-control'])
