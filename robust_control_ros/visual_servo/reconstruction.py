"""Joint image angles φ from the two marker features: the three modes.

* ``ideal``: φ = q (the theorem-level tests; the features are not used).
* ``exact``: least squares on the full perspective model (eq. (8)) by Gauss–Newton from the previous frame's φ.
  Frame 0 is seeded with the known initial pose q(0) (the chapter gives φ(0)); seeding from the calibration
  pose converges to the kinematic alias (q1+π, π−q2, −q3), which produces identical features.
* ``affine``: the chapter-like geometric method under weak perspective, with calibrated shoulder image and
  link image lengths; biased by perspective at D = 2 m (S10).

All three return φ unwrapped (continuous) against the previous frame; the controller uses raw differences.
"""
import math
from dataclasses import dataclass

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.visual_servo.kinematics import base_point, feature_points, shoulder

__all__ = ['MODES', 'CALIBRATION_POSE', 'ELBOW_PRIOR', 'ELBOW_RATE_DECAY', 'unwrapped', 'IdealReconstruction',
           'ExactReconstruction', 'AffineCalibration', 'calibrate', 'AffineReconstruction', 'make_reconstruction']

MODES = ('ideal', 'exact', 'affine')
#: Pose imaged for the calibration of the ``affine`` mode: arm plane parallel to the image, links horizontal.
CALIBRATION_POSE = (math.pi / 2, 0.0, 0.0)
_TWO_PI = 2.0 * math.pi
#: Prior weight ρ (px/rad) toward the extrapolated pose in the elbow-only solve (the package's choice).
ELBOW_PRIOR = 5.0
#: Per-frame decay of the φ3 rate while only the elbow is seen (the package's choice).
ELBOW_RATE_DECAY = 0.8
#: Levenberg damping factor of the Gauss–Newton steps (μ = _DAMPING · trace(JᵀJ)).
_DAMPING = 1e-6


def _checked_features(features):
    try:
        f = np.asarray(features, dtype=float)
    except (TypeError, ValueError):
        raise CommandError(f'features must be 4 numbers [y_E, z_E, y_T, z_T] px, got {features!r}') from None
    if f.shape != (4,):
        raise CommandError(f'features must be 4 numbers [y_E, z_E, y_T, z_T] px, got shape {f.shape}')
    if not np.all(np.isfinite(f)):
        raise CommandError(f'features must be finite, got {f}')
    return f


def _checked_pose(value, field):
    if value is None or len(value) != 3:
        raise ConfigError(field, f'must be 3 joint angles in rad (the known initial pose), got {value!r}')
    return np.array([cv.number(v, f'{field}[{i}]') for i, v in enumerate(value)])


def unwrapped(phi, reference):
    """``phi`` shifted componentwise by multiples of 2π to lie within π of ``reference`` (rad)."""
    return phi + _TWO_PI * np.round((reference - phi) / _TWO_PI)


class IdealReconstruction:
    """φ = q: a perfect reconstruction (mode ``ideal``); the caller passes the true q."""

    mode = 'ideal'

    def __init__(self):
        self.residual = 0.0

    def reset(self, phi0=None):
        """Nothing to forget."""

    def mark_lost(self):
        """Nothing to do: φ = q needs no features."""

    def reconstruct(self, features, q=None):
        """Return a copy of ``q`` (rad); ``features`` is ignored."""
        if q is None:
            raise CommandError('the ideal reconstruction needs the true joint angles q')
        return np.array(q, dtype=float)


