"""Reconstruction of φ from the two markers (seeded from the known q(0); damping where ill-conditioned), and the
measurement imperfections (pixel grid and rounding, latency)."""
import math

import numpy as np
import pytest

from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.visual_servo.camera import PinholeCamera
from robust_control_ros.visual_servo.measurement import FeatureImperfections, Latency
from robust_control_ros.visual_servo.params import default_system_params
from robust_control_ros.visual_servo.reconstruction import (CALIBRATION_POSE, AffineReconstruction,
                                                            ExactReconstruction, IdealReconstruction, calibrate,
                                                            make_reconstruction, unwrapped)

SP = default_system_params()
GEO = SP.geometry
CAM = PinholeCamera(SP.camera)
Q0 = np.radians([10, -100, -110])


def test_calibration_values():
    cal = calibrate(CAM, GEO)
    np.testing.assert_allclose(cal.shoulder, [0, -9.2], atol=1e-9)
    np.testing.assert_allclose(cal.base, [0, -101.2], atol=1e-9)
    assert (cal.L1, cal.L2, cal.L3) == pytest.approx((92.0, 69.0, 69.0), abs=1e-9)


def test_exact_returns_q_along_a_trajectory_from_the_known_seed():
    rec = ExactReconstruction(CAM, GEO, Q0)
    worst = 0.0
    for s in np.linspace(0.0, 1.0, 200):
        q = Q0 + s * (np.radians([30, 40, 40]) - Q0)         # passes q1 = 0 (ill-conditioned, Remark 4)
        worst = max(worst, float(np.max(np.abs(rec.reconstruct(CAM.features(q, GEO)) - q))))
    assert worst < math.radians(1e-6)                      # within 1e-6 deg
    assert rec.residual < 1e-9


def test_seed_from_calibration_pose_gives_the_alias():
    features = CAM.features(Q0, GEO)
    alias = ExactReconstruction(CAM, GEO, CALIBRATION_POSE, iterations=30)
    phi = alias.reconstruct(features)
    # (q1 + π, π − q2, −q3) with φ1 moved into (−π, π]: the same physical pose, zero residual
    np.testing.assert_allclose(np.degrees(phi), [-170, -80, 110], atol=1e-6)
    np.testing.assert_allclose(CAM.features(phi, GEO), features, atol=1e-9)
    # seeded from φ_d(0) it lands on the front/back mirror minimum with a sub-pixel residual
    wrong = ExactReconstruction(CAM, GEO, np.radians([-30, -30, -30]), iterations=30)
    np.testing.assert_allclose(np.degrees(wrong.reconstruct(features)), [-7.56, -71.69, 105.53], atol=0.01)
    assert 0.1 < wrong.residual < 1.0


def test_frame_zero_is_normalised_and_later_frames_unwrapped():
    q = np.array([math.radians(170), -0.3, 0.4])
    rec = ExactReconstruction(CAM, GEO, q + [2 * math.pi, 0, 0])
    assert rec.reconstruct(CAM.features(q, GEO))[0] == pytest.approx(q[0])   # shifted into (−π, π]
    # continuing past +180°, φ1 keeps growing (no wrapping of the controller's error)
    q2 = q + [math.radians(20), 0, 0]
    assert rec.reconstruct(CAM.features(q2, GEO))[0] == pytest.approx(q2[0])
    assert q2[0] > math.pi
    np.testing.assert_allclose(unwrapped(np.array([0.1, -6.2, 3.0]), np.array([6.3, 0.0, -3.2])),
                               [0.1 + 2 * math.pi, -6.2 + 2 * math.pi, 3.0 - 2 * math.pi])


def test_ill_conditioned_pose_is_handled_by_damping():
    q = np.radians([-75.5, -69.6, -28.4])            # σ_min ≈ 0.16 px/rad: φ1 seen through perspective only
    rec = ExactReconstruction(CAM, GEO, q + np.radians([0.3, 0.3, 0.3]), iterations=50)
    phi = rec.reconstruct(CAM.features(q, GEO))
    assert np.all(np.isfinite(phi)) and rec.residual < 1e-3
    # φ1 barely moves the image there: the image cannot pin it better than a fraction of a degree
    assert np.max(np.abs(phi[1:] - q[1:])) < math.radians(0.5)


