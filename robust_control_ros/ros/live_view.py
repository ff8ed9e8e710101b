"""A live view of a running system in Foxglove: its topics forwarded to a Foxglove WebSocket server.

:class:`LiveView` subscribes to the topics of one namespace that a user looks at during a run (every
std_msgs/Float64MultiArray with its labelled layout, sensor_msgs/JointState, sensor_msgs/Image) and to
``/diagnostics``, and hands each message on as it arrived: serialized CDR (``raw=True``), never deserialized,
so a 1 kHz stream costs one callback and one copy per message.  The server is the one of the ``foxglove``
package (foxglove-sdk); Foxglove (desktop or web app) connects to ``ws://127.0.0.1:<port>`` with "Open
connection" → "Foxglove WebSocket", and the layouts in ``config/foxglove/`` arrange the plots of each system
(docs/live_view.md).

Each channel is advertised with message encoding ``cdr`` and schema encoding ``ros2msg``: the full message
definition, nested types concatenated, taken from the same rosbags typestore (:data:`robust_control_ros.bags.
TYPESTORE`) from which the bag recorder (:mod:`robust_control_ros.ros.bag`) writes the schemas of its MCAP
files, so a topic looks the same live and in a bag.

A live view never holds up the loop it shows: it subscribes best effort (a best-effort reader matches reliable
and best-effort publishers alike and never asks for a retransmission), with a short queue, and drops what it
cannot take.  A topic that appears later (a node started after the view) is picked up by a graph query every
``discovery_period_s``.
"""
import functools
import sys

import foxglove
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.typesys import get_typestore
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float64MultiArray

from robust_control_ros.bags import TYPESTORE
from robust_control_ros.errors import ConfigError

__all__ = ['DEFAULT_PORT', 'DIAGNOSTICS_TOPIC', 'HOST', 'STREAMED_TYPES', 'LiveView', 'live_view_command',
           'message_schema']

#: Address the server listens on: this host only (a live view is not meant to be reachable from the network).
HOST = '127.0.0.1'

#: Port of the server unless told otherwise (Foxglove's default for a WebSocket connection); 0 picks a free one.
DEFAULT_PORT = 8765

#: The one topic outside the namespace that is streamed: every node's status, 1 Hz.
DIAGNOSTICS_TOPIC = '/diagnostics'

#: Message types streamed from the namespace, with their rclpy classes (rclpy needs the class for the type
#: support even when it hands over raw bytes).
STREAMED_TYPES = {
    'std_msgs/msg/Float64MultiArray': Float64MultiArray,
    'sensor_msgs/msg/JointState': JointState,
    'sensor_msgs/msg/Image': Image,
    'diagnostic_msgs/msg/DiagnosticArray': DiagnosticArray,
}

#: Queue of each subscription: a short one, as the view shows the present and may drop what it cannot take.
_QUEUE_DEPTH = 10

#: Best effort matches every publisher, never makes a reliable writer resend, and never waits.
_LIVE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=_QUEUE_DEPTH,
                       reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)


def message_schema(msgtype, typestore=None):
    """The ``ros2msg`` schema of a message type: its definition with the nested types' concatenated.

    Parameters
    ----------
    msgtype : str
        ``'pkg/msg/Name'``, a type of the Kilted typestore.
    typestore : rosbags.typesys.store.Typestore, optional
        Store to take it from; the recorder's (:data:`robust_control_ros.bags.TYPESTORE`) if None.

    Returns
    -------
    foxglove.Schema
        Named ``msgtype``, encoding ``ros2msg``, data the UTF-8 text that the recorder stores with the topic's
        connection in an MCAP bag (``=====`` separators, ``MSG: pkg/Name`` headers).
    """
    store = typestore if typestore is not None else get_typestore(TYPESTORE)
    text, _ = store.generate_msgdef(msgtype, ros_version=2)
    return foxglove.Schema(name=msgtype, encoding='ros2msg', data=text.encode('utf-8'))


def live_view_command(namespace, port=DEFAULT_PORT):
    """Command line that starts the ``live_view`` node as a process next to a run.

    Parameters
    ----------
    namespace : str
        Namespace of the system to show, absolute (``'/barrier'``).
    port : int
        TCP port of the server in [0, 65535]; 0 lets the node pick a free one (it prints the one it took).

    Returns
    -------
    list of str
        ``argv`` for ``subprocess.Popen``: this interpreter running ``robust_control_ros.nodes.live_view``.

    Raises
    ------
    robust_control_ros.errors.ConfigError
        The namespace is not absolute, or the port is out of range.
    """
    namespace = str(namespace)
    if not namespace.startswith('/'):
        raise ConfigError('namespace', f'must be absolute (start with /), got {namespace!r}')
    port = _port(port)
    return [sys.executable, '-m', 'robust_control_ros.nodes.live_view', '--ros-args',
            '-r', f'__ns:={namespace}', '-p', f'port:={port}']


