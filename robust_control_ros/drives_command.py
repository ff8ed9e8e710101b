"""``robust-control drives SCENARIO``: a scenario's simulated CAN devices and plant in this process, until Ctrl-C.

The same as ``ros2 run robust_control_ros sim_drives --ros-args -p scenario:=SCENARIO``
(:mod:`robust_control_ros.nodes.sim_drives`), for a scenario with ``can.simulate: process``: the devices join
the scenario's bus (``udp_multicast``: any process of this host can watch it) and wait for a bridge, which
``robust-control run SCENARIO`` or ``ros2 run robust_control_ros can_bridge`` starts.
"""
import sys

from robust_control_ros.errors import ConfigError

__all__ = ('add_drives_parser', 'main')


def add_drives_parser(sub):
    """The ``drives`` subcommand of ``robust-control``."""
    drives = sub.add_parser('drives', help='the simulated CAN devices and plant of a scenario with can.simulate: '
                                           'process, in this process (until Ctrl-C)',
                            description='Run the simulated CAN devices (CiA 402 drives or a DBC board) and the '
                                        'plant of a scenario with can.simulate: process on its bus, with '
                                        '<ns>/plant_state and <ns>/sim_drives/reset, until Ctrl-C.')
    drives.add_argument('scenario', help='scenario name (see `robust-control scenarios`) or path to a YAML file')
    return drives


def main(args):
    """Check the scenario, say how to watch the bus, run the ``sim_drives`` node; its exit status."""
    from robust_control_ros.scenario import load_scenario
    scenario = load_scenario(args.scenario)
    if not scenario.can or scenario.can['simulate'] != 'process':
        raise ConfigError('can.simulate', f'scenario {scenario.name} does not run its devices in a process of their '
                                          'own: give it can: {simulate: process, bus: {interface: udp_multicast}}')
    values = scenario.node_parameters()['sim_drives']
    from robust_control_ros.can.config import load_bus_config
    bus = load_bus_config(values['can.config']).with_bus(interface=values['can.bus.interface'],
                                                         channel=values['can.bus.channel']).bus
    print(f'[drives] {scenario.name}: simulated devices on {bus.interface}:{bus.channel} in namespace '
          f'{scenario.namespace}; watch the bus with\n'
          f'[drives]   {sys.executable} -m can.logger -i {bus.interface} -c {bus.channel}', file=sys.stderr,
          flush=True)
    from robust_control_ros.nodes.sim_drives import SimDrives
    from robust_control_ros.ros.node_main import run_node
    return run_node(SimDrives, ['robust-control', '--ros-args', '-r', f'__ns:={scenario.namespace}',
                                '-p', f'scenario:={scenario.path}'])
