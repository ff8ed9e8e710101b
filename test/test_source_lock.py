"""SourceLock: one publisher of a stream is taken, every other is refused and counted (no ROS)."""
from robust_control_ros.source_lock import OWNER_GONE_S, SourceLock, describe_gid

CONTROLLER = '/barrier/barrier_controller'
A, B, C = bytes([1] * 16), bytes([2] * 16), bytes([3] * 16)


class Graph:
    """The stream's publishers as the ROS graph would list them; counts the questions."""

    def __init__(self, *publishers):
        self.publishers = list(publishers)
        self.asked = 0

    def __call__(self):
        self.asked += 1
        return list(self.publishers)


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def _lock(graph, clock=None, expected=(CONTROLLER,)):
    return SourceLock('commands', '/barrier/commands', expected, graph, now=clock or Clock())


def test_the_expected_node_is_taken_and_a_foreign_publisher_refused_and_counted():
    graph = Graph(('/intruder', C), (CONTROLLER, A))
    lock = _lock(graph)
    assert not lock.admit(C)                 # first to send, but the graph shows the controller: refused
    assert lock.admit(A)
    assert [lock.admit(C) for _ in range(5)] == [False] * 5
    assert lock.admit(A)
    assert lock.owner == A and lock.owner_name == CONTROLLER
    assert lock.refused == {C: 6} and lock.refused_total == 6
    report = lock.report()
    assert report.new_refusals == 6
    assert report.values['commands.publisher'] == CONTROLLER
    assert report.values['commands.refused'] == 6
    assert report.values['commands.refused_from'] == '/intruder: 6'
    assert '/intruder' in report.message and CONTROLLER in report.message
    warnings = [text for warn, text in report.notices if warn]
    assert len(warnings) == 1 and '/intruder' in warnings[0]     # said once, not per message
    later = lock.report()
    assert later.new_refusals == 0 and 'since the start' in later.message and '/intruder' in later.message


def test_no_refusal_no_message():
    lock = _lock(Graph((CONTROLLER, A)))
    assert lock.admit(A)
    assert lock.report().message == '' and lock.report().new_refusals == 0


def test_without_the_expected_node_in_the_graph_the_first_to_send_is_taken():
    lock = _lock(Graph(('/test_probe', B)))
    assert lock.admit(B) and lock.owner_name == '/test_probe'
    assert not lock.admit(C)
    assert lock.refused == {C: 1}
    assert lock.name_of(C) == describe_gid(C)      # a publisher the graph does not list: named by its GID
    assert lock.report().values['commands.refused_from'] == f'{describe_gid(C)}: 1'


def test_no_graph_and_no_expected_node_first_come_first_taken():
    lock = SourceLock('joint_states', '/x/joint_states')
    assert lock.admit(A) and not lock.admit(B) and lock.admit(A)
    assert lock.refused_total == 1


def test_a_first_sender_gives_way_to_the_expected_node_once_the_graph_shows_it():
    graph, clock = Graph(('/early', B)), Clock()
    lock = _lock(graph, clock)
    assert lock.admit(B)                      # no controller in the graph yet
    graph.publishers.append((CONTROLLER, A))
    clock.t += 1.0
    assert lock.admit(A)                      # the controller appears: it replaces the first sender
    assert not lock.admit(B)
    report = lock.report()
    assert lock.owner == A and report.values['commands.switched'] == 1
    assert any(warn and '/early' in text for warn, text in report.notices)


def test_the_controller_refused_before_the_graph_named_it_is_not_counted_foreign():
    graph, clock = Graph(('/other_controller_shape', C), (CONTROLLER, B)), Clock()
    lock = _lock(graph, clock)
    assert not lock.admit(A)                  # unknown to the graph, and an expected node is listed
    graph.publishers = [(CONTROLLER, A)]      # the graph catches up: A is the controller, B gone
    clock.t += 1.0
    assert lock.admit(A)
    assert lock.refused == {} and lock.refused_total == 0
    assert lock.report().values['commands.refused_unnamed'] == 1


def test_a_restarted_controller_is_taken_only_after_the_old_one_left_the_graph():
    graph, clock = Graph((CONTROLLER, A)), Clock()
    lock = _lock(graph, clock)
    assert lock.admit(A)
    graph.publishers.append((CONTROLLER, B))   # a second writer while the first is still listed
    clock.t += 1.0
    assert not lock.admit(B)
    graph.publishers = [(CONTROLLER, B)]       # the old controller is gone: an expected writer succeeds it at once
    clock.t += 1.0
    assert lock.admit(B) and lock.owner == B
    assert not lock.admit(A)


def test_a_probe_gone_from_the_graph_frees_the_lock_after_a_moment():
    graph, clock = Graph(('/test_probe', A)), Clock()
    lock = _lock(graph, clock)
    assert lock.admit(A)
    graph.publishers = [('/other_probe', B)]
    clock.t += 1.0
    assert not lock.admit(B)                   # a graph answer can miss a writer for a moment: not yet
    clock.t += OWNER_GONE_S
    assert lock.admit(B) and lock.owner == B


def test_a_graph_answer_that_misses_the_owner_for_a_moment_does_not_free_the_lock():
    graph, clock = Graph((CONTROLLER, A), ('/intruder', C)), Clock()
    lock = _lock(graph, clock)
    assert lock.admit(A)
    graph.publishers = [('/intruder', C)]      # one answer without the controller (discovery under load)
    clock.t += 1.0
    assert not lock.admit(C)
    graph.publishers = [(None, A), ('/intruder', C)]     # back, not named for a moment: still there
    clock.t += 1.0
    assert not lock.admit(C)
    clock.t += 1.0
    assert not lock.admit(C) and lock.owner == A and lock.admit(A)


