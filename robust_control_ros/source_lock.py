"""Which publisher a stream is taken from: the first one allowed, and no other (defence in depth without DDS Security).

Without DDS Security (the PyPI Fast DDS has none) any process on the domain can publish a plant's ``commands`` or a
controller's ``joint_states``; a foreign node's ~0.1 s of valid-looking PMSM voltages once made the rotor run away.
A :class:`SourceLock` identifies each message by the GID of the DDS writer that sent it (rclpy's ``MessageInfo``)
and admits the messages of one writer only:

- the expected publisher is a writer of one of the ``expected`` nodes (e.g. ``/barrier/barrier_controller`` for
  ``/barrier/commands``) as the ROS graph names it, when the graph shows one on the stream;
- else the first writer whose message arrives (a test process, a tool driving the node by hand), unless the graph
  lists another writer of the stream it cannot name yet (that one may be the expected node: under load a writer's
  endpoint is discovered before its node's name);
- a writer taken that way gives way to a writer of an expected node as soon as the graph shows one sending (the
  earlier writer is then refused like any other, and the switch is reported);
- the writer taken leaves only with :meth:`SourceLock.reset` (the node's ``~/reset``), or once the graph has not
  listed it for :data:`OWNER_GONE_S` (a controller that restarted has a new GID: the old one must be gone first).

Every refused message is counted per foreign GID; :meth:`SourceLock.report` says what to publish on
``/diagnostics``, naming each publisher as the graph names it at report time (a writer's endpoint is often
discovered before its node's name: it is named as soon as the graph knows it).  The lock never imports rclpy: the node hands it a ``graph`` function (docs/faults.md,
"foreign publisher").
"""
import time
from dataclasses import dataclass, field

__all__ = ['SourceLock', 'LockReport', 'describe_gid', 'OWNER_GONE_S']

#: How long graph answers must miss the publisher taken before the lock counts it gone, s: under load an answer
#: can miss a writer that is still there for a moment, and a lock freed then takes whoever sends next.
OWNER_GONE_S = 0.5


def describe_gid(gid):
    """Text of a publisher GID (bytes) where the graph names no node: ``gid`` and its first 8 bytes in hex."""
    return f'gid {bytes(gid[:8]).hex()}'


@dataclass
class LockReport:
    """What a :class:`SourceLock` has to say since its previous report.

    Attributes
    ----------
    values : dict
        ``<name>.publisher`` (the node taken, ``none`` before any), ``<name>.refused`` (messages refused in all),
        ``<name>.refused_from`` (``node: count`` per foreign publisher), ``<name>.switched`` (times the lock left a
        publisher for an expected one); where non-zero, ``<name>.unidentified`` (messages without a GID, taken) and
        ``<name>.refused_unnamed`` (messages of the publisher now taken, refused before the graph named it).
    new_refusals : int
        Messages refused since the previous report.
    message : str
        The one line a WARN says: the new refusals, else those since the start; '' while none was refused (a
        refusal keeps the status a WARN for the rest of the node's life, so that its last report says so).
    notices : list of (bool, str)
        Log lines, each said once, with whether it is a warning: a new foreign publisher, a publisher displaced
        (warnings); a publisher taken or gone (not).
    """
    values: dict
    new_refusals: int = 0
    message: str = ''
    notices: list = field(default_factory=list)


