"""`sros2_keystore`: an SROS2 keystore with an enclave and a signed permissions file per node.

    python -m forklift_nav.tools.sros2_keystore --keystore DIR [--namespace NS] [--real]
        [--goal-sender NODE ...] [--operator NODE] [--params-file F] [--days N] [--verify]

Writes what `ros2 security create_keystore`, `create_enclave` and `create_permission` write
(sros2 0.13, Jazzy), with the same layout, algorithms and file formats, but with the truck's
policy (`forklift_nav.tools.sros2_policy`) instead of sros2's allow-everything default:

    DIR/public/ca.cert.pem                  the CA: EC P-256 key, SHA-256, CN=sros2CA
    DIR/public/{identity,permissions}_ca.cert.pem -> ca.cert.pem   (symlinks, as sros2)
    DIR/private/ca.key.pem                  PKCS#8 PEM, unencrypted (mode 0600)
    DIR/private/{identity,permissions}_ca.key.pem -> ca.key.pem
    DIR/enclaves/governance.xml, governance.p7s (S/MIME, signed by the permissions CA)
    DIR/enclaves/<NS>/<node>/cert.pem, key.pem  (CN=<NS>/<node>, signed by the identity CA)
        identity_ca.cert.pem, permissions_ca.cert.pem, governance.p7s  (relative symlinks)
        permissions.xml, permissions.p7s    (this enclave's grant, signed)
    DIR/policies/forklift_nav[.<ns>].policy.xml   the ROS policy, for `create_permission`

Run it again on the same DIR and it keeps the CA, the governance and every enclave's key and
certificate (as sros2 does), and rewrites the permissions; other namespaces' enclaves are left
alone, so one CA can serve several trucks. The permissions name the domain of ROS_DOMAIN_ID
(default 0), as sros2's do, and follow the params file (the driver's `use_speed_input`).
`--verify` writes nothing and checks every enclave as Fast DDS will when a node starts
(`verify_enclave`). A DIR that exists, is not empty and is not a keystore, a bad namespace or
node name gives one line on stderr and exit code 2. No ROS imports: `cryptography` only.
"""
from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
import datetime
import os
from pathlib import Path
import sys
import xml.etree.ElementTree as ET

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

from forklift_nav.nav200.parameters import NAV200_DRIVER
from forklift_nav.sim.parameters import PLANT_SIMULATOR
from forklift_nav.tools.cli import OneLineParser, whole_number
from forklift_nav.tools.sros2_policy import (
    DEFAULT_GOAL_SENDERS,
    EnclaveSpec,
    governance_domains,
    governance_xml,
    normalize_namespace,
    permissions_xml,
    policy_xml,
    truck_enclaves,
)
from forklift_nav.tools.sros2_smime import sign, SignatureError, verified_content

PUBLIC, PRIVATE, ENCLAVES = 'public', 'private', 'enclaves'
CA_COMMON_NAME = 'sros2CA'              # sros2.keystore._keystore._DEFAULT_COMMON_NAME
DEFAULT_DAYS = 3650                     # sros2's (hard-coded) validity
MAX_DAYS = 36500
MAX_DOMAIN_ID = 232                     # the largest id of the RTPS default port mapping

Certificate = x509.Certificate
PrivateKey = ec.EllipticCurvePrivateKey


def is_valid_keystore(root: Path) -> bool:
    """Whether `root` is a keystore, by sros2's test (`_keystore.is_valid_keystore`)."""
    return all((root / part).is_file() for part in (
        f'{PUBLIC}/permissions_ca.cert.pem', f'{PUBLIC}/identity_ca.cert.pem',
        f'{PRIVATE}/permissions_ca.key.pem', f'{PRIVATE}/identity_ca.key.pem',
        f'{ENCLAVES}/governance.p7s'))


def domain_id(environ: Mapping[str, str] = os.environ) -> str:
    """The domain id the permissions and governance name: ROS_DOMAIN_ID, as sros2 reads it."""
    value = environ.get('ROS_DOMAIN_ID', '0').strip() or '0'
    if not value.isdigit() or int(value) > MAX_DOMAIN_ID:
        raise ValueError(f'ROS_DOMAIN_ID={value!r} is not a domain id (0..{MAX_DOMAIN_ID})')
    return str(int(value))


