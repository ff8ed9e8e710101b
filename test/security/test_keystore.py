"""Keystores in the SROS2 layout: certificate chain, signed documents, per-node grants, the CLI and bad input.

In-process and without DDS.  The S/MIME signatures are checked twice: with ``openssl smime -verify`` (when
``openssl`` is on PATH) and with :func:`robust_control_ros.security.smime.verify_smime` (``cryptography`` only).
"""
import argparse
import datetime
import fnmatch
import os
import shutil
import subprocess
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.asymmetric import ec

from robust_control_ros import keystore_command
from robust_control_ros.errors import ConfigError
from robust_control_ros.security import grants as table
from robust_control_ros.security.fastdds import fastdds_security
from robust_control_ros.security.grants import dds_topics, enclave_grants, explicit_grants
from robust_control_ros.security.keystore import (create_enclave, create_keystore, enclave_dir, read_permissions)
from robust_control_ros.security.launch import security_launch
from robust_control_ros.security.smime import SmimeError, verify_smime

DOMAIN = 64
OPENSSL = shutil.which('openssl')
#: Every (system, node) row of the table with a namespace named after the system.
TABLE_ROWS = [(system if system != '*' else 'barrier', node)
              for node, rows in table.NODE_GRANTS.items() for system in rows]


def _cli(*argv):
    parser = argparse.ArgumentParser(prog='robust-control')
    keystore_command.add_keystore_parser(parser.add_subparsers(dest='command', required=True))
    return keystore_command.main(parser.parse_args(['keystore', *map(str, argv)]))


def _cert(path):
    return x509.load_pem_x509_certificate(Path(path).read_bytes())


def _snapshot(root):
    """Every path under ``root`` with its bytes (symlinks by target)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            path = Path(dirpath) / name
            out[str(path)] = (os.readlink(path) if path.is_symlink() else
                              None if path.is_dir() else path.read_bytes())
    return out


@pytest.fixture(scope='module')
def keystore(tmp_path_factory):
    """A keystore with the enclaves of the barrier's nodes."""
    path = tmp_path_factory.mktemp('security') / 'keystore'
    create_keystore(path, DOMAIN)
    for node in ('plant_simulator', 'barrier_controller', 'bag_recorder'):
        create_enclave(path, enclave_grants(f'/barrier/{node}'))
    return path


# -- layout and certificate chain ----------------------------------------------------------------------------

def test_layout_is_the_sros2_one(keystore):
    for name in ('public/ca.cert.pem', 'public/identity_ca.cert.pem', 'public/permissions_ca.cert.pem',
                 'private/ca.key.pem', 'private/identity_ca.key.pem', 'private/permissions_ca.key.pem',
                 'enclaves/governance.xml', 'enclaves/governance.p7s'):
        assert (keystore / name).is_file(), name
    enclave = keystore / 'enclaves/barrier/barrier_controller'
    for name in ('cert.pem', 'key.pem', 'identity_ca.cert.pem', 'permissions_ca.cert.pem', 'governance.p7s',
                 'permissions.xml', 'permissions.p7s'):
        assert (enclave / name).is_file(), name
    assert (enclave / 'identity_ca.cert.pem').read_bytes() == (keystore / 'public/ca.cert.pem').read_bytes()
    assert (enclave / 'governance.p7s').read_bytes() == (keystore / 'enclaves/governance.p7s').read_bytes()
    assert os.stat(enclave / 'key.pem').st_mode & 0o077 == 0, 'an enclave key must be private to its owner'
    assert os.stat(keystore / 'private/ca.key.pem').st_mode & 0o077 == 0


def test_enclave_certificate_is_signed_by_the_identity_ca_and_valid_now(keystore, tmp_path):
    ca = _cert(keystore / 'public/identity_ca.cert.pem')
    cert = _cert(keystore / 'enclaves/barrier/barrier_controller/cert.pem')
    cert.verify_directly_issued_by(ca)         # issuer name and ECDSA signature
    ca.verify_directly_issued_by(ca)           # the CA is self-signed
    now = datetime.datetime.now(datetime.timezone.utc)
    for each in (ca, cert):
        assert each.not_valid_before_utc <= now < each.not_valid_after_utc
        assert isinstance(each.public_key().curve, ec.SECP256R1)
    assert cert.not_valid_after_utc <= ca.not_valid_after_utc
    assert cert.subject.rfc4514_string() == 'CN=/barrier/barrier_controller'
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    assert ca.extensions.get_extension_for_class(x509.KeyUsage).value.key_cert_sign
    assert not cert.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    usage = cert.extensions.get_extension_for_class(x509.KeyUsage).value
    assert usage.digital_signature and not usage.key_cert_sign
    create_keystore(tmp_path / 'other', DOMAIN)
    with pytest.raises(InvalidSignature):       # same CA name, another key
        cert.verify_directly_issued_by(_cert(tmp_path / 'other/public/ca.cert.pem'))


