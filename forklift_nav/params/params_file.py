"""Read the package's ROS 2 params file without ROS, for the core and the tools.

`config/forklift_nav.yaml` holds every node's parameters; the scenario runner and the tests
use the same values the nodes get, through `node_params`. A file that cannot be read, is not
YAML or is not shaped like a params file is a `ParamsFileError` naming the file and why.
"""
from __future__ import annotations

from pathlib import Path
import re
from typing import Any

import yaml

DEFAULT_PARAMS_FILE = Path(__file__).resolve().parents[2] / 'config' / 'forklift_nav.yaml'


class ParamsFileError(ValueError):
    """A params file that is missing, unreadable, not YAML or not a params file."""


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


def read_params_file(path: Path | str) -> dict[str, Any]:
    """The sections of a params file (an empty file has none), or `ParamsFileError`."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ParamsFileError(f'params file {path}: no such file') from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ParamsFileError(f'params file {path}: cannot read it: '
                              f'{getattr(exc, "strerror", None) or exc}') from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}' if mark is not None else ''
        raise ParamsFileError(f'params file {path}: not YAML{where}: '
                              f'{getattr(exc, "problem", None) or exc}') from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ParamsFileError(f'params file {path}: expected node sections such as '
                              f"'/**:', not a {type(data).__name__}")
    for key, body in data.items():
        _check_section(path, str(key), body)
    return data


def _check_section(path: Path, key: str, body: Any) -> None:
    """A node section (`ros__parameters: {...}`) or a namespace of node sections."""
    if body is None:
        return
    if not isinstance(body, dict):
        raise ParamsFileError(f'params file {path}: section {key!r} must be a mapping, '
                              f'not a {type(body).__name__}')
    for name, inner in body.items():
        if name == 'ros__parameters':
            if inner is not None and not isinstance(inner, dict):
                raise ParamsFileError(f'params file {path}: {key}: ros__parameters must be '
                                      f'a mapping of parameters, not a {type(inner).__name__}')
        else:
            _check_section(path, f'{key}/{name}', inner)


def _sections(tree: dict[str, Any], prefix: str = '') -> list[tuple[str, dict[str, Any]]]:
    """(node key, parameters) in file order.

    `ns: {node: {ros__parameters: ...}}` is the key `ns/node`, as rcl_yaml_param_parser joins it.
    """
    found: list[tuple[str, dict[str, Any]]] = []
    for key, body in tree.items():
        name = f'{prefix}{key}'
        for inner_key, inner in (body or {}).items():
            if inner_key == 'ros__parameters':
                found.append((name, inner or {}))
            else:
                found += _sections({inner_key: inner}, name + '/')
    return found


def matches(key: str, fqn: str) -> bool:
    """Whether a params-file node key applies to the node `fqn`, by rclpy's rule.

    rclpy (node.cpp, _populate_node_parameters_from_rcl_params) puts a leading `/` on the key,
    turns `/*` into one name token and `/**` into any number of them, and matches the whole
    fully qualified name.
    """
    key = key if key.startswith('/') else '/' + key
    return re.fullmatch(key.replace('/*', r'(/\w+)'), fqn) is not None


def node_params(node_name: str, path: Path | str | None = None,
                namespace: str = '') -> dict[str, Any]:
    """The flat (dotted) parameters a node gets from a params file, as rclpy gives them to it.

    Every section whose key matches the node's fully qualified name applies, in the order the
    keys first appear in the file, a later one winning (rcl keeps one entry per key, in order
    of appearance; rclpy applies them in that order). In the shipped file `/**` comes first,
    then `/**/<node>`; a section keyed by the fully qualified name (`/<ns>/<node>`, or a bare
    `<node>` in the root namespace) that comes after them wins over both.
    """
    data = read_params_file(path or default_params_file())
    ns = namespace.strip('/')
    fqn = f'/{ns}/{node_name}' if ns else f'/{node_name}'
    params: dict[str, Any] = {}
    for key, body in _sections(data):
        if matches(key, fqn):
            params.update(_flatten(body))
    return params
