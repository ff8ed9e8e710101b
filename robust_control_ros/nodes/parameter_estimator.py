"""parameter_estimator: online identification of a plant's parameters from its topics (docs/interfaces.md).

The node feeds every sample of ``estimator.input_topic`` (default ``plant_state``: the labelled period record of
the barrier or PMSM simulator; on a rig, any labelled array with the same labels, see
:mod:`robust_control_ros.estimation.signals`) into the online estimator of ``estimator.plant_model``:
``dc_locked_rotor`` (R_a, L_a, eq. 10–11), ``dc_mechanical`` (b_mg, J_mg, eq. 12), ``dc_motor_inservice`` or
``pmsm_dq`` (the decoupling estimator, Mode B by default).  Sample times are the record's ``t`` (plant time),
not the arrival times, so a bag replayed at any speed gives the same estimates.

Outputs, at ``estimator.publish_period``:

* ``estimates`` (std_msgs/Float64MultiArray, labelled): ``t``, the values (SI units of the model's names), their
  standard deviations (``<name>_std``), ``pe_min_eig``, ``pe_condition``, ``residual_rms``, ``status_code``;
* ``/diagnostics``: status (INIT … CONVERGED, POOR_EXCITATION, FROZEN …), warnings, rejected-sample counts by
  reason, excitation metrics — as key-values.

Services: ``~/reset`` (std_srvs/Trigger: back to the initial guesses), ``~/freeze`` (std_srvs/SetBool: stop /
resume updating; the estimate keeps being published).  Bad samples (NaN, saturated, clipped, dropped,
out-of-order, misaligned, no excitation) are rejected and counted by the estimator (rules in
:mod:`robust_control_ros.estimation.samples`, reasons in :data:`robust_control_ros.estimation.codes.REJECTIONS`);
the published estimate is held and flagged, never corrupted.

In composed execution (``control_loop``) the node is fed in process: every sample the loop sends on
``plant_state`` reaches :meth:`ParameterEstimator.feed` in the order the loop produced it (no DDS hop, none
dropped); ``estimates``, ``~/reset`` and ``~/freeze`` are as above, and a reset or a freeze applies between two
samples.
"""
import array
import math
import threading

from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from robust_control_ros.config_values import read_yaml_file
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.estimation import codes
from robust_control_ros.estimation.config import estimator_config
from robust_control_ros.estimation.online import make_online_estimator
from robust_control_ros.ros.conversions import labels_of, to_multiarray
from robust_control_ros.ros.diagnostics import DiagnosticsReporter
from robust_control_ros.ros.node_main import DEFERRED_SERVICES, main_for, open_services
from robust_control_ros.ros.parameters import ParameterSpec, declare_parameters
from robust_control_ros.ros.qos import INPUT_QOS, PUBLISH_QOS

__all__ = ['ParameterEstimator', 'main']

PLANT_MODELS = ('dc_locked_rotor', 'dc_mechanical', 'dc_motor_inservice', 'pmsm_dq')

SPECS = (
    ParameterSpec('estimator.plant_model', 'dc_locked_rotor',
                  "which identification problem (dc_*: boom-barrier paper Sec. IV-B; pmsm_dq: Mercorelli's "
                  'decoupling estimator)', choices=PLANT_MODELS, read_only=True),
    ParameterSpec('estimator.sample_time', 1e-2, 'sample period of the input records (barrier plant_state: 0.01)',
                  unit='s', min=1e-6, max=10.0, read_only=True),
    ParameterSpec('estimator.config', '', 'YAML file of estimator overrides (keys of config/estimation/estimator.yaml)',
                  read_only=True),
    ParameterSpec('estimator.input_topic', 'plant_state', 'labelled input records', read_only=True),
    ParameterSpec('estimator.pole_pairs', 3, 'pmsm_dq: omega_el = pole_pairs * omega of the record', min=1, max=50,
                  read_only=True),
    ParameterSpec('estimator.publish_period', 0.1, 'wall-clock period of estimates and diagnostics', unit='s',
                  min=1e-3, max=10.0, read_only=True),
)


