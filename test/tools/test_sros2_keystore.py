"""`sros2_keystore`: the keystore sros2 would write, with the truck's policy in it.

Checked without DDS: the layout and symlinks of sros2 0.13, the certificates (each enclave's
signed by the identity CA), the S/MIME files (the tool's own verification, and `openssl smime`
against the permissions CA, both refusing a changed file and a foreign CA's), who may publish
what, the schemas and sros2's own XSL (where lxml is installed; copies in sros2_data/), a second
run, `--verify`, bad input. That the grants are what the nodes really create is
test_enclaves.py's, on the running graph. One test runs the policy on DDS,
where the Fast DDS that rclpy loads has the security plugins (apt builds; the PyPI wheels do
not): there it is skipped with the reason.
"""
from __future__ import annotations

import copy
import functools
import os
from pathlib import Path
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

from cryptography import x509
from cryptography.hazmat.primitives import hashes
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID
from process_harness import Processes, run_tool
import pytest

from forklift_nav.tools.sros2_keystore import (
    enclave_dir,
    load_cert,
    load_key,
    policy_path,
    verify_keystore,
)
from forklift_nav.tools.sros2_policy import truck_enclaves
from forklift_nav.tools.sros2_smime import SignatureError, verified_content

NS = '/truck1'
SENDERS = ('send_goal', 'bringup', 'rviz')
OPERATOR = 'operator'
NODES = ('configuration_controller', 'nav200_driver', 'plc_bridge', 'forklift_visualizer',
         'plant_simulator', 'bag_record', 'bag_play', *SENDERS, OPERATOR)
ENCLAVE_FILES = ('cert.pem', 'key.pem', 'governance.p7s', 'identity_ca.cert.pem',
                 'permissions_ca.cert.pem', 'permissions.xml', 'permissions.p7s')
DATA = Path(__file__).resolve().parent / 'sros2_data'
PACKAGE = Path(__file__).resolve().parents[2] / 'forklift_nav'
DOMAIN = os.environ['ROS_DOMAIN_ID']          # set by conftest


# The libraries of Ubuntu Noble's apt packages (cryptography 41.0.7), beside today's in .venv:
# scripts/setup_venv.sh makes it from requirements-noble.txt.
NOBLE = Path(__file__).resolve().parents[2] / '.venv' / 'noble' / 'bin' / 'python'


def make_keystore(root: Path, *args: str, env: dict[str, str] | None = None
                  ) -> subprocess.CompletedProcess:
    return run_tool('-m', 'forklift_nav.tools.sros2_keystore', '--keystore', str(root), *args,
                    env=env)


def make_keystore_on_noble(root: Path, *args: str) -> subprocess.CompletedProcess:
    """The tool on Noble's cryptography 41.0.7, this source tree on its path."""
    env = {**os.environ, 'PYTHONPATH': str(PACKAGE.parent)}
    return subprocess.run([str(NOBLE), '-m', 'forklift_nav.tools.sros2_keystore', '--keystore',
                           str(root), *args], capture_output=True, text=True, timeout=120,
                          env=env)


