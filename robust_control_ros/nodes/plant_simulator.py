"""plant_simulator: a simulated plant behind the same topics as the hardware bridge.

The parameter ``plant.model`` picks the plant: ``barrier``, ``pmsm``, ``ra_pkm``, ``visual_servo`` or ``dc_rig``
(one module per system in :mod:`robust_control_ros.ros.plants`).  The simulator is the clock of the loop, as the
mains is on the barrier's driver and the PWM carrier on a drive: every period it publishes the
measurement of t_k on ``joint_states`` (and what else the model measures), waits up to
``plant.command_wait`` for the controller's reply on ``commands``, integrates the period
[t_k, t_k + T) with that command held, and publishes the ground truth of the period on
``plant_state``.  A reply that comes later is held for the next period and counted as late
(``late_commands`` on /diagnostics, counted from the last ``~/reset`` of a model that has one).  A model
with ``plant_clock`` (barrier, PMSM, RA-PKM, visual servo) stamps each measurement with its plant time (the
time of the first period plus k periods), so the controller's trajectory time is exact even when a round trip
takes longer than a period, a tick wakes late or deadlines are skipped and the loop falls behind the wall clock
(``realtime_factor`` on /diagnostics: plant time over wall time); the identification rig stamps with the wall
clock (its estimators read the rig's own time).
A rejected command (non-finite, wrong size, out of range) is
replaced by the model's safe command at once, and no valid command within
``plant.command_timeout`` gives the safe command too (zero duty, zero voltage).

The commands are taken from one publisher only (:class:`robust_control_ros.source_lock.SourceLock`): the
scenario's controller as the ROS graph names it, else the first publisher to send.  A message of any other
publisher is dropped before anything else (never applied, never counted as the reply the loop waits for),
counted (``commands.refused``, ``fault.foreign_commands``) and reported as a WARN naming the publisher.
``~/reset`` frees the lock, and so does the publisher taken leaving the graph (a restarted controller).

The work a flood of commands can cause is bounded: the subscription takes each message as its serialised
bytes and keeps only the newest; the loop decodes one message per period, the one it applies.  A flood
costs the take and a short callback per message, not a deserialisation, a decode and a fault report each.
"""
import time

from rclpy.node import Node
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray

from robust_control_ros import systems
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.ros.diagnostics import DiagnosticsReporter, locked_subscription, scenario_peers
from robust_control_ros.ros.latency import LatencyWindow
from robust_control_ros.ros.node_main import DEFERRED_SERVICES, main_for, open_services
from robust_control_ros.ros.qos import CONTROL_QOS, PUBLISH_QOS
from robust_control_ros.ros.scenario_params import declare_scenario_parameters
from robust_control_ros.ros.timing import FixedRateLoop, LoopStats
from robust_control_ros.ros.watchdog import InputWatchdog

__all__ = ['PlantSimulator', 'MODELS', 'COMPOSED_MODELS', 'main']


#: ``plant.model`` -> the class behind it ("module:Class", from the registry of systems), imported only when
#: chosen.  A model holds ``period``, ``command_wait``, ``command_timeout``, ``safe_command``, optionally
#: ``plant_clock``, and ``describe()``, ``decode_command(msg)`` (CommandError for a bad one),
#: ``publish_measurement(stamp_ns)``, ``step(command, stamp_ns)`` (:class:`robust_control_ros.systems.PlantModel`);
#: it creates its own publishers and services on the node it is given.
MODELS = systems.plant_models()
#: The plant models of the systems that run in a composed loop (the identification rig's ``dc_rig`` among them).
COMPOSED_MODELS = tuple(dict.fromkeys(model for s in systems.SYSTEMS if s.composed for model in s.plant_models))


def _model_class(name):
    if name not in MODELS:
        raise ConfigError('plant.model', f'unsupported model {name!r} (available: {", ".join(MODELS)})')
    return systems.resolve(MODELS[name])


