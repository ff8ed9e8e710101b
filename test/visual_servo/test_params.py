"""Plant RP, geometry, camera, markers and gains (the package's reference plant; chapter eq. (8) and Sec. 4 gains)."""
import copy
import math

import pytest
import yaml

from robust_control_ros.errors import ConfigError
from robust_control_ros.resources import config_path
from robust_control_ros.visual_servo.params import (ArmParams, ControllerGains, MarkerParams, default_system_params,
                                                    gain_preset_names, load_gains, load_system_params)

RP_PI = (0.00214, 0.00506, 0.00095, 0.00140, 0.00615, 0.00100, 0.0021, 0.0914)


def test_reference_plant_table():
    sp = default_system_params()
    assert sp.arm.pi == RP_PI
    assert sp.arm.Jr == (0.030, 0.025, 0.0125)
    assert sp.arm.b == (0.05, 0.05, 0.05)
    g = sp.geometry
    assert (g.d1, g.l2, g.l3, g.K_u, g.g0) == (0.20, 0.15, 0.15, 2.0124, 9.81)


def test_camera_numbers():
    cam = default_system_params().camera
    assert (cam.focal_length, cam.kappa0, cam.D, cam.Y0, cam.Z0, cam.theta) == (0.009091, 460.0, 2.0, 0.0, 0.22, 0.0)
    assert (cam.width, cam.height, cam.u0, cam.v0, cam.frame_rate) == (320, 240, 160, 120, 50.0)
    # sensor scale α = κ0 (λ + D)/λ = 1016.59 px/cm, pixel pitch 9.84 µm (4.6 px/cm read as the net scale)
    assert cam.alpha / 100 == pytest.approx(1016.59, abs=0.005)
    assert 1e6 / cam.alpha == pytest.approx(9.837, abs=1e-3)
    assert cam.rolled(math.radians(3)).theta == pytest.approx(math.radians(3))


def test_payload_variant():
    sp = default_system_params()
    p = sp.arm.with_payload(0.05, sp.geometry)
    d = [a - b for a, b in zip(p.pi, sp.arm.pi)]
    assert d[0] == 0.0
    assert d[1:4] == pytest.approx([0.000559, 0.000559, 0.000559], abs=1e-6)
    assert d[4] == pytest.approx(0.001118, abs=1e-6)
    assert d[6] == pytest.approx(0.03656, abs=1e-5) and d[7] == pytest.approx(0.03656, abs=1e-5)
    # joint-3 gravity amplitude grows by 40 %
    assert p.pi[7] / sp.arm.pi[7] == pytest.approx(1.40, abs=0.005)
    p2 = sp.arm.with_payload(0.10, sp.geometry)
    assert p2.pi[6] - sp.arm.pi[6] == pytest.approx(0.07312, abs=1e-5)
    assert (p.Jr, p.b) == (sp.arm.Jr, sp.arm.b)


def test_inertia_friction_and_gravity_variants():
    arm = default_system_params().arm
    half = arm.with_inertia_scale(0.5)
    assert half.pi[:6] == pytest.approx([0.5 * x for x in RP_PI[:6]]) and half.pi[6:] == RP_PI[6:]
    assert half.Jr == pytest.approx((0.015, 0.0125, 0.00625)) and half.b == arm.b
    assert arm.with_friction(0).b == (0.0, 0.0, 0.0)
    assert arm.with_friction([0.1, 0.2, 0.3]).b == (0.1, 0.2, 0.3)
    lit = arm.with_gravity_scale(9.81)
    assert lit.pi[6:] == pytest.approx((0.0021 * 9.81, 0.0914 * 9.81)) and lit.pi[:6] == RP_PI[:6]


def test_inertia_bounds_of_the_reference_plant():
    lo, hi = default_system_params().arm.inertia_bounds()
    assert lo == pytest.approx(0.01322, abs=1e-5) and hi == pytest.approx(0.04095, abs=1e-5)


def test_non_positive_definite_inertia_is_refused():
    with pytest.raises(ConfigError) as info:
        ArmParams(pi=(0.0001, -0.005, 0.0, 0.001, 0.001, 0.001, 0.0, 0.0), Jr=(0, 0, 0), b=(0, 0, 0))
    assert info.value.field == 'arm' and 'positive definite' in info.value.reason


