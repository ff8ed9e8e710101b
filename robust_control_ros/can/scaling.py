"""Conversion between the SI joint quantities of the topics and the integer units of a CiA 402 drive.

A drive counts position in encoder increments of the *motor* shaft (0x6064, 0x607A), velocity in its
velocity unit (0x606C, 0x60FF: increments per second or motor rpm), and torque in per mille of the motor
rated torque 0x6076 (0x6071, 0x6077; CiA 402-2 §6.6 "profile torque mode").  The topics carry the joint
angle (rad), rate (rad/s) and torque (N·m) after a gear of ratio N (motor revolutions per joint revolution):

    q = 2π n / (cpr N) + q_0,      q̇ = v · (2π / (cpr N))  or  v · 2π / (60 N),      τ = N τ_rated m / 1000

with n the position count, v the velocity value, m the torque value in ‰ and q_0 the joint angle at count 0.
The gear is taken as lossless (τ_joint = N τ_motor); an efficiency belongs in the controller's model.

Every conversion to the drive rounds to the nearest integer, so the round trip of a value within range is
exact to half a unit: that half unit is the quantisation the CAN path adds to a simulated loop.
"""
import math
from dataclasses import dataclass

from robust_control_ros import config_values as cv
from robust_control_ros.errors import CommandError, ConfigError

__all__ = ['VELOCITY_UNITS', 'INT32_MAX', 'INT16_MAX', 'DriveScaling']

#: Velocity units a drive may use for 0x606C / 0x60FF: encoder increments per second, or motor rpm.
VELOCITY_UNITS = ('counts_per_s', 'rpm')

#: Largest value of the INTEGER32 objects (position, velocity) and of the INTEGER16 torque objects.
INT32_MAX = 2 ** 31 - 1
INT16_MAX = 2 ** 15 - 1


@dataclass(frozen=True)
class DriveScaling:
    """Unit conversion of one drive (see the module docstring for the equations).

    Attributes
    ----------
    counts_per_rev : int
        Encoder increments per motor revolution (after quadrature), in [1, 2**24].
    gear_ratio : float
        Motor revolutions per joint revolution N, > 0 (1 for a direct drive).
    rated_torque : float
        Motor rated torque of object 0x6076, N·m; 0x6076 holds it in whole mN·m.
    velocity_unit : str
        One of :data:`VELOCITY_UNITS`.
    position_offset : float
        Joint angle q_0 at position count 0, rad.
    """

    counts_per_rev: int
    gear_ratio: float
    rated_torque: float
    velocity_unit: str = 'counts_per_s'
    position_offset: float = 0.0

    def __post_init__(self):
        for name, value in _checked_fields(self.__dict__, '').items():
            object.__setattr__(self, name, value)
        rad_per_count = 2.0 * math.pi / (self.counts_per_rev * self.gear_ratio)
        object.__setattr__(self, '_rad_per_count', rad_per_count)
        if self.velocity_unit == 'counts_per_s':
            rad_s_per_unit = rad_per_count
        else:
            rad_s_per_unit = 2.0 * math.pi / (60.0 * self.gear_ratio)
        object.__setattr__(self, '_rad_s_per_unit', rad_s_per_unit)
        object.__setattr__(self, '_nm_per_permille', self.gear_ratio * self.rated_torque / 1000.0)

    @classmethod
    def from_mapping(cls, mapping, where='scaling'):
        """Scaling from a mapping such as a parsed YAML section.

        Raises
        ------
        ConfigError
            Naming ``f'{where}.{key}'`` for a missing, unknown or out-of-range entry.
        """
        cv.section(mapping, where, required=('counts_per_rev', 'gear_ratio', 'rated_torque'),
                   optional=('velocity_unit', 'position_offset'))
        full = {'velocity_unit': 'counts_per_s', 'position_offset': 0.0, **mapping}
        return cls(**_checked_fields(full, where + '.'))

    # ------------------------------------------------------------------ resolutions
    @property
    def position_resolution(self):
        """Joint angle of one encoder increment, rad."""
        return self._rad_per_count

    @property
    def velocity_resolution(self):
        """Joint rate of one velocity unit, rad/s."""
        return self._rad_s_per_unit

    @property
    def torque_resolution(self):
        """Joint torque of one per mille of the rated motor torque, N·m."""
        return self._nm_per_permille

    @property
    def rated_torque_mnm(self):
        """The rated torque as object 0x6076 holds it, mN·m."""
        return int(round(self.rated_torque * 1000.0))

    # ------------------------------------------------------------------ SI -> drive
    def position_counts(self, q):
        """Position count n of the joint angle ``q`` (rad), nearest increment."""
        return _rounded((q - self.position_offset) / self._rad_per_count, 'position')

    def velocity_units(self, qd):
        """Velocity value of the joint rate ``qd`` (rad/s), nearest unit."""
        return _rounded(qd / self._rad_s_per_unit, 'velocity')

    def torque_units(self, tau):
        """Torque value in ‰ of the rated motor torque for the joint torque ``tau`` (N·m), nearest unit."""
        return _rounded(tau / self._nm_per_permille, 'torque')

    def motor_speed_rpm(self, qd):
        """Motor speed in rpm of the joint rate ``qd`` (rad/s), as object 0x6080 holds it (rounded up)."""
        return int(math.ceil(abs(qd) * self.gear_ratio * 60.0 / (2.0 * math.pi) - 1e-9))

    # ------------------------------------------------------------------ drive -> SI
    def position(self, counts):
        """Joint angle of the position count ``counts``, rad."""
        return counts * self._rad_per_count + self.position_offset

    def velocity(self, units):
        """Joint rate of the velocity value ``units``, rad/s."""
        return units * self._rad_s_per_unit

    def torque(self, units):
        """Joint torque of the torque value ``units`` (‰ of rated), N·m."""
        return units * self._nm_per_permille

    def rpm_velocity(self, rpm):
        """Joint rate of a motor speed in rpm, rad/s."""
        return rpm * 2.0 * math.pi / (60.0 * self.gear_ratio)


def _checked_fields(values, prefix):
    """The five fields of :class:`DriveScaling` parsed and range-checked, errors named ``prefix + name``."""
    rated = cv.number(values['rated_torque'], prefix + 'rated_torque', lo=1e-3, hi=1e4, unit='N m')
    if abs(rated * 1000.0 - round(rated * 1000.0)) > 1e-6:
        raise ConfigError(prefix + 'rated_torque',
                          f'must be a whole number of mN m (object 0x6076 holds mN m), got {rated:g} N m')
    return {
        'counts_per_rev': _integer(values['counts_per_rev'], prefix + 'counts_per_rev', lo=1, hi=2 ** 24),
        'gear_ratio': cv.number(values['gear_ratio'], prefix + 'gear_ratio', lo=1e-3, hi=1e4),
        'rated_torque': rated,
        'velocity_unit': cv.choice(values['velocity_unit'], prefix + 'velocity_unit', VELOCITY_UNITS),
        'position_offset': cv.number(values['position_offset'], prefix + 'position_offset', lo=-1e3, hi=1e3,
                                     unit='rad'),
    }


def _integer(value, field, lo, hi):
    """An integer that may be written as an arithmetic string ("4*1024")."""
    if isinstance(value, str):
        value = cv.number(value, field)
    return cv.integer(value, field, lo=lo, hi=hi)


def _rounded(x, what):
    if not math.isfinite(x):
        raise CommandError(f'{what} must be finite, got {x}')
    return int(math.floor(x + 0.5))
