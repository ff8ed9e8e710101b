"""The simulated boom barrier as a loop drives it: driver, motor, bar, measurement and ground-truth row, no rclpy.

:mod:`robust_control_ros.ros.barrier_plant` adapts it to topics; the composed loop calls it directly.  The
command is the duty δ ∈ [0, 1] of the period; the safe command δ = 0 (a unidirectional driver's "off").
"""
import math

from robust_control_ros.barrier import topics
from robust_control_ros.barrier.configure import build_plant
from robust_control_ros.errors import CommandError

#: The safe command: zero duty.
SAFE = (0.0,)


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
        p = self.params
        torque = p.k_t * self._last_record.i_mean if self._last_record is not None else 0.0
        return ((measured.theta_m, measured.theta_m * p.N_g), (measured.omega_m, measured.omega_m * p.N_g),
                (torque, torque * p.eta / p.N_g))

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