def policy_path(root: Path, namespace: str) -> Path:
    """Where the ROS policy of a namespace's enclaves goes in the keystore."""
    return root / 'policies' / f"forklift_nav{namespace.replace('/', '.')}.policy.xml"


# --- keys, certificates, signatures (sros2._utilities) ----------------------------------------

def build_key_and_cert(common_name: str, days: int, *, issuer: Certificate | None = None,
                       issuer_key: PrivateKey | None = None) -> tuple[Certificate, PrivateKey]:
    """A new P-256 key and its certificate: a self-signed CA without `issuer`.

    As sros2's `build_key_and_cert`: valid from a day ago (Connext's clock check) for `days`,
    a random serial, SHA-256, basic constraints CA (path length 1, critical) or not a CA.
    """
    key = ec.generate_private_key(ec.SECP256R1())
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)])
    ca = issuer is None
    now = datetime.datetime.now(datetime.UTC)
    builder = (x509.CertificateBuilder()
               .issuer_name(subject if ca else issuer.subject)
               .serial_number(x509.random_serial_number())
               .not_valid_before(now - datetime.timedelta(days=1))
               .not_valid_after(now + datetime.timedelta(days=days))
               .public_key(key.public_key())
               .subject_name(subject)
               .add_extension(x509.BasicConstraints(ca=ca, path_length=1 if ca else None),
                              critical=ca))
    return builder.sign(key if ca else issuer_key, hashes.SHA256()), key


def write_key(key: PrivateKey, path: Path) -> None:
    """PKCS#8 PEM, unencrypted as sros2 writes it; readable by its owner only."""
    data = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, 'wb') as f:
        f.write(data)
    os.chmod(path, 0o600)


def write_cert(cert: Certificate, path: Path) -> None:
    """PEM."""
    path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))


def load_cert(path: Path) -> Certificate:
    """A PEM certificate."""
    return x509.load_pem_x509_certificate(path.read_bytes())


def load_key(path: Path) -> PrivateKey:
    """A PEM private key without a password."""
    key = serialization.load_pem_private_key(path.read_bytes(), None)
    if not isinstance(key, ec.EllipticCurvePrivateKey):
        raise ValueError(f'{path} is not an EC key')
    return key


def sign_file(root: Path, unsigned: Path, signed: Path) -> None:
    """`signed` = `unsigned` signed by the keystore's permissions CA."""
    cert = load_cert(root / PUBLIC / 'permissions_ca.cert.pem')
    key = load_key(root / PRIVATE / 'permissions_ca.key.pem')
    signed.write_bytes(sign(cert, key, unsigned.read_bytes()))


def create_symlink(src: Path, dst: Path) -> None:
    """`dst` -> `src` (relative to `dst`'s folder), replacing what else is there."""
    if dst.is_symlink() or dst.exists():
        if dst.exists() and dst.samefile(dst.parent / src):
            return
        dst.unlink()
    dst.symlink_to(src)


def _issued_by(cert: Certificate, ca: Certificate) -> bool:
    try:
        cert.verify_directly_issued_by(ca)
    except (ValueError, TypeError, InvalidSignature):
        return False
    return True


# --- the keystore (sros2.keystore) --------------------------------------------------------------

def check_target(root: Path, domain: str) -> bool:
    """Whether `root` already is a keystore usable for `domain`; ValueError if it is unfit."""
    if root.exists() and not root.is_dir():
        raise ValueError(f'{root} is not a directory')
    if not root.exists() or not any(root.iterdir()):
        return False
    if not is_valid_keystore(root):
        raise ValueError(f'{root} is neither empty nor an SROS2 keystore; not writing into it')
    governance = root / ENCLAVES / 'governance.xml'
    if governance.is_file():
        domains = governance_domains(governance.read_text())
        if domain not in domains:
            raise ValueError(f"{root}'s governance is for domain {', '.join(domains)}, not "
                             f'ROS_DOMAIN_ID={domain}; use another keystore')
    return True


