"""The identification rig and the excitation source as a loop drives them: plain objects, no rclpy.

The separate nodes (``plant_simulator`` with the ``dc_rig`` model, :mod:`robust_control_ros.ros.plants.identification`, and
``excitation_source``, :mod:`robust_control_ros.nodes.excitation_source`) adapt these objects to topics; the composed
loop (:mod:`robust_control_ros.ros.loop_worker`) calls them directly, built from the same node parameters, so both
execution modes run the same objects.

* :class:`SimulatedRig` — the gear-motor on the rig of [BB] §IV-B
  (:class:`robust_control_ros.estimation.rig.RigPlant`): ``measure()`` the joint_states sample of t_k, ``step(command, stamp_ns)`` holds the voltage on (t_k, t_{k+1}]
  and returns acquisition sample k + 1 as the ``plant_state`` row
  (:data:`robust_control_ros.identification.topics.RIG_PLANT_STATE_LABELS`).
* :class:`ExcitationCore` — the schedule of the experiment answering each measurement with its next command, and
  the ``excitation_state`` row (:data:`robust_control_ros.identification.topics.EXCITATION_STATE_LABELS`).
"""
import math

from robust_control_ros.config_values import unflatten
from robust_control_ros.errors import CommandError
from robust_control_ros.identification import topics
from robust_control_ros.identification.configure import excitation_settings, resolve_rig, rig_plant

__all__ = ['RIG_SAFE', 'SimulatedRig', 'ExcitationCore', 'build_identification_cores']

#: The rig's safe command: 0 V.
RIG_SAFE = (0.0,)


class SimulatedRig:
    """The identification rig with its measurement and acquisition row.

    Parameters
    ----------
    params : dict
        A barrier parameter mapping (the machine on the rig; the node's ``params`` section).
    plant : dict
        The node's ``plant`` section (checked here, :func:`robust_control_ros.identification.configure.resolve_rig`).

    Notes
    -----
    A reset request (:attr:`reset_requested`) takes effect at the next measurement: the motor at rest, t = 0, the
    noise generator back at its seed.
    """

    def __init__(self, params, plant):
        self.params = dict(params)
        self.config = resolve_rig(plant)
        self.plant = rig_plant(self.params, self.config)
        self.period = self.config['sample_time']
        self.voltage_limit = self.config['voltage_limit']
        self.reset_requested = False

    def check_command(self, command):
        """The voltage as a one-entry tuple, V; CommandError for a non-finite one or one beyond the supply's limit."""
        u = float(command[0])
        if not math.isfinite(u):
            raise CommandError(f'commands.u = {u!r} is not finite')
        if abs(u) > self.voltage_limit:
            raise CommandError(f'commands.u = {u:g} V is beyond plant.voltage_limit {self.voltage_limit:g} V')
        return (u,)

    def measure(self):
        """``((theta_m,), (omega_m,), (i_mean,))`` of t_k (rad, rad/s, A: the rig's current channel as the effort),
        and whether a pending reset took effect with it."""
        reset = self.reset_requested
        if reset:
            self.reset_requested = False
            self.plant.reset()
        s = self.plant.measure()
        return ((s.theta_m,), (s.omega_m,), (s.i_mean,)), reset

    def step(self, command, stamp_ns):
        """Hold ``command[0]`` (V) on (t_k, t_{k+1}]; acquisition sample k + 1 as the ``plant_state`` row, with the
        stamp (s) of the measurement the command answered."""
        u = float(command[0])
        s = self.plant.step(u)
        return (stamp_ns * 1e-9, s.t, s.theta_m, s.omega_m, s.u_a_mean, s.i_mean, u, s.i_true, s.omega_true)


