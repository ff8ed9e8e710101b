"""Paper Sec. V-B/V-C (Prop. 2, Lemma 1, Lemma 2): interval proofs and the algebra they rest on."""
import math

import numpy as np
import pytest

from robust_control_ros.barrier import certify
from robust_control_ros.barrier import driver as drv

V_HAT = math.sqrt(2.0) * 24.0


# ------------------------------------------------------------------------------------------------ Prop. 2
def test_prop2_xi_bounds_proved_on_all_of_0_1():
    cert = certify.prove_xi_bounds(0.0, 0.02002)
    assert cert.proved
    # the established bound is between the true maximum 0.0200170 and the target
    assert 0.0200170 <= cert.upper_bound <= 0.02002
    assert cert.lower_bound == 0.0
    assert cert.n_boxes > 10 and cert.max_depth >= 5 and cert.time_s > 0.0


def test_prop2_tight_bound_proved_and_false_bounds_refused():
    # Prop. 2: max xi = 0.0200170 at a = 0.442846 (below 0.02002)
    assert certify.prove_xi_bounds(0.0, 0.0200171).proved
    below_max = certify.prove_xi_bounds(0.0, 0.0200169, max_depth=30)
    assert not below_max.proved and 'box' in below_max.failure
    # xi(0) = 0, so no positive lower bound holds
    assert not certify.prove_xi_bounds(1e-9, 0.02002, max_depth=30).proved


def test_prop2_negative_lower_bound_needs_no_endpoint_argument():
    cert = certify.prove_xi_bounds(-0.001, 0.02002)
    assert cert.proved and -0.001 <= cert.lower_bound < 0.0


def test_xi_maximum_of_prop_2():
    a = np.linspace(0.0, 1.0, 2_000_001)
    values = certify.xi(a)
    k = int(np.argmax(values))
    assert values[k] == pytest.approx(0.0200170, abs=1e-7)
    assert a[k] == pytest.approx(0.442846, abs=2e-6)
    assert values.min() >= -1e-15


# ------------------------------------------------------------------------------------------------ Lemma 1
def test_psi_bar_bounds_proved_on_whole_domain():
    cert = certify.prove_psi_bar_bounds()
    assert cert.proved
    assert len(cert.parts) == 4 and all(part.proved for part in cert.parts)
    assert all(part.lower_bound > 0.0 for part in cert.parts)


def test_lemma_1_bound_proved():
    cert = certify.prove_lemma_1(0.01001)
    assert cert.proved
    # |psi| <= xi_max/2 = 0.0100085 is the supremum; what is proved lies between it and 0.01001
    assert 0.0100085 <= cert.upper_bound < 0.01001
    assert cert.lower_bound == -cert.upper_bound


def test_lemma_1_refuses_a_bound_below_the_supremum():
    assert not certify.prove_lemma_1(0.0100080).proved


# ------------------------------------------------------------------------------------------------ algebra
def test_psi_bar_closed_form_equals_eq_21():
    """Step 1 of the proof: Psi((1 - a)/2, V cos s) from (21) equals the closed form, both halves."""
    a = np.linspace(-1.0, 1.0, 81)
    s = np.linspace(0.02, 0.5 * math.pi, 80)
    A, S = np.meshgrid(a, s)
    from_21 = drv.psi((1.0 - A) / 2.0, V_HAT * np.cos(S), V_HAT)
    np.testing.assert_allclose(certify.psi_bar(A, S), from_21, atol=1e-10, rtol=0)


def test_psi_bar_matches_the_phi_form_of_the_lemma_1_proof():
    phi = lambda t: np.sin(t) / t                       # noqa: E731
    dphi = lambda t: (t * np.cos(t) - np.sin(t)) / t ** 2   # noqa: E731
    a = np.linspace(0.01, 0.99, 50)
    for s in (0.05, 0.4, 1.0, 1.5):
        spec = 0.5 * (np.sin(0.5 * np.pi * a) - a - a * (1 - a) * (phi(s) - phi(a * s)) / ((1 - a) * s * dphi(s)))
        np.testing.assert_allclose(certify.psi_bar(a, s), spec, atol=1e-12)


def test_psi_bar_series_decomposition_encloses_eq_21():
    """Step 2: the series form used by the proof encloses the value of (21)."""
    rng = np.random.default_rng(3)
    for a, s in zip(rng.uniform(-1.0, 1.0, 200), rng.uniform(0.05, 0.5 * math.pi, 200)):
        lo, hi = certify.psi_bar_enclosure(a, s)
        assert hi - lo < 1e-13
        value = float(drv.psi((1.0 - a) / 2.0, V_HAT * math.cos(s), V_HAT))
        assert lo - 1e-11 <= value <= hi + 1e-11


def test_psi_bar_supremum_is_the_s_to_0_limit():
    # Psi_M(a) = xi(a)/2, reached as e -> V_hat (s -> 0)
    for a in (0.1, 0.442846, 0.8):
        lo, hi = certify.psi_bar_enclosure(a, 0.0)
        assert lo <= 0.5 * certify.xi(a) <= hi
    lo, hi = certify.psi_bar_enclosure(0.442846, 0.0)
    assert hi == pytest.approx(0.0100085, abs=1e-7)


def test_psi_bar_non_increasing_in_s_and_non_negative():
    a = np.linspace(0.0, 1.0, 26)
    s = np.concatenate([[1e-4, 1e-3], np.linspace(0.01, 0.5 * math.pi, 40)])
    values = np.array([[certify.psi_bar_enclosure(ai, si)[1] for ai in a] for si in s])
    assert np.all(np.diff(values, axis=0) <= 1e-13)
    assert values.min() >= -1e-13
    assert np.all(values <= 0.5 * certify.xi(a)[None, :] + 1e-13)


def test_psi_grid_within_the_lemma_1_bound():
    """Numerical evidence on a grid e/V <= 1 - 1e-6 (float64): below the proved bound."""
    bound = certify.prove_lemma_1().upper_bound
    e = V_HAT * np.linspace(0.0, 1.0 - 1e-6, 401)
    d = np.linspace(0.0, 1.0, 801)
    E, D = np.meshgrid(e, d)
    values = np.abs(drv.psi(D, E, V_HAT))
    assert 0.01000 <= values.max() <= bound
