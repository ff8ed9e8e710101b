"""The barrier's motor board emulated on a python-can bus: DBC frames, status bits, a DC motor (or any plant).

Protocol (:mod:`robust_control_ros.can.dbc`): every command frame marks the start of a PWM period.  The
board latches it, samples its plant (θ_m, ω_m, mean current of the period just ended), answers with one
feedback frame that echoes the command's counter, then drives the period with the commanded duty if it is
enabled and not faulted (duty 0 otherwise).  The simulated time advances by one ``period`` per command.

The plant is anything with ``step(duty, dt)`` and ``measure() -> (theta_m, omega_m, i_a)``:
:class:`DcMotor` is the stand-in, :class:`BarrierPlantAdapter` wraps the switched barrier plant of
:mod:`robust_control_ros.barrier.plant` (one period per step).
"""
import math
from collections import deque
import threading

from robust_control_ros import config_values as cv
from robust_control_ros.can.dbc import load_profile
from robust_control_ros.errors import CommandError

__all__ = ['DcMotor', 'BarrierPlantAdapter', 'SimulatedBoard']


class DcMotor:
    """Permanent-magnet DC motor behind a unidirectional PWM driver, averaged over the PWM cycle.

    L di/dt = δ V − R i − k ω,   J dω/dt = k i − b ω,   dθ/dt = ω,   i ≥ 0 (the freewheeling diode of a
    unidirectional driver stops the current at zero).  Semi-implicit Euler with ``n_sub`` steps per call.
    Defaults: the barrier's motor (config/barrier/params.yaml: R_a, L_a, k_t, J_mg, b_mg) on a 24 V supply,
    without the bar and spring (a bench test of the board).

    Parameters
    ----------
    supply : float
        V, the voltage at δ = 1.
    R, L, k_t, J, b : float
        Ω, H, N·m/A, kg·m², N·m·s/rad.
    n_sub : int
        Integration steps per :meth:`step`.
    """

    def __init__(self, supply=24.0, R=0.8, L=0.8e-3, k_t=0.07, J=1.2e-4, b=2.5e-4, n_sub=100):
        self.supply = cv.number(supply, 'supply', lo=0.0, hi=1000.0, unit='V', lo_open=True)
        self.R = cv.number(R, 'R', lo=0.0, hi=100.0, unit='Ohm', lo_open=True)
        self.L = cv.number(L, 'L', lo=0.0, hi=10.0, unit='H', lo_open=True)
        self.k_t = cv.number(k_t, 'k_t', lo=0.0, hi=10.0, unit='N m/A', lo_open=True)
        self.J = cv.number(J, 'J', lo=0.0, hi=100.0, unit='kg m^2', lo_open=True)
        self.b = cv.number(b, 'b', lo=0.0, hi=100.0, unit='N m s/rad')
        self.n_sub = cv.integer(n_sub, 'n_sub', lo=1, hi=100000)
        self.theta = 0.0
        self.omega = 0.0
        self.i = 0.0
        self.i_mean = 0.0

    def step(self, duty, dt):
        """Drive the period ``dt`` (s) with duty ``duty`` ∈ [0, 1]."""
        if not (isinstance(duty, (int, float)) and math.isfinite(duty) and 0.0 <= duty <= 1.0):
            raise CommandError(f'duty must be a finite number in [0, 1], got {duty!r}')
        h = dt / self.n_sub
        u = duty * self.supply
        total = 0.0
        for _ in range(self.n_sub):
            self.i = max(0.0, self.i + h * (u - self.R * self.i - self.k_t * self.omega) / self.L)
            self.omega += h * (self.k_t * self.i - self.b * self.omega) / self.J
            self.theta += h * self.omega
            total += self.i
        self.i_mean = total / self.n_sub

    def measure(self):
        """(θ_m rad, ω_m rad/s, mean current of the last period A)."""
        return self.theta, self.omega, self.i_mean


