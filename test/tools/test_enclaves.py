"""Each enclave grants what its node really creates, read from the running graph, and no more.

The nodes run as `bringup` starts them, without security (the wheels' Fast DDS has no security
plugins), each in a namespace of this test. The graph API says by node what each publishes,
subscribes, serves and calls (rcl's graph, from discovery); put into DDS names as sros2's
permissions.xsl does, that must be exactly the node's `permissions.xml` in an `sros2_keystore`
keystore, and the node must run in its enclave `<ns>/<node>` (rmw_fastrtps carries the
enclave in the participant's user data, which the graph reports). For the simulated graph
(`bringup --record`), the real one (`bringup --real --record`, its NAV200 and PLC a simulator's
ptys in another namespace), `send_goal`, `operator_call` and `bag_play`. rviz2 is not
installable here: test/ros/test_visualization.py compares its grant with the shipped config.
"""
from __future__ import annotations

from collections.abc import Iterator
import importlib.util
from pathlib import Path
import xml.etree.ElementTree as ET

from process_harness import Process, Processes, ros_args, run_tool
import pytest
from rclpy.impl.implementation_singleton import rclpy_implementation
from ros_harness import namespace, RosTestNode
import yaml

from forklift_nav.tools.sros2_keystore import enclave_dir
from forklift_nav.tools.sros2_policy import markdown_table

ROOT = Path(__file__).resolve().parents[2]
OPERATOR = 'operator'
SENDERS = ('send_goal', 'bringup')
# The visualizer publishes /tf only where tf2_ros is (apt); the wheels have none.
NO_TF = importlib.util.find_spec('tf2_ros') is None

Rules = tuple[frozenset[str], frozenset[str]]       # (publish, subscribe) DDS names


def in_graph(node: RosTestNode, name: str, ns: str) -> Rules | None:
    """What a node has in the graph, as DDS permission names; None while it is not there."""
    n = node.node
    try:
        topics = [(kind, topic) for kind, get in (
            ('publish', n.get_publisher_names_and_types_by_node),
            ('subscribe', n.get_subscriber_names_and_types_by_node),
            ('serve', n.get_service_names_and_types_by_node),
            ('call', n.get_client_names_and_types_by_node)) for topic, _ in get(name, ns)]
    except rclpy_implementation.NodeNameNonExistentError:
        return None
    publish = {f'rt{t}' for k, t in topics if k == 'publish'}
    subscribe = {f'rt{t}' for k, t in topics if k == 'subscribe'}
    publish |= {f'rr{t}Reply' for k, t in topics if k == 'serve'}
    subscribe |= {f'rq{t}Request' for k, t in topics if k == 'serve'}
    publish |= {f'rq{t}Request' for k, t in topics if k == 'call'}
    subscribe |= {f'rr{t}Reply' for k, t in topics if k == 'call'}
    return frozenset(publish), frozenset(subscribe)


def granted(keystore: Path, ns: str, name: str) -> Rules:
    """The enclave's permissions.xml, without the RMW's own ros_discovery_info."""
    grant = ET.parse(enclave_dir(keystore, f'{ns}/{name}') / 'permissions.xml').getroot().find(
        'permissions/grant')
    publish, subscribe = ({t.text for t in grant.iterfind(f'allow_rule/{kind}/topics/topic')}
                          - {'ros_discovery_info'} for kind in ('publish', 'subscribe'))
    if name == 'forklift_visualizer' and NO_TF:
        publish.discard('rt/tf')
    return frozenset(publish), frozenset(subscribe)


def check(tester: RosTestNode, keystore: Path, ns: str, names: list[str]) -> None:
    """Each node's graph is its enclave's grant, and it runs in that enclave."""
    for name in names:
        want = granted(keystore, ns, name)
        try:
            tester.spin_until(lambda n=name, w=want: in_graph(tester, n, ns) == w,
                              f'the graph of {ns}/{name} to be its grant')
        except AssertionError:
            have = in_graph(tester, name, ns) or (frozenset(), frozenset())
            raise AssertionError(f'{ns}/{name}: ' + '; '.join(
                f'{kind}: created, not granted {sorted(h - w)}, granted, not created '
                f'{sorted(w - h)}' for kind, h, w in zip(('publish', 'subscribe'), have, want,
                                                        strict=True))) from None
    enclaves = {node: enclave for node, node_ns, enclave in
                tester.node.get_node_names_and_namespaces_with_enclaves() if node_ns == ns}
    assert {n: enclaves.get(n) for n in names} == {n: f'{ns}/{n}' for n in names}


