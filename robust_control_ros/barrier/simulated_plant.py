"""The simulated boom barrier as a loop drives it: driver, motor, bar, measurement and ground-truth row, no rclpy.

:mod:`robust_control_ros.ros.plants.barrier` adapts it to topics; the composed loop calls it directly.  The
command is the duty δ ∈ [0, 1] of the period; the safe command δ = 0 (a unidirectional driver's "off").
"""
import math

from robust_control_ros.barrier import topics
from robust_control_ros.barrier.configure import build_plant
from robust_control_ros.errors import CommandError

__all__ = ['SAFE', 'joint_values', 'SimulatedBarrier']

#: The safe command: zero duty.
SAFE = (0.0,)


def joint_values(params, theta_m, omega_m, torque_m):
    """The ``joint_states`` values of the motor shaft and, through the gear, the bar.

    Parameters
    ----------
    params : BarrierParams
        Gear ratio ``N_g`` and gear efficiency ``eta``.
    theta_m, omega_m, torque_m : float
        Motor angle (rad), speed (rad/s) and torque k_t i_a (N m).

    Returns
    -------
    position, velocity, effort : tuple of float
        Each (motor, bar): (θ_m, θ_m N_g) rad, (ω_m, ω_m N_g) rad/s, (τ_m, τ_m η / N_g) N m.

    Notes
    -----
    The one place of this mapping: :meth:`SimulatedBarrier.measure` (the plant simulator, the composed loop) and
    the CAN bridge's barrier model (:mod:`robust_control_ros.ros.plants.barrier`) both give their values by it.
    """
    n_g = params.N_g
    return (theta_m, theta_m * n_g), (omega_m, omega_m * n_g), (torque_m, torque_m * params.eta / n_g)


class SimulatedBarrier:
    """:class:`robust_control_ros.barrier.plant.BarrierPlant` with its measurement and ground-truth row.

    Parameters
    ----------
    params : BarrierParams
    config : dict
        Checked ``plant`` section (:func:`robust_control_ros.barrier.configure.resolve_plant`).
    """

    def __init__(self, params, config):
        self.params = params
        self.config = config
        self.plant = build_plant(params, config)
        build_plant(params, config).step(0.0)  # compile the integrator (numba) before the loop starts
        self.period = params.T
        self._last_record = None

    @staticmethod
    def check_command(command):
        """The duty as a one-entry tuple; CommandError outside [0, 1] (or not finite)."""
        delta = float(command[0])
        if not 0.0 <= delta <= 1.0:
            raise CommandError(f'commands.delta must be in [0, 1], got {delta:g}')
        return (delta,)

    def measure(self):
        """``(position, velocity, effort)`` of the joints (motor, bar): angles, rates and torques at t_k."""
        measured = self.plant.measure()
        torque = self.params.k_t * self._last_record.i_mean if self._last_record is not None else 0.0
        return joint_values(self.params, measured.theta_m, measured.omega_m, torque)

    def step(self, command, stamp_ns):
        """Drive the period with duty ``command[0]``; the period's ``plant_state`` row
        (:data:`robust_control_ros.barrier.topics.PLANT_STATE_LABELS`)."""
        state = self.plant.state
        record = self.plant.step(command[0])
        self._last_record = record
        impact = record.impact
        return (stamp_ns * 1e-9, state.t, state.theta_m, state.omega_m, state.theta_bar, state.omega_bar,
                record.delta_applied, record.i_mean, record.i_max, record.u_a_mean, record.e_a,
                topics.CONTACT_CODES[state.contact],
                impact.t if impact is not None else math.nan, impact.omega_bar if impact is not None else math.nan)