class SourceLock:
    """Admit the messages of one publisher of a stream (see the module docstring).

    Parameters
    ----------
    name : str
        Short name of the stream in reports (``'commands'``, ``'joint_states'``).
    stream : str
        The fully qualified topic (``'/barrier/commands'``), for messages.
    expected : iterable of str
        Fully qualified node names whose writers are expected (``'/barrier/barrier_controller'``); empty: the
        first writer whose message arrives.
    graph : callable, optional
        ``graph() -> iterable of (node_name, gid_bytes)``: the stream's publishers as the ROS graph knows them now
        (fully qualified node names; None for a writer whose node the graph has not named yet, which counts as
        not listed until it is).  None: no graph, first come first taken, never released but by reset.
    graph_interval_s : float, optional
        The graph is asked at most this often, s (default 0.1), and only for a GID it does not list or lists as a
        writer of an expected node (a successor of the writer taken): a flood from a known foreign writer costs a
        dictionary look-up per message.
    now : callable, optional
        Clock of ``graph_interval_s``, s (default :func:`time.monotonic`).
    """

    def __init__(self, name, stream, expected=(), graph=None, *, graph_interval_s=0.1, now=time.monotonic):
        self.name = str(name)
        self.stream = str(stream)
        self.expected = frozenset(expected)
        self._graph = graph
        self._graph_interval_s = float(graph_interval_s)
        self._now = now
        self._owner = None            # GID of the writer taken, or None
        self._verified = False        # the owner is a writer of an expected node, as the graph says
        self._owner_listed = False    # the graph has listed the owner since it was taken
        self._names = {}              # GID -> node name, as the graph named it (kept after it left)
        self._listed = {}             # GID -> node name of the last graph answer
        self._unnamed_writers = set()  # GIDs the last graph answer listed without a node name yet
        self._owner_missing_since = None   # when graph answers began to miss the owner, s (None: listed)
        self._asked_at = None
        self._refused = {}            # foreign GID -> messages refused
        self._refused_total = 0
        self._unlisted = {}           # GID -> messages refused while the graph did not list it
        self._reported_total = 0
        self._unidentified = 0        # messages without a GID (a middleware that gives none): admitted
        self._switched = 0
        self._unnamed = 0             # messages of the owner refused before the graph named it as expected
        self._noticed = set()
        self._notices = []

    # -- state ---------------------------------------------------------------------------------------------------
    @property
    def owner(self):
        """GID (bytes) of the publisher taken, or None."""
        return self._owner

    @property
    def owner_name(self):
        """Node name of the publisher taken (its GID where the graph names none), or ``'none'``."""
        return 'none' if self._owner is None else self.name_of(self._owner)

    @property
    def refused(self):
        """Messages refused per foreign publisher, ``{gid: count}`` (a copy)."""
        return dict(self._refused)

    @property
    def refused_total(self):
        """Messages refused in all."""
        return self._refused_total

    def name_of(self, gid):
        """The node name the graph gave ``gid``, else :func:`describe_gid`."""
        return self._names.get(bytes(gid)) or describe_gid(gid)

    # -- the decision --------------------------------------------------------------------------------------------
    def admit(self, gid):
        """True if the message of publisher ``gid`` (bytes, or None when the middleware gives none) is taken.

        A refused message is counted for ``gid``; the caller drops it (never applied, never a reply)."""
        if gid is None:
            self._unidentified += 1
            return True
        gid = bytes(gid)
        if gid == self._owner:
            return True
        if (gid not in self._listed or self._listed[gid] in self.expected or self._unnamed_writers
                or self._owner_missing_since is not None):
            self._ask_graph()   # a new writer, an expected one that may succeed a writer gone, a name due, or the
            #                     owner missing from the graph
        if self._owner is not None and self._owner_listed:
            if self._owner in self._listed or self._owner in self._unnamed_writers:
                self._owner_missing_since = None
            elif self._owner_missing_since is None:
                self._owner_missing_since = self._now()     # a graph answer can miss a writer for a moment
            if self._owner_missing_since is not None and (
                    self._now() - self._owner_missing_since >= OWNER_GONE_S
                    or self._listed.get(gid) in self.expected):     # an expected writer succeeds one gone
                self._say(f'{self.stream}: publisher {self.name_of(self._owner)} has left the graph: the lock is '
                          'free')
                self._release()
        expected = {g for g, node in self._listed.items() if node in self.expected}
        if self._owner is None:
            # a first sender is taken only while the graph shows no expected writer and no other writer it cannot
            # name yet (under load a writer's endpoint is discovered before its node's name: it may be the controller)
            if gid in expected or (not expected and not self._unnamed_writers - {gid}):
                self._take(gid, verified=gid in expected)
                return True
        elif not self._verified and gid in expected:
            self._say(f'{self.stream}: {self.name_of(gid)} is an expected publisher: it replaces '
                      f'{self.name_of(self._owner)}, whose messages were taken until now', warn=True)
            self._switched += 1
            self._take(gid, verified=True)
            return True
        self._refuse(gid)
        return False

    def reset(self):
        """Forget the publisher taken (a node's ``~/reset``): the next message is taken by the rules again.  The
        counts of refused messages stay (they are the run's)."""
        if self._owner is not None:
            self._release()

    def report(self):
        """A :class:`LockReport` of the lock now; the next report counts its ``new_refusals`` from here.

        A publisher taken as the first to send is looked up in the graph here (at the reporting rate), so that it
        is named, and known as an expected one if it is one."""
        unnamed = [gid for gid in self._refused if gid not in self._names]
        if (self._owner is not None and not self._verified) or unnamed:
            # taken, or refused, before the graph named it: name it now (and know an expected one for what it is)
            self._ask_graph()
            if self._owner is not None and self._listed.get(self._owner) in self.expected:
                self._verified = True
        new = self._refused_total - self._reported_total
        self._reported_total = self._refused_total
        by_node = {}
        for gid, count in self._refused.items():
            by_node[self.name_of(gid)] = by_node.get(self.name_of(gid), 0) + count
        values = {f'{self.name}.publisher': self.owner_name,
                  f'{self.name}.refused': self._refused_total,
                  f'{self.name}.refused_from': ', '.join(f'{n}: {c}' for n, c in sorted(by_node.items())) or 'none',
                  f'{self.name}.switched': self._switched}
        if self._unidentified:
            values[f'{self.name}.unidentified'] = self._unidentified
        if self._unnamed:
            values[f'{self.name}.refused_unnamed'] = self._unnamed
        message = ''
        if new:
            message = (f'refused {new} message(s) on {self.stream} from '
                       f'{", ".join(sorted(by_node))}; taking only {self.owner_name}')
        elif self._refused_total:
            message = (f'refused {self._refused_total} message(s) on {self.stream} since the start, from '
                       f'{", ".join(sorted(by_node))}')
        notices, self._notices = self._notices, []
        return LockReport(values, new, message, notices)

    # -- internals -----------------------------------------------------------------------------------------------
    def _ask_graph(self):
        if self._graph is None:
            return
        now = self._now()
        if self._asked_at is not None and now - self._asked_at < self._graph_interval_s:
            return
        self._asked_at = now
        # a writer the graph lists before it knows its node's name (None) counts as not listed yet
        answer = [(node, bytes(gid)) for node, gid in self._graph()]
        self._listed = {gid: str(node) for node, gid in answer if node is not None}
        self._unnamed_writers = {gid for node, gid in answer if node is None} - set(self._listed)
        self._names.update(self._listed)
        if self._owner is not None and self._owner in self._listed:
            self._owner_listed = True

    def _take(self, gid, verified):
        self._owner, self._verified = gid, verified
        self._owner_listed = gid in self._listed
        early = self._unlisted.pop(gid, 0)    # refused before the graph named it: it was the expected one all along
        if early:
            self._refused[gid] -= early
            if not self._refused[gid]:
                del self._refused[gid]
        self._refused_total -= early
        self._reported_total = min(self._reported_total, self._refused_total)
        self._unnamed += early
        how = 'the expected publisher' if verified else 'the first publisher to send'
        self._say(f'{self.stream}: taking {self.name_of(gid)} ({how}); any other is refused')

    def _release(self):
        self._owner, self._verified, self._owner_listed = None, False, False
        self._owner_missing_since = None

    def _refuse(self, gid):
        self._refused[gid] = self._refused.get(gid, 0) + 1
        if gid not in self._listed or (self._owner is None and self._unnamed_writers - {gid}):
            self._unlisted[gid] = self._unlisted.get(gid, 0) + 1
        self._refused_total += 1
        if gid not in self._noticed:
            self._noticed.add(gid)
            taken = (self.owner_name if self._owner is not None
                     else f'the expected {", ".join(sorted(self.expected))}, once it sends')
            self._say(f'{self.stream}: refusing the messages of {self.name_of(gid)}; only {taken} is taken',
                      warn=True)

    def _say(self, text, warn=False):
        self._notices.append((warn, text))
