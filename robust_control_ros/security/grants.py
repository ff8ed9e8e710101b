"""What each node may publish, subscribe, answer and call: the one table behind every enclave's permissions.

A node of this package gets exactly the topics and services it creates (docs/interfaces.md, the node modules in
``robust_control_ros/nodes/`` and ``robust_control_ros/ros/``), plus what every rclpy node needs: ``/rosout`` and
``/parameter_events`` (publish), ``/clock`` (subscribe, for ``use_sim_time``), its own parameter and type
description services (answer), and the ``ros_discovery_info`` topic of the ROS graph.  ``rmw_fastrtps`` names DDS
topics after the ROS names: topic ``/barrier/commands`` is ``rt/barrier/commands``; a service ``/barrier/x/open``
is the request topic ``rq/barrier/x/openRequest`` and the reply topic ``rr/barrier/x/openReply``.  A node that
answers a service reads its requests and writes its replies; a caller the other way round.

Names in :data:`NODE_GRANTS` are relative to the system namespace (``commands``), absolute (``/diagnostics``), or
private to the node (``~/reset``), as in the node code.  No rclpy here.
"""
from dataclasses import dataclass, field, replace

from robust_control_ros.errors import ConfigError

__all__ = ['NodeGrants', 'EnclaveGrants', 'NODE_GRANTS', 'SYSTEMS', 'PLANT_NODES', 'PARAMETER_SERVICES',
           'LIFECYCLE_SERVICES', 'LIFECYCLE_TOPIC', 'DISCOVERY_TOPIC', 'COMMON_PUBLISH', 'COMMON_SUBSCRIBE',
           'EVERY_TOPIC', 'enclave_grants', 'explicit_grants', 'dds_topics', 'known_nodes', 'split_enclave',
           'ros_name']

#: Systems (namespaces by default: ``/barrier`` is the barrier's).
SYSTEMS = ('barrier', 'pmsm', 'ra_pkm', 'visual_servo', 'identification')
#: The services rclpy creates for every node's parameters (and, since Jazzy, its message type descriptions).
PARAMETER_SERVICES = ('describe_parameters', 'get_parameter_types', 'get_parameters', 'get_type_description',
                      'list_parameters', 'set_parameters', 'set_parameters_atomically')
#: The services and the topic of an rclpy lifecycle node (``can_bridge``).
LIFECYCLE_SERVICES = ('change_state', 'get_available_states', 'get_available_transitions', 'get_state',
                      'get_transition_graph')
LIFECYCLE_TOPIC = '~/transition_event'
#: The DDS topic on which rmw_fastrtps (and Cyclone, Connext) share the ROS graph: not an ``rt/`` topic.
DISCOVERY_TOPIC = 'ros_discovery_info'
#: What every node publishes and subscribes besides its own topics.
COMMON_PUBLISH = ('/rosout', '/parameter_events')
COMMON_SUBSCRIBE = ('/clock',)
#: Every topic of the namespace (a DDS permissions expression: ``*`` matches any characters, ``/`` too).
EVERY_TOPIC = '*'


@dataclass(frozen=True)
class NodeGrants:
    """One node's own topics and services (names as in the node code), as one row of :data:`NODE_GRANTS`.

    Attributes
    ----------
    publish, subscribe : tuple of str
        Topics written and read.
    serve, call : tuple of str
        Services answered and called.
    lifecycle : bool
        An rclpy lifecycle node (its state services and ``~/transition_event``).
    hosts : tuple of str
        A process hosting other nodes (``control_loop``): their grants are its own, except the topics one of them
        publishes and another reads, which stay inside the loop.  ``'{plant}'`` is the plant node of the run.
    optional : tuple of str
        Those of its topics the node creates only in some configurations (a camera output, a reference topic):
        granted always, so that one enclave serves every scenario of the system.
    """

    publish: tuple = ()
    subscribe: tuple = ()
    serve: tuple = ()
    call: tuple = ()
    lifecycle: bool = False
    hosts: tuple = ()
    optional: tuple = ()


_DIAG = ('/diagnostics',)


