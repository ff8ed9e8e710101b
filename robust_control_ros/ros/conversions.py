"""numpy <-> ROS message conversion for command vectors, joint states and stamps.

The receiving side is where bad data is stopped (ARCHITECTURE.md, "Safety and bad input"): every
``from_*`` function returns a clean float64 array or raises
:class:`~robust_control_ros.errors.CommandError` with a message naming the field and the entry,
which the node reports on ``/diagnostics`` before falling back to its safe output.

Labelled vectors (``<ns>/commands``, labelled ``controller_state``) use ``std_msgs/Float64MultiArray``
with this convention: exactly one ``layout.dim`` entry, ``label`` the comma-separated entry names
in order (``'delta'``, ``'v_d,v_q'``), ``size`` = ``stride`` = number of entries,
``data_offset`` 0.  ``ros2 topic echo`` then shows what each number is.
"""
import array
import math

import numpy as np
from builtin_interfaces.msg import Time
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from robust_control_ros.errors import CommandError

__all__ = ['to_multiarray', 'labels_of', 'from_multiarray', 'stamp_to_ns', 'ns_to_stamp', 'to_joint_state',
           'from_joint_state']

_NS_PER_S = 1_000_000_000


def _label_list(labels):
    if isinstance(labels, str):
        return [part.strip() for part in labels.split(',')] if labels else []
    return [str(label) for label in labels]


def _float_array(values):
    """``array.array('d')`` of ``values``: rclpy's type for float64[], assigned without per-item checks."""
    vec = np.ascontiguousarray(values, dtype=np.float64).ravel()
    out = array.array('d')
    out.frombytes(vec.tobytes())
    return out


def to_multiarray(values, labels):
    """Pack a vector into a labelled ``Float64MultiArray``.

    Parameters
    ----------
    values : array_like, shape (n,)
        Entries, in the units the receiving interface documents.
    labels : sequence of str or str
        Entry names, one per value (``['v_d', 'v_q']`` or ``'v_d,v_q'``); no name may contain a
        comma.

    Returns
    -------
    std_msgs.msg.Float64MultiArray

    Raises
    ------
    CommandError
        If the number of labels differs from the number of values or a label contains a comma.
    """
    data = _float_array(values)
    names = _label_list(labels)
    if isinstance(labels, (list, tuple)) and any(',' in name for name in names):
        raise CommandError(f'labels: entry names must not contain commas, got {names}')
    if len(names) != len(data):
        raise CommandError(f'labels: {len(names)} names ({",".join(names)}) for {len(data)} values')
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=','.join(names), size=len(data), stride=len(data))]
    msg.layout.data_offset = 0
    msg.data = data
    return msg


def labels_of(msg):
    """Entry names of a ``Float64MultiArray`` packed by :func:`to_multiarray` (``[]`` if unlabelled), or of
    the samples of a batch (:func:`robust_control_ros.records.multiarray_rows`)."""
    from robust_control_ros.records import multiarray_rows
    return [label.strip() for label in multiarray_rows(msg)[0]]


def from_multiarray(msg, expected_len, field='command', labels=None):
    """Unpack and check a ``Float64MultiArray`` vector.

    Parameters
    ----------
    msg : std_msgs.msg.Float64MultiArray
        Received message.
    expected_len : int
        Number of entries the receiver needs.
    field : str, optional
        Name used in error messages (e.g. ``'command'``, ``'reference'``).
    labels : sequence of str or str, optional
        Expected entry names; when given and the message is labelled, the labels must match,
        which catches a controller wired to the wrong plant.

    Returns
    -------
    numpy.ndarray, shape (expected_len,)
        A float64 copy of the entries.

    Raises
    ------
    CommandError
        Wrong length, mismatched labels, or a NaN/infinite entry (the message names the entry).
    """
    data = np.array(msg.data, dtype=np.float64)
    names = _label_list(labels) if labels is not None else None
    if data.shape != (expected_len,):
        expected = f' ({",".join(names)})' if names else ''
        raise CommandError(f'{field}: expected {expected_len} entries{expected}, got {data.size}')
    if names is not None:
        got = labels_of(msg)
        if got and got != names:
            raise CommandError(f'{field}: entries are {",".join(got)}, expected {",".join(names)}')
    if not np.isfinite(data).all():
        raise CommandError(_non_finite_message(field, data, names))
    return data


