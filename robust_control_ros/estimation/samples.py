"""Sample assembly: input-delay alignment, gaps and bad samples (the package's rules; docs/interfaces.md, "Parameter
estimation").

Convention: ``u[k]`` is the voltage held on ``(t_{k−1}, t_k]`` and ``u[k] = voltage_field(k − d)``
with ``d = input_delay_samples``.  Both the batch path (:func:`align_record`) and the online path
(:class:`SampleGate`) produce *aligned entries*: entry k holds the measured currents/speed of sample k and
the voltage of sample k − d, each with its own validity.  A flag on the voltage field travels with the
voltage (flags on the voltage field are delayed by d together with the voltage), so a
regression row is rejected exactly when one of the samples it uses is bad.

Rules applied here: non-finite values (NONFINITE_INPUT), dropped samples (GAP, a new segment),
duplicate or out-of-order samples (OUT_OF_ORDER, dropped), timing jitter (JITTER), voltage saturation and
current clipping by flag or limit (SATURATION, CLIPPING), and the plant models' own rules (ZERO_CURRENT only
for a commanded voltage: a measured terminal voltage keeps the model valid; ROTOR_NOT_LOCKED; STICTION for the Coulomb
extension).
"""
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from robust_control_ros.estimation import codes

__all__ = ['VOLTAGE_ROLES', 'CURRENT_ROLES', 'AlignedRecord', 'align_record', 'SampleGate']

VOLTAGE_ROLES = ('voltage', 'u_d', 'u_q')
CURRENT_ROLES = ('current', 'i_d', 'i_q')


@dataclass(frozen=True, eq=False)
class AlignedRecord:
    """A recorded stream after alignment and validation (offline path).

    Attributes
    ----------
    t : numpy.ndarray
        Sample times of the kept samples (out-of-order ones dropped), s.
    data : dict
        role -> aligned array (voltages shifted by d).
    valid : numpy.ndarray of bool
        Entry usable (all roles valid, model rules passed).
    segments : list of (int, int)
        ``[start, stop)`` index ranges of consecutive valid entries without a gap.
    rejected : dict
        Warning code -> number of samples rejected for it (GAP counts gap events).
    n_samples : int
        Samples in the input, before dropping.
    delay : int
        The d used.
    """

    t: np.ndarray
    data: dict
    valid: np.ndarray
    segments: list
    rejected: dict
    n_samples: int
    delay: int

    @property
    def gaps(self):
        return self.rejected.get(codes.GAP, 0)


def _flags_array(flags, n):
    if flags is None:
        return np.zeros(n, dtype=np.int64)
    f = np.asarray(flags)
    if f.shape != (n,):
        raise ValueError(f'flags must have one entry per sample ({n}), got shape {f.shape}')
    f = np.where(np.isfinite(f.astype(float)), f.astype(float), codes.FLAG_INVALID)
    return f.astype(np.int64)


