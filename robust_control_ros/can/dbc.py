"""The duty / speed / current board profile, described by a DBC file and coded with cantools.

A low-cost motor board (the boom barrier's unidirectional driver, paper Sec. V-A) does not speak
CANopen: its vendor publishes a DBC file. This profile needs two messages of that file:

* a **command** (master → board) with the signals ``DUTY`` (δ ∈ [0, 1], the on-fraction of one PWM period,
  paper eq. (13)), ``ENABLE``, ``FAULT_RESET`` (rising edge) and ``COUNTER`` (4 bits, +1 per command);
* a **feedback** (board → master) with ``THETA_M`` (rad), ``OMEGA_M`` (rad/s), ``I_A`` (A, mean of the last
  period), the status bits ``READY``, ``ENABLED``, ``FAULT``, ``OVERCURRENT`` and ``COUNTER`` (the counter of
  the command it answers, so the master can tell a fresh reply from a stale one).

The controller's measurement is (θ_m, ω_m) at each period start; the board adds i_a and the status. A minimal
board would carry only δ, ω_m, i_a and the status, but the controller and ``<ns>/joint_states`` need the motor angle, so
the feedback carries it (a 24-bit encoder count, 2π/4096 rad each).

``config/can/barrier_board.dbc`` is the file for the barrier's driver.
"""
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from robust_control_ros.can.device import Device
from robust_control_ros.errors import ConfigError

__all__ = ['COMMAND_SIGNALS', 'FEEDBACK_SIGNALS', 'COUNTER_MODULUS', 'BoardFeedback', 'BoardCommand', 'BoardProfile',
           'load_profile', 'DbcBoard']

#: Signals the command message must have.
COMMAND_SIGNALS = ('DUTY', 'ENABLE', 'FAULT_RESET', 'COUNTER')
#: Signals the feedback message must have.
FEEDBACK_SIGNALS = ('THETA_M', 'OMEGA_M', 'I_A', 'READY', 'ENABLED', 'FAULT', 'OVERCURRENT', 'COUNTER')
#: The command counter runs modulo this.
COUNTER_MODULUS = 16


@dataclass(frozen=True)
class BoardFeedback:
    """One decoded feedback frame: θ_m (rad), ω_m (rad/s), i_a (A), status bits, echoed counter."""

    theta_m: float
    omega_m: float
    i_a: float
    ready: bool
    enabled: bool
    fault: bool
    overcurrent: bool
    counter: int


@dataclass(frozen=True)
class BoardCommand:
    """One decoded command frame (what the simulated board receives)."""

    duty: float
    enable: bool
    fault_reset: bool
    counter: int


class BoardProfile:
    """Encoder/decoder of the two messages of a duty / speed / current board.

    Use :func:`load_profile`, which checks the DBC file and caches the parsed database.

    Attributes
    ----------
    command_id, feedback_id : int
        CAN identifiers of the two messages.
    command_length, feedback_length : int
        Their data lengths, bytes; a frame of any other length is refused (:meth:`decode_feedback`).
    duty_resolution : float
        Step of the DUTY signal.
    """

    def __init__(self, command, feedback):
        self._command = command
        self._feedback = feedback
        self.command_id = command.frame_id
        self.feedback_id = feedback.frame_id
        self.command_length = command.length
        self.feedback_length = feedback.length
        self.duty_resolution = command.get_signal_by_name('DUTY').scale

    # ------------------------------------------------------------------ master side
    def encode_command(self, duty, enable, fault_reset, counter):
        """Command frame data for duty δ, the enable and fault-reset bits and the counter (mod 16)."""
        return self._command.encode({'DUTY': float(duty), 'ENABLE': int(bool(enable)),
                                     'FAULT_RESET': int(bool(fault_reset)), 'COUNTER': counter % COUNTER_MODULUS},
                                    strict=True)

    def decode_feedback(self, data):
        """:class:`BoardFeedback` of a feedback frame.

        Raises
        ------
        ValueError
            If ``data`` does not have the message's length (the bridge then faults the board).
        """
        if len(data) != self.feedback_length:
            raise ValueError(f'feedback frame of {len(data)} bytes, the DBC says {self.feedback_length}')
        s = self._feedback.decode(bytes(data), decode_choices=False)
        return BoardFeedback(float(s['THETA_M']), float(s['OMEGA_M']), float(s['I_A']), bool(s['READY']),
                             bool(s['ENABLED']), bool(s['FAULT']), bool(s['OVERCURRENT']), int(s['COUNTER']))

    # ------------------------------------------------------------------ board side (simulation)
    def decode_command(self, data):
        """:class:`BoardCommand` of a command frame; ValueError for a wrong length."""
        if len(data) != self.command_length:
            raise ValueError(f'command frame of {len(data)} bytes, the DBC says {self.command_length}')
        s = self._command.decode(bytes(data), decode_choices=False)
        return BoardCommand(float(s['DUTY']), bool(s['ENABLE']), bool(s['FAULT_RESET']), int(s['COUNTER']))

    def encode_feedback(self, theta_m, omega_m, i_a, *, ready, enabled, fault, overcurrent, counter):
        """Feedback frame data; values beyond a signal's range are clamped to it (a saturated sensor)."""
        values = {'THETA_M': theta_m, 'OMEGA_M': omega_m, 'I_A': i_a}
        for name, value in values.items():
            signal = self._feedback.get_signal_by_name(name)
            values[name] = min(max(float(value), signal.minimum), signal.maximum)
        values.update(READY=int(ready), ENABLED=int(enabled), FAULT=int(fault), OVERCURRENT=int(overcurrent),
                      COUNTER=counter % COUNTER_MODULUS)
        return self._feedback.encode(values, strict=True)


