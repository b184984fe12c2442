"""The Fast DDS transport of every forklift_nav process: UDP, no shared memory, either range.

rmw_fastrtps adds its shared-memory transport under ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
(rmw_fastrtps_shared_cpp/src/participant.cpp, Jazzy); `transport.configure` asks rmw for
SYSTEM_DEFAULT and keeps the participant on the loopback with the shipped profile instead. The
DDS test starts a node the way every node starts (`node_main.init`) under LOCALHOST, publishes
and receives, and looks at /dev/shm while it runs.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from forklift_nav.ros import transport

NS = '{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}'


@pytest.mark.parametrize('wanted, profile, rmw_range', [
    ('LOCALHOST', 'udp_localhost.xml', 'SYSTEM_DEFAULT'),
    ('localhost', 'udp_localhost.xml', 'SYSTEM_DEFAULT'),
    ('SUBNET', 'udp.xml', 'SUBNET'),
    (None, 'udp.xml', None),
])
def test_the_range_picks_the_shipped_udp_profile(wanted: str | None, profile: str,
                                                 rmw_range: str | None) -> None:
    environ = {} if wanted is None else {transport.RANGE: wanted}
    said = transport.configure(environ)
    for variable in transport.PROFILE_VARIABLES:
        assert environ[variable] == str(transport.profile_path(profile))
    assert environ.get(transport.RANGE) == rmw_range
    assert profile in said
    assert transport.configure(dict(environ)) == f'Fast DDS profile {environ[variable]}'


def test_a_profile_the_user_names_is_kept_with_its_range() -> None:
    environ = {transport.RANGE: 'LOCALHOST', 'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/mine.xml'}
    assert "(the user's)" in transport.configure(environ)
    assert environ == {transport.RANGE: 'LOCALHOST',
                       'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/mine.xml'}
    off = {transport.RANGE: 'OFF'}
    transport.configure(off)
    assert off == {transport.RANGE: 'OFF'}


@pytest.mark.parametrize('name', ['udp.xml', 'udp_localhost.xml'])
def test_the_shipped_profiles_are_udp_only(name: str) -> None:
    root = ET.parse(transport.profile_path(name)).getroot()
    types = [t.text for t in root.iter(f'{NS}type')]
    assert types == ['UDPv4']
    (participant,) = root.iter(f'{NS}participant')
    assert participant.get('is_default_profile') == 'true'
    assert participant.find(f'{NS}rtps/{NS}useBuiltinTransports').text == 'false'
    addresses = {a.text for a in root.iter(f'{NS}address')}
    assert addresses == ({'127.0.0.1'} if name == 'udp_localhost.xml' else set())


PROBE = '''
import json, os, time
from std_msgs.msg import String
import rclpy
from forklift_nav.ros.node_main import init
init(["probe"])
node = rclpy.create_node("shm_probe")
got = []
node.create_subscription(String, "shm_probe", got.append, 10)
pub = node.create_publisher(String, "shm_probe", 10)
deadline = time.monotonic() + 20.0
while not got and time.monotonic() < deadline:
    pub.publish(String(data="x"))
    rclpy.spin_once(node, timeout_sec=0.05)
print(json.dumps({"segments": sorted(p for p in os.listdir("/dev/shm")
                                      if "fastrtps" in p or "fastdds" in p),
                  "received": len(got)}), flush=True)
node.destroy_node()
rclpy.shutdown()
'''


@pytest.mark.dds
def test_a_node_under_localhost_makes_no_shared_memory() -> None:
    before = {p.name for p in Path('/dev/shm').iterdir()}
    env = {k: v for k, v in os.environ.items()
           if k not in (transport.RANGE, *transport.PROFILE_VARIABLES)}
    env[transport.RANGE] = 'LOCALHOST'
    done = subprocess.run([sys.executable, '-c', PROBE], env=env, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    seen = json.loads(done.stdout.splitlines()[-1])
    assert seen['received'] > 0, seen                 # it did talk over DDS
    assert set(seen['segments']) - before == set(), seen
