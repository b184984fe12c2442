"""The Fast DDS transport of every forklift_nav process: UDP on purpose, never shared memory.

A Python `publish` that waits inside Fast DDS (its send mutex, while a receive thread pairs a
newly discovered participant and opens its shared-memory port) holds the GIL, so every thread
of the node stands with it: the NAV200 and PLC sessions of `nav200_driver` and `plc_bridge`
miss their timing, and the checks stop the truck. With UDP only, nothing in a publish waits on
another process (docs/real_time.md gives the measurements).

`configure(environ)` picks the shipped profile (`config/fastdds/`) before rclpy starts, for the
discovery range the environment asks:

- `LOCALHOST`: rmw_fastrtps would add shared memory whatever the environment says
  (rmw_fastrtps_shared_cpp/src/participant.cpp, Jazzy), so rmw is told `SYSTEM_DEFAULT` and
  `udp_localhost.xml` keeps the participant on the loopback (unicast discovery to 127.0.0.1,
  as rmw's LOCALHOST does, without its shared memory);
- anything else (`SUBNET`, the default; `SYSTEM_DEFAULT`): `udp.xml`, UDP on every interface;
- `OFF`: nothing to choose.

A profile the user names (`FASTRTPS_DEFAULT_PROFILES_FILE`, or Fast DDS 3's
`FASTDDS_DEFAULT_PROFILES_FILE`) is theirs and is kept, range and all. No ROS import: the
tools set it for the processes they start, and the tests for their own nodes.
"""
from __future__ import annotations

from collections.abc import MutableMapping
from pathlib import Path

__all__ = ['PROFILE_VARIABLES', 'configure', 'profile_path']

RANGE = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
_SOURCE = Path(__file__).resolve().parents[2] / 'config' / 'fastdds'


def profile_path(name: str) -> Path:
    """A shipped profile: the source tree's `config/fastdds/`, else the colcon install's."""
    if (_SOURCE / name).exists():
        return _SOURCE / name
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory('forklift_nav')) / 'config' / 'fastdds' / name


def configure(environ: MutableMapping[str, str]) -> str:
    """Set the profile (and, for LOCALHOST, the range rmw sees); what was chosen, in words."""
    given = next((environ[v] for v in PROFILE_VARIABLES if environ.get(v)), None)
    if given is not None:      # the user's, or ours, set for this process's parent
        shipped = given in (str(profile_path(n)) for n in ('udp.xml', 'udp_localhost.xml'))
        return f'Fast DDS profile {given}' + ('' if shipped else " (the user's)")
    wanted = environ.get(RANGE, '').strip().upper()
    if wanted == 'OFF':
        return 'no discovery (ROS_AUTOMATIC_DISCOVERY_RANGE=OFF)'
    name = 'udp_localhost.xml' if wanted == 'LOCALHOST' else 'udp.xml'
    path = str(profile_path(name))
    for variable in PROFILE_VARIABLES:
        environ[variable] = path
    if wanted == 'LOCALHOST':
        environ[RANGE] = 'SYSTEM_DEFAULT'
    return f'Fast DDS over UDP ({path})'
