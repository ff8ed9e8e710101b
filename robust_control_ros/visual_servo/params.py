"""Parameters of the visual-servo simulator and controller (law (15)–(18) and camera (8) of the
chapter, the plant numbers the package's own; the chapter gives none beyond Table 1): the reference plant
RP in V-units and its variants (payload, inertia scale, friction, gravity scale), the arm geometry, the
camera, the markers of the rendered image, and the gain presets.

The numbers live in ``config/visual_servo/params.yaml`` and ``config/visual_servo/gains.yaml``; this module
says what each means, in which unit, which range is accepted, and how the variants follow from them.
"""
import math
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros.errors import ConfigError
from robust_control_ros.resources import config_path

__all__ = ['ARM_RANGES', 'GEOMETRY_RANGES', 'CAMERA_RANGES', 'MARKER_RANGES', 'PSI_UNITS', 'FILTERS', 'N_BASE',
           'ArmParams', 'ArmGeometry', 'CameraParams', 'MarkerParams', 'SystemParams', 'load_system_params',
           'default_system_params', 'ControllerGains', 'gain_preset_names', 'load_gains']

#: Ranges of the V-unit plant parameters, ``name -> (lo, hi, unit, lo_open)``. π2, π3, π4 may be negative
#: for unusual mass distributions; positive definiteness of M is checked separately.
ARM_RANGES = {
    'pi1': (0.0, 10.0, 'V s^2/rad', True),
    'pi2': (-10.0, 10.0, 'V s^2/rad', False),
    'pi3': (-10.0, 10.0, 'V s^2/rad', False),
    'pi4': (-10.0, 10.0, 'V s^2/rad', False),
    'pi5': (0.0, 10.0, 'V s^2/rad', True),
    'pi6': (0.0, 10.0, 'V s^2/rad', True),
    'pi7': (-100.0, 100.0, 'V', False),
    'pi8': (-100.0, 100.0, 'V', False),
    'Jr1': (0.0, 10.0, 'V s^2/rad', False),
    'Jr2': (0.0, 10.0, 'V s^2/rad', False),
    'Jr3': (0.0, 10.0, 'V s^2/rad', False),
    'b1': (0.0, 100.0, 'V s/rad', False),
    'b2': (0.0, 100.0, 'V s/rad', False),
    'b3': (0.0, 100.0, 'V s/rad', False),
}
GEOMETRY_RANGES = {
    'd1': (0.0, 10.0, 'm', False),
    'l2': (0.0, 10.0, 'm', True),
    'l3': (0.0, 10.0, 'm', True),
    'K_u': (0.0, 1000.0, 'N m/V', True),
    'g0': (0.0, 100.0, 'm/s^2', False),
}
CAMERA_RANGES = {
    'focal_length': (0.0, 1.0, 'm', True),
    'kappa0': (0.0, 1.0e6, 'px/m', True),
    'D': (0.0, 100.0, 'm', True),
    'Y0': (-100.0, 100.0, 'm', False),
    'Z0': (-100.0, 100.0, 'm', False),
    'theta': (-math.pi, math.pi, 'rad', False),
    'width': (8, 100000, 'px', False),
    'height': (8, 100000, 'px', False),
    'u0': (0, 100000, 'px', False),
    'v0': (0, 100000, 'px', False),
    'frame_rate': (0.1, 10000.0, 'frames/s', True),
}
MARKER_RANGES = {
    'elbow_radius': (0.0, 1.0, 'm', True),
    'tip_radius': (0.0, 1.0, 'm', True),
    'background': (0, 255, 'grey level', False),
    'foreground': (0, 255, 'grey level', False),
    'threshold': (0, 255, 'grey level', False),
    'supersample': (1, 32, '', False),
    'min_area': (0, 10000, 'px', False),
    'max_elongation': (1.0, 100.0, '', False),
    'min_area_ratio': (1.0, 100.0, '', False),
}
PSI_UNITS = ('rad', 'deg')
FILTERS = ('zoh', 'euler')
#: Number of base parameters π, then Jr (3) and b (3): layout of :meth:`ArmParams.vector`.
N_BASE = 8


