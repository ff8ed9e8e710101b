"""control_loop: a scenario's plant and controller as nodes of one process, in one fixed-rate loop.

``ros2 run robust_control_ros control_loop --ros-args -p scenario:=pmsm_s1_8khz`` starts the composed execution of
a scenario (docs/interfaces.md, "Execution modes"): the plant simulator and the controller are created here with
their usual names, parameters, services and topics, and one loop (:mod:`robust_control_ros.ros.composed`) calls
read -> update -> write every period, with no DDS hop inside it; with a ``can:`` section the ``can_bridge`` node
takes the plant simulator's place and the loop runs one bus cycle per period (with ``can.simulate: process`` the
devices answer from the ``sim_drives`` process, which the runner starts beside this one).  The loop itself runs in a process of its own
(:mod:`robust_control_ros.ros.loop_worker`); this node, ``control_loop``, reports it on /diagnostics
(``control_loop: loop``: rate, lateness, work, missed deadlines, the wait policy, the CPU).

An identification scenario's loop is the rig (or the PMSM) and the ``excitation_source``, with the
``parameter_estimator`` hosted here too, fed every ``plant_state`` sample in process.

Parameters: ``scenario`` (name or path), and each hosted node's own parameters under its name, as in separate
execution (a params file with ``/<ns>/plant_simulator`` and ``/<ns>/<controller>`` sections, or ``-p`` for all).
"""
import importlib

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from robust_control_ros.errors import ConfigError
from robust_control_ros.ros.composed import ComposedLoop
from robust_control_ros.ros.diagnostics import DiagnosticsReporter
from robust_control_ros.ros.node_main import DEFERRED_SERVICES, main_for, open_services
from robust_control_ros.scenario import load_scenario

__all__ = ['ControlLoop', 'main']

#: Systems whose plant and controller run in a composed loop: the controller node's class ("module:Class").
COMPOSED_CONTROLLERS = {
    'barrier': 'robust_control_ros.nodes.barrier_controller:BarrierController',
    'pmsm': 'robust_control_ros.nodes.pmsm_hosm_controller:PmsmHosmController',
    'ra_pkm': 'robust_control_ros.nodes.ra_pkm_controller:RaPkmController',
    'visual_servo': 'robust_control_ros.nodes.visual_servo_controller:VisualServoController',
    'identification': 'robust_control_ros.nodes.excitation_source:ExcitationSource',
}


def _controller_class(system):
    if system not in COMPOSED_CONTROLLERS:
        raise ConfigError('scenario', f'{system} scenarios do not run in a composed loop yet (composed: '
                                      f'{", ".join(COMPOSED_CONTROLLERS)}); run them with execution separate')
    module, cls = COMPOSED_CONTROLLERS[system].split(':')
    return getattr(importlib.import_module(module), cls)


class ControlLoop(Node):
    """The host of a composed loop: builds the loop and its nodes, runs the loop, reports it."""

    def __init__(self):
        super().__init__('control_loop', **DEFERRED_SERVICES)
        name = self.declare_parameter(
            'scenario', 'pmsm_s1_8khz',
            ParameterDescriptor(description='scenario name (config/scenarios/) or YAML path', read_only=True)).value
        scenario = load_scenario(name)
        self.system = scenario.system
        controller_class = _controller_class(scenario.system)
        # the loop's plant: the CAN bridge with a can: section (its devices in this process, or with
        # can.simulate: process in the sim_drives process on the bus), else the plant simulator
        loop_plant = 'can_bridge' if scenario.can else scenario.plant_node
        plant_values = scenario.node_parameters()[loop_plant]
        period = next((plant_values[key] for key in ('plant.tau', 'plant.Ts', 'plant.sample_time')
                       if key in plant_values), None)
        if 'plant.frame_rate' in plant_values:      # the visual servo: one camera frame per period
            period = 1.0 / plant_values['plant.frame_rate']
        elif period is None:        # the barrier: the driver's half-wave of the mains, T = 1/(2 f_mains)
            period = 0.5 / plant_values['params.f_mains']
        self.composed = ComposedLoop(period)
        if loop_plant == 'can_bridge':      # the loop process owns the bus (robust_control_ros.ros.can_loop)
            from robust_control_ros.nodes.can_bridge import CanBridgeNode
            self.plant = CanBridgeNode(composed=self.composed)
        else:
            from robust_control_ros.nodes.plant_simulator import PlantSimulator
            self.plant = PlantSimulator(composed=self.composed)
        self.tracker = None
        if scenario.system == 'visual_servo':       # the tracker between camera and controller, in the loop
            from robust_control_ros.nodes.feature_tracker import FeatureTracker
            self.tracker = FeatureTracker(composed=self.composed)
        self.controller = controller_class(composed=self.composed)
        self.estimator = None
        if 'parameter_estimator' in scenario.nodes:     # identification: the observer, fed in process
            from robust_control_ros.nodes.parameter_estimator import ParameterEstimator
            self.estimator = ParameterEstimator(composed=self.composed)
        for node, value in ((loop_plant, self.plant.period), (controller_class.__name__, self.controller.tau)):
            if abs(value - period) > 1e-12:
                raise ConfigError(f'{node}.tau', f'is {value:g} s, the loop period is {period:g} s: both nodes of '
                                                 'a composed loop run at the scenario period')
        self.hosted_nodes = tuple(n for n in (self.plant, self.tracker, self.controller, self.estimator)
                                  if n is not None)
        self.diagnostics = DiagnosticsReporter(self, 'loop')
        self.diagnostics.add_loop('loop', self.composed.stats)
        self.diagnostics.set_value('execution', 'composed')
        for node in (*self.hosted_nodes, self):     # each built: their services answer from here on
            open_services(node)
        self.get_logger().info(f'{scenario.name}: {self.plant.get_name()} and {self.controller.get_name()} in one '
                               f'loop at {1.0 / period:.0f} Hz, {self.composed.batch_size} samples per message')

    def run(self, executor, stop):
        import time
        spec = {'system': self.system, 'plant': dict(self.plant.parameter_values),
                'controller': dict(self.controller.parameter_values),
                'clock_offset_ns': self.get_clock().now().nanoseconds - time.monotonic_ns(),
                'bus_config': getattr(self.plant, 'bus_config', None),    # the CAN bridge's, as it checked it
                'tracker': dict(self.tracker.parameter_values) if self.tracker is not None else None}
        try:
            self.composed.run(spec, executor, stop)
        finally:
            # the figures of the whole run, for the recorder that is still listening
            devices = getattr(self.plant, 'device_diagnostics', {})      # the CAN bridge's, one per device
            for reporter in (self.diagnostics, *(node.diagnostics for node in self.hosted_nodes), *devices.values()):
                reporter.publish_final()


main = main_for(ControlLoop)

if __name__ == '__main__':
    main()