class LiveView:
    """Forward the topics of a node's namespace to a Foxglove WebSocket server.

    Parameters
    ----------
    node : rclpy.node.Node
        Owns the subscriptions and the discovery timer; its namespace is the one shown, its executor must be
        spun by the owner.
    port : int
        TCP port in [0, 65535] on :data:`HOST`; 0 picks a free one (:attr:`port` says which).
    discovery_period_s : float
        Period of the graph query that finds new topics, in (0, 60] s.

    Raises
    ------
    robust_control_ros.errors.ConfigError
        The port is out of range or taken (field ``port``), or the period is out of range.

    Notes
    -----
    Topics streamed: those under the namespace (all topics for ``/``) whose type is one of
    :data:`STREAMED_TYPES`, hidden ones (a part starting with ``_``) left out, and :data:`DIAGNOSTICS_TOPIC`.
    A topic published with several types is streamed with the first of them that is streamed at all.  Each
    message is logged with its receive time on the node's clock, ns.
    """

    def __init__(self, node, *, port=DEFAULT_PORT, discovery_period_s=1.0):
        port = _port(port)
        if not 0.0 < float(discovery_period_s) <= 60.0:
            raise ConfigError('discovery_period_s', f'must be in (0, 60] s, got {discovery_period_s}')
        self._node = node
        namespace = node.get_namespace()
        self._prefix = '/' if namespace == '/' else namespace.rstrip('/') + '/'
        self._typestore = get_typestore(TYPESTORE)
        self._context = foxglove.Context()
        self._channels = {}
        self._subscriptions = []
        try:
            self._server = foxglove.start_server(name=f'robust_control_ros {namespace}', host=HOST, port=port,
                                                 context=self._context)
        except RuntimeError as exc:
            if 'in use' in str(exc):
                raise ConfigError('port', f'{HOST}:{port} is in use (another live view?); give another one '
                                  'with -p port:=N, or -p port:=0 for a free one') from None
            raise ConfigError('port', f'cannot serve on {HOST}:{port}: {exc}') from None
        self._timer = node.create_timer(float(discovery_period_s), self.discover)
        self.discover()

    @property
    def port(self):
        """int: the TCP port the server listens on."""
        return self._server.port

    @property
    def url(self):
        """str: the address to open in Foxglove, ``ws://127.0.0.1:<port>``."""
        return f'ws://{HOST}:{self.port}'

    @property
    def topics(self):
        """dict of str to str: the topics streamed so far and their types."""
        return {topic: channel.schema_name() for topic, channel in self._channels.items()}

    def discover(self):
        """Stream the topics that appeared since the last pass (called by the discovery timer)."""
        if self._server is None:
            return
        for topic, types in self._node.get_topic_names_and_types():
            if topic in self._channels or not self._selected(topic):
                continue
            msgtype = next((t for t in types if t in STREAMED_TYPES), None)
            if msgtype is not None:
                self._start(topic, msgtype)

    def close(self):
        """Stop streaming and stop the server.  Idempotent."""
        if self._server is None:
            return
        self._node.destroy_timer(self._timer)
        for subscription in self._subscriptions:
            self._node.destroy_subscription(subscription)
        self._subscriptions = []
        for channel in self._channels.values():
            channel.close()
        server, self._server = self._server, None
        server.stop()

    # -- internals -------------------------------------------------------------------------

    def _selected(self, topic):
        if topic == DIAGNOSTICS_TOPIC:
            return True
        if not topic.startswith(self._prefix):
            return False
        return not any(part.startswith('_') for part in topic.split('/'))

    def _start(self, topic, msgtype):
        channel = foxglove.Channel(topic, schema=message_schema(msgtype, self._typestore),
                                   message_encoding='cdr', context=self._context)
        self._channels[topic] = channel
        self._subscriptions.append(self._node.create_subscription(
            STREAMED_TYPES[msgtype], topic, functools.partial(self._forward, channel), _LIVE_QOS, raw=True))
        self._node.get_logger().info(f'streaming {topic} [{msgtype}]')

    def _forward(self, channel, data):
        if channel.has_sinks():
            channel.log(data, log_time=self._node.get_clock().now().nanoseconds)


def _port(port):
    try:
        value = int(port)
    except (TypeError, ValueError):
        raise ConfigError('port', f'must be an integer in [0, 65535], got {port!r}') from None
    if not 0 <= value <= 65535 or value != port:
        raise ConfigError('port', f'must be an integer in [0, 65535], got {port!r}')
    return value
