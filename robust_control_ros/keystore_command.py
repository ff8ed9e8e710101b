"""``robust-control keystore``: DDS Security keystores (the SROS2 layout) whose enclaves grant each node its own topics.

    robust-control keystore create DIR [--domain-id N]
                                  a CA (ECDSA P-256), the signed governance of domain N (default ROS_DOMAIN_ID
                                  or 0); a keystore already there is left as it is
    robust-control keystore enclave DIR /<ns>/<node> [...] [--system S] [--plant can_bridge]
                                  [--publish T ...] [--subscribe T ...] [--serve S ...] [--call S ...] [--replace]
                                  an identity signed by the CA and signed permissions granting the node's own topics
                                  and services (robust_control_ros.security.grants), plus any named here

Then run a node enrolled, as with ``ros2 security``:
``ROS_SECURITY_ENABLE=true ROS_SECURITY_STRATEGY=Enforce ROS_SECURITY_KEYSTORE=DIR
ros2 run robust_control_ros barrier_controller --ros-args -r __ns:=/barrier --enclave /barrier/barrier_controller``.
Bad input (a directory that is not a keystore, one that cannot be written, a malformed enclave name, a node the
table does not know without explicit grants) gives one line naming it and exit status 2; nothing is deleted.
See docs/security.md.
"""
import argparse
import os
import sys
from pathlib import Path

from robust_control_ros.errors import ConfigError

__all__ = ['EXIT_BAD_INPUT', 'add_keystore_parser', 'main', 'run_create', 'run_enclave']

#: Exit status for bad input.
EXIT_BAD_INPUT = 2


def add_keystore_parser(subparsers):
    """Add ``keystore`` and its verbs to the ``robust-control`` subparsers."""
    keystore = subparsers.add_parser(
        'keystore', help='DDS Security keystores (SROS2 layout): create, enclave',
        description='Create SROS2-layout DDS Security keystores whose enclaves grant each node only its own '
                    'topics and services (docs/security.md).')
    verbs = keystore.add_subparsers(dest='keystore_command', required=True, metavar='{create,enclave}')

    create = verbs.add_parser('create', help='create a keystore: CA and signed governance',
                              description='Create a keystore in DIR (missing or empty): one ECDSA P-256 CA as '
                                          'identity and permissions CA, and the signed governance document.')
    create.add_argument('directory', metavar='DIR', type=Path, help='keystore directory')
    create.add_argument('--domain-id', type=int, default=None, metavar='N',
                        help='DDS domain the governance covers (default: ROS_DOMAIN_ID, else 0)')

    enclave = verbs.add_parser(
        'enclave', help='create enclaves: identity and signed permissions of a node',
        description='Create the enclave /<ns>/<node> in the keystore DIR: a certificate signed by the identity CA '
                    'and permissions, signed by the permissions CA, that grant exactly the topics and services of '
                    'the node named by the last part (and what every rclpy node needs).',
        epilog='Names given to --publish, --subscribe, --serve and --call are relative to the namespace '
               '(commands), absolute (/diagnostics) or private to the node (~/reset); they add to the grants of a '
               'known node and are the only grants of another one.')
    enclave.add_argument('directory', metavar='DIR', type=Path, help='keystore directory')
    enclave.add_argument('enclaves', nargs='+', metavar='ENCLAVE', help='enclave names /<ns>/<node>')
    enclave.add_argument('--system', default=None,
                         help='the system of the namespace when it is not named after it (barrier, pmsm, ra_pkm, '
                              'visual_servo, identification)')
    enclave.add_argument('--plant', default='plant_simulator', choices=('plant_simulator', 'can_bridge'),
                         help='the plant node of the run, for control_loop and scenario_runner (default '
                              'plant_simulator)')
    for option, what in (('--publish', 'topics it may publish'), ('--subscribe', 'topics it may subscribe'),
                         ('--serve', 'services it may answer'), ('--call', 'services it may call')):
        enclave.add_argument(option, nargs='+', default=[], metavar='NAME', help=f'more {what}')
    enclave.add_argument('--replace', action='store_true',
                         help='replace the permissions of an existing enclave that grant other topics')
    return keystore


def main(args):
    """Run ``robust-control keystore <verb>`` (argparse namespace); return the exit status."""
    verb = args.keystore_command
    try:
        if verb == 'create':
            return run_create(args.directory, args.domain_id)
        if verb == 'enclave':
            return run_enclave(args)
    except ConfigError as exc:
        print(f'robust-control keystore {verb}: {exc}', file=sys.stderr)
        return EXIT_BAD_INPUT
    raise ValueError(f'unknown keystore command {verb!r}')


def _default_domain():
    raw = os.environ.get('ROS_DOMAIN_ID', '') or '0'
    try:
        return int(raw)
    except ValueError:
        raise ConfigError('ROS_DOMAIN_ID', f'must be an integer, got {raw!r}') from None


def _note_enforcement():
    from robust_control_ros.security.fastdds import fastdds_security
    state = fastdds_security()
    if not state.available:
        print(f'note: {state.reason}; the keystore takes effect with a Fast DDS that has DDS Security '
              '(a full ROS 2 install)', file=sys.stderr)


def run_create(directory, domain_id=None):
    """``keystore create``: make the keystore (or find it there) and say which."""
    from robust_control_ros.security.keystore import create_keystore, keystore_domain
    domain_id = _default_domain() if domain_id is None else domain_id
    if create_keystore(directory, domain_id):
        print(f'created keystore {directory} (CA, governance for ROS_DOMAIN_ID {domain_id})')
        _note_enforcement()
    else:
        print(f'{directory} is a keystore already (ROS_DOMAIN_ID {keystore_domain(directory)}); nothing changed')
    return 0


def run_enclave(args):
    """``keystore enclave``: one enclave per name, from the table and the explicit grants."""
    from robust_control_ros.security.grants import NODE_GRANTS, dds_topics, enclave_grants, explicit_grants, \
        split_enclave
    from robust_control_ros.security.keystore import create_enclave, is_keystore
    if not is_keystore(args.directory):
        raise ConfigError(str(args.directory), 'is not a keystore: create it with `robust-control keystore create '
                                               f'{args.directory}`')
    extra = {'publish': args.publish, 'subscribe': args.subscribe, 'serve': args.serve, 'call': args.call}
    planned = []
    for enclave in args.enclaves:              # every name checked before anything is written
        _, node = split_enclave(enclave)
        grants = explicit_grants(enclave, **extra)
        if node in NODE_GRANTS:
            grants = enclave_grants(enclave, system=args.system, plant=args.plant).merged(grants)
        elif not any(extra.values()):
            enclave_grants(enclave)            # the ConfigError naming the unknown node
        planned.append(grants)
    for grants in planned:
        result = create_enclave(args.directory, grants, replace=args.replace)
        publish, subscribe = dds_topics(grants)
        identity = 'new identity' if result.created else 'identity kept'
        print(f'enclave {grants.enclave}: {identity}, permissions {result.permissions} ({len(publish)} DDS topics '
              f'published, {len(subscribe)} subscribed) in {result.path}')
    _note_enforcement()
    return 0


if __name__ == '__main__':
    parser = argparse.ArgumentParser(prog='robust-control')
    add_keystore_parser(parser.add_subparsers(dest='command', required=True))
    sys.exit(main(parser.parse_args()))
