"""Controllers: feedback-linearising PD (eq. 19/24/35) and the production PD baseline (Sec. VII)."""
import json
import math

import numpy as np
import pytest

from robust_control_ros.barrier import driver as drv
from robust_control_ros.barrier.control import (BarrierCommand, FeedbackLinearisingPD, ProductionPD,
                                                make_controller)
from robust_control_ros.barrier.params import default_barrier_params
from robust_control_ros.barrier.plant import BarrierMeasurement
from robust_control_ros.barrier.reference import BarrierReference, ReferenceSample
from robust_control_ros.errors import CommandError, ConfigError


@pytest.fixture(scope='module')
def p():
    return default_barrier_params()


def test_fl_pd_law_of_eqs_24_and_35(p):
    ctl = FeedbackLinearisingPD(p, k_p=6.8059, k_d=0.3257)
    ref = ReferenceSample(1.0, 150.0, 200.0, 12.0)
    meas = BarrierMeasurement(149.0, 195.0)
    cmd = ctl.update(1.0, meas, ref)
    assert (cmd.e_theta, cmd.e_omega) == (1.0, 5.0)
    assert cmd.u_fb == pytest.approx(6.8059 * 1.0 + 0.3257 * 5.0)
    assert cmd.u == pytest.approx(12.0 + cmd.u_fb) and cmd.u_ff == 12.0
    delta, u_s = drv.fl_inverse(cmd.u, p.k_t * 195.0, p.V_hat)
    assert (cmd.delta, cmd.u_s) == (pytest.approx(delta), pytest.approx(u_s))
    # inside the range the driver model (14) delivers u within 1.001 % of the range (Prop. 1)
    assert cmd.u_s == cmd.u
    e = p.k_t * 195.0
    width = drv.voltage_max(e, p.V_hat) - drv.voltage_min(e, p.V_hat)
    assert abs(drv.averaged_voltage(cmd.delta, e, p.V_hat) - cmd.u) <= 0.01001 * width


def test_fl_pd_saturates_through_the_inverse_eq_19(p):
    ctl = FeedbackLinearisingPD(p, k_p=6.8059, k_d=0.3257)
    e = p.k_t * 100.0
    high = ctl.update(0.0, BarrierMeasurement(0.0, 100.0), ReferenceSample(0.0, 50.0, 100.0, 20.0))
    assert high.u > drv.voltage_max(e, p.V_hat)
    assert high.u_s == pytest.approx(drv.voltage_max(e, p.V_hat))
    assert high.delta == pytest.approx(drv.duty_max(e, p.V_hat), abs=1e-7)
    low = ctl.update(0.0, BarrierMeasurement(50.0, 100.0), ReferenceSample(0.0, 0.0, 100.0, 0.0))
    assert low.u_s == pytest.approx(drv.voltage_min(e, p.V_hat))
    assert low.delta == pytest.approx(drv.duty_min(e, p.V_hat), abs=1e-12)


def test_fl_pd_bias_correction(p):
    plain = FeedbackLinearisingPD(p, 6.8059, 0.3257)
    corrected = FeedbackLinearisingPD(p, 6.8059, 0.3257, bias_correction=True)
    ref, meas = ReferenceSample(0.0, 100.0, 250.0, 20.0), BarrierMeasurement(100.0, 250.0)
    a, b = plain.update(0.0, meas, ref), corrected.update(0.0, meas, ref)
    e = p.k_t * 250.0
    bias = drv.driver_bias(e, p.V_hat)
    assert b.delta == pytest.approx(drv.fl_inverse(20.0 - bias, e, p.V_hat)[0])
    assert b.delta < a.delta                       # the real driver needs less duty for the same average
    assert b.u_s == pytest.approx(20.0)            # what the real driver is expected to deliver


def test_fl_pd_accepts_a_reference_object(p):
    ref = BarrierReference.rest_to_rest(p, 3.5, 5.0)
    ctl = FeedbackLinearisingPD(p, 6.8059, 0.3257)
    meas = BarrierMeasurement(10.0, 20.0)
    assert ctl.update(1.0, meas, ref) == ctl.update(1.0, meas, ref.sample(1.0))