class ExactReconstruction:
    """Gauss–Newton solution of min_φ ‖features(φ) − measured‖² with the full camera model (mode ``exact``).

    Parameters
    ----------
    camera : PinholeCamera
        The camera model the reconstruction assumes (θ = 0 in every scenario, also when the plant's camera is
        rolled, S11).
    geometry : ArmGeometry
        Known link geometry.
    phi0 : sequence of 3 floats
        Known initial pose, rad: the seed of frame 0 (never the calibration pose: its
        solution is the alias). φ1 of the frame-0 result is then shifted
        into (−π, π].
    iterations : int
        Maximum Gauss–Newton iterations per frame (8).
    step_tol : float
        Stop when the largest step component is below this, rad (1e-10).
    tip_margin : float
        px; a tip marker closer than this to the image border (or to the elbow marker) is taken as not
        cleanly visible (:meth:`reconstruct_elbow`). Default 4 px: the 2.1 px tip marker plus two pixels.

    Notes
    -----
    Every step is Levenberg-damped with μ = 1e-6·trace(JᵀJ) (damping of about 1e-6·‖JᵀJ‖ is
    needed where σ_min(J) < 1 px/rad, near q1 ≈ 0 and, in this mode, near q1 ≈ ±90° where φ1 is seen only through
    perspective). Damping moves no fixed point (Jᵀr = 0 there) and is negligible for a well-conditioned
    J (μ ≈ 0.02 px²/rad² against σ_min² ≫ 1), so applying it always gives the same solutions without an
    eigenvalue test per iteration. The alias (q1+π, π−q2, −q3) is never
    observable: continuity from a correct seed is what excludes it.

    After frames without features (:meth:`mark_lost`, the image path when a marker leaves the frame) the last
    pose can be far from the new one and plain Gauss–Newton from it may land on the alias or on the front/back
    mirror minimum. The first frame after a gap therefore solves from several seeds (last pose, its
    constant-rate extrapolation over the gap, the weak-perspective solutions of the four sign choices) and keeps
    the low-residual solution nearest to the extrapolation (the package's rule; the chapter has no lost frames).
    """

    mode = 'exact'

    def __init__(self, camera, geometry, phi0, *, iterations=8, step_tol=1e-10, tip_margin=4.0):
        self.camera = camera
        self.geometry = geometry
        self.tip_margin = cv.number(tip_margin, 'tip_margin', lo=0.0, hi=1000.0, unit='px')
        self._phi3_grid = None
        self.iterations = cv.integer(iterations, 'iterations', lo=1, hi=1000)
        self.step_tol = cv.number(step_tol, 'step_tol', lo=0.0, lo_open=True)
        self._phi0 = _checked_pose(phi0, 'phi0')
        self._eye = np.eye(3)
        self._f = np.empty(4)
        self._j = np.empty((4, 3))
        self._calibration = calibrate(camera, geometry)
        self.reset()

    def reset(self, phi0=None):
        """Forget the previous frame; the next frame is seeded with ``phi0`` (default: the constructor's)."""
        if phi0 is not None:
            self._phi0 = _checked_pose(phi0, 'phi0')
        self._prev = self._phi0.copy()
        self._rate = np.zeros(3)
        self._first = True
        self._gap = 0          # frames since the last full solve: > 0 means the next full solve re-acquires
        self._since = 0        # frames since _prev was last updated (extrapolation horizon)
        self.residual = math.nan
        self.iterations_used = 0

    def mark_lost(self):
        """Record a frame without usable features; the next :meth:`reconstruct` re-acquires (see Notes)."""
        self._gap += 1
        self._since += 1

    def predicted(self):
        """Constant-rate extrapolation of the last estimate to the current frame, rad."""
        return self._prev + (self._since + 1) * self._rate

    def reconstruct_elbow(self, elbow):
        """φ (rad) from the elbow marker alone (the tip outside the frame), the package's extension.

        The elbow image depends on φ1, φ2 only: they are solved by Gauss–Newton from the extrapolated pose
        with a weak prior toward it (ρ = :data:`ELBOW_PRIOR` px/rad: negligible where the elbow image is
        well conditioned, σ ≈ 50–100 px/rad, but it keeps φ1 in place where cos φ2 ≈ 0 makes it unobservable
        from the elbow alone). φ3 continues at its last rate, decaying by :data:`ELBOW_RATE_DECAY` per frame
        (unknown while the tip is out of view; an undamped extrapolation overshoots); if that would put the
        tip well inside the image, where it would have been seen, φ3 moves to the nearest value that hides it
        (within ``tip_margin`` px of the border or behind the elbow). The frame still counts as lost: the next
        full frame re-acquires.

        Raises
        ------
        CommandError
            For an elbow position that is not 2 finite numbers; the state is untouched.
        """
        try:
            meas = np.asarray(elbow, dtype=float)
        except (TypeError, ValueError):
            raise CommandError(f'elbow must be 2 numbers (y, z) px, got {elbow!r}') from None
        if meas.shape != (2,) or not np.all(np.isfinite(meas)):
            raise CommandError(f'elbow must be 2 finite numbers (y, z) px, got {elbow!r}')
        if self._first:
            raise CommandError('the elbow alone cannot start the reconstruction: frame 0 needs both markers')
        self._rate[2] *= ELBOW_RATE_DECAY
        prior = self.predicted()
        phi = prior.copy()
        f, jac = self._f, self._j
        w2 = ELBOW_PRIOR ** 2
        for _ in range(self.iterations):
            self.camera.features_and_jacobian(phi, self.geometry, f, jac)
            j2 = jac[:2, :2]
            # Gauss–Newton on ‖e(φ1, φ2) − measured‖² + ρ²‖(φ1, φ2) − predicted‖² (ρ = ELBOW_PRIOR px/rad)
            lhs = j2.T @ j2 + w2 * self._eye[:2, :2]
            step = np.linalg.solve(lhs, j2.T @ (f[:2] - meas) + w2 * (phi[:2] - prior[:2]))
            phi[:2] -= step
            if np.max(np.abs(step)) < self.step_tol:
                break
        phi[2] = self._hidden_tip_phi3(phi, meas)
        phi = unwrapped(phi, self._prev)
        self._rate[:2] = (phi[:2] - self._prev[:2]) / (self._since + 1)
        self._prev = phi
        self._gap += 1
        self._since = 0
        self.residual = math.nan
        return phi.copy()

    def _hidden_tip_phi3(self, phi, elbow):
        """φ3 nearest to ``phi[2]`` for which the tip is not cleanly visible: outside the image shrunk by
        ``tip_margin`` px, or within ``tip_margin`` px of the elbow marker (hidden behind or merged with it).

        The tip was not seen, so a φ3 that puts it well inside the image contradicts the frame (the package's rule).
        """
        if self._phi3_grid is None:
            self._phi3_grid = np.linspace(-math.pi, math.pi, 721)
        cand = phi[2] + self._phi3_grid
        rows = np.empty((cand.size, 3))
        rows[:, 0], rows[:, 1], rows[:, 2] = phi[0], phi[1], cand
        tips = self.camera.project(feature_points(rows, self.geometry)[:, 1])
        p, m = self.camera.params, self.tip_margin
        u, v = p.u0 + tips[:, 0], p.v0 - tips[:, 1]
        inside = (u >= m) & (u <= p.width - 1 - m) & (v >= m) & (v <= p.height - 1 - m)
        near_elbow = np.hypot(tips[:, 0] - elbow[0], tips[:, 1] - elbow[1]) <= 2.0 * m
        allowed = ~inside | near_elbow
        if allowed[360] or not allowed.any():          # the prediction itself is consistent (grid offset 0)
            return phi[2]
        return float(cand[np.argmin(np.where(allowed, np.abs(self._phi3_grid), np.inf))])

    def _solve(self, meas, seed, iterations=None):
        phi = seed.copy()
        f, jac = self._f, self._j
        used = 0
        for used in range(1, (self.iterations if iterations is None else iterations) + 1):
            self.camera.features_and_jacobian(phi, self.geometry, f, jac)
            jtj = jac.T @ jac
            jtj += _DAMPING * np.trace(jtj) * self._eye
            step = np.linalg.solve(jtj, jac.T @ (f - meas))
            phi -= step
            if np.max(np.abs(step)) < self.step_tol:
                break
        self.camera.features_and_jacobian(phi, self.geometry, f, jac)
        res = float(np.sqrt(np.mean((f - meas) ** 2)))
        return phi, res, used

    def _reacquire(self, meas):
        """Multi-start solve after lost frames: seeds from the last pose, its constant-rate extrapolation and the
        four sign choices of the weak-perspective solution; keep the solutions whose residual is within
        max(0.1 px, the best residual) of the best, and take the one nearest to the extrapolated pose.

        Every seed gets three iterations first; only those then within 1 px of the best residual are iterated
        to convergence (a wrong basin is far off after three steps), which halves the cost of the frame."""
        predicted = self.predicted()
        seeds = [predicted] if not np.any(self._rate) else [self._prev, predicted]
        affine = AffineReconstruction(self._calibration, predicted)
        for signs in AffineReconstruction._SIGNS:
            seeds.append(affine.candidate(meas, signs, predicted))
        coarse = [self._solve(meas, s, iterations=3) for s in seeds]
        best = min(r for _, r, _ in coarse)
        results = [self._solve(meas, phi) for phi, r, _ in coarse if r <= best + 1.0]
        best_res = min(r for _, r, _ in results)
        accepted = [(unwrapped(phi, predicted), r, u) for phi, r, u in results if r <= best_res + max(0.1, best_res)]
        return min(accepted, key=lambda item: float(np.sum((item[0] - predicted) ** 2)))

    def reconstruct(self, features, q=None):
        """φ (rad) for measured features [y_E, z_E, y_T, z_T] (px); ``q`` is ignored.

        Raises
        ------
        CommandError
            For features that are not 4 finite numbers; the previous-frame state is untouched.
        """
        meas = _checked_features(features)
        if self._gap and not self._first:
            phi, res, used = self._reacquire(meas)
        else:
            phi, res, used = self._solve(meas, self._prev)
        if self._first:
            phi[0] -= _TWO_PI * math.ceil((phi[0] - math.pi) / _TWO_PI)   # into (−π, π]
            self._first = False
        else:
            phi = unwrapped(phi, self._prev)
            self._rate = (phi - self._prev) / (self._since + 1)
        self._gap = 0
        self._since = 0
        self.residual = res
        self.iterations_used = used
        self._prev = phi
        return phi.copy()