def align_record(t, signals, *, sample_time, tolerance, delay, roles, limits=None, flags=None, seq=None,
                 model_rules=None):
    """Validate and align a record (first step of the offline fit).

    Parameters
    ----------
    t : array_like
        Sample times, s.
    signals : dict
        role -> array of the same length as ``t`` (roles such as ``'voltage'``, ``'current'``, ``'speed'``).
    sample_time, tolerance : float
        T_s (s) and the relative tolerance on a record's sample time.
    delay : int
        d, input delay in samples.
    roles : sequence of str
        The roles the model uses (all must be present in ``signals``).
    limits : dict, optional
        ``u_sat`` and ``i_clip`` (None: no limit).
    flags, seq : array_like, optional
        Per-sample flag bits (``FLAG_*`` of :mod:`~robust_control_ros.estimation.codes`) and sequence numbers.
    model_rules : callable, optional
        ``model_rules(data, valid_by_role) -> {code: bool mask}`` of entries the model rejects.

    Returns
    -------
    AlignedRecord
    """
    t = np.asarray(t, dtype=float)
    n0 = t.size
    limits = limits or {}
    rejected = {code: 0 for code in codes.REJECTIONS}
    arrays = {}
    for role in roles:
        a = np.asarray(signals[role], dtype=float)
        if a.shape != (n0,):
            raise ValueError(f'signal {role!r} must have one entry per sample ({n0}), got shape {a.shape}')
        arrays[role] = a
    f = _flags_array(flags, n0)
    # 1. duplicates / out of order: drop (t or seq not above every earlier one)
    key = np.asarray(seq, dtype=float) if seq is not None else t
    finite_key = np.where(np.isfinite(key), key, -np.inf)
    running = np.maximum.accumulate(np.concatenate(([-np.inf], finite_key[:-1])))
    keep = (finite_key > running) & np.isfinite(key)
    if n0:
        keep[0] = np.isfinite(key[0])
    rejected[codes.OUT_OF_ORDER] = int(np.count_nonzero(~keep))
    t = t[keep]
    arrays = {r: a[keep] for r, a in arrays.items()}
    f = f[keep]
    s = np.asarray(seq, dtype=float)[keep] if seq is not None else None
    n = t.size
    # 2. gaps (seq jump or time gap) and jitter
    gap_before = np.zeros(n, bool)
    jitter = np.zeros(n, bool)
    if n > 1:
        dt = np.diff(t)
        gap = dt > (1.0 + tolerance) * sample_time
        if s is not None:
            gap |= np.diff(s) > 1
        gap_before[1:] = gap
        jitter[1:] = (~gap) & (np.abs(dt - sample_time) > tolerance * sample_time)
    rejected[codes.GAP] = int(np.count_nonzero(gap_before))
    rejected[codes.JITTER] = int(np.count_nonzero(jitter))
    # 3. per-role validity
    bad_all = jitter | ((f & codes.FLAG_INVALID) != 0)
    nonfinite = np.zeros(n, bool)
    valid = {}
    for role, a in arrays.items():
        ok = np.isfinite(a)
        nonfinite |= ~ok
        valid[role] = ok & ~bad_all
    rejected[codes.NONFINITE_INPUT] = int(np.count_nonzero(nonfinite))
    sat = np.zeros(n, bool)
    clip = np.zeros(n, bool)
    for role in roles:
        a = arrays[role]
        if role in VOLTAGE_ROLES:
            m = (f & codes.FLAG_VOLTAGE_SATURATED) != 0
            if limits.get('u_sat') is not None:
                m |= np.abs(np.nan_to_num(a)) >= limits['u_sat']
            sat |= m
            valid[role] &= ~m
        elif role in CURRENT_ROLES:
            m = (f & codes.FLAG_CURRENT_CLIPPED) != 0
            if limits.get('i_clip') is not None:
                m |= np.abs(np.nan_to_num(a)) >= limits['i_clip']
            clip |= m
            valid[role] &= ~m
    rejected[codes.SATURATION] = int(np.count_nonzero(sat))
    rejected[codes.CLIPPING] = int(np.count_nonzero(clip))
    # 4. input delay: the voltage of sample k - d belongs to entry k; a gap in between breaks it
    seg_id = np.cumsum(gap_before)
    data = {}
    for role, a in arrays.items():
        if role in VOLTAGE_ROLES and delay > 0:
            shifted = np.full(n, np.nan)
            ok = np.zeros(n, bool)
            shifted[delay:] = a[:n - delay]
            ok[delay:] = valid[role][:n - delay] & (seg_id[delay:] == seg_id[:n - delay])
            data[role] = shifted
            valid[role] = ok
        else:
            data[role] = a
    entry_ok = np.ones(n, bool)
    for role in roles:
        entry_ok &= valid[role]
    # 5. the plant model's own rules (on aligned, otherwise valid entries)
    if model_rules is not None:
        for code, mask in model_rules(data, valid).items():
            hit = mask & entry_ok
            rejected[code] = rejected.get(code, 0) + int(np.count_nonzero(hit))
            entry_ok &= ~mask
    # 6. segments: runs of valid entries without a gap
    segments = []
    start = None
    for k in range(n):
        if entry_ok[k] and (start is None or not gap_before[k]):
            if start is None:
                start = k
            continue
        if start is not None:
            segments.append((start, k))
            start = None
        if entry_ok[k]:
            start = k
    if start is not None:
        segments.append((start, n))
    return AlignedRecord(t, data, entry_ok, segments, rejected, n0, delay)