def _vector(value, field, n=3, **limits):
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != n:
        raise ConfigError(field, f'must be a list of {n} numbers, got {value!r}')
    return tuple(cv.number(v, f'{field}[{i}]', **limits) for i, v in enumerate(value))


# --------------------------------------------------------------------------------------------- arm
@dataclass(frozen=True)
class ArmParams:
    """Dynamic parameters of the arm in V-units (base-parameter form of the RRR arm (1); the
    package's reference plant RP, whose gravity coefficients are Table 1's a_φ4 and a_φ5).

    Attributes
    ----------
    pi : tuple of 8 floats
        Base parameters π1…π6 (V·s²/rad) and the gravity amplitudes π7, π8 (V, g0 included).
    Jr : tuple of 3 floats
        Reflected rotor inertias, V·s²/rad (added to the diagonal of M).
    b : tuple of 3 floats
        Viscous friction, V·s/rad (not in the chapter's model; the package's default, which
        Theorem 1 tolerates: it only adds −q̇ᵀBq̇ to V̇).

    Notes
    -----
    The form requires M12 = M13 = 0: link principal axes aligned with (long axis, joint axis, third axis)
    and centres of mass on the link axes. Construction checks that M(q) is positive definite
    over a grid of (q2, q3) (M does not depend on q1), so a variant can never build a non-physical plant.
    """

    pi: tuple
    Jr: tuple
    b: tuple

    def __post_init__(self):
        pi = _vector(self.pi, 'arm.pi', n=N_BASE)
        jr = _vector(self.Jr, 'arm.Jr', lo=0.0)
        b = _vector(self.b, 'arm.b', lo=0.0)
        object.__setattr__(self, 'pi', pi)
        object.__setattr__(self, 'Jr', jr)
        object.__setattr__(self, 'b', b)
        lo = self.inertia_bounds(n=73)[0]
        if not lo > 0.0:
            raise ConfigError('arm', f'M(q) is not positive definite (smallest eigenvalue {lo:.3g} V s^2/rad); '
                                     f'check pi1..pi6 and Jr')

    @classmethod
    def from_mapping(cls, mapping, where='arm'):
        """Build from ``{pi1..pi8, Jr1..Jr3, b1..b3}`` (numbers or arithmetic strings).

        Raises
        ------
        ConfigError
            Naming ``f'{where}.{name}'`` for a missing/unknown key or a value outside :data:`ARM_RANGES`.
        """
        cv.section(mapping, where, required=tuple(ARM_RANGES))
        v = cv.checked_table(mapping, ARM_RANGES, where)
        return cls(pi=tuple(v[f'pi{i}'] for i in range(1, 9)), Jr=tuple(v[f'Jr{i}'] for i in range(1, 4)),
                   b=tuple(v[f'b{i}'] for i in range(1, 4)))

    def vector(self):
        """``[π1…π8, Jr1…Jr3, b1…b3]`` as the float64 array the integrator reads."""
        return np.array(self.pi + self.Jr + self.b, dtype=float)

    def inertia_bounds(self, n=181):
        """(m̲, m̄): extreme eigenvalues of M(q) over an n×n grid of (q2, q3) (Property 1), V·s²/rad."""
        p1, p2, p3, p4, p5, p6 = self.pi[:6]
        q2, q3 = np.meshgrid(np.linspace(-math.pi, math.pi, n), np.linspace(-math.pi, math.pi, n))
        c2, c3, c23 = np.cos(q2), np.cos(q3), np.cos(q2 + q3)
        m11 = p1 + p2 * c2 ** 2 + p3 * c23 ** 2 + 2 * p4 * c2 * c23 + self.Jr[0]
        m22 = p5 + 2 * p4 * c3 + self.Jr[1]
        m23 = p6 + p4 * c3
        m33 = p6 + self.Jr[2]
        mean, half = 0.5 * (m22 + m33), np.sqrt(0.25 * (m22 - m33) ** 2 + m23 ** 2)
        lo = np.minimum(m11, mean - half)
        hi = np.maximum(m11, mean + half)
        return float(lo.min()), float(hi.max())

    # variants of RP used by the scenarios -------------------------------------------------------------
    def with_payload(self, m_p, geometry):
        """The plant with a point mass ``m_p`` (kg) at the tip T (payload, scenarios S5a/S5b).

        Δπ = m_p/K_u · [0, l2², l3², l2 l3, l2²+l3², l3², g0 l2, g0 l3]; 0.05 kg adds 0.03656 V to π7 and π8.
        """
        m_p = cv.number(m_p, 'payload', lo=0.0, hi=100.0, unit='kg')
        l2, l3, g0 = geometry.l2, geometry.l3, geometry.g0
        d = m_p / geometry.K_u * np.array([0.0, l2 ** 2, l3 ** 2, l2 * l3, l2 ** 2 + l3 ** 2, l3 ** 2, g0 * l2,
                                           g0 * l3])
        return replace(self, pi=tuple(np.asarray(self.pi) + d))

    def with_link_scale(self, s2, s3):
        """The plant of an arm whose links 2 and 3 are ``s2`` and ``s3`` times their nominal length.

        The package's model of a link length error: each link keeps its mass and its mass distribution is
        stretched along the link (centre of mass at the same fraction of the length, inertias about axes across
        the link scaling with the square of the length). With π2 = m2 lc2² + m3 l2² + …, π3, π6 = m3 lc3² + I3,
        π4 = m3 l2 lc3, π5 − π6 = m2 lc2² + I2 + m3 l2², π7 ∝ m2 lc2 + m3 l2 and π8 ∝ m3 lc3 (the standard base
        parameters of this arm, chapter eq. (1)) that gives

        π2·s2², π3·s3², π4·s2·s3, π5 → s2²(π5 − π6) + s3² π6, π6·s3², π7·s2, π8·s3;

        π1 (the base link and the links' thickness about the vertical axis), Jr and b are unchanged. A tip payload
        is added afterwards with the true lengths (:meth:`with_payload` with :meth:`ArmGeometry.scaled`).

        Parameters
        ----------
        s2, s3 : float
            Length ratios true/nominal of link 2 and link 3 (1: the nominal arm, returned unchanged).
        """
        s2 = cv.number(s2, 'link_scale_l2', lo=0.0, lo_open=True, hi=100.0)
        s3 = cv.number(s3, 'link_scale_l3', lo=0.0, lo_open=True, hi=100.0)
        if s2 == 1.0 and s3 == 1.0:
            return self
        p1, p2, p3, p4, p5, p6, p7, p8 = self.pi
        pi = (p1, s2 * s2 * p2, s3 * s3 * p3, s2 * s3 * p4, s2 * s2 * (p5 - p6) + s3 * s3 * p6, s3 * s3 * p6,
              s2 * p7, s3 * p8)
        return replace(self, pi=pi)

    def with_inertia_scale(self, scale):
        """π1…π6 and Jr multiplied by ``scale`` (scenario S6: 0.5 and 2); gravity and friction unchanged."""
        s = cv.number(scale, 'inertia_scale', lo=0.0, hi=1000.0, lo_open=True)
        return replace(self, pi=tuple(s * x for x in self.pi[:6]) + self.pi[6:], Jr=tuple(s * x for x in self.Jr))

    def with_gravity_scale(self, scale):
        """π7, π8 multiplied by ``scale`` (scenario N1: 9.81, the literal reading of the chapter's g)."""
        s = cv.number(scale, 'gravity_scale', lo=0.0, hi=1000.0)
        return replace(self, pi=self.pi[:6] + (s * self.pi[6], s * self.pi[7]))

    def with_friction(self, b):
        """Viscous friction replaced by ``b`` (a number for all joints or a list of 3), V·s/rad (S2: 0)."""
        if isinstance(b, (list, tuple, np.ndarray)):
            b = _vector(b, 'friction', lo=0.0, hi=100.0)
        else:
            b = (cv.number(b, 'friction', lo=0.0, hi=100.0, unit='V s/rad'),) * 3
        return replace(self, b=b)


