"""SROS2-layout DDS Security keystores: a CA, the governance document, and one enclave per node process.

The layout is the one ``ros2 security create_keystore`` and ``create_enclave`` write, so ``rcl`` finds the files
with ``ROS_SECURITY_KEYSTORE=DIR`` and ``--ros-args --enclave /<ns>/<node>``::

    DIR/public/ca.cert.pem                  the CA certificate (ECDSA P-256, self-signed)
    DIR/public/{identity,permissions}_ca.cert.pem -> ca.cert.pem
    DIR/private/ca.key.pem                  its private key (mode 0600)
    DIR/private/{identity,permissions}_ca.key.pem -> ca.key.pem
    DIR/enclaves/governance.xml, governance.p7s
    DIR/enclaves/<ns>/<node>/cert.pem, key.pem           the enclave's identity, signed by the identity CA
    DIR/enclaves/<ns>/<node>/permissions.xml, permissions.p7s
    DIR/enclaves/<ns>/<node>/{identity_ca.cert.pem, permissions_ca.cert.pem, governance.p7s} -> the keystore's

One CA serves as identity and permissions CA, as in SROS2.  The governance and permissions documents are signed
S/MIME messages (PKCS#7 ``multipart/signed``, clear text, SHA-256), the form of the DDS Security specification
(OMG DDS-Security 1.1, sections 9.4.1.2 and 9.4.1.3) that SROS2 writes and Fast DDS reads.  Governance: joining
needs an identity from the CA, and every topic is access-controlled and encrypted (discovery and liveliness too).
Permissions: one grant per enclave, default DENY, allowing exactly the topics of :mod:`.grants`, on the keystore's
domain only.

The tool writes only what it creates: an existing directory that is not a keystore is refused, an existing
enclave's key is kept, and a write that fails removes what that call wrote and nothing else.
"""
import datetime
import os
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.hazmat.primitives.serialization import pkcs7
from cryptography.x509.oid import NameOID

from robust_control_ros.errors import ConfigError
from robust_control_ros.security.grants import EnclaveGrants, dds_topics, split_enclave

__all__ = ['CA_COMMON_NAME', 'VALIDITY_DAYS', 'create_keystore', 'create_enclave', 'is_keystore', 'keystore_domain',
           'enclave_dir', 'enclave_exists', 'read_permissions', 'permissions_document', 'governance_document',
           'sign_smime', 'EnclaveResult']

#: Subject of the keystore CA.
CA_COMMON_NAME = 'robust_control_ros keystore CA'
#: Validity of the CA and the enclave certificates, days (the permissions copy the enclave certificate's).
VALIDITY_DAYS = 3650
#: The highest DDS domain id (ROS 2: 0-232 on Linux).
MAX_DOMAIN_ID = 232

_PUBLIC, _PRIVATE, _ENCLAVES = 'public', 'private', 'enclaves'
_XSI = 'http://www.w3.org/2001/XMLSchema-instance'
_PERMISSIONS_XSD = 'http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd'
_GOVERNANCE_XSD = 'http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd'


class _Writer:
    """Creates directories, files and symlinks, remembering them (and what a replaced file held), so that a
    failure can take back exactly those."""

    def __init__(self):
        self.created = []
        self.replaced = []

    def mkdir(self, path):
        missing = []
        for each in (path, *path.parents):
            if each.exists():
                break
            missing.append(each)
        for each in reversed(missing):
            each.mkdir()
            self.created.append(each)

    def write(self, path, data, mode=0o644):
        """Write ``data`` to ``path``; a file already there is replaced whole (through a temporary file) or not
        at all."""
        if not os.path.lexists(path):
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, mode)
            self.created.append(path)
            target = path
        else:
            self.replaced.append((path, path.read_bytes()))
            fd, name = tempfile.mkstemp(dir=path.parent, prefix=f'.{path.name}.')
            target = Path(name)
            self.created.append(target)
            os.fchmod(fd, mode)
        with os.fdopen(fd, 'wb') as f:
            f.write(data)
        if target != path:
            os.replace(target, path)
            self.created.remove(target)

    def link(self, path, target):
        os.symlink(target, path)
        self.created.append(path)

    def undo(self):
        for path, data in reversed(self.replaced):
            try:
                path.write_bytes(data)
            except OSError:
                pass
        for path in reversed(self.created):
            try:
                path.rmdir() if path.is_dir() and not path.is_symlink() else path.unlink()
            except OSError:
                pass
        self.created, self.replaced = [], []