@dataclass(frozen=True)
class AffineCalibration:
    """What the ``affine`` mode knows from calibration (the chapter: base image and link image lengths, plus the
    package's calibration pose).

    Attributes
    ----------
    shoulder, base : numpy.ndarray, shape (2,)
        Image points (y, z) of the shoulder S and the base point B, px ((0, −9.2) and (0, −101.2)).
    L1, L2, L3 : float
        Image lengths of the base–shoulder segment and of links 2 and 3, px (92.0, 69.0, 69.0).
    """

    shoulder: np.ndarray
    base: np.ndarray
    L1: float
    L2: float
    L3: float


def calibrate(camera, geometry, pose=CALIBRATION_POSE):
    """Image the arm at the calibration pose (90°, 0, 0) and read off S, B, L1, L2, L3.

    Parameters
    ----------
    camera : PinholeCamera
        The real camera (calibration images the real scene, so a rolled camera gives rotated S and B).
    geometry : ArmGeometry
    pose : sequence of 3 floats
        Calibration pose, rad: the arm plane parallel to the image plane, links horizontal.
    """
    s_img, b_img = camera.project(np.stack([shoulder(geometry), base_point()]))
    e_img, t_img = camera.project(feature_points(pose, geometry))
    return AffineCalibration(shoulder=s_img, base=b_img, L1=float(np.linalg.norm(s_img - b_img)),
                             L2=float(np.linalg.norm(e_img - s_img)), L3=float(np.linalg.norm(t_img - e_img)))


