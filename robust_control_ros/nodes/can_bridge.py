"""can_bridge: the controller's commands to CAN devices and their feedback back, on the plant simulator's topics.

A managed (lifecycle) node around :class:`robust_control_ros.can.bridge.CanBridge`:

* **configure** opens the bus of ``can.config`` (``config/can/<name>.yaml`` or a path), reads the EDS files,
  maps the PDOs and starts NMT; with ``can.simulate`` it first starts the simulated devices in this process
  (python-can's ``virtual`` bus connects buses of one process only) with the scenario's plant behind them;
* **activate** enables operation (CiA 402: shutdown → switch on → enable operation; a board: enable on);
* **deactivate** quick-stops every device; **cleanup** sends the drives to PRE-OPERATIONAL and closes the bus.

``can.autostart`` (default true) runs configure and activate at start, so the scenario runner needs no
lifecycle calls; the standard services ``~/change_state``, ``~/get_state`` … drive it otherwise.

While configured, a :class:`~robust_control_ros.ros.timing.FixedRateLoop` at the SYNC period runs one bus
cycle per tick: the latest valid command goes to the devices (a refused command or none for
``plant.command_timeout`` → :meth:`CanBridge.write_safe`; none in this period → the last one is held and
counted in ``late_commands``), the SYNC goes out, the feedback of that SYNC comes back and is published on
``joint_states``.  The command computed from the feedback of cycle k leaves with the SYNC of cycle k+1 and acts
over [t_{k+1}, t_{k+2}): one SYNC period of delay against the lock-step ``plant_simulator``.  The SYNC period
is the scenario's plant period (the controller's Ts; the barrier's half-wave), written to 0x1006 of every drive.
``can.stamps`` picks the measurement stamp (the controllers take their trajectory time from it): ``sync``, the
ROS time at which the cycle's frames went out (when real devices sample; the default on hardware), ``plant``,
the first cycle's time plus k periods (the simulated devices' plant time; their default), or ``bus``, the epoch E
the bridge sent in a CANopen TIME frame at configure plus k periods for SYNC k (with ``can.simulate: process``:
the ``sim_drives`` process stamps the plant's row of SYNC k with the same E + k·T, see
:mod:`robust_control_ros.can.device_host`).

With ``can.simulate: process`` the devices are simulated in the ``sim_drives`` process on a bus between
processes (``udp_multicast``): this node treats them as external devices (no simulation here, no
``plant_state``, no ``sim.fault``), waits up to ``sim.device_wait`` for them to answer at configure, and keeps
the simulated devices' relaxed timeouts (``sim.feedback_timeout``, ``sim.watchdog_min``: they share this host).

``/diagnostics``: one status per device (``can_bridge: <device>``: NMT state, CiA 402 / board state, last EMCY
code, fault and its detail, held, missed cycles, bad frames; ERROR while faulted, WARN while held) and one for
the bus (``can_bridge: bus``: controller state, error frames and counters, send failures, SYNC → feedback
latency, loop timing, late commands).

The commands are taken from one publisher only (:class:`robust_control_ros.source_lock.SourceLock`), as in the
plant simulator: the scenario's controller as the ROS graph names it, else the first publisher to send.  Any other
publisher's command is dropped unread (never written to a device, never the reply a cycle waits for), counted
(``commands.refused``, ``fault.foreign_commands`` on the bus status) and reported as a WARN naming it.
``~/reset`` and ``~/recover`` free the lock, and so does the publisher taken leaving the graph.

Services: ``~/reset`` (std_srvs/Trigger: the simulated plant back to its initial state, t = 0),
``~/recover`` (Trigger: clear the fault of the device named by the parameter ``recover.device``, or of every
device when it is empty — the only way out of a fault).  With ``can.simulate`` the run-time parameter
``sim.fault`` injects a fault into the simulated devices (see :data:`FAULT_INJECTIONS`), for tests and demos.
"""
import math
import time

