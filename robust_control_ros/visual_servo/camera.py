"""Fixed pinhole camera, chapter eq. (8) with the package's camera pose, and the point image Jacobian
(the derivative of (8); the controller does not use it).

Camera frame: c1 = +Y (image right), c2 = +Z (image up), c3 = +X (from the scene toward the camera), lens
centre at robot (D, Y0, Z0). A robot point P has camera coordinates X = (P_Y − Y0, P_Z − Z0, P_X − D)
(X3 < 0 in front of the camera) and image coordinates

    (y, z) = α λ/(λ − X3) · R2(θ) (X1, X2)      px, relative to the principal point, y right, z up.

Pixel column u = u0 + y and row v = v0 − z; the principal point (u0, v0) = (160, 120) lies on a pixel centre
and pixel centres have integer (u, v) (the package's grid convention). A feature vector is always [y_E, z_E, y_T, z_T].
"""
import math

import numpy as np

from robust_control_ros.visual_servo.kinematics import feature_points
from robust_control_ros.visual_servo.params import CameraParams

__all__ = ['R_CR', 'PinholeCamera']

#: Camera axes in robot coordinates, rows c1, c2, c3 (R_CR).
R_CR = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


class PinholeCamera:
    """Perspective projection of robot points into the image (eq. (8)).

    Parameters
    ----------
    params : CameraParams
    """

    def __init__(self, params):
        if not isinstance(params, CameraParams):
            raise TypeError(f'params must be a CameraParams, got {type(params).__name__}')
        self.params = params
        self._lam = params.focal_length
        self._alpha = params.alpha
        self._c = math.cos(params.theta)
        self._s = math.sin(params.theta)
        self._origin = np.array([params.D, params.Y0, params.Z0])

    def camera_coordinates(self, points):
        """X = (P_Y − Y0, P_Z − Z0, P_X − D) for robot points ``points`` (shape (..., 3)), m."""
        return (np.asarray(points, dtype=float) - self._origin) @ R_CR.T

    def scale(self, points):
        """Image scale α λ/(λ − X3) at each point, px/m (κ0 = 460 px/m in the robot plane X = 0)."""
        x3 = self.camera_coordinates(points)[..., 2]
        return self._alpha * self._lam / (self._lam - x3)

    def project(self, points):
        """Image coordinates (y, z) of robot points, px from the principal point (eq. (8)).

        Parameters
        ----------
        points : array_like, shape (..., 3)
            Robot-frame positions, m.

        Returns
        -------
        numpy.ndarray, shape (..., 2)
        """
        x = self.camera_coordinates(points)
        k = self._alpha * self._lam / (self._lam - x[..., 2])
        y = k * (self._c * x[..., 0] - self._s * x[..., 1])
        z = k * (self._s * x[..., 0] + self._c * x[..., 1])
        return np.stack([y, z], axis=-1)

    def features(self, q, geometry):
        """[y_E, z_E, y_T, z_T] of the elbow and tip markers at pose q (rad), px."""
        return self.project(feature_points(q, geometry)).reshape(4)

    def features_and_jacobian(self, q, geometry, out_f=None, out_j=None):
        """Features and their Jacobian ∂(y_E, z_E, y_T, z_T)/∂q (derivative of (8)), px and px/rad.

        ẋ = α s R2(θ) [[1, 0, X1/(λ−X3)], [0, 1, X2/(λ−X3)]] R_CR J_P(q) q̇ with s = λ/(λ − X3), for P = E, T;
        written out with scalars because the exact reconstruction calls it several times per frame.

        Parameters
        ----------
        q : sequence of 3 floats
            rad.
        geometry : ArmGeometry
        out_f, out_j : numpy.ndarray, optional
            Arrays of shape (4,) and (4, 3) to fill instead of allocating new ones.

        Returns
        -------
        (numpy.ndarray shape (4,), numpy.ndarray shape (4, 3))
        """
        f = np.empty(4) if out_f is None else out_f
        jac = np.empty((4, 3)) if out_j is None else out_j
        c1, s1 = math.cos(q[0]), math.sin(q[0])
        c2, s2 = math.cos(q[1]), math.sin(q[1])
        c23, s23 = math.cos(q[1] + q[2]), math.sin(q[1] + q[2])
        l2, l3, d1 = geometry.l2, geometry.l3, geometry.d1
        r_e = l2 * c2
        r_t = r_e + l3 * c23
        h_e = l2 * s2
        h_t = h_e + l3 * s23
        p = self.params
        ct, st, lam, alpha = self._c, self._s, self._lam, self._alpha
        # per point: position (PX, PY, PZ) and its derivatives by q1, q2, q3, each as (dPX, dPY, dPZ)
        points = (
            (r_e * c1, r_e * s1, d1 + h_e,
             ((-r_e * s1, r_e * c1, 0.0), (-h_e * c1, -h_e * s1, r_e), (0.0, 0.0, 0.0))),
            (r_t * c1, r_t * s1, d1 + h_t,
             ((-r_t * s1, r_t * c1, 0.0), (-h_t * c1, -h_t * s1, l2 * c2 + l3 * c23),
              (-l3 * s23 * c1, -l3 * s23 * s1, l3 * c23))),
        )
        for i, (px, py, pz, dp) in enumerate(points):
            x1, x2 = py - p.Y0, pz - p.Z0
            den = lam - (px - p.D)
            k = alpha * lam / den
            y = k * (ct * x1 - st * x2)
            z = k * (st * x1 + ct * x2)
            f[2 * i] = y
            f[2 * i + 1] = z
            kc, ks, yd, zd = k * ct, k * st, y / den, z / den
            for j in range(3):
                dx, dy, dz = dp[j]
                jac[2 * i, j] = kc * dy - ks * dz + yd * dx
                jac[2 * i + 1, j] = ks * dy + kc * dz + zd * dx
        return f, jac

    def to_pixels(self, features):
        """(u, v) array coordinates of features [y, z, ...] (same shape): u = u0 + y, v = v0 − z."""
        f = np.asarray(features, dtype=float).reshape(-1, 2)
        return np.stack([self.params.u0 + f[:, 0], self.params.v0 - f[:, 1]], axis=-1).reshape(np.shape(features))

    def from_pixels(self, uv):
        """Inverse of :meth:`to_pixels`: (y, z) = (u − u0, v0 − v)."""
        a = np.asarray(uv, dtype=float).reshape(-1, 2)
        return np.stack([a[:, 0] - self.params.u0, self.params.v0 - a[:, 1]], axis=-1).reshape(np.shape(uv))

    def in_frame(self, features):
        """True if every feature lies in the image, 0 ≤ u < width and 0 ≤ v < height (the S1 transients leave it for
        about 30 frames)."""
        uv = self.to_pixels(features).reshape(-1, 2)
        return bool(np.all((uv[:, 0] >= 0) & (uv[:, 0] < self.params.width)
                           & (uv[:, 1] >= 0) & (uv[:, 1] < self.params.height)))
