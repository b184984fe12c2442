"""The house rules of the package's layout (README "Layout"), checked on the source, no DDS.

Every import counts, function-level ones included: a room imports only from itself and the
rooms below it, only `ros`, `tools` and `nodes` import ROS, and no modules import each other
in a cycle. The checker is tested on made-up modules too, so a rule cannot pass by accident.
"""
from __future__ import annotations

import ast
from collections.abc import Collection, Iterator, Mapping
import functools
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / 'forklift_nav'
# From the bottom up; a module may import its own room and the rooms before it.
ROOMS = ('params', 'core', 'sim', 'ports', 'nav200', 'plc', 'bags', 'ros', 'tools', 'nodes')
ROS_ROOMS = frozenset({'ros', 'tools', 'nodes'})
TOP = len(ROOMS)                 # forklift_nav/*.py: the documented `python -m` commands
ROS_PACKAGES = ('rclpy', 'rosidl', 'rmw', 'launch', 'tf2', 'rosgraph_msgs', 'std_srvs',
                'rcl_interfaces', 'builtin_interfaces')
MAX_LINES = 450


def is_ros(module: str) -> bool:
    """Whether an imported module is ROS: rclpy, a message or service package, launch, tf2."""
    top = module.split('.')[0]
    return (top.startswith(ROS_PACKAGES) or top.endswith(('_msgs', '_srvs', '_interfaces')))


def module_name(path: Path, root: Path = PACKAGE) -> str:
    """`forklift_nav.core.controller` for forklift_nav/core/controller.py."""
    parts = path.relative_to(root.parent).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def imports(source: str, modules: Collection[str] = ()) -> Iterator[str]:
    """Every module a source imports, at any depth.

    `from a import b` is `a.b` where that is one of `modules`, else `a`.
    """
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            for alias in node.names:
                sub = f'{node.module}.{alias.name}'
                yield sub if sub in modules else node.module


def room(module: str) -> int:
    """The rank of a package module's room (TOP for the top-level modules)."""
    parts = module.split('.')
    return ROOMS.index(parts[1]) if len(parts) > 1 and parts[1] in ROOMS else TOP


def violations(sources: Mapping[str, str]) -> list[str]:
    """What breaks the rules, for {module name: source}."""
    found = []
    graph: dict[str, set[str]] = {}
    for module, source in sources.items():
        rank = room(module)
        graph[module] = set()
        for target in set(imports(source, sources)):
            if is_ros(target) and (rank == TOP or ROOMS[rank] not in ROS_ROOMS):
                found.append(f'{module} imports ROS ({target}) outside {sorted(ROS_ROOMS)}')
            if target in sources and target != module:
                graph[module].add(target)
                if room(target) > rank:
                    found.append(f'{module} imports {target} from a room above its own')
    found += [f'import cycle: {" -> ".join(cycle)}' for cycle in cycles(graph)]
    return found


def cycles(graph: Mapping[str, set[str]]) -> list[list[str]]:
    """One cycle per strongly connected group of modules that import each other."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(node: str) -> None:             # Tarjan's algorithm
        index[node] = low[node] = len(index)
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            group = []
            while True:
                member = stack.pop()
                group.append(member)
                if member == node:
                    break
            if len(group) > 1:
                found.append([*sorted(group), sorted(group)[0]])

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def package_sources() -> dict[str, str]:
    """{module name: source} of every module of the package (a fresh dict each call)."""
    return dict(_read_package())


@functools.cache
def _read_package() -> dict[str, str]:
    return {module_name(path): path.read_text() for path in sorted(PACKAGE.rglob('*.py'))}


def test_the_package_keeps_its_layers() -> None:
    assert violations(package_sources()) == []


def test_every_module_lives_in_a_room_at_most_two_levels_deep() -> None:
    for path in PACKAGE.rglob('*.py'):
        parts = path.relative_to(PACKAGE).parts
        assert len(parts) <= 2, path
        assert len(parts) == 1 or parts[0] in ROOMS, f'{path}: not in a room of ROOMS'


def test_no_module_is_over_the_line_limit() -> None:
    long = {module_name(p): n for p in PACKAGE.rglob('*.py')
            if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert long == {}


def test_no_two_classes_share_a_name() -> None:
    seen: dict[str, str] = {}
    clashes = []
    for module, source in package_sources().items():
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, ast.ClassDef):
                if node.name in seen:
                    clashes.append(f'{node.name} in {seen[node.name]} and {module}')
                seen.setdefault(node.name, module)
    assert clashes == []


def test_docstrings_point_inside_the_repository() -> None:
    outside = [module for module, source in package_sources().items()
               if 'shared/' in source or '/work/' in source]
    assert outside == []


# --- the checker itself ------------------------------------------------------------------

@pytest.mark.parametrize('source', [
    'import rclpy\n',
    'def f():\n    from geometry_msgs.msg import PoseStamped\n',
    'from std_srvs.srv import Trigger\n',
])
def test_a_ros_import_in_the_core_is_caught(source: str) -> None:
    sources = package_sources()
    sources['forklift_nav.core.controller'] += source
    assert any('imports ROS' in v for v in violations(sources))


def test_a_ros_import_in_a_node_is_allowed() -> None:
    assert violations({'forklift_nav.nodes.x': 'import rclpy\nimport sensor_msgs.msg\n'}) == []


def test_an_import_from_a_room_above_is_caught() -> None:
    sources = {'forklift_nav.core.controller': 'from forklift_nav.sim.plant import Truck\n',
               'forklift_nav.sim.plant': ''}
    assert violations(sources) == ['forklift_nav.core.controller imports '
                                   'forklift_nav.sim.plant from a room above its own']


def test_an_import_cycle_is_caught_even_inside_a_function() -> None:
    sources = {'forklift_nav.sim.a': 'from forklift_nav.sim import b\n',
               'forklift_nav.sim.b': 'def f():\n    import forklift_nav.sim.a\n'}
    assert violations(sources) == ['import cycle: forklift_nav.sim.a -> forklift_nav.sim.b '
                                   '-> forklift_nav.sim.a']
