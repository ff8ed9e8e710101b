"""What the ``can_bridge`` node's models of the systems share (:mod:`robust_control_ros.nodes.can_bridge`).

A CAN model (:class:`robust_control_ros.systems.CanModel`, one in each system's module of
:mod:`robust_control_ros.ros.plants`) maps the bridge's :class:`~robust_control_ros.can.bridge.Feedback` (SI units,
device order) onto the ``joint_states`` the system's controller reads, decodes the controller's ``commands`` into
one value per device, and — with ``can.simulate`` — builds the simulated devices with the scenario's plant behind
them and publishes that plant's ground truth on ``plant_state`` with the labels of
``robust_control_ros.<system>.topics``, so the run summaries of ``plant_simulator`` runs work unchanged.

The simulated devices step their plant in their own receive thread (one period per SYNC or board command).
The plant is wrapped (:mod:`robust_control_ros.can.device_host`) so that every step leaves a record (plant time
t_k before the step, the state at t_k, what was applied over [t_k, t_k + T)); the node pairs a record with the
stamp of the ``joint_states`` that carried the measurement of the same t_k and publishes it after the cycle, as
``plant_simulator`` does.

Models hold ``period``, ``command_timeout``, ``safe_command``, ``names`` (device order) and
``describe()``, ``decode_command(msg)``, ``joint_row(feedback)`` (the ``joint_states`` sample, flat),
``controller_input(feedback)``, ``joint_state(feedback, stamp_ns)``, ``simulated_devices(bus_config)``,
``reset()``, ``plant_state_rows(stamps)``.

With ``can.simulate: process`` the devices run in the ``sim_drives`` process
(:class:`~robust_control_ros.can.device_host.DeviceHost`): the bridge's model then simulates nothing and
publishes no ``plant_state``.
"""
from robust_control_ros import systems
from robust_control_ros.errors import ConfigError

__all__ = ('time_key', 'remember_stamp', 'stamped_rows', 'can_model')


def time_key(t):
    """Plant time t (s) as an integer key in ns (a record and a measurement of the same t_k meet on it)."""
    return int(round(t * 1e9))


def remember_stamp(stamps, recorder, stamp_ns):
    """Pair the plant time of the devices' last sample (``recorder.measured_t``) with the stamp of the measurement
    that carried it, in ``stamps`` (time key -> stamp, s; the oldest half dropped beyond 1000 entries)."""
    measured_t = recorder.measured_t
    if measured_t is None:
        return
    stamps[time_key(measured_t)] = stamp_ns * 1e-9
    if len(stamps) > 1000:
        for key in sorted(stamps)[:500]:
            del stamps[key]


def stamped_rows(recorder, stamps):
    """The rows ``[stamp, *row]`` of the plant steps ``recorder`` took since the last call whose measurement was
    published (``stamps``: time key -> stamp s, by :func:`remember_stamp`; the entries used are removed).  A step
    whose measurement carried no stamp is dropped."""
    out = []
    for t, row in recorder.take():
        stamp = stamps.pop(time_key(t), None)
        if stamp is not None:
            out.append([stamp, *row])
    return out


def can_model(node, values):
    """The bridge model of the scenario's ``plant.model`` (ConfigError naming it if the bridge has none).

    Which system has which bridge model is the registry's (:func:`robust_control_ros.systems.can_models`).
    """
    name = values.get('plant.model')
    models = systems.can_models()
    if name not in models:
        raise ConfigError('plant.model', f'the CAN bridge has no model for {name!r} (available: {", ".join(models)})')
    return systems.resolve(models[name])(node, values)
