"""``live_view``: stream a system's topics to Foxglove over a WebSocket on this host.

Parameters
----------
port : integer, [0, 65535], default 8765
    TCP port of the Foxglove WebSocket server on 127.0.0.1; 0 picks a free one.  A port in use is refused
    with one line and exit status 2.

The node streams the labelled Float64MultiArray, JointState and Image topics of its namespace and
``/diagnostics`` (:mod:`robust_control_ros.ros.live_view`), picks up topics that appear later, and prints
``live view: ws://127.0.0.1:<port>`` once the server listens.  In Foxglove: "Open connection" → "Foxglove
WebSocket" → that address; then import the system's layout from ``config/foxglove/`` (docs/live_view.md).

Example::

    ros2 run robust_control_ros live_view --ros-args -r __ns:=/barrier -p port:=8765
"""
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import ParameterException
from rclpy.node import Node

from robust_control_ros.errors import ConfigError
from robust_control_ros.ros.live_view import DEFAULT_PORT, LiveView
from robust_control_ros.ros.node_main import main_for

__all__ = ['LiveViewNode', 'main']


class LiveViewNode(Node):
    """Node that owns one ``LiveView`` for its whole life.

    Keyword arguments go to ``rclpy.node.Node`` (e.g. ``parameter_overrides``).
    """

    def __init__(self, **kwargs):
        super().__init__('live_view', **kwargs)
        descriptor = ParameterDescriptor(
            description='TCP port of the Foxglove WebSocket server on 127.0.0.1; 0 picks a free one.',
            type=ParameterType.PARAMETER_INTEGER, read_only=True,
            integer_range=[IntegerRange(from_value=0, to_value=65535, step=1)])
        try:
            port = self.declare_parameter('port', DEFAULT_PORT, descriptor).value
        except ParameterException as exc:
            raise ConfigError('port', f'must be an integer in [0, 65535]: {exc}') from None
        self.live_view = LiveView(self, port=port)
        print(f'live view: {self.live_view.url}', flush=True)

    def close(self):
        """Stop the server."""
        live_view = getattr(self, 'live_view', None)
        if live_view is not None:
            live_view.close()


main = main_for(LiveViewNode)

if __name__ == '__main__':
    main()
