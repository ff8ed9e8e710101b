"""``bag_recorder``: record topics into a rosbag2 (MCAP) bag that survives Ctrl-C.

Parameters
----------
output : str, required
    Directory of the bag to create; an existing path is refused (a bag is never overwritten).
topics : string array
    Topics to record; empty records every topic that appears (except ``/rosout`` and
    ``/parameter_events``).
exclude : string array
    Topics never recorded.
chunk_flush_period_s : double, [0.05, 60] s, default 1.0
    How often received data is written through to the file, which bounds what a SIGKILL can
    lose (``robust-control bag repair`` recovers the rest).
max_duration_s : double, [0, 1e9] s, default 0
    Stop recording after this long and complete the bag; 0 records until stopped.

On SIGINT/SIGTERM the node takes what is still queued, completes the bag, and logs its path
and the message count per topic.  ``robust-control bag record`` runs this node.

Example::

    ros2 run robust_control_ros bag_recorder --ros-args -p output:=results/run1/bag \\
        -p "topics:=['/barrier/joint_states', '/barrier/commands']"
"""
import time

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from robust_control_ros.errors import ConfigError
from robust_control_ros.ros.bag import BagRecorder
from robust_control_ros.ros.diagnostics import DiagnosticsReporter
from robust_control_ros.ros.node_main import main_for, run_node

__all__ = ['BagRecorderNode', 'record', 'main']


class BagRecorderNode(Node):
    """Node that owns one ``BagRecorder`` for its whole life.

    Keyword arguments go to ``rclpy.node.Node`` (e.g. ``parameter_overrides``).
    """

    def __init__(self, **kwargs):
        super().__init__('bag_recorder', **kwargs)
        output = self._declare(
            'output', Parameter.Type.STRING, 'a path string',
            'Directory of the bag to create; must not exist.')
        topics = self._declare(
            'topics', Parameter.Type.STRING_ARRAY, 'a list of topic names',
            'Topics to record; empty records every discovered topic.')
        exclude = self._declare(
            'exclude', Parameter.Type.STRING_ARRAY, 'a list of topic names',
            'Topics never recorded.')
        flush_period = self._declare(
            'chunk_flush_period_s', 1.0, 'a double in [0.05, 60] s',
            'Period of writing received data through to the bag file, s.',
            FloatingPointRange(from_value=0.05, to_value=60.0))
        self.max_duration_s = self._declare(
            'max_duration_s', 0.0, 'a double in [0, 1e9] s',
            'Stop recording after this long, s; 0 records until stopped.',
            FloatingPointRange(from_value=0.0, to_value=1e9))
        if not output:
            raise ConfigError('output', 'is required: the directory of the bag to create, '
                              'e.g. -p output:=results/run1/bag')
        try:
            self.recorder = BagRecorder(self, output, topics=topics or None, exclude=exclude or (),
                                        chunk_flush_period_s=flush_period)
        except FileExistsError:
            raise ConfigError('output', f'{output} exists already; give a directory that does '
                              'not exist yet (a bag is never overwritten)') from None
        except OSError as exc:
            raise ConfigError('output', f'cannot create {output}: {exc.strerror}') from None
        what = ', '.join(topics) if topics else 'all topics'
        self.get_logger().info(f'recording {what} into {self.recorder.path}')
        self.diagnostics = DiagnosticsReporter(self, 'recording')
        self.diagnostics.set_value('bag', str(self.recorder.path))
        self.create_timer(1.0, self._report_counts)

    def _report_counts(self):
        """Messages written so far, per topic and in all, on /diagnostics."""
        counts = self.recorder.counts
        for topic, n in counts.items():
            self.diagnostics.set_value(f'messages{topic}', n)
        self.diagnostics.set_value('messages_total', sum(counts.values()))

    def run(self, executor, stop):
        """Spin until a stop is requested or ``max_duration_s`` has passed, then take what is still queued."""
        end = time.monotonic() + self.max_duration_s if self.max_duration_s > 0 else float('inf')
        while not stop.is_set():
            if time.monotonic() >= end:
                self.get_logger().info(f'max_duration_s ({self.max_duration_s:g} s) reached')
                break
            executor.spin_once(timeout_sec=min(0.1, max(0.0, end - time.monotonic())))
        self.recorder.drain(executor)

    def close(self):
        """Complete the bag and report what it holds."""
        recorder = getattr(self, 'recorder', None)
        if recorder is None or recorder.closed:
            return
        recorder.close()
        counts = recorder.counts
        summary = ', '.join(f'{topic}: {n}' for topic, n in sorted(counts.items())) or 'no topics'
        self.get_logger().info(
            f'bag closed: {recorder.path} ({sum(counts.values())} messages; {summary})')

    def _declare(self, name, default, accepted, description, value_range=None):
        """Declare a read-only parameter; a value of the wrong type or range is a ConfigError."""
        kinds = {Parameter.Type.STRING: ParameterType.PARAMETER_STRING,
                 Parameter.Type.STRING_ARRAY: ParameterType.PARAMETER_STRING_ARRAY}
        descriptor = ParameterDescriptor(
            description=description, read_only=True,
            type=kinds.get(default, ParameterType.PARAMETER_DOUBLE),
            floating_point_range=[value_range] if value_range is not None else [])
        try:
            value = self.declare_parameter(name, default, descriptor).value
        except ParameterException as exc:
            raise ConfigError(name, f'must be {accepted}: {exc}') from None
        if isinstance(value, (list, tuple)):
            return [str(v) for v in value]
        return value


def record(output, *, topics=None, exclude=(), max_duration_s=0.0):
    """Run the recorder in this process until Ctrl-C, SIGTERM or ``max_duration_s`` (``robust-control bag record``).

    Parameters
    ----------
    output : str or pathlib.Path
        Bag directory to create.
    topics : list of str, optional
        Topics to record; None records every topic that appears.
    exclude : list of str
        Topics never recorded.
    max_duration_s : float
        Stop after this long, s; 0 records until stopped.

    Returns
    -------
    int
        Exit status: 0 once the bag is complete, 2 for a configuration error.
    """
    overrides = [Parameter('output', Parameter.Type.STRING, str(output)),
                 Parameter('max_duration_s', Parameter.Type.DOUBLE, float(max_duration_s))]
    if topics:
        overrides.append(Parameter('topics', Parameter.Type.STRING_ARRAY, [str(t) for t in topics]))
    if exclude:
        overrides.append(Parameter('exclude', Parameter.Type.STRING_ARRAY, [str(t) for t in exclude]))

    def bag_record():
        return BagRecorderNode(parameter_overrides=overrides)

    return run_node(bag_record, args=['robust-control'])


main = main_for(BagRecorderNode)

if __name__ == '__main__':
    main()
