"""The truck's node graph as data: its nodes in start order, and the simulator's ports; no ROS.

The launch file (launch/forklift.launch.py) and `bringup` (`tools.truck_graph.Graph`) both
start what `graph` lists, so that the two start the same graph with the same ports.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import os
from typing import Any

SIM_DIR = '/tmp/forklift_nav'       # the simulator's pty links, one folder per namespace
SIMULATOR = 'plant_simulator'
# The nodes of every graph, simulated or real, in the order they start (after the simulator).
GRAPH_NODES = ('nav200_driver', 'plc_bridge', 'configuration_controller', 'forklift_visualizer')


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph: its executable (also its name) and its values beside the file."""

    executable: str
    overrides: dict[str, Any]


def sim_ports(namespace: str) -> dict[str, str]:
    """The simulator's NAV200 and PLC links for a namespace."""
    folder = os.path.join(SIM_DIR, namespace.strip('/') or 'default')
    return {'nav200': os.path.join(folder, 'nav200'), 'plc': os.path.join(folder, 'plc')}


def graph(sim: bool, namespace: str, common: Mapping[str, Any] | None = None) -> list[NodeSpec]:
    """The nodes in start order, each with `common` and, simulated, the simulator's ports.

    Without the simulator the driver and the bridge open the ports of the params file.
    """
    ports = sim_ports(namespace)
    port = {'nav200_driver': ports['nav200'], 'plc_bridge': ports['plc']}
    given = dict(common or {})
    nodes = [NodeSpec(SIMULATOR, {**given, 'nav200_link': ports['nav200'],
                                  'plc_link': ports['plc']})] if sim else []
    return nodes + [NodeSpec(node, {**given, **({'port': port[node]} if sim and node in port
                                                 else {})}) for node in GRAPH_NODES]