def test_reset_frees_the_lock_but_keeps_the_counts():
    graph = Graph(('/test_probe', A), ('/other', B))
    lock = _lock(graph, expected=())
    assert lock.admit(A) and not lock.admit(B)
    lock.reset()
    assert lock.owner is None and lock.report().values['commands.publisher'] == 'none'
    assert lock.admit(B) and not lock.admit(A)
    assert lock.refused == {B: 1, A: 1} and lock.refused_total == 2


def test_a_flood_from_a_known_foreign_publisher_asks_the_graph_once_per_interval():
    graph, clock = Graph((CONTROLLER, A), ('/intruder', C)), Clock()
    lock = _lock(graph, clock)
    assert lock.admit(A)
    asked = graph.asked
    for _ in range(10_000):
        assert not lock.admit(C)
    assert graph.asked == asked
    assert lock.refused_total == 10_000


def test_an_unlisted_gid_asks_the_graph_at_most_once_per_interval():
    graph, clock = Graph((CONTROLLER, A)), Clock()
    lock = _lock(graph, clock)
    assert lock.admit(A)
    clock.t += 1.0
    asked = graph.asked
    for _ in range(100):
        assert not lock.admit(C)
    assert graph.asked == asked + 1
    clock.t += 1.0
    assert not lock.admit(C)
    assert graph.asked == asked + 2


def test_a_message_without_gid_is_taken_and_counted():
    lock = _lock(Graph((CONTROLLER, A)))
    assert lock.admit(None)
    assert lock.owner is None and lock.report().values['commands.unidentified'] == 1


def test_a_publisher_taken_before_the_graph_named_it_is_named_at_the_next_report():
    graph, clock = Graph(), Clock()
    lock = _lock(graph, clock)
    assert lock.admit(A) and lock.owner_name == describe_gid(A)
    graph.publishers = [(CONTROLLER, A)]
    clock.t += 1.0
    assert lock.report().values['commands.publisher'] == CONTROLLER
    graph.publishers.append((CONTROLLER, B))  # a second writer of the expected node
    clock.t += 1.0
    assert not lock.admit(B)                  # the owner is known as the expected one now: B cannot displace it
    assert lock.report().values['commands.switched'] == 0


def test_a_foreign_publisher_the_graph_could_not_name_yet_is_named_when_it_can():
    graph, clock = Graph((CONTROLLER, A), (None, C)), Clock()   # C's endpoint known, its node's name not yet
    lock = _lock(graph, clock)
    assert lock.admit(A)
    assert [lock.admit(C) for _ in range(3)] == [False] * 3
    assert lock.report().values['commands.refused_from'] == f'{describe_gid(C)}: 3'
    graph.publishers = [(CONTROLLER, A), ('/intruder', C)]
    clock.t += 1.0
    report = lock.report()                   # named at report time, though C sent nothing since
    assert report.values['commands.refused_from'] == '/intruder: 3'
    assert '/intruder' in report.message


def test_an_expected_publisher_not_named_yet_is_taken_first_and_then_known():
    graph, clock = Graph((None, A)), Clock()
    lock = _lock(graph, clock)
    assert lock.admit(A) and lock.owner_name == describe_gid(A)   # the only writer: the first to send
    graph.publishers = [(CONTROLLER, A), (None, B)]
    clock.t += 1.0
    assert lock.report().values['commands.publisher'] == CONTROLLER
    assert not lock.admit(B)                  # the owner is verified: an unnamed writer cannot displace it


def test_no_first_sender_is_taken_while_another_writer_of_the_stream_is_not_named_yet():
    # the controller's endpoint is known, its node's name not yet; a named intruder sends first
    graph, clock = Graph((None, A), ('/intruder', C)), Clock()
    lock = _lock(graph, clock)
    assert [lock.admit(C) for _ in range(3)] == [False] * 3      # the unnamed one might be the controller
    graph.publishers = [(CONTROLLER, A), ('/intruder', C)]
    clock.t += 1.0
    assert lock.admit(A) and lock.owner_name == CONTROLLER
    assert not lock.admit(C)
    assert lock.report().values['commands.refused_from'] == '/intruder: 4'


def test_of_two_unnamed_writers_neither_is_taken_as_first_sender():
    graph, clock = Graph((None, A), (None, C)), Clock()
    lock = _lock(graph, clock)
    assert not lock.admit(C) and not lock.admit(A)
    graph.publishers = [(CONTROLLER, A), ('/intruder', C)]
    clock.t += 1.0
    assert lock.admit(A) and not lock.admit(C)
    values = lock.report().values
    assert values['commands.refused_from'] == '/intruder: 2'     # the controller's early message is not foreign
    assert values['commands.refused_unnamed'] == 1


def test_a_probe_alone_is_taken_before_the_graph_names_it():
    graph, clock = Graph((None, B)), Clock()
    lock = _lock(graph, clock)
    assert lock.admit(B)
    graph.publishers = [('/test_probe', B)]
    clock.t += 1.0
    assert lock.report().values['commands.publisher'] == '/test_probe'
    assert lock.report().values['commands.refused'] == 0