def load_profile(path, command_message, feedback_message, where='board'):
    """The :class:`BoardProfile` of the two named messages of the DBC file ``path``.

    Raises
    ------
    ConfigError
        Naming ``f'{where}.dbc'`` for a file cantools cannot read, ``f'{where}.command_message'`` /
        ``f'{where}.feedback_message'`` for a missing message or a missing signal of the profile.
    """
    return _load(str(Path(path)), command_message, feedback_message, where)


@lru_cache(maxsize=32)
def _load(path, command_message, feedback_message, where):
    import cantools
    try:
        db = cantools.database.load_file(path, strict=True)
    except Exception as exc:  # cantools raises several parser error types
        raise ConfigError(f'{where}.dbc', f'{Path(path).name} is not a readable DBC file: {exc}') from None
    messages = {}
    for field, name, signals in (('command_message', command_message, COMMAND_SIGNALS),
                                 ('feedback_message', feedback_message, FEEDBACK_SIGNALS)):
        if not isinstance(name, str):
            raise ConfigError(f'{where}.{field}', f'must be a message name, got {name!r}')
        try:
            message = db.get_message_by_name(name)
        except KeyError:
            raise ConfigError(f'{where}.{field}', f'{Path(path).name} has no message {name!r} '
                                                  f'(it has {", ".join(m.name for m in db.messages)})') from None
        have = {s.name for s in message.signals}
        missing = [s for s in signals if s not in have]
        if missing:
            raise ConfigError(f'{where}.{field}', f'message {name} lacks the signals {", ".join(missing)}')
        if message.is_extended_frame:
            raise ConfigError(f'{where}.{field}', f'message {name} has a 29-bit identifier; the bridge uses 11-bit ones')
        messages[field] = message
    if messages['command_message'].frame_id == messages['feedback_message'].frame_id:
        raise ConfigError(f'{where}.feedback_message', 'has the same CAN id as the command message')
    return BoardProfile(messages['command_message'], messages['feedback_message'])


