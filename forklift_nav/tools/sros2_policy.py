"""The truck's SROS2 access policy: which node's enclave may publish, subscribe, serve, call what.

Plain data (`truck_enclaves`) and the two XML forms of it, both as sros2 writes them:

- `policy_xml`: the ROS policy (sros2's `policy.xml` format, version 0.2.0, schema
  `sros2/policy/schemas/policy.xsd`), which `ros2 security create_permission` also reads;
- `permissions_xml`: one enclave's DDS permissions document, what sros2's
  `policy/templates/dds/permissions.xsl` makes of that policy (DDS names `rt/<ns>/<topic>`,
  `rq/<service>Request`, `rr/<service>Reply`, topic groups sorted by their first name and
  duplicates pruned, the `ros_discovery_info` rule sros2 adds for the DDS RMWs, default DENY).

Names are ROS names: relative to the node's namespace, absolute with `/`, the node's own
with `~/`. The grants are what each node really creates, read from the running graph by
`test/tools/test_enclaves.py` (publishers, subscriptions, services and clients by node), and
nothing more. Every rclpy node gets what rclpy makes for it: `/rosout`, `/parameter_events`
(publish only) and its parameter and type-description services. There is no `/clock`: a secured
graph runs on the wall clock (`use_sim_time` false), as the real truck does. Beyond that only the
controller publishes `drive_command`; only `nav200_driver` publishes `pose`; only the goal senders
publish `goal_pose`; only `plc_bridge` publishes `drive_feedback`; only the operator may call the
controller's `~/accept_pose` (which overrides the pose check) and `~/cancel`. A real truck's
keystore (`simulator=False`) has no simulator and no replay: no `plant_simulator`, no `bag_play`,
nobody hears `sim/*`. No ROS imports here.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
import re
import xml.etree.ElementTree as ET

from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.nav200.parameters import NAV200_DRIVER
from forklift_nav.plc.parameters import PLC_BRIDGE
from forklift_nav.ros.visualizer_parameters import VISUALIZER
from forklift_nav.sim.parameters import PLANT_SIMULATOR

POLICY_VERSION = '0.2.0'                 # sros2.policy.POLICY_VERSION
DEFAULT_GOAL_SENDERS = ('send_goal',)     # the node of forklift_nav.tools.send_goal
BRINGUP = 'bringup'                       # bringup's own node (forklift_nav.tools.bringup)
# rviz2's node: rviz_common/src/rviz_common/visualizer_app.cpp (jazzy), `init(argc, argv,
# "rviz", false)`. Named as a goal sender, it gets the grants of `RVIZ` below.
RVIZ = 'rviz'
MAX_COMMON_NAME = 64                      # RFC 5280 ub-common-name: the enclave path is the CN

# What rclpy (Jazzy) makes for every node, as the graph shows it: the parameter services and
# `~/get_type_description` (rcl's type description service, on by default).
PARAMETER_SERVICES = tuple(f'~/{name}' for name in (
    'describe_parameters', 'get_parameter_types', 'get_parameters', 'list_parameters',
    'set_parameters', 'set_parameters_atomically', 'get_type_description'))

_NAME = re.compile(r'[A-Za-z_][A-Za-z0-9_]*')
_XSI = 'http://www.w3.org/2001/XMLSchema-instance'
_PERMISSIONS_XSD = 'http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd'


@dataclass(frozen=True)
class Grants:
    """What one enclave may do beyond what every node gets, in ROS names."""

    publish: tuple[str, ...] = ()
    subscribe: tuple[str, ...] = ()
    serve: tuple[str, ...] = ()          # services it replies to
    call: tuple[str, ...] = ()           # services it requests


@dataclass(frozen=True)
class EnclaveSpec:
    """One node's enclave: `<namespace>/<node>`, and its grants."""

    node: str
    namespace: str                       # '' for the root namespace, else '/truck1' etc.
    grants: Grants

    @property
    def path(self) -> str:
        """The enclave path, which is also the subject CN of its certificate."""
        return enclave_path(self.namespace, self.node)

    @property
    def ros_namespace(self) -> str:
        """The namespace as a policy's `ns` attribute has it ('/' for the root)."""
        return self.namespace or '/'


def enclave_path(namespace: str, node: str) -> str:
    """A node's enclave (`--enclave`): `<namespace>/<node>`, '/plc_bridge' at the root."""
    return f'{namespace.rstrip("/")}/{node}'