class PlantSimulator(Node):
    """The lock-step loop around one plant model (see the module docstring).

    Parameters
    ----------
    composed : robust_control_ros.ros.composed.ComposedLoop, optional
        The plant of a composed loop: the loop process runs the model's core, this node keeps the services,
        parameters, outputs and diagnostics; no ``commands`` subscription.  None (default): the node's own loop.
    """

    def __init__(self, composed=None):
        super().__init__('plant_simulator', **DEFERRED_SERVICES)
        # every parameter is the model of the running plant: read-only, so `ros2 param set` is refused with the
        # reason instead of answered "successful" and ignored (the plant has no use for a change at run time)
        scenario, values = declare_scenario_parameters(self, 'plant_simulator', read_only_prefixes=('',))
        self.parameter_values = values
        self.diagnostics = DiagnosticsReporter(self, 'plant')
        model = values['plant.model']
        if composed is None:
            self.model = _model_class(model)(self, values, PUBLISH_QOS)
        elif model in COMPOSED_MODELS:
            self.model = _model_class(model)(self, values, PUBLISH_QOS, composed=composed)
        else:
            raise ConfigError('plant.model', f'{model!r} does not run in a composed loop yet (composed: '
                                             f'{", ".join(COMPOSED_MODELS)}); run it with execution separate')
        self.period = self.model.period
        self.command_wait = self.model.command_wait
        self.watchdog = InputWatchdog('commands', self.model.command_timeout, armed=False)
        # the model is built (its integrator compiled); the services go before the commands subscription: with
        # the events executor, parameter services created after it slowed the lock-step loop's replies
        open_services(self, hold=composed is not None)
        self.source_lock = None
        if composed is None:
            self.source_lock = locked_subscription(self, self.diagnostics, Float64MultiArray, 'commands',
                                                   self.on_command, CONTROL_QOS, scenario_peers(self, scenario),
                                                   raw=True)
        else:
            composed.attach('plant', self.diagnostics, on_reset=self.restart_counts)

        self.stats = LoopStats(self.period) if composed is None else composed.stats
        self.diagnostics.add_loop('loop', self.stats)
        self.diagnostics.add_watchdog(self.watchdog)

        self._command = self.model.safe_command  # last valid command, held until replaced
        self._pending = None                     # the newest command message not yet decoded (bytes)
        self._fresh = False                      # a command arrived since the last measurement
        self._commands_seen = False
        self._late_commands = 0
        self._published_ns = None                # monotonic time of the last measurement publish
        self._ticks = 0                          # periods integrated so far
        self._first_stamp_ns = None              # ROS time of the first tick
        self.reply_latency = LatencyWindow()
        self.get_logger().info(f'{self.model.describe()} at {1.0 / self.period:.0f} Hz, scenario {scenario.name}')

    def on_command(self, data):
        """Keep the newest command message of the publisher taken as it came (serialised); :meth:`_take_command`
        decodes it.  Another publisher's never gets here (the lock counts it)."""
        if not self._fresh and self._published_ns is not None:
            self.reply_latency.add(time.monotonic_ns() - self._published_ns)
        self._pending = data
        self._fresh = True

    def _take_command(self):
        """Decode the newest command message, if one came: it replaces the held command, a bad one by the safe
        command (the fault counted once for the period)."""
        if self._pending is None:
            return
        data, self._pending = self._pending, None
        try:
            command = self.model.decode_command(deserialize_message(data, Float64MultiArray))
        except CommandError as exc:
            self._command = self.model.safe_command
            self.diagnostics.fault('rejected_command', f'{exc}; safe command {self.model.safe_command} applied')
            return
        except Exception as exc:  # bytes that are not a Float64MultiArray
            self._command = self.model.safe_command
            self.diagnostics.fault('rejected_command', f'commands: undecodable message ({type(exc).__name__}); '
                                   f'safe command {self.model.safe_command} applied')
            return
        self._command = command
        self._commands_seen = True
        self.watchdog.feed(time.monotonic())
        if self.reply_latency.count and self.reply_latency.count % 10 == 0:
            for key, value in self.reply_latency.snapshot('reply_latency').items():
                self.diagnostics.set_value(key, value)

    def restart_counts(self):
        """Count late replies from here on: a model calls this when ``~/reset`` starts a new experiment, so the
        replies that came late while the nodes were still matching over DDS (warm-up) are not the experiment's.
        The commands' publisher is chosen anew (a controller restarted since has another GID)."""
        if self.source_lock is not None:
            self.source_lock.reset()
        self._late_commands = 0
        self.diagnostics.set_value('late_commands', 0)

    def run(self, executor, stop):
        self._executor = executor
        self._stop = stop
        try:
            FixedRateLoop(self.period, self.on_tick, executor=executor, stop=stop, stats=self.stats).run()
        finally:
            self.diagnostics.publish_final()     # the whole run's figures, for a recorder still listening

    def on_tick(self, k, deadline_ns):
        now_ns = self.get_clock().now().nanoseconds
        if self._first_stamp_ns is None:
            self._first_stamp_ns = now_ns
        if getattr(self.model, 'plant_clock', False):
            stamp_ns = self._first_stamp_ns + self._ticks * int(round(self.period * 1e9))
            if self._ticks % 500 == 0 and now_ns > self._first_stamp_ns:
                self.diagnostics.set_value('realtime_factor',
                                           round((stamp_ns - self._first_stamp_ns) / (now_ns - self._first_stamp_ns), 4))
        else:
            stamp_ns = now_ns
        self._ticks += 1
        self._fresh = False
        self.model.publish_measurement(stamp_ns)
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
        self._take_command()
        self.model.step(self._held_command(), stamp_ns)

    def _held_command(self):
        """The last valid command, or the safe one once commands have gone stale."""
        if self._commands_seen and self.watchdog.is_stale(time.monotonic()):
            return self.model.safe_command
        return self._command


main = main_for(PlantSimulator)

if __name__ == '__main__':
    main()
