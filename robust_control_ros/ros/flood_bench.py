"""What a flood of commands costs a plant: the barrier plant simulator's CPU use without and with one.

The plant simulator runs alone (scenario ``barrier_open``, namespace ``/barrier``; without a controller it
waits ``plant.command_wait`` each period, then steps).  Its CPU use is read from ``/proc/<pid>/stat`` over a
quiet window, then over a window while this process publishes valid zero-duty commands on
``/barrier/commands`` at ``rate_hz``, reliable, keep-last 10, as a foreign node would.  The plant keeps only the
newest command, as its serialised bytes, and decodes one per period (docs/interfaces.md), so what is left is
rclpy's take and callback per message.  Used by ``robust-control bench`` (docs/performance.md, "Command floods").

Run by hand::

    python -m robust_control_ros.ros.flood_bench --rate 10000 --window 8 [--duty nan]
"""
import argparse
import json
import os
import subprocess
import sys
import time

__all__ = ['STARTUP_TIMEOUT_S', 'SETTLE_S', 'measure_flood', 'main']

#: Seconds allowed for the plant to start (numba kernels, DDS matching): its first joint_states.
STARTUP_TIMEOUT_S = 90.0
#: Seconds after the first joint_states before the quiet window (the plant's start-up work settles).
SETTLE_S = 2.0


def _cpu_s(pid):
    """CPU time (user + system) of process ``pid``, s."""
    fields = open(f'/proc/{pid}/stat').read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _cpu_share(pid, window_s, during=None):
    """Share of one core process ``pid`` used over ``window_s`` s (``during()`` called repeatedly meanwhile)."""
    c0, t0 = _cpu_s(pid), time.monotonic()
    while time.monotonic() - t0 < window_s:
        if during is None:
            time.sleep(0.05)
        else:
            during()
    return (_cpu_s(pid) - c0) / (time.monotonic() - t0)


def measure_flood(rate_hz=10000.0, window_s=8.0, duty=0.0):
    """The plant's CPU share (of one core) quiet and under a ``rate_hz`` flood of ``[duty]`` commands (NaN: a flood
    the plant must refuse); the rate reached."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from robust_control_ros.barrier import topics
    from robust_control_ros.ros.conversions import to_multiarray

    plant = subprocess.Popen([sys.executable, '-m', 'robust_control_ros.nodes.plant_simulator', '--ros-args',
                              '-r', '__ns:=/barrier', '-p', 'scenario:=barrier_open'],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    context = rclpy.Context()
    rclpy.init(args=[], context=context)
    node = rclpy.create_node('flood_bench_publisher', context=context)
    try:
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
        publisher = node.create_publisher(Float64MultiArray, '/barrier/commands', qos)
        msg = to_multiarray([duty], topics.COMMAND_LABELS)
        seen = []
        node.create_subscription(JointState, '/barrier/joint_states', seen.append, 1)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while not seen and plant.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        if not seen:
            raise RuntimeError(f'plant_simulator did not publish within {STARTUP_TIMEOUT_S:g} s '
                               f'(exit status {plant.poll()})')
        time.sleep(SETTLE_S)
        quiet = _cpu_share(plant.pid, window_s)
        sent = {'n': 0, 't0': time.monotonic()}

        def flood():
            publisher.publish(msg)
            sent['n'] += 1
            while time.monotonic() < sent['t0'] + sent['n'] / rate_hz:
                pass

        flooded = _cpu_share(plant.pid, window_s, flood)
        reached = sent['n'] / (time.monotonic() - sent['t0'])
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        plant.terminate()
        try:
            plant.wait(timeout=15.0)
        except subprocess.TimeoutExpired:
            plant.kill()
            plant.wait()
    return {'rate_hz': rate_hz, 'duty': duty, 'reached_hz': round(reached, 1), 'plant_cpu_quiet_percent': round(100 * quiet, 1),
            'plant_cpu_flooded_percent': round(100 * flooded, 1),
            'cpu_us_per_message': round(1e6 * max(flooded - quiet, 0.0) / max(reached, 1.0), 1)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rate', type=float, default=10000.0, help='flood rate, messages/s (default 10000)')
    parser.add_argument('--window', type=float, default=8.0, help='length of each measuring window, s (default 8)')
    parser.add_argument('--duty', type=float, default=0.0, help='the commands\' duty (default 0; nan: refused ones)')
    args = parser.parse_args(argv)
    print(json.dumps(measure_flood(args.rate, args.window, args.duty)))
    return 0


if __name__ == '__main__':
    sys.exit(main())
