"""The simulated PMSM as a loop drives it: motor model, measurement, ground-truth row, no rclpy.

One object per plant simulator (:mod:`robust_control_ros.ros.plants.pmsm` adapts it to topics; the composed loop
calls it directly).  Each period the motor model of :class:`robust_control_ros.pmsm.plant.PmsmPlant` integrates
the held voltages with ``plant.n_sub`` RK4 sub-steps.  A reset request takes effect at the next
measurement: back to ``plant.x0`` with the plant time and the load profile at 0.  A diverged model is
parked at rest, its clock running on, until the next reset.
"""
import math

from robust_control_ros.errors import CommandError
from robust_control_ros.pmsm.configure import build_plant
from robust_control_ros.pmsm.plant import PlantDiverged

__all__ = ['SAFE', 'SimulatedPmsm']

#: The safe command: zero stator voltage (u_d, u_q), V.
SAFE = (0.0, 0.0)


class SimulatedPmsm:
    """Motor model, encoder and current measurement, ground truth.

    Parameters
    ----------
    params : dict
        Motor parameters (the node's ``params`` section).
    config : dict
        Checked ``plant`` section (:func:`robust_control_ros.pmsm.configure.resolve_plant`).
    report : callable
        ``report(key, text)``: a fault to count and log (``plant_diverged``).
    """

    def __init__(self, params, config, report):
        self.config = config
        self.plant = build_plant(params, config)
        build_plant(params, config).step(SAFE, config['tau'])      # compile (numba) now, not in the first period
        self.period = config['tau']
        tau = float(self.period)
        self._tau = tau if tau > 0.0 and math.isfinite(tau) else None   # as step() takes it; None: step() refuses
        self.voltage_limit = config['voltage_limit']
        self._report = report
        self.reset_requested = False

    def check_command(self, command):
        """The voltages (u_d, u_q) as floats; CommandError for a non-finite one or one beyond the inverter's limit."""
        u_d, u_q = command
        limit = self.voltage_limit
        if math.isfinite(u_d) and math.isfinite(u_q) and abs(u_d) <= limit and abs(u_q) <= limit:
            return (float(u_d), float(u_q))
        for name, value in (('u_d', u_d), ('u_q', u_q)):
            if not math.isfinite(value):
                raise CommandError(f'commands.{name} = {value!r} is not finite')
            if abs(value) > self.voltage_limit:
                raise CommandError(f'commands.{name} = {value:g} V is beyond plant.voltage_limit '
                                   f'{self.voltage_limit:g} V')
        return (float(u_d), float(u_q))

    def measure(self):
        """The measurement of t_k (θ rad, i_d A, i_q A); a pending reset is applied first.

        Returns
        -------
        (tuple, bool)
            The measurement and whether a reset took effect with it.
        """
        reset = self.reset_requested
        if reset:
            self.reset_requested = False
            self.plant.reset(self.config['x0'], 0.0)
        return self.plant.readings(), reset

    def step(self, command, stamp_ns):
        """Integrate [t_k, t_k + τ) with ``command`` held; the period's ``plant_state`` row.

        The row (:data:`robust_control_ros.pmsm.topics.PLANT_STATE_LABELS`): stamp (s), plant time t_k, the true
        state at t_k, the voltages applied, the load at t_k, 1.0 once diverged.
        """
        plant = self.plant
        t = plant.t
        x0, x1, x2, x3 = plant._x.tolist()     # the true state at t_k, before the step moves it
        load = plant.load_torque(t)
        if plant.diverged:
            command = SAFE
        else:
            try:
                checked = type(command) is tuple and len(command) == 2 and self._tau is not None
                if checked:
                    u_d, u_q = command
                    checked = (type(u_d) is float and type(u_q) is float and math.isfinite(u_d)
                               and math.isfinite(u_q))
                if checked:
                    plant.advance(u_d, u_q, self._tau)      # what step() does with such a command
                else:
                    plant.step(command, self.period)
            except PlantDiverged as exc:
                self._report('plant_diverged', f'{exc}; call ~/reset to start again')
        if plant.diverged:  # parked at rest, the clock running on, until a reset
            plant.reset((0.0, 0.0, 0.0, 0.0), t + self.period)
            plant.diverged = True
        return (stamp_ns * 1e-9, t, x0, x1, x2, x3, command[0], command[1], load, 1.0 if plant.diverged else 0.0)