def test_reacquisition_after_lost_frames_picks_the_true_pose():
    rec = ExactReconstruction(CAM, GEO, Q0)
    path = [Q0 + s * (np.radians([-36.1, -40.1, -2.1]) - Q0) for s in np.linspace(0, 1, 18)]
    for q in path[:8]:
        rec.reconstruct(CAM.features(q, GEO))
    for _ in range(9):
        rec.mark_lost()
    target = path[-1]
    # plain Gauss–Newton from the stale pose converges to a wrong solution here
    plain = ExactReconstruction(CAM, GEO, path[7])
    plain.reconstruct(CAM.features(path[7], GEO))
    assert np.max(np.abs(plain.reconstruct(CAM.features(target, GEO)) - target)) > math.radians(5)
    np.testing.assert_allclose(rec.reconstruct(CAM.features(target, GEO)), target, atol=1e-8)


def test_elbow_only_solve_tracks_joints_1_and_2():
    a, b = np.radians([-20, -60, -40]), np.radians([-24, -55, -30])
    rec = ExactReconstruction(CAM, GEO, a)
    rec.reconstruct(CAM.features(a, GEO))
    phi = rec.reconstruct_elbow(CAM.features(b, GEO)[:2])
    np.testing.assert_allclose(phi[:2], b[:2], atol=math.radians(0.05))
    assert phi[2] == pytest.approx(a[2])            # no rate yet: φ3 stays
    # the next full frame re-acquires and is exact again
    np.testing.assert_allclose(rec.reconstruct(CAM.features(b, GEO)), b, atol=1e-8)
    with pytest.raises(CommandError):
        ExactReconstruction(CAM, GEO, Q0).reconstruct_elbow([1.0, 2.0])   # cannot start from the elbow


def test_elbow_only_solve_keeps_an_unseen_tip_out_of_the_clean_image():
    # last full frame with the tip in view; then only the elbow is seen while φ3 is predicted to stay put
    a = np.radians([-30, -30, -30])                 # tip at v ≈ 233.5, 6 px above the bottom edge
    rec = ExactReconstruction(CAM, GEO, a)
    rec.reconstruct(CAM.features(a, GEO))
    phi = rec.reconstruct_elbow(CAM.features(a, GEO)[:2])
    # a tip at the predicted φ3 would have been seen: φ3 moves to the nearest value that hides it
    assert abs(phi[2] - a[2]) > math.radians(0.5)
    v_tip = 120 - CAM.features(phi, GEO)[3]
    assert v_tip == pytest.approx(240 - 1 - rec.tip_margin, abs=0.3)
    # a prediction that already hides the tip (below the frame) is kept
    low = np.radians([-30, -45, -40])
    assert 120 - CAM.features(low, GEO)[3] > 240
    rec = ExactReconstruction(CAM, GEO, low)
    rec.reconstruct(CAM.features(low, GEO))
    assert rec.reconstruct_elbow(CAM.features(low, GEO)[:2])[2] == pytest.approx(low[2])


def test_affine_bias_at_the_first_set_point():
    qd = np.radians([-30, -30, -30])
    rec = AffineReconstruction(calibrate(CAM, GEO), qd)
    np.testing.assert_allclose(np.degrees(rec.reconstruct(CAM.features(qd, GEO))), [-36.42, -32.52, -44.32],
                               atol=0.01)


def test_affine_bias_vanishes_under_weak_perspective():
    # the same robot-plane scale seen from 100 m instead of 2 m: nearly orthographic
    poses = (np.radians([30, 40, 40]), np.radians([35, 30, 50]), np.radians([45, 10, 60]))
    errors = {}
    for d in (2.0, 100.0):
        cam = PinholeCamera(SP.camera.__class__(**{**SP.camera.__dict__, 'D': d}))
        rec = AffineReconstruction(calibrate(cam, GEO), poses[0])
        errors[d] = max(np.max(np.abs(rec.reconstruct(cam.features(q, GEO)) - q)) for q in poses)
    # the perspective bias scales with depth variation / D: 50x farther, about 50x smaller
    assert errors[2.0] > math.radians(2)
    assert 30 < errors[2.0] / errors[100.0] < 70