def _guarded(where, action):
    """Run ``action(writer)``; on OSError take back what it created and raise ConfigError naming ``where``."""
    writer = _Writer()
    try:
        return action(writer)
    except ConfigError:
        writer.undo()
        raise
    except OSError as exc:
        writer.undo()
        inner = f' {exc.filename}' if exc.filename and str(exc.filename) != str(where) else ''
        raise ConfigError(str(where), f'cannot write{inner}: {exc.strerror or exc}; nothing was left '
                                      'behind') from None


# -- certificates ----------------------------------------------------------------------------------------

def _now():
    return datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0)


def _name(common_name):
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def _ca_certificate(key, now):
    public = key.public_key()
    return (x509.CertificateBuilder()
            .subject_name(_name(CA_COMMON_NAME)).issuer_name(_name(CA_COMMON_NAME))
            .public_key(public).serial_number(x509.random_serial_number())
            .not_valid_before(now).not_valid_after(now + datetime.timedelta(days=VALIDITY_DAYS))
            .add_extension(x509.BasicConstraints(ca=True, path_length=1), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=False, key_encipherment=False,
                                         data_encipherment=False, key_agreement=False, key_cert_sign=True,
                                         crl_sign=True, encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(public), critical=False)
            .sign(key, hashes.SHA256()))


def _enclave_certificate(enclave, key, ca_cert, ca_key, now):
    not_after = min(now + datetime.timedelta(days=VALIDITY_DAYS), ca_cert.not_valid_after_utc)
    return (x509.CertificateBuilder()
            .subject_name(_name(enclave)).issuer_name(ca_cert.subject)
            .public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(now).not_valid_after(not_after)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=False, key_encipherment=False,
                                         data_encipherment=False, key_agreement=True, key_cert_sign=False,
                                         crl_sign=False, encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
            .sign(ca_key, hashes.SHA256()))


def _pem_key(key):
    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())


def _pem_cert(cert):
    return cert.public_bytes(serialization.Encoding.PEM)


def sign_smime(content, cert, key):
    """``content`` (bytes) as a clear-signed S/MIME message (PKCS#7 detached signature, text/plain, SHA-256).

    The form ``openssl smime -sign -text`` writes and DDS Security plugins read with ``SMIME_read_PKCS7``.
    """
    return (pkcs7.PKCS7SignatureBuilder().set_data(content).add_signer(cert, key, hashes.SHA256())
            .sign(serialization.Encoding.SMIME, [pkcs7.PKCS7Options.Text, pkcs7.PKCS7Options.DetachedSignature]))


# -- documents -------------------------------------------------------------------------------------------

def _xml(root):
    ET.indent(root, space='  ')
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding='utf-8') + b'\n'


def _sub(parent, tag, text=None):
    element = ET.SubElement(parent, tag)
    if text is not None:
        element.text = text
    return element


def _dds_root(schema):
    ET.register_namespace('xsi', _XSI)
    return ET.Element('dds', {f'{{{_XSI}}}noNamespaceSchemaLocation': schema})


def governance_document(domain_id):
    """The governance XML (bytes): authenticated participants only, every topic access-controlled and encrypted."""
    root = _dds_root(_GOVERNANCE_XSD)
    rule = _sub(_sub(root, 'domain_access_rules'), 'domain_rule')
    _sub(_sub(rule, 'domains'), 'id', str(domain_id))
    for tag, value in (('allow_unauthenticated_participants', 'false'), ('enable_join_access_control', 'true'),
                       ('discovery_protection_kind', 'ENCRYPT'), ('liveliness_protection_kind', 'ENCRYPT'),
                       ('rtps_protection_kind', 'SIGN')):
        _sub(rule, tag, value)
    topic_rule = _sub(_sub(rule, 'topic_access_rules'), 'topic_rule')
    for tag, value in (('topic_expression', '*'), ('enable_discovery_protection', 'true'),
                       ('enable_liveliness_protection', 'true'), ('enable_read_access_control', 'true'),
                       ('enable_write_access_control', 'true'), ('metadata_protection_kind', 'ENCRYPT'),
                       ('data_protection_kind', 'ENCRYPT')):
        _sub(topic_rule, tag, value)
    return _xml(root)