#: The one table: node -> system (or ``'*'``: any system) -> its grants.  Checked against the running nodes by
#: test/integration/test_security_grants.py.
NODE_GRANTS = {
    'plant_simulator': dict(
        barrier=NodeGrants(publish=('joint_states', 'plant_state', *_DIAG), subscribe=('commands',)),
        pmsm=NodeGrants(publish=('joint_states', 'plant_state', *_DIAG), subscribe=('commands',), serve=('~/reset',)),
        ra_pkm=NodeGrants(publish=('joint_states', 'plant_state', *_DIAG), subscribe=('commands',),
                          serve=('~/reset',)),
        # plant.sensor picks one of image (+ camera_info), camera_features, joint_states
        visual_servo=NodeGrants(publish=('image', 'camera_info', 'camera_features', 'joint_states', 'plant_state',
                                         *_DIAG), subscribe=('commands',), serve=('~/reset',),
                                optional=('image', 'camera_info', 'camera_features', 'joint_states')),
        identification=NodeGrants(publish=('joint_states', 'plant_state', *_DIAG), subscribe=('commands',),
                                  serve=('~/reset',))),
    'can_bridge': {'*': NodeGrants(
        publish=('joint_states', 'plant_state', *_DIAG), subscribe=('commands',), serve=('~/reset', '~/recover'),
        lifecycle=True)},
    # can.simulate: process: the simulated devices and their plant in a process of their own (on the CAN bus, not
    # DDS, towards the bridge); the runner calls its reset
    'sim_drives': {'*': NodeGrants(publish=('plant_state', *_DIAG), serve=('~/reset',))},
    'barrier_controller': dict(barrier=NodeGrants(
        publish=('commands', 'controller_state', *_DIAG), subscribe=('joint_states',), serve=('~/open', '~/close'))),
    'pmsm_hosm_controller': dict(pmsm=NodeGrants(
        publish=('commands', 'controller_state', *_DIAG), subscribe=('joint_states', 'reference'),
        serve=('~/start', '~/stop'), optional=('reference',))),     # reference.source: topic
    'ra_pkm_controller': dict(ra_pkm=NodeGrants(
        publish=('commands', 'controller_state', *_DIAG), subscribe=('joint_states',), serve=('~/start', '~/stop'))),
    'feature_tracker': dict(visual_servo=NodeGrants(
        publish=('phi', 'features', *_DIAG), subscribe=('image', 'camera_features', 'joint_states'),
        serve=('~/reset',), optional=('image', 'camera_features', 'joint_states'))),     # tracker.input
    'visual_servo_controller': dict(visual_servo=NodeGrants(
        publish=('commands', 'controller_state', *_DIAG), subscribe=('phi', 'reference'), serve=('~/start', '~/stop'))),
    'excitation_source': dict(identification=NodeGrants(
        publish=('commands', 'excitation_state', *_DIAG), subscribe=('joint_states',), serve=('~/start', '~/stop'))),
    # estimator.input_topic is plant_state unless the scenario says otherwise (then: --subscribe)
    'parameter_estimator': {'*': NodeGrants(
        publish=('estimates', *_DIAG), subscribe=('plant_state',), serve=('~/reset', '~/freeze'))},
    # the recorder reads every topic of its namespace and /diagnostics, and writes none but its own diagnostics
    'bag_recorder': {'*': NodeGrants(publish=_DIAG, subscribe=(EVERY_TOPIC, *_DIAG))},
    # the live view reads every topic of its namespace and /diagnostics, and writes none (Foxglove is its output)
    'live_view': {'*': NodeGrants(subscribe=(EVERY_TOPIC, *_DIAG))},
    'control_loop': dict(
        barrier=NodeGrants(publish=_DIAG, hosts=('{plant}', 'barrier_controller')),
        pmsm=NodeGrants(publish=_DIAG, hosts=('{plant}', 'pmsm_hosm_controller')),
        ra_pkm=NodeGrants(publish=_DIAG, hosts=('{plant}', 'ra_pkm_controller')),
        visual_servo=NodeGrants(publish=_DIAG, hosts=('{plant}', 'feature_tracker', 'visual_servo_controller')),
        # the estimator is fed plant_state in process (robust_control_ros.ros.composed.ComposedLoop.observe)
        identification=NodeGrants(publish=_DIAG, hosts=('{plant}', 'excitation_source', 'parameter_estimator'))),
    # robust-control run: records every topic of the namespace and calls the start services (<system>/runspec.py)
    'scenario_runner': dict(
        barrier=NodeGrants(subscribe=(EVERY_TOPIC, *_DIAG), call=('barrier_controller/open',)),
        pmsm=NodeGrants(subscribe=(EVERY_TOPIC, *_DIAG), call=('{plant}/reset', 'pmsm_hosm_controller/start')),
        ra_pkm=NodeGrants(subscribe=(EVERY_TOPIC, *_DIAG), call=('{plant}/reset', 'ra_pkm_controller/start')),
        visual_servo=NodeGrants(subscribe=(EVERY_TOPIC, *_DIAG),
                                call=('{plant}/reset', 'feature_tracker/reset', 'visual_servo_controller/start')),
        identification=NodeGrants(subscribe=(EVERY_TOPIC, *_DIAG),
                                  call=('parameter_estimator/reset', 'excitation_source/start'))),
}