@dataclass(frozen=True)
class ArmGeometry:
    """Link geometry and payload constants (the package's numbers; the chapter gives no link data).

    Attributes
    ----------
    d1, l2, l3 : float
        Shoulder height above the base point, link-2 and link-3 lengths, m.
    K_u : float
        Actuator gain, N·m/V (only to convert a payload in kg into V-units).
    g0 : float
        Gravity, m/s².
    """

    d1: float
    l2: float
    l3: float
    K_u: float = 2.0124
    g0: float = 9.81

    def __post_init__(self):
        for name, value in cv.checked_table({f.name: getattr(self, f.name) for f in fields(self)},
                                            GEOMETRY_RANGES, 'geometry').items():
            object.__setattr__(self, name, value)

    def scaled(self, s2, s3):
        """The same arm with link 2 and link 3 ``s2`` and ``s3`` times as long (the true arm of a link length
        error, :meth:`ArmParams.with_link_scale`); itself when both are 1."""
        if s2 == 1.0 and s3 == 1.0:
            return self
        return replace(self, l2=self.l2 * s2, l3=self.l3 * s3)


# ------------------------------------------------------------------------------------------ camera
@dataclass(frozen=True)
class CameraParams:
    """Pinhole camera of eq. (8) of the chapter, with the package's pose and reading of α.

    Attributes
    ----------
    focal_length : float
        λ, m (chapter: 0.9091 cm).
    kappa0 : float
        Net scale of the robot plane in the image, px/m (the chapter's 4.6 px/cm, read as the net robot-plane
        scale: as a sensor scale it would make a 15 cm link about 0.3 px long).
    D, Y0, Z0 : float
        Lens centre at robot coordinates (D, Y0, Z0), m.
    theta : float
        Roll about the optical axis, rad (R(θ) counter-clockwise positive, the standard matrix printed
        in (8)).
    width, height : int
        Image size, px.
    u0, v0 : int
        Pixel (column, row) of the principal point; it lies on a pixel centre (the package's grid convention;
        quantised results depend on it).
    frame_rate : float
        Frames per second (the chapter's 50).
    """

    focal_length: float
    kappa0: float
    D: float
    Y0: float
    Z0: float
    theta: float
    width: int
    height: int
    u0: int
    v0: int
    frame_rate: float = 50.0

    def __post_init__(self):
        values = cv.checked_table({f.name: getattr(self, f.name) for f in fields(self)}, CAMERA_RANGES, 'camera',
                                  integers=('width', 'height', 'u0', 'v0'))
        for name, value in values.items():
            object.__setattr__(self, name, value)
        if not (self.u0 < self.width and self.v0 < self.height):
            raise ConfigError('camera.u0', f'principal point ({self.u0}, {self.v0}) must lie in the '
                                           f'{self.width}x{self.height} image')

    @property
    def alpha(self):
        """Sensor scale α = κ0 (λ + D)/λ, px/m (1016.59 px/cm for the default camera)."""
        return self.kappa0 * (self.focal_length + self.D) / self.focal_length

    def rolled(self, theta):
        """The same camera rolled by ``theta`` rad about its optical axis (scenario S11)."""
        return replace(self, theta=cv.number(theta, 'camera.theta', lo=-math.pi, hi=math.pi, unit='rad'))