@pytest.mark.parametrize('call, field', [
    (lambda a, g: a.with_payload(-1, g), 'payload'),
    (lambda a, g: a.with_inertia_scale(0), 'inertia_scale'),
    (lambda a, g: a.with_friction(-0.1), 'friction'),
    (lambda a, g: a.with_friction([0.1, 0.1]), 'friction'),
    (lambda a, g: a.with_gravity_scale('x'), 'gravity_scale'),
])
def test_variant_errors_name_the_field(call, field):
    sp = default_system_params()
    with pytest.raises(ConfigError) as info:
        call(sp.arm, sp.geometry)
    assert info.value.field == field


def _raw_params():
    return yaml.safe_load(config_path('visual_servo', 'params.yaml').read_text())


@pytest.mark.parametrize('mutate, field', [
    (lambda r: r['arm'].pop('pi3'), 'params.yaml.arm.pi3'),
    (lambda r: r['arm'].update(pi1=-1), 'params.yaml.arm.pi1'),
    (lambda r: r['arm'].update(typo=1), 'params.yaml.arm.typo'),
    (lambda r: r['camera'].update(D=0), 'params.yaml.camera.D'),
    (lambda r: r['camera'].update(width=320.5), 'params.yaml.camera.width'),
    (lambda r: r['geometry'].update(l2='abc'), 'params.yaml.geometry.l2'),
    (lambda r: r['markers'].update(threshold=300), 'params.yaml.markers.threshold'),
    (lambda r: r.pop('markers'), 'params.yaml.markers'),
])
def test_parameter_file_loader_is_strict(tmp_path, mutate, field):
    raw = copy.deepcopy(_raw_params())
    mutate(raw)
    path = tmp_path / 'params.yaml'
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError) as info:
        load_system_params(path)
    assert info.value.field == field


def test_parameter_file_accepts_arithmetic_strings(tmp_path):
    raw = _raw_params()
    raw['camera']['theta'] = 'pi/60'
    path = tmp_path / 'params.yaml'
    path.write_text(yaml.safe_dump(raw))
    assert load_system_params(path).camera.theta == pytest.approx(math.pi / 60)


def test_marker_threshold_must_lie_between_levels():
    with pytest.raises(ConfigError) as info:
        MarkerParams(background=100, foreground=90, threshold=95)
    assert info.value.field == 'markers.threshold'


def test_chapter_gains():
    g = load_gains('chapter')
    assert g.k1 == (7.65, 2.25, 1.75) and g.k2 == (4.35, 1.98, 1.15)
    assert (g.alpha, g.a4, g.a5, g.g_bar, g.psi_unit, g.filter) == (5.0, 0.0021, 0.0914, 1.0, 'rad', 'zoh')
    # the chapter gives one set of gains for psi_1 and psi_2
    assert g.psi2_k1 == g.k1 and g.psi2_k2 == g.k2
    slopes = [2 * k1 / (math.pi * k2) for k1, k2 in zip(g.k1, g.k2)]
    assert slopes == pytest.approx([1.1196, 0.7234, 0.9688], abs=1e-4)
    assert gain_preset_names() == ['chapter']


def test_gain_overrides_are_checked_and_keep_psi2_tied_to_psi1():
    g = load_gains()
    lit = g.overridden({'g_bar': 9.81, 'psi_unit': 'deg'})
    assert (lit.g_bar, lit.psi_unit, lit.k1) == (9.81, 'deg', g.k1)
    other = g.overridden({'k1': [1, 2, 3]})
    assert other.psi2_k1 == (1.0, 2.0, 3.0)          # k1_z not given: follows k1
    split = g.overridden({'k1_z': [4, 5, 6]})
    assert split.psi2_k1 == (4.0, 5.0, 6.0) and split.k1 == g.k1
    for mapping, field in (({'alpha': 0}, 'controller.alpha'), ({'psi_unit': 'grad'}, 'controller.psi_unit'),
                           ({'k2': [1, 2]}, 'controller.k2'), ({'name': 'x'}, 'controller.name')):
        with pytest.raises(ConfigError) as info:
            g.overridden(mapping)
        assert info.value.field == field


def test_unknown_gain_preset_names_field():
    with pytest.raises(ConfigError) as info:
        load_gains('nope')
    assert info.value.field == 'preset'


def test_gains_reject_non_positive_k():
    with pytest.raises(ConfigError) as info:
        ControllerGains(k1=(1, 0, 1), k2=(1, 1, 1), alpha=5, a4=0, a5=0)
    assert info.value.field == 'gains.k1[1]'
