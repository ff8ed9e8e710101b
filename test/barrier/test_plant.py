"""Plant simulator (paper (9), (13), (14)): driver modes, staircase check values, current
positivity and flyback braking, Karnopp friction, end stops, sensing options, backends, bad input."""
import math
from dataclasses import replace

import numpy as np
import pytest

from robust_control_ros.barrier import mechanism as mech
from robust_control_ros.barrier.params import default_barrier_params
from robust_control_ros.barrier.plant import BarrierPlant, PeriodRecord
from robust_control_ros.errors import CommandError, ConfigError

HALF_PI = 0.5 * math.pi


@pytest.fixture(scope='module')
def p():
    return default_barrier_params()


def staircase_speeds(plant):
    """ω_m at t = 0.49 / 0.99 / 1.49 s of the δ = 0.45 / 0.55 / 0.65 staircase (0.5 s each)."""
    speeds = []
    for k in range(150):
        if k in (49, 99, 149):
            speeds.append(plant.state.omega_m)
        plant.step(0.45 if k < 50 else 0.55 if k < 100 else 0.65)
    return np.array(speeds)


STAIRCASE = {
    'switched': (248.6, 301.4, 296.6),
    'paper_avg': (232.4, 264.8, 263.6),
    'ideal_avg': (259.6, 307.9, 303.4),
}


@pytest.mark.parametrize('mode', list(STAIRCASE))
def test_open_loop_staircase(p, mode):
    speeds = staircase_speeds(BarrierPlant(p, mode=mode))
    np.testing.assert_allclose(speeds, STAIRCASE[mode], rtol=0.01)


def test_switched_limit_matches_ideal_diode_average(p):
    ideal_switch = replace(p, L_a=1e-6, V_D=0.0)
    switched = staircase_speeds(BarrierPlant(ideal_switch, n_sub=2000))
    np.testing.assert_allclose(switched, (259.3, 308.2, 303.5), rtol=0.01)
    ideal = staircase_speeds(BarrierPlant(p, mode='ideal_avg'))
    np.testing.assert_allclose(switched, ideal, rtol=0.003)
    # (14) is 10-14 % weaker than the real driver
    paper = staircase_speeds(BarrierPlant(p, mode='paper_avg'))
    real = staircase_speeds(BarrierPlant(p))
    assert np.all(paper < 0.95 * real)


def test_peak_current_about_three_times_mean(p):
    plant = BarrierPlant(p)
    rec = plant.step(0.45)          # start-up period: about 10 A mean
    assert 8.0 < rec.i_mean < 12.0
    assert 2.5 < rec.i_max / rec.i_mean < 3.5
    for _ in range(20):
        rec = plant.step(0.6)
    assert 2.0 < rec.i_max / rec.i_mean < 4.0
    # the averaged model has no current pulses
    avg = BarrierPlant(p, mode='paper_avg')
    rec = avg.step(0.45)
    assert rec.i_max / rec.i_mean < 1.5


@pytest.mark.parametrize('mode, average', [('paper_avg', 'averaged_voltage'), ('ideal_avg', 'ideal_average_voltage')])
def test_averaged_modes_apply_their_average_with_current_back_emf(p, mode, average):
    # e_a is re-evaluated at every sub-step, so the period's mean terminal voltage lies
    # between the averages at the back-EMF of the period start and of the period end
    from robust_control_ros.barrier import driver
    plant = BarrierPlant(p, mode=mode)
    plant.reset(theta_m=0.5 * HALF_PI / p.N_g, omega_m=100.0)
    rec = plant.step(0.6)
    e0, e1 = p.k_t * rec.omega_m, p.k_t * plant.state.omega_m
    assert e1 > e0 + 0.1                                 # the speed changes noticeably in one period
    u0, u1 = (getattr(driver, average)(0.6, e, p.V_hat) for e in (e0, e1))
    assert min(u0, u1) < rec.u_a_mean < max(u0, u1)