class DbcBoard(Device):
    """Master side of one duty / speed / current board: command frame, feedback, status and faults.

    The board has no SYNC: every cycle the bridge sends one command frame, and the board answers it with a
    feedback frame that echoes the command's counter (a reply with another counter is stale and ignored).
    States (from the status bits): ``'NOT READY'``, ``'READY'``, ``'ENABLED'``, ``'FAULT'``.

    Parameters
    ----------
    config : BoardConfig
    master : MasterSettings
    where : str
        Field prefix for errors (``'can.boards[0]'``).
    """

    kind = 'dbc'

    def __init__(self, config, master, where='board'):
        self.config = config
        self.name = config.name
        self.master = master
        self.where = where
        self.profile = load_profile(config.dbc, config.command_message, config.feedback_message, where)
        self.command_id = self.profile.command_id
        self.feedback_id = self.profile.feedback_id
        self.reset_runtime()

    def reset_runtime(self):
        """Forget everything learnt from the bus."""
        self.reset_common()
        self.feedback = None
        self.state = 'UNKNOWN'
        self.counter = 0
        self.last_reply = None
        self.awaiting_since = None
        self.armed = False
        self.fault_reset_sent = False
        self.duty_sent = 0.0
        self._got = False

    @property
    def in_operation(self):
        """The board reports ENABLED."""
        return self.state == 'ENABLED'

    @property
    def stopped(self):
        """The board no longer drives the motor."""
        return self.state != 'ENABLED'

    @property
    def expects_feedback(self):
        """Whether the bridge waits for this board's reply (it answers every command while alive)."""
        return self.armed and self.alive

    @property
    def complete(self):
        """The reply to this cycle's command arrived."""
        return self._got

    def frame_handlers(self):
        """CAN id -> handler(msg, now)."""
        return {self.feedback_id: self.on_feedback}

    def on_feedback(self, msg, now):
        """Decode a reply; fault the board for a frame of the wrong length."""
        try:
            feedback = self.profile.decode_feedback(msg.data)
        except ValueError as exc:
            self.bad_frames += 1
            return ('bad_frame', f'feedback (0x{msg.arbitration_id:03X}): {exc}', None)
        self.last_reply = now
        self.awaiting_since = None
        if feedback.counter != self.counter % COUNTER_MODULUS:
            return None                                   # a late reply to an earlier command
        self.feedback = feedback
        self._got = True
        if self.complete_time is None:
            self.complete_time = now
        return None

    def begin_cycle(self):
        """A new command follows: forget the last reply's freshness."""
        self._got = False
        self.complete_time = None

    def check_command(self, value):
        """The duty δ, or the reason it is beyond the limits (a str)."""
        lo, hi = self.config.duty_min, self.config.duty_max
        if not lo <= value <= hi:
            return f'duty {value:g} outside [{lo:g}, {hi:g}]'
        return value

    def control_frame(self):
        """(CAN id, data) of this cycle's command: duty and enable while commanded, else off."""
        intent = self.effective_intent
        reset = False
        if intent == 'enabled' and self.reset_pending and self.state == 'FAULT':
            reset = not self.fault_reset_sent         # a rising edge, then low again
        self.fault_reset_sent = reset
        enable = intent == 'enabled' and self.state != 'FAULT'
        if self.commanding and self.command_units is not None:
            duty = self.command_units
        else:
            self.command_units = None
            duty = 0.0
        self.counter = (self.counter + 1) % COUNTER_MODULUS
        self.duty_sent = duty
        if self.awaiting_since is None:
            self.awaiting_since = time.perf_counter()
        return self.command_id, self.profile.encode_command(duty, enable, reset, self.counter)

    def end_cycle(self, cycle):
        """After the reply window: missed cycles, state from the status bits, board faults, enable timing."""
        self.fresh = self.complete
        found = [self.count_missed()]
        if self.fresh:
            f = self.feedback
            self.state = 'FAULT' if f.fault else 'ENABLED' if f.enabled else 'READY' if f.ready else 'NOT READY'
            if f.fault and not self.reset_pending:
                found.append(('board_fault', 'overcurrent' if f.overcurrent else 'status FAULT', None))
        found.append(self.follow_enable(cycle, self.state))
        return [x for x in found if x is not None]

    def check_timeout(self, now):
        """No reply at all within :attr:`BoardConfig.timeout` of a command: (kind, detail, code) or None.

        The board only speaks when spoken to, so the silence counts from the first command left unanswered,
        not from the last reply (a bridge that was not cycling for a while has not lost its board)."""
        if not self.armed or self.awaiting_since is None:
            return None
        silence = now - self.awaiting_since
        if silence > self.config.timeout:
            return ('heartbeat_lost', f'no reply for {silence:.3f} s (timeout {self.config.timeout:g} s)', None)
        return None

    def position(self):
        """Motor angle θ_m, rad."""
        return self.feedback.theta_m if self.feedback else 0.0

    def velocity(self):
        """Motor speed ω_m, rad/s."""
        return self.feedback.omega_m if self.feedback else 0.0

    def effort(self):
        """Motor torque k_t i_a, N·m (0 without a torque constant)."""
        return self.config.torque_constant * self.feedback.i_a if self.feedback else 0.0

    def current(self):
        """Mean armature current of the last period, A."""
        return self.feedback.i_a if self.feedback else 0.0

    def status_fields(self):
        """(NMT state, state, last EMCY) for the device status: boards have neither NMT nor EMCY."""
        return None, self.state, None