@dataclass(frozen=True)
class MarkerParams:
    """The two markers and the thresholding camera image (our choices; the chapter only says it thresholds
    the image and takes blob centroids).

    Attributes
    ----------
    elbow_radius, tip_radius : float
        Marker disc radii, m; imaged radius = radius · α λ/(λ − X3) px. Different sizes let the tracker
        tell the markers apart by area.
    background, foreground : int
        Grey levels of the plain background and of a marker (mono8).
    threshold : int
        Grey level above which a pixel belongs to a blob.
    supersample : int
        Sub-samples per pixel side for the anti-aliased edges.
    min_area : float
        Blobs of fewer pixels are treated as sensor specks and ignored, px.
    max_elongation : float
        A blob whose covariance eigenvalue ratio λmax/λmin exceeds this is not one disc: two merged markers
        (a disc gives 1; elbow and tip markers touching give about 2.7).
    min_area_ratio : float
        Elbow/tip area ratio below which the two blobs cannot be told apart.
    """

    elbow_radius: float = 0.009
    tip_radius: float = 0.0045
    background: int = 16
    foreground: int = 240
    threshold: int = 128
    supersample: int = 4
    min_area: float = 3.0
    max_elongation: float = 1.3
    min_area_ratio: float = 1.6

    def __post_init__(self):
        values = cv.checked_table({f.name: getattr(self, f.name) for f in fields(self)}, MARKER_RANGES, 'markers',
                                  integers=('background', 'foreground', 'threshold', 'supersample'))
        for name, value in values.items():
            object.__setattr__(self, name, value)
        if not self.background < self.threshold < self.foreground:
            raise ConfigError('markers.threshold', f'must lie between background {self.background} and '
                                                   f'foreground {self.foreground}, got {self.threshold}')