def test_bridge_drops_reduce_speed_scenario_s7(p):
    nominal = staircase_speeds(BarrierPlant(p))
    bridge = staircase_speeds(BarrierPlant(replace(p, n_br=2)))
    assert np.all(bridge < nominal)


def test_current_never_negative(p):
    # coarse sub-steps (h = 0.5 ms) make the unprojected exponential update undershoot below zero
    rng = np.random.default_rng(3)
    for mode in ('switched', 'paper_avg', 'ideal_avg'):
        plant = BarrierPlant(p, mode=mode, n_sub=20, wind=(150.0, 50.0, 2.0), backend='python')
        plant.reset(theta_m=0.3 * HALF_PI / p.N_g, omega_m=-150.0)
        for k in range(60):
            rec = plant.step(float(rng.choice([0.0, 0.2, 0.5, 1.0])))
            assert plant.state.i_a >= 0.0 and rec.i_mean >= 0.0 and rec.i_max >= 0.0


def test_flyback_braking_when_driven_backwards(p):
    theta_mid = 0.5 * HALF_PI / p.N_g
    omega0 = -200.0                                   # e_a = -14 V < -V_D
    switched = BarrierPlant(p)
    switched.reset(theta_m=theta_mid, omega_m=omega0)
    rec = switched.step(0.0)                          # gate off all period: only the flyback path
    i_expected = (-p.V_D - p.k_t * omega0) / p.R_a  # steady braking current at the initial speed
    assert rec.i_mean > 0.5 * i_expected
    assert rec.i_max == pytest.approx(i_expected, rel=0.1)
    # the averaged model cannot brake electrically: the motor decelerates less
    avg = BarrierPlant(p, mode='paper_avg')
    avg.reset(theta_m=theta_mid, omega_m=omega0)
    rec_avg = avg.step(0.0)
    assert rec_avg.i_max == 0.0
    assert abs(switched.state.omega_m) < abs(avg.state.omega_m)
    # below the diode threshold no current flows: -V_D < e_a < 0
    slow = BarrierPlant(p)
    slow.reset(theta_m=theta_mid, omega_m=-0.5 * p.V_D / p.k_t)
    assert slow.step(0.0).i_max == 0.0


def test_plastic_open_stop_impact_recorded(p):
    plant = BarrierPlant(p)
    plant.reset(theta_m=0.8 * HALF_PI / p.N_g)
    records = [plant.step(1.0) for _ in range(60)]
    impacts = [r for r in records if r.impact is not None]
    assert len(impacts) == 1                                   # plastic: hits once and stays
    hit = impacts[0]
    assert plant.first_open_contact == hit.impact
    assert hit.t <= hit.impact.t < hit.t + p.T
    assert hit.impact.omega_bar == pytest.approx(p.N_g * hit.omega_m, rel=0.05)
    assert hit.impact.omega_bar > 0.5                          # full duty: a hard hit
    assert hit.impact.tip_speed == pytest.approx(p.l_a * hit.impact.omega_bar)
    after = records[records.index(hit) + 1:]
    assert all(r.contact == 'open' and r.omega_m == 0.0 and r.theta_bar == pytest.approx(HALF_PI)
               for r in after)
    state = plant.state
    assert state.contact == 'open' and state.omega_m == 0.0 and state.theta_bar == pytest.approx(HALF_PI)


def test_restitution_bounces_then_settles(p):
    plant = BarrierPlant(p, restitution=0.3)
    plant.reset(theta_m=0.8 * HALF_PI / p.N_g)
    records = [plant.step(1.0) for _ in range(100)]
    impacts = [r.impact for r in records if r.impact is not None]
    first = plant.first_open_contact
    assert first == impacts[0]
    k_first = next(k for k, r in enumerate(records) if r.impact is not None)
    # free motion after the first impact: the bar leaves the stop moving backwards
    rebound = [r for r in records[k_first + 1:k_first + 4] if r.contact is None]
    assert rebound and min(r.omega_m for r in rebound) < 0.0
    assert len(impacts) >= 2 and impacts[1].omega_bar < impacts[0].omega_bar
    assert plant.state.contact == 'open' and plant.state.omega_m == 0.0


