"""Identification in composed execution over real DDS: the rig, the excitation source and the estimator in the
control_loop process, the rig at its own 2 kHz, observed and called from outside.

identification_locked run composed passes its verdict and gives the estimate of the same scenario run separate,
within the noise of the estimate (the two runs start the schedule after a different number of rest samples, so
the rig's noise on the excited samples differs: see docs/performance.md, "Composed execution").  The control_loop
executable alone serves excitation_source/start|stop, plant_simulator/reset and parameter_estimator/reset|freeze
from another process, and its estimator publishes ``estimates`` from every plant sample.
"""
import math

import pytest
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from robust_control_ros.records import labelled_rows
from robust_control_ros.bags import read_bag
from robust_control_ros.ros.bringup import run_cases
from robust_control_ros.scenario import load_scenario
from .test_barrier_nodes import _Diagnostics, _no_traceback

DOMAIN_ID = '93'
CONTROL_LOOP = 'robust_control_ros.nodes.control_loop'
#: Largest distance between the composed and the separate estimate, in standard deviations of their difference.
SIGMAS = 3.0


@pytest.fixture
def ros_env(ros_env, monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', DOMAIN_ID)
    return dict(ros_env, ROS_DOMAIN_ID=DOMAIN_ID)


@pytest.mark.slow
def test_locked_rotor_composed_at_2_khz_passes_and_gives_the_separate_estimate(ros_env, tmp_path):
    scenario = load_scenario('identification_locked')
    composed = run_cases(scenario.with_execution('composed'), tmp_path / 'composed', progress=False, env=ros_env)
    assert 'error' not in composed, composed.get('error')
    assert composed['passed'], composed['criteria']
    assert composed['execution'] == 'composed' and composed['node_exit_status'] == {'control_loop': 0}
    realtime = composed['realtime']
    assert realtime['source'] == 'control_loop: loop' and realtime['rate_hz'] == 2000.0
    assert composed['recording']['missing'] == 0
    bag = read_bag(tmp_path / 'composed' / 'bag')
    states = bag['/identification/plant_state']
    assert len(states) * 5 < len(labelled_rows(states)), 'at 2 kHz the samples travel in batches'
    steps = [r['active'] for r in labelled_rows(bag['/identification/excitation_state'])]
    assert sum(steps) >= scenario.detail.duration / scenario.detail.sample_time * 0.7, 'the schedule ran'

    separate = run_cases(scenario, tmp_path / 'separate', progress=False, env=ros_env)
    assert 'error' not in separate, separate.get('error')
    assert separate['passed'], separate['criteria']
    for source in ('online', 'offline'):
        for name in ('R_a', 'L_a'):
            a, b = composed[source]['values'][name], separate[source]['values'][name]
            spread = math.hypot(composed[source]['std'][name], separate[source]['std'][name])
            assert abs(a - b) <= SIGMAS * spread, (source, name, a, b, spread)


def _call(probe, client, request=None):
    future = client.call_async(request if request is not None else Trigger.Request())
    assert probe.spin_until(future.done, 20.0)
    return future.result()


@pytest.mark.slow
def test_control_loop_alone_serves_the_identification_nodes_from_outside(start_node, probe):
    ns = '/identification_composed'
    node = start_node(CONTROL_LOOP, '-r', f'__ns:={ns}', '-p', 'scenario:=identification_locked')
    diagnostics = _Diagnostics(probe)
    states, estimates = [], []
    probe.create_subscription(Float64MultiArray, f'{ns}/excitation_state', states.append, 100)
    probe.create_subscription(Float64MultiArray, f'{ns}/estimates', estimates.append, 100)
    clients = {name: probe.create_client(Trigger, f'{ns}/{name}') for name in
               ('excitation_source/start', 'excitation_source/stop', 'plant_simulator/reset',
                'parameter_estimator/reset')}
    freeze = probe.create_client(SetBool, f'{ns}/parameter_estimator/freeze')
    assert probe.spin_until(lambda: all(c.service_is_ready() for c in clients.values()) and freeze.service_is_ready()
                            and states and estimates, 90.0)
    assert probe.spin_until(lambda: math.isfinite(labelled_rows([(0, estimates[-1])])[-1]['t']), 20.0), \
        'the estimator takes the plant samples'
    assert _call(probe, clients['parameter_estimator/reset']).success
    assert _call(probe, clients['excitation_source/start']).success
    again = _call(probe, clients['excitation_source/start'])
    assert not again.success and 'already running' in again.message
    assert probe.spin_until(lambda: any(r['active'] == 1.0 for r in labelled_rows([(0, m) for m in states])), 20.0)
    request = SetBool.Request()
    request.data = True
    assert _call(probe, freeze, request).success
    assert probe.spin_until(lambda: diagnostics.value('parameter_estimator', 'frozen') == 'true', 20.0)
    assert _call(probe, clients['excitation_source/stop']).success
    stopped = len(states)
    assert probe.spin_until(lambda: len(states) > stopped + 5, 20.0)
    assert labelled_rows([(0, states[-1])])[-1]['active'] == 0.0, 'idle after the stop'
    assert _call(probe, clients['plant_simulator/reset']).success
    assert probe.spin_until(lambda: int(diagnostics.value('control_loop: loop', 'loop.ticks') or 0) > 0, 20.0), \
        'the loop process reports its ticks'
    code, out, err = node.stop()
    assert code == 0
    _no_traceback(out + err)
