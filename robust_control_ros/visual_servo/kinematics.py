"""Forward kinematics of the feature points (chapter eqs. (6)–(7); the link numbers are the package's).

Robot frame: Z up, X toward the camera; q1 = 0 points the arm along +X (the zero that fits Remark 4), q2 is the
elevation of link 2, q3 the angle of link 3 relative to link 2. The markers sit at the elbow E and the tip T (the
chapter's "second and third joint (end-effector)"); the base
point B and the shoulder S do not move.
"""
import math

import numpy as np

__all__ = ['shoulder', 'base_point', 'feature_points', 'feature_jacobians']


def shoulder(geometry):
    """S = (0, 0, d1), m."""
    return np.array([0.0, 0.0, geometry.d1])


def base_point():
    """B = (0, 0, 0), m."""
    return np.zeros(3)


def feature_points(q, geometry):
    """Elbow and tip positions in the robot frame, m.

    Parameters
    ----------
    q : array_like, shape (3,) or (N, 3)
        Joint angles, rad (one pose or one per row).
    geometry : ArmGeometry

    Returns
    -------
    numpy.ndarray, shape (2, 3) or (N, 2, 3)
        Rows E and T: E = S + l2 (c2 h + s2 e_z), T = E + l3 (c23 h + s23 e_z), h = (cos q1, sin q1, 0).
    """
    l2, l3 = geometry.l2, geometry.l3
    if np.ndim(q) > 1:                                   # rows of poses: (N, 3) -> (N, 2, 3)
        q = np.asarray(q, dtype=float)
        c1, s1, c2, s2 = np.cos(q[:, 0]), np.sin(q[:, 0]), np.cos(q[:, 1]), np.sin(q[:, 1])
        c23, s23 = np.cos(q[:, 1] + q[:, 2]), np.sin(q[:, 1] + q[:, 2])
        r_e, r_t = l2 * c2, l2 * c2 + l3 * c23
        elbow = np.stack([r_e * c1, r_e * s1, geometry.d1 + l2 * s2], axis=-1)
        tip = np.stack([r_t * c1, r_t * s1, geometry.d1 + l2 * s2 + l3 * s23], axis=-1)
        return np.stack([elbow, tip], axis=1)
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    c23, s23 = math.cos(q[1] + q[2]), math.sin(q[1] + q[2])
    r_e = l2 * c2
    r_t = r_e + l3 * c23
    return np.array([[r_e * c1, r_e * s1, geometry.d1 + l2 * s2],
                     [r_t * c1, r_t * s1, geometry.d1 + l2 * s2 + l3 * s23]])


def feature_jacobians(q, geometry):
    """∂E/∂q and ∂T/∂q, m/rad (point Jacobians).

    Returns
    -------
    numpy.ndarray, shape (2, 3, 3)
        ``[point, robot coordinate, joint]``.
    """
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    c23, s23 = math.cos(q[1] + q[2]), math.sin(q[1] + q[2])
    l2, l3 = geometry.l2, geometry.l3
    h = np.array([c1, s1, 0.0])
    p = np.array([-s1, c1, 0.0])
    ez = np.array([0.0, 0.0, 1.0])
    d_link2 = l2 * (-s2 * h + c2 * ez)
    d_link3 = l3 * (-s23 * h + c23 * ez)
    j = np.zeros((2, 3, 3))
    j[0, :, 0] = l2 * c2 * p
    j[0, :, 1] = d_link2
    j[1, :, 0] = (l2 * c2 + l3 * c23) * p
    j[1, :, 1] = d_link2 + d_link3
    j[1, :, 2] = d_link3
    return j