def permissions_document(grants, domain_id, not_before, not_after):
    """The permissions XML (bytes) of one enclave: one grant for ``CN=<enclave>``, default DENY.

    Parameters
    ----------
    grants : robust_control_ros.security.grants.EnclaveGrants
    domain_id : int
    not_before, not_after : datetime.datetime
        Validity of the grant (UTC): the enclave certificate's.
    """
    root = _dds_root(_PERMISSIONS_XSD)
    grant = _sub(_sub(root, 'permissions'), 'grant')
    grant.set('name', grants.enclave)
    _sub(grant, 'subject_name', f'CN={grants.enclave}')
    validity = _sub(grant, 'validity')
    _sub(validity, 'not_before', not_before.isoformat())
    _sub(validity, 'not_after', not_after.isoformat())
    rule = _sub(grant, 'allow_rule')
    _sub(_sub(rule, 'domains'), 'id', str(domain_id))
    publish, subscribe = dds_topics(grants)
    for tag, topics in (('publish', publish), ('subscribe', subscribe)):
        listed = _sub(_sub(rule, tag), 'topics')
        for topic in topics:
            _sub(listed, 'topic', topic)
    _sub(grant, 'default', 'DENY')
    return _xml(root)


def read_permissions(path):
    """``(subject, domain ids, publish, subscribe)`` of the allow rules of a permissions XML file.

    ``publish`` and ``subscribe`` are sets of DDS topic names (``rt/barrier/commands``).
    """
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ConfigError(str(path), f'is not a readable permissions document ({exc})') from None
    grants = root.findall('permissions/grant')
    if len(grants) != 1:
        raise ConfigError(str(path), f'holds {len(grants)} grants, expected one')
    grant = grants[0]
    domains, publish, subscribe = set(), set(), set()
    for rule in grant.findall('allow_rule'):
        domains |= {int(e.text) for e in rule.findall('domains/id')}
        publish |= {e.text for e in rule.findall('publish/topics/topic')}
        subscribe |= {e.text for e in rule.findall('subscribe/topics/topic')}
    return grant.findtext('subject_name'), domains, publish, subscribe


# -- the keystore ------------------------------------------------------------------------------------------

def is_keystore(path):
    """True if ``path`` holds the files of a keystore (the CA certificates and keys and the signed governance)."""
    path = Path(path)
    return all((path / part).is_file() for part in (
        'public/identity_ca.cert.pem', 'public/permissions_ca.cert.pem', 'private/identity_ca.key.pem',
        'private/permissions_ca.key.pem', 'enclaves/governance.xml', 'enclaves/governance.p7s'))


def keystore_domain(path):
    """The DDS domain id the keystore's governance covers."""
    document = Path(path) / _ENCLAVES / 'governance.xml'
    try:
        return int(ET.parse(document).getroot().findtext('domain_access_rules/domain_rule/domains/id'))
    except (OSError, ET.ParseError, TypeError, ValueError):
        raise ConfigError(str(document), 'is not a governance document with one domain id') from None


def _check_domain(domain_id):
    if isinstance(domain_id, bool) or not isinstance(domain_id, int) or not 0 <= domain_id <= MAX_DOMAIN_ID:
        raise ConfigError('--domain-id', f'must be an integer in [0, {MAX_DOMAIN_ID}], got {domain_id!r}')


def _refuse_foreign(path):
    """ConfigError unless ``path`` is missing, an empty directory or a keystore."""
    path = Path(path)
    if not path.exists() and not path.is_symlink():
        return
    if not path.is_dir():
        raise ConfigError(str(path), 'exists and is not a directory; a keystore is a directory')
    try:
        entries = os.listdir(path)
    except OSError as exc:
        raise ConfigError(str(path), f'cannot be read: {exc.strerror}') from None
    if entries and not is_keystore(path):
        raise ConfigError(str(path), f'exists and is not a keystore (it holds {", ".join(sorted(entries)[:3])}'
                                     f'{", ..." if len(entries) > 3 else ""}); nothing was changed: give a new or '
                                     'empty directory')


def create_keystore(path, domain_id=0):
    """Create a keystore in ``path`` (missing or empty); return True, or False if ``path`` is one already.

    Parameters
    ----------
    path : str or pathlib.Path
    domain_id : int
        The DDS domain (``ROS_DOMAIN_ID``) its governance and permissions cover.

    Raises
    ------
    ConfigError
        ``path`` holds something that is not a keystore, or cannot be written (nothing is left behind).
    """
    path = Path(path)
    _check_domain(domain_id)
    _refuse_foreign(path)
    if is_keystore(path):
        return False

    def build(writer):
        for part in (_PUBLIC, _PRIVATE, _ENCLAVES):
            writer.mkdir(path / part)
        key = ec.generate_private_key(ec.SECP256R1())
        cert = _ca_certificate(key, _now())
        writer.write(path / _PRIVATE / 'ca.key.pem', _pem_key(key), mode=0o600)
        writer.write(path / _PUBLIC / 'ca.cert.pem', _pem_cert(cert))
        for role in ('identity_ca', 'permissions_ca'):
            writer.link(path / _PUBLIC / f'{role}.cert.pem', 'ca.cert.pem')
            writer.link(path / _PRIVATE / f'{role}.key.pem', 'ca.key.pem')
        governance = governance_document(domain_id)
        signed = sign_smime(governance, cert, key)
        writer.write(path / _ENCLAVES / 'governance.xml', governance)
        writer.write(path / _ENCLAVES / 'governance.p7s', signed)
        return True
    return _guarded(path, build)


