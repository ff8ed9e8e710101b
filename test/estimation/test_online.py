"""The online estimator a node feeds sample by sample: API and bad input.

Each bad-input kind has a test: the sample is rejected and counted, θ and P do not move,
and the published estimate is held and flagged.
"""
import math

import numpy as np
import pytest

from robust_control_ros.errors import CommandError
from robust_control_ros.estimation import codes
from robust_control_ros.estimation.batch import stacked_rows
from robust_control_ros.estimation.config import estimator_config
from robust_control_ros.estimation.dc_motor import LockedRotorModel
from robust_control_ros.estimation.online import make_online_estimator, run_online
from robust_control_ros.estimation.samples import align_record

from .conftest import TS

S1 = {'sample_time': TS, 'estimator': 'rls', 'memory_time': None, 'p0': 1e3}


def _est(**over):
    return make_online_estimator(estimator_config('dc_locked_rotor', {**S1, **over}))


def _sample(rec, k, **extra):
    return {'u_a_mean': rec['u_a_mean'][k], 'i_mean': rec['i_mean'][k], 'omega_m': rec['omega_m'][k], **extra}


def _feed(est, rec, start, stop):
    for k in range(start, stop):
        est.update(rec['t'][k], _sample(rec, k))
    return est.estimate


def test_node_api_labels_sequences_and_refusals(s1_record):
    est = _est()
    first = est.update(0.0, _sample(s1_record, 0))
    assert first.status == 'INIT' and first.names == ('R_a', 'L_a', 'delay')
    theta = est.rec.theta.copy()
    with pytest.raises(CommandError):
        est.update(TS, {'u_a_mean': 1.0})                           # no current
    with pytest.raises(CommandError):
        est.update(TS, {'u_a_mean': 'x', 'i_mean': 1.0})
    with pytest.raises(CommandError):
        est.update(float('nan'), _sample(s1_record, 1))
    with pytest.raises(CommandError):
        est.update(TS, (1.0, 2.0))                                   # wrong length
    assert est.n_samples == 1 and np.array_equal(est.rec.theta, theta)
    est.update(TS, (s1_record['u_a_mean'][1], s1_record['i_mean'][1], 0.0))    # roles order also accepted
    final = _feed(est, s1_record, 2, len(s1_record['t']))
    assert final.status == 'CONVERGED'
    assert final.value('R_a') == pytest.approx(2.0, rel=3e-3)
    assert final.covariance.shape == (3, 3) and np.all(final.std_dev[:2] > 0)


def test_reset_and_freeze(s1_record):
    est = _est()
    _feed(est, s1_record, 0, 2000)
    frozen = est.freeze()
    assert frozen.status == 'FROZEN' and codes.FROZEN in frozen.warnings
    theta = est.rec.theta.copy()
    _feed(est, s1_record, 2000, 2500)
    assert np.array_equal(est.rec.theta, theta) and np.array_equal(est.estimate.values, frozen.values)
    est.freeze(False)
    assert _feed(est, s1_record, 2500, 4000).status == 'CONVERGED'
    est.reset()
    assert est.estimate.status == 'INIT' and est.samples_used == 0 and est.rejected[codes.GAP] == 0
    assert np.array_equal(est.rec.theta, est.model.initial_theta())


def _fed_until(est, rec, k):
    _feed(est, rec, 0, k)
    return est.rec.theta.copy(), est.rec.P.copy()


def test_nan_sample_is_counted_and_does_not_move_theta(s1_record):
    est = _est()
    theta, P = _fed_until(est, s1_record, 1500)
    est.update(s1_record['t'][1500], _sample(s1_record, 1500, i_mean=float('nan')))
    est.update(s1_record['t'][1501], _sample(s1_record, 1501))     # the lag chain is rebuilt first
    assert np.array_equal(est.rec.theta, theta) and np.array_equal(est.rec.P, P)
    assert est.rejected[codes.NONFINITE_INPUT] == 1 and est.samples_rejected == 1
    assert np.all(np.isfinite(est.estimate.values))


@pytest.mark.parametrize('flag, code', [(codes.FLAG_VOLTAGE_SATURATED, codes.SATURATION),
                                        (codes.FLAG_CURRENT_CLIPPED, codes.CLIPPING),
                                        (codes.FLAG_INVALID, None)])