def create_keystore(root: Path, days: int, domain: str) -> bool:
    """The CA and the governance, made where missing (sros2's `create_keystore`).

    Returns whether a new CA was made.
    """
    for path in (root, root / PUBLIC, root / PRIVATE, root / ENCLAVES):
        path.mkdir(parents=True, exist_ok=True)
    public, private = root / PUBLIC, root / PRIVATE
    required = [public / 'permissions_ca.cert.pem', private / 'permissions_ca.key.pem',
                public / 'identity_ca.cert.pem', private / 'identity_ca.key.pem']
    new_ca = not all(path.is_file() for path in required)
    if new_ca:
        cert, key = build_key_and_cert(CA_COMMON_NAME, days)
        write_key(key, private / 'ca.key.pem')
        write_cert(cert, public / 'ca.cert.pem')
        for role in ('permissions_ca', 'identity_ca'):
            create_symlink(Path('ca.cert.pem'), public / f'{role}.cert.pem')
            create_symlink(Path('ca.key.pem'), private / f'{role}.key.pem')
    governance = root / ENCLAVES / 'governance.xml'
    if not governance.is_file():
        governance.write_text(governance_xml(domain))
    signed = root / ENCLAVES / 'governance.p7s'
    if new_ca or not signed.is_file():
        sign_file(root, governance, signed)
    return new_ca


def enclave_dir(root: Path, enclave_path: str) -> Path:
    """The folder of an enclave ('/truck1/plc_bridge' -> DIR/enclaves/truck1/plc_bridge)."""
    return root / ENCLAVES / os.path.normpath(enclave_path.lstrip('/'))


def create_enclave(root: Path, spec: EnclaveSpec, days: int, domain: str) -> bool:
    """One enclave with its signed permissions (sros2's `create_enclave` + `create_permission`).

    The key and certificate are kept if they are there, for this enclave and from this CA.
    Returns whether a new key and certificate were made.
    """
    key_dir = enclave_dir(root, spec.path)
    key_dir.mkdir(parents=True, exist_ok=True)
    for name in ('identity_ca.cert.pem', 'permissions_ca.cert.pem'):
        create_symlink(Path(os.path.relpath(root / PUBLIC / name, key_dir)), key_dir / name)
    create_symlink(Path(os.path.relpath(root / ENCLAVES / 'governance.p7s', key_dir)),
                   key_dir / 'governance.p7s')
    cert_path, key_path = key_dir / 'cert.pem', key_dir / 'key.pem'
    ca = load_cert(root / PUBLIC / 'identity_ca.cert.pem')
    fresh = not _current(cert_path, key_path, ca, spec.path)
    if fresh:
        cert, key = build_key_and_cert(spec.path, days, issuer=ca,
                                       issuer_key=load_key(root / PRIVATE / 'identity_ca.key.pem'))
        write_key(key, key_path)
        write_cert(cert, cert_path)
    cert = load_cert(cert_path)
    permissions = key_dir / 'permissions.xml'
    not_before, not_after = validity(cert)
    permissions.write_text(permissions_xml(spec, domain, not_before.isoformat(),
                                           not_after.isoformat()))
    sign_file(root, permissions, key_dir / 'permissions.p7s')
    return fresh


def validity(cert: Certificate) -> tuple[datetime.datetime, datetime.datetime]:
    """A certificate's (not before, not after), naive UTC, on any cryptography the truck has.

    cryptography 42 added the `_utc` forms and deprecated the naive ones; Ubuntu Noble's
    python3-cryptography is 41.0.7, which has only the naive ones (also UTC).
    """
    if hasattr(cert, 'not_valid_before_utc'):
        return (cert.not_valid_before_utc.replace(tzinfo=None),
                cert.not_valid_after_utc.replace(tzinfo=None))
    return cert.not_valid_before, cert.not_valid_after


def _current(cert_path: Path, key_path: Path, ca: Certificate, enclave_path: str) -> bool:
    """Whether an enclave's certificate and key are there, match, and are this CA's."""
    if not (cert_path.is_file() and key_path.is_file()):
        return False
    try:
        cert, key = load_cert(cert_path), load_key(key_path)
    except ValueError:
        return False
    names = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    return (bool(names) and names[0].value == enclave_path and _issued_by(cert, ca)
            and cert.public_key() == key.public_key()
            and validity(cert)[1] > datetime.datetime.now(datetime.UTC).replace(tzinfo=None))


