"""Read the package's ROS 2 params file without ROS, for the core and the tools.

`config/forklift_nav.yaml` holds every node's parameters; the scenario runner and the tests
use the same values the nodes get, through `node_params`.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

DEFAULT_PARAMS_FILE = Path(__file__).resolve().parents[2] / 'config' / 'forklift_nav.yaml'


def _installed_params_file() -> Path:
    """The params file of a colcon install (share/forklift_nav/config), if there is one."""
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory('forklift_nav')) / 'config' / 'forklift_nav.yaml'
    except Exception:
        return DEFAULT_PARAMS_FILE


def default_params_file() -> Path:
    """The shipped params file: the source tree's, else the installed one."""
    return DEFAULT_PARAMS_FILE if DEFAULT_PARAMS_FILE.exists() else _installed_params_file()


def _flatten(tree: dict[str, Any], prefix: str = '') -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(_flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def node_params(node_name: str, path: Path | str | None = None,
                namespace: str = '') -> dict[str, Any]:
    """The flat (dotted) parameters a node gets from a params file, as rcl gives them to it.

    Sections apply in this order, the later winning: `/**`, `/**/<node>`, then the node's fully
    qualified name (`/<ns>/<node>`, also written as `/<ns>: {<node>: ...}`, or a bare `<node>`
    in the root namespace).
    """
    data = yaml.safe_load(Path(path or default_params_file()).read_text()) or {}
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    sections = [data.get('/**', {}), data.get(f'/**/{node_name}', {})]
    if ns:
        sections += [data.get(ns, {}).get(node_name, {}), data.get(ns.lstrip('/'), {}).get(
            node_name, {}), data.get(f'{ns}/{node_name}', {})]
    else:
        sections += [data.get(node_name, {}), data.get(f'/{node_name}', {})]
    params: dict[str, Any] = {}
    for body in sections:
        params.update(_flatten((body or {}).get('ros__parameters', {})))
    return params