def normalize_namespace(namespace: str) -> str:
    """'' for the root namespace, else '/a/b' (a trailing '/' dropped); ValueError if bad."""
    ns = namespace.rstrip('/')
    if ns and not ns.startswith('/'):
        raise ValueError(f"namespace {namespace!r} must be absolute (start with '/')")
    for token in ns.split('/')[1:]:
        if not _NAME.fullmatch(token):
            raise ValueError(f'namespace {namespace!r}: {token!r} is not a name (letters, '
                             'digits and _, not starting with a digit)')
    return ns


def check_node_name(name: str) -> str:
    """`name` if it is a valid ROS node name, else ValueError."""
    if not _NAME.fullmatch(name):
        raise ValueError(f'{name!r} is not a node name (letters, digits and _, not starting '
                         'with a digit)')
    return name


# What rviz2 creates under the shipped rviz/forklift_nav.rviz, read from rviz2 and rclcpp
# (jazzy), since rviz2 is not installable where the tests run: its displays' topics (that
# config's, which test_enclaves.py compares) and the 2D Goal Pose tool's `goal_pose`
# (rviz_default_plugins tools/goal_pose/goal_tool.cpp); `~/reset_time`
# (rviz_common/view_controller.cpp); the TF listener's own node `transform_listener_impl_<hex>`
# in the same process, so in the same enclave (tf2_ros/src/transform_listener.cpp, made with a
# dedicated thread by rviz_default_plugins transformation/tf_wrapper.cpp), on `/tf` and
# `/tf_static`, with its type description service; and the `/parameter_events` subscription of
# every rclcpp node's TimeSource (rclcpp/src/rclcpp/time_source.cpp).
RVIZ_DISPLAYS = ('goal_pose', 'pose', 'pose_with_covariance', 'driven_path', 'markers', 'odom')
RVIZ_GRANTS = Grants(
    publish=('goal_pose',),
    subscribe=('/parameter_events', '/tf', '/tf_static', *RVIZ_DISPLAYS),
    serve=('~/reset_time', 'transform_listener_impl_*/get_type_description'))


def truck_enclaves(namespace: str = '', goal_senders: Sequence[str] = DEFAULT_GOAL_SENDERS,
                   simulator: bool = True, operator: str | None = None,
                   speed_input: bool = False) -> list[EnclaveSpec]:
    """The enclaves of one truck's nodes under `namespace`; ValueError for a bad name.

    A goal sender publishes `goal_pose` and hears `controller_status` (as `send_goal`);
    `bringup` also watches the pose, the commands, the feedback and (simulated) the truth;
    `rviz` gets rviz2's grants. `operator` names the one enclave that may call the controller's
    `~/accept_pose` and `~/cancel` (none without it). `simulator=False` is the real truck: no
    simulator and no replay. `speed_input` is the driver's `use_speed_input` (it then hears
    `drive_feedback`).
    """
    ns = normalize_namespace(namespace)
    controller = CONTROLLER.node
    nodes = {
        controller: Grants(publish=('drive_command', 'controller_status', 'odom', '/diagnostics'),
                           subscribe=('pose', 'goal_pose', 'drive_feedback'),
                           serve=('~/cancel', '~/accept_pose')),
        NAV200_DRIVER.node: Grants(publish=('pose', 'pose_with_covariance', '/diagnostics'),
                                   subscribe=('drive_feedback',) if speed_input else ()),
        # It only draws: nothing it publishes is read by the truck's nodes. `/tf` where
        # tf2_ros is installed (apt).
        VISUALIZER.node: Grants(publish=('driven_path', 'markers', '/tf'),
                                subscribe=('pose', 'odom', 'controller_status')),
        PLC_BRIDGE.node: Grants(publish=('drive_feedback', '/diagnostics'),
                                subscribe=('drive_command',)),
    }
    truth = ('sim/true_pose',) if simulator else ()
    if simulator:
        # Hardware mode, as bringup and the launch file run it: the truth and the cables.
        nodes[PLANT_SIMULATOR.node] = Grants(
            publish=('sim/true_pose', 'sim/true_odom', '/diagnostics'),
            serve=('~/nav200_connected', '~/plc_connected'))
    # bag_record's default topics (nodes/bag_record.py), those the graph has.
    nodes['bag_record'] = Grants(subscribe=(
        'pose', 'goal_pose', 'drive_command', 'drive_feedback', 'odom', *truth,
        'controller_status', '/diagnostics'))
    if simulator:
        # A bag may hold poses, goals and commands: only what commands nothing is replayed.
        nodes['bag_play'] = Grants(publish=('sim/true_pose', 'controller_status'))
    senders = {BRINGUP: Grants(publish=('goal_pose',), subscribe=(
        'pose', 'drive_command', 'drive_feedback', 'controller_status', *truth)),
               RVIZ: RVIZ_GRANTS}
    roles = [(sender, senders.get(sender, Grants(publish=('goal_pose',),
                                                 subscribe=('controller_status',))))
             for sender in dict.fromkeys(goal_senders)]
    if operator is not None:
        roles.append((operator, Grants(call=(f'{controller}/accept_pose',
                                             f'{controller}/cancel'))))
    for name, grants in roles:
        if check_node_name(name) in nodes:
            raise ValueError(f"{name!r} is one of the truck's own nodes, or named twice")
        nodes[name] = grants
    specs = [EnclaveSpec(node, ns, grants) for node, grants in nodes.items()]
    for spec in specs:
        if len(spec.path) > MAX_COMMON_NAME:
            raise ValueError(f'enclave path {spec.path} is {len(spec.path)} characters; a '
                             f'certificate common name holds at most {MAX_COMMON_NAME}')
    return specs