#: The nodes that can hold the plant of a run (behind its joint_states and commands, or, ``sim_drives``, behind
#: the CAN bridge that is: its ``~/reset`` restarts the experiment).
PLANT_NODES = ('plant_simulator', 'can_bridge', 'sim_drives')


@dataclass(frozen=True)
class EnclaveGrants:
    """What one enclave (one process) may do, in full ROS names.

    Attributes
    ----------
    enclave : str
        ``/<ns>/<node>``.
    publish, subscribe, serve, call : frozenset of str
        Absolute ROS topic and service names (``/barrier/commands``); a name may end in ``*``.
    optional : frozenset of str
        The topics among them that the node creates only in some configurations (:attr:`NodeGrants.optional`).
    """

    enclave: str
    publish: frozenset = field(default_factory=frozenset)
    subscribe: frozenset = field(default_factory=frozenset)
    serve: frozenset = field(default_factory=frozenset)
    call: frozenset = field(default_factory=frozenset)
    optional: frozenset = field(default_factory=frozenset)

    def merged(self, other):
        """These grants and ``other``'s."""
        return replace(self, publish=self.publish | other.publish, subscribe=self.subscribe | other.subscribe,
                       serve=self.serve | other.serve, call=self.call | other.call,
                       optional=self.optional | other.optional)

    def covers(self, other):
        """True if everything ``other`` grants is granted here too (names compared as written)."""
        return (other.publish <= self.publish and other.subscribe <= self.subscribe and other.serve <= self.serve
                and other.call <= self.call)


def split_enclave(enclave):
    """``('/barrier', 'barrier_controller')`` for ``'/barrier/barrier_controller'``; ConfigError if malformed.

    An enclave name is an absolute ROS namespace: ``/`` then tokens of letters, digits and ``_`` (not starting
    with a digit) joined by single ``/``, no trailing ``/``.
    """
    if not isinstance(enclave, str) or not enclave.startswith('/') or enclave == '/':
        raise ConfigError('enclave', f'must be an absolute name such as /barrier/barrier_controller, got {enclave!r}')
    tokens = enclave[1:].split('/')
    for token in tokens:
        if not token or not (token[0].isalpha() or token[0] == '_') or not all(
                c.isascii() and (c.isalnum() or c == '_') for c in token):
            raise ConfigError('enclave', f'{enclave!r} is not a valid name: each part between "/" is letters, '
                                         'digits and "_", not starting with a digit (e.g. /barrier/barrier_controller)')
    namespace = '/' + '/'.join(tokens[:-1])
    return namespace, tokens[-1]


def ros_name(name, namespace, node):
    """The absolute ROS name of ``name`` (relative, ``/absolute`` or ``~/private``) for ``node`` in ``namespace``."""
    base = namespace.rstrip('/')
    if name.startswith('/'):
        return name
    if name.startswith('~/'):
        return f'{base}/{node}/{name[2:]}'
    return f'{base}/{name}'


def known_nodes():
    """Node names the table knows, sorted."""
    return sorted(NODE_GRANTS)


def _system_of(namespace, system):
    if system is not None:
        if system not in SYSTEMS:
            raise ConfigError('system', f'unknown system {system!r} (known: {", ".join(SYSTEMS)})')
        return system
    base = namespace.rstrip('/').rsplit('/', 1)[-1]
    return base if base in SYSTEMS else None


def _row(node, system, namespace):
    rows = NODE_GRANTS[node]
    if system in rows:
        return rows[system]
    if '*' in rows:
        return rows['*']
    if system is None and len(rows) == 1:      # a node of one system only: the namespace does not matter
        return next(iter(rows.values()))
    if system is None:
        raise ConfigError('system', f'{node} in {namespace}: the namespace names no system; give the system '
                                    f'(one of {", ".join(sorted(rows))})')
    raise ConfigError('enclave', f'{node} is not a node of the {system} system (it runs in: '
                                 f'{", ".join(sorted(rows))})')


