"""launch/*.launch.py start the same nodes with the same parameters as the scenario runner.

`launch` and `launch_ros` are not available as PyPI wheels, so the launch file is executed here
against recording stand-ins of the four classes it uses; on a full ROS 2 install it runs for real.
"""
import importlib.util
import sys
import types
from pathlib import Path

import pytest

from robust_control_ros.scenario import load_scenario

LAUNCH_DIR = Path(__file__).resolve().parents[2] / 'launch'
#: launch file -> its default scenario and namespace
LAUNCH_FILES = {'barrier.launch.py': ('barrier_open', '/barrier'), 'pmsm.launch.py': ('pmsm_s1', '/pmsm'),
                'ra_pkm.launch.py': ('ra_pkm_s3', '/ra_pkm'),
                'visual_servo.launch.py': ('visual_servo_s1', '/visual_servo')}


class _Recorder:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _LaunchConfiguration:
    values = {}

    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context[self.name]


@pytest.fixture(params=sorted(LAUNCH_FILES))
def launch_module(monkeypatch, request):
    launch = types.ModuleType('launch')
    launch.LaunchDescription = _Recorder
    actions = types.ModuleType('launch.actions')
    actions.DeclareLaunchArgument = _Recorder
    actions.OpaqueFunction = _Recorder
    substitutions = types.ModuleType('launch.substitutions')
    substitutions.LaunchConfiguration = _LaunchConfiguration
    launch_ros = types.ModuleType('launch_ros')
    launch_ros_actions = types.ModuleType('launch_ros.actions')
    launch_ros_actions.Node = _Recorder
    for name, module in {'launch': launch, 'launch.actions': actions, 'launch.substitutions': substitutions,
                         'launch_ros': launch_ros, 'launch_ros.actions': launch_ros_actions}.items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location(request.param.replace('.', '_'), LAUNCH_DIR / request.param)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.expected = LAUNCH_FILES[request.param]
    return module


def test_launch_declares_scenario_argument(launch_module):
    description = launch_module.generate_launch_description()
    argument, execution, opaque = description.args[0]
    assert argument.args[0] == 'scenario' and argument.kwargs['default_value'] == launch_module.expected[0]
    assert execution.args[0] == 'execution' and execution.kwargs['default_value'] == ''
    assert opaque.kwargs['function'] is launch_module.scenario_nodes


def test_launch_nodes_get_the_runner_parameters(launch_module):
    scenario, namespace = launch_module.expected
    nodes = launch_module.scenario_nodes({'scenario': scenario, 'execution': ''})
    expected = load_scenario(scenario).ros_parameters()
    assert sorted(n.kwargs['executable'] for n in nodes) == sorted(expected)
    for node in nodes:
        assert node.kwargs['package'] == 'robust_control_ros'
        assert node.kwargs['namespace'] == namespace
        assert node.kwargs['parameters'] == [expected[node.kwargs['executable']]]


def test_execution_composed_starts_one_control_loop_with_each_nodes_parameters(launch_module):
    scenario, namespace = launch_module.expected
    from robust_control_ros.scenario import COMPOSED_SYSTEMS
    if load_scenario(scenario).system not in COMPOSED_SYSTEMS:
        with pytest.raises(Exception, match='composed'):
            launch_module.scenario_nodes({'scenario': scenario, 'execution': 'composed'})
        return
    import yaml
    (node,) = launch_module.scenario_nodes({'scenario': scenario, 'execution': 'composed'})
    assert node.kwargs['executable'] == 'control_loop' and 'name' not in node.kwargs
    assert node.kwargs['namespace'] == namespace
    document = yaml.safe_load(Path(node.kwargs['parameters'][0]).read_text())
    expected = load_scenario(scenario).ros_parameters()
    for name, values in expected.items():
        assert document[f'{namespace}/{name}']['ros__parameters'] == values
    assert document[f'{namespace}/control_loop']['ros__parameters']['scenario'].endswith(f'{scenario}.yaml')
    Path(node.kwargs['parameters'][0]).unlink()


def test_execution_composed_starts_the_devices_of_their_own_process_beside_the_loop(launch_module):
    if launch_module.expected[1] != '/ra_pkm':
        pytest.skip('the RA-PKM launch file carries the CAN scenarios')
    nodes = launch_module.scenario_nodes({'scenario': 'ra_pkm_s1_can_1khz_udp', 'execution': ''})
    assert [n.kwargs['executable'] for n in nodes] == ['control_loop', 'sim_drives']
    drives = nodes[1]
    assert drives.kwargs['name'] == 'sim_drives' and drives.kwargs['namespace'] == '/ra_pkm'
    assert drives.kwargs['parameters'] == [load_scenario('ra_pkm_s1_can_1khz_udp').ros_parameters()['sim_drives']]
    Path(nodes[0].kwargs['parameters'][0]).unlink()
