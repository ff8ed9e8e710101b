"""Bookkeeping every device on the bus shares, whatever its protocol: intent, fault, hold, missed cycles.

A device is *commanded* only while the master wants it in operation (``intent == 'enabled'``), it has no
fault, no other device's fault holds it (``on_fault: stop_all``) and it reports that it is in operation.
Otherwise it receives its safe output every cycle.
"""
from robust_control_ros.can.faults import SILENT_KINDS, Fault

__all__ = ['Device']


class Device:
    """Base of :class:`~robust_control_ros.can.cia402.Cia402Drive` and :class:`~robust_control_ros.can.dbc.DbcBoard`.

    Subclasses set ``name``, ``master`` (MasterSettings) and implement the protocol; this class holds what
    the bridge's fault policy reads and writes.
    """

    kind = 'device'

    def reset_common(self):
        """Forget faults, intent and counters (before configure)."""
        self.fault = None
        self.held = False
        self.intent = 'disabled'
        self.reset_pending = False
        self.was_enabled = False
        self.enable_deadline = None
        self.missed_cycles = 0
        self.consecutive_missed = 0
        self.bad_frames = 0
        self.complete_time = None
        self.fresh = False
        self.command_units = None

    @property
    def in_operation(self):
        """True when the device reports that it follows commands (subclasses)."""
        raise NotImplementedError

    @property
    def dropped_sdo_responses(self):
        """SDO responses dropped because they answered no request (0 for a device without SDO)."""
        return 0

    @property
    def alive(self):
        """True while the device can be expected to answer (subclasses refine it)."""
        return not (self.fault is not None and self.fault.kind in SILENT_KINDS)

    @property
    def commanding(self):
        """True when the commands reach the device."""
        return self.intent == 'enabled' and self.fault is None and not self.held and self.in_operation

    @property
    def effective_intent(self):
        """The intent the device is driven towards: ``'stop'`` while faulted or held."""
        if self.fault is not None or self.held:
            return 'stop'
        return self.intent

    def trip(self, kind, detail, cycle, code=None):
        """Record a fault (the first one is kept until recover). Returns True if it is new."""
        if self.fault is not None:
            return False
        self.fault = Fault(kind, detail, cycle, code)
        self.was_enabled = False
        return True

    def request_enable(self, cycle):
        """Start (or restart) enabling: the device has :attr:`master.enable_timeout` to get there."""
        self.intent = 'enabled'
        self.was_enabled = False
        self.enable_deadline = cycle + self.master.cycles(self.master.enable_timeout)

    def clear_fault(self, cycle):
        """Forget the fault after an explicit recover request; a fault still present in the device is reset."""
        self.fault = None
        self.reset_pending = True
        self.consecutive_missed = 0
        self.was_enabled = False
        if self.intent == 'enabled':
            self.request_enable(cycle)

    def count_missed(self):
        """Book one cycle whose feedback was missing or complete; returns a fault tuple or None."""
        if self.alive and self.expects_feedback and not self.fresh:
            self.missed_cycles += 1
            self.consecutive_missed += 1
            if self.consecutive_missed >= self.master.max_missed_cycles:
                return ('feedback_lost', f'no feedback for {self.consecutive_missed} cycles', None)
        elif self.fresh:
            self.consecutive_missed = 0
        return None

    def follow_enable(self, cycle, state):
        """Faults of the enable sequence: refused (timeout) or lost (left operation by itself)."""
        if self.effective_intent != 'enabled':
            self.was_enabled = False
            return None
        if self.in_operation:
            self.was_enabled = True
            self.reset_pending = False
            self.enable_deadline = None
            return None
        if self.was_enabled:
            return ('enable_lost', f'left operation for {state}', None)
        if self.enable_deadline is not None and cycle >= self.enable_deadline:
            return ('enable_refused', f'still {state} after {self.master.enable_timeout:g} s', None)
        return None
