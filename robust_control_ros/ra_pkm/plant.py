"""Plant simulator of the RA-PKM (the package's design; the chapter has none): state (x, ẋ) of the end-effector,
classical RK4 with the torque held over the step (ZOH), and the measurement model (encoder offsets, quantisation).

The state in EE coordinates is exact and cannot drift off the loop constraints; the joints are rebuilt by
IK with the *plant's* parameters and working mode, which may differ from the controller's model (moved base
joints: a geometric imperfection, scenario S10).
"""
import math

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.ra_pkm import dynamics as dyn
from robust_control_ros.ra_pkm import kinematics as kin
from robust_control_ros.ra_pkm.jit import kernel
from robust_control_ros.ra_pkm.params import MechanismParams

__all__ = ['MIN_LIMB_SINE', 'PlantLeftWorkspace', 'rk4_step', 'joint_state_into', 'STEP_OK', 'STEP_BAD_COMMAND',
           'STEP_LEFT_WORKSPACE', 'plant_step', 'measure_into', 'RaPkmPlant']

#: The plant stops (raises :class:`PlantLeftWorkspace`) when some |sin q^{i+3}| falls below this.
MIN_LIMB_SINE = 1e-6


class PlantLeftWorkspace(RuntimeError):
    """The simulated end-effector left the reachable set, reached a limb singularity or became non-finite.

    Attributes
    ----------
    t : float
        Time at the start of the failed step, s.
    state : numpy.ndarray
        [x, y, ẋ, ẏ] before that step (the plant keeps it).
    """

    def __init__(self, t, state):
        self.t = t
        self.state = np.array(state, dtype=float)
        super().__init__(f'RA-PKM plant left its workspace in the step from t = {t:.6g} s '
                         f'(state before: x = {self.state[:2]}, xd = {self.state[2:]})')


@kernel
def rk4_step(p, s, c, h, n_sub):
    """Advance ``s`` = [x, y, ẋ, ẏ] in place by ``n_sub`` RK4 steps of ``h`` s with the torques ``c`` held.

    Returns
    -------
    bool
        False if some stage left the workspace (``s`` is then left unchanged).
    """
    y = s.copy()
    xa = np.empty(2)
    va = np.empty(2)
    for _ in range(n_sub):
        xa[0] = y[0]
        xa[1] = y[1]
        va[0] = y[2]
        va[1] = y[3]
        ok, a1x, a1y = dyn.ee_acceleration(p, xa, va, c)
        if not ok:
            return False
        v1x = y[2]
        v1y = y[3]
        xa[0] = y[0] + 0.5 * h * v1x
        xa[1] = y[1] + 0.5 * h * v1y
        va[0] = y[2] + 0.5 * h * a1x
        va[1] = y[3] + 0.5 * h * a1y
        v2x = va[0]
        v2y = va[1]
        ok, a2x, a2y = dyn.ee_acceleration(p, xa, va, c)
        if not ok:
            return False
        xa[0] = y[0] + 0.5 * h * v2x
        xa[1] = y[1] + 0.5 * h * v2y
        va[0] = y[2] + 0.5 * h * a2x
        va[1] = y[3] + 0.5 * h * a2y
        v3x = va[0]
        v3y = va[1]
        ok, a3x, a3y = dyn.ee_acceleration(p, xa, va, c)
        if not ok:
            return False
        xa[0] = y[0] + h * v3x
        xa[1] = y[1] + h * v3y
        va[0] = y[2] + h * a3x
        va[1] = y[3] + h * a3y
        v4x = va[0]
        v4y = va[1]
        ok, a4x, a4y = dyn.ee_acceleration(p, xa, va, c)
        if not ok:
            return False
        y[0] += h / 6.0 * (v1x + 2.0 * v2x + 2.0 * v3x + v4x)
        y[1] += h / 6.0 * (v1y + 2.0 * v2y + 2.0 * v3y + v4y)
        y[2] += h / 6.0 * (a1x + 2.0 * a2x + 2.0 * a3x + a4x)
        y[3] += h / 6.0 * (a1y + 2.0 * a2y + 2.0 * a3y + a4y)
    for a in range(4):
        s[a] = y[a]
    return True