class ExcitationCore:
    """The excitation of an identification experiment, answering each measurement with the next command.

    Parameters
    ----------
    values : dict
        The excitation source node's flat parameters (``excitation.*``, and ``motor.*`` for ``d_injection``).
    report : callable
        ``report(key, text)``: a fault to count and log (``rejected_measurement``).

    Notes
    -----
    :meth:`request_start` begins the schedule with the next measurement, :meth:`stop` returns to idle; idle, and
    after the schedule, the rest command is sent (0 V; the PMSM current loops at zero speed and i_d* = 0).
    """

    def __init__(self, values, report):
        from robust_control_ros.identification.excitation import InjectionLoop, VoltageSchedule
        from robust_control_ros.identification.scenarios import voltage_schedule
        self.config = excitation_settings(unflatten(values, 'excitation'))
        self.kind = self.config['kind']
        self.sample_time = self.config['sample_time']
        if self.kind == 'd_injection':
            from robust_control_ros.pmsm.params import MotorParams
            motor = MotorParams.from_mapping(unflatten(values, 'motor'), where='motor')
            self.source = InjectionLoop(motor, self.config)
            self.rest = (0.0, 0.0)
        else:
            self.source = VoltageSchedule(voltage_schedule(self.config, self.sample_time))
            self.rest = (0.0,)
        self._report = report
        self.start_requested = False

    @property
    def length(self):
        """Samples of the schedule."""
        return self.source.length

    @property
    def finished(self):
        return self.source.finished

    def request_start(self):
        """Begin the schedule with the next measurement: ``(True, text)``, or ``(False, why)`` if it runs."""
        if self.source.active or self.start_requested:
            return False, 'the excitation is already running'
        self.start_requested = True
        return True, f'{self.source.length} samples start with the next measurement'

    def stop(self):
        """Back to idle (rest command); ``(True, text)``."""
        was = self.source.active or self.start_requested
        self.start_requested = False
        self.source.active = False
        return True, 'stopped, rest command' if was else 'was idle'

    def answer(self, stamp_ns, measurement):
        """The command (a tuple, V) for the measurement stamped ``stamp_ns``, and the ``excitation_state`` row.

        A measurement that is not finite (or of the wrong size for the PMSM loops) is answered with the rest
        command and reported.
        """
        try:
            measurement = tuple(float(v) for v in measurement)
            if not all(math.isfinite(v) for v in measurement):
                raise CommandError(f'joint_states holds a non-finite value: {measurement}')
            if self.start_requested:
                self.start_requested = False
                self.source.start()
            command = self.source.update(stamp_ns * 1e-9, measurement)
        except CommandError as exc:
            self._report('rejected_measurement', f'{exc}; rest command sent')
            command = self.rest
        command = (float(command),) if not isinstance(command, tuple) else command
        row = (stamp_ns * 1e-9, 1.0 if self.source.active else 0.0, float(self.source.k), command[0],
               command[1] if len(command) > 1 else math.nan)
        return command, row

    def sample(self, stamp_ns, measurement, now_s=None, clock_ns=None):
        """The composed loop's call: ``(command, excitation_state row)`` (every measurement is answered)."""
        return self.answer(stamp_ns, measurement)

    def status(self):
        """What the node reports on /diagnostics besides faults."""
        return {'finished': 'true' if self.source.finished else 'false', 'k': int(self.source.k)}


def build_identification_cores(plant_values, controller_values, report):
    """The cores of a composed identification loop from the nodes' flat parameters.

    Parameters
    ----------
    plant_values, controller_values : dict
        The plant simulator's and the excitation source's parameters.
    report : callable
        ``report(node, key, text, error)`` (the loop's fault channel).

    Returns
    -------
    tuple
        ``(plant, controller, topics, safe, read)`` as :func:`robust_control_ros.ros.loop_worker.build_cores`
        takes them: the topic table is joint_states, plant_state, commands, excitation_state.
    """
    controller = ExcitationCore(controller_values, lambda key, text: report('controller', key, text, False))
    model = plant_values.get('plant.model')
    if model == 'dc_rig':
        plant = SimulatedRig(unflatten(plant_values, 'params'), unflatten(plant_values, 'plant'))
        safe = RIG_SAFE
        table = [('joint_states', 3 * len(topics.RIG_JOINT_NAMES)),
                 ('plant_state', len(topics.RIG_PLANT_STATE_LABELS)),
                 ('commands', len(topics.RIG_COMMAND_LABELS))]

        def read(stamp_ns):
            (position, velocity, effort), reset = plant.measure()
            return (*position, *velocity, *effort), position, reset, stamp_ns
    elif model == 'pmsm':      # the d-axis injection run on the package's PMSM
        from robust_control_ros.pmsm import topics as pmsm_topics
        from robust_control_ros.pmsm.configure import resolve_plant
        from robust_control_ros.pmsm.simulated_plant import SAFE, SimulatedPmsm
        plant = SimulatedPmsm(unflatten(plant_values, 'params'), resolve_plant(unflatten(plant_values, 'plant')),
                              lambda key, text: report('plant', key, text, False))
        safe = SAFE
        table = [('joint_states', len(pmsm_topics.JOINT_NAMES)),
                 ('plant_state', len(pmsm_topics.PLANT_STATE_LABELS)),
                 ('commands', len(pmsm_topics.COMMAND_LABELS))]

        def read(stamp_ns):
            position, reset = plant.measure()
            return position, position, reset, stamp_ns
    else:
        raise ValueError(f'no composed identification loop for plant.model {model!r}')
    table.append(('excitation_state', len(topics.EXCITATION_STATE_LABELS)))
    return plant, controller, table, safe, read