@dataclass(frozen=True)
class SystemParams:
    """Everything of ``config/visual_servo/params.yaml``: plant, geometry, camera, markers."""

    arm: ArmParams
    geometry: ArmGeometry
    camera: CameraParams
    markers: MarkerParams


def load_system_params(path=None):
    """Read a parameter file shaped like ``config/visual_servo/params.yaml``.

    Parameters
    ----------
    path : str or pathlib.Path, optional
        Default: the package's ``config/visual_servo/params.yaml``.

    Returns
    -------
    SystemParams

    Raises
    ------
    ConfigError
        Naming the offending field (e.g. ``params.yaml.camera.D``) for a missing file, invalid YAML, a
        missing/unknown key or an out-of-range value.
    """
    path = config_path('visual_servo', 'params.yaml') if path is None else Path(path)
    where = path.name
    raw = cv.read_yaml_file(path, where)
    cv.section(raw, where, required=('arm', 'geometry', 'camera', 'markers'))
    arm = ArmParams.from_mapping(raw['arm'], f'{where}.arm')
    geo = cv.section(raw['geometry'], f'{where}.geometry', required=tuple(GEOMETRY_RANGES))
    geometry = ArmGeometry(**cv.checked_table(geo, GEOMETRY_RANGES, f'{where}.geometry'))
    cam = cv.section(raw['camera'], f'{where}.camera', required=tuple(CAMERA_RANGES))
    camera = CameraParams(**cv.checked_table(cam, CAMERA_RANGES, f'{where}.camera',
                                             integers=('width', 'height', 'u0', 'v0')))
    mk = cv.section(raw['markers'], f'{where}.markers', required=tuple(MARKER_RANGES))
    markers = MarkerParams(**cv.checked_table(mk, MARKER_RANGES, f'{where}.markers',
                                              integers=('background', 'foreground', 'threshold', 'supersample')))
    return SystemParams(arm=arm, geometry=geometry, camera=camera, markers=markers)


def default_system_params():
    """The reference plant RP, geometry, camera and markers of ``config/visual_servo/params.yaml``."""
    return load_system_params()