@kernel
def joint_state_into(p, s, q, qd):
    """Fill the joint angles ``q`` (6) and rates ``qd`` (6) of the EE state ``s``; returns min |s_i| (−1 if
    out of reach)."""
    xa = np.empty(2)
    xa[0] = s[0]
    xa[1] = s[1]
    if not kin.inverse_kinematics_into(p, xa, q):
        return -1.0
    F = np.empty((6, 2))
    A = np.empty((3, 2))
    s_min = kin.ee_maps_into(p, q, F, A)
    for a in range(6):
        qd[a] = F[a, 0] * s[2] + F[a, 1] * s[3]
    return s_min


#: Status codes of :func:`plant_step`.
STEP_OK = 0
STEP_BAD_COMMAND = 1
STEP_LEFT_WORKSPACE = 2


@kernel
def plant_step(p, s, c, dt, n_sub, q, qd):
    """Check the torques, integrate ``s`` over ``dt`` (:func:`rk4_step`) and rebuild ``q``, ``qd``.

    Returns
    -------
    int
        :data:`STEP_OK`; :data:`STEP_BAD_COMMAND` (``c`` not finite) or :data:`STEP_LEFT_WORKSPACE`, and then
        ``s``, ``q``, ``qd`` are unchanged.
    """
    for i in range(3):
        if not math.isfinite(c[i]):
            return STEP_BAD_COMMAND
    y = s.copy()
    if not rk4_step(p, y, c, dt / n_sub, n_sub):
        return STEP_LEFT_WORKSPACE
    qn = np.empty(6)
    qdn = np.empty(6)
    if not joint_state_into(p, y, qn, qdn) >= MIN_LIMB_SINE:
        return STEP_LEFT_WORKSPACE
    for a in range(4):
        s[a] = y[a]
    for a in range(6):
        q[a] = qn[a]
        qd[a] = qdn[a]
    return STEP_OK


@kernel
def measure_into(q, qd, offset, quantization, out):
    """Fill ``out`` (6) with [q̃_a, q̃̇_a]: q̃_a = wrap(quantised(q_a + Δq_a)), q̃̇_a = q̇_a."""
    for i in range(3):
        v = q[i] + offset[i]
        if quantization > 0.0:
            v = quantization * math.floor(v / quantization + 0.5)   # nearest count
        out[i] = kin.wrap_angle(v)
        out[3 + i] = qd[i]


_COMPILED = []


def _compile_once(p, s, q, qd):
    """Run the compiled kernels once per process on copies, so that the first real step is not the one that
    pays numba's compilation (seconds on a fresh checkout): a simulated drive behind a CAN bus or a plant in a
    lock-step loop would otherwise miss its first deadlines."""
    if _COMPILED:
        return
    plant_step(p, s.copy(), np.zeros(3), 1e-3, 1, q.copy(), qd.copy())
    measure_into(q.copy(), qd.copy(), np.zeros(3), 0.0, np.empty(6))
    _COMPILED.append(True)


