"""Pinhole camera (chapter eq. (8) with the package's pose) and the point image Jacobian (derivative of (8))."""
import math

import numpy as np
import pytest

from robust_control_ros.visual_servo.camera import PinholeCamera
from robust_control_ros.visual_servo.kinematics import base_point, feature_points, shoulder
from robust_control_ros.visual_servo.params import default_system_params

SP = default_system_params()
GEO = SP.geometry
CAM = PinholeCamera(SP.camera)

# check values of the default camera, pixels (y, z) from the principal point
CHECK = {(10, -100, -110): ((-2.054, -76.179), (-11.572, -39.623)),
         (-30, -30, -30): ((-31.650, -46.292), (-51.694, -113.479)),
         (30, 40, 40): ((27.806, 36.984), (34.517, 109.774)),
         (90, 0, 0): ((69.00, -9.20), (138.00, -9.20))}


@pytest.mark.parametrize('pose', list(CHECK))
def test_feature_check_values_of_eq_8(pose):
    e, t = CHECK[pose]
    np.testing.assert_allclose(CAM.features(np.radians(pose), GEO), e + t, atol=5e-3)


def test_base_and_shoulder_images_are_fixed():
    np.testing.assert_allclose(CAM.project(np.stack([base_point(), shoulder(GEO)])), [[0, -101.2], [0, -9.2]],
                               atol=1e-9)


def test_robot_plane_scale_is_kappa0_and_perspective_is_literal():
    # a point in the robot plane X = 0 is imaged at κ0 = 4.6 px/cm; one 30 cm nearer at λ/(λ − X3) of it
    y0 = CAM.project([0.0, 0.10, 0.22])[0]
    assert y0 == pytest.approx(46.0, abs=1e-9)
    near = CAM.project([0.30, 0.10, 0.22])[0]
    lam, d = SP.camera.focal_length, SP.camera.D
    assert near / y0 == pytest.approx((lam + d) / (lam + d - 0.30), rel=1e-12)
    # X3 is the depth along the optical axis: λ/(λ − X3) differs from the ideal pinhole λ/|X3| by 0.45 % at 2 m
    assert (lam / d) / (lam / (lam + d)) - 1 == pytest.approx(0.0045, abs=1e-4)


def test_image_is_upright_and_not_mirrored():
    # +Y (robot) is image right, +Z is image up, as seen from the camera on +X
    right, up = CAM.project([[0.0, 0.1, 0.22], [0.0, 0.0, 0.32]])
    assert right[0] > 0 and abs(right[1]) < 1e-12
    assert up[1] > 0 and abs(up[0]) < 1e-12
    u, v = CAM.to_pixels(up)
    assert u == 160 and v < 120                       # up in the image = smaller row index


@pytest.mark.parametrize('theta', [0.0, math.radians(3), -0.4])
def test_feature_jacobian_matches_finite_differences(theta):
    cam = PinholeCamera(SP.camera.rolled(theta))
    rng = np.random.default_rng(7)
    h = 1e-6
    for _ in range(100):
        q = rng.uniform(-4, 4, 3)
        f, jac = cam.features_and_jacobian(q, GEO)
        np.testing.assert_allclose(f, cam.features(q, GEO), atol=1e-10)
        num = np.stack([(cam.features(q + h * e, GEO) - cam.features(q - h * e, GEO)) / (2 * h) for e in np.eye(3)],
                       axis=1)
        np.testing.assert_allclose(jac, num, atol=1e-6)


def test_roll_rotates_the_image_counter_clockwise():
    cam = PinholeCamera(SP.camera.rolled(math.radians(90)))
    y, z = cam.project([0.0, 0.1, 0.22])
    assert (y, z) == pytest.approx((0.0, 46.0), abs=1e-9)   # image-right moves to image-up (R(θ) ccw)


def test_pixels_and_frame_test():
    f = np.array([0.0, 0.0, 159.4, -119.4])
    uv = CAM.to_pixels(f)
    np.testing.assert_allclose(uv, [160, 120, 319.4, 239.4])
    np.testing.assert_allclose(CAM.from_pixels(uv), f)
    assert CAM.in_frame(f)
    assert not CAM.in_frame([0.0, 0.0, 160.0, 0.0])         # u = 320 is outside
    assert not CAM.in_frame([0.0, 120.5, 0.0, 0.0])         # v < 0
    # the S1 set-point (−30, −30, −30)° is inside, its tip below the base point
    assert CAM.in_frame(CAM.features(np.radians([-30, -30, -30]), GEO))
    assert feature_points(np.radians([-30, -30, -30]), GEO)[1, 2] == pytest.approx(-0.0049, abs=1e-4)
