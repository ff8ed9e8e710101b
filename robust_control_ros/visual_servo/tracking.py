"""Marker tracking in a mono8 image: threshold, connected components, coverage-weighted centroids
(the chapter thresholds the image and takes blob centroids).

The tracker returns the two marker positions as features [y_E, z_E, y_T, z_T] (px from the principal point,
y right, z up) or refuses with :class:`FeatureLost` naming why:

* ``'no_marker'``: no blob, or only one (the other is outside the frame or hidden behind it);
  a lone marker is reported with the refusal (:attr:`FeatureLost.partial`);
* ``'merged'``: a blob that is not one disc (two markers touching or overlapping), or two blobs so close
  that their edge pixels mix;
* ``'border'``: a blob touching the image border (part of it is outside, its centroid would be biased);
* ``'ambiguous'``: more than two blobs, or two blobs of about the same area (elbow and tip not distinguishable).

The elbow marker is the larger blob (see :class:`~robust_control_ros.visual_servo.params.MarkerParams`).
"""
import math

import numpy as np
from scipy import ndimage

from robust_control_ros.errors import CommandError

__all__ = ['REASONS', 'FeatureLost', 'MarkerTracker']

REASONS = ('no_marker', 'merged', 'border', 'ambiguous')
_EIGHT = np.ones((3, 3), dtype=bool)


class FeatureLost(RuntimeError):
    """The image does not give both markers.

    Attributes
    ----------
    reason : str
        One of :data:`REASONS`.
    partial : (str, numpy.ndarray) or None
        When exactly one clean marker is seen (the other outside the frame or cut by the border): its name
        (``'elbow'`` or ``'tip'``, told by its absolute area) and its position (y, z) px. A caller may use it
        (the exact reconstruction can solve φ1, φ2 from the elbow alone); None otherwise.
    """

    def __init__(self, reason, message, partial=None):
        self.reason = reason
        self.partial = partial
        super().__init__(f'{reason}: {message}')


