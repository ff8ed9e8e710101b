"""Which recorded signal feeds which role of an estimator: names from the plants' topic layouts.

The barrier and PMSM simulators publish their ground truth as labelled arrays (``plant_state``, see
``robust_control_ros.barrier.topics`` and ``robust_control_ros.pmsm.topics``).  The estimators read the same
labels, so a bag of those topics, a batch log or a node's sample can be fed without renaming.

Timing of the plant_state rows (what ``input_delay_samples`` must say about them):

* barrier ``plant_state`` row k: ``omega_m`` at t_k, ``u_a_mean`` and ``i_mean`` the means over
  [t_k, t_k + T).  For the speed problem the voltage of row k is ``u[k+1]`` (d = 1); for the electrical
  problem current and voltage are means over the same interval, for which (11) holds with d = 0 (the
  averaging acts like a delay inside the sample, see :mod:`~robust_control_ros.estimation.rig`).
* PMSM ``plant_state`` row k: state at t_k, ``u_d``, ``u_q`` applied over [t_k, t_k + τ): d = 1.
* the identification rig of this package (lab acquisition of [BB] §IV-B): voltage, current and speed
  sampled together at t_k − Δ; the voltage read is the one held on (t_{k−1}, t_k]: d = 0.
"""
from robust_control_ros.barrier.topics import PLANT_STATE_LABELS as BARRIER_LABELS
from robust_control_ros.errors import ConfigError
from robust_control_ros.pmsm.topics import PLANT_STATE_LABELS as PMSM_LABELS

__all__ = ['BARRIER_FIELDS', 'PMSM_FIELDS', 'OPTIONAL_KEYS', 'default_fields', 'roles_from_record']

#: role -> label of a barrier plant_state row (also the rig's record keys).
BARRIER_FIELDS = {'t': 't', 'voltage': 'u_a_mean', 'current': 'i_mean', 'speed': 'omega_m'}
#: role -> label of a PMSM plant_state row; ``omega`` is mechanical (times the pole pairs for ω_el).
PMSM_FIELDS = {'t': 't', 'u_d': 'u_d', 'u_q': 'u_q', 'i_d': 'i_d', 'i_q': 'i_q', 'omega': 'omega'}
#: optional per-sample entries of a record or sample: flag bits (``FLAG_*`` of
#: :mod:`~robust_control_ros.estimation.codes`) and sequence numbers.
OPTIONAL_KEYS = ('flags', 'seq')

assert set(BARRIER_FIELDS.values()) <= set(BARRIER_LABELS), 'barrier topic labels changed'
assert set(PMSM_FIELDS.values()) <= set(PMSM_LABELS), 'PMSM topic labels changed'


def default_fields(plant_model):
    """role -> record key for ``plant_model`` (DC problems read barrier labels, pmsm_dq the PMSM ones)."""
    return dict(PMSM_FIELDS) if plant_model == 'pmsm_dq' else dict(BARRIER_FIELDS)


def roles_from_record(record, plant_model, fields=None, pole_pairs=1, required=()):
    """``(t, {role: array}, flags, seq)`` from a record mapping of labelled arrays.

    Parameters
    ----------
    record : dict
        label -> array (a plant_state log, a rig record, a bag's arrays).
    plant_model : str
    fields : dict, optional
        role -> label overrides (e.g. ``{'voltage': 'u_cmd'}``).
    pole_pairs : int
        For ``pmsm_dq``: ω_el = pole_pairs · record[fields['omega']] unless the record has ``omega_el``.
    required : sequence of str
        Roles that must be present.

    Raises
    ------
    ConfigError
        Naming ``record.<label>`` for a missing signal.
    """
    names = default_fields(plant_model)
    names.update(fields or {})
    if names['t'] not in record:
        raise ConfigError(f'record.{names["t"]}', 'is required (sample times, s)')
    out = {}
    for role, label in names.items():
        if role == 't':
            continue
        if label in record:
            out[role] = record[label]
    if plant_model == 'pmsm_dq':
        if 'omega_el' in record:
            out['omega_el'] = record['omega_el']
        elif 'omega' in out:
            import numpy as np
            out['omega_el'] = np.asarray(out['omega'], dtype=float) * pole_pairs
        out.pop('omega', None)
    for role in required:
        if role not in out:
            label = names.get(role, role)
            raise ConfigError(f'record.{label}', f'is required for {plant_model} (role {role})')
    return record[names['t']], out, record.get('flags'), record.get('seq')