def markdown_table(width: int = 120) -> str:
    """What each enclave may do beyond what every node gets, for the README.

    The enclaves of `sros2_keystore --goal-sender send_goal bringup rviz --operator operator`;
    '(sim)' marks what a `--real` keystore leaves out. A row longer than `width` goes on in
    rows of its own, the enclave's cell left empty.
    """
    senders = ('send_goal', BRINGUP, RVIZ)
    real = {s.node: s.grants for s in truck_enclaves('', senders, False, 'operator')}
    rows = ['| enclave | may |', '|---|---|']
    for spec in truck_enclaves('', senders, True, 'operator'):
        mine = real.get(spec.node, spec.grants)      # a (sim) row has no (sim) cells
        words = []
        for kind in ('publish', 'subscribe', 'serve', 'call'):
            names = [f'`{n}`' + ('' if n in getattr(mine, kind) else ' (sim)')
                     for n in getattr(spec.grants, kind)]
            if names:
                words += [kind, *[f'{n},' for n in names[:-1]], f'{names[-1]};']
        words[-1] = words[-1].rstrip(';')
        cell = f'| `<ns>/{spec.node}`' + ('' if spec.node in real else ' (sim)') + ' |'
        line = ''
        for word in words:
            if line and len(f'{cell} {line} {word} |') > width:
                rows.append(f'{cell} {line} |')
                cell, line = '| |', ''
            line = f'{line} {word}'.strip()
        rows.append(f'{cell} {line} |')
    return '\n'.join(rows)


def _groups(grants: Grants) -> list[tuple[str, tuple[str, ...], tuple[str, ...]]]:
    """(element, ALLOW attributes, sorted names) of a profile, in the policy's order."""
    groups = [
        ('topics', ('publish',), ('/rosout', '/parameter_events')),
        ('services', ('reply',), PARAMETER_SERVICES),
        ('topics', ('publish',), grants.publish),
        ('topics', ('subscribe',), grants.subscribe),
        ('services', ('reply',), grants.serve),
        ('services', ('request',), grants.call),
    ]
    return [(element, attributes, tuple(sorted(names)))
            for element, attributes, names in groups if names]


def fully_qualified(name: str, namespace: str, node: str) -> str:
    """A ROS name resolved as sros2's permissions.xsl resolves it (`ns` as in the policy)."""
    if name.startswith('/'):
        return name
    ns = namespace if namespace.endswith('/') else namespace + '/'
    return ns + node + name[1:] if name.startswith('~') else ns + name


def dds_rules(spec: EnclaveSpec) -> tuple[list[str], list[str]]:
    """(publish, subscribe) DDS topic names of an enclave, in permissions.xsl's order."""
    publish: list[list[str]] = []
    subscribe: list[list[str]] = []
    for element, attributes, names in _groups(spec.grants):
        full = [fully_qualified(n, spec.ros_namespace, spec.node) for n in names]
        topic, request, reply = ([f'rt{n}' for n in full], [f'rq{n}Request' for n in full],
                                 [f'rr{n}Reply' for n in full])
        if element == 'topics':
            publish += [topic] if 'publish' in attributes else []
            subscribe += [topic] if 'subscribe' in attributes else []
        else:     # the XSL's order: request (rq out, rr in), then reply (rr out, rq in)
            if 'request' in attributes:
                publish.append(request)
                subscribe.append(reply)
            if 'reply' in attributes:
                publish.append(reply)
                subscribe.append(request)
    return _sorted_and_pruned(publish), _sorted_and_pruned(subscribe)


