"""sim_drives: a scenario's simulated CAN devices and its plant, in a process of their own, on the scenario's bus.

``ros2 run robust_control_ros sim_drives --ros-args -p scenario:=ra_pkm_s1_can_udp`` (or ``robust-control drives
ra_pkm_s1_can_udp``) starts what a scenario with ``can.simulate: process`` needs behind the ``can_bridge``: the
three simulated CiA 402 drives of the RA-PKM (or the barrier's DBC board) with the scenario's plant behind them
(:class:`robust_control_ros.can.device_host.DeviceHost`), on the bus of ``can.config`` / ``can.bus``
(``udp_multicast``: every process of this host can watch it, ``python -m can.logger -i udp_multicast -c
239.74.163.2``).  The drives boot into PRE-OPERATIONAL and wait for the bridge to configure and start them.

Topics: ``plant_state`` (std_msgs/Float64MultiArray, the plant's ground truth with the labels of
``robust_control_ros.<system>.topics.PLANT_STATE_LABELS``, as the bridge publishes it for devices in its own
process; several rows of one publishing period travel as one batch, docs/interfaces.md "Batched samples").
Each row's ``stamp`` is the bus time of the SYNC that sampled it, the stamp the bridge gives that measurement
(``can.stamps: bus``, :mod:`robust_control_ros.can.device_host`).  ``/diagnostics``: ``sim_drives: devices``
(SYNCs handled, whether the bridge's TIME frame came, a plant failure).

Services: ``~/reset`` (std_srvs/Trigger): the plant back to its initial state, t = 0, between two SYNCs.
"""
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.can.device_host import DeviceHost
from robust_control_ros.errors import ConfigError
from robust_control_ros.ros.composed import SampleBatch
from robust_control_ros.ros.diagnostics import ERROR, DiagnosticsReporter
from robust_control_ros.ros.node_main import DEFERRED_SERVICES, main_for, open_services
from robust_control_ros.ros.parameters import ParameterSpec
from robust_control_ros.ros.qos import PUBLISH_QOS
from robust_control_ros.ros.scenario_params import declare_scenario_parameters

__all__ = ['SimDrives', 'main']

EXTRA_SPECS = (
    ParameterSpec('publish_period', 0.01, 'how often the plant rows are published (in batches)', unit='s',
                  min=0.001, max=1.0, read_only=True),
)


class SimDrives(Node):
    """The node of the module docstring: a :class:`DeviceHost`, its ``plant_state`` and ``~/reset``."""

    def __init__(self):
        super().__init__('sim_drives', **DEFERRED_SERVICES)
        scenario, values = declare_scenario_parameters(self, 'sim_drives', extra_specs=EXTRA_SPECS,
                                                       read_only_prefixes=('params.', 'plant.', 'model.', 'can.'))
        if values.get('can.devices') != 'process':
            raise ConfigError('can.simulate', f'scenario {scenario.name} does not run its devices in a process of '
                                              'their own (can.simulate: process)')
        self.host = DeviceHost(values)          # joins the bus: the drives boot and wait for the bridge
        self.rows = SampleBatch(self.create_publisher(Float64MultiArray, 'plant_state', PUBLISH_QOS),
                                self.host.labels, 1)
        self.diagnostics = DiagnosticsReporter(self, 'devices')
        self._plant_error = None
        self.create_timer(values['publish_period'], self.on_timer)
        open_services(self, ((Trigger, '~/reset', self.on_reset),))
        self.get_logger().info(f'{self.host.describe()}, scenario {scenario.name}')

    def on_timer(self):
        rows = self.host.take_rows()
        if rows:
            self.rows.send((len(rows), [value for row in rows for value in row]))
        recorder = self.host.recorder
        self.diagnostics.set_value('cycles', self.host.cycles)
        self.diagnostics.set_value('bus_time', 'none' if recorder.epoch_ns is None else 'from the bridge')
        error = getattr(self.host.devices, 'plant_error', None)
        if error is not None and error is not self._plant_error:
            self._plant_error = error
            self.diagnostics.fault('plant_failed', f'the plant failed: {error}; the devices faulted', level=ERROR)

    def on_reset(self, request, response):
        response.message = self.host.reset()
        response.success = True
        return response

    def close(self):
        """Leave the bus (process exit)."""
        self.host.stop()


main = main_for(SimDrives)

if __name__ == '__main__':
    main()