class AffineReconstruction:
    """The chapter-like geometric reconstruction under weak perspective (mode ``affine``).

    With A = (e − s)/L2 and B = (t − e)/L3: sin φ2 = A_z, sin(φ2+φ3) = B_z, cos φ2 = σ2 √(1 − A_z²),
    cos(φ2+φ3) = σ3 √(1 − B_z²) and sin φ1 = (A_y cos φ2 + B_y cos(φ2+φ3)) / (cos²φ2 + cos²(φ2+φ3)) (least
    squares of A_y = cos φ2 sin φ1, B_y = cos(φ2+φ3) sin φ1), clipped to ±1. The signs σ2, σ3 minimise
    (image residual (px²) × 1e3 + ‖φ − φ_prev‖²): the mirror (φ1, φ2, φ3) ↔ (−φ1, π − φ2, −φ3) has the same
    residual and only continuity resolves it (Remark 4).

    Parameters
    ----------
    calibration : AffineCalibration
    phi0 : sequence of 3 floats
        Known initial pose, rad (the continuity reference of frame 0).
    """

    mode = 'affine'
    _SIGNS = ((1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0))

    def __init__(self, calibration, phi0):
        self.calibration = calibration
        self._phi0 = _checked_pose(phi0, 'phi0')
        self.reset()

    def reset(self, phi0=None):
        """Forget the previous frame; continuity restarts from ``phi0`` (default: the constructor's)."""
        if phi0 is not None:
            self._phi0 = _checked_pose(phi0, 'phi0')
        self._prev = self._phi0.copy()
        self.residual = math.nan

    def mark_lost(self):
        """Nothing to do: the next frame's signs are chosen by continuity with the last pose anyway."""

    def _candidate(self, f, signs, prev):
        """(φ unwrapped near ``prev``, squared image residual px²) for one sign choice (σ2, σ3)."""
        cal = self.calibration
        e, t = f[:2], f[2:]
        a = (e - cal.shoulder) / cal.L2
        b = (t - e) / cal.L3
        az = min(max(a[1], -1.0), 1.0)
        bz = min(max(b[1], -1.0), 1.0)
        c2 = signs[0] * math.sqrt(1.0 - az * az)
        c23 = signs[1] * math.sqrt(1.0 - bz * bz)
        den = c2 * c2 + c23 * c23
        s1 = (a[0] * c2 + b[0] * c23) / den if den > 1e-12 else math.sin(prev[0])
        s1 = min(max(s1, -1.0), 1.0)
        phi2 = math.atan2(az, c2)
        phi = unwrapped(np.array([math.asin(s1), phi2, math.atan2(bz, c23) - phi2]), prev)
        e_m = cal.shoulder + cal.L2 * np.array([c2 * s1, az])
        t_m = e_m + cal.L3 * np.array([c23 * s1, bz])
        return phi, float(np.sum((e_m - e) ** 2) + np.sum((t_m - t) ** 2))

    def candidate(self, features, signs, prev):
        """φ (rad) of one sign choice (σ2, σ3) ∈ {±1}², unwrapped near ``prev``; the state is not changed."""
        return self._candidate(_checked_features(features), signs, np.asarray(prev, dtype=float))[0]

    def reconstruct(self, features, q=None):
        """φ (rad) for measured features [y_E, z_E, y_T, z_T] (px); ``q`` is ignored.

        Raises
        ------
        CommandError
            For features that are not 4 finite numbers; the state is untouched.
        """
        f = _checked_features(features)
        prev = self._prev
        best, best_cost, best_res = None, math.inf, math.nan
        for signs in self._SIGNS:
            phi, res = self._candidate(f, signs, prev)
            cost = res * 1e3 + float(np.sum((phi - prev) ** 2))
            if cost < best_cost:
                best, best_cost, best_res = phi, cost, res
        self.residual = math.sqrt(best_res / 4.0)
        self._prev = best
        return best.copy()


def make_reconstruction(mode, camera, geometry, phi0):
    """The reconstruction object of ``mode`` ('ideal', 'exact' or 'affine').

    Parameters
    ----------
    mode : str
    camera : PinholeCamera
        For ``exact``: the camera model assumed by the reconstruction; for ``affine``: the camera used for the
        calibration image.
    geometry : ArmGeometry
    phi0 : sequence of 3 floats
        Known initial pose, rad.
    """
    mode = cv.choice(mode, 'measurement.mode', MODES)
    if mode == 'ideal':
        return IdealReconstruction()
    if mode == 'exact':
        return ExactReconstruction(camera, geometry, phi0)
    return AffineReconstruction(calibrate(camera, geometry), phi0)
