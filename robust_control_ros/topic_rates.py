"""The rate each topic of a recorded run actually held: messages, samples, and their own stamps.

A topic's nominal rate (docs/interfaces.md) is what its publisher aims at; what a recording holds can differ:

* in separate execution the plant simulator is the clock and runs in lock-step, so a 1 kHz loop that needs more
  than 1 ms per round trip holds fewer samples per second of wall time, while the samples' stamps (plant time,
  first tick + k·T) stay exactly 1 kHz apart;
* in composed execution the outputs carry every sample in batches above 100 messages/s (docs/interfaces.md,
  "Batched samples"): 10 samples per message at 1 kHz, 80 at 8 kHz, so the messages per second are a tenth or an
  eightieth of the samples per second.

:func:`topic_rates` reads a bag (the runner's ``bag/``, or any bag ``robust-control bag info`` reads) and gives
per topic the messages and samples per second by the recorder's receive times, the sample rate by the samples'
own stamps, and the largest gap between two receive times.  No rclpy: the bag is read with
:func:`robust_control_ros.bags.read_bag`, batches are unpacked by
:func:`robust_control_ros.records.multiarray_rows`.

    python -m robust_control_ros.topic_rates BAG [BAG ...]     print the figures of each bag (exit 2: not a bag)
"""
import sys
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from robust_control_ros.bags import BagError, inspect_bag, read_bag
from robust_control_ros.records import multiarray_rows

__all__ = ['TopicRate', 'BagRates', 'topic_rates', 'message_samples', 'format_rates', 'main']

_NS_PER_S = 1_000_000_000
#: Labels of a Float64MultiArray sample that hold its stamp: one entry in s, or a (sec, nanosec) pair.
STAMP_LABEL = 'stamp'
STAMP_PAIR_LABELS = ('stamp_sec', 'stamp_nanosec')
#: Share of a topic's messages, the middle ones by receive time, that the steady rates are taken over.
STEADY_SHARE = 0.9


@dataclass(frozen=True)
class TopicRate:
    """What one topic of a bag held, and at what rate.

    Attributes
    ----------
    topic, msgtype : str
        The topic and its type (``std_msgs/msg/Float64MultiArray``).
    messages : int
        Messages recorded.
    span_s : float or None
        Receive time of the last message minus that of the first, s; None below two messages.
    messages_per_s : float or None
        ``(messages - 1) / span_s``, Hz: the rate ``robust-control bag info`` prints.
    samples : int
        Samples the messages carry: the rows of a batched Float64MultiArray, the joint sets of a batched
        JointState, one for any other message.
    samples_per_message : (int, int)
        Fewest and most samples in one message (``(1, 1)`` unbatched, ``(10, 10)`` for 1 kHz composed).
    samples_per_s : float or None
        ``(samples - samples of the last message) / span_s``, Hz: samples delivered per second of receive time
        (the last message's samples arrive at the end of the span, so they are not counted in it).
    stamp_rate_hz : float or None
        The sample rate by the samples' own stamps, Hz: samples per stamp span, ``(n - 1) / (last - first)``
        over the stamped samples (see Notes); None for a topic whose samples carry no stamp.
    stamp_span_s : float or None
        Last sample stamp minus first, s.
    max_gap_s : float or None
        Largest gap between two consecutive receive times, s; None below two messages.
    max_gap_after_s : float or None
        Where that gap began: receive time of the message before it, s after the topic's first message.
    steady_messages_per_s, steady_samples_per_s : float or None
        The same rates over the middle :data:`STEADY_SHARE` of the topic's messages, Hz: without the start-up and
        shutdown tails (the last periods' messages, which a runner's nodes send on their way out seconds
        later), which stretch the whole span of a short run.
    steady_max_gap_s : float or None
        Largest gap between two consecutive receive times among those middle messages, s: a stall during the
        run, not the shutdown.

    Notes
    -----
    A sample's stamp is the ``stamp`` entry (s) of a labelled Float64MultiArray sample, or its ``stamp_sec`` and
    ``stamp_nanosec`` entries, or ``header.stamp`` of a message with a header.  A JointState batch stamps its
    first sample only (sample i is at ``header.stamp + i·T``, docs/interfaces.md): its rate is taken from the
    first samples of the first and the last message, ``(samples - samples of the last message) / (last stamp -
    first stamp)``, which needs no period.  All-zero stamps (a publisher that does not fill them) give None.
    """

    topic: str
    msgtype: str
    messages: int
    span_s: float = None
    messages_per_s: float = None
    samples: int = 0
    samples_per_message: tuple = (0, 0)
    samples_per_s: float = None
    stamp_rate_hz: float = None
    stamp_span_s: float = None
    max_gap_s: float = None
    max_gap_after_s: float = None
    steady_messages_per_s: float = None
    steady_samples_per_s: float = None
    steady_max_gap_s: float = None

    def as_dict(self):
        """The figures as a plain dict (JSON-ready; ``samples_per_message`` a list)."""
        out = asdict(self)
        out['samples_per_message'] = list(self.samples_per_message)
        return out


