"""A controller node's first step with each measurement: the supervisor's decision, refusals counted.

The rules are :class:`robust_control_ros.supervision.ControlSupervisor`'s (no rclpy there); this adds what only a
node has: its ROS clock, in the measurement stamps' time base, and its /diagnostics.
"""


def screen_measurement(node, supervisor, diagnostics, stamp_ns, now_s, valid):
    """Ask ``supervisor`` about the measurement stamped ``stamp_ns`` that arrived at ``now_s``.

    Parameters
    ----------
    node : rclpy.node.Node
        The controller node (its clock is the receiver's clock of the future-stamp rule).
    supervisor : robust_control_ros.supervision.ControlSupervisor
    diagnostics : robust_control_ros.ros.diagnostics.DiagnosticsReporter
        A refused stamp is counted and logged here (WARN ``duplicate_stamp``, ``out_of_order_stamp``,
        ``future_stamp``).
    stamp_ns : int
        The measurement's ``header.stamp``, ns.
    now_s : float
        Local monotonic time of arrival, s.
    valid : bool
        The node could use the message (finite, complete).

    Returns
    -------
    (Decision or None, int)
        The decision (None: refused, answer nothing) and the node's ROS clock at arrival, ns.
    """
    clock_ns = node.get_clock().now().nanoseconds
    decision = supervisor.measurement(stamp_ns * 1e-9, now_s, valid=valid, clock_s=clock_ns * 1e-9)
    if decision.action == 'refuse':     # a copy, an old or an impossible stamp: not answered
        diagnostics.fault(decision.fault, decision.message)
        return None, clock_ns
    return decision, clock_ns
