"""Message layouts of the visual-servo topics under ``/visual_servo`` (see docs/interfaces.md).

Shared by the plant simulator, the feature tracker, the controller and the run report, so a field is named in
one place.  Vectors travel as labelled std_msgs/Float64MultiArray (one layout dimension, comma-separated labels).
Pixel coordinates (u, v) are array coordinates of the 320×240 image: u the column, v the row from the top, pixel
centres at integer (u, v), the principal point at (160, 120) (the package's grid convention).
"""

__all__ = ['IMAGE_ENCODING', 'CAMERA_FRAME', 'JOINT_NAMES', 'CAMERA_FEATURE_LABELS', 'PHI_NAMES', 'STATUS_NAME',
           'FEATURE_STATUS', 'FEATURE_LABELS', 'LOST_REASONS', 'COMMAND_LABELS', 'TORQUE_LABELS', 'REFERENCE_NAMES',
           'CONTROLLER_STATE_LABELS', 'FAULT_CODES', 'PLANT_STATE_LABELS']

#: ``image`` (sensor_msgs/Image) and ``camera_info`` (sensor_msgs/CameraInfo): the camera of the plant simulator.
IMAGE_ENCODING = 'mono8'
#: ``header.frame_id`` of ``image``, ``camera_info`` and ``camera_features``.
CAMERA_FRAME = 'camera_optical'

#: ``joint_states`` (sensor_msgs/JointState, plant ``sensor: joints``): the true joint angles q (rad) for the
#: ``ideal`` measurement φ = q, which bypasses the image (theorem-level runs).
JOINT_NAMES = ('joint1', 'joint2', 'joint3')

#: ``camera_features`` (plant ``sensor: features``): marker positions of an idealised blob detector with the
#: scenario's noise and quantisation, px.  The frame's stamp travels as its two integer
#: fields (s, ns), exact in float64, because the tracker stamps its outputs with it.
CAMERA_FEATURE_LABELS = ('stamp_sec', 'stamp_nanosec', 'u_elbow', 'v_elbow', 'u_tip', 'v_tip')

#: ``phi`` (sensor_msgs/JointState, tracker → controller): the joint image angles φ1…φ3 (rad, ``position``) and
#: an entry ``feature_status`` whose position holds a code of :data:`FEATURE_STATUS`.  A lost frame is still
#: published (positions NaN, status ``lost``), so the controller answers it with its safe output and the plant
#: gets its reply in lock-step.  ``header.stamp``: the stamp of the image the angles come from.
PHI_NAMES = ('phi1', 'phi2', 'phi3')
STATUS_NAME = 'feature_status'
#: ok: both markers, full reconstruction; elbow_only: the tip not seen, φ1, φ2 from the elbow and φ3 extrapolated
#: (the package's extension of the core, see ExactReconstruction.reconstruct_elbow); lost: no φ for this frame.
FEATURE_STATUS = {'ok': 0.0, 'elbow_only': 1.0, 'lost': 2.0}

#: ``features`` (tracker → anyone, one per frame): the stamp of the frame; the measured marker positions (px, NaN
#: for a marker not found); ``status`` (:data:`FEATURE_STATUS` of this frame, before any latency); ``reason``
#: (:data:`LOST_REASONS` code, 0 when both markers were found); the image residual of the reconstruction (px) and
#: the reconstruction φ_rec of this frame before latency (rad; NaN unless status ok).
FEATURE_LABELS = ('stamp', 'u_elbow', 'v_elbow', 'u_tip', 'v_tip', 'status', 'reason', 'residual',
                  'phi_rec1', 'phi_rec2', 'phi_rec3')
#: Why a frame did not give both markers: the tracker's refusals (visual_servo.tracking.REASONS) and an image
#: measurement the tracker cannot read (an image of another encoding or size, a non-finite feature or angle).
LOST_REASONS = {'none': 0.0, 'no_marker': 1.0, 'merged': 2.0, 'border': 3.0, 'ambiguous': 4.0, 'bad_input': 5.0}

#: ``commands`` (controller → plant, one per frame): joint torques τ1…τ3, V (V-units: the chapter applies a voltage
#: proportional to torque), held over the next frame, and ``brake`` (1: hold the arm with its brakes, the torques are
#: not applied; 0: apply them). An idle controller answers with the brakes on, a running one with torques.
COMMAND_LABELS = ('tau1', 'tau2', 'tau3', 'brake')
TORQUE_LABELS = COMMAND_LABELS[:3]

#: ``reference`` (sensor_msgs/JointState, anyone → controller, ``reference.source: topic``): φ_d (rad, position).
REFERENCE_NAMES = PHI_NAMES

#: ``controller_state`` (one per φ received): its stamp; the frame time t_ref since the start (s, NaN while idle);
#: ``active``; φ as received (rad, NaN on a lost frame); φ_d; φ̃ = φ − φ_d; the filter output z = w + φ of (18)
#: (rad, NaN when the law did not run); the command sent (torques in V; ``brake``, 1 while idle); ``V_pot``, the part
#: of the Lyapunov function ((23) corrected) the controller can evaluate — P1(φ) − P1(φ_d) + Σ Ψ2(z) with its own
#: gravity model (no kinetic energy: it measures no velocity); the ``feature_status`` received; ``fault``
#: (:data:`FAULT_CODES`: why the torque was the safe one; ``stale_phi`` and ``measurement_gap`` are latched: brakes on
#: until a new start).
CONTROLLER_STATE_LABELS = ('stamp', 't_ref', 'active', 'phi1', 'phi2', 'phi3', 'phi_d1', 'phi_d2', 'phi_d3',
                           'e1', 'e2', 'e3', 'z1', 'z2', 'z3', 'tau1', 'tau2', 'tau3', 'brake', 'V_pot',
                           'feature_status', 'fault')
FAULT_CODES = {'ok': 0.0, 'lost_feature': 1.0, 'rejected_phi': 2.0, 'stale_phi': 3.0, 'controller_refused': 4.0,
               'measurement_gap': 5.0}

#: ``plant_state`` (simulator ground truth, one per frame, after it was integrated): the stamp of the frame t_k;
#: plant time t_k (s; 0 from a reset until the first torque); ``braked`` (1 while the brakes held the arm over the
#: frame); q, q̇ at t_k (rad, rad/s); the torque applied over [t_k, t_k + T) (V; 0 while braked); the true marker
#: positions at t_k (px, not clipped at the border); ``outside`` (1 if a marker lies outside the 320×240 frame,
#: as during the S1 transients); ``diverged``.
PLANT_STATE_LABELS = ('stamp', 't', 'braked', 'q1', 'q2', 'q3', 'qd1', 'qd2', 'qd3', 'tau1', 'tau2', 'tau3',
                      'u_elbow', 'v_elbow', 'u_tip', 'v_tip', 'outside', 'diverged')