def test_affine_mirror_is_resolved_by_continuity():
    cal = calibrate(CAM, GEO)
    q = np.radians([30, 40, 40])
    mirror = np.array([-q[0], math.pi - q[1], -q[2]])
    near_q = AffineReconstruction(cal, q).reconstruct(CAM.features(q, GEO))
    near_mirror = AffineReconstruction(cal, mirror).reconstruct(CAM.features(q, GEO))
    assert abs(near_q[0] - q[0]) < math.radians(6)
    np.testing.assert_allclose(near_mirror, [-near_q[0], math.pi - near_q[1], -near_q[2]], atol=1e-9)


@pytest.mark.parametrize('bad', [[1, 2, 3], [1, 2, 3, math.nan], 'abcd', None])
def test_bad_features_are_refused_and_state_untouched(bad):
    for rec in (ExactReconstruction(CAM, GEO, Q0), AffineReconstruction(calibrate(CAM, GEO), Q0)):
        first = rec.reconstruct(CAM.features(Q0, GEO))
        with pytest.raises(CommandError):
            rec.reconstruct(bad)
        np.testing.assert_allclose(rec.reconstruct(CAM.features(Q0, GEO)), first, atol=1e-12)


def test_ideal_mode_and_factory():
    assert isinstance(make_reconstruction('ideal', CAM, GEO, Q0), IdealReconstruction)
    np.testing.assert_array_equal(IdealReconstruction().reconstruct(None, Q0), Q0)
    with pytest.raises(CommandError):
        IdealReconstruction().reconstruct([0, 0, 0, 0])
    assert isinstance(make_reconstruction('exact', CAM, GEO, Q0), ExactReconstruction)
    with pytest.raises(ConfigError) as info:
        make_reconstruction('sfm', CAM, GEO, Q0)
    assert info.value.field == 'measurement.mode'
    with pytest.raises(ConfigError) as info:
        ExactReconstruction(CAM, GEO, [0, 0])
    assert info.value.field == 'phi0'


def test_quantisation_grid_and_rounding():
    quant = FeatureImperfections(quant=1.0)
    np.testing.assert_array_equal(quant.apply([0.5, 1.5, -0.5, 2.49]), [0.0, 2.0, -0.0, 2.0])   # half to even
    np.testing.assert_allclose(FeatureImperfections(quant=0.1).apply([0.04, 0.06, -0.149, 1.25]),
                               [0.0, 0.1, -0.1, 1.2])
    assert not FeatureImperfections().active
    np.testing.assert_array_equal(FeatureImperfections().apply([1.234, 0, 0, 0]), [1.234, 0, 0, 0])


def test_noise_is_seeded_and_has_the_requested_sigma():
    a = FeatureImperfections(noise=0.3, seed=4)
    draws = np.array([a.apply(np.zeros(4)) for _ in range(5000)])
    assert draws.std() == pytest.approx(0.3, rel=0.03) and abs(draws.mean()) < 0.01
    b = FeatureImperfections(noise=0.3, seed=4)
    first = b.apply(np.zeros(4))
    np.testing.assert_array_equal(first, draws[0])
    b.reset()
    np.testing.assert_array_equal(b.apply(np.zeros(4)), first)
    with pytest.raises(ConfigError) as info:
        FeatureImperfections(noise=-1)
    assert info.value.field == 'measurement.noise'


def test_latency_start_up():
    line = Latency(2)
    out = [line.push([k, 0, 0])[0] for k in range(5)]
    assert out == [0, 0, 0, 1, 2]                        # φ_{k−d}, and φ_0 for k < d
    assert [Latency(0).push([k, 0, 0])[0] for k in range(3)] == [0, 1, 2]