@dataclass(frozen=True)
class BagRates:
    """The figures of every topic of one bag.

    Attributes
    ----------
    path : pathlib.Path
        The bag directory.
    duration_s : float
        First to last receive time over all topics, s.
    topics : dict of str to TopicRate
        Per topic, in name order.
    """

    path: Path
    duration_s: float
    topics: dict

    def as_dict(self):
        """``{'bag', 'duration_s', 'topics': {topic: {...}}}`` (JSON-ready)."""
        return {'bag': str(self.path), 'duration_s': self.duration_s,
                'topics': {name: rate.as_dict() for name, rate in self.topics.items()}}


def topic_rates(path, topics=None, *, recover=False):
    """Messages, samples and their rates per topic of a recorded bag.

    Parameters
    ----------
    path : str or pathlib.Path
        Bag directory (with ``metadata.yaml``), or its ``.mcap`` file.
    topics : iterable of str, optional
        Topics to measure; None measures every topic of the bag.
    recover : bool
        False (default): a damaged bag (a recording that was killed) is refused with the fault and the repair
        command; True: measure what its complete chunks hold (with the reader's warning), which misses the end.

    Returns
    -------
    BagRates

    Raises
    ------
    robust_control_ros.bags.BagError
        ``path`` is not a bag, or is damaged and ``recover`` is False (one line naming the path and the fault;
        the command line prints it and exits with status 2).
    KeyError
        A requested topic is not in the bag.
    """
    state = inspect_bag(path, times=False)
    types = {t.name: t.msgtype for t in state.topics}
    bag = read_bag(path, topics, recover=recover)
    first = [items[0][0] for items in bag.values() if items]
    last = [items[-1][0] for items in bag.values() if items]
    duration = (max(last) - min(first)) / _NS_PER_S if first else 0.0
    return BagRates(path=state.path, duration_s=duration,
                    topics={name: _topic_rate(name, types.get(name, ''), items) for name, items in sorted(bag.items())})


def message_samples(msg):
    """The samples one message carries and their stamps.

    Parameters
    ----------
    msg : object
        A deserialized message (a rosbags dataclass, or an rclpy message: only its fields are read).

    Returns
    -------
    count : int
        Samples in the message: the rows of a Float64MultiArray (one, or n of a batch), the joint sets of a
        JointState (``name`` holds the joints once per sample), else 1.
    stamps : numpy.ndarray of int64 or None
        Stamp of each sample, ns, when each sample carries one (a ``stamp`` entry in s, or ``stamp_sec`` and
        ``stamp_nanosec`` entries); the header stamp of the first sample (length 1) for a message with a header;
        else None.  Integer nanoseconds keep a 1 ms span exact at 1.8e9 s since the epoch.
    """
    if hasattr(msg, 'layout') and hasattr(msg, 'data'):
        labels, rows = multiarray_rows(msg)
        count = len(rows)
        if not count:
            return 0, None
        table = np.array([np.asarray(row, dtype=float) for row in rows])
        if STAMP_LABEL in labels and labels.index(STAMP_LABEL) < table.shape[1]:
            return count, _ns(table[:, labels.index(STAMP_LABEL)], 0.0)
        sec, nsec = (labels.index(label) if label in labels else table.shape[1] for label in STAMP_PAIR_LABELS)
        if max(sec, nsec) < table.shape[1]:
            return count, _ns(table[:, sec], table[:, nsec])
        return count, None
    count = _joint_sets(msg.name) if hasattr(msg, 'name') and hasattr(msg, 'position') else 1
    header = getattr(msg, 'header', None)
    if header is not None and hasattr(header, 'stamp'):
        return count, np.array([int(header.stamp.sec) * _NS_PER_S + int(header.stamp.nanosec)], dtype=np.int64)
    return count, None