class MarkerTracker:
    """Finds the elbow and tip markers in a mono8 image.

    Parameters
    ----------
    camera_params : CameraParams
        Image size and principal point.
    markers : MarkerParams
        Grey levels, threshold and the blob acceptance limits.

    Notes
    -----
    Blob pixels are those above the threshold (coverage > 0.5 with the default levels); the centroid
    weights are the coverages (I − background)/(foreground − background) over the blob dilated by one pixel,
    which brings back the anti-aliased edge pixels below the threshold and makes the centroid sub-pixel.
    """

    def __init__(self, camera_params, markers):
        self.width = camera_params.width
        self.height = camera_params.height
        self.u0 = camera_params.u0
        self.v0 = camera_params.v0
        self.markers = markers
        # area separating a lone elbow blob from a lone tip blob: geometric mean of their robot-plane areas
        self._area_split = math.pi * camera_params.kappa0 ** 2 * markers.elbow_radius * markers.tip_radius
        self._bg = float(markers.background)
        self._span = float(markers.foreground - markers.background)
        self.last_blobs = []

    def _blob(self, image, labels, index, sl, dilate=False):
        """Coverage-weighted area, centroid (u, v) and elongation of component ``index`` of ``labels``.

        The weights cover the component's box grown by one pixel: with ``dilate=False`` every pixel there that
        is background or the component itself (fast; right when no other blob is within two pixels), with
        ``dilate=True`` only the component dilated by one pixel (its own edge ring). ``image`` has the shape of
        ``labels``; coordinates are those of ``labels``.
        """
        i0, i1 = max(sl[0].start - 1, 0), min(sl[0].stop + 1, labels.shape[0])
        j0, j1 = max(sl[1].start - 1, 0), min(sl[1].stop + 1, labels.shape[1])
        lab = labels[i0:i1, j0:j1]
        if dilate:
            region = ndimage.binary_dilation(lab == index, structure=_EIGHT)
        else:
            region = (lab == index) | (lab == 0)
        w = np.clip((image[i0:i1, j0:j1] - self._bg) * (1.0 / self._span), 0.0, 1.0) * region
        area = float(w.sum())
        rows = np.arange(i0, i1, dtype=float)
        cols = np.arange(j0, j1, dtype=float)
        w_rows, w_cols = w.sum(axis=1), w.sum(axis=0)
        v = float(w_rows @ rows) / area
        u = float(w_cols @ cols) / area
        dv, du = rows - v, cols - u
        cuu = float(w_cols @ (du * du)) / area
        cvv = float(w_rows @ (dv * dv)) / area
        cuv = float(dv @ w @ du) / area
        mean, half = 0.5 * (cuu + cvv), math.sqrt(0.25 * (cuu - cvv) ** 2 + cuv ** 2)
        elongation = (mean + half) / max(mean - half, 1e-12)
        return {'area': area, 'u': u, 'v': v, 'elongation': elongation, 'slice': (i0, i1, j0, j1),
                'region': region, 'index': index, 'sl': sl}

    @staticmethod
    def _boxes_overlap(a, b):
        ia0, ia1, ja0, ja1 = a['slice']
        ib0, ib1, jb0, jb1 = b['slice']
        return ia0 < ib1 and ib0 < ia1 and ja0 < jb1 and jb0 < ja1

    @staticmethod
    def _regions_touch(a, b):
        ia0, ia1, ja0, ja1 = a['slice']
        ib0, ib1, jb0, jb1 = b['slice']
        lo_i, hi_i, lo_j, hi_j = max(ia0, ib0), min(ia1, ib1), max(ja0, jb0), min(ja1, jb1)
        if lo_i >= hi_i or lo_j >= hi_j:
            return False
        ra = a['region'][lo_i - ia0:hi_i - ia0, lo_j - ja0:hi_j - ja0]
        rb = b['region'][lo_i - ib0:hi_i - ib0, lo_j - jb0:hi_j - jb0]
        return bool(np.any(ra & rb))

    def _single_marker(self, blob):
        """('elbow' or 'tip', (y, z)) of a lone blob, told apart by its area (elbow:tip = 4:1 in area)."""
        name = 'elbow' if blob['area'] > self._area_split else 'tip'
        return name, np.array([blob['u'] - self.u0, self.v0 - blob['v']])

    def track(self, image):
        """Features [y_E, z_E, y_T, z_T] (px) of the two markers in ``image``.

        Parameters
        ----------
        image : numpy.ndarray, shape (height, width), dtype uint8
            A mono8 frame (see :mod:`robust_control_ros.visual_servo.image`).

        Raises
        ------
        CommandError
            If ``image`` is not a uint8 array of the camera's size.
        FeatureLost
            If the image does not give both markers (see the module docstring for the reasons).
        """
        if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.shape != (self.height, self.width):
            shape = getattr(image, 'shape', None)
            dtype = getattr(image, 'dtype', type(image).__name__)
            raise CommandError(f'image must be a mono8 uint8 array of shape ({self.height}, {self.width}), '
                               f'got {dtype} {shape}')
        mk = self.markers
        mask = image > mk.threshold
        rows = np.flatnonzero(mask.any(axis=1))
        cols = np.flatnonzero(mask.any(axis=0))
        blobs, at_border = [], []
        if rows.size:
            # label only the box around the bright pixels (a few % of the frame): 10x faster than the full frame
            r0, r1 = max(rows[0] - 2, 0), min(rows[-1] + 3, self.height)
            c0, c1 = max(cols[0] - 2, 0), min(cols[-1] + 3, self.width)
            labels, _ = ndimage.label(mask[r0:r1, c0:c1], structure=_EIGHT)
            crop = image[r0:r1, c0:c1]
            for index, sl in enumerate(ndimage.find_objects(labels), start=1):
                if sl is None:
                    continue
                pixels = int(np.count_nonzero(labels[sl] == index))
                if pixels < mk.min_area:
                    continue                                  # a sensor speck, not a marker
                top, left = sl[0].start + r0, sl[1].start + c0
                bottom, right = sl[0].stop + r0, sl[1].stop + c0
                if top == 0 or left == 0 or bottom == self.height or right == self.width:
                    at_border.append((top, bottom - 1, left, right - 1))
                    continue
                blobs.append(self._blob(crop, labels, index, sl))
            if len(blobs) == 2 and self._boxes_overlap(*blobs):
                # another blob within two pixels: weigh each blob's own edge ring only, then test for contact
                blobs = [self._blob(crop, labels, b['index'], b['sl'], dilate=True) for b in blobs]
                if self._regions_touch(*blobs):
                    raise FeatureLost('merged', 'the two markers are less than two pixels apart; their edges mix')
            for b in blobs:
                b['u'] += c0
                b['v'] += r0
        self.last_blobs = blobs
        for b in blobs:
            if b['elongation'] > mk.max_elongation:
                raise FeatureLost('merged', f'the blob at (u, v) = ({b["u"]:.1f}, {b["v"]:.1f}) is not one disc '
                                            f'(elongation {b["elongation"]:.2f} > {mk.max_elongation:g}): '
                                            f'the markers touch')
        partial = self._single_marker(blobs[0]) if len(blobs) == 1 else None
        if at_border:
            top, bottom, left, right = at_border[0]
            raise FeatureLost('border', f'a blob touches the image border at rows {top}-{bottom}, columns '
                                        f'{left}-{right}', partial)
        if len(blobs) < 2:
            found = 'no marker' if not blobs else 'only one marker'
            raise FeatureLost('no_marker', f'{found} in the image (outside the frame or hidden)', partial)
        if len(blobs) > 2:
            raise FeatureLost('ambiguous', f'{len(blobs)} blobs in the image, expected 2')
        a, b = blobs
        big, small = (a, b) if a['area'] >= b['area'] else (b, a)
        ratio = big['area'] / small['area']
        if ratio < mk.min_area_ratio:
            raise FeatureLost('ambiguous', f'blob areas {big["area"]:.1f} and {small["area"]:.1f} px differ by '
                                           f'{ratio:.2f} < {mk.min_area_ratio:g}: elbow and tip not distinguishable')
        return np.array([big['u'] - self.u0, self.v0 - big['v'], small['u'] - self.u0, self.v0 - small['v']])
