"""Arm simulator (chapter eq. (1) with friction, 20 RK4 sub-steps per frame): the integrated model, RK4 under ZOH, bad
commands, passivity."""
import math

import numpy as np
import pytest

from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.visual_servo import dynamics as dyn
from robust_control_ros.visual_servo.plant import ArmPlant, PlantDiverged, accel
from robust_control_ros.visual_servo.params import default_system_params

SP = default_system_params()
ARM = SP.arm


def test_integrated_model_equals_matrix_model():
    rng = np.random.default_rng(0)
    for arm in (ARM, ARM.with_payload(0.1, SP.geometry), ARM.with_friction(0)):
        for _ in range(200):
            q, qd, tau = rng.uniform(-4, 4, 3), rng.uniform(-5, 5, 3), rng.uniform(-3, 3, 3)
            np.testing.assert_allclose(accel(q, qd, tau, arm), dyn.forward_dynamics(q, qd, tau, arm),
                                       rtol=1e-11, atol=1e-11)


def test_numba_and_python_backends_agree():
    q0 = np.radians([10, -100, -110])
    runs = []
    for backend in ('numba', 'python'):
        plant = ArmPlant(ARM, q0=q0, backend=backend)
        for k in range(50):
            plant.step([0.3 * math.sin(k), -0.2, 0.1], 0.02)
        runs.append(plant.state)
    np.testing.assert_allclose(runs[0], runs[1], rtol=0, atol=1e-12)


def test_rk4_converges_at_fourth_order():
    q0 = np.radians([10, -100, -110])
    tau = [-0.7, 0.8, 1.0]
    ref = ArmPlant(ARM, q0=q0, n_sub=400)
    ref.step(tau, 0.2)
    errs = []
    for n_sub in (10, 20):
        p = ArmPlant(ARM, q0=q0, n_sub=n_sub)
        p.step(tau, 0.2)
        errs.append(np.max(np.abs(p.state - ref.state)))
    assert errs[1] < 1e-6
    assert 10 < errs[0] / errs[1] < 24           # 2^4 = 16


def test_passivity_energy_balance_along_a_trajectory():
    """d/dt(½ q̇ᵀMq̇ + P) = τᵀq̇ − q̇ᵀBq̇ (passivity, chapter Sec. 2.1): integrated over 2 s of piecewise-constant
    torques."""
    plant = ArmPlant(ARM, q0=np.radians([10, -100, -110]), n_sub=200)
    rng = np.random.default_rng(1)

    def energy():
        return dyn.kinetic_energy(plant.q, plant.qd, ARM) + dyn.potential(plant.q, ARM)

    e0 = energy()
    supplied = 0.0
    dt = 0.02
    for _ in range(100):
        tau = rng.uniform(-0.5, 0.5, 3)
        # trapezoid of the power over the frame from a sub-sampled run (the frame split into 20 steps)
        for _ in range(20):
            qd0 = plant.qd
            plant.step(tau, dt / 20)
            qd1 = plant.qd
            supplied += 0.5 * dt / 20 * (tau @ (qd0 + qd1) - np.asarray(ARM.b) @ (qd0 ** 2 + qd1 ** 2))
    assert energy() - e0 == pytest.approx(supplied, abs=2e-5 * max(1.0, abs(supplied)))
    assert abs(supplied) > 1e-3                       # the check is not trivial


def test_free_fall_from_rest_loses_energy_with_friction_only():
    plant = ArmPlant(ARM, q0=np.radians([0, 30, 20]))
    e = [dyn.kinetic_energy(plant.q, plant.qd, ARM) + dyn.potential(plant.q, ARM)]
    for _ in range(200):
        plant.step([0, 0, 0], 0.02)
        e.append(dyn.kinetic_energy(plant.q, plant.qd, ARM) + dyn.potential(plant.q, ARM))
    assert np.all(np.diff(e) <= 1e-12)
    lossless = ArmPlant(ARM.with_friction(0), q0=np.radians([0, 30, 20]), n_sub=40)
    e0 = dyn.potential(lossless.q, ARM)
    for _ in range(100):
        lossless.step([0, 0, 0], 0.02)
    assert dyn.kinetic_energy(lossless.q, lossless.qd, ARM) + dyn.potential(lossless.q, ARM) == pytest.approx(
        e0, abs=1e-7)


@pytest.mark.parametrize('tau', [[0, 0], [0, math.nan, 0], [0, 0, math.inf], 'abc', None])
def test_bad_torque_is_refused_and_state_untouched(tau):
    plant = ArmPlant(ARM, q0=[0.1, 0.2, 0.3])
    plant.step([0.1, 0.1, 0.1], 0.02)
    before, t = plant.state, plant.t
    with pytest.raises(CommandError):
        plant.step(tau, 0.02)
    np.testing.assert_array_equal(plant.state, before)
    assert plant.t == t


def test_bad_dt_is_refused():
    plant = ArmPlant(ARM)
    with pytest.raises(CommandError):
        plant.step([0, 0, 0], 0.0)


def test_divergence_is_detected():
    plant = ArmPlant(ARM, n_sub=1)
    with pytest.raises(PlantDiverged):
        for _ in range(100):
            plant.step([1e5, 1e5, 1e5], 0.02)
    assert plant.diverged
    with pytest.raises(PlantDiverged):
        plant.step([0, 0, 0], 0.02)
    plant.reset()
    assert not plant.diverged and plant.t == 0.0 and np.all(plant.state == 0)


def test_measure_is_q_and_reset_restores_initial_state():
    q0 = np.radians([10, -100, -110])
    plant = ArmPlant(ARM, q0=q0, qd0=[0.1, 0, 0], t0=1.0)
    np.testing.assert_array_equal(plant.measure(), q0)
    plant.step([0, 0, 0], 0.02)
    assert plant.t == pytest.approx(1.02)
    plant.reset()
    np.testing.assert_array_equal(plant.state, np.concatenate([q0, [0.1, 0, 0]]))


@pytest.mark.parametrize('kwargs, field', [({'n_sub': 0}, 'n_sub'), ({'backend': 'c'}, 'backend'),
                                           ({'q0': [0, 0]}, 'q0'), ({'qd0': [0, 'x', 0]}, 'qd0[1]')])
def test_constructor_errors_name_the_field(kwargs, field):
    with pytest.raises(ConfigError) as info:
        ArmPlant(ARM, **kwargs)
    assert info.value.field == field