def _ns(seconds, nanoseconds):
    """Stamps as int64 ns from seconds (whole or fractional) and nanoseconds; 0 (no stamp) where not finite."""
    seconds, nanoseconds = np.broadcast_arrays(np.asarray(seconds, dtype=float), np.asarray(nanoseconds, dtype=float))
    finite = np.isfinite(seconds) & np.isfinite(nanoseconds)
    whole = np.where(finite, np.floor(seconds), 0.0)
    rest = np.where(finite, (seconds - whole) * _NS_PER_S + nanoseconds, 0.0)
    return whole.astype(np.int64) * _NS_PER_S + np.round(rest).astype(np.int64)


def _joint_sets(names):
    """Samples in a JointState: ``name`` is one sample's joints repeated once per sample."""
    names = list(names)
    if not names:
        return 1
    try:
        width = names.index(names[0], 1)
    except ValueError:
        return 1
    if len(names) % width or names != names[:width] * (len(names) // width):
        return 1   # not a clean repetition: a message with a repeated joint name, one sample
    return len(names) // width


def _topic_rate(topic, msgtype, items):
    """The :class:`TopicRate` of one topic's ``(receive_ns, message)`` list (receive-time order)."""
    receive = np.array([stamp for stamp, _ in items], dtype=np.int64)
    counts, firsts, stamped_rows, every_row = [], [], [], True
    for _, msg in items:
        count, stamps = message_samples(msg)
        counts.append(count)
        if stamps is None:
            every_row = False
            firsts.append(None)
            continue
        firsts.append((int(stamps[0]), count))
        if len(stamps) == count:
            stamped_rows.append(stamps)
        else:
            every_row = False
    messages, samples = len(items), int(sum(counts))
    rate = TopicRate(topic=topic, msgtype=msgtype, messages=messages, samples=samples,
                     samples_per_message=(min(counts), max(counts)) if counts else (0, 0))
    figures = {}
    if messages >= 2 and receive[-1] > receive[0]:
        span = (receive[-1] - receive[0]) / _NS_PER_S
        gaps = np.diff(receive)
        worst = int(np.argmax(gaps))
        figures.update(span_s=float(span), messages_per_s=(messages - 1) / span,
                       samples_per_s=(samples - counts[-1]) / span, max_gap_s=float(gaps[worst]) / _NS_PER_S,
                       max_gap_after_s=float(receive[worst] - receive[0]) / _NS_PER_S)
        figures.update(_steady_rates(receive, counts))
    figures.update(_stamp_rate(stamped_rows if every_row else None, firsts, samples))
    return replace(rate, **figures)


def _steady_rates(receive, counts):
    """``steady_messages_per_s``, ``steady_samples_per_s`` and ``steady_max_gap_s`` from message ``lo`` to
    ``hi``, the middle :data:`STEADY_SHARE` of the messages; the samples of message ``hi`` arrive at the end of that
    span, so they are not counted in it."""
    last = len(receive) - 1
    cut = int((1.0 - STEADY_SHARE) / 2 * last)
    lo, hi = cut, last - cut
    span = (receive[hi] - receive[lo]) / _NS_PER_S
    if hi <= lo or span <= 0:
        return {}
    return {'steady_messages_per_s': (hi - lo) / span, 'steady_samples_per_s': float(sum(counts[lo:hi])) / span,
            'steady_max_gap_s': float(np.diff(receive[lo:hi + 1]).max()) / _NS_PER_S}


def _stamp_rate(stamped_rows, firsts, samples):
    """``stamp_rate_hz`` and ``stamp_span_s``: from every sample's stamp, or from the first sample of each
    message (header stamps); empty when the samples carry no usable stamp."""
    if stamped_rows:
        stamps = np.concatenate(stamped_rows)
        stamps = stamps[stamps != 0]
        if len(stamps) >= 2 and stamps.max() > stamps.min():
            span = int(stamps.max() - stamps.min()) / _NS_PER_S
            return {'stamp_rate_hz': (len(stamps) - 1) / span, 'stamp_span_s': span}
        return {}
    known = [f for f in firsts if f is not None and f[0] != 0]
    if len(known) < 2 or len(known) != len(firsts):
        return {}
    earliest, latest = min(known), max(known)
    if latest[0] <= earliest[0]:
        return {}
    span = (latest[0] - earliest[0]) / _NS_PER_S
    return {'stamp_rate_hz': (samples - latest[1]) / span, 'stamp_span_s': span}


# -- printing ------------------------------------------------------------------------------------

def format_rates(rates):
    """A table of one bag's figures, a line per topic.

    Parameters
    ----------
    rates : BagRates

    Returns
    -------
    str
        Columns: messages, messages/s (whole span, and steady), samples, samples per message, samples/s (whole
        span, and steady; receive times), the sample rate by the stamps (Hz) and the largest receive gap (ms;
        over the whole span, and among the steady messages).
    """
    width = max((len(name) for name in rates.topics), default=5)
    lines = [f'{rates.path}  ({rates.duration_s:.3f} s recorded)',
             f'  {"topic":<{width}}  messages   msg/s  steady   samples  per msg  samples/s     steady  '
             'stamp rate  max gap  steady gap']
    for name, r in rates.topics.items():
        batch = (f'{r.samples_per_message[0]}' if r.samples_per_message[0] == r.samples_per_message[1]
                 else f'{r.samples_per_message[0]}-{r.samples_per_message[1]}')
        lines.append(f'  {name:<{width}}  {r.messages:8d} {_num(r.messages_per_s, 7, 1)} '
                     f'{_num(r.steady_messages_per_s, 7, 1)} {r.samples:9d} {batch:>8} '
                     f'{_num(r.samples_per_s, 10, 1)} {_num(r.steady_samples_per_s, 10, 1)} '
                     f'{_num(r.stamp_rate_hz, 11, 1)} {_num(_ms(r.max_gap_s), 7, 1)} ms '
                     f'{_num(_ms(r.steady_max_gap_s), 7, 1)} ms')
    return '\n'.join(lines)


def _ms(seconds):
    return None if seconds is None else seconds * 1e3


def _num(value, width, digits):
    return f'{"—":>{width}}' if value is None else f'{value:{width}.{digits}f}'


def main(argv=None):
    """``python -m robust_control_ros.topic_rates BAG [BAG ...]``: print each bag's figures; 2 on a bad bag."""
    import argparse
    parser = argparse.ArgumentParser(prog='python -m robust_control_ros.topic_rates',
                                     description='Messages, samples and achieved rates per topic of a bag.')
    parser.add_argument('bags', nargs='+', type=Path, metavar='BAG', help='bag directory (or its .mcap file)')
    parser.add_argument('--json', action='store_true', help='print the figures as JSON')
    args = parser.parse_args(argv)
    results = []
    for path in args.bags:
        try:
            results.append(topic_rates(path))
        except BagError as exc:
            print(f'topic_rates: {exc}', file=sys.stderr)
            return 2
    if args.json:
        import json
        print(json.dumps([r.as_dict() for r in results], indent=2))
    else:
        print('\n\n'.join(format_rates(r) for r in results))
    return 0


if __name__ == '__main__':
    sys.exit(main())