from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.can.bridge import CanBridge
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.can.fault_injection import FAULT_INJECTIONS, inject_fault
from robust_control_ros.ros.can_loop import bus_config_for, configure_bridge
from robust_control_ros.ros.composed import request_plant_reset
from robust_control_ros.ros.conversions import to_multiarray
from robust_control_ros.ros.diagnostics import (ERROR, OK, WARN, DiagnosticsReporter, LEVEL_BYTES,
                                                locked_subscription, scenario_peers)
from robust_control_ros.ros.latency import LatencyWindow
from robust_control_ros.ros.node_main import DEFERRED_SERVICES, main_for, open_services
from robust_control_ros.ros.parameters import ParameterSpec
from robust_control_ros.ros.plants.can_common import can_model, remember_stamp
from robust_control_ros.ros.qos import CONTROL_QOS, PUBLISH_QOS
from robust_control_ros.ros.scenario_params import declare_scenario_parameters
from robust_control_ros.ros.timing import FixedRateLoop, LoopStats
from robust_control_ros.ros.watchdog import InputWatchdog

__all__ = ['CanBridgeNode', 'main']


EXTRA_SPECS = (
    ParameterSpec('can.autostart', True, 'configure and activate at start (else: lifecycle services)',
                  read_only=True),
    ParameterSpec('sim.feedback_timeout', 0.1, 'with can.simulate: how long a cycle waits for the simulated '
                  'devices\' feedback (they share this process and its interpreter lock; lock-step as '
                  'plant_simulator waits for its command)', unit='s', min=1e-4, max=10.0, read_only=True),
    ParameterSpec('sim.watchdog_min', 0.5, 'with can.simulate: the heartbeat consumer and board reply times are at '
                  'least this (the simulated heartbeats and replies come from threads of this process, which stop '
                  'whenever it is held up: a real device\'s would still be on the bus)', unit='s', min=1e-3,
                  max=60.0, read_only=True),
    ParameterSpec('sim.device_wait', 60.0, 'with can.simulate: process: how long configure asks the devices\' '
                  'process again while it still starts (imports, the plant\'s compilation)', unit='s', min=0.0,
                  max=600.0, read_only=True),
    ParameterSpec('recover.device', '', 'device that ~/recover clears (empty: every faulted device)'),
    ParameterSpec('sim.fault', '', 'fault to inject into the simulated devices (can.simulate only): '
                  + '; '.join(f'{k} {v}' for k, v in FAULT_INJECTIONS.items())),
)


class DeviceDiagnostics(DiagnosticsReporter):
    """A device's ``/diagnostics`` status, held at ERROR (faulted) or WARN (held) for as long as that lasts,
    not only for the reporting period in which it began."""

    condition = (OK, '')

    def status(self):
        status = super().status()
        level, message = self.condition
        current = status.level[0] if isinstance(status.level, bytes) else int(status.level)
        if level > current:
            status.level = LEVEL_BYTES[level]
            status.message = message
        return status


