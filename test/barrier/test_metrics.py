"""Opening metrics: NRMSE (39) centred on mean(r_I), t_stop at sub-step resolution, t99, impacts."""
import json
import math

import numpy as np
import pytest

from robust_control_ros.barrier.metrics import nrmse, opening_metrics
from robust_control_ros.barrier.params import default_barrier_params
from robust_control_ros.barrier.plant import Impact


@pytest.fixture(scope='module')
def p():
    return default_barrier_params()


def _series(n=500, T=0.01):
    t = np.arange(n) * T
    r = np.where(t < 3.0, 250.0 * np.sin(np.pi * t / 3.0) ** 2, 0.0)
    return t, r


def _metrics(p, t, y, r, theta=None, i_mean=None, i_max=None, delta=None, impact=None):
    n = t.size
    theta = np.linspace(0.0, 0.5 * math.pi, n) if theta is None else theta
    i_mean = np.full(n, 3.0) if i_mean is None else i_mean
    i_max = np.full(n, 9.0) if i_max is None else i_max
    delta = np.full(n, 0.5) if delta is None else delta
    return opening_metrics(t, y, r, theta, i_mean, i_max, delta, impact, p)


def test_nrmse_definition_eq_39():
    r = np.array([0.0, 1.0, 2.0, 3.0])
    index = r > 0
    assert nrmse(r, r, index) == 0.0
    # y = mean(r_I) on I gives exactly 1 when the centring uses mean(r_I)
    y = np.where(index, r[index].mean(), 0.0)
    assert nrmse(r, y, index) == pytest.approx(1.0, rel=1e-12)
    assert nrmse(r, y, np.zeros(4, bool)) is None


def test_window_and_literal_index_sets_of_eq_39(p):
    t, r = _series()
    r = r + np.where(t >= 3.0, 1e-3 * 250.0, 0.0)      # 0.1 % creep tail, as the OCP reference has
    y = r.copy()
    y[t >= 3.0] = 0.0                                    # plant stopped: error only on the tail
    m = _metrics(p, t, y, r)
    assert m['nrmse_window'] == 0.0                      # the tail is below 1 % of max r
    assert m['nrmse_literal'] > 0.0


def test_t99_impact_and_peaks(p):
    t, r = _series()
    theta = np.minimum(t / 3.0, 1.0) * 0.5 * math.pi
    m = _metrics(p, t, r, r, theta=theta, impact=Impact(3.004, 0.02, 0.08))
    assert m['t99'] == pytest.approx(t[np.argmax(theta >= 0.99 * 0.5 * math.pi)])
    assert m['t99'] == pytest.approx(2.97)
    assert m['t_stop'] == 3.004 and m['impact_speed_bar'] == 0.02 and m['impact_tip_speed'] == 0.08
    assert m['impact_ok'] is True and m['speed_peaks'] == 1
    assert m['final_angle_deg'] == pytest.approx(90.0)
    fast = _metrics(p, t, r, r, impact=Impact(1.8, 0.399, 1.596))
    assert fast['impact_ok'] is False
    # an oscillating speed shows several prominent peaks
    wobble = r * (1.0 + 0.1 * np.sin(2 * np.pi * 3.0 * t))
    assert _metrics(p, t, wobble, r)['speed_peaks'] > 3


def test_undefined_figures_are_none_and_json_serialisable(p):
    t, r = _series()
    m = _metrics(p, t, r, r, theta=np.full(t.size, 0.5))
    assert m['t99'] is None and m['t_stop'] is None and m['impact_speed_bar'] is None
    assert m['impact_ok'] is True
    still = _metrics(p, t, np.zeros_like(r), np.zeros_like(r))
    assert still['nrmse_window'] is None and still['speed_peaks'] is None
    for result in (m, still):
        text = json.dumps(result, allow_nan=False)
        assert set(json.loads(text)) == set(result)
        assert all(v is None or type(v) in (float, int, bool) for v in result.values())


def test_current_back_emf_and_duty_fractions(p):
    t, r = _series()
    i_mean = np.linspace(0.0, 10.0, t.size)
    i_max = 3.0 * i_mean
    delta = np.zeros(t.size)
    delta[:100] = 1.0
    delta[100:150] = 0.0
    delta[150:] = 0.5
    m = _metrics(p, t, r, r, i_mean=i_mean, i_max=i_max, delta=delta)
    assert m['max_current_mean'] == 10.0 and m['max_current_inst'] == 30.0
    assert m['max_e_a'] == pytest.approx(p.k_t * 250.0, rel=1e-6)
    assert m['frac_delta_1'] == pytest.approx(0.2) and m['frac_delta_0'] == pytest.approx(0.1)


def test_mismatched_lengths_are_refused(p):
    t, r = _series()
    with pytest.raises(ValueError):
        opening_metrics(t, r[:-1], r, r, r, r, r, None, p)