@pytest.mark.skipif(OPENSSL is None, reason='no openssl on PATH')
def test_certificate_chain_verifies_with_openssl(keystore):
    result = subprocess.run([OPENSSL, 'verify', '-CAfile', str(keystore / 'public/identity_ca.cert.pem'),
                             str(keystore / 'enclaves/barrier/plant_simulator/cert.pem')],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and result.stdout.strip().endswith(': OK'), result.stdout + result.stderr


# -- signed documents -------------------------------------------------------------------------------------------

SIGNED = [('enclaves/governance.p7s', 'enclaves/governance.xml'),
          ('enclaves/barrier/barrier_controller/permissions.p7s', 'enclaves/barrier/barrier_controller/permissions.xml'),
          ('enclaves/barrier/bag_recorder/permissions.p7s', 'enclaves/barrier/bag_recorder/permissions.xml')]


@pytest.mark.skipif(OPENSSL is None, reason='no openssl on PATH')
@pytest.mark.parametrize('signed, document', SIGNED)
def test_smime_signature_verifies_with_openssl_and_holds_the_xml(keystore, signed, document):
    result = subprocess.run([OPENSSL, 'smime', '-verify', '-text', '-in', str(keystore / signed),
                             '-CAfile', str(keystore / 'public/permissions_ca.cert.pem')],
                            capture_output=True, timeout=60)
    assert result.returncode == 0, result.stderr.decode()
    # S/MIME signs text in canonical form (CRLF line ends); the document is the same text
    assert result.stdout.replace(b'\r\n', b'\n') == (keystore / document).read_bytes()


@pytest.mark.skipif(OPENSSL is None, reason='no openssl on PATH')
def test_openssl_refuses_a_changed_permissions_document(keystore, tmp_path):
    changed = (keystore / SIGNED[1][0]).read_bytes().replace(b'<topic>rt/barrier/controller_state</topic>',
                                                             b'<topic>rt/barrier/plant_state</topic>')
    (tmp_path / 'changed.p7s').write_bytes(changed)
    result = subprocess.run([OPENSSL, 'smime', '-verify', '-text', '-in', str(tmp_path / 'changed.p7s'),
                             '-CAfile', str(keystore / 'public/permissions_ca.cert.pem')],
                            capture_output=True, timeout=60)
    assert result.returncode != 0


@pytest.mark.parametrize('signed, document', SIGNED)
def test_smime_signature_verifies_with_cryptography_and_holds_the_xml(keystore, signed, document):
    ca = _cert(keystore / 'public/permissions_ca.cert.pem')
    assert verify_smime((keystore / signed).read_bytes(), ca) == (keystore / document).read_bytes()


def test_cryptography_check_refuses_a_changed_document_and_another_ca(keystore, tmp_path):
    ca = _cert(keystore / 'public/permissions_ca.cert.pem')
    signed = (keystore / SIGNED[1][0]).read_bytes()
    with pytest.raises(SmimeError, match='changed'):
        verify_smime(signed.replace(b'rt/barrier/controller_state', b'rt/barrier/plant_state_x'), ca)
    create_keystore(tmp_path / 'other', DOMAIN)
    with pytest.raises(SmimeError, match='does not verify'):
        verify_smime(signed, _cert(tmp_path / 'other/public/permissions_ca.cert.pem'))


def test_governance_admits_only_authenticated_participants_and_protects_every_topic(keystore):
    import xml.etree.ElementTree as ET
    rule = ET.parse(keystore / 'enclaves/governance.xml').getroot().find('domain_access_rules/domain_rule')
    assert rule.findtext('domains/id') == str(DOMAIN)
    assert rule.findtext('allow_unauthenticated_participants') == 'false'
    assert rule.findtext('enable_join_access_control') == 'true'
    topic_rule = rule.find('topic_access_rules/topic_rule')
    assert topic_rule.findtext('topic_expression') == '*'
    for tag in ('enable_read_access_control', 'enable_write_access_control', 'enable_discovery_protection'):
        assert topic_rule.findtext(tag) == 'true', tag
    assert topic_rule.findtext('data_protection_kind') == 'ENCRYPT'


# -- grants ------------------------------------------------------------------------------------------------------

def _params(prefix, kind):
    suffix = 'Reply' if kind == 'rr' else 'Request'
    return {f'{kind}{prefix}/{s}{suffix}' for s in table.PARAMETER_SERVICES}


def test_barrier_controller_is_granted_exactly_its_topics_and_services(keystore):
    subject, domains, publish, subscribe = read_permissions(
        keystore / 'enclaves/barrier/barrier_controller/permissions.xml')
    assert subject == 'CN=/barrier/barrier_controller' and domains == {DOMAIN}
    own = '/barrier/barrier_controller'
    # docs/interfaces.md, "Boom barrier": commands and controller_state out, joint_states in, ~/open and ~/close
    assert publish == {'rt/barrier/commands', 'rt/barrier/controller_state', 'rt/diagnostics', 'rt/rosout',
                       'rt/parameter_events', 'ros_discovery_info', f'rr{own}/openReply', f'rr{own}/closeReply',
                       *_params(own, 'rr')}
    assert subscribe == {'rt/barrier/joint_states', 'rt/clock', 'ros_discovery_info', f'rq{own}/openRequest',
                         f'rq{own}/closeRequest', *_params(own, 'rq')}


@pytest.mark.parametrize('system, node', TABLE_ROWS)
def test_permissions_grant_exactly_the_table(tmp_path_factory, keystore, system, node):
    enclave = f'/{system}/{node}'
    path = keystore if system == 'barrier' and node in ('plant_simulator', 'barrier_controller', 'bag_recorder') \
        else _fresh_keystore(tmp_path_factory)
    if path is not keystore:
        create_enclave(path, enclave_grants(enclave))
    subject, domains, publish, subscribe = read_permissions(enclave_dir(path, enclave) / 'permissions.xml')
    want_publish, want_subscribe = dds_topics(enclave_grants(enclave))
    assert subject == f'CN={enclave}' and domains == {DOMAIN}
    assert publish == set(want_publish) and subscribe == set(want_subscribe)
    # a node answers only its own services (a control_loop those of the nodes it hosts)
    hosted = {node, *(h.format(plant='plant_simulator') for h in table.NODE_GRANTS[node][
        system if system in table.NODE_GRANTS[node] else '*'].hosts)}
    for topic in publish:
        if topic.startswith('rr/'):
            assert topic.split('/')[2] in hosted, topic


_FRESH = {}


def _fresh_keystore(factory):
    if 'path' not in _FRESH:
        _FRESH['path'] = factory.mktemp('table') / 'keystore'
        create_keystore(_FRESH['path'], DOMAIN)
    return _FRESH['path']


def _may(patterns, topic):
    return any(fnmatch.fnmatchcase(topic, pattern) for pattern in patterns)


def test_recorder_reads_every_topic_of_its_namespace_and_commands_nothing(keystore):
    _, _, publish, subscribe = read_permissions(keystore / 'enclaves/barrier/bag_recorder/permissions.xml')
    for topic in ('commands', 'joint_states', 'controller_state', 'plant_state'):
        assert _may(subscribe, f'rt/barrier/{topic}'), topic
        assert not _may(publish, f'rt/barrier/{topic}'), topic
    assert not _may(subscribe, 'rt/pmsm/commands'), 'the recorder of /barrier reads only /barrier'
    assert not any(t.startswith('rq/') for t in publish), 'the recorder calls no service'


def test_only_the_controller_may_command_the_plant(keystore):
    def may_publish(node, topic):
        return _may(read_permissions(keystore / f'enclaves/barrier/{node}/permissions.xml')[2], topic)
    assert may_publish('barrier_controller', 'rt/barrier/commands')
    assert not may_publish('plant_simulator', 'rt/barrier/commands')
    assert not may_publish('bag_recorder', 'rt/barrier/commands')
    assert not may_publish('barrier_controller', 'rt/barrier/joint_states'), 'a controller cannot fake measurements'
    assert not may_publish('plant_simulator', 'rq/barrier/barrier_controller/openRequest')


def test_composed_loop_keeps_its_internal_topics_off_dds():
    barrier = enclave_grants('/barrier/control_loop')
    assert {'/barrier/commands', '/barrier/joint_states', '/barrier/plant_state'} <= barrier.publish
    assert barrier.subscribe == {'/clock'}
    assert '/barrier/barrier_controller/open' in barrier.serve and '/barrier/plant_simulator/get_parameters' in barrier.serve
    pmsm = enclave_grants('/pmsm/control_loop')
    assert pmsm.subscribe == {'/clock', '/pmsm/reference'}
    can = enclave_grants('/ra_pkm/control_loop', plant='can_bridge')
    assert '/ra_pkm/can_bridge/recover' in can.serve and '/ra_pkm/plant_simulator/reset' not in can.serve


def test_devices_in_a_process_of_their_own_the_loop_hosts_the_bridge_the_runner_resets_the_devices():
    loop = enclave_grants('/ra_pkm/control_loop', plant='sim_drives')
    assert '/ra_pkm/can_bridge/recover' in loop.serve and '/ra_pkm/sim_drives/reset' not in loop.serve
    assert {'/ra_pkm/joint_states', '/ra_pkm/commands'} <= loop.publish
    drives = enclave_grants('/ra_pkm/sim_drives', plant='sim_drives')
    assert drives.publish >= {'/ra_pkm/plant_state', '/diagnostics'} and '/ra_pkm/commands' not in drives.publish
    assert '/ra_pkm/sim_drives/reset' in drives.serve
    runner = enclave_grants('/ra_pkm/scenario_runner', plant='sim_drives')
    assert runner.call == {'/ra_pkm/sim_drives/reset', '/ra_pkm/ra_pkm_controller/start'}


def test_runner_calls_only_the_start_services():
    runner = enclave_grants('/visual_servo/scenario_runner')
    assert runner.call == {'/visual_servo/plant_simulator/reset', '/visual_servo/feature_tracker/reset',
                           '/visual_servo/visual_servo_controller/start'}
    assert runner.publish == {'/rosout', '/parameter_events'}


def test_namespace_not_named_after_a_system_needs_the_system():
    with pytest.raises(ConfigError, match='system'):
        enclave_grants('/lab/plant_simulator')
    assert '/lab/plant_simulator/reset' in enclave_grants('/lab/plant_simulator', system='pmsm').serve
    assert enclave_grants('/lab/barrier_controller').publish >= {'/lab/commands'}
    with pytest.raises(ConfigError, match='not a node of the pmsm system'):
        enclave_grants('/pmsm/barrier_controller')


def test_explicit_grants_for_an_operator():
    grants = explicit_grants('/barrier/operator', call=('barrier_controller/open', '/barrier/barrier_controller/set_parameters'))
    assert grants.call == {'/barrier/barrier_controller/open', '/barrier/barrier_controller/set_parameters'}
    assert grants.publish == {'/rosout', '/parameter_events'}


# -- the CLI and bad input ---------------------------------------------------------------------------------------

def test_cli_creates_a_keystore_and_enclaves(tmp_path, capsys):
    path = tmp_path / 'ks'
    assert _cli('create', path, '--domain-id', DOMAIN) == 0
    ca = (path / 'public/ca.cert.pem').read_bytes()
    assert _cli('create', path) == 0, 'a keystore already there is fine'
    assert 'nothing changed' in capsys.readouterr().out
    assert (path / 'public/ca.cert.pem').read_bytes() == ca
    assert _cli('enclave', path, '/barrier/plant_simulator', '/barrier/barrier_controller') == 0
    key = (path / 'enclaves/barrier/plant_simulator/key.pem').read_bytes()
    assert _cli('enclave', path, '/barrier/plant_simulator') == 0
    assert 'identity kept, permissions unchanged' in capsys.readouterr().out
    assert (path / 'enclaves/barrier/plant_simulator/key.pem').read_bytes() == key


def test_cli_refuses_to_change_permissions_without_replace(tmp_path, capsys):
    path = tmp_path / 'ks'
    create_keystore(path, DOMAIN)
    assert _cli('enclave', path, '/barrier/barrier_controller') == 0
    before = _snapshot(path)
    capsys.readouterr()
    assert _cli('enclave', path, '/barrier/barrier_controller', '--subscribe', 'reference') == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and '--replace' in err
    assert _snapshot(path) == before
    assert _cli('enclave', path, '/barrier/barrier_controller', '--subscribe', 'reference', '--replace') == 0
    _, _, _, subscribe = read_permissions(path / 'enclaves/barrier/barrier_controller/permissions.xml')
    assert 'rt/barrier/reference' in subscribe
    ca = _cert(path / 'public/permissions_ca.cert.pem')
    assert verify_smime((path / 'enclaves/barrier/barrier_controller/permissions.p7s').read_bytes(), ca) == \
        (path / 'enclaves/barrier/barrier_controller/permissions.xml').read_bytes()


def test_existing_directory_that_is_not_a_keystore_is_refused_and_kept(tmp_path, capsys):
    path = tmp_path / 'results'
    path.mkdir()
    (path / 'summary.json').write_text('{"mine": true}')
    before = _snapshot(tmp_path)
    assert _cli('create', path) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and str(path) in err and 'not a keystore' in err
    assert _snapshot(tmp_path) == before
    assert _cli('enclave', path, '/barrier/plant_simulator') == 2
    assert _snapshot(tmp_path) == before


def test_file_in_place_of_the_directory_is_refused(tmp_path, capsys):
    path = tmp_path / 'ks'
    path.write_text('not a directory')
    assert _cli('create', path) == 2
    assert 'not a directory' in capsys.readouterr().err
    assert path.read_text() == 'not a directory'


def _unwritable(tmp_path):
    """A keystore directory that cannot be created or written, also as root (sysfs refuses new entries)."""
    if os.geteuid() != 0:
        locked = tmp_path / 'locked'
        locked.mkdir()
        locked.chmod(0o500)
        return locked
    return Path('/sys/robust_control_keystore_test')


def test_unwritable_directory_is_one_line_and_leaves_nothing(tmp_path, capsys):
    path = _unwritable(tmp_path)
    if not Path('/sys').is_dir() and os.geteuid() == 0:
        pytest.skip('no sysfs to stand for an unwritable directory as root')
    before = _snapshot(path) if path.exists() else None
    try:
        assert _cli('create', path) == 2
        err = capsys.readouterr().err
        assert err.count('\n') == 1 and 'cannot write' in err and str(path) in err
        assert (_snapshot(path) if path.exists() else None) == before
    finally:
        if path.exists() and os.geteuid() != 0:
            path.chmod(0o700)


def test_write_failure_in_an_enclave_takes_back_only_what_it_wrote(tmp_path, monkeypatch):
    path = tmp_path / 'ks'
    create_keystore(path, DOMAIN)
    before = _snapshot(path)
    from robust_control_ros.security import keystore as module

    def failing_sign(*args):
        raise OSError(28, 'No space left on device', str(path / 'enclaves/barrier/plant_simulator/permissions.p7s'))
    monkeypatch.setattr(module, 'sign_smime', failing_sign)
    with pytest.raises(ConfigError, match='No space left'):
        create_enclave(path, enclave_grants('/barrier/plant_simulator'))
    assert _snapshot(path) == before


@pytest.mark.parametrize('name', ['barrier/plant_simulator', '/barrier/', '/barrier//plant_simulator',
                                  '/barrier/9plant', '/barrier/plant-simulator', '/'])
def test_bad_enclave_name_is_one_line_and_changes_nothing(tmp_path, capsys, name):
    path = tmp_path / 'ks'
    create_keystore(path, DOMAIN)
    before = _snapshot(path)
    assert _cli('enclave', path, name) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'enclave' in err
    assert _snapshot(path) == before


def test_unknown_node_is_named_unless_explicit_grants_are_given(tmp_path, capsys):
    path = tmp_path / 'ks'
    create_keystore(path, DOMAIN)
    before = _snapshot(path)
    assert _cli('enclave', path, '/barrier/plant_simulator', '/barrier/operator') == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and "unknown node 'operator'" in err
    assert _snapshot(path) == before, 'no enclave is written when one of the names is refused'
    assert _cli('enclave', path, '/barrier/operator', '--call', 'barrier_controller/open') == 0
    _, _, publish, subscribe = read_permissions(path / 'enclaves/barrier/operator/permissions.xml')
    assert 'rq/barrier/barrier_controller/openRequest' in publish
    assert 'rr/barrier/barrier_controller/openReply' in subscribe
    assert not _may(publish, 'rt/barrier/commands')


def test_bad_domain_id_is_refused(tmp_path, capsys):
    assert _cli('create', tmp_path / 'ks', '--domain-id', 300) == 2
    assert '--domain-id' in capsys.readouterr().err
    assert not (tmp_path / 'ks').exists()


# -- the runner's environment ------------------------------------------------------------------------------------

def test_security_launch_creates_missing_enclaves_and_gives_env_and_arguments(tmp_path):
    path = tmp_path / 'ks'
    launch = security_launch(path, '/barrier', ['plant_simulator', 'barrier_controller', 'scenario_runner'],
                             domain_id=DOMAIN, check_fastdds=False)
    assert launch.env == {'ROS_SECURITY_ENABLE': 'true', 'ROS_SECURITY_STRATEGY': 'Enforce',
                          'ROS_SECURITY_KEYSTORE': str(path.resolve())}
    assert launch.arguments['barrier_controller'] == ('--ros-args', '--enclave', '/barrier/barrier_controller')
    assert launch.created == ('keystore', '/barrier/plant_simulator', '/barrier/barrier_controller',
                              '/barrier/scenario_runner')
    key = (path / 'enclaves/barrier/plant_simulator/key.pem').read_bytes()
    again = security_launch(path, '/barrier', ['plant_simulator'], domain_id=DOMAIN, check_fastdds=False)
    assert again.created == () and (path / 'enclaves/barrier/plant_simulator/key.pem').read_bytes() == key


def test_security_launch_refuses_another_domain_and_a_narrower_enclave(tmp_path):
    path = tmp_path / 'ks'
    create_keystore(path, DOMAIN)
    with pytest.raises(ConfigError, match='ROS_DOMAIN_ID 64'):
        security_launch(path, '/barrier', ['plant_simulator'], domain_id=DOMAIN + 1, check_fastdds=False)
    create_enclave(path, explicit_grants('/barrier/plant_simulator', publish=('joint_states',)))
    with pytest.raises(ConfigError, match='--replace'):
        security_launch(path, '/barrier', ['plant_simulator'], domain_id=DOMAIN, check_fastdds=False)
    with pytest.raises(ConfigError, match="unknown node 'operator'"):
        security_launch(path, '/barrier', ['operator'], domain_id=DOMAIN, check_fastdds=False)


def test_security_launch_refuses_a_fastdds_without_security_before_writing(tmp_path, monkeypatch):
    from robust_control_ros.security import fastdds, launch
    plain = tmp_path / 'libfastdds.so'
    plain.write_bytes(b'Received PID_IDENTITY_TOKEN but security is disabled')
    monkeypatch.setattr(launch, 'fastdds_security', lambda: fastdds.fastdds_security(plain))
    with pytest.raises(ConfigError, match='--keystore: .*built without DDS Security'):
        security_launch(tmp_path / 'ks', '/barrier', ['plant_simulator'], domain_id=DOMAIN)
    assert not (tmp_path / 'ks').exists()
    secure = tmp_path / 'secure.so'
    secure.write_bytes(b' '.join(fastdds.SECURITY_PLUGINS))
    monkeypatch.setattr(launch, 'fastdds_security', lambda: fastdds.fastdds_security(secure))
    assert security_launch(tmp_path / 'ks', '/barrier', ['plant_simulator'], domain_id=DOMAIN).created == (
        'keystore', '/barrier/plant_simulator')


# -- Fast DDS ----------------------------------------------------------------------------------------------------

def test_fastdds_detection_reads_the_library(tmp_path):
    with_security = tmp_path / 'libfastdds_secure.so'
    with_security.write_bytes(b'\0' * 3_000_000 + b'DDS:Auth:PKI-DH\0DDS:Access:Permissions\0'
                              + b'\0' * (1 << 20) + b'DDS:Crypto:AES-GCM-GMAC\0')
    without = tmp_path / 'libfastdds_plain.so'
    without.write_bytes(b'\0' * 10 + b'Received PID_IDENTITY_TOKEN but security is disabled\0')
    assert fastdds_security(with_security).available
    state = fastdds_security(without)
    assert not state.available and 'security is disabled' in state.reason and 'DDS:Auth:PKI-DH' in state.reason


def test_replacing_permissions_that_cannot_be_written_keeps_the_old_ones(tmp_path, monkeypatch):
    path = tmp_path / 'ks'
    create_keystore(path, DOMAIN)
    create_enclave(path, enclave_grants('/barrier/barrier_controller'))
    before = _snapshot(path)
    from robust_control_ros.security import keystore as module
    real_replace = os.replace

    def full_disk(src, dst):
        if str(dst).endswith('permissions.p7s'):
            raise OSError(28, 'No space left on device', str(dst))
        return real_replace(src, dst)
    monkeypatch.setattr(module.os, 'replace', full_disk)
    wider = enclave_grants('/barrier/barrier_controller').merged(
        explicit_grants('/barrier/barrier_controller', subscribe=('reference',)))
    with pytest.raises(ConfigError, match='No space left'):
        create_enclave(path, wider, replace=True)
    # permissions.xml had been replaced when the signature could not be: it is put back, so the enclave is as it
    # was (document and signature agree), and the temporary file is gone
    assert _snapshot(path) == before
