"""Message layouts of the PMSM topics under ``/pmsm`` (see docs/interfaces.md).

Shared by the plant simulator, the controller and the run report, so a field is named in one place.
Vectors travel as labelled std_msgs/Float64MultiArray (one layout dimension, comma-separated labels).
"""

__all__ = ['JOINT_NAMES', 'COMMAND_LABELS', 'PLANT_STATE_LABELS', 'CONTROLLER_STATE_LABELS', 'REFERENCE_LABELS',
           'FAULT_CODES']

#: sensor_msgs/JointState on ``<ns>/joint_states``, one message per sample: the encoder angle θ of the rotor
#: (rad, mechanical) and the two current channels i_d, i_q (A, from the phase currents) as entries of their
#: own whose ``position`` holds the value; velocity and effort are sent empty (a position sensor only,
#: chapter Sec. 2.2.2).  Angle and currents travel together because they belong to one sample: on two topics the
#: controller had to pair them, and at 1 kHz in rclpy that extra callback per sample cost a third of the samples.
JOINT_NAMES = ('rotor', 'current_d', 'current_q')

#: ``<ns>/commands``: stator voltages u_d, u_q (V), held over the next period.
COMMAND_LABELS = ('u_d', 'u_q')

#: ``<ns>/plant_state`` (simulator ground truth, one per period, after it was integrated): the measurement
#: stamp (s) of t_k, plant time t_k (s), the true state at t_k, the voltages applied over [t_k, t_k + τ),
#: the load torque at t_k (N m), and 1 once the plant diverged (the plant then stays at rest, voltage 0).
PLANT_STATE_LABELS = ('stamp', 't', 'theta', 'omega', 'i_d', 'i_q', 'u_d', 'u_q', 'T_l', 'diverged')

#: ``<ns>/controller_state``: one per answered measurement — what a user plots. ``stamp`` of that measurement
#: (s), trajectory time ``t_ref`` (s, NaN while idle), ``active`` (1 while a trajectory runs), the reference, the
#: measured angle and the tracking error e = θ − θ_ref (rad), the voltages sent (V), ``fault`` (0 ok; codes of
#: :data:`FAULT_CODES`), then the controller's estimates at that sample (NaN where its scheme has none):
#: differentiator speed x̃2 (rad/s), observed currents x̃3, x̃4 (A, scheme B, (61)), load torque T̃_l (N m,
#: (62)–(66)), and the pre-update differentiator state z0 … z3 on s2 (rad, rad/s, …).
CONTROLLER_STATE_LABELS = ('stamp', 't_ref', 'active', 'theta_ref', 'dtheta_ref', 'theta', 'e', 'u_d', 'u_q',
                           'fault', 'speed_est', 'i_d_est', 'i_q_est', 'load_torque_est', 'z0', 'z1', 'z2', 'z3')

#: ``<ns>/reference`` (input, reference source ``topic``): θ_ref (rad) and its derivatives; the 4th may be omitted.
REFERENCE_LABELS = ('theta', 'dtheta', 'ddtheta', 'dddtheta', 'ddddtheta')

#: ``fault`` entry of controller_state: why the last output was the safe one (zero voltage).
FAULT_CODES = {'ok': 0.0, 'rejected_measurement': 1.0, 'stale_measurement': 2.0, 'missing_currents': 3.0,
               'rejected_reference': 4.0, 'stale_reference': 5.0, 'controller_refused': 6.0,
               'measurement_gap': 7.0, 'following_error': 8.0}
