"""Plant simulator: EE-coordinate RK4 with ZOH, measurement model, refusal of bad input."""
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.ra_pkm import dynamics as dyn
from robust_control_ros.ra_pkm import kinematics as kin
from robust_control_ros.ra_pkm.plant import PlantLeftWorkspace, RaPkmPlant


def _kinetic_energy(plant, p):
    q, qd = plant.q, plant.qd
    return 0.5 * qd @ dyn.mass_matrix(p, q) @ qd


def test_free_motion_keeps_kinetic_energy(model, p):
    """Free motion keeps the kinetic energy to about 2.5e-8 relative over 1 s with RK4 at 1 ms."""
    plant = RaPkmPlant(model, [0.02, -0.03], [0.15, 0.1])
    e0 = _kinetic_energy(plant, p)
    for _ in range(1000):
        plant.step(np.zeros(3), 1e-3)
    assert abs(_kinetic_energy(plant, p) - e0) / e0 < 1e-7
    np.testing.assert_allclose(kin.loop_constraints(p, plant.q), 0, atol=1e-15)   # cannot drift off V


def test_rk4_converges_at_fourth_order(model):
    def end(n_sub):
        plant = RaPkmPlant(model, [0.0, -0.05], [0.2, 0.1], n_sub=n_sub)
        for _ in range(100):
            plant.step([0.01, -0.02, 0.005], 2e-3)
        return plant.state
    ref = end(16)
    e1, e2 = np.linalg.norm(end(1) - ref), np.linalg.norm(end(2) - ref)
    assert 10 < e1 / e2 < 24


def test_measurement_model(model, p):
    plant = RaPkmPlant(model, [0.0, -0.14], offset=[4e-3, 3e-3, -2e-3], quantization=2 * math.pi / 4096)
    m = plant.measure()
    q = kin.inverse_kinematics(p, [0.0, -0.14])
    step = 2 * math.pi / 4096
    np.testing.assert_allclose(m[:3], step * np.round((q[:3] + [4e-3, 3e-3, -2e-3]) / step), atol=1e-15)
    assert np.all(np.abs(m[:3] - (q[:3] + [4e-3, 3e-3, -2e-3])) <= step / 2 + 1e-15)
    np.testing.assert_array_equal(m[3:], 0.0)
    # angles are wrapped to (−π, π]: V3 has q^3 = 3.0239 rad; +0.2 rad offset wraps it
    plant = RaPkmPlant(model, [-0.121244, 0.07], offset=[0, 0, 0.2])
    assert -math.pi < plant.measure()[2] < 0


def test_bad_commands_are_refused_and_leave_the_state(model):
    plant = RaPkmPlant(model, [0.0, 0.0])
    before = plant.state
    for bad in ([0.0, math.nan, 0.0], [0.0, 0.0], 'abc', [0, 0, math.inf]):
        with pytest.raises(CommandError):
            plant.step(bad, 1e-3)
    with pytest.raises(CommandError):
        plant.step([0, 0, 0], -1e-3)
    np.testing.assert_array_equal(plant.state, before)
    assert plant.t == 0.0


def test_leaving_the_workspace_raises_and_keeps_the_last_state(model):
    plant = RaPkmPlant(model, [0.0, -0.16], [0.0, -2.0])
    with pytest.raises(PlantLeftWorkspace):
        for _ in range(200):
            plant.step([0, 0, 0], 1e-3)
    state = plant.state
    with pytest.raises(PlantLeftWorkspace):
        plant.step([0, 0, 0], 1e-3)
    np.testing.assert_array_equal(plant.state, state)


@pytest.mark.parametrize('kwargs, field', [
    (dict(x0=[0.0, -0.5]), 'x0'),
    (dict(x0=[0.0, 0.0], offset=[0, 0]), 'offset'),
    (dict(x0=[0.0, 0.0], quantization=-1), 'quantization'),
    (dict(x0=[0.0, 0.0], n_sub=0), 'n_sub'),
])
def test_bad_configuration_names_the_field(model, kwargs, field):
    with pytest.raises(ConfigError) as exc:
        RaPkmPlant(model, **kwargs)
    assert exc.value.field == field


def test_geometric_imperfection_acts_like_an_offset(model, p):
    """A plant with B_3 moved reports, at the same EE position, the IK angles of its own geometry."""
    moved = model.with_base_offsets([[0, 0], [0, 0], [0.5e-3, -0.3e-3]])
    plant = RaPkmPlant(moved, [0.0, -0.14])
    q_model = kin.inverse_kinematics(p, [0.0, -0.14])
    delta = plant.measure()[:3] - q_model[:3]
    assert delta[0] == delta[1] == 0.0 and abs(delta[2]) > 1e-3


@pytest.mark.slow
def test_uncompiled_fallback_runs_the_same_source():
    """NUMBA_DISABLE_JIT=1 runs every kernel as plain numpy/Python: same closed-loop torques."""
    code = ('import numpy as np\n'
            'from robust_control_ros.ra_pkm import jit, simulate\n'
            'from robust_control_ros.ra_pkm.scenarios import load_ra_pkm_scenario\n'
            'sc = load_ra_pkm_scenario("ra_pkm_s8")\n'
            'out = [jit.COMPILED]\n'
            'for mode in ("pd_af", "ctc", "ctc_minimal"):\n'
            '    case = sc.cases[0].__class__(mode, sc.cases[0].plant, {"mode": mode})\n'
            '    b = simulate.build(sc, case)\n'
            '    log = simulate.simulate(b["plant"], b["controller"], b["reference"], b["Ts"], 0.02)\n'
            '    out.append(log.c[-1].tolist())\n'
            'print(repr(out))\n')
    root = Path(__file__).resolve().parents[2]
    results = []
    for disable in ('1', '0'):
        env = dict(os.environ, NUMBA_DISABLE_JIT=disable)
        done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, env=env, cwd=root,
                              timeout=300)
        assert done.returncode == 0, done.stderr
        results.append(eval(done.stdout.strip().splitlines()[-1]))
    assert results[0][0] is False
    np.testing.assert_allclose(np.array(results[0][1:]), np.array(results[1][1:]), rtol=1e-12, atol=1e-15)