def _sorted_and_pruned(groups: Iterable[list[str]]) -> list[str]:
    """The XSL's "sort" mode (groups by their first name, stably) then "prune" mode."""
    merged: list[str] = []
    for group in sorted(groups, key=lambda g: g[0]):
        merged += [name for name in group if name not in merged]
    return merged


def _text(parent: ET.Element, tag: str, text: str) -> ET.Element:
    element = ET.SubElement(parent, tag)
    element.text = text
    return element


def _serialized(root: ET.Element) -> str:
    """As lxml's `tostring(pretty_print=True)` writes it: two-space indents, no declaration."""
    ET.indent(root, space='  ')
    return ET.tostring(root, encoding='unicode') + '\n'


def policy_xml(specs: Sequence[EnclaveSpec]) -> str:
    """The ROS policy document of these enclaves (valid against sros2's policy.xsd)."""
    root = ET.Element('policy', {'version': POLICY_VERSION})
    enclaves = ET.SubElement(root, 'enclaves')
    for spec in specs:
        enclave = ET.SubElement(enclaves, 'enclave', {'path': spec.path})
        profile = ET.SubElement(ET.SubElement(enclave, 'profiles'), 'profile',
                                {'ns': spec.ros_namespace, 'node': spec.node})
        for element, attributes, names in _groups(spec.grants):
            group = ET.SubElement(profile, element, dict.fromkeys(attributes, 'ALLOW'))
            for name in names:
                _text(group, element[:-1], name)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + _serialized(root)


def permissions_xml(spec: EnclaveSpec, domain_id: str, not_before: str, not_after: str) -> str:
    """The DDS permissions document of one enclave, as sros2 writes `permissions.xml`.

    `not_before` and `not_after` are the validity of the enclave's certificate, in the ISO
    form sros2 passes to the XSL ('2024-05-01T12:00:00').
    """
    root = ET.Element('dds', {'xmlns:xsi': _XSI,
                              'xsi:noNamespaceSchemaLocation': _PERMISSIONS_XSD})
    grant = ET.SubElement(ET.SubElement(root, 'permissions'), 'grant', {'name': spec.path})
    _text(grant, 'subject_name', f'CN={spec.path}')
    validity = ET.SubElement(grant, 'validity')
    _text(validity, 'not_before', not_before)
    _text(validity, 'not_after', not_after)
    publish, subscribe = dds_rules(spec)
    for pub, sub in ((publish, subscribe), (['ros_discovery_info'], ['ros_discovery_info'])):
        rule = ET.SubElement(grant, 'allow_rule')
        _text(ET.SubElement(rule, 'domains'), 'id', domain_id)
        for tag, names in (('publish', pub), ('subscribe', sub)):
            if names:
                topics = ET.SubElement(ET.SubElement(rule, tag), 'topics')
                for name in names:
                    _text(topics, 'topic', name)
    _text(grant, 'default', 'DENY')
    return _serialized(root)


# sros2's policy/defaults/dds/governance.xml as its create_keystore writes it (lxml, without
# the declaration): authenticated participants only, discovery and data encrypted, access
# control on every topic.
_GOVERNANCE = """\
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" \
xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/\
omg_shared_ca_governance.xsd">
    <domain_access_rules>
        <domain_rule>
            <domains>
              <id>{domain_id}</id>
            </domains>
            <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
            <enable_join_access_control>true</enable_join_access_control>
            <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
            <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
            <rtps_protection_kind>SIGN</rtps_protection_kind>
            <topic_access_rules>
                <topic_rule>
                    <topic_expression>*</topic_expression>
                    <enable_discovery_protection>true</enable_discovery_protection>
                    <enable_liveliness_protection>true</enable_liveliness_protection>
                    <enable_read_access_control>true</enable_read_access_control>
                    <enable_write_access_control>true</enable_write_access_control>
                    <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
                    <data_protection_kind>ENCRYPT</data_protection_kind>
                </topic_rule>
            </topic_access_rules>
        </domain_rule>
    </domain_access_rules>
</dds>
"""


def governance_xml(domain_id: str) -> str:
    """The governance document sros2 writes for a domain."""
    return _GOVERNANCE.format(domain_id=domain_id)


def governance_domains(text: str) -> list[str]:
    """The domain ids a governance document's rules name; ValueError if it is not XML."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ValueError(f'governance.xml is not XML: {exc}') from None
    return [e.text or '' for e in root.iterfind('domain_access_rules/domain_rule/domains/id')]
