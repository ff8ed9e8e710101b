"""What a run needs to start its nodes enrolled: the security environment and each process's ``--enclave``.

``rcl`` turns DDS Security on from the environment of each process (``ROS_SECURITY_ENABLE``,
``ROS_SECURITY_STRATEGY``, ``ROS_SECURITY_KEYSTORE``) and picks the process's identity from
``--ros-args --enclave /<ns>/<node>``: the directory ``enclaves/<ns>/<node>`` of the keystore.  With
``Enforce`` a process whose enclave is missing does not start, and a participant without an identity from the
keystore's CA is not admitted to the domain.
"""
import os
from dataclasses import dataclass
from pathlib import Path

from robust_control_ros.errors import ConfigError
from robust_control_ros.security.fastdds import fastdds_security
from robust_control_ros.security.grants import dds_topics, enclave_grants
from robust_control_ros.security.keystore import (create_enclave, create_keystore, enclave_dir, enclave_exists,
                                                  keystore_domain, read_permissions)

__all__ = ['SecurityLaunch', 'security_launch', 'security_environment']


@dataclass(frozen=True)
class SecurityLaunch:
    """The environment and per-process arguments of an enrolled run.

    Attributes
    ----------
    env : dict
        ``ROS_SECURITY_ENABLE=true``, ``ROS_SECURITY_STRATEGY=Enforce``, ``ROS_SECURITY_KEYSTORE=<absolute DIR>``
        (only these: merge them into the processes' environment).
    arguments : dict
        Node name -> ``('--ros-args', '--enclave', '/<ns>/<node>')``, to append to the node's command line.
    enclaves : dict
        Node name -> enclave name.
    created : tuple of str
        Enclaves (and ``'keystore'``) created by this call.
    """

    env: dict
    arguments: dict
    enclaves: dict
    created: tuple


def security_environment(keystore):
    """The three variables that turn DDS Security on, enforced, with ``keystore``."""
    return {'ROS_SECURITY_ENABLE': 'true', 'ROS_SECURITY_STRATEGY': 'Enforce',
            'ROS_SECURITY_KEYSTORE': str(Path(keystore).resolve())}


def security_launch(keystore, namespace, nodes, *, system=None, plant='plant_simulator', domain_id=None,
                    check_fastdds=True):
    """The environment and ``--enclave`` arguments that run ``nodes`` of ``namespace`` enrolled in ``keystore``.

    Missing pieces are created: the keystore itself when ``keystore`` is missing or an empty directory (for
    ``domain_id``), and each node's enclave ``/<namespace>/<node>`` with the grants of
    :data:`robust_control_ros.security.grants.NODE_GRANTS`.  An enclave that exists is kept as it is, but it must
    grant at least what the table gives the node.

    Parameters
    ----------
    keystore : str or pathlib.Path
        The keystore directory (``robust-control run <scenario> --keystore DIR``).
    namespace : str
        The scenario's namespace, e.g. ``'/barrier'``.
    nodes : sequence of str
        The processes to enrol, by node name: ``scenario.nodes`` in separate execution, ``['control_loop']`` (and
        ``scenario.outside_loop_nodes``) in composed; add ``'scenario_runner'`` for the runner's own process (it records and calls the start
        services, so under ``Enforce`` it needs an enclave too).
    system : str, optional
        ``scenario.system`` when the namespace is not named after it.
    plant : str
        ``scenario.plant_node``: ``plant_simulator``, ``can_bridge`` for a scenario with a ``can:`` section, or
        ``sim_drives`` with ``can.simulate: process``.
    domain_id : int, optional
        The DDS domain of the run (default: ``ROS_DOMAIN_ID``, else 0).  It must be the keystore's.
    check_fastdds : bool
        Refuse first when the installed Fast DDS has no DDS Security (:func:`~robust_control_ros.security.fastdds.
        fastdds_security`): there every enrolled node would fail at start ("This Fast DDS version doesn't have the
        security libraries").

    Returns
    -------
    SecurityLaunch

    Raises
    ------
    ConfigError
        One line naming the keystore, the enclave or the node: a directory that is not a keystore, a keystore of
        another domain, a node the table does not know, an existing enclave that grants less than the table; or
        naming ``--keystore`` when Fast DDS cannot enforce security.  Nothing is written then.
    """
    if check_fastdds:
        state = fastdds_security()
        if not state.available:
            raise ConfigError('--keystore', f'{state.reason}; DDS Security needs a ROS 2 install whose Fast DDS has '
                                            'it (docs/security.md)')
    if domain_id is None:
        raw = os.environ.get('ROS_DOMAIN_ID', '') or '0'
        try:
            domain_id = int(raw)
        except ValueError:
            raise ConfigError('ROS_DOMAIN_ID', f'must be an integer, got {raw!r}') from None
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    if not ns:
        raise ConfigError('namespace', f'must be an absolute namespace such as /barrier, got {namespace!r}')
    enclaves = {node: f'{ns}/{node}' for node in nodes}
    wanted = {node: enclave_grants(enclave, system=system, plant=plant) for node, enclave in enclaves.items()}
    created = []
    if create_keystore(keystore, domain_id):
        created.append('keystore')
    domain = keystore_domain(keystore)
    if domain != domain_id:
        raise ConfigError(str(keystore), f'is a keystore for ROS_DOMAIN_ID {domain}, the run is on {domain_id}: '
                                         'create one for this domain (robust-control keystore create DIR '
                                         f'--domain-id {domain_id})')
    for node, enclave in enclaves.items():
        if enclave_exists(keystore, enclave):
            _check_covers(keystore, enclave, wanted[node])
        else:
            create_enclave(keystore, wanted[node])
            created.append(enclave)
    return SecurityLaunch(env=security_environment(keystore),
                          arguments={node: ('--ros-args', '--enclave', enclave) for node, enclave in enclaves.items()},
                          enclaves=enclaves, created=tuple(created))


def _check_covers(keystore, enclave, grants):
    path = enclave_dir(keystore, enclave) / 'permissions.xml'
    subject, domains, publish, subscribe = read_permissions(path)
    want_publish, want_subscribe = dds_topics(grants)
    missing = sorted((set(want_publish) - publish) | (set(want_subscribe) - subscribe))
    if subject != f'CN={enclave}':
        raise ConfigError(str(path), f'is the grant of {subject}, not of CN={enclave}')
    if missing:
        raise ConfigError(str(path), f'does not grant {", ".join(missing[:3])}{" ..." if len(missing) > 3 else ""} '
                                     f'that the node needs: run `robust-control keystore enclave {keystore} '
                                     f'{enclave} --replace`')
