"""The grants table against the running nodes: what the barrier's nodes, a composed loop and the CAN bridge create.

DDS Security is off here (the nodes run as usual); the test reads the ROS graph and compares each node's
publishers, subscriptions, services and clients with :data:`robust_control_ros.security.grants.NODE_GRANTS`, and
checks that the enclave's permissions document lists the DDS topic of every one of them.
"""
import os
import random

import pytest

from robust_control_ros.security.grants import COMMON_SUBSCRIBE, EnclaveGrants, dds_topics, enclave_grants
from robust_control_ros.security.keystore import create_enclave, create_keystore, enclave_dir, read_permissions

DOMAIN_ID = '75'
#: A multicast group of this run only (the drives' CAN bus), so that no other run on this host meets it.
GROUP = f'239.{random.randint(1, 254)}.{random.randint(1, 254)}.{random.randint(1, 254)}'
#: case -> (namespace, {enclave node: (module, extra arguments, nodes of that process in the graph)})
CASES = {
    'barrier nodes': ('/barrier', {
        'plant_simulator': ('robust_control_ros.nodes.plant_simulator', (), ('plant_simulator',)),
        'barrier_controller': ('robust_control_ros.nodes.barrier_controller', (), ('barrier_controller',))}),
    'pmsm composed loop': ('/pmsm', {
        'control_loop': ('robust_control_ros.nodes.control_loop', ('-p', 'scenario:=pmsm_s1'),
                         ('control_loop', 'plant_simulator', 'pmsm_hosm_controller'))}),
    'barrier CAN bridge': ('/barrier', {
        'can_bridge': ('robust_control_ros.nodes.can_bridge', ('-p', 'scenario:=barrier_open_can'), ('can_bridge',))}),
    # the simulated drives in a process of their own, on a multicast group of this test only
    'RA-PKM simulated drives': ('/ra_pkm', {
        'sim_drives': ('robust_control_ros.nodes.sim_drives',
                       ('-p', 'scenario:=ra_pkm_s1_can_udp', '-p', f'can.bus.channel:={GROUP}'), ('sim_drives',))}),
}


@pytest.fixture
def ros_env(monkeypatch):
    """DDS on this host, on this file's domain, for this process and the node processes."""
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.setenv('ROS_DOMAIN_ID', DOMAIN_ID)
    monkeypatch.setenv('PYTHONUNBUFFERED', '1')
    return dict(os.environ)


def _graph(probe, namespace, nodes):
    """``(publish, subscribe, serve, call)``: the endpoints of ``nodes`` (one process) as the ROS graph shows them."""
    def names(query):
        found = set()
        for node in nodes:
            try:
                found |= {name for name, _ in query(node, namespace)}
            except Exception:           # the node is not discovered yet
                pass
        return frozenset(found)
    return (names(probe.get_publisher_names_and_types_by_node),
            names(probe.get_subscriber_names_and_types_by_node),
            names(probe.get_service_names_and_types_by_node),
            names(probe.get_client_names_and_types_by_node))


def _matches(actual, grants):
    """Every endpoint is granted, and every grant is an endpoint, but /clock (read only with use_sim_time) and the
    topics the table marks as created in some configurations only."""
    wanted = (grants.publish, grants.subscribe, grants.serve, grants.call)
    spare = grants.optional | set(COMMON_SUBSCRIBE)
    return all(a <= w and not (w - a) - spare for a, w in zip(actual, wanted))


@pytest.mark.parametrize('case', CASES)
def test_running_nodes_create_exactly_the_topics_and_services_of_the_table(start_node, probe, tmp_path, case):
    namespace, processes = CASES[case]
    started = {node: start_node(module, '-r', f'__ns:={namespace}', *args)
               for node, (module, args, _) in processes.items()}
    expected = {node: enclave_grants(f'{namespace}/{node}') for node in processes}
    seen = {}

    def all_match():
        for node, (_, _, graph_nodes) in processes.items():
            seen[node] = _graph(probe, namespace, graph_nodes)
        return all(_matches(seen[node], expected[node]) for node in processes)

    probe.spin_until(all_match, timeout=150.0)
    for node, process in started.items():
        assert process.process.poll() is None, f'{node} exited: {process.stop()[2][-2000:]}'
        grants = expected[node]
        spare = grants.optional | set(COMMON_SUBSCRIBE)
        for kind, actual, want in zip(('publishers', 'subscriptions', 'services', 'clients'), seen[node],
                                      (grants.publish, grants.subscribe, grants.serve, grants.call)):
            assert actual <= want and not (want - actual) - spare, (
                f'{node} {kind}: running but not in the table {sorted(actual - want)}, in the table but not '
                f'running {sorted((want - actual) - spare)}')

    keystore = tmp_path / 'keystore'
    create_keystore(keystore, int(DOMAIN_ID))
    for node in processes:
        enclave = f'{namespace}/{node}'
        create_enclave(keystore, enclave_grants(enclave))
        _, _, publish, subscribe = read_permissions(enclave_dir(keystore, enclave) / 'permissions.xml')
        actual = seen[node]
        running = EnclaveGrants(enclave, publish=actual[0], subscribe=actual[1], serve=actual[2], call=actual[3])
        need_publish, need_subscribe = dds_topics(running)
        assert set(need_publish) <= publish, sorted(set(need_publish) - publish)
        assert set(need_subscribe) <= subscribe, sorted(set(need_subscribe) - subscribe)