# ------------------------------------------------------------------------------------------- gains
@dataclass(frozen=True)
class ControllerGains:
    """Gains of law (15) and filter (18) (the chapter's values of Sec. 4 by default).

    Attributes
    ----------
    k1, k2 : tuple of 3 floats
        ψ1 amplitude (V) and shape (rad, or deg when ``psi_unit='deg'``): ψ1j(x) = (2k1_j/π) atan(x/k2_j).
    k1_z, k2_z : tuple of 3 floats or None
        The same for ψ2 on the filter output z; None (default) means k1, k2 (the chapter gives one set,
        Remark 5).
        Read them through :attr:`psi2_k1`, :attr:`psi2_k2`.
    alpha : float
        Filter pole α of (18), 1/s.
    a4, a5 : float
        Gravity parameters of ĝ_φ (Table 1 a_φ4, a_φ5), V (ĝ_φ takes g_bar·a4, g_bar·a5).
    g_bar : float
        Factor multiplying a4, a5 in ĝ_φ: 1 (default: a4, a5 already gravity amplitudes in V;
        with 9.81 the chapter's gains violate (17) everywhere) or 9.81 (the literal reading, N1).
    psi_unit : {'rad', 'deg'}
        Unit in which φ̃ and z enter the sigmoids (rad, the unit of φ; 'deg' only reproduces N2, which does not
        converge at 50 Hz).
    filter : {'zoh', 'euler'}
        Discretisation of (18) at the frame period (exact ZOH or forward Euler).
    name, description : str
    """

    k1: tuple
    k2: tuple
    alpha: float
    a4: float
    a5: float
    k1_z: tuple = None
    k2_z: tuple = None
    g_bar: float = 1.0
    psi_unit: str = 'rad'
    filter: str = 'zoh'
    name: str = ''
    description: str = ''

    def __post_init__(self):
        positive = dict(lo=0.0, lo_open=True, hi=1.0e4)
        object.__setattr__(self, 'k1', _vector(self.k1, 'gains.k1', **positive))
        object.__setattr__(self, 'k2', _vector(self.k2, 'gains.k2', **positive))
        if self.k1_z is not None:
            object.__setattr__(self, 'k1_z', _vector(self.k1_z, 'gains.k1_z', **positive))
        if self.k2_z is not None:
            object.__setattr__(self, 'k2_z', _vector(self.k2_z, 'gains.k2_z', **positive))
        object.__setattr__(self, 'alpha', cv.number(self.alpha, 'gains.alpha', lo=0.0, lo_open=True, hi=1.0e4,
                                                    unit='1/s'))
        object.__setattr__(self, 'a4', cv.number(self.a4, 'gains.a4', lo=-100.0, hi=100.0, unit='V'))
        object.__setattr__(self, 'a5', cv.number(self.a5, 'gains.a5', lo=-100.0, hi=100.0, unit='V'))
        object.__setattr__(self, 'g_bar', cv.number(self.g_bar, 'gains.g_bar', lo=0.0, hi=100.0))
        cv.choice(self.psi_unit, 'gains.psi_unit', PSI_UNITS)
        cv.choice(self.filter, 'gains.filter', FILTERS)

    @property
    def psi2_k1(self):
        """ψ2 amplitudes, V: ``k1_z`` if given, else ``k1``."""
        return self.k1 if self.k1_z is None else self.k1_z

    @property
    def psi2_k2(self):
        """ψ2 shapes: ``k2_z`` if given, else ``k2``."""
        return self.k2 if self.k2_z is None else self.k2_z

    def overridden(self, mapping, where='controller'):
        """A copy with the entries of ``mapping`` (any field but name) replaced, checked as on construction."""
        allowed = [f.name for f in fields(self) if f.name not in ('name', 'description')]
        cv.section(mapping, where, optional=allowed)
        try:
            return replace(self, **mapping)
        except ConfigError as exc:
            raise ConfigError(f'{where}.{exc.field.split(".", 1)[-1]}', exc.reason) from None


def _gain_file(path):
    path = config_path('visual_servo', 'gains.yaml') if path is None else Path(path)
    raw = cv.read_yaml_file(path, path.name, section='presets')
    return cv.section(raw, 'presets', optional=raw.keys() if isinstance(raw, dict) else ())


def gain_preset_names(path=None):
    """Names of the presets in ``config/visual_servo/gains.yaml`` (or ``path``), in file order."""
    return list(_gain_file(path))


def load_gains(name='chapter', path=None):
    """One named gain preset (``'chapter'``: Sec. 4 of the chapter, k1 (7.65, 2.25, 1.75), k2 (4.35, 1.98, 1.15),
    α = 5).

    Raises
    ------
    ConfigError
        Naming ``preset`` for an unknown name, or ``presets.<name>.<field>`` for a bad entry.
    """
    presets = _gain_file(path)
    if name not in presets:
        raise ConfigError('preset', f'must be one of {", ".join(presets)}; got {name!r}')
    where = f'presets.{name}'
    m = cv.section(presets[name], where, required=('k1', 'k2', 'alpha', 'a4', 'a5'),
                   optional=('description', 'k1_z', 'k2_z', 'g_bar', 'psi_unit', 'filter'))
    try:
        return ControllerGains(name=name, description=str(m.get('description', '')),
                               **{k: v for k, v in m.items() if k != 'description'})
    except ConfigError as exc:
        raise ConfigError(f'{where}.{exc.field.split(".", 1)[-1]}', exc.reason) from None
