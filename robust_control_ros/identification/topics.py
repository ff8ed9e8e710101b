"""Message layouts of the identification topics under ``/identification`` (see docs/interfaces.md).

Vectors travel as labelled std_msgs/Float64MultiArray, as for the other systems.
"""

__all__ = ['RIG_JOINT_NAMES', 'RIG_COMMAND_LABELS', 'RIG_PLANT_STATE_LABELS', 'EXCITATION_STATE_LABELS']

#: sensor_msgs/JointState on ``<ns>/joint_states`` of the rig (model ``dc_rig``): the motor shaft
#: (position rad, velocity rad/s, effort = the measured current in A — the rig's current channel).
RIG_JOINT_NAMES = ('motor',)

#: ``<ns>/commands`` to the rig: the supply voltage held over the next sample (V).
RIG_COMMAND_LABELS = ('u',)

#: ``<ns>/plant_state`` of the rig, one per sample after it was taken: the stamp (s) of the measurement the
#: command answered, then acquisition sample k + 1 as the lab records it ([BB] §IV-B, see
#: :mod:`robust_control_ros.estimation.rig`): time t (s), the voltage held on (t − T_s, t] (``u_a_mean``,
#: measured, V), current and speed sampled at t − Δ (``i_mean`` A, ``omega_m`` rad/s), the angle (rad), and
#: the truth: commanded voltage (V), noise-free current (A) and speed (rad/s).  The labels the estimators
#: read are those of the barrier's plant_state (``t, u_a_mean, i_mean, omega_m``), so one identify path serves
#: both.
RIG_PLANT_STATE_LABELS = ('stamp', 't', 'theta_m', 'omega_m', 'u_a_mean', 'i_mean', 'u_cmd', 'i_true',
                          'omega_true')

#: ``<ns>/excitation_state``, one per answered measurement: its stamp (s), ``active`` (1 while the schedule
#: runs), the schedule index k, and the command sent (one or two entries: u, or u_d and u_q).
EXCITATION_STATE_LABELS = ('stamp', 'active', 'k', 'command_0', 'command_1')
