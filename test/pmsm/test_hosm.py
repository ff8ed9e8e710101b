"""Nested r-sliding controllers on pure integrator chains: scenario S8 (spec pmsm_hosm.md §3.1–§3.3, §7.2)."""
import math

import numpy as np
import pytest

from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.pmsm.hosm import NESTED_BETAS, nested, nested_scaled, nested_surface

TAU = 125e-6


def _chain_run(r, s0, law, tau=TAU, duration=4.0):
    """s⁽ʳ⁾ = u with u held over each step, integrated exactly (Taylor polynomial of the chain). Returns t, s."""
    s = [float(v) for v in s0]
    n = int(round(duration / tau))
    fact = [math.factorial(m) for m in range(r + 1)]
    powers = [tau ** m for m in range(r + 1)]
    out = np.empty((n + 1, r))
    out[0] = s
    for k in range(n):
        u = law(s)
        s = [sum(s[j + m] * powers[m] / fact[m] for m in range(r - j)) + u * powers[r - j] / fact[r - j]
             for j in range(r)]
        out[k + 1] = s
    return np.arange(n + 1) * tau, out


def _final_and_convergence(t, s, duration=4.0):
    final = np.max(np.abs(s[t >= 0.75 * duration]))
    late = np.abs(s) >= 10.0 * final
    return final, (t[late].max() if late.any() else 0.0)


# (name, r, alpha_total, lam_c, s0, mu, convergence limit s) — spec §7.2 S8
S8_CASES = [
    ('r1', 1, 5.0, None, (0.01,), 1.0, None),
    ('r2', 2, 5.0, None, (0.01, 0.0), 1.0, 0.3),
    ('r3', 3, 3300.0, None, (0.01, 0.0, 0.0), 1.0, 1.0),
    ('r4', 4, 50.0, None, (0.01, 0.0, 0.0, 0.0), 10.0, 2.5),
    ('r4_scaled', 4, 50.0 * 11.892 ** 4, 11.892, (0.01, 0.0, 0.0, 0.0), 10.0, 0.3),
]


@pytest.mark.parametrize('name, r, alpha, lam_c, s0, mu, t_conv_max', S8_CASES, ids=[c[0] for c in S8_CASES])
def test_S8_pure_chain_accuracy_and_convergence(name, r, alpha, lam_c, s0, mu, t_conv_max):
    if lam_c is None:
        law = lambda s: nested(r, s, alpha)                       # noqa: E731
    else:
        law = lambda s: nested_scaled(r, s, alpha, lam_c)         # noqa: E731
    t, s = _chain_run(r, s0, law)
    final, t_conv = _final_and_convergence(t, s[:, 0])
    assert final <= 3.0 * mu * alpha * TAU ** r
    if t_conv_max is not None:
        assert t_conv <= t_conv_max
        assert final < 1e-3 * abs(s0[0])          # it did converge, not merely stay put


def test_spec_3_1_general_recursion_equals_explicit_laws():
    rng = np.random.default_rng(11)
    for r in (1, 2, 3, 4):
        for _ in range(2000):
            scale = 10.0 ** rng.uniform(-6, 2, r)
            s = list(rng.normal(size=r) * scale)
            psi = nested_surface(s, NESTED_BETAS[r])
            assert nested(r, s, 1.0) == -np.sign(psi)
            assert nested(r, s, 1.0) == nested(r, s, 1.0, betas=NESTED_BETAS[r])


def test_spec_3_1_surface_is_homogeneous_of_degree_one():
    rng = np.random.default_rng(2)
    for r in (2, 3, 4, 5):
        betas = NESTED_BETAS.get(r, (1.0, 2.0, 3.0, 4.0))
        for _ in range(200):
            s = rng.normal(size=r)
            kappa = 10.0 ** rng.uniform(-3, 3)
            dilated = [kappa ** (r - i) * s[i] for i in range(r)]
            assert nested_surface(dilated, betas) == pytest.approx(kappa * nested_surface(s, betas), rel=1e-9,
                                                                   abs=1e-300)


def test_spec_3_3_time_scaling_identity_of_the_sampled_law():
    """Base law (α_b, λc = 1) at step 2τ and (α_b·2³, λc = 2) at step τ coincide at matching instants."""
    r, alpha_b, lam_c = 3, 3300.0, 2.0
    s0 = (0.01, 0.0, 0.0)
    t_b, s_b = _chain_run(r, s0, lambda s: nested(r, s, alpha_b), tau=2 * TAU, duration=0.5)
    t_s, s_s = _chain_run(r, s0, lambda s: nested_scaled(r, s, alpha_b * lam_c ** r, lam_c), tau=TAU,
                          duration=0.25)
    np.testing.assert_allclose(t_s * lam_c, t_b, rtol=1e-12)
    for i in range(r):
        np.testing.assert_allclose(s_s[:, i], lam_c ** i * s_b[:, i], rtol=1e-9, atol=1e-15)


def test_nested_scaled_with_unit_factor_is_nested():
    rng = np.random.default_rng(4)
    for r in (1, 2, 3, 4):
        for _ in range(200):
            s = list(rng.normal(size=r))
            assert nested_scaled(r, s, 7.0, 1.0) == nested(r, s, 7.0)


def test_sign_of_zero_is_zero_and_errors():
    assert nested(1, [0.0], 5.0) == 0.0
    assert nested(3, [0.0, 0.0, 0.0], 3300.0) == 0.0
    assert nested(5, [1.0, 0.0, 0.0, 0.0, 0.0], 2.0, betas=(1.0, 2.0, 3.0, 4.0)) == -2.0
    with pytest.raises(ConfigError) as info:
        nested(5, [0.0] * 5, 1.0)
    assert info.value.field == 'betas'
    with pytest.raises(ConfigError):
        nested(0, [], 1.0)
    with pytest.raises(ConfigError):
        nested(2, [0.0, 0.0], -1.0)
    with pytest.raises(ConfigError):
        nested_scaled(2, [0.0, 0.0], 1.0, 0.0)
    with pytest.raises(CommandError):
        nested(3, [0.0, 0.0], 1.0)
    with pytest.raises(CommandError):
        nested(2, [math.nan, 0.0], 1.0)
