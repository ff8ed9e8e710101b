"""Rendered mono8 marker image and the blob tracker (sensor_msgs/Image-shaped 320x240, sub-pixel
centroids, refusal with a reason on no / merged / border / ambiguous markers)."""
import math

import numpy as np
import pytest

from robust_control_ros.errors import CommandError
from robust_control_ros.visual_servo.camera import PinholeCamera
from robust_control_ros.visual_servo.image import MarkerRenderer, image_message_fields, render_discs
from robust_control_ros.visual_servo.params import default_system_params
from robust_control_ros.visual_servo.tracking import REASONS, FeatureLost, MarkerTracker

SP = default_system_params()
MK = SP.markers
CAM = PinholeCamera(SP.camera)
RENDER = MarkerRenderer(CAM, SP.geometry, MK)
TRACK = MarkerTracker(SP.camera, MK)
R_E, R_T = 4.1, 2.1                      # px, the default markers in the robot plane


def _image(*discs):
    """mono8 image with discs given as (u, v, r)."""
    return render_discs([d[:2] for d in discs], [d[2] for d in discs], 320, 240, MK)


def _lost(image):
    with pytest.raises(FeatureLost) as info:
        TRACK.track(image)
    assert info.value.reason in REASONS
    return info.value


def test_image_format():
    img = RENDER.render(np.radians([10, -100, -110]))
    assert img.shape == (240, 320) and img.dtype == np.uint8
    assert img.min() == MK.background and img.max() == MK.foreground
    msg = image_message_fields(img)
    assert (msg['height'], msg['width'], msg['encoding'], msg['step'], msg['is_bigendian']) == (240, 320, 'mono8',
                                                                                               320, 0)
    assert len(msg['data']) == 240 * 320 and msg['data'][:320] == img[0].tobytes()


def test_edges_are_anti_aliased_and_area_is_preserved():
    img = _image((100.3, 80.7, 4.0))
    levels = np.unique(img)
    assert len(levels) > 10                     # intermediate grey levels on the edge
    coverage = (img.astype(float) - MK.background) / (MK.foreground - MK.background)
    assert coverage.sum() == pytest.approx(math.pi * 16, rel=2e-3)


def test_marker_positions_follow_the_camera_and_sizes_the_depth():
    q = np.radians([-30, -30, -30])
    features, radii = RENDER.features_and_radii(q)
    np.testing.assert_allclose(features, CAM.features(q, SP.geometry))
    # radius = marker radius × αλ/(λ − X3): κ0 = 460 px/m in the robot plane
    ref, _ = RENDER.features_and_radii(np.radians([90, 0, 0]))
    assert RENDER.features_and_radii(np.radians([90, 0, 0]))[1] == pytest.approx([0.009 * 460, 0.0045 * 460])
    assert radii[0] != pytest.approx(0.009 * 460, rel=1e-3)     # E is off the robot plane at this pose


def test_centroids_are_sub_pixel_accurate_over_random_poses():
    rng = np.random.default_rng(8)
    errs, seen = [], 0
    while seen < 300:
        q = rng.uniform(-math.pi, math.pi, 3)
        try:
            measured = TRACK.track(RENDER.render(q))
        except FeatureLost:
            continue
        seen += 1
        errs.append(np.max(np.abs(measured - CAM.features(q, SP.geometry))))
    assert max(errs) < 0.03                    # px; integer-pixel centroids would be off by up to 0.5 px


def test_elbow_is_the_larger_blob_whatever_the_order():
    # tip left of / above the elbow and the other way round
    for (ue, ve), (ut, vt) in (((200.2, 100.6), (120.4, 60.1)), ((90.5, 50.5), (250.3, 200.8))):
        f = TRACK.track(_image((ue, ve, R_E), (ut, vt, R_T)))
        np.testing.assert_allclose(f, [ue - 160, 120 - ve, ut - 160, 120 - vt], atol=0.02)


def test_no_marker():
    err = _lost(np.full((240, 320), MK.background, dtype=np.uint8))
    assert err.reason == 'no_marker' and err.partial is None


def test_one_marker_outside_reports_the_visible_one():
    err = _lost(_image((150.3, 100.2, R_E), (150.0, 250.0, R_T)))    # tip below the frame
    assert err.reason == 'no_marker'
    name, yz = err.partial
    assert name == 'elbow'
    np.testing.assert_allclose(yz, [150.3 - 160, 120 - 100.2], atol=0.02)
    err = _lost(_image((150.0, -20.0, R_E), (100.0, 100.0, R_T)))     # elbow above the frame
    assert err.partial[0] == 'tip'


def test_marker_touching_the_border():
    err = _lost(_image((150.0, 100.0, R_E), (200.0, 238.5, R_T)))
    assert err.reason == 'border'
    assert err.partial[0] == 'elbow'                 # the clean one is still reported
    assert _lost(_image((1.5, 100.0, R_E), (200.0, 100.0, R_T))).reason == 'border'


@pytest.mark.parametrize('gap', [0.0, 1.5, 3.0])
def test_merged_markers(gap):
    # centre distance r_E + r_T + gap - 1: overlapping discs, touching discs, edge rings that touch
    d = R_E + R_T + gap - 1.0
    err = _lost(_image((150.0, 100.0, R_E), (150.0 + d * 0.6, 100.0 + d * 0.8, R_T)))
    assert err.reason == 'merged'


def test_markers_just_apart_are_tracked():
    d = R_E + R_T + 4.0
    f = TRACK.track(_image((150.0, 100.0, R_E), (150.0 + d, 100.0, R_T)))
    np.testing.assert_allclose(f, [-10, 20, -10 + d, 20], atol=0.03)


def test_ambiguous_counts_and_sizes():
    assert _lost(_image((60, 60, R_E), (150, 100, R_T), (250, 180, R_T))).reason == 'ambiguous'
    assert _lost(_image((60, 60, 3.0), (150, 100, 3.0))).reason == 'ambiguous'    # same size: which is which?


def test_specks_are_ignored():
    img = _image((60.2, 60.7, R_E), (150.4, 100.1, R_T))
    img[200, 300] = 255                         # one hot pixel
    f = TRACK.track(img)
    np.testing.assert_allclose(f, [60.2 - 160, 120 - 60.7, 150.4 - 160, 120 - 100.1], atol=0.02)


@pytest.mark.parametrize('bad', [np.zeros((240, 320), dtype=np.uint16), np.zeros((320, 240), dtype=np.uint8),
                                 np.zeros((240, 320, 3), dtype=np.uint8), [[0]]])
def test_wrong_image_is_a_command_error(bad):
    with pytest.raises(CommandError):
        TRACK.track(bad)