def _non_finite_message(field, data, names=None):
    bad = int(np.flatnonzero(~np.isfinite(data))[0])
    what = 'NaN' if math.isnan(data[bad]) else 'infinite'
    name = f' ({names[bad]})' if names and bad < len(names) else ''
    count = int(np.count_nonzero(~np.isfinite(data)))
    more = f' ({count} non-finite entries)' if count > 1 else ''
    return f'{field}[{bad}]{name} is {what}{more}'


def stamp_to_ns(stamp):
    """Nanoseconds of a ``builtin_interfaces/Time`` (``sec * 1e9 + nanosec``), as an exact int."""
    return int(stamp.sec) * _NS_PER_S + int(stamp.nanosec)


def ns_to_stamp(ns):
    """``builtin_interfaces/Time`` of an integer number of nanoseconds (``nanosec`` in [0, 1e9))."""
    sec, nanosec = divmod(int(ns), _NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def _stamp(stamp):
    if isinstance(stamp, Time):
        return stamp
    if isinstance(stamp, (int, np.integer)):
        return ns_to_stamp(stamp)
    to_msg = getattr(stamp, 'to_msg', None)        # rclpy.time.Time
    if to_msg is not None:
        return to_msg()
    raise TypeError(f'stamp: expected builtin_interfaces/Time, rclpy Time or int ns, '
                    f'got {type(stamp).__name__}')


def to_joint_state(stamp, names, position, velocity=None, effort=None):
    """Build a ``sensor_msgs/JointState``.

    Parameters
    ----------
    stamp : builtin_interfaces.msg.Time, rclpy.time.Time or int
        Measurement time (an int is nanoseconds).
    names : sequence of str
        Joint names.
    position, velocity, effort : array_like, shape (len(names),), optional
        Joint positions (rad or m), velocities (rad/s or m/s), efforts (N m or N); velocity and
        effort may be omitted (sent empty, as the message definition allows).

    Returns
    -------
    sensor_msgs.msg.JointState

    Raises
    ------
    CommandError
        If a vector's length differs from the number of names.
    """
    names = [str(name) for name in names]
    msg = JointState()
    msg.header.stamp = _stamp(stamp)
    msg.name = names
    for attr, values in (('position', position), ('velocity', velocity), ('effort', effort)):
        if values is None:
            continue
        data = _float_array(values)
        if len(data) != len(names):
            raise CommandError(f'joint_state.{attr}: {len(data)} values for {len(names)} joints')
        setattr(msg, attr, data)
    return msg


def from_joint_state(msg, names, field='joint_states', *, require_velocity=False):
    """Extract the named joints of a ``sensor_msgs/JointState``, in the order of ``names``.

    Parameters
    ----------
    msg : sensor_msgs.msg.JointState
        Received message; it may list more joints than needed, in any order.
    names : sequence of str
        Joints the receiver needs.
    field : str, optional
        Name used in error messages (the topic, by default).
    require_velocity : bool, optional
        The receiver needs the velocities: an empty ``velocity`` is refused.

    Returns
    -------
    position : numpy.ndarray, shape (len(names),)
    velocity : numpy.ndarray or None
        None if the message carries no velocities (an empty array, as the message allows).
    effort : numpy.ndarray or None
        None if the message carries no efforts.

    Raises
    ------
    CommandError
        A needed joint is missing, a joint is listed twice, a non-empty vector's length differs
        from the number of names, a needed entry is NaN/infinite, or velocities are required and missing.
    """
    msg_names = list(msg.name)
    index = {name: i for i, name in enumerate(msg_names)}
    if len(index) != len(msg_names):
        dup = sorted({n for n in msg_names if msg_names.count(n) > 1})
        raise CommandError(f'{field}: joint(s) listed twice: {", ".join(dup)}')
    missing = [name for name in names if name not in index]
    if missing:
        raise CommandError(f'{field}: missing joint(s) {", ".join(missing)} '
                           f'(message has {", ".join(msg_names) or "none"})')
    rows = [index[name] for name in names]
    out = []
    for attr in ('position', 'velocity', 'effort'):
        values = np.asarray(getattr(msg, attr), dtype=np.float64)
        if values.size == 0 and attr != 'position' and not (require_velocity and attr == 'velocity'):
            out.append(None)
            continue
        if values.size != len(msg_names):
            raise CommandError(f'{field}.{attr}: {values.size} values for {len(msg_names)} joint names')
        picked = values[rows]
        if not np.isfinite(picked).all():
            raise CommandError(_non_finite_message(f'{field}.{attr}', picked, list(names)))
        out.append(picked)
    return tuple(out)