def stale_enclaves(root: Path, namespace: str, specs: Sequence[EnclaveSpec]) -> list[str]:
    """Enclaves of the namespace in the keystore that the policy no longer has."""
    wanted = {spec.path for spec in specs}
    folder = enclave_dir(root, namespace or '/')
    if not folder.is_dir():
        return []
    return sorted(f'{namespace}/{child.name}' for child in folder.iterdir()
                  if (child / 'key.pem').is_file() and f'{namespace}/{child.name}' not in wanted)


# What Fast DDS reads of an enclave (rmw_dds_common security file names), crl.pem being optional.
ENCLAVE_FILES = ('identity_ca.cert.pem', 'cert.pem', 'key.pem', 'permissions_ca.cert.pem',
                 'governance.p7s', 'permissions.p7s')


def verify_enclave(root: Path, path: str, domain: str) -> list[str]:
    """What would keep a node from starting in this enclave under Enforce ([] if nothing).

    The checks Fast DDS makes when a participant starts: the certificate is the identity CA's,
    for CN=<path>, current, and the key's; the governance and the permissions are signed by the
    permissions CA; the permissions grant that subject in `domain` now; the governance covers
    `domain`.
    """
    folder = enclave_dir(root, path)
    missing = [name for name in ENCLAVE_FILES if not (folder / name).is_file()]
    if missing:
        return [f'{path}: no {", ".join(missing)} in {folder}']
    problems = []
    if not _current(folder / 'cert.pem', folder / 'key.pem',
                    load_cert(folder / 'identity_ca.cert.pem'), path):
        problems.append(f"{path}: cert.pem is not a current certificate for CN={path} from "
                        "the identity CA, with key.pem's key")
    ca = load_cert(folder / 'permissions_ca.cert.pem')
    documents = {}
    for name in ('governance.p7s', 'permissions.p7s'):
        try:
            documents[name] = verified_content((folder / name).read_bytes(), ca).decode()
        except (SignatureError, UnicodeDecodeError) as exc:
            problems.append(f'{path}: {name}: {exc}')
    if 'governance.p7s' in documents and domain not in governance_domains(
            documents['governance.p7s']):
        problems.append(f'{path}: the governance does not cover domain {domain}')
    if 'permissions.p7s' in documents:
        problems += [f'{path}: permissions.p7s: {why}' for why in
                     _grant_problems(documents['permissions.p7s'], path, domain)]
    return problems


def _grant_problems(text: str, path: str, domain: str) -> list[str]:
    """Why a permissions document does not let CN=<path> in `domain` now ([] if it does)."""
    try:
        grants = ET.fromstring(text).findall('permissions/grant')
    except ET.ParseError as exc:
        return [f'not XML ({exc})']
    mine = [g for g in grants if g.findtext('subject_name') == f'CN={path}']
    if not mine:
        return [f'no grant for CN={path}']
    grant = mine[0]
    now = datetime.datetime.now(datetime.UTC).replace(tzinfo=None).isoformat()
    problems = []
    if not grant.findtext('validity/not_before', '') <= now <= grant.findtext(
            'validity/not_after', ''):
        problems.append(f'the grant is not valid now ({now})')
    if domain not in {e.text for e in grant.iterfind('allow_rule/domains/id')}:
        problems.append(f'the grant is not for domain {domain}')
    return problems


def enforce_environment(keystore: Path | str) -> dict[str, str]:
    """The variables under which a node starts only with valid files of its enclave here."""
    return {'ROS_SECURITY_ENABLE': 'true', 'ROS_SECURITY_STRATEGY': 'Enforce',
            'ROS_SECURITY_KEYSTORE': str(keystore)}


def verify_keystore(root: Path, paths: Sequence[str] | None = None,
                    domain: str = '0') -> list[str]:
    """The problems of these enclaves (all of the keystore's without `paths`), one line each.

    Only `enclaves/` is read: the nodes need no more (`private/` stays off the truck).
    """
    if not (root / ENCLAVES).is_dir():
        return [f'{root} is not an SROS2 keystore (it has no {ENCLAVES}/)']
    if paths is None:
        paths = sorted('/' + str(cert.parent.relative_to(root / ENCLAVES))
                       for cert in (root / ENCLAVES).rglob('cert.pem'))
        if not paths:
            return [f'{root} has no enclaves']
    return [problem for path in paths for problem in verify_enclave(root, path, domain)]


