"""The ``ros:`` section shared by the scenarios that run in lock-step over ROS 2 (PMSM, RA-PKM, ...).

Lock-step: the plant simulator publishes the sample of t_k, waits up to ``command_wait`` for the command
that answers it, and only then integrates the period; it stamps samples with its own time, so the loop over
DDS is the discrete loop of the batch runs exactly, and runs slower than the wall clock when a round trip
takes longer than a period (docs/interfaces.md).  ``command_wait`` below 0.8 of the period keeps real time
instead and holds a late command for one period.
"""
from robust_control_ros import config_values as cv
from robust_control_ros.errors import ConfigError

__all__ = ['KEYS', 'EXECUTIONS', 'DEFAULT_COMMAND_WAIT', 'DEFAULT_TIMEOUT', 'lockstep_settings', 'ros_period',
           'reset_start_time']

KEYS = ('namespace', 'case', 'command_wait', 'command_timeout', 'measurement_timeout', 'execution')
#: How the nodes run (docs/interfaces.md, "Execution modes"): one process each with topics in the loop, or one
#: process with one fixed-rate loop (``robust_control_ros.nodes.control_loop``).
EXECUTIONS = ('separate', 'composed')
#: The plant waits this long for each reply, s.
DEFAULT_COMMAND_WAIT = 0.25
#: Watchdog times of plant (commands) and controller (measurements), longer than any wait for a reply, s.
DEFAULT_TIMEOUT = 0.5


def lockstep_settings(raw, detail, where, *, namespace, period, extra_keys=()):
    """Check the common keys of a ``ros:`` section; return them with defaults and the raw section.

    Parameters
    ----------
    raw : dict or None
        The section as written.
    detail : object
        The system's checked scenario (``case(name)`` raises for an unknown case; ``cases[0]`` is the default).
    where : str
        Field prefix of error messages (``pmsm_s1.ros``).
    namespace : str
        Default ROS namespace.
    period : float
        Loop period, s (bounds the timeouts).
    extra_keys : tuple of str
        Further keys the system reads itself.

    Returns
    -------
    (dict, dict)
        ``namespace``, ``case``, ``execution``, ``command_wait``, ``command_timeout``, ``measurement_timeout``;
        and ``raw``.
    """
    raw = cv.section(raw or {}, where, optional=KEYS + tuple(extra_keys))
    ns = raw.get('namespace', namespace)
    if not (isinstance(ns, str) and ns.startswith('/') and len(ns) > 1):
        raise ConfigError(f'{where}.namespace', f'must be an absolute ROS namespace such as "{namespace}", got {ns!r}')
    case = str(raw.get('case', detail.cases[0].name))
    detail.case(case)  # raises, naming the known cases
    out = {'namespace': ns, 'case': case,
           'execution': cv.choice(raw.get('execution', 'separate'), f'{where}.execution', EXECUTIONS),
           'command_wait': cv.number(raw.get('command_wait', DEFAULT_COMMAND_WAIT), f'{where}.command_wait',
                                     lo=0.0, hi=1.0, lo_open=True, unit='s')}
    for key in ('command_timeout', 'measurement_timeout'):
        out[key] = cv.number(raw.get(key, DEFAULT_TIMEOUT), f'{where}.{key}', lo=period, hi=10.0, unit='s')
    return out, raw


def ros_period(scenario):
    """The loop period over ROS 2 of a scenario with a lock-step ``ros:`` section (``ros.tau``), s."""
    return scenario.ros['tau']


def reset_start_time(rows):
    """Plant time 0 once a plant reset by ``~/reset`` has published its first period (t = 0), else None.

    ``rows`` are the plant_state rows (stamp, t, …) received after the start requests.
    """
    return 0.0 if any(row[1] == 0.0 for row in rows) else None
