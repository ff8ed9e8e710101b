"""Check a clear-signed S/MIME document (governance.p7s, permissions.p7s) with the ``cryptography`` primitives.

``cryptography`` signs PKCS#7 but has no public call that verifies it, so this module does what
``openssl smime -verify`` does for the one form the keystore writes (RFC 5751 ``multipart/signed``, one signer,
signed attributes, SHA-256, ECDSA): it takes the signed part in canonical form (CRLF line ends), checks that its
SHA-256 is the ``messageDigest`` signed attribute, and that the signer's signature over the DER of the signed
attributes verifies with the CA's public key (RFC 5652, section 5.4).  No rclpy here.
"""
import base64
import re

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes
from cryptography.hazmat.primitives.asymmetric import ec

__all__ = ['SmimeError', 'verify_smime']

#: DER of the OID 1.2.840.113549.1.9.4 (messageDigest).
_MESSAGE_DIGEST_OID = bytes.fromhex('06092a864886f70d010904')


class SmimeError(ValueError):
    """The document is not a clear-signed S/MIME message, or its signature does not verify."""


def _der(data, offset):
    """``(tag, start of content, end)`` of the DER element at ``offset``."""
    tag = data[offset]
    length = data[offset + 1]
    start = offset + 2
    if length & 0x80:
        count = length & 0x7F
        length = int.from_bytes(data[start:start + count], 'big')
        start += count
    return tag, start, start + length


def _children(data, start, end):
    out = []
    while start < end:
        tag, body, stop = _der(data, start)
        out.append((tag, start, body, stop))
        start = stop
    return out


def _signer_info(der):
    """``(signed attributes as DER SET, signature)`` of the single signer of a PKCS#7 SignedData."""
    _, body, end = _der(der, 0)                                   # ContentInfo
    content = _children(der, body, end)[1]                        # [0] EXPLICIT
    _, sd_body, sd_end = _der(der, content[2])                    # SignedData
    signer_infos = [c for c in _children(der, sd_body, sd_end) if c[0] == 0x31][-1]
    signers = _children(der, signer_infos[2], signer_infos[3])
    if len(signers) != 1:
        raise SmimeError(f'{len(signers)} signers, expected one')
    fields = _children(der, signers[0][2], signers[0][3])
    attrs = next((f for f in fields if f[0] == 0xA0), None)
    if attrs is None:
        raise SmimeError('no signed attributes')
    signature = [f for f in fields if f[0] == 0x04][0]
    return b'\x31' + der[attrs[1] + 1:attrs[3]], der[signature[2]:signature[3]]


def verify_smime(document, ca_cert):
    """The signed content of ``document`` (bytes, LF line ends) if its signature verifies with ``ca_cert``.

    Parameters
    ----------
    document : bytes
        A clear-signed S/MIME message (``multipart/signed``, as :func:`robust_control_ros.security.keystore.sign_smime`
        and ``openssl smime -sign -text`` write).
    ca_cert : cryptography.x509.Certificate
        The permissions CA (an ECDSA key).

    Raises
    ------
    SmimeError
        Not that form, the content changed, or another key signed it.
    """
    text = document.replace(b'\r\n', b'\n')
    found = re.search(rb'boundary="([^"]+)"', text)
    if found is None:
        raise SmimeError('not a multipart/signed message')
    delimiter = b'\n--' + found.group(1)
    parts = text.split(delimiter)
    if len(parts) < 3:
        raise SmimeError('the message does not have a signed part and a signature part')
    signed = parts[1][1:]                                         # after the delimiter's own line end
    header, _, body = parts[2][1:].partition(b'\n\n')
    if b'pkcs7-signature' not in header:
        raise SmimeError('the second part is not a PKCS#7 signature')
    try:
        attrs, signature = _signer_info(base64.b64decode(body))
    except (IndexError, ValueError) as exc:
        raise SmimeError(f'the signature is not a PKCS#7 SignedData ({exc})') from None
    canonical = signed.replace(b'\n', b'\r\n')
    at = attrs.find(_MESSAGE_DIGEST_OID)
    if at < 0:
        raise SmimeError('no messageDigest attribute')
    _, set_body, _ = _der(attrs, at + len(_MESSAGE_DIGEST_OID))   # SET { OCTET STRING }
    _, digest_body, digest_end = _der(attrs, set_body)
    digest = hashes.Hash(hashes.SHA256())
    digest.update(canonical)
    if digest.finalize() != attrs[digest_body:digest_end]:
        raise SmimeError('the signed content does not match its digest: the document was changed')
    try:
        ca_cert.public_key().verify(signature, attrs, ec.ECDSA(hashes.SHA256()))
    except InvalidSignature:
        raise SmimeError('the signature does not verify with this CA') from None
    _, _, content = signed.partition(b'\n\n')
    return content