class BarrierPlantAdapter:
    """The boom-barrier plant as the board's plant: one ``plant.step(δ)`` per period of its own T.

    Parameters
    ----------
    plant : robust_control_ros.barrier.plant.BarrierPlant
    """

    def __init__(self, plant):
        self.plant = plant
        self.i_mean = 0.0

    def step(self, duty, dt):
        """One period; ``dt`` must be the plant's T (the board's period is one mains half-wave)."""
        if abs(dt - self.plant.T) > 1e-9:
            raise CommandError(f'the barrier plant steps one period of {self.plant.T:g} s, asked for {dt:g} s')
        self.i_mean = self.plant.step(duty).i_mean

    def measure(self):
        """(θ_m, ω_m of the plant's sensing, mean current of the last period)."""
        m = self.plant.measure()
        return m.theta_m, m.omega_m, self.i_mean


class SimulatedBoard:
    """A duty / speed / current board answering on a python-can bus.

    Parameters
    ----------
    config : BoardConfig
    bus : BusSettings
        Interface and channel to join.
    period : float
        PWM / control period, s (``master.period`` of the bus configuration).
    plant : object, optional
        ``step(duty, dt)``, ``measure() -> (θ_m, ω_m, i_a)``; default :class:`DcMotor`.
    current_limit : float, optional
        A mean current above it (A) latches an OVERCURRENT fault.
    start : bool
        Join the bus now.
    """

    def __init__(self, config, bus, period, plant=None, *, current_limit=None, start=True):
        self.config = config
        self.bus_settings = bus
        self.period = cv.number(period, 'period', lo=0.0, hi=1.0, unit='s', lo_open=True)
        self.plant = plant if plant is not None else DcMotor()
        self.current_limit = current_limit
        self.profile = load_profile(config.dbc, config.command_message, config.feedback_message)
        self.ready = True
        self.fault = False
        self.overcurrent = False
        self.enabled = False
        self.muted = False
        self.duties = deque(maxlen=100000)
        self._last_reset = False
        self._lock = threading.Lock()
        self._bus = None
        self._notifier = None
        self._listeners = {}
        self.cycles = 0
        if start:
            self.start()

    def subscribe(self, can_id, callback):
        """Also call ``callback(can_id, data, timestamp)`` for every 11-bit data frame of ``can_id``, in the board's
        receive thread and in bus order with its commands (a device host's TIME frame)."""
        self._listeners.setdefault(can_id, []).append(callback)

    @property
    def lock(self):
        """The lock a command is handled under: hold it to change the plant between two periods."""
        return self._lock

    def start(self):
        """Join the bus and answer commands in a receive thread."""
        import can
        from robust_control_ros.can.bus import open_bus
        self._bus = open_bus(self.bus_settings)
        self._notifier = can.Notifier(self._bus, [self._on_message], timeout=0.02)

    def stop(self):
        """Leave the bus."""
        if self._bus is None:
            return
        self._notifier.stop(1.0)
        self._bus.shutdown()
        self._bus = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()

    def inject_fault(self, overcurrent=False):
        """Latch a board fault (the MOSFET goes off until a fault reset)."""
        with self._lock:
            self.fault = True
            self.overcurrent = overcurrent

    def _on_message(self, msg):
        import can
        if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id or msg.is_fd:
            return
        if msg.arbitration_id != self.profile.command_id:
            for callback in self._listeners.get(msg.arbitration_id, ()):
                with self._lock:
                    callback(msg.arbitration_id, msg.data, msg.timestamp)
            return
        with self._lock:
            try:
                command = self.profile.decode_command(msg.data)
            except ValueError:
                self.fault = True                       # a command it cannot read: off, latched
                return
            if not 0.0 <= command.duty <= 1.0:
                self.fault = True                       # a duty it cannot drive (the signal reaches 6.55): off
                return
            if command.fault_reset and not self._last_reset and self.fault:
                self.fault = False
                self.overcurrent = False
            self._last_reset = command.fault_reset
            theta, omega, current = self.plant.measure()
            if self.current_limit is not None and current > self.current_limit:
                self.fault = True
                self.overcurrent = True
            self.enabled = command.enable and self.ready and not self.fault
            duty = command.duty if self.enabled else 0.0
            if not self.muted:
                data = self.profile.encode_feedback(theta, omega, current, ready=self.ready, enabled=self.enabled,
                                                    fault=self.fault, overcurrent=self.overcurrent,
                                                    counter=command.counter)
                self._bus.send(can.Message(arbitration_id=self.profile.feedback_id, data=data, is_extended_id=False))
            self.duties.append(duty)
            self.plant.step(duty, self.period)
            self.cycles += 1