def test_saturated_and_clipped_samples_are_excluded(s1_record, flag, code):
    est = _est()
    theta, P = _fed_until(est, s1_record, 1500)
    corrupted = _sample(s1_record, 1500, flags=flag)
    corrupted['i_mean'] *= 3.0                      # what the flag warns about: the value is not the truth
    corrupted['u_a_mean'] *= 3.0
    est.update(s1_record['t'][1500], corrupted)
    assert np.array_equal(est.rec.theta, theta) and np.array_equal(est.rec.P, P)
    if code:
        assert est.rejected[code] == 1
    final = _feed(est, s1_record, 1501, 4000)
    assert final.value('R_a') == pytest.approx(2.0, rel=3e-3)


def test_voltage_limit_rejects_like_the_flag(s1_record):
    est = _est(limits={'u_sat': 11.5, 'i_clip': None, 'i_min': None, 'omega_lock': 1.0})
    _feed(est, s1_record, 0, 4000)
    n_sat = int(np.count_nonzero(np.abs(s1_record['u_a_mean']) >= 11.5))
    assert est.rejected[codes.SATURATION] == n_sat > 0


def test_dropped_and_out_of_order_samples(s1_record):
    est = _est()
    theta, P = _fed_until(est, s1_record, 1500)
    est.update(s1_record['t'][1499], _sample(s1_record, 1499))      # older than the last: dropped
    assert est.rejected[codes.OUT_OF_ORDER] == 1 and np.array_equal(est.rec.theta, theta)
    est.update(s1_record['t'][1505], _sample(s1_record, 1505))      # 1500-1504 lost: a gap
    assert est.rejected[codes.GAP] == 1 and np.array_equal(est.rec.theta, theta) and np.array_equal(est.rec.P, P)
    seq_est = _est()
    for k in range(100):
        if k != 50:
            seq_est.update(s1_record['t'][k], _sample(s1_record, k, seq=k))
    assert seq_est.rejected[codes.GAP] == 1
    final = _feed(est, s1_record, 1506, 4000)
    assert final.value('R_a') == pytest.approx(2.0, rel=3e-3) and final.gaps == 1


def test_outlier_is_rejected_after_the_warm_up(s1_record):
    est = _est()
    theta, P = _fed_until(est, s1_record, 1500)
    est.update(s1_record['t'][1500], _sample(s1_record, 1500, i_mean=s1_record['i_mean'][1500] + 3.0))
    assert est.rejected[codes.OUTLIER] == 1
    assert np.array_equal(est.rec.theta, theta) and np.array_equal(est.rec.P, P)


def test_no_excitation_holds_the_published_values_and_stops_forgetting(s1_record):
    # well excited for 1 s, then a constant voltage: POOR_EXCITATION, published values held,
    # forgetting off (conditional forgetting) so that P does not wind up
    est = _est(memory_time=0.2)
    good = _feed(est, s1_record, 0, 2000)
    assert good.status in ('CONVERGING', 'CONVERGED')
    i_ss = 6.0 / 2.0
    trace, status = [], []
    for k in range(2000, 4000):
        est.update(k * TS, {'u_a_mean': 6.0, 'i_mean': i_ss, 'omega_m': 0.0})
        trace.append(np.trace(est.rec.P))
        status.append(est.estimate.status)
    poor = est.estimate
    detected = status.index('POOR_EXCITATION')
    assert detected * TS <= 0.25                                   # within about one PE window
    assert poor.status == 'POOR_EXCITATION'
    assert codes.POOR_EXCITATION in poor.warnings and codes.FEW_TRANSITIONS in poor.warnings
    assert poor.pe_min_eig == 0.0                                   # Δu ≡ 0: the mandatory-column rule
    assert poor.values[:2] == pytest.approx(good.values[:2], rel=2e-3)
    assert max(trace[detected:]) <= trace[detected] * (1 + 1e-9)     # no wind-up once detected
    assert np.all(np.isfinite(poor.values))


