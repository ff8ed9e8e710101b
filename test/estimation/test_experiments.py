"""Experiment simulators: the identification rig, the barrier plant's own plant_state, PMSM injection."""
import math

import numpy as np
import pytest

from robust_control_ros.barrier.params import default_barrier_params
from robust_control_ros.barrier.plant import BarrierPlant
from robust_control_ros.errors import ConfigError
from robust_control_ros.estimation import codes
from robust_control_ros.estimation.barrier_experiments import gearmotor_staircase, locked_rotor_steps
from robust_control_ros.estimation.offline import fit_record
from robust_control_ros.estimation.pmsm_experiment import (CurrentLoop, DqMotor, injection_schedule,
                                                           simulate_imposed_speed)
from robust_control_ros.estimation.rig import RigMotor, simulate_rig
from robust_control_ros.estimation.signals import BARRIER_FIELDS

from .conftest import S1_MOTOR, TS


def test_rig_records_carry_the_barrier_plant_state_labels():
    p = default_barrier_params()
    for rec in (locked_rotor_steps(p, duration=0.2), gearmotor_staircase(p, levels=(4.0, 8.0), dwell=0.05)):
        assert set(BARRIER_FIELDS.values()) <= set(rec)
        assert rec['t'][1] - rec['t'][0] == pytest.approx(0.5e-3)
    st = gearmotor_staircase(p, levels=(12.0,), dwell=0.3, noise={})
    # free gear-motor at 12 V in steady state: k_t i = b ω + τ_c and u = R i + k_t ω
    w, i = st['omega_true'][-1], st['i_true'][-1]
    assert p.k_t * i == pytest.approx(p.b_mg * w + p.tau_c, rel=1e-6)
    assert 12.0 == pytest.approx(p.R_a * i + p.k_t * w, rel=1e-6)


@pytest.mark.parametrize('kw, field', [({'setup': 'stuck'}, 'setup'), ({'delay': 0.5e-3}, 'delay'),
                                       ({'driver': 'unidirectional', 'setup': 'free'}, 'driver')])
def test_rig_options_are_checked(kw, field):
    with pytest.raises(ConfigError) as info:
        simulate_rig(S1_MOTOR, np.ones(10), TS, **kw)
    assert info.value.field == field


def test_unidirectional_driver_freewheels_and_floats():
    u = np.concatenate(([0.0], np.full(40, 6.0), np.zeros(40)))
    rec = simulate_rig(S1_MOTOR, u, TS, setup='locked', driver='unidirectional')
    off = rec['i_true'][41:]
    assert off.min() == 0.0 and np.all(np.diff(off) <= 0.0)           # clamped at zero, never negative
    assert rec['u_a_mean'][42] == pytest.approx(-0.7, abs=1e-9)        # freewheel diode while i > 0
    assert rec['u_a_mean'][-1] == 0.0                                  # then the terminal floats at e_a = 0


@pytest.mark.parametrize('mode', ['paper_avg', 'switched'])
def test_barrier_plant_state_gives_r_a_with_the_rotor_locked(mode):
    # the package's barrier plant, rotor held on the closed stop by a head wind, duty steps at 100 Hz:
    # period means of voltage and current obey (11) with d = 0 (the averaging acts like a delay inside the
    # period), so R_a follows; at 100 Hz the pole is e^{-10}: L_a is not identifiable (hence the rig:
    # 2 kHz, DC supply)
    p = default_barrier_params()
    plant = BarrierPlant(p, mode=mode, wind=(1000.0, 0.0, 0.5))
    delta = np.repeat(np.random.default_rng(0).uniform(0.2, 0.6, 60), 5)
    rec = {k: np.zeros(delta.size) for k in ('t', 'u_a_mean', 'i_mean', 'omega_m')}
    for k, d in enumerate(delta):
        r = plant.step(d)
        rec['t'][k], rec['u_a_mean'][k], rec['i_mean'][k], rec['omega_m'][k] = r.t, r.u_a_mean, r.i_mean, r.omega_m
    assert np.all(rec['omega_m'] == 0.0)
    res = fit_record(rec, 'dc_locked_rotor', {'scale': {'current': 10.0, 'voltage': 10.0}}, method='ls')
    assert res.value('R_a') == pytest.approx(p.R_a, rel=1e-3)
    assert codes.POOR_EXCITATION in res.warnings
    if mode == 'paper_avg':
        # noise-free averaged driver: even the tiny pole is exact, and the equivalent delay is the one of the
        # period mean: e^{-a(T - Δ)} = c, c the mean decay factor over the plant's n_sub sub-step ends
        a, h, n = p.R_a / p.L_a, p.T / plant.n_sub, plant.n_sub
        c = math.exp(-a * h) * (1 - math.exp(-a * p.T)) / (n * (1 - math.exp(-a * h)))
        assert res.value('delay') == pytest.approx(p.T + math.log(c) / a, rel=1e-6)
        assert res.value('L_a') == pytest.approx(p.L_a, rel=1e-6)
    else:                     # chopped rectified sine: L_a undetermined
        assert res.std('L_a') > 0.5 * p.L_a