def test_restitution_rebound_speed_is_e_r_times_impact_speed(p):
    # sub-step resolution: one period with n_sub large enough to see the first rebound sub-step
    plant = BarrierPlant(p, restitution=0.3, n_sub=1000)
    stop = HALF_PI / p.N_g
    plant.reset(theta_m=stop - 0.2, omega_m=250.0, i_a=5.0)   # 0.8 ms to the stop
    rec = plant.step(0.0)
    assert rec.impact is not None
    # after the rebound the motor moves backwards at most e_r times the impact speed
    assert -0.3 * rec.impact.omega_bar / p.N_g - 1e-6 <= plant.state.omega_m < 0.0
    assert plant.state.contact is None


def test_friction_holds_unpowered_bar_at_both_stops(p):
    closed = BarrierPlant(p)
    for _ in range(100):
        closed.step(0.0)
    assert closed.state.theta_m == 0.0 and closed.state.contact == 'closed'
    opened = BarrierPlant(p)
    opened.reset(theta_m=HALF_PI / p.N_g)
    for _ in range(100):
        opened.step(0.0)
    assert opened.state.theta_bar == pytest.approx(HALF_PI, abs=1e-12) and opened.state.contact == 'open'
    # with 10 % less Coulomb friction (0.0675 < 0.0734 N m) the bar leaves the open stop
    weak = BarrierPlant(p.with_mismatch(fr_scale=0.9))
    weak.reset(theta_m=HALF_PI / p.N_g)
    for _ in range(100):
        weak.step(0.0)
    assert weak.state.theta_bar < HALF_PI - 1e-3 and weak.state.contact is None


def test_karnopp_stick_in_mid_stroke(p):
    # at rest mid-stroke with a net torque below tau_c the bar does not move
    theta = 0.5 * HALF_PI / p.N_g                          # bar at 45 deg: tau_r = 0
    plant = BarrierPlant(p)
    plant.reset(theta_m=theta)
    for _ in range(20):
        plant.step(0.0)
    assert plant.state.theta_m == theta and plant.state.omega_m == 0.0 and plant.state.contact is None
    assert abs(mech.motor_side_load_torque(p, theta, 0.0)) < p.tau_c


def test_wind_positive_opposes_opening(p):
    speeds = []
    for tau_w0 in (-10.0, 0.0, 10.0):
        plant = BarrierPlant(p, mode='paper_avg', wind=(tau_w0, 5.0, 0.5))
        for _ in range(60):
            plant.step(0.6)
        speeds.append(plant.state.omega_m)
    assert speeds[0] > speeds[1] > speeds[2]


def test_one_period_actuation_delay(p):
    plant = BarrierPlant(p, delay=1)
    deltas = [0.3, 0.5, 0.7, 0.2]
    applied = [plant.step(d).delta_applied for d in deltas]
    assert applied == [0.0, 0.3, 0.5, 0.7]
    plant.reset()
    assert plant.step(0.9).delta_applied == 0.0


def test_encoder_speed_and_quantisation(p):
    plant = BarrierPlant(p, speed_meas='enc', cpr=256)
    step = 2 * math.pi / 256
    assert plant.measure().omega_m == 0.0
    previous = plant.measure().theta_m
    for k in range(40):
        plant.step(0.6)
        m = plant.measure()
        theta = plant.state.theta_m
        assert m.theta_m <= theta < m.theta_m + step                   # floor quantiser
        assert m.theta_m / step == pytest.approx(round(m.theta_m / step), abs=1e-9)
        assert m.omega_m == pytest.approx((m.theta_m - previous) / p.T, rel=1e-12, abs=1e-9)
        assert plant.measure() == m                                    # measuring does not change state
        previous = m.theta_m
    ideal = BarrierPlant(p)
    ideal.step(0.6)
    assert ideal.measure().omega_m == ideal.state.omega_m