def test_online_rows_are_the_batch_rows(s1_record):
    cfg = estimator_config('dc_locked_rotor', {**S1, 'estimator': 'riv'})
    model = LockedRotorModel(cfg)
    sig = {'voltage': s1_record['u_a_mean'], 'current': s1_record['i_mean'], 'speed': s1_record['omega_m']}
    rec = align_record(s1_record['t'], sig, sample_time=TS, tolerance=0.1, delay=0, roles=model.roles)
    Y, X, _, _ = stacked_rows(model, rec)
    hist = []
    for k in range(300):
        hist.append((sig['voltage'][k], sig['current'][k], sig['speed'][k]))
        if len(hist) >= 3:
            y, phi, z = model.online_row(hist)
            assert y == Y[k - 1] and np.allclose(phi, X[k - 1], rtol=1e-12, atol=1e-15)
            assert z[0] == sig['current'][k - 2] / model.I_n and np.array_equal(z[1:], phi[1:])


def test_run_online_feeds_arrays_and_records_history(s1_record):
    est = _est()
    sig = {'voltage': s1_record['u_a_mean'], 'current': s1_record['i_mean'], 'speed': s1_record['omega_m']}
    final, history = run_online(est, s1_record['t'], sig)
    assert len(history) == len(s1_record['t']) // est.status_every
    assert history[-1] is final and history[0].status == 'INIT'
    assert all(h.t <= g.t for h, g in zip(history, history[1:]))
    assert math.isfinite(final.residual_rms) and final.residual_rms == pytest.approx(0.02 * 1.5, rel=0.5)


@pytest.fixture(scope='module')
def staircase_after_rest():
    """The identification_staircase experiment (the barrier gear-motor on the rig, its noise and seed) after
    2 s at rest, as when the start request reaches the excitation source late after the estimator's reset."""
    from robust_control_ros.estimation.rig import RigMotor, simulate_rig, staircase
    from .conftest import S2_LEVELS
    motor = RigMotor(R_a=0.96, L_a=0.68e-3, k_t=0.084, J=1.44e-4, b=3e-4, tau_c=0.09)
    u = np.concatenate([np.zeros(4001), staircase(S2_LEVELS, 0.25, TS), np.zeros(500)])
    rec = simulate_rig(motor, u, TS, setup='free', model='full', delay=1.5e-4,
                       noise={'current': 0.02, 'voltage': 0.02, 'speed': 0.5}, seed=5)
    return motor, rec


def _in_service_errors(rec, motor, **over):
    est = make_online_estimator(estimator_config('dc_motor_inservice', {'sample_time': TS, **over}))
    sig = {'voltage': rec['u_a_mean'], 'current': rec['i_mean'], 'speed': rec['omega_m']}
    final, _ = run_online(est, rec['t'], sig)
    truth = {'R_a': motor.R_a, 'L_a': motor.L_a, 'k_t': motor.k_t}
    return est, final, {n: abs(final.value(n) / truth[n] - 1) for n in truth}


def test_rest_before_the_experiment_does_not_spend_the_warm_up(staircase_after_rest):
    """limits.u_start: the DC estimator updates from the first sample above 5 % of scale.voltage after a reset,
    so 2 s at rest leave the staircase's online estimate as good as a prompt start (R_a 0.18 %, L_a 3 %).  Warmed
    up on the noise of the rest (u_start 0, the behaviour before), its outlier test rejected good samples and
    R_a ended 2.5 %, L_a 82 % off — what a late start request did over ROS."""
    motor, rec = staircase_after_rest
    est, final, err = _in_service_errors(rec, motor)
    u_start = 0.05 * est.config['scale.voltage']
    first = int(np.argmax(np.abs(rec['u_a_mean']) > u_start))
    assert first > 3900 and final.samples_before_excitation == first
    assert final.samples_rejected == 0 and final.status == 'CONVERGED'
    assert err['R_a'] < 0.005 and err['L_a'] < 0.05 and err['k_t'] < 0.002
    _, before, err_before = _in_service_errors(rec, motor, limits={'u_start': 0.0})
    assert before.samples_before_excitation == 0 and before.samples_rejected > 500
    assert err_before['R_a'] > 0.015 and err_before['L_a'] > 0.5
    # a reset waits for the next experiment again
    est.reset()
    for k in range(100):
        est.update(k * TS, {'u_a_mean': 0.01, 'i_mean': 0.0, 'omega_m': 0.0})
    assert est.estimate.samples_before_excitation == 100 and est.samples_used == 0