class RaPkmPlant:
    """The "true" mechanism of the scenarios.

    Parameters
    ----------
    params : MechanismParams
        Plant parameters (e.g. ``model.with_base_offsets(...)`` for a geometric imperfection).
    x0 : sequence of 2 floats
        Initial EE position, m (at rest unless ``xd0``).
    xd0 : sequence of 2 floats, optional
        Initial EE velocity, m/s.
    n_sub : int
        RK4 steps per :meth:`step` (1: classical RK4 with step Ts, the default).
    offset : sequence of 3 floats
        Constant encoder offsets Δq_a added to the true actuator angles, rad (chapter Sec. 3.1).
    quantization : float
        Encoder step Δ_res (0: ideal), rad; q̃_a ← Δ_res round(q̃_a/Δ_res) (chapter Sec. 3.1).
    t0 : float
        Initial time, s.

    Raises
    ------
    ConfigError
        For a bad argument (naming it), or an initial state out of reach.
    """

    def __init__(self, params, x0, xd0=(0.0, 0.0), *, n_sub=1, offset=(0.0, 0.0, 0.0), quantization=0.0, t0=0.0):
        if not isinstance(params, MechanismParams):
            raise ConfigError('params', f'must be a MechanismParams, got {type(params).__name__}')
        self.params = params
        self._p = params.vector()
        self.n_sub = cv.integer(n_sub, 'n_sub', lo=1, hi=1000)
        off = np.asarray(offset, dtype=float).ravel()
        if off.shape != (3,) or not np.all(np.isfinite(off)) or np.max(np.abs(off)) > 0.5:
            raise ConfigError('offset', f'must be three finite encoder offsets within ±0.5 rad, got {offset!r}')
        self.offset = off
        self.quantization = cv.number(quantization, 'quantization', lo=0.0, hi=0.1, unit='rad')
        self._q = np.empty(6)
        self._qd = np.empty(6)
        self.reset(x0, xd0, t0)
        _compile_once(self._p, self._s, self._q, self._qd)

    def reset(self, x0, xd0=(0.0, 0.0), t0=0.0):
        """Put the end-effector at ``x0`` (m) with velocity ``xd0`` (m/s) at time ``t0`` (s)."""
        s = np.concatenate((np.asarray(x0, dtype=float).ravel(), np.asarray(xd0, dtype=float).ravel()))
        if s.shape != (4,) or not np.all(np.isfinite(s)):
            raise ConfigError('x0', f'must be [x, y] and [xd, yd], finite, got {x0!r}, {xd0!r}')
        if joint_state_into(self._p, s, self._q, self._qd) < MIN_LIMB_SINE:
            raise ConfigError('x0', f'{list(s[:2])} is out of the workspace of this mechanism')
        self._s = s
        self._t = cv.number(t0, 't0', unit='s')

    @property
    def t(self):
        """Current time, s."""
        return self._t

    @property
    def state(self):
        """Copy of [x, y, ẋ, ẏ] (m, m/s)."""
        return self._s.copy()

    @property
    def q(self):
        """Copy of the true joint angles (6), rad."""
        return self._q.copy()

    @property
    def qd(self):
        """Copy of the true joint rates (6), rad/s."""
        return self._qd.copy()

    def step(self, c, dt):
        """Hold the torques ``c`` (3, N·m) over [t, t + dt) and integrate.

        Raises
        ------
        CommandError
            For a torque vector that is not 3 finite numbers or a non-positive dt; the state is not touched.
        PlantLeftWorkspace
            When a RK4 stage leaves the workspace or meets a limb singularity; the state is not touched.
        """
        if not (isinstance(c, np.ndarray) and c.dtype == np.float64 and c.shape == (3,)):
            try:
                c = np.ascontiguousarray(c, dtype=float).reshape(-1)
            except (TypeError, ValueError):
                raise CommandError(f'torque command must be 3 numbers, got {c!r}') from None
            if c.size != 3:
                raise CommandError(f'torque command must be 3 numbers, got {c.size}')
        dt = float(dt)
        if not (dt > 0.0 and math.isfinite(dt)):
            raise CommandError(f'step length must be a positive finite number of seconds, got {dt}')
        status = plant_step(self._p, self._s, c, dt, self.n_sub, self._q, self._qd)
        if status == STEP_BAD_COMMAND:
            raise CommandError(f'torque command must be finite, got {c}')
        if status != STEP_OK:
            raise PlantLeftWorkspace(self._t, self._s)
        self._t += dt
        return self._s.copy()

    def measure(self):
        """Encoder readings [q̃_a (rad, wrapped to (−π, π]), q̃̇_a (rad/s)]: offsets, optional quantisation,
        ideal rates (an offset does not change them; the chapter does not say how rates were measured)."""
        m = np.empty(6)
        measure_into(self._q, self._qd, self.offset, self.quantization, m)
        return m
