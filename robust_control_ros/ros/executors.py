"""The executor of the scenario runner and of every node: rclpy's events executor where this rclpy has one.

rclpy's ``SingleThreadedExecutor`` rebuilds its wait set in Python for every callback.  The runner records every
topic of a run, and on this project's 2-core machine that executor cost about 140 µs of CPU per recorded
message and lost 24 % of a 10,000 messages/s stream; a 1 kHz RA-PKM S1 run beside two CPU-bound processes
kept 4,143 of its 8,000 samples in the bag.  The events executor (``rclpy.experimental.EventsExecutor``, C++,
in the rclpy of the Kilted wheels) dispatches from a queue the middleware fills: about 60 µs per message, none
lost in either test (``robust-control bench``, docs/performance.md "Recording").  The nodes' loops spin the
same executor: a 1 kHz RA-PKM S1 run went from 0.43 to 0.74 of real time, a PMSM S1 run to 0.97 (docs/performance.md).
``ROBUST_CONTROL_EXECUTOR=single`` selects the plain executor everywhere (for comparison, or should the
experimental one misbehave on another rclpy); node processes inherit it from the runner's environment.
"""
import os

from rclpy.executors import SingleThreadedExecutor

__all__ = ['EXECUTOR_ENV', 'executor_kind', 'make_executor']

#: Environment variable that selects the executor: ``events`` (default where available) or ``single``.
EXECUTOR_ENV = 'ROBUST_CONTROL_EXECUTOR'


def executor_kind():
    """``'events'`` or ``'single'``: what :func:`make_executor` builds in this environment."""
    wanted = os.environ.get(EXECUTOR_ENV, 'events').strip().lower()
    if wanted == 'single':
        return 'single'
    try:
        from rclpy.experimental import EventsExecutor  # noqa: F401
    except ImportError:
        return 'single'
    return 'events'


def make_executor(context=None, kind=None):
    """A new executor for ``context`` (default: rclpy's default context), of ``kind`` or :func:`executor_kind`."""
    if (kind or executor_kind()) == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)
