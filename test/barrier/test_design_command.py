"""`robust-control design barrier`: the artifact, its plots, and agreement with the committed nominal design."""
import numpy as np
import pytest

from robust_control_ros.barrier.design import load_design
from robust_control_ros.barrier.design_command import run_design_command
from robust_control_ros.resources import config_path

pytestmark = pytest.mark.slow


@pytest.fixture(scope='module')
def designed(tmp_path_factory):
    out = tmp_path_factory.mktemp('design') / 'nominal'
    assert run_design_command(None, out, tradeoff=True) == 0
    return out


def test_design_command_writes_artifact_and_plots(designed):
    for name in ('design.json', 'reference.csv', 'reference.png', 'tradeoff.png'):
        assert (designed / name).stat().st_size > 500, name
    design = load_design(designed)
    assert design.ocp['status'] == 'Solve_Succeeded'
    assert len(design.reference) == 501
    # operating points of Fig. 10, within 1 % of the package's check values
    for (alpha, theta), gains in {(10.0, np.pi / 6): (3.3853, 0.2677), (20.0, np.pi / 6): (6.8059, 0.3257),
                                  (30.0, np.pi / 18): (8.7627, 0.4203)}.items():
        assert design.gains_for(alpha, theta) == pytest.approx(gains, rel=0.01)


def test_committed_nominal_design_is_current(designed):
    """config/barrier/designs/nominal is what the design command makes from config/barrier/params.yaml today."""
    fresh = load_design(designed)
    committed = load_design(config_path('barrier', 'designs', 'nominal'))
    assert committed.params_hash == fresh.params_hash
    for a, b in zip(committed.gains, fresh.gains):
        assert (a['k_p'], a['k_d']) == pytest.approx((b['k_p'], b['k_d']), rel=1e-3)
    peak = np.max(fresh.reference.omega_m)
    np.testing.assert_allclose(committed.reference.omega_m, fresh.reference.omega_m, atol=1e-3 * peak)
    np.testing.assert_allclose(committed.reference.u_ff, fresh.reference.u_ff, atol=1e-3 * 24.0)
