"""How many messages per second the scenario runner's recorder takes without losing one, by executor.

A publisher process sends ``topics`` labelled arrays (30 doubles, the size of an RA-PKM ``plant_state``) at
``rate_hz`` each, reliable, keep-last 10 as the nodes publish; this process records them with
:class:`~robust_control_ros.ros.bag.BagRecorder` on the executor of :mod:`robust_control_ros.ros.executors`.
The result counts what was offered and what reached the bag, and the recorder's CPU time per message.  Used by
``robust-control bench`` (docs/performance.md, "Recording").

Run by hand::

    python -m robust_control_ros.ros.recording_bench events 1000 --topics 4 --duration 5
"""
import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ['MESSAGE_SIZE', 'SETTLE_S', 'publish', 'measure_recording', 'main']

#: Doubles per message: an RA-PKM plant_state row.
MESSAGE_SIZE = 30
#: Seconds the publisher waits for the recorder to subscribe before it starts sending.
SETTLE_S = 3.0


def _cpu_s():
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def publish(rate_hz, duration_s, topics, prefix):
    """Publisher side (child process): ``topics`` streams at ``rate_hz`` for ``duration_s``; prints the count."""
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray

    rclpy.init(args=[])
    node = rclpy.create_node('recording_bench_publisher')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
    publishers = [node.create_publisher(Float64MultiArray, f'{prefix}/t{i}', qos) for i in range(topics)]
    msg = Float64MultiArray()
    msg.data = [0.0] * MESSAGE_SIZE
    time.sleep(SETTLE_S)
    start = time.monotonic()
    k = 0
    while time.monotonic() - start < duration_s:
        msg.data[0] = float(k)
        for publisher in publishers:
            publisher.publish(msg)
        k += 1
        while time.monotonic() < start + k / rate_hz:
            pass
    print(json.dumps({'published_per_topic': k}), flush=True)
    time.sleep(1.0)                      # let the reliable writers deliver what is still in flight
    node.destroy_node()
    rclpy.try_shutdown()


def measure_recording(kind, rate_hz, duration_s=5.0, topics=4):
    """Record a publisher of ``topics`` streams at ``rate_hz`` with executor ``kind`` (``events`` / ``single``).

    Returns
    -------
    dict
        ``offered`` and ``recorded`` messages, ``lost``, ``offered_per_s``, ``cpu_us_per_message`` (the
        recorder's process CPU time over the messages it recorded) and the executor ``kind``.
    """
    import rclpy
    from rclpy.logging import LoggingSeverity

    from robust_control_ros.ros.bag import BagRecorder
    from robust_control_ros.ros.executors import make_executor

    prefix = f'/recording_bench_{os.getpid()}'
    child = subprocess.Popen([sys.executable, '-m', 'robust_control_ros.ros.recording_bench', 'publish',
                              str(rate_hz), '--duration', str(duration_s), '--topics', str(topics),
                              '--prefix', prefix], stdout=subprocess.PIPE, text=True)
    context = rclpy.Context()
    rclpy.init(context=context, args=[])
    node = rclpy.create_node('recording_bench_recorder', context=context)
    node.get_logger().set_level(LoggingSeverity.WARN)
    executor = make_executor(context, kind)
    executor.add_node(node)
    with tempfile.TemporaryDirectory() as tmp:
        recorder = BagRecorder(node, Path(tmp) / 'bag', topics=[f'{prefix}/t{i}' for i in range(topics)])
        deadline = time.monotonic() + SETTLE_S + duration_s + 30.0
        cpu0 = None
        while child.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            if cpu0 is None and sum(recorder.counts.values()) > 0:
                cpu0 = _cpu_s()
        recorder.drain(executor)
        cpu = _cpu_s() - (cpu0 if cpu0 is not None else _cpu_s())
        recorded = sum(recorder.counts.values())
        recorder.close()
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    out, _ = child.communicate(timeout=30.0)
    offered = json.loads(out.strip().splitlines()[-1])['published_per_topic'] * topics
    return {'kind': kind, 'offered': offered, 'recorded': recorded, 'lost': offered - recorded,
            'offered_per_s': offered / duration_s, 'cpu_us_per_message': cpu / max(recorded, 1) * 1e6}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('kind', choices=('events', 'single', 'publish'))
    parser.add_argument('rate', type=float, help='messages per second per topic')
    parser.add_argument('--duration', type=float, default=5.0)
    parser.add_argument('--topics', type=int, default=4)
    parser.add_argument('--prefix', default='/recording_bench')
    args = parser.parse_args(argv)
    if args.kind == 'publish':
        publish(args.rate, args.duration, args.topics, args.prefix)
    else:
        print(json.dumps(measure_recording(args.kind, args.rate, args.duration, args.topics), indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