def test_production_pd_acts_on_the_duty_cycle(p):
    ctl = ProductionPD(k_pb=0.16, k_db=0.02)
    cmd = ctl.update(0.0, BarrierMeasurement(100.0, 200.0), ReferenceSample(0.0, 101.0, 210.0, 99.0))
    assert cmd.delta == pytest.approx(0.16 * 1.0 + 0.02 * 10.0)
    assert cmd.u_ff == 0.0 and cmd.u == 0.0                 # no feed-forward, no voltage loop
    assert ctl.update(0.0, BarrierMeasurement(0.0, 0.0), ReferenceSample(0, 100.0, 0.0, 0)).delta == 1.0
    assert ctl.update(0.0, BarrierMeasurement(100.0, 0.0), ReferenceSample(0, 0.0, 0.0, 0)).delta == 0.0


@pytest.mark.parametrize('make', [lambda p: FeedbackLinearisingPD(p, 1.0, 0.1), lambda p: ProductionPD(0.1, 0.01)])
def test_non_finite_measurement_is_a_command_error(p, make):
    ctl = make(p)
    ref = ReferenceSample(0.0, 1.0, 1.0, 1.0)
    for bad in (BarrierMeasurement(float('nan'), 0.0), BarrierMeasurement(0.0, float('inf')), None):
        with pytest.raises(CommandError):
            ctl.update(0.0, bad, ref)
    with pytest.raises(CommandError):
        ctl.update(0.0, BarrierMeasurement(0.0, 0.0), ReferenceSample(0.0, float('nan'), 1.0, 1.0))


@pytest.mark.parametrize('build, field', [
    (lambda p: FeedbackLinearisingPD(p, -1.0, 0.3), 'controller.k_p'),
    (lambda p: FeedbackLinearisingPD(p, 1.0, float('nan')), 'controller.k_d'),
    (lambda p: FeedbackLinearisingPD(p, 1.0, 0.3, bias_correction='yes'), 'controller.bias_correction'),
    (lambda p: ProductionPD(-0.1, 0.02), 'controller.k_pb'),
    (lambda p: ProductionPD(0.1, float('inf')), 'controller.k_db')])
def test_gains_are_validated(p, build, field):
    with pytest.raises(ConfigError) as err:
        build(p)
    assert err.value.field == field


def test_make_controller_builds_both_kinds(p):
    fl = make_controller(p, {'kind': 'fl_pd', 'k_p': 6.8059, 'k_d': 0.3257, 'bias_correction': False})
    assert isinstance(fl, FeedbackLinearisingPD) and (fl.k_p, fl.k_d) == (6.8059, 0.3257)
    assert make_controller(p, {'kind': 'fl_pd', 'k_p': '6.8', 'k_d': 0}).bias_correction is False
    pd = make_controller(p, {'kind': 'production_pd', 'k_pb': 0.16, 'k_db': 0.02})
    assert isinstance(pd, ProductionPD) and (pd.k_pb, pd.k_db) == (0.16, 0.02)


@pytest.mark.parametrize('spec, field', [
    ({'kind': 'lqr', 'k_p': 1.0, 'k_d': 1.0}, 'ctl.kind'),
    ({'k_p': 1.0, 'k_d': 1.0}, 'ctl.kind'),
    ({'kind': 'fl_pd', 'k_p': 1.0}, 'ctl.k_d'),
    ({'kind': 'fl_pd', 'k_p': 1.0, 'k_d': 1.0, 'k_i': 1.0}, 'ctl.k_i'),
    ({'kind': 'production_pd', 'k_pb': 0.1, 'k_db': 0.1, 'bias_correction': True}, 'ctl.bias_correction'),
    ({'kind': 'production_pd', 'k_pb': 'fast', 'k_db': 0.1}, 'ctl.k_pb'),
    ('fl_pd', 'ctl')])
def test_make_controller_errors_name_the_field(p, spec, field):
    with pytest.raises(ConfigError) as err:
        make_controller(p, spec, where='ctl')
    assert err.value.field == field


def test_command_safe_labels_and_array():
    safe = BarrierCommand.safe()
    assert safe.delta == 0.0 and np.all(safe.as_array() == 0.0)
    labels = BarrierCommand.labels()
    assert labels == ('delta', 'u', 'u_s', 'u_ff', 'u_fb', 'e_theta', 'e_omega')
    cmd = BarrierCommand(0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    arr = cmd.as_array()
    assert arr.dtype == np.float64 and arr.tolist() == [0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    assert dict(zip(labels, arr))['u_ff'] == 3.0
    json.dumps(dict(zip(labels, arr.tolist())))
    assert math.isfinite(sum(arr))
