"""Message layouts of the boom-barrier topics (see docs/interfaces.md).

Shared by the plant simulator, the controller and the run report, so a field is named in one place.
Vectors travel as std_msgs/Float64MultiArray with one layout dimension whose label lists the
entries, comma-separated, in order.
"""

__all__ = ['JOINT_NAMES', 'COMMAND_LABELS', 'PLANT_STATE_LABELS', 'CONTACT_CODES', 'CONTROLLER_STATE_LABELS',
           'FAULT_CODES']

#: sensor_msgs/JointState joint names on ``<ns>/joint_states``: motor shaft (rad, rad/s, N m) and bar.
JOINT_NAMES = ('motor', 'bar')

#: ``<ns>/commands``: the PWM duty cycle of the period (1).
COMMAND_LABELS = ('delta',)

#: ``<ns>/plant_state`` (simulator ground truth, one message per period k, published after the
#: period was integrated): the state at t_k, the duty applied over [t_k, t_k + T), period
#: statistics of the driver, the first contact with the open stop if it happened in this period
#: (plant time of contact, bar speed just before it; NaN otherwise), and the measurement stamp (s)
#: of the joint_states message of t_k.
PLANT_STATE_LABELS = ('stamp', 't', 'theta_m', 'omega_m', 'theta_bar', 'omega_bar', 'delta', 'i_mean',
                      'i_max', 'u_a_mean', 'e_a', 'contact', 'impact_t', 'impact_speed_bar')

#: contact codes in ``plant_state``
CONTACT_CODES = {None: 0.0, 'closed': 1.0, 'open': 2.0}

#: ``<ns>/controller_state``: one message per controller update. ``stamp`` is the stamp (s) of
#: the measurement the update answered, ``t_ref`` the manoeuvre time, ``active`` 1 while opening,
#: ``fault`` why the duty is the safe one (0 ok, :data:`FAULT_CODES`).
CONTROLLER_STATE_LABELS = ('stamp', 't_ref', 'active', 'theta_m_ref', 'omega_ref', 'u_ff', 'u_fb', 'u', 'u_s',
                           'delta', 'e_theta', 'e_omega', 'fault')

#: ``fault`` entry of controller_state.  ``measurement_gap``, ``stale_measurement`` and ``following_error``
#: abort the opening (duty 0 until the next ``~/open``, :mod:`robust_control_ros.supervision`).
FAULT_CODES = {'ok': 0.0, 'rejected_measurement': 1.0, 'stale_measurement': 2.0, 'measurement_gap': 7.0,
               'following_error': 8.0}