class SampleGate:
    """Online counterpart of :func:`align_record`: one sample in, one aligned entry (or a rejection) out.

    Parameters
    ----------
    roles : sequence of str
        Roles of an entry, in order.
    sample_time, tolerance : float
    delay : int
    limits : dict
        ``u_sat``, ``i_clip`` (None: none).

    Notes
    -----
    :meth:`push` returns ``(entry, ok, reasons, gap)``: ``entry`` a tuple in ``roles`` order (voltages of
    sample k − d), ``ok`` False when a role of it is unusable, ``reasons`` the rejection codes of this
    sample, ``gap`` True when the lag chain must be broken before this entry.  Out-of-order samples return
    ``None`` as the entry and leave the gate as it was.
    """

    def __init__(self, roles, sample_time, tolerance, delay, limits=None):
        self.roles = tuple(roles)
        self.sample_time = float(sample_time)
        self.tolerance = float(tolerance)
        self.delay = int(delay)
        limits = limits or {}
        self.u_sat = limits.get('u_sat')
        self.i_clip = limits.get('i_clip')
        self._vidx = [i for i, r in enumerate(self.roles) if r in VOLTAGE_ROLES]
        self._iidx = [i for i, r in enumerate(self.roles) if r in CURRENT_ROLES]
        self.reset()

    def reset(self):
        self.last_t = None
        self.last_seq = None
        self._voltages = deque()

    def push(self, t, values, flags=0, seq=None):
        if self.last_t is not None:
            if (seq is not None and self.last_seq is not None and seq <= self.last_seq) or \
                    (seq is None and t <= self.last_t):
                return None, False, (codes.OUT_OF_ORDER,), False
        reasons = []
        gap = False
        jitter = False
        if self.last_t is None:
            gap = True
        else:
            dt = t - self.last_t
            if dt > (1.0 + self.tolerance) * self.sample_time or \
                    (seq is not None and self.last_seq is not None and seq - self.last_seq > 1):
                gap = True
                reasons.append(codes.GAP)
            elif abs(dt - self.sample_time) > self.tolerance * self.sample_time:
                jitter = True
                reasons.append(codes.JITTER)
        self.last_t = t
        self.last_seq = seq
        if gap:
            self._voltages.clear()
        ok = [True] * len(values)
        if any(not math.isfinite(v) for v in values):
            reasons.append(codes.NONFINITE_INPUT)
            ok = [math.isfinite(v) for v in values]
        if jitter or (flags & codes.FLAG_INVALID):
            ok = [False] * len(values)
        for i in self._vidx:
            if (flags & codes.FLAG_VOLTAGE_SATURATED) or (self.u_sat is not None and math.isfinite(values[i])
                                                         and abs(values[i]) >= self.u_sat):
                ok[i] = False
                if codes.SATURATION not in reasons:
                    reasons.append(codes.SATURATION)
        for i in self._iidx:
            if (flags & codes.FLAG_CURRENT_CLIPPED) or (self.i_clip is not None and math.isfinite(values[i])
                                                       and abs(values[i]) >= self.i_clip):
                ok[i] = False
                if codes.CLIPPING not in reasons:
                    reasons.append(codes.CLIPPING)
        entry = list(values)
        if self.delay:
            self._voltages.append(tuple((values[i], ok[i]) for i in self._vidx))
            if len(self._voltages) > self.delay:
                delayed = self._voltages.popleft()
                for j, i in enumerate(self._vidx):
                    entry[i], ok[i] = delayed[j]
            else:
                for i in self._vidx:
                    entry[i], ok[i] = math.nan, False
        return tuple(entry), all(ok), tuple(reasons), gap