def _node_grants(enclave, namespace, node, row, plant):
    def names(items, local=node):
        return frozenset(ros_name(item.format(plant=plant), namespace, local) for item in items)

    publish = set(names((*COMMON_PUBLISH, *row.publish)))
    serve = set(names(f'~/{service}' for service in PARAMETER_SERVICES)) | names(row.serve)
    if row.lifecycle:
        publish |= names((LIFECYCLE_TOPIC,))
        serve |= names(f'~/{service}' for service in LIFECYCLE_SERVICES)
    return EnclaveGrants(enclave, publish=frozenset(publish), subscribe=names((*COMMON_SUBSCRIBE, *row.subscribe)),
                         serve=frozenset(serve), call=names(row.call), optional=names(row.optional))


def enclave_grants(enclave, *, system=None, plant='plant_simulator'):
    """The grants of the table for ``enclave`` (``/<ns>/<node>``).

    Parameters
    ----------
    enclave : str
        ``/<namespace>/<node>``; the node name picks the row of :data:`NODE_GRANTS`.
    system : str, optional
        The system (:data:`SYSTEMS`) when the namespace is not named after it (default: the namespace's last part).
    plant : str
        The node that holds the plant of the run (``scenario.plant_node``): ``plant_simulator``, ``can_bridge`` (a
        scenario with a ``can:`` section) or ``sim_drives`` (``can.simulate: process``: a composed loop then hosts
        the ``can_bridge``).  It matters to the processes that host or call the plant (``control_loop``,
        ``scenario_runner``).

    Returns
    -------
    EnclaveGrants

    Raises
    ------
    ConfigError
        A malformed enclave name, a node the table does not know (naming it), a node of another system.
    """
    namespace, node = split_enclave(enclave)
    if node not in NODE_GRANTS:
        raise ConfigError('enclave', f'unknown node {node!r} in {enclave}: no grants are known for it (known nodes: '
                                     f'{", ".join(known_nodes())}); give explicit grants (--publish, --subscribe, '
                                     '--serve, --call) to enrol it')
    if plant not in PLANT_NODES:
        raise ConfigError('plant', f'must be one of {", ".join(PLANT_NODES)}, got {plant!r}')
    system = _system_of(namespace, system)
    row = _row(node, system, namespace)
    grants = _node_grants(enclave, namespace, node, row, plant)
    if not row.hosts:
        return grants
    in_loop = 'can_bridge' if plant == 'sim_drives' else plant      # the devices run outside the loop's process
    hosted = [_node_grants(enclave, namespace, name.format(plant=in_loop), _row(name.format(plant=in_loop), system,
                                                                                namespace), plant)
              for name in row.hosts]
    inside = frozenset().union(*(h.publish for h in hosted))
    for each in hosted:
        grants = grants.merged(replace(each, subscribe=each.subscribe - inside))
    return grants


def explicit_grants(enclave, *, publish=(), subscribe=(), serve=(), call=()):
    """Grants named on the command line (relative names are under the enclave's namespace), plus what every
    node needs (:data:`COMMON_PUBLISH`, :data:`COMMON_SUBSCRIBE`, its parameter services)."""
    namespace, node = split_enclave(enclave)
    row = NodeGrants(publish=tuple(publish), subscribe=tuple(subscribe), serve=tuple(serve), call=tuple(call))
    for kind, names in (('publish', publish), ('subscribe', subscribe), ('serve', serve), ('call', call)):
        for name in names:
            if not name or any(c.isspace() for c in name) or '{' in name:
                raise ConfigError(f'--{kind}', f'{name!r} is not a topic or service name')
    return _node_grants(enclave, namespace, node, row, 'plant_simulator')


def dds_topics(grants):
    """``(publish, subscribe)``: the sorted DDS topic names of ``grants``, as the permissions document lists them.

    A topic ``/a/b`` is ``rt/a/b``; a service answered is read on ``rq/<name>Request`` and written on
    ``rr/<name>Reply``, a service called the other way round.  Both include :data:`DISCOVERY_TOPIC`.
    """
    def rt(name):
        return 'rt' + name

    publish = {rt(t) for t in grants.publish} | {f'rr{s}Reply' for s in grants.serve} | {
        f'rq{s}Request' for s in grants.call} | {DISCOVERY_TOPIC}
    subscribe = {rt(t) for t in grants.subscribe} | {f'rq{s}Request' for s in grants.serve} | {
        f'rr{s}Reply' for s in grants.call} | {DISCOVERY_TOPIC}
    return sorted(publish), sorted(subscribe)