@pytest.fixture(scope='module', params=['today', 'noble'])
def keystore(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A keystore made with today's cryptography, and one made with Noble's 41.0.7."""
    root = tmp_path_factory.mktemp(f'sros2_{request.param}') / 'keystore'
    make = make_keystore if request.param == 'today' else make_keystore_on_noble
    args = ('--namespace', NS, '--goal-sender', *SENDERS, '--operator', OPERATOR)
    out = make(root, *args)
    assert out.returncode == 0, out.stderr
    assert out.stderr == ''
    again = make(root, *args)             # a second run reads what is there, and keeps it
    assert again.returncode == 0 and 'CA kept' in again.stdout, again
    assert ', 0 new' in again.stdout, again.stdout
    verified = make(root, '--verify')     # the verification on this cryptography too
    assert verified.returncode == 0 and verified.stderr == '', verified
    return root


def test_the_noble_environment_is_cryptography_41() -> None:
    code = 'import cryptography; print(cryptography.__version__)'
    out = subprocess.run([str(NOBLE), '-c', code], capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == '41.0.7', out


def enclaves(root: Path) -> dict[str, Path]:
    return {f'{NS}/{node}': root / 'enclaves' / NS.strip('/') / node for node in NODES}


def permissions(folder: Path) -> ET.Element:
    return ET.parse(folder / 'permissions.xml').getroot()


def rule_topics(grant: ET.Element, kind: str) -> set[str]:
    return {t.text for t in grant.iterfind(f'allow_rule/{kind}/topics/topic')}


# --- layout and certificates --------------------------------------------------------------------

def test_the_layout_is_sros2s_with_its_symlinks(keystore):
    for name in ('ca', 'identity_ca', 'permissions_ca'):
        assert (keystore / 'public' / f'{name}.cert.pem').is_file()
        assert (keystore / 'private' / f'{name}.key.pem').is_file()
    for role in ('identity_ca', 'permissions_ca'):   # one CA in both roles, as sros2 makes it
        assert os.readlink(keystore / 'public' / f'{role}.cert.pem') == 'ca.cert.pem'
        assert os.readlink(keystore / 'private' / f'{role}.key.pem') == 'ca.key.pem'
    assert (keystore / 'enclaves' / 'governance.xml').is_file()
    assert (keystore / 'enclaves' / 'governance.p7s').is_file()
    found = {f'/{p.parent.relative_to(keystore / "enclaves").as_posix()}'
             for p in (keystore / 'enclaves').glob('**/key.pem')}   # sros2's list_enclaves
    assert found == set(enclaves(keystore))
    for folder in enclaves(keystore).values():
        assert sorted(p.name for p in folder.iterdir()) == sorted(ENCLAVE_FILES)
        assert os.readlink(folder / 'identity_ca.cert.pem') == (
            '../../../public/identity_ca.cert.pem')
        assert os.readlink(folder / 'governance.p7s') == '../../governance.p7s'
        assert (folder / 'permissions_ca.cert.pem').samefile(keystore / 'public' / 'ca.cert.pem')
        assert (folder / 'key.pem').stat().st_mode & 0o077 == 0
    assert policy_path(keystore, NS) == keystore / 'policies' / 'forklift_nav.truck1.policy.xml'
    assert policy_path(keystore, NS).is_file()


def test_the_ca_is_a_self_signed_p256_ca(keystore):
    ca = load_cert(keystore / 'public' / 'ca.cert.pem')
    assert ca.subject.rfc4514_string() == 'CN=sros2CA' == ca.issuer.rfc4514_string()
    assert isinstance(ca.public_key(), ec.EllipticCurvePublicKey)
    assert ca.public_key().curve.name == 'secp256r1'
    assert isinstance(ca.signature_hash_algorithm, hashes.SHA256)
    constraints = ca.extensions.get_extension_for_class(x509.BasicConstraints)
    assert constraints.critical and constraints.value.ca and constraints.value.path_length == 1
    ca.verify_directly_issued_by(ca)


def test_every_enclave_certificate_is_signed_by_the_identity_ca(keystore):
    ca = load_cert(keystore / 'public' / 'identity_ca.cert.pem')
    for path, folder in enclaves(keystore).items():
        cert = load_cert(folder / 'cert.pem')
        assert cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == path
        assert cert.issuer == ca.subject
        assert isinstance(cert.signature_hash_algorithm, hashes.SHA256)
        ca.public_key().verify(cert.signature, cert.tbs_certificate_bytes,
                               ec.ECDSA(hashes.SHA256()))     # raises if not the CA's
        assert not cert.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
        key = load_key(folder / 'key.pem')
        assert key.curve.name == 'secp256r1' and key.public_key() == cert.public_key()


# --- the signed files ----------------------------------------------------------------------------

def smime_verify(signed: Path, ca: Path) -> subprocess.CompletedProcess:
    return subprocess.run(['openssl', 'smime', '-verify', '-in', str(signed), '-CAfile', str(ca),
                           '-text'], capture_output=True, timeout=30)


def signed_pairs(keystore: Path) -> list[tuple[Path, Path]]:
    pairs = [(keystore / 'enclaves' / 'governance.xml', keystore / 'enclaves' / 'governance.p7s')]
    return pairs + [(f / 'permissions.xml', f / 'permissions.p7s')
                    for f in enclaves(keystore).values()]


@pytest.fixture(scope='module')
def foreign(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Another keystore, with a CA of its own."""
    root = tmp_path_factory.mktemp('foreign') / 'ks'
    assert make_keystore(root, '--namespace', NS).returncode == 0
    return root


def test_the_tools_verification_takes_its_own_signatures_and_refuses_others(keystore, foreign,
                                                                           tmp_path):
    ca = load_cert(keystore / 'public' / 'permissions_ca.cert.pem')
    for unsigned, signed in signed_pairs(keystore):
        assert verified_content(signed.read_bytes(), ca) == unsigned.read_bytes()
    signed = signed_pairs(keystore)[1][1].read_bytes()
    forged = signed.replace(b'<default>DENY</default>', b'<default>ALLOW</default>')
    with pytest.raises(SignatureError, match='digest is not that of the content'):
        verified_content(forged, ca)
    alien = (enclave_dir(foreign, f'{NS}/plc_bridge') / 'permissions.p7s').read_bytes()
    with pytest.raises(SignatureError, match="not signed by the keystore's CA"):
        verified_content(alien, ca)
    for broken in (signed[:len(signed) // 2], b'not signed', signed.replace(b'MII', b'MIJ')):
        with pytest.raises(SignatureError):
            verified_content(broken, ca)


@pytest.mark.skipif(shutil.which('openssl') is None, reason='no openssl to verify S/MIME with')
def test_openssl_agrees_with_the_tools_verification(keystore, foreign, tmp_path):
    ca = keystore / 'public' / 'permissions_ca.cert.pem'
    for unsigned, signed in signed_pairs(keystore):
        out = smime_verify(signed, ca)
        assert out.returncode == 0, out.stderr.decode()
        assert out.stdout.replace(b'\r\n', b'\n') == unsigned.read_bytes()
    forged = tmp_path / 'forged.p7s'
    forged.write_bytes(signed_pairs(keystore)[1][1].read_bytes().replace(
        b'<default>DENY</default>', b'<default>ALLOW</default>'))
    assert smime_verify(forged, ca).returncode != 0
    alien = enclave_dir(foreign, f'{NS}/plc_bridge') / 'permissions.p7s'
    assert smime_verify(alien, ca).returncode != 0


def test_verify_passes_the_keystore_and_names_what_would_not_start(keystore, foreign, tmp_path):
    assert verify_keystore(keystore, domain=DOMAIN) == []
    out = make_keystore(keystore, '--verify')
    assert out.returncode == 0 and 'verified' in out.stdout, out
    root = tmp_path / 'ks'
    shutil.copytree(keystore, root, symlinks=True)
    bridge, sender = enclave_dir(root, f'{NS}/plc_bridge'), enclave_dir(root, f'{NS}/send_goal')
    shutil.copy(enclave_dir(foreign, f'{NS}/plc_bridge') / 'permissions.p7s', bridge)
    shutil.copy(enclave_dir(foreign, f'{NS}/send_goal') / 'cert.pem', sender)
    problems = verify_keystore(root, domain=DOMAIN)
    assert problems == [
        f"{NS}/plc_bridge: permissions.p7s: not signed by the keystore's CA",
        f'{NS}/send_goal: cert.pem is not a current certificate for CN={NS}/send_goal from the '
        "identity CA, with key.pem's key"], problems
    assert verify_keystore(root, [f'{NS}/nobody'], DOMAIN)[0].startswith(f'{NS}/nobody: no ')
    other = str((int(DOMAIN) + 1) % 100)
    assert f'the grant is not for domain {other}' in verify_keystore(
        keystore, [f'{NS}/plc_bridge'], other)[-1]
    out = make_keystore(root, '--verify')
    assert out.returncode == 1 and 'not verified' in out.stdout
    assert len(out.stderr.splitlines()) == 2, out.stderr


# --- the grants ----------------------------------------------------------------------------------

def publishers(root: Path) -> dict[str, set[str]]:
    """{DDS topic: enclaves allowed to publish it}."""
    found: dict[str, set[str]] = {}
    for path, folder in enclaves(root).items():
        for topic in rule_topics(permissions(folder).find('permissions/grant'), 'publish'):
            found.setdefault(topic, set()).add(path)
    return found


def test_drive_command_pose_and_goals_have_only_their_publishers(keystore):
    by_topic = publishers(keystore)
    assert by_topic['rt/truck1/drive_command'] == {f'{NS}/configuration_controller'}
    assert by_topic['rt/truck1/goal_pose'] == {f'{NS}/{s}' for s in SENDERS}
    assert by_topic['rt/truck1/pose'] == {f'{NS}/nav200_driver'}
    assert by_topic['rt/truck1/drive_feedback'] == {f'{NS}/plc_bridge'}
    for topic in ('rt/rosout', 'rt/parameter_events', 'ros_discovery_info'):
        assert by_topic[topic] == set(enclaves(keystore))
    assert 'rt/clock' not in by_topic      # a secured graph runs on the wall clock
    assert not any(topic.startswith('rt/drive') for topic in by_topic)   # no un-namespaced


def test_each_grant_is_its_enclaves_and_denies_the_rest(keystore):
    for path, folder in enclaves(keystore).items():
        node = path.rsplit('/', 1)[1]
        root = permissions(folder)
        assert root.tag == 'dds'
        (grant,) = root.findall('permissions/grant')
        assert grant.get('name') == path
        assert grant.findtext('subject_name') == f'CN={path}'
        cert = load_cert(folder / 'cert.pem')
        assert grant.findtext('validity/not_before') == (
            cert.not_valid_before_utc.replace(tzinfo=None).isoformat())
        assert grant.findtext('validity/not_after') == (
            cert.not_valid_after_utc.replace(tzinfo=None).isoformat())
        assert {e.text for e in grant.iterfind('allow_rule/domains/id')} == {DOMAIN}
        assert grant.findtext('default') == 'DENY' and grant.find('deny_rule') is None
        for service in ('get_parameters', 'set_parameters', 'get_type_description'):
            assert f'rr/truck1/{node}/{service}Reply' in rule_topics(grant, 'publish')
            assert f'rq/truck1/{node}/{service}Request' in rule_topics(grant, 'subscribe')
            assert f'rq/truck1/{node}/{service}Request' not in rule_topics(grant, 'publish')
    callers = {path for path, folder in enclaves(keystore).items()
               if any('configuration_controller/' in topic and topic.startswith('rq/')
                      for topic in rule_topics(permissions(folder).find('permissions/grant'),
                                               'publish'))}
    assert callers == {f'{NS}/{OPERATOR}'}       # ~/accept_pose and ~/cancel: the operator's
    sender = permissions(enclaves(keystore)[f'{NS}/send_goal']).find('permissions/grant')
    assert rule_topics(sender, 'subscribe') - {'ros_discovery_info'} == {
        'rt/truck1/controller_status', *(f'rq/truck1/send_goal/{s}Request' for s in (
            'describe_parameters', 'get_parameter_types', 'get_parameters', 'list_parameters',
            'set_parameters', 'set_parameters_atomically', 'get_type_description'))}


def test_real_has_no_simulator_and_no_replay_and_names_are_checked():
    real = truck_enclaves(goal_senders=SENDERS, simulator=False, operator=OPERATOR)
    assert {s.node for s in truck_enclaves(goal_senders=SENDERS, operator=OPERATOR)} - {
        s.node for s in real} == {'plant_simulator', 'bag_play'}
    for spec in real:
        names = [n for names in vars(spec.grants).values() for n in names]
        assert not any(n.startswith('sim/') for n in names), spec
    assert {s.path for s in truck_enclaves('/')} >= {'/configuration_controller', '/send_goal'}
    for bad in ('truck1', '/truck 1', '/1truck', '/a//b'):
        with pytest.raises(ValueError, match='namespace'):
            truck_enclaves(bad)
    with pytest.raises(ValueError, match='own nodes'):
        truck_enclaves(goal_senders=['plc_bridge'])
    with pytest.raises(ValueError, match='named twice'):
        truck_enclaves(goal_senders=['send_goal'], operator='send_goal')


def test_the_drivers_grant_follows_the_params_file(tmp_path):
    def driver(root: Path) -> set[str]:
        folder = enclave_dir(root, f'{NS}/nav200_driver')
        return rule_topics(permissions(folder).find('permissions/grant'), 'subscribe')

    assert make_keystore(tmp_path / 'off', '--namespace', NS).returncode == 0
    assert 'rt/truck1/drive_feedback' not in driver(tmp_path / 'off')
    params = tmp_path / 'params.yaml'
    params.write_text('/**/nav200_driver:\n  ros__parameters:\n    use_speed_input: true\n')
    out = make_keystore(tmp_path / 'on', '--namespace', NS, '--params-file', str(params))
    assert out.returncode == 0, out.stderr
    assert 'rt/truck1/drive_feedback' in driver(tmp_path / 'on')
    params.write_text('/**/plant_simulator:\n  ros__parameters:\n    mode: direct\n')
    out = make_keystore(tmp_path / 'direct', '--params-file', str(params))
    assert out.returncode == 2 and 'use mode hardware' in out.stderr, out.stderr
    assert make_keystore(tmp_path / 'real', '--real', '--params-file', str(params)).returncode == 0


# --- sros2's schemas and XSL (lxml) --------------------------------------------------------------

@pytest.fixture(scope='module')
def lxml_etree():
    return pytest.importorskip('lxml.etree', reason='lxml is not installed: schemas unchecked')


def schema(etree, name: str):
    text = (DATA / name).read_text().replace('http://www.w3.org/2001/03/xml.xsd',
                                             (DATA / 'xml.xsd').as_uri())
    return etree.XMLSchema(etree.fromstring(text.encode(), base_url=(DATA / name).as_uri()))


def test_the_documents_validate_against_sros2s_schemas(keystore, lxml_etree):
    etree = lxml_etree
    schema(etree, 'governance.xsd').assertValid(
        etree.parse(str(keystore / 'enclaves' / 'governance.xml')))
    schema(etree, 'policy.xsd').assertValid(etree.parse(str(policy_path(keystore, NS))))
    permissions_xsd = schema(etree, 'permissions.xsd')
    for folder in enclaves(keystore).values():
        permissions_xsd.assertValid(etree.parse(str(folder / 'permissions.xml')))


def test_sros2s_xsl_makes_the_same_permissions_of_the_policy(keystore, lxml_etree):
    """What `ros2 security create_permission KEYSTORE ENCLAVE POLICY` writes (sros2 0.13)."""
    etree = lxml_etree
    xsl = etree.XSLT(etree.parse(str(DATA / 'permissions.xsl')))
    for path, folder in enclaves(keystore).items():
        tree = etree.parse(str(policy_path(keystore, NS)))        # sros2 _policy.get_policy
        enclave = tree.find(f'enclaves/enclave[@path="{path}"]')
        policy = etree.Element('policy')
        etree.SubElement(policy, 'enclaves').append(copy.deepcopy(enclave))
        cert = load_cert(folder / 'cert.pem')
        made = xsl(policy, not_valid_before=etree.XSLT.strparam(
                       cert.not_valid_before_utc.replace(tzinfo=None).isoformat()),
                   not_valid_after=etree.XSLT.strparam(
                       cert.not_valid_after_utc.replace(tzinfo=None).isoformat()),
                   allow_ros_discovery_topic=etree.XSLT.strparam('1'))
        for element in made.findall('permissions/grant/*/domains/id'):
            element.text = DOMAIN
        assert etree.tostring(made, pretty_print=True) == (folder / 'permissions.xml').read_bytes()
    governance = etree.parse(str(DATA / 'governance.xml'))     # sros2 _create_governance_file
    for element in governance.findall('domain_access_rules/domain_rule/domains/id'):
        element.text = DOMAIN
    assert etree.tostring(governance, pretty_print=True) == (
        keystore / 'enclaves' / 'governance.xml').read_bytes()


# --- runs ----------------------------------------------------------------------------------------

def test_a_second_run_keeps_the_ca_and_the_enclave_keys(tmp_path):
    root = tmp_path / 'ks'
    assert make_keystore(root).returncode == 0
    kept = {p: p.read_bytes() for p in [root / 'public' / 'ca.cert.pem',
                                        root / 'private' / 'ca.key.pem',
                                        root / 'enclaves' / 'governance.p7s',
                                        *root.glob('enclaves/*/key.pem'),
                                        *root.glob('enclaves/*/cert.pem')]}
    again = make_keystore(root, '--goal-sender', 'operator_panel')
    assert again.returncode == 0, again.stderr
    assert 'CA kept' in again.stdout
    assert all(p.read_bytes() == data for p, data in kept.items())
    assert 'send_goal' in again.stderr and len(again.stderr.splitlines()) == 1  # stale, warned
    assert (root / 'enclaves' / 'operator_panel' / 'cert.pem').is_file()
    third = make_keystore(root, '--namespace', '/truck2')     # another truck, the same CA
    assert third.returncode == 0 and third.stderr == ''
    cert = load_cert(enclave_dir(root, '/truck2/plc_bridge') / 'cert.pem')
    cert.verify_directly_issued_by(load_cert(root / 'public' / 'ca.cert.pem'))


@pytest.mark.parametrize('args, words', [
    (['--namespace', 'truck1'], "must be absolute"),
    (['--namespace', '/truck 1'], 'is not a name'),
    (['--goal-sender', 'send-goal'], 'is not a node name'),
    (['--goal-sender', 'plc_bridge'], "truck's own nodes"),
    (['--operator', 'plc_bridge'], "truck's own nodes"),
    (['--operator', 'send_goal'], 'named twice'),
    (['--params-file', '/nonexistent.yaml'], 'nonexistent.yaml'),
    (['--namespace', '/' + 'a' * 60], 'at most 64'),
    (['--days', '0'], 'not a number of days'),
    (['--days', 'ten'], 'not a number of days'),
])
def test_bad_input_gives_one_line_and_exit_code_2(tmp_path, args, words):
    out = make_keystore(tmp_path / 'ks', *args)
    assert out.returncode == 2, out.stdout
    assert words in out.stderr and len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert not (tmp_path / 'ks').exists()


def test_a_directory_that_is_not_a_keystore_is_left_alone(tmp_path):
    (tmp_path / 'notes.txt').write_text('mine')
    for root, words in ((tmp_path, 'neither empty nor an SROS2 keystore'),
                        (tmp_path / 'notes.txt', 'is not a directory')):
        out = make_keystore(root)
        assert out.returncode == 2 and words in out.stderr
        assert len(out.stderr.strip().splitlines()) == 1 and 'Traceback' not in out.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ['notes.txt']
    out = run_tool('-m', 'forklift_nav.tools.sros2_keystore')
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1


def test_the_domain_must_be_the_keystores(tmp_path):
    root = tmp_path / 'ks'
    assert make_keystore(root).returncode == 0
    other = str((int(DOMAIN) + 1) % 100)
    for value, words in ((other, f'not ROS_DOMAIN_ID={other}'), ('x1', 'not a domain id')):
        out = make_keystore(root, env={**os.environ, 'ROS_DOMAIN_ID': value})
        assert out.returncode == 2 and words in out.stderr, out.stderr
        assert len(out.stderr.strip().splitlines()) == 1


# --- enforcement on DDS, where Fast DDS has the security plugins ---------------------------------

PROBE = """
import rclpy
rclpy.init()
for line in open('/proc/self/maps'):
    if 'libfastrtps' in line or 'libfastdds' in line:
        print(line.split()[-1])
rclpy.shutdown()
"""

LISTENER = """
import sys
import rclpy
from rclpy.executors import ExternalShutdownException
from sensor_msgs.msg import JointState
rclpy.init(args=sys.argv)
node = rclpy.create_node('plc_bridge')
node.create_subscription(JointState, 'drive_command',
                         lambda msg: print('heard', msg.name[0], flush=True), 10)
print('listening', flush=True)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""

TALKER = """
import sys
import rclpy
from rclpy.executors import ExternalShutdownException
from sensor_msgs.msg import JointState
rclpy.init(args=sys.argv)
node = rclpy.create_node(sys.argv[1])       # the enclave's node: its services are granted
try:
    publisher = node.create_publisher(JointState, 'drive_command', 10)
except Exception as exc:
    print('refused:', str(exc).splitlines()[0], flush=True)
    sys.exit(3)
count, sent = int(sys.argv[2]), []


def talk():                                 # a command every 0.1 s, `count` of them
    publisher.publish(JointState(name=[sys.argv[1]]))
    sent.append(True)


node.create_timer(0.1, talk)
try:
    while len(sent) < count:
        rclpy.spin_once(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
print('published', len(sent), flush=True)
"""


@functools.cache
def fast_dds_security() -> str:
    """'' where the Fast DDS library rclpy loads has the security plugins, else why not."""
    out = subprocess.run([sys.executable, '-c', PROBE], capture_output=True, text=True,
                         timeout=60)
    libraries = sorted(set(out.stdout.split()))
    if out.returncode != 0 or not libraries:
        return f'rclpy did not load Fast DDS (RMW {os.environ.get("RMW_IMPLEMENTATION")})'
    if not any(b'builtin.PKI-DH' in Path(lib).read_bytes() for lib in libraries):
        return f'{libraries[0]} is built without the DDS Security plugins (builtin.PKI-DH)'
    return ''


@pytest.mark.dds
def test_a_non_controller_enclave_cannot_reach_drive_command(tmp_path, processes: Processes):
    reason = fast_dds_security()
    if reason:
        pytest.skip(reason)
    root = tmp_path / 'ks'
    assert make_keystore(root, '--namespace', '/sec').returncode == 0
    env = {**os.environ, 'ROS_SECURITY_ENABLE': 'true', 'ROS_SECURITY_STRATEGY': 'Enforce',
           'ROS_SECURITY_KEYSTORE': str(root), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}

    def start(code: str, label: str, node: str, *args: str):
        return processes.launch([sys.executable, '-c', code, *args, '--ros-args', '-r',
                                 '__ns:=/sec', '--enclave', f'/sec/{node}'], env, label=label)

    listener = start(LISTENER, 'listener', 'plc_bridge')
    listener.wait_until(lambda: 'listening' in listener.output(), 'the listener', 30.0)
    controller = start(TALKER, 'controller', 'configuration_controller',
                       'configuration_controller', '300')
    listener.wait_until(lambda: 'heard configuration_controller' in listener.output(),
                        "the controller's command (security set up right)", 30.0)
    controller.stop()
    # Refused its publisher, or unheard for the 50 commands it sends (5 s).
    intruder = start(TALKER, 'intruder', 'nav200_driver', 'nav200_driver', '50')
    code = intruder.wait(timeout=30.0)
    assert code == 3 or 'published 50' in intruder.output(), intruder.output()
    assert 'heard nav200_driver' not in listener.output()


@pytest.mark.dds
def test_the_truck_graph_starts_and_drives_under_enforce(tmp_path, processes: Processes):
    """`bringup --keystore`: every node in its enclave, the goal reached, the run recorded."""
    reason = fast_dds_security()
    if reason:
        pytest.skip(reason)
    root, ns = tmp_path / 'ks', '/enforce'
    made = make_keystore(root, '--namespace', ns, '--goal-sender', 'bringup')
    assert made.returncode == 0, made.stderr
    job = processes.start('bringup', '--namespace', ns, '--keystore', str(root), '--start', '1',
                          '0', '0', '--goal', '0', '0', '0', '--record', str(tmp_path / 'bags'),
                          '--log-dir', str(tmp_path / 'logs'))
    assert job.wait(timeout=120.0) == 0, job.output()
    assert 'bringup: reached after' in job.output()