def test_imposed_speed_stand_of_s3():
    # scenario S3: voltages peak at about 180 V (d) and 275 V (q), no saturation; i_q tracks 100 A
    idr = injection_schedule(np.random.default_rng(0), (-30.0, 10.0), (5e-3, 10e-3, 20e-3), 2.0, 1e-4)
    assert set(np.unique(idr)) == {-30.0, 10.0}
    rec = simulate_imposed_speed(DqMotor(), CurrentLoop(), 1e-4, 2.0, omega_final=1497.5, ramp_time=1.5,
                                 id_ref=idr, iq_ref=100.0)
    assert np.abs(rec['u_d']).max() == pytest.approx(178.0, rel=0.05)
    assert np.abs(rec['u_q']).max() == pytest.approx(275.0, rel=0.05)
    assert np.mean(rec['i_q'][rec['t'] > 1.0]) == pytest.approx(100.0, rel=1e-2)
    assert rec['omega'][-1] == pytest.approx(1497.5 / 22)
    py = simulate_imposed_speed(DqMotor(), CurrentLoop(), 1e-4, 0.01, omega_final=500.0, ramp_time=0.0,
                                id_ref=-30.0, iq_ref=100.0, backend='python')
    nb = simulate_imposed_speed(DqMotor(), CurrentLoop(), 1e-4, 0.01, omega_final=500.0, ramp_time=0.0,
                                id_ref=-30.0, iq_ref=100.0)
    assert np.allclose(py['i_d'], nb['i_d'], rtol=1e-12, atol=1e-9)


def test_rig_gear_motor_speed_matches_the_barrier_plant_motor():
    # the rig integrates the same motor equations as the barrier plant (with the boom uncoupled)
    p = default_barrier_params()
    motor = RigMotor.from_barrier(p)
    assert (motor.R_a, motor.L_a, motor.k_t, motor.J, motor.b, motor.tau_c) == (
        p.R_a, p.L_a, p.k_t, p.J_mg, p.b_mg, p.tau_c)


def test_rig_plant_object_steps_like_the_packages_plants():
    from robust_control_ros.errors import CommandError
    from robust_control_ros.estimation.rig import RigPlant
    plant = RigPlant(S1_MOTOR, TS, setup='locked', delay=1.5e-4, noise={'current': 0.02}, seed=1)
    first = plant.measure()
    assert first.t == 0.0 and first.i_true == 0.0 and plant.measure() == first
    s = plant.step(6.0)
    with pytest.raises(CommandError):
        plant.step(float('nan'))
    assert plant.k == 1 and plant.measure() == s
    # exact exponential: i(t_1 − Δ) = (u/R)(1 − e^{−(T_s − Δ) R/L}) from rest
    assert s.i_true == pytest.approx(3.0 * (1 - math.exp(-(TS - 1.5e-4) * 2.0 / 4e-3)), rel=1e-12)
    assert s.u_a_mean == 6.0 and s.i_mean != s.i_true
    batch = simulate_rig(S1_MOTOR, np.array([0.0, 6.0]), TS, setup='locked', delay=1.5e-4)
    assert batch['i_true'][1] == s.i_true