def enclave_dir(path, enclave):
    """The directory of ``enclave`` in the keystore ``path``."""
    split_enclave(enclave)
    return Path(path) / _ENCLAVES / enclave.lstrip('/')


def enclave_exists(path, enclave):
    """True if the enclave's certificate, key and signed permissions are there."""
    where = enclave_dir(path, enclave)
    return all((where / name).is_file() for name in ('cert.pem', 'key.pem', 'permissions.xml', 'permissions.p7s'))


def _load_ca(path):
    path = Path(path)
    try:
        cert = x509.load_pem_x509_certificate((path / _PUBLIC / 'permissions_ca.cert.pem').read_bytes())
        key = serialization.load_pem_private_key((path / _PRIVATE / 'permissions_ca.key.pem').read_bytes(), None)
    except (OSError, ValueError, TypeError) as exc:
        raise ConfigError(str(path), f'the keystore CA cannot be read ({exc})') from None
    return cert, key


@dataclass(frozen=True)
class EnclaveResult:
    """What :func:`create_enclave` did.

    Attributes
    ----------
    path : pathlib.Path
        The enclave directory.
    created : bool
        A new identity (certificate and key) was made.
    permissions : str
        ``'written'`` (new), ``'unchanged'`` or ``'replaced'``.
    """

    path: Path
    created: bool
    permissions: str


def create_enclave(path, grants, *, replace=False):
    """Create (or complete) the enclave of ``grants`` in the keystore ``path``.

    Parameters
    ----------
    path : str or pathlib.Path
        A keystore (:func:`create_keystore`).
    grants : robust_control_ros.security.grants.EnclaveGrants
        Its ``enclave`` names it; the rest becomes ``permissions.xml``.
    replace : bool
        Replace permissions that differ from these grants.  Without it such an enclave is refused, unchanged.

    Returns
    -------
    EnclaveResult

    Notes
    -----
    An enclave's existing certificate and key are kept (its identity does not change); its permissions are
    signed anew only when they change.
    """
    if not isinstance(grants, EnclaveGrants):
        raise TypeError('grants must be an EnclaveGrants')
    path = Path(path)
    if not is_keystore(path):
        raise ConfigError(str(path), 'is not a keystore: create it with `robust-control keystore create '
                                     f'{path}`')
    domain = keystore_domain(path)
    where = enclave_dir(path, grants.enclave)
    ca_cert, ca_key = _load_ca(path)

    def build(writer):
        writer.mkdir(where)
        cert_path, key_path = where / 'cert.pem', where / 'key.pem'
        created = not (cert_path.is_file() and key_path.is_file())
        if created:
            key = ec.generate_private_key(ec.SECP256R1())
            cert = _enclave_certificate(grants.enclave, key, ca_cert, ca_key, _now())
            writer.write(key_path, _pem_key(key), mode=0o600)
            writer.write(cert_path, _pem_cert(cert))
        else:
            try:
                cert = x509.load_pem_x509_certificate(cert_path.read_bytes())
            except ValueError:
                raise ConfigError(str(cert_path), 'is not a PEM certificate; the enclave is left as it is') from None
        for name, target in (('identity_ca.cert.pem', path / _PUBLIC / 'identity_ca.cert.pem'),
                             ('permissions_ca.cert.pem', path / _PUBLIC / 'permissions_ca.cert.pem'),
                             ('governance.p7s', path / _ENCLAVES / 'governance.p7s')):
            if not os.path.lexists(where / name):
                writer.link(where / name, os.path.relpath(target, where))
        document = permissions_document(grants, domain, cert.not_valid_before_utc, cert.not_valid_after_utc)
        xml_path, signed_path = where / 'permissions.xml', where / 'permissions.p7s'
        old = xml_path.read_bytes() if xml_path.is_file() else None
        if old == document and signed_path.is_file():
            return EnclaveResult(where, created, 'unchanged')
        if old is not None and old != document and not replace:
            raise ConfigError(str(xml_path), 'grants other topics than the table gives this enclave; nothing was '
                                             'changed (add --replace to write the new permissions)')
        signed = sign_smime(document, ca_cert, ca_key)
        writer.write(xml_path, document)
        writer.write(signed_path, signed)
        return EnclaveResult(where, created, 'written' if old is None else 'replaced')
    return _guarded(where, build)
