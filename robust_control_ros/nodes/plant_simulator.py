"""plant_simulator: a simulated plant behind the same topics as the hardware bridge.

The parameter ``plant.model`` picks the plant (the boom barrier now).  The barrier simulator is
the clock of the loop, as the mains is on the real driver: every period T it publishes the
measurement of t_k on ``joint_states``, waits up to ``plant.command_wait`` for the controller's
reply on ``commands``, integrates the period [t_k, t_k + T) with that duty (the gate of eq. (13)
turns on only in the last δT of the half-wave, so a reply within a few ms is in time), and
publishes the ground truth of the period on ``plant_state``.  A reply that comes later is held
for the next period and counted as late; no valid command within ``plant.command_timeout`` gives
duty 0, the safe output of a unidirectional driver.
"""
import math
import time

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from robust_control_ros.barrier import topics
from robust_control_ros.barrier.configure import build_plant, resolve_plant, unflatten
from robust_control_ros.barrier.params import BarrierParams
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.ros.conversions import from_multiarray, ns_to_stamp, to_joint_state, to_multiarray
from robust_control_ros.ros.diagnostics import DiagnosticsReporter
from robust_control_ros.ros.latency import LatencyWindow
from robust_control_ros.ros.node_main import main_for
from robust_control_ros.ros.scenario_params import declare_scenario_parameters
from robust_control_ros.ros.timing import FixedRateLoop, LoopStats
from robust_control_ros.ros.watchdog import InputWatchdog

#: Publishers keep 10 samples so a recorder that falls behind for a moment loses nothing;
#: the command subscription keeps only the newest sample, since an older duty is never applied.
PUBLISH_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
CONTROL_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)


class PlantSimulator(Node):
    """ROS adapter of :class:`robust_control_ros.barrier.plant.BarrierPlant`."""

    def __init__(self):
        super().__init__('plant_simulator')
        scenario, values = declare_scenario_parameters(self, 'plant_simulator')
        if values['plant.model'] != 'barrier':
            raise ConfigError('plant.model', f'unsupported model {values["plant.model"]!r} (available: barrier)')
        self.params = BarrierParams.from_mapping(unflatten(values, 'params'), where='params')
        self.config = resolve_plant(unflatten(values, 'plant'))
        self.plant = build_plant(self.params, self.config)
        self._warm_up()
        self.period = self.params.T
        self.command_wait = self.config['command_wait']
        self.watchdog = InputWatchdog('commands', self.config['command_timeout'], armed=False)

        self.joint_pub = self.create_publisher(JointState, 'joint_states', PUBLISH_QOS)
        self.state_pub = self.create_publisher(Float64MultiArray, 'plant_state', PUBLISH_QOS)
        self.create_subscription(Float64MultiArray, 'commands', self.on_command, CONTROL_QOS)

        self.stats = LoopStats(self.period)
        self.diagnostics = DiagnosticsReporter(self, 'plant')
        self.diagnostics.add_loop('loop', self.stats)
        self.diagnostics.add_watchdog(self.watchdog)

        self._delta = 0.0          # last valid duty, held until replaced
        self._fresh = False        # a command arrived since the last measurement
        self._commands_seen = False
        self._late_commands = 0
        self._published_ns = None  # monotonic time of the last joint_states publish
        self._last_record = None   # PeriodRecord of the last integrated period
        self.reply_latency = LatencyWindow()
        self.get_logger().info(
            f'barrier plant ({self.config["mode"]}, {self.config["n_sub"]} sub-steps) at '
            f'{1.0 / self.period:.0f} Hz, scenario {scenario.name}')

    def _warm_up(self):
        """Compile the per-period integrator before the loop starts (numba JIT), on a throwaway copy."""
        build_plant(self.params, self.config).step(0.0)

    def on_command(self, msg):
        try:
            delta = float(from_multiarray(msg, len(topics.COMMAND_LABELS), field='commands')[0])
            if not 0.0 <= delta <= 1.0:
                raise CommandError(f'commands.delta must be in [0, 1], got {delta:g}')
        except CommandError as exc:
            self._delta = 0.0
            self.diagnostics.fault('rejected_command', f'{exc}; duty set to 0')
            return
        now_ns = time.monotonic_ns()
        if not self._fresh and self._published_ns is not None:
            self.reply_latency.add(now_ns - self._published_ns)
            if self.reply_latency.count % 10 == 0:
                for key, value in self.reply_latency.snapshot('reply_latency').items():
                    self.diagnostics.set_value(key, value)
        self._delta = delta
        self._fresh = True
        self._commands_seen = True
        self.watchdog.feed(time.monotonic())

    def run(self, executor, stop):
        self._executor = executor
        self._stop = stop
        FixedRateLoop(self.period, self.on_tick, executor=executor, stop=stop, stats=self.stats).run()

    def on_tick(self, k, deadline_ns):
        state = self.plant.state
        measured = self.plant.measure()
        stamp_ns = self.get_clock().now().nanoseconds
        self._fresh = False
        self.joint_pub.publish(to_joint_state(
            ns_to_stamp(stamp_ns), topics.JOINT_NAMES,
            position=[measured.theta_m, measured.theta_m * self.params.N_g],
            velocity=[measured.omega_m, measured.omega_m * self.params.N_g],
            effort=[self._last_motor_torque(), self._last_motor_torque() * self.params.eta / self.params.N_g]))
        self._published_ns = time.monotonic_ns()

        wait_until = time.monotonic() + self.command_wait
        while not self._fresh and not self._stop.is_set():
            remaining = wait_until - time.monotonic()
            if remaining <= 0.0:
                break
            self._executor.spin_once(timeout_sec=remaining)
        if self._commands_seen and not self._fresh:
            self._late_commands += 1
            self.diagnostics.set_value('late_commands', self._late_commands)
        delta = self._delta
        if self._commands_seen and self.watchdog.is_stale(time.monotonic()):
            delta = 0.0
        record = self.plant.step(delta)
        self._last_record = record
        impact = record.impact
        self.state_pub.publish(to_multiarray([
            stamp_ns * 1e-9, state.t, state.theta_m, state.omega_m, state.theta_bar, state.omega_bar,
            record.delta_applied, record.i_mean, record.i_max, record.u_a_mean, record.e_a,
            topics.CONTACT_CODES[state.contact],
            impact.t if impact is not None else math.nan, impact.omega_bar if impact is not None else math.nan,
        ], topics.PLANT_STATE_LABELS))

    def _last_motor_torque(self):
        """k_t times the mean current of the last period, N m (0 before the first period)."""
        return self.params.k_t * self._last_record.i_mean if self._last_record is not None else 0.0


main = main_for(PlantSimulator)

if __name__ == '__main__':
    main()
