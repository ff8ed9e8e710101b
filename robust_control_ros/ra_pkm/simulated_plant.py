"""The simulated RA-PKM as a loop drives it: mechanism, encoders, ground-truth row, no rclpy.

:mod:`robust_control_ros.ros.plants.ra_pkm` adapts it to topics; the composed loop calls it directly.  The
mechanism of :class:`robust_control_ros.ra_pkm.plant.RaPkmPlant` integrates the held torques over each period
(RK4, ``plant.n_sub`` steps); the encoders report the actuated angles with the scenario's offsets and
quantisation.  A reset request puts the end-effector back to ``plant.x0`` at rest with t = 0 at the next
measurement.  A plant that leaves its workspace is reported and parked where it was, its clock running on.
"""
import numpy as np

from robust_control_ros.errors import CommandError
from robust_control_ros.ra_pkm import topics
from robust_control_ros.ra_pkm.configure import build_plant
from robust_control_ros.ra_pkm.plant import PlantLeftWorkspace

__all__ = ['SAFE', 'SimulatedRaPkm']

#: The safe command: zero motor torque, N m.
SAFE = (0.0, 0.0, 0.0)


class SimulatedRaPkm:
    """3-RRR mechanism with encoders; command c (3, N m).

    Parameters
    ----------
    model : dict
        The node's ``model`` section.
    config : dict
        Checked ``plant`` section (:func:`robust_control_ros.ra_pkm.configure.resolve_plant`).
    report : callable
        ``report(key, text)``: a fault to count and log (``plant_left_workspace``).
    """

    def __init__(self, model, config, report):
        self.config = config
        self.plant = build_plant(model, config)
        build_plant(model, config).step(np.zeros(3), config['Ts'])  # compile (numba) now
        self.period = config['Ts']
        self.limit = config['drive_limit']
        self._report = report
        self.reset_requested = False
        self.left = False
        self.applied = np.zeros(3)

    def check_command(self, command):
        """The torques as a float array; CommandError for a wrong size, a non-finite one or one beyond the drives'."""
        c = np.asarray(command, dtype=float)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise CommandError(f'commands must be 3 finite torques, got {c.tolist()}')
        worst = int(np.argmax(np.abs(c)))
        if abs(c[worst]) > self.limit:
            raise CommandError(f'commands.{topics.COMMAND_LABELS[worst]} = {c[worst]:g} N m is beyond '
                               f'plant.drive_limit {self.limit:g} N m')
        return c

    def measure(self):
        """The encoders at t_k: ``(angles (3), rates (3), applied torques (3))`` and whether a reset took effect."""
        reset = self.reset_requested
        if reset:
            self.reset_requested = False
            self.plant.reset(self.config['x0'])
            self.left = False
            self.applied = np.zeros(3)
        m = self.plant.measure()
        return (m[:3], m[3:], self.applied), reset

    def step(self, command, stamp_ns):
        """Integrate [t_k, t_k + T) with ``command`` held; the period's ``plant_state`` row
        (:data:`robust_control_ros.ra_pkm.topics.PLANT_STATE_LABELS`)."""
        plant = self.plant
        t = plant.t
        q, qd, s = plant.q, plant.qd, plant.state
        applied = SAFE if self.left else command
        if not self.left:
            try:
                plant.step(applied, self.period)
            except PlantLeftWorkspace as exc:
                self.left = True
                self._report('plant_left_workspace', f'{exc}; call ~/reset to start again')
        if self.left:  # parked where it was, the clock running on
            plant.reset(s[:2], (0.0, 0.0), t + self.period)
        self.applied = np.asarray(applied, dtype=float)
        return (stamp_ns * 1e-9, t, *q, *qd, *s, *self.applied, 1.0 if self.left else 0.0)
