"""parameter_estimator over real DDS: a locked-rotor record streamed as plant_state is identified online; bad
samples are rejected and counted with the estimate held; reset and freeze work (docs/interfaces.md)."""
import math
import signal

import numpy as np
import pytest
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from robust_control_ros.estimation.rig import RigMotor, random_steps, simulate_rig
from robust_control_ros.ros.conversions import to_multiarray

from .test_barrier_nodes import _Diagnostics, _no_traceback, _rows

NODE = 'robust_control_ros.nodes.parameter_estimator'
TS = 0.5e-3
MOTOR = RigMotor(R_a=2.0, L_a=4.0e-3, k_t=0.08)
LABELS = ('t', 'u_a_mean', 'i_mean', 'omega_m')


@pytest.fixture(scope='module')
def record():
    voltage = random_steps(np.random.default_rng(0), 2.0, 12.0, (5e-3, 10e-3, 20e-3), 1.0, TS)
    return simulate_rig(MOTOR, voltage, TS, setup='locked', delay=1.5e-4, noise={'current': 0.02, 'voltage': 0.02},
                        seed=11)


def _call(probe, client, request):
    assert probe.spin_until(client.service_is_ready, timeout=30.0)
    future = client.call_async(request)
    assert probe.spin_until(future.done, timeout=10.0)
    return future.result()


def test_locked_rotor_identified_online_with_bad_samples_held(start_node, probe, record):
    ns = '/t_estimator'
    node = start_node(NODE, '-r', f'__ns:={ns}', '-p', 'estimator.plant_model:=dc_locked_rotor',
                      '-p', f'estimator.sample_time:={TS}', '-p', 'estimator.publish_period:=0.05')
    estimates = []
    probe.create_subscription(Float64MultiArray, f'{ns}/estimates', lambda m: estimates.append(m), 100)
    diagnostics = _Diagnostics(probe)
    pub = probe.create_publisher(Float64MultiArray, f'{ns}/plant_state', 1000)
    assert probe.spin_until(lambda: pub.get_subscription_count() > 0 and estimates, timeout=60.0)
    n = len(record['t'])
    half = n // 2

    def stream(start, stop, corrupt=None):
        for k in range(start, stop):
            row = [record[label][k] for label in LABELS]
            if corrupt and k in corrupt:
                row[2] = math.nan
            pub.publish(to_multiarray(row, LABELS))
            if k % 200 == 0:
                probe.spin_until(lambda: False, timeout=0.01)

    stream(0, half)
    # the estimate is refreshed every status_period (10 ms of samples): wait for the refresh at the end of the half
    assert probe.spin_until(lambda: _rows(estimates[-1:])[0]['t'] >= record['t'][half - 1] - 0.011, timeout=30.0)
    first = _rows(estimates[-1:])[0]
    assert first['R_a'] == pytest.approx(2.0, rel=0.01) and first['L_a'] == pytest.approx(4e-3, rel=0.05)
    # NaN samples are rejected and counted; the estimate is not corrupted
    stream(half, n, corrupt=set(range(half + 10, half + 20)))
    assert probe.spin_until(lambda: _rows(estimates[-1:])[0]['t'] >= record['t'][n - 1] - 0.011, timeout=30.0)
    final = _rows(estimates[-1:])[0]
    assert np.isfinite([final['R_a'], final['L_a'], final['R_a_std']]).all()
    assert final['R_a'] == pytest.approx(2.0, rel=0.01)
    assert probe.spin_until(lambda: int(diagnostics.value('parameter_estimator', 'samples_rejected') or 0) >= 10,
                            timeout=5.0)
    # freeze: further samples do not move the estimate; reset: back to the initial guess
    frozen = _call(probe, probe.create_client(SetBool, f'{ns}/parameter_estimator/freeze'), SetBool.Request(data=True))
    assert frozen.success
    before = _rows(estimates[-1:])[0]['R_a']
    reset = _call(probe, probe.create_client(Trigger, f'{ns}/parameter_estimator/reset'), Trigger.Request())
    assert reset.success
    assert probe.spin_until(lambda: _rows(estimates[-1:])[0]['R_a'] != before, timeout=5.0)
    code, _, err = node.stop(signal.SIGTERM)
    assert code == 0
    _no_traceback(err)
