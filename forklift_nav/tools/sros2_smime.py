"""S/MIME signatures of SROS2's governance and permissions files: made, and checked.

`sign` writes what sros2's `_utilities._sign_bytes_pkcs7` writes (a detached PKCS#7 signature,
SHA-256, the text/plain header). `verified_content` checks one the way Fast DDS does before it
loads a file (OpenSSL's `PKCS7_verify` against the permissions CA): the signer's ECDSA signature
over the signed attributes, by the CA's key, and the attributes' message digest over the signed
MIME part (RFC 5751: canonical, CRLF line ends). It needs nothing but `cryptography` (41, as on
Ubuntu Noble, or later), which can sign PKCS#7 but not verify it, so the few DER structures it
reads (RFC 5652 ContentInfo, SignedData, SignerInfo) are read here.
"""
from __future__ import annotations

import base64
import hashlib

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.hazmat.primitives.serialization import pkcs7

__all__ = ['SignatureError', 'sign', 'verified_content']

_SEQUENCE, _SET, _OID, _OCTETS, _SIGNED_ATTRS = 0x30, 0x31, 0x06, 0x04, 0xA0
_SHA256 = bytes.fromhex('0609608648016503040201')             # 2.16.840.1.101.3.4.2.1
_MESSAGE_DIGEST = bytes.fromhex('06092a864886f70d010904')      # 1.2.840.113549.1.9.4
_HEADER = b'Content-Type: text/plain\r\n\r\n'


class SignatureError(ValueError):
    """A signed file that is not signed, or not by this CA, or not over this content."""


def sign(cert: x509.Certificate, key: ec.EllipticCurvePrivateKey, content: bytes) -> bytes:
    """S/MIME detached signature with the text/plain header, as sros2's `_sign_bytes_pkcs7`."""
    builder = pkcs7.PKCS7SignatureBuilder().set_data(content).add_signer(
        cert, key, hashes.SHA256())
    return builder.sign(serialization.Encoding.SMIME,
                        [pkcs7.PKCS7Options.Text, pkcs7.PKCS7Options.DetachedSignature])


def verified_content(signed: bytes, ca: x509.Certificate) -> bytes:
    """The content (LF line ends) of an S/MIME file signed by `ca`'s key; else SignatureError."""
    part, signature = _parts(signed)
    try:
        attributes, algorithm, value = _signer(signature)
        digest = _message_digest(attributes)
    except SignatureError:
        raise
    except (IndexError, ValueError):     # elements missing or not where PKCS#7 has them
        raise SignatureError('the signature is not a PKCS#7 SignedData') from None
    if algorithm != _SHA256:
        raise SignatureError('the signature is not over a SHA-256 digest')
    if digest != hashlib.sha256(part).digest():
        raise SignatureError('the signed digest is not that of the content')
    public = ca.public_key()
    if not isinstance(public, ec.EllipticCurvePublicKey):
        raise SignatureError('the CA key is not an EC key')
    try:   # the signature covers the attributes' DER with the SET tag (RFC 5652, 5.4)
        public.verify(value, bytes([_SET]) + attributes[1:], ec.ECDSA(hashes.SHA256()))
    except InvalidSignature:
        raise SignatureError("not signed by the keystore's CA") from None
    if not part.startswith(_HEADER):
        raise SignatureError('the signed part is not text/plain')
    return part[len(_HEADER):].replace(b'\r\n', b'\n')


def _parts(signed: bytes) -> tuple[bytes, bytes]:
    """(signed MIME part in canonical form, DER signature) of a multipart/signed message."""
    text = signed.replace(b'\r\n', b'\n')
    head, _, body = text.partition(b'\n\n')
    marker = b'boundary="'
    if b'multipart/signed' not in head or marker not in head:
        raise SignatureError('not an S/MIME multipart/signed file')
    boundary = b'\n--' + head.split(marker, 1)[1].split(b'"', 1)[0]
    pieces = (b'\n' + body).split(boundary)
    if len(pieces) < 4:
        raise SignatureError('an S/MIME file without its two parts')
    part = pieces[1].removeprefix(b'\n')
    _, _, encoded = pieces[2].partition(b'\n\n')
    try:
        der = base64.b64decode(encoded, validate=False)
    except ValueError:
        raise SignatureError('the signature part is not base64') from None
    return part.replace(b'\n', b'\r\n'), der


def _tlv(data: bytes, at: int) -> tuple[int, int, int]:
    """(tag, start of the value, end of the value) of the DER element at `at`."""
    if at + 2 > len(data):
        raise SignatureError('the signature is cut short')
    tag, length, start = data[at], data[at + 1], at + 2
    if length & 0x80:
        count = length & 0x7F
        length, start = int.from_bytes(data[start:start + count], 'big'), start + count
    if start + length > len(data):
        raise SignatureError('the signature is cut short')
    return tag, start, start + length


def _children(data: bytes, start: int, end: int) -> list[tuple[int, int, int, int]]:
    """(tag, element start, value start, value end) of the elements in data[start:end]."""
    found = []
    while start < end:
        tag, value, stop = _tlv(data, start)
        found.append((tag, start, value, stop))
        start = stop
    return found


def _signer(der: bytes) -> tuple[bytes, bytes, bytes]:
    """(signed attributes as DER, digest algorithm OID, signature) of the only signer."""
    tag, start, end = _tlv(der, 0)                         # ContentInfo
    info = _children(der, start, end)
    if tag != _SEQUENCE or len(info) != 2:
        raise SignatureError('the signature is not a PKCS#7 ContentInfo')
    _, _, start, end = info[1]                             # [0] EXPLICIT
    tag, start, end = _tlv(der, start)                     # SignedData
    signed_data = _children(der, start, end)
    signers = signed_data[-1]
    if tag != _SEQUENCE or signers[0] != _SET:
        raise SignatureError('the signature is not a PKCS#7 SignedData')
    signer_infos = _children(der, signers[2], signers[3])
    if len(signer_infos) != 1:
        raise SignatureError(f'{len(signer_infos)} signers, not one')
    _, _, start, end = signer_infos[0]
    fields = _children(der, start, end)
    if len(fields) < 6 or fields[3][0] != _SIGNED_ATTRS or fields[5][0] != _OCTETS:
        raise SignatureError('a signer without signed attributes')
    digest = fields[2]
    algorithm = _children(der, digest[2], digest[3])[0]
    signature = fields[5]
    return (der[fields[3][1]:fields[3][3]], der[algorithm[1]:algorithm[3]],
            der[signature[2]:signature[3]])


def _message_digest(attributes: bytes) -> bytes:
    """The messageDigest attribute's value."""
    _, start, end = _tlv(attributes, 0)
    for _, _, value, stop in _children(attributes, start, end):
        kind, values = _children(attributes, value, stop)
        if attributes[kind[1]:kind[3]] == _MESSAGE_DIGEST:
            (octets,) = _children(attributes, values[2], values[3])
            return attributes[octets[2]:octets[3]]
    raise SignatureError('no message digest among the signed attributes')
