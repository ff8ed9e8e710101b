"""Synthetic camera image of the two markers, as a thresholding camera sees them (the chapter
thresholds the image and takes blob centroids).

Format: ``sensor_msgs/Image``-shaped mono8 array, shape (height, width) = (240, 320), dtype uint8, row 0 at the
top, column u = u0 + y, row v = v0 − z, pixel centres at integer (u, v). The markers are bright
discs (foreground grey level) on a plain dark background; the elbow marker is larger than the tip marker so
that a tracker can tell them apart by area. The imaged radius of a marker follows its depth
(radius · αλ/(λ − X3)). Edges are anti-aliased by supersampling, so the grey levels carry the sub-pixel
position and coverage-weighted centroids are accurate to better than 0.02 px (integer centroids: 0.5 px).
"""
import math

import numpy as np

from robust_control_ros.visual_servo.kinematics import feature_points

__all__ = ['ENCODING', 'render_discs', 'MarkerRenderer', 'image_message_fields']

ENCODING = 'mono8'


def _draw_disc(image, uc, vc, r, markers):
    """Draw an anti-aliased bright disc (centre (uc, vc), radius r px) into the mono8 ``image`` in place.

    Pixel grey level = background + coverage·(foreground − background); where discs overlap the brighter
    level (the larger coverage) wins.
    """
    height, width = image.shape
    n = markers.supersample
    j0, j1 = max(int(math.floor(uc - r - 1.0)), 0), min(int(math.ceil(uc + r + 1.0)), width - 1)
    i0, i1 = max(int(math.floor(vc - r - 1.0)), 0), min(int(math.ceil(vc + r + 1.0)), height - 1)
    if j1 < j0 or i1 < i0:
        return                                            # entirely outside the frame
    off = (np.arange(n) + 0.5) / n - 0.5
    xs = (np.arange(j0, j1 + 1)[:, None] + off[None, :]).ravel() - uc
    ys = (np.arange(i0, i1 + 1)[:, None] + off[None, :]).ravel() - vc
    d = np.sqrt(ys[:, None] ** 2 + xs[None, :] ** 2)
    # linear ramp over one sub-sample width: the coverage of a sub-sample by the disc edge, to first order
    sub = np.clip((r - d) * n + 0.5, 0.0, 1.0)
    cov = sub.reshape(i1 - i0 + 1, n, j1 - j0 + 1, n).mean(axis=(1, 3))
    level = np.rint(markers.background + cov * (markers.foreground - markers.background)).astype(np.uint8)
    region = image[i0:i1 + 1, j0:j1 + 1]
    np.maximum(region, level, out=region)


def render_discs(centres_uv, radii, width, height, markers):
    """mono8 image of bright discs on the plain background.

    Parameters
    ----------
    centres_uv : array_like, shape (n, 2)
        Disc centres in array coordinates (u column, v row), px.
    radii : array_like, shape (n,)
        Disc radii, px.
    width, height : int
        Image size, px.
    markers : MarkerParams
        Grey levels and supersampling.

    Returns
    -------
    numpy.ndarray, shape (height, width), dtype uint8
    """
    image = np.full((height, width), markers.background, dtype=np.uint8)
    for (uc, vc), r in zip(np.asarray(centres_uv, dtype=float), np.asarray(radii, dtype=float)):
        _draw_disc(image, float(uc), float(vc), float(r), markers)
    return image


class MarkerRenderer:
    """Renders what the fixed camera sees of the arm's elbow and tip markers.

    Parameters
    ----------
    camera : PinholeCamera
        The real (plant) camera, possibly rolled (S11).
    geometry : ArmGeometry
    markers : MarkerParams
    """

    def __init__(self, camera, geometry, markers):
        self.camera = camera
        self.geometry = geometry
        self.markers = markers
        self._radii_m = np.array([markers.elbow_radius, markers.tip_radius])

    def features_and_radii(self, q):
        """True features [y_E, z_E, y_T, z_T] (px) and imaged marker radii (px) at pose q (rad)."""
        pts = feature_points(q, self.geometry)
        return self.camera.project(pts).reshape(4), self._radii_m * self.camera.scale(pts)

    def render(self, q):
        """The mono8 image (height, width) at pose q (rad)."""
        features, radii = self.features_and_radii(q)
        p = self.camera.params
        return render_discs(self.camera.to_pixels(features).reshape(2, 2), radii, p.width, p.height, self.markers)


def image_message_fields(image):
    """Fields of a ``sensor_msgs/Image`` for a mono8 array: height, width, encoding, is_bigendian, step, data."""
    image = np.ascontiguousarray(image, dtype=np.uint8)
    if image.ndim != 2:
        raise ValueError(f'a mono8 image is 2-D (height, width), got shape {image.shape}')
    height, width = image.shape
    return {'height': height, 'width': width, 'encoding': ENCODING, 'is_bigendian': 0, 'step': width,
            'data': image.tobytes()}