def write_keystore(root: Path, specs: Sequence[EnclaveSpec], days: int = DEFAULT_DAYS,
                   domain: str = '0') -> tuple[bool, list[str]]:
    """The keystore, the enclaves of `specs` and their policy file.

    Returns (a new CA was made, the enclaves that got a new key and certificate).
    """
    new_ca = create_keystore(root, days, domain)
    fresh = [spec.path for spec in specs if create_enclave(root, spec, days, domain)]
    policy = policy_path(root, specs[0].namespace)
    policy.parent.mkdir(exist_ok=True)
    policy.write_text(policy_xml(specs))
    return new_ca, fresh


# --- command line --------------------------------------------------------------------------------

def build_parser() -> argparse.ArgumentParser:
    """The command line of `sros2_keystore`."""
    parser = OneLineParser(prog='sros2_keystore', description=__doc__.splitlines()[0])
    parser.add_argument('--keystore', type=Path, required=True, metavar='DIR',
                        help='keystore root (ROS_SECURITY_KEYSTORE); made if missing')
    parser.add_argument('--namespace', default='', help="of the truck's nodes, e.g. /truck1")
    parser.add_argument('--goal-sender', nargs='+', action='extend', metavar='NODE',
                        help='node names that may publish goal_pose (default: '
                             f"{' '.join(DEFAULT_GOAL_SENDERS)}; bringup and rviz are known)")
    parser.add_argument('--operator', metavar='NODE',
                        help="the one node that may call the controller's ~/accept_pose and "
                             '~/cancel (operator_call); none without it')
    parser.add_argument('--params-file', type=Path, metavar='F',
                        help="the nodes' params file (default: the shipped one)")
    parser.add_argument('--days', type=whole_number(1, MAX_DAYS, 'days'), default=DEFAULT_DAYS,
                        help=f'validity of new certificates (default {DEFAULT_DAYS})')
    parser.add_argument('--real', action='store_true',
                        help='the real truck: no simulator, no replay')
    parser.add_argument('--verify', action='store_true',
                        help='write nothing: check every enclave as Fast DDS will')
    return parser


def policy_of(args: argparse.Namespace) -> list[EnclaveSpec]:
    """The enclaves the command line asks for, with what its params file makes the nodes do."""
    ns = normalize_namespace(args.namespace)
    if not args.real and PLANT_SIMULATOR.resolve(args.params_file, ns)['mode'] != 'hardware':
        raise ValueError('plant_simulator mode direct runs on /clock, which a secured graph '
                         'does not carry: use mode hardware')
    return truck_enclaves(ns, args.goal_sender or DEFAULT_GOAL_SENDERS, simulator=not args.real,
                          operator=args.operator, speed_input=bool(NAV200_DRIVER.resolve(
                              args.params_file, ns)['use_speed_input']))


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `sros2_keystore` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    root: Path = args.keystore
    try:
        domain = domain_id()
        if not args.verify:
            specs = policy_of(args)
            check_target(root, domain)
    except ValueError as exc:      # ParamError is one
        parser.error(str(exc))
    if args.verify:
        problems = verify_keystore(root, domain=domain)
        for problem in problems:
            print(f'sros2_keystore: {problem}', file=sys.stderr)
        print(f'sros2_keystore: {root}: {"not verified" if problems else "verified"}')
        return 1 if problems else 0
    namespace = specs[0].namespace
    try:
        new_ca, fresh = write_keystore(root, specs, args.days, domain)
        stale = stale_enclaves(root, namespace, specs)
    except (OSError, ValueError) as exc:
        print(f'sros2_keystore: error: {exc}', file=sys.stderr)
        return 1
    ca = 'new CA' if new_ca else 'CA kept'
    print(f'sros2_keystore: {root} ({ca}, domain {domain}): {len(specs)} enclaves, '
          f'{len(fresh)} new: {", ".join(spec.path for spec in specs)}')
    print(f'sros2_keystore: policy {policy_path(root, namespace)}')
    if stale:
        print(f"sros2_keystore: warning: {', '.join(stale)} are not in the policy but keep "
              'their signed permissions (only a new CA revokes them)', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
