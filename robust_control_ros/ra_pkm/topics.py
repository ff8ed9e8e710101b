"""Message layouts of the RA-PKM topics under ``/ra_pkm`` (see docs/interfaces.md)."""
from robust_control_ros.ra_pkm.control_step import SIGNAL_LAYOUT

__all__ = ['JOINT_NAMES', 'COMMAND_LABELS', 'SIGNAL_LABELS', 'CONTROLLER_STATE_LABELS', 'PLANT_STATE_LABELS',
           'FAULT_CODES']

#: sensor_msgs/JointState on ``<ns>/joint_states``: the three actuated joints, encoder angles q̃_a (rad,
#: offsets and quantisation of the scenario applied), rates (rad/s), the torque applied over the last
#: period (N·m).
JOINT_NAMES = ('actuator_1', 'actuator_2', 'actuator_3')

#: ``<ns>/commands``: motor torques c (N·m), held over the next period.
COMMAND_LABELS = ('c_1', 'c_2', 'c_3')


def _signal_labels():
    out = []
    for name, (_, n) in sorted(SIGNAL_LAYOUT.items(), key=lambda item: item[1][0]):
        out.extend([name] if n == 1 else [f'{name}_{i}' for i in range(n)])
    return tuple(out)


#: The controller's signal vector (layout of ``control_step.SIGNAL_LAYOUT``), flattened: EE estimate and
#: error, torques before/after the limit, the antagonistic part and its norm (the prestress), pair used by (27).
SIGNAL_LABELS = _signal_labels()

#: ``<ns>/controller_state``: one per answered measurement: the measurement stamp (s), trajectory time (s, NaN
#: idle), ``active``, ``fault`` (0 ok, :data:`FAULT_CODES`), the measurement (6) and reference (6) the law
#: used, then :data:`SIGNAL_LABELS` (NaN when the output was the safe one).
CONTROLLER_STATE_LABELS = (('stamp', 't_ref', 'active', 'fault')
                           + tuple(f'm_{i}' for i in range(6)) + tuple(f'r_{i}' for i in range(6))
                           + SIGNAL_LABELS)

#: ``<ns>/plant_state`` (ground truth after each period): measurement stamp (s) and plant time t_k (s), the true
#: joint angles q (6, rad) and rates (6, rad/s) and EE state (x, y m; ẋ, ẏ m/s) at t_k, the torques applied over
#: the period (N·m), and 1 once the plant left its workspace (then parked at rest until ``~/reset``).
PLANT_STATE_LABELS = (('stamp', 't') + tuple(f'q_{i}' for i in range(6)) + tuple(f'qd_{i}' for i in range(6))
                      + ('x', 'y', 'xd', 'yd') + COMMAND_LABELS + ('left_workspace',))

FAULT_CODES = {'ok': 0.0, 'rejected_measurement': 1.0, 'stale_measurement': 2.0, 'controller_refused': 3.0,
               'measurement_gap': 7.0, 'following_error': 8.0}