class ParameterEstimator(Node):
    """ROS adapter of :func:`robust_control_ros.estimation.online.make_online_estimator`.

    Parameters
    ----------
    composed : robust_control_ros.ros.composed.ComposedLoop, optional
        The observer of a composed loop: fed every ``plant_state`` sample in process (:meth:`feed`), no
        subscription.  None (default): subscribes to ``estimator.input_topic``.
    """

    def __init__(self, composed=None):
        super().__init__('parameter_estimator', **DEFERRED_SERVICES)
        values = declare_parameters(self, SPECS)
        self._lock = threading.Lock()       # composed: samples come from the loop's reader, services from the executor
        self.plant_model = values['estimator.plant_model']
        overrides = {}
        if values['estimator.config']:
            overrides = read_yaml_file(values['estimator.config'], 'estimator.config') or {}
            if not isinstance(overrides, dict):
                raise ConfigError('estimator.config', 'must hold a mapping of estimator settings')
        overrides = dict(overrides, sample_time=values['estimator.sample_time'])
        self.estimator = make_online_estimator(estimator_config(self.plant_model, overrides))
        self.pole_pairs = values['estimator.pole_pairs']
        names = self.estimator.names
        self.labels = ('t',) + names + tuple(f'{n}_std' for n in names) + (
            'pe_min_eig', 'pe_condition', 'residual_rms', 'status_code')
        self._msg = to_multiarray([math.nan] * len(self.labels), self.labels)
        self.estimate_pub = self.create_publisher(Float64MultiArray, 'estimates', PUBLISH_QOS)
        if composed is None:
            self.create_subscription(Float64MultiArray, values['estimator.input_topic'], self.on_sample, INPUT_QOS)
        elif values['estimator.input_topic'] != 'plant_state':
            raise ConfigError('estimator.input_topic', f'is {values["estimator.input_topic"]!r}; in a composed '
                                                       'loop the estimator reads plant_state')
        else:
            composed.observe('plant_state', self.feed)
        self.diagnostics = DiagnosticsReporter(self, 'estimator')
        self.create_timer(values['estimator.publish_period'], self.publish)
        self.samples = 0
        open_services(self, ((Trigger, '~/reset', self.on_reset), (SetBool, '~/freeze', self.on_freeze)))
        self.get_logger().info(f'{self.plant_model} estimator ({self.estimator.method}) on '
                               f'{values["estimator.input_topic"]}, T_s = {self.estimator.Ts:g} s; estimating '
                               f'{", ".join(names)}')

    def on_sample(self, msg):
        labels = labels_of(msg)
        if not labels or len(labels) != len(msg.data):
            self.diagnostics.fault('unlabelled_input', f'input has {len(msg.data)} entries and labels {labels}')
            return
        with self._lock:
            self._update(dict(zip(labels, msg.data)))

    def feed(self, labels, count, values):
        """Take ``count`` samples of the composed loop, ``values`` sample after sample (``len(labels)`` each)."""
        width = len(labels)
        with self._lock:
            for i in range(count):
                self._update(dict(zip(labels, values[i * width:(i + 1) * width])))

    def _update(self, row):
        if self.plant_model == 'pmsm_dq' and 'omega' in row and 'omega_el' not in row:
            row['omega_el'] = self.pole_pairs * row['omega']
        try:
            self.estimator.update(row.get('t', math.nan), row)
        except CommandError as exc:
            self.diagnostics.fault('rejected_sample', f'{exc}; estimate held')
            return
        self.samples += 1

    def on_reset(self, request, response):
        with self._lock:
            self.estimator.reset()
        response.success, response.message = True, 'estimates back to the initial guesses'
        return response

    def on_freeze(self, request, response):
        with self._lock:
            self.estimator.freeze(bool(request.data))
        response.success = True
        response.message = 'frozen: estimate held' if request.data else 'updating'
        return response

    def publish(self):
        with self._lock:
            est = self.estimator.estimate
        code = codes.STATUS_CODES.get(est.status, -1)
        self._msg.data = array.array('d', (est.t, *est.values, *est.std_dev, est.pe_min_eig, est.pe_condition,
                                           est.residual_rms, float(code)))
        self.estimate_pub.publish(self._msg)
        d = self.diagnostics
        d.set_value('status', est.status)
        d.set_value('warnings', ','.join(est.warnings) or 'none')
        d.set_value('samples', self.samples)
        d.set_value('samples_used', est.samples_used)
        d.set_value('samples_rejected', est.samples_rejected)
        d.set_value('samples_before_excitation', est.samples_before_excitation)
        for name, value, std in zip(est.names, est.values, est.std_dev):
            d.set_value(name, float(value))
            d.set_value(f'{name}_std', float(std))
        for reason, count in est.rejected.items():
            if count:
                d.set_value(f'rejected.{reason}', count)
        d.set_value('pe_min_eig', float(est.pe_min_eig))
        d.set_value('frozen', 'true' if self.estimator.frozen else 'false')


main = main_for(ParameterEstimator)

if __name__ == '__main__':
    main()