def keystore(directory: Path, ns: str, *args: str) -> Path:
    root = directory / ns.strip('/')
    out = run_tool('-m', 'forklift_nav.tools.sros2_keystore', '--keystore', str(root),
                   '--namespace', ns, '--goal-sender', *SENDERS, '--operator', OPERATOR, *args)
    assert out.returncode == 0, out.stderr
    return root


def bringup_up(job: Process) -> None:
    job.wait_until(lambda: ' up after ' in job.output(), 'the graph to come up', 60.0)


@pytest.fixture(scope='module')
def tester() -> Iterator[RosTestNode]:
    node = RosTestNode('enclave_test')
    yield node
    node.close()


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[Processes]:
    started = Processes(tmp_path / 'processes')
    yield started
    started.stop_all()


@pytest.mark.dds
def test_the_simulated_graph_and_its_replay_are_granted_what_they_create(tester, rig, tmp_path):
    ns = namespace('enclaves_sim')
    root = keystore(tmp_path, ns)
    bags = tmp_path / 'bags'
    job = rig.start('bringup', '--namespace', ns, '--record', str(bags),
                    '--log-dir', str(tmp_path / 'logs'))
    bringup_up(job)
    check(tester, root, ns, ['plant_simulator', 'nav200_driver', 'plc_bridge',
                             'configuration_controller', 'forklift_visualizer', 'bag_record',
                             'bringup'])
    assert job.stop() == 130, job.output()
    (bag,) = bags.iterdir()
    play = rig.start('bag_play', str(bag), '--loop', '--topics', 'sim/true_pose',
                     'controller_status', *ros_args(ns), '--enclave', f'{ns}/bag_play')
    check(tester, root, ns, ['bag_play'])
    assert play.stop() == 0, play.output()


@pytest.mark.dds
def test_the_real_graph_and_the_tools_are_granted_what_they_create(tester, rig, tmp_path):
    ns, truck = namespace('enclaves_real'), namespace('enclaves_truck')
    root = keystore(tmp_path, ns, '--real')
    links = {'nav200_link': str(tmp_path / 'nav200'), 'plc_link': str(tmp_path / 'plc')}
    # The "real" NAV200 and PLC: a simulator's ptys, its topics in a namespace of their own.
    simulator = rig.start('plant_simulator', *ros_args(truck, links))
    simulator.wait_until(lambda: all(Path(p).exists() for p in links.values()), 'the ptys',
                         30.0)
    params = tmp_path / 'truck.yaml'
    params.write_text(yaml.safe_dump({
        f'{ns}/nav200_driver': {'ros__parameters': {'port': links['nav200_link']}},
        f'{ns}/plc_bridge': {'ros__parameters': {'port': links['plc_link']}}}))
    job = rig.start('bringup', '--real', '--namespace', ns, '--params-file', str(params),
                    '--record', str(tmp_path / 'bags'), '--log-dir', str(tmp_path / 'logs'))
    bringup_up(job)
    check(tester, root, ns, ['nav200_driver', 'plc_bridge', 'configuration_controller',
                             'forklift_visualizer', 'bag_record', 'bringup'])
    # The tools wait for a controller in a namespace without one, so they stay to be seen.
    empty = namespace('enclaves_tools')
    tools = keystore(tmp_path, empty, '--real')
    goal = rig.start('send_goal', '1', '0', '0', *ros_args(empty), '--enclave',
                     f'{empty}/send_goal')
    check(tester, tools, empty, ['send_goal'])
    assert goal.stop() in (0, 1, 130), goal.output()
    for service in ('accept_pose', 'cancel'):
        call = rig.start('operator_call', service, '--timeout', '60', *ros_args(empty),
                         '--enclave', f'{empty}/{OPERATOR}')
        want = granted(tools, empty, OPERATOR)
        called = f'rq{empty}/configuration_controller/{service}Request'
        tester.spin_until(lambda c=called: (have := in_graph(tester, OPERATOR, empty))
                          and c in have[0], f'operator_call {service}')
        publish, subscribe = in_graph(tester, OPERATOR, empty)
        assert publish <= want[0] and subscribe <= want[1]
        assert call.stop() == 130, call.output()
    # Both calls together are the operator's grant, nothing more.
    assert {t for t in want[0] if t.startswith('rq') and '/configuration_controller/' in t} == {
        f'rq{empty}/configuration_controller/{s}Request' for s in ('accept_pose', 'cancel')}


def test_the_readme_table_is_the_policy():
    assert markdown_table() in (ROOT / 'README.md').read_text()