class CanBridgeNode(LifecycleNode):
    """The lifecycle node of the module docstring.

    Parameters
    ----------
    composed : robust_control_ros.ros.composed.ComposedLoop, optional
        The plant of a composed loop: the loop process owns the bus and runs the bus cycle
        (:class:`robust_control_ros.ros.can_loop.CanLoopPlant`); this node keeps the services, parameters,
        lifecycle, outputs and statuses, and has no ``commands`` subscription.  None (default): the node's own
        loop and bus.
    """

    def __init__(self, composed=None):
        super().__init__('can_bridge', **DEFERRED_SERVICES)
        self.composed = composed
        scenario, values = declare_scenario_parameters(self, 'can_bridge', extra_specs=EXTRA_SPECS,
                                                       read_only_prefixes=('params.', 'plant.', 'model.', 'can.'))
        self.scenario = scenario
        self.values = values
        self.parameter_values = values
        self.simulate = bool(values.get('can.simulate', True))
        if 'can.config' not in values:
            raise ConfigError('can.config', f'scenario {scenario.name} has no can: section (run plant_simulator '
                                            f'for it, or pass a scenario with can: {{config: ...}})')
        self.plant_clock = values['can.stamps'] == 'plant'      # default resolved by the scenario's can: section
        self.bus_clock = values['can.stamps'] == 'bus'          # the devices' process stamps by the same SYNC count
        self.external_sim = values.get('can.devices') == 'process'
        self.model = can_model(self, values)
        self.period = self.model.period
        self.bus_config = bus_config_for(values, self.period)
        self.model.check_bus(self.bus_config)
        self._recover_device = values['recover.device']

        if composed is None:
            self.joint_pub = self.create_publisher(JointState, 'joint_states', PUBLISH_QOS)
            self.state_pub = self.create_publisher(Float64MultiArray, 'plant_state', PUBLISH_QOS)
        else:       # the loop process runs the bus cycle; observers get its samples in batches
            composed.joint_batch(self, 'joint_states', self.model.topics.JOINT_NAMES,
                                 fields=('position', 'velocity', 'effort'))
            composed.batch(self, 'plant_state', self.model.topics.PLANT_STATE_LABELS)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.stats = LoopStats(self.period) if composed is None else composed.stats
        self.diagnostics = DiagnosticsReporter(self, 'bus')
        self.diagnostics.add_loop('loop', self.stats)
        if composed is None:        # in a composed loop the command is handed over in the loop, never late
            self.watchdog = InputWatchdog('commands', self.model.command_timeout, armed=False)
            self.diagnostics.add_watchdog(self.watchdog)
            self.latency = LatencyWindow()      # the loop process measures SYNC -> feedback itself
        self.device_diagnostics = {}
        for i, name in enumerate(self.bus_config.device_names):
            hw = (f'CANopen node {self.bus_config.drives[i].node_id}' if i < len(self.bus_config.drives)
                  else 'DBC board')
            self.device_diagnostics[name] = DeviceDiagnostics(self, name, hardware_id=hw)
        self._loop_activated = False    # composed: the loop process activates the bus before its first tick
        if composed is not None:
            composed.attach('plant', self.diagnostics, on_status=self._on_loop_status)

        self.bridge = None
        self.sim = None
        self._command = None            # the newest valid command not yet sent, or None
        self._commands_seen = False
        self._fresh = False             # a command arrived since the last measurement
        self._late_commands = 0
        self._refused = 0
        self._stamps = {}               # plant time key -> stamp (s) of the joint_states of that sample
        self._first_stamp_ns = None
        self._ticks = 0
        self._last_status = {}
        self._fault_seen = {}
        self.get_logger().info(f'{self.model.describe()} on {self.bus_config.bus.interface}:'
                               f'{self.bus_config.bus.channel} at {1.0 / self.period:.0f} Hz SYNC'
                               f'{" (simulated devices)" if self.simulate else ""}'
                               f'{" (simulated devices in the sim_drives process)" if self.external_sim else ""}'
                               f', scenario {scenario.name}'
                               f'{", in a composed loop" if composed is not None else ""}')
        if values['can.autostart']:
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                raise ConfigError('can.config', f'configure failed: {self._configure_error}')
            self.trigger_activate()
        # built, and with can.autostart configured (the simulated drives' integrators compiled): the services now,
        # and the commands subscription after them, as in the plant simulator (with the events executor, services
        # created after it slowed a lock-step loop's replies)
        open_services(self, ((Trigger, '~/reset', self.on_reset),
                             (Trigger, '~/recover', self.on_recover)), hold=composed is not None)
        self.source_lock = None
        if composed is None:
            self.source_lock = locked_subscription(self, self.diagnostics, Float64MultiArray, 'commands',
                                                   self.on_command, CONTROL_QOS, scenario_peers(self, scenario))

    # -- lifecycle ---------------------------------------------------------------------------------------------
    def on_configure(self, state):
        self._configure_error = ''
        if self.composed is not None:       # the loop process configures and activates the bus when it starts
            return TransitionCallbackReturn.SUCCESS
        try:
            if self.simulate:
                self.sim = self.model.simulated_devices(self.bus_config)
            bridge = CanBridge(self.bus_config)
            clock_offset_ns = self.get_clock().now().nanoseconds - time.monotonic_ns()
            configure_bridge(bridge, self.values, clock_offset_ns)
        except Exception as exc:  # a device that does not answer, an EDS the bridge cannot use, ...
            self._configure_error = str(exc)
            self.get_logger().error(f'configure failed: {exc}')
            self._stop_sim()
            return TransitionCallbackReturn.FAILURE
        self.bridge = bridge
        self._reset_loop_state()
        self.get_logger().info(f'configured: {", ".join(s.name + " " + s.state for s in bridge.status())}')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state):
        if self.composed is not None:
            return self._loop_transition('activate', state, super().on_activate)
        statuses = self.bridge.activate()
        self._report(statuses)
        self._reset_loop_state()
        self.get_logger().info(f'active: {", ".join(_describe(s) for s in statuses)}')
        return super().on_activate(state)

    def on_deactivate(self, state):
        if self.composed is not None:
            return self._loop_transition('deactivate', state, super().on_deactivate)
        statuses = self.bridge.deactivate()
        self._report(statuses)
        self.get_logger().info(f'inactive (quick stop): {", ".join(_describe(s) for s in statuses)}')
        return super().on_deactivate(state)

    def on_cleanup(self, state):
        if self.composed is not None:
            self.get_logger().error('cleanup: in a composed loop the loop process owns the bus until it ends '
                                    '(stop control_loop to release it)')
            return TransitionCallbackReturn.FAILURE
        self.bridge.cleanup()
        self.bridge = None
        self._stop_sim()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state):
        self.close()
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state):
        self.close()
        return TransitionCallbackReturn.SUCCESS

    def close(self):
        """Quick stop and close the bus whatever the state (process exit)."""
        if self.bridge is not None:
            try:
                self.bridge.shutdown()
            except Exception as exc:  # the bus may already be gone; the process is ending
                self.get_logger().warning(f'shutdown: {exc}')
            self.bridge = None
        self._stop_sim()

    def _loop_transition(self, method, state, base):
        """A lifecycle transition of the composed loop's bridge, between two ticks.  The first activation is the
        loop's own start (it activates the bus before its first tick)."""
        if method == 'activate' and not self._loop_activated:
            self._loop_activated = True
            return base(state)
        try:
            names = self.composed.call('plant', method, timeout_s=30.0)
        except (TimeoutError, RuntimeError) as exc:
            self.get_logger().error(f'{method} failed: {exc}')
            return TransitionCallbackReturn.FAILURE
        self.get_logger().info(f'{method}: {", ".join(names)}')
        return base(state)

    def _stop_sim(self):
        if self.sim is not None:
            self.sim.stop()
            self.sim = None

    def _reset_loop_state(self):
        self._command = None
        self._fresh = False
        self._stamps.clear()
        self.model.recorder.clear()

    # -- inputs ------------------------------------------------------------------------------------------------
    def on_command(self, msg):
        try:
            command = self.model.decode_command(msg)
        except CommandError as exc:
            self._command = None
            self._refused += 1
            if self.bridge is not None:
                self.bridge.write_safe()
            self.diagnostics.fault('rejected_command', f'{exc}; safe output at the next SYNC')
            return
        self._command = command
        self._fresh = True
        self._commands_seen = True
        self.watchdog.feed(time.monotonic())

    # -- the loop ----------------------------------------------------------------------------------------------
    def run(self, executor, stop):
        self._executor = executor
        self._stop = stop
        FixedRateLoop(self.period, self.on_tick, executor=executor, stop=stop, stats=self.stats).run()

    def on_tick(self, k, deadline_ns):
        bridge = self.bridge
        if bridge is None or bridge.state == 'unconfigured':
            return
        if self._command is not None:
            try:
                bridge.write_commands(self._command)
            except CommandError as exc:      # cannot happen after decode_command; kept safe all the same
                bridge.write_safe()
                self.diagnostics.fault('rejected_command', str(exc))
            self._command = None
        elif self._commands_seen and self.watchdog.is_stale(time.monotonic()):
            bridge.write_safe()
        if self._commands_seen and not self._fresh and bridge.state == 'active':
            self._late_commands += 1
            self.diagnostics.set_value('late_commands', self._late_commands)
        self._fresh = False
        feedback = bridge.cycle()
        self._publish(feedback)
        # lock-step, as plant_simulator: wait up to plant.command_wait for the reply to this measurement, so
        # that it leaves with the next SYNC (one period of delay, never more while the controller keeps up)
        wait_until = time.monotonic() + self.model.command_wait
        while self._commands_seen and not self._fresh and not self._stop.is_set():
            remaining = wait_until - time.monotonic()
            if remaining <= 0.0:
                break
            self._executor.spin_once(timeout_sec=remaining)

    def _publish(self, feedback):
        now_ns = self.get_clock().now().nanoseconds
        if self._first_stamp_ns is None:
            self._first_stamp_ns = now_ns
        if self.plant_clock:
            stamp_ns = self._first_stamp_ns + self._ticks * int(round(self.period * 1e9))
        elif self.bus_clock:        # SYNC k at the epoch of the TIME frame + k periods, as the devices stamp it
            stamp_ns = self.bridge.epoch_ns + feedback.cycle * int(round(self.period * 1e9))
        else:       # the sampling instant: the feedback of a slow cycle must not look one period younger
            stamp_ns = now_ns - int(round((time.perf_counter() - feedback.sync_time) * 1e9))
        self._ticks += 1
        if self.simulate:
            remember_stamp(self._stamps, self.model.recorder, stamp_ns)
        self.joint_pub.publish(self.model.joint_state(feedback, stamp_ns))
        if self.simulate:
            rows, labels = self.model.plant_state_rows(self._stamps)
            for row in rows:
                self.state_pub.publish(to_multiarray(row, labels))
        if math.isfinite(feedback.latency):
            self.latency.add(feedback.latency * 1e9)
        if feedback.cycle % 100 == 0:
            self._report_bus(feedback)
        self._report(feedback.devices)

    # -- diagnostics -------------------------------------------------------------------------------------------
    def _report(self, statuses):
        for status in statuses:
            if self._last_status.get(status.name) == status:
                continue
            self._last_status[status.name] = status
            reporter = self.device_diagnostics[status.name]
            fault = status.fault
            for key, value in (('nmt_state', status.nmt_state or 'none'), ('state', status.state),
                               ('enabled', status.enabled), ('held', status.held),
                               ('last_emcy', 'none' if status.last_emcy is None else f'0x{status.last_emcy:04X}'),
                               ('fault', fault.kind if fault else 'none'),
                               ('fault_detail', fault.detail if fault else ''),
                               ('missed_cycles', status.missed_cycles), ('bad_frames', status.bad_frames),
                               ('dropped_sdo_responses', status.dropped_sdo_responses)):
                reporter.set_value(key, value)
            if fault is not None:
                if self._fault_seen.get(status.name) != fault:
                    self._fault_seen[status.name] = fault
                    reporter.fault(fault.kind, f'{status.name}: {fault.detail}; stopped until ~/recover',
                                   level=ERROR)
                reporter.condition = (ERROR, f'{fault.kind}: {fault.detail}')
            elif status.held:
                reporter.condition = (WARN, 'held: another device faulted (on_fault: stop_all)')
            else:
                reporter.condition = (OK, '')

    def _report_bus(self, feedback):
        self._bus_values(feedback.bus, sum(s.missed_cycles for s in feedback.devices),
                         self.latency.snapshot('sync_feedback_latency'))
        if (self.plant_clock or self.bus_clock) and self._ticks > 1:
            wall = self.get_clock().now().nanoseconds - self._first_stamp_ns
            if wall > 0:
                self.diagnostics.set_value('realtime_factor',
                                           round((self._ticks - 1) * self.period * 1e9 / wall, 4))

    def _bus_values(self, bus, missed_cycles, latency):
        d = self.diagnostics
        for key, value in (('bus_state', bus.state), ('error_frames', bus.error_frames), ('tx_errors', bus.tx_errors),
                           ('rx_errors', bus.rx_errors), ('send_failures', bus.send_failures),
                           ('foreign_frames', bus.foreign_frames), ('cycles', bus.cycles),
                           ('bus_load', round(bus.bus_load, 4)), ('missed_cycles', missed_cycles)):
            d.set_value(key, value)
        for key, value in latency.items():
            d.set_value(key, round(value, 1))

    def _on_loop_status(self, values):
        """The statuses the composed loop's bridge reports a few times a second."""
        self._report(values['devices'])
        if values['bus'] is not None:
            self._bus_values(values['bus'], sum(s.missed_cycles for s in values['devices']), values['latency'])
            self.diagnostics.set_value('incomplete_cycles', values['incomplete'])

    # -- services and parameters -------------------------------------------------------------------------------
    def on_reset(self, request, response):
        if self.composed is not None:
            error = request_plant_reset(self.composed, None)
            response.success = error is None and self.simulate
            response.message = error or ('the simulated plant back to its initial state, t = 0, at the next SYNC'
                                         if self.simulate else 'no simulated plant (can.simulate is false)')
            return response
        response.message = self.model.reset()
        self.source_lock.reset()         # the commands' publisher is chosen anew (a restarted controller)
        self._stamps.clear()
        self._late_commands = 0          # a reset starts the experiment: warm-up lateness is not counted in it
        self.diagnostics.set_value('late_commands', 0)
        response.success = self.simulate
        return response

    def on_recover(self, request, response):
        if self.composed is not None:
            return self._recover_in_loop(response)
        if self.bridge is None or self.bridge.state == 'unconfigured':
            response.success, response.message = False, 'not configured: nothing to recover'
            return response
        name = self._recover_device or None
        self.source_lock.reset()
        try:
            recovered = self.bridge.recover(name)
        except ConfigError as exc:
            response.success, response.message = False, f'recover.device: {exc}'
            return response
        for status in recovered:
            self.device_diagnostics[status.name].condition = (OK, '')
            self._fault_seen.pop(status.name, None)
        response.success = True
        response.message = (f'recovered {", ".join(s.name for s in recovered)}' if recovered
                            else 'nothing to recover')
        self.get_logger().info(response.message)
        return response

    def _recover_in_loop(self, response):
        try:
            names = self.composed.call('plant', 'recover', self._recover_device or None)
        except (TimeoutError, RuntimeError) as exc:
            response.success, response.message = False, f'recover.device: {exc}'
            return response
        for name in names:
            self.device_diagnostics[name].condition = (OK, '')
            self._fault_seen.pop(name, None)
        response.success = True
        response.message = f'recovered {", ".join(names)}' if names else 'nothing to recover'
        self.get_logger().info(response.message)
        return response

    def _on_set_parameters(self, parameters):
        for p in parameters:
            if p.name == 'recover.device':
                if p.value and p.value not in self.bus_config.device_names:
                    return SetParametersResult(successful=False, reason=f'recover.device: unknown device '
                                               f'{p.value!r} (devices: {", ".join(self.bus_config.device_names)})')
                self._recover_device = p.value
            elif p.name == 'sim.fault' and p.value:
                try:
                    self.inject(p.value)
                except (ConfigError, RuntimeError, TimeoutError) as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def inject(self, text):
        """Apply one ``sim.fault`` (:data:`~robust_control_ros.can.fault_injection.FAULT_INJECTIONS`) to the
        simulated devices; ConfigError naming ``sim.fault`` for anything else."""
        if self.composed is not None:
            self.composed.call('plant', 'inject', text)
            return
        inject_fault(text, self.sim if self.simulate else None, self.bus_config, self.bridge)


def _describe(status):
    text = f'{status.name} {status.state}'
    if status.fault is not None:
        text += f' (fault {status.fault.kind}: {status.fault.detail})'
    elif status.held:
        text += ' (held)'
    return text


main = main_for(CanBridgeNode)

if __name__ == '__main__':
    main()