def test_first_encoder_speed_is_zero_after_reset_in_motion(p):
    plant = BarrierPlant(p, speed_meas='enc')
    plant.reset(theta_m=100.0, omega_m=200.0)
    assert plant.measure().omega_m == 0.0 and plant.measure().theta_m == 100.0


def _run(plant, deltas):
    return [plant.step(d) for d in deltas]


@pytest.mark.parametrize('mode', ['switched', 'paper_avg', 'ideal_avg'])
def test_numba_and_python_backends_agree(p, mode):
    deltas = [1.0] * 35 + [0.0] * 10 + [0.55] * 10 + [1.0] * 10
    kw = dict(mode=mode, n_sub=40, wind=(5.0, 3.0, 0.5), restitution=0.2)
    records = {}
    for backend in ('numba', 'python'):
        plant = BarrierPlant(p, backend=backend, **kw)
        plant.reset(theta_m=0.85 * HALF_PI / p.N_g)
        records[backend] = (_run(plant, deltas), plant.state, plant.first_open_contact)
    fast, slow = records['numba'], records['python']
    assert fast[2] is not None and slow[2] is not None        # the run reaches the open stop
    for a, b in zip(fast[0], slow[0]):
        for name in ('i_mean', 'i_max', 'u_a_mean', 'theta_m', 'omega_m'):
            assert getattr(a, name) == pytest.approx(getattr(b, name), rel=1e-9, abs=1e-9), name
        assert a.contact == b.contact
    assert fast[2].t == pytest.approx(slow[2].t, abs=1e-12)
    assert fast[2].omega_bar == pytest.approx(slow[2].omega_bar, rel=1e-9)


def test_step_rejects_bad_duty_cycle(p):
    plant = BarrierPlant(p)
    plant.step(0.5)
    before = plant.state
    for bad in (float('nan'), float('inf'), -0.01, 1.01, 'half', None, True):
        with pytest.raises(CommandError):
            plant.step(bad)
    assert plant.state == before and plant.k == 1
    assert isinstance(plant.step(np.float64(1.0)), PeriodRecord)


@pytest.mark.parametrize('option, value, field', [
    ('mode', 'pwm', 'mode'), ('n_sub', 0, 'n_sub'), ('n_sub', 2.5, 'n_sub'), ('wind', (1.0, 2.0), 'wind'),
    ('wind', (0.0, 0.0, -1.0), 'wind.f_w'), ('wind', ('x', 0.0, 0.5), 'wind.tau_w0'),
    ('restitution', 0.5, 'restitution'), ('speed_meas', 'gps', 'speed_meas'), ('cpr', 0, 'cpr'),
    ('delay', -1, 'delay'), ('backend', 'cuda', 'backend')])
def test_plant_options_are_validated(p, option, value, field):
    with pytest.raises(ConfigError) as err:
        BarrierPlant(p, **{option: value})
    assert err.value.field == field


def test_plant_needs_barrier_params():
    with pytest.raises(ConfigError) as err:
        BarrierPlant({'R_a': 0.8})
    assert err.value.field == 'params'


def test_time_and_state_bookkeeping(p):
    plant = BarrierPlant(p, mode='paper_avg')
    assert plant.t == 0.0 and plant.k == 0 and plant.state.contact == 'closed'
    first = plant.step(0.5)
    assert first.t == 0.0 and first.theta_m == 0.0 and first.contact == 'closed'
    second = plant.step(0.5)
    assert second.t == pytest.approx(p.T) and plant.t == pytest.approx(2 * p.T)
    assert second.e_a == pytest.approx(p.k_t * second.omega_m)
    s = plant.state
    assert s.theta_bar == pytest.approx(p.N_g * s.theta_m) and s.omega_bar == pytest.approx(p.N_g * s.omega_m)
    plant.reset()
    assert plant.k == 0 and plant.state.theta_m == 0.0 and plant.first_open_contact is None
    with pytest.raises(ConfigError) as err:
        plant.reset(theta_m=-1.0)
    assert err.value.field == 'theta_m'
