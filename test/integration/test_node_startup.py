"""A node lists its services only once it can answer them (robust_control_ros.ros.node_main.open_services).

Each node runs as its own process, with its warm-up (the compiled kernels loaded, a spare controller run once)
made :data:`SLOW_WARM_UP_S` longer, as when numba compiles on a busy machine, and a marker file written when the
warm-up is over.  The probe (robust_control_ros.ros.startup_bench) checks that, when the node's
``~/get_parameters`` is discovered, the warm-up is over already, and that the first call after the discovery is
answered within a bound generous enough for a loaded machine.
"""
import os

import pytest

from robust_control_ros.ros.startup_bench import measure_startup

#: The DDS domain of these tests (on this host only).
DOMAIN_ID = 60
#: Seconds added to each node's warm-up.
SLOW_WARM_UP_S = 8.0
#: Seconds within which the first call after the service is discovered must be answered.
ANSWER_BOUND_S = 30.0

SLOW_WARM_UP_SITECUSTOMIZE = '''
import importlib, os, time
module, _, qualname = os.environ['SLOW_WARM_UP_TARGET'].partition(':')
owner_name, _, method = qualname.rpartition('.')
owner = getattr(importlib.import_module(module), owner_name)
call = getattr(owner, method)

def slow(*args, **kwargs):
    result = call(*args, **kwargs)
    time.sleep(float(os.environ['SLOW_WARM_UP_S']))
    with open(os.environ['SLOW_WARM_UP_MARKER'], 'w') as marker:
        marker.write('built')
    return result

setattr(owner, method, slow)
'''

#: Executable -> the warm-up made slow ("module:Class.method", called while the node is built).
WARM_UPS = {
    'ra_pkm_controller': 'robust_control_ros.ra_pkm.supervised:SupervisedRaPkmController._warm_up',
    'plant_simulator': 'robust_control_ros.ra_pkm.simulated_plant:SimulatedRaPkm.__init__',
    'pmsm_hosm_controller': 'robust_control_ros.pmsm.supervised:SupervisedPmsmController.__init__',
}


@pytest.mark.slow
@pytest.mark.parametrize('executable', list(WARM_UPS))
def test_a_listed_service_is_answered(executable, tmp_path):
    site = tmp_path / 'site'
    site.mkdir()
    (site / 'sitecustomize.py').write_text(SLOW_WARM_UP_SITECUSTOMIZE)
    marker = tmp_path / 'built'
    env = {'PYTHONPATH': os.pathsep.join(p for p in (str(site), os.environ.get('PYTHONPATH', '')) if p),
           'SLOW_WARM_UP_TARGET': WARM_UPS[executable], 'SLOW_WARM_UP_S': str(SLOW_WARM_UP_S),
           'SLOW_WARM_UP_MARKER': str(marker)}
    row = measure_startup(executable, domain_id=DOMAIN_ID, timeout_s=SLOW_WARM_UP_S + 120.0, env=env,
                          when_listed=marker.exists)
    assert row['error'] is None, row
    assert row['when_listed'] is True, f'{executable} listed its service before it was built: {row}'
    assert row['gap_s'] < ANSWER_BOUND_S, row
    assert row['answered_s'] > SLOW_WARM_UP_S         # the slow warm-up did run in the node
