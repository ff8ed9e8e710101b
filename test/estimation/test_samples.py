"""Sample assembly and bad-sample rules (docs/interfaces.md, "Parameter estimation")."""
import numpy as np
import pytest

from robust_control_ros.estimation import codes
from robust_control_ros.estimation.config import estimator_config
from robust_control_ros.estimation.dc_motor import LockedRotorModel
from robust_control_ros.estimation.samples import SampleGate, align_record

TS = 1e-3
ROLES = ('voltage', 'current')


def _record(n=50):
    t = np.arange(n) * TS
    return t, {'voltage': np.linspace(1.0, 2.0, n), 'current': np.linspace(0.5, 1.0, n)}


def _align(t, sig, delay=0, **kw):
    return align_record(t, sig, sample_time=TS, tolerance=0.1, delay=delay, roles=ROLES, **kw)


def test_nan_rejects_the_entry_and_splits_the_segment():
    t, sig = _record()
    sig['current'][20] = np.nan
    rec = _align(t, sig)
    assert rec.rejected[codes.NONFINITE_INPUT] == 1
    assert not rec.valid[20] and rec.valid[19] and rec.valid[21]
    assert rec.segments == [(0, 20), (21, 50)]


def test_voltage_flags_travel_with_the_voltage_by_the_input_delay():
    # a VOLTAGE_SATURATED flag on sample j refers to cmd(j) = u[j + d]
    t, sig = _record()
    flags = np.zeros(50, int)
    flags[20] = codes.FLAG_VOLTAGE_SATURATED
    rec = _align(t, sig, delay=1, flags=flags)
    assert rec.rejected[codes.SATURATION] == 1
    assert rec.valid[20] and not rec.valid[21]
    assert rec.data['voltage'][21] == sig['voltage'][20]
    flags[20] = codes.FLAG_CURRENT_CLIPPED                 # a current flag is not shifted
    rec = _align(t, sig, delay=1, flags=flags)
    assert not rec.valid[20] and rec.valid[21] and rec.rejected[codes.CLIPPING] == 1


def test_limits_act_like_flags():
    t, sig = _record()
    sig['voltage'][30] = 9.0
    rec = _align(t, sig, limits={'u_sat': 5.0, 'i_clip': None})
    assert rec.rejected[codes.SATURATION] == 1 and not rec.valid[30]


def test_dropped_out_of_order_and_jittered_samples():
    t, sig = _record(60)
    seq = np.arange(60)
    keep = np.ones(60, bool)
    keep[[10, 11, 40]] = False                      # two gap events
    t, seq = t[keep], seq[keep]
    sig = {k: v[keep] for k, v in sig.items()}
    order = np.arange(t.size)
    order[25], order[26] = 26, 25                   # one swapped pair
    t, seq = t[order], seq[order]
    sig = {k: v[order] for k, v in sig.items()}
    rec = _align(t, sig, seq=seq)
    assert rec.rejected[codes.OUT_OF_ORDER] == 1
    assert rec.rejected[codes.GAP] == 3               # the two drops and the hole the swap leaves
    assert len(rec.segments) == 4
    t2, sig2 = _record()
    t2 = t2.copy()
    t2[30] -= 0.2 * TS                  # early: jitter (a late one would open a gap, > (1 + tol) T_s)
    rec = _align(t2, sig2)
    assert rec.rejected[codes.JITTER] == 1 and not rec.valid[30]
    assert rec.rejected[codes.GAP] == 1                 # and the interval after it is too long


def test_zero_current_rule_applies_to_a_commanded_voltage_only_and_is_signed():
    # with a measured terminal voltage zero-current intervals satisfy the model
    t = np.arange(40) * TS
    u = np.where(np.arange(40) < 20, 6.0, -6.0)
    i = np.where(np.arange(40) < 20, 3.0, -3.0)
    i[[5, 6]] = 0.0
    sig = {'voltage': u, 'current': i, 'speed': np.zeros(40)}
    for source, expected in (('measured', 0), ('commanded', 2)):
        model = LockedRotorModel(estimator_config('dc_locked_rotor', {'sample_time': TS, 'voltage_source': source,
                                                                      'limits': {'i_min': 0.1}}))
        rec = align_record(t, sig, sample_time=TS, tolerance=0.1, delay=0, roles=model.roles,
                           model_rules=model.model_rules())
        assert rec.rejected[codes.ZERO_CURRENT] == expected    # negative current on negative voltage is fine


def test_rotor_not_locked_is_rejected_in_the_electrical_test():
    t = np.arange(40) * TS
    sig = {'voltage': np.full(40, 6.0), 'current': np.full(40, 3.0), 'speed': np.zeros(40)}
    sig['speed'][10:13] = 5.0
    model = LockedRotorModel(estimator_config('dc_locked_rotor', {'sample_time': TS}))
    rec = align_record(t, sig, sample_time=TS, tolerance=0.1, delay=0, roles=model.roles,
                       model_rules=model.model_rules())
    assert rec.rejected[codes.ROTOR_NOT_LOCKED] == 3


@pytest.mark.parametrize('delay', [0, 2])
def test_online_gate_gives_the_validity_of_the_batch_alignment(delay):
    rng = np.random.default_rng(4)
    n = 300
    t = np.arange(n) * TS
    sig = {'voltage': rng.normal(size=n), 'current': rng.normal(size=n)}
    sig['current'][rng.choice(n, 6, replace=False)] = np.nan
    flags = np.zeros(n, int)
    flags[rng.choice(n, 6, replace=False)] = codes.FLAG_VOLTAGE_SATURATED
    keep = np.ones(n, bool)
    keep[rng.choice(np.arange(5, n), 5, replace=False)] = False
    t, flags = t[keep], flags[keep]
    sig = {k: v[keep] for k, v in sig.items()}
    rec = _align(t, sig, delay=delay, flags=flags)
    gate = SampleGate(ROLES, TS, 0.1, delay)
    ok = []
    for k in range(t.size):
        entry, good, reasons, gap = gate.push(t[k], (sig['voltage'][k], sig['current'][k]), int(flags[k]))
        ok.append(good)
    assert np.array_equal(np.array(ok), rec.valid)
    assert gate.push(t[3], (0.0, 0.0))[0] is None                    # out of order: refused
