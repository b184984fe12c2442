"""Fault drills for `bringup --drill FILE.yaml`: the file's schema, read and checked (no ROS).

A drill file is a mapping with one key, `faults`, a list of faults; `at` is in seconds after
the goal is sent, and a fault without `duration` (or a kill without `restart_after`) lasts to
the end of the run::

    faults:
      - {kind: pose_freeze, at: 4.0, duration: 2.0}     # the NAV200 repeats its last fix
      - {kind: pose_offset, at: 4.0, dx: 1.0, dy: 0.0, dtheta: 0.0}   # to the end
      - {kind: pose_offset, at: 4.0, dx: 0.5, dy: 0.0, dtheta: 0.0, ramp: 2.0}  # grown in
      - {kind: pose_offset, at: standing, dx: 0.0, dy: 0.06, dtheta: 0.0}  # see below
      - {kind: pose_rate, at: 4.0, hz: 25.0, duration: 3.0}           # nav200_driver's rate
      - {kind: nav200_unplug, at: 4.0, duration: 2.0}
      - {kind: plc_unplug, at: 4.0, duration: 2.0}
      - {kind: kill, node: plc_bridge, at: 4.0, restart_after: 2.0}  # SIGKILL, then again
      - {kind: pause, node: configuration_controller, at: 4.0, duration: 2.0}  # SIGSTOP/CONT
      - {kind: join, at: 4.0, duration: 10.0, period: 2.0}   # a stranger joins and leaves
      - {kind: cpu_load, at: 4.0, duration: 5.0, processes: 2}   # busy loops on the cores

`at: standing` (a pose offset only) is the first time the controller stands in its final
approach (its status says `holding` or `settling`); such a fault must be the only one on its
switch. `load_drill` refuses a bad file with a `DrillError` whose message is one line naming
the file, the fault and the field. The ranges come from the parameters the drill sets (the driver's
`rate`, the simulator's `drill.pose_offset_*`), so a drill never asks a node for a value it
would refuse. Two faults that work the same switch (the same cable, parameter or node) must not
overlap in time: undoing one would undo the other.
"""
from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass
import math
from pathlib import Path
from typing import Any

import yaml

from forklift_nav.nav200.parameters import NAV200_DRIVER
from forklift_nav.params.schema import Param
from forklift_nav.sim.parameters import PLANT_SIMULATOR

# kind: (required fields, optional fields), besides `kind` and `at`.
KINDS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    'pose_freeze': ((), ('duration',)),
    'pose_offset': (('dx', 'dy', 'dtheta'), ('duration', 'ramp')),
    'pose_rate': (('hz',), ('duration',)),
    'nav200_unplug': ((), ('duration',)),
    'plc_unplug': ((), ('duration',)),
    'kill': (('node',), ('restart_after',)),
    'pause': (('node',), ('duration',)),
    'join': (('duration',), ('period',)),         # loads, not faults: they end, and the
    'cpu_load': (('duration',), ('processes',)),  # truck must reach its goal after them
}
# The fields that are not parameters' values, and their ranges: a join every 0.5-10 s, and
# 1-16 busy processes (a 2-core machine is full with 2).
_SPANS = {'period': (0.5, 10.0, 's'), 'processes': (1.0, 16.0, '')}
# The parameter whose range bounds a field.
_RANGES: dict[str, Param] = {
    'hz': NAV200_DRIVER['rate'],
    'dx': PLANT_SIMULATOR['drill.pose_offset_x'],
    'dy': PLANT_SIMULATOR['drill.pose_offset_y'],
    'dtheta': PLANT_SIMULATOR['drill.pose_offset_theta'],
    'ramp': PLANT_SIMULATOR['drill.pose_offset_ramp'],
}
STANDING = 'standing'          # `at`: when the controller first stands in its final approach
STANDS = ('holding', 'settling')   # the controller's modes that are such a stand
SIMULATOR = 'plant_simulator'  # the truck itself: never killed or paused


class DrillError(ValueError):
    """A drill file that cannot run; the message is one line."""


@dataclass(frozen=True)
class DrillFault:
    """One fault of a drill; times in s after the goal, offsets in m and rad."""

    kind: str
    at: float                          # 0 for a fault `at: standing`: it may come at once
    duration: float | None = None      # None: to the end of the run
    standing: bool = False             # at the first stand of the final approach
    node: str = ''                     # kill, pause
    dx: float = 0.0                    # pose_offset, map frame
    dy: float = 0.0
    dtheta: float = 0.0
    ramp: float = 0.0                  # pose_offset: grown in over this long [s]
    hz: float = 0.0                    # pose_rate
    period: float = 2.0                # join: s between two joins
    processes: int = 2                 # cpu_load: busy processes
    restart_after: float | None = None  # kill; None: never restarted

    @property
    def span(self) -> float | None:
        """How long it lasts [s]; None if to the end of the run."""
        return self.restart_after if self.kind == 'kill' else self.duration

    @property
    def end(self) -> float | None:
        """When it is undone (s after the goal); None to the end, or for an onset `standing`."""
        return None if self.span is None or self.standing else self.at + self.span

    @property
    def persistent(self) -> bool:
        """It lasts to the end of the run."""
        return self.span is None

    @property
    def label(self) -> str:
        """A short name for tables: the kind, and the node of a kill or pause."""
        return f'{self.kind} {self.node}' if self.node else self.kind

    @property
    def switch(self) -> str:
        """What it works on; two faults on one switch must not overlap."""
        return self.node or {'pose_freeze': 'the frozen pose', 'pose_offset': 'the pose offset',
                             'pose_rate': "the driver's rate", 'nav200_unplug': 'the NAV200 cable',
                             'plc_unplug': 'the PLC cable', 'join': 'the graph',
                             'cpu_load': 'the CPU'}[self.kind]


@dataclass(frozen=True)
class Drill:
    """The faults of one run, in order of onset."""

    faults: tuple[DrillFault, ...]

    @property
    def persistent(self) -> bool:
        """Some fault lasts to the end: the run must end stopped, never `reached`."""
        return any(f.persistent for f in self.faults)

    @property
    def last_onset(self) -> float:
        """The latest `at`."""
        return max(f.at for f in self.faults)


def load_drill(path: Path, nodes: Collection[str]) -> Drill:
    """Read and check a drill file; `nodes` are those a kill or pause may name."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise DrillError(f'cannot read drill file {path}: {exc.strerror}') from None
    return parse_drill(text, nodes, str(path))


def parse_drill(text: str, nodes: Collection[str], source: str = 'drill') -> Drill:
    """A drill from YAML text; a `DrillError` (one line) names what is wrong."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' (line {mark.line + 1})' if mark is not None else ''
        raise DrillError(f'{source}: not YAML{where}') from None
    if not isinstance(data, Mapping) or set(data) != {'faults'}:
        raise DrillError(f'{source}: must be a mapping with one key, faults (a list)')
    items = data['faults']
    if not isinstance(items, list) or not items:
        raise DrillError(f'{source}: faults must be a non-empty list')
    faults = [_fault(item, nodes, f'{source}: fault {i + 1}') for i, item in enumerate(items)]
    _check_overlaps(faults, source)
    return Drill(tuple(sorted(faults, key=lambda f: f.at)))


def _fault(item: Any, nodes: Collection[str], where: str) -> DrillFault:
    if not isinstance(item, Mapping):
        raise DrillError(f'{where}: must be a mapping with kind, at, ...')
    kind = item.get('kind')
    if kind not in KINDS:
        raise DrillError(f'{where}: kind must be one of {", ".join(KINDS)}, not {kind!r}')
    where = f'{where} ({kind})'
    required, optional = KINDS[kind]
    allowed = {'kind', 'at', *required, *optional}
    unknown = sorted(str(k) for k in item if k not in allowed)
    if unknown:
        raise DrillError(f'{where}: unknown field {unknown[0]}; it takes '
                         f'{", ".join(sorted(allowed - {"kind"}))}')
    missing = [k for k in ('at', *required) if k not in item]
    if missing:
        raise DrillError(f'{where}: missing field {missing[0]}')
    values: dict[str, Any] = {'kind': kind}
    for name, value in item.items():
        if name == 'node':
            values[name] = _node(value, nodes, where)
        elif name == 'at' and value == STANDING:
            if kind != 'pose_offset':
                raise DrillError(f'{where}: at: {STANDING} is for a pose_offset only')
            values.update(at=0.0, standing=True)
        elif name != 'kind':
            values[name] = _number(name, value, where)
    return DrillFault(**values)


def _number(name: str, value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise DrillError(f'{where}: {name} must be a number, not {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise DrillError(f'{where}: {name} must be finite, not {value}')
    if name in ('at', 'restart_after') and value < 0.0:
        raise DrillError(f'{where}: {name} must be >= 0 s, not {value:g}')
    if name == 'duration' and value <= 0.0:
        raise DrillError(f'{where}: duration must be > 0 s, not {value:g}')
    if name in _SPANS:
        low, high, unit = _SPANS[name]
        if not low <= value <= high or (name == 'processes' and value != int(value)):
            kind = 'a whole number' if name == 'processes' else 'a number'
            raise DrillError(f'{where}: {name} must be {kind} in [{low:g}, {high:g}]'
                             f'{" " + unit if unit else ""}, not {value:g}')
        return int(value) if name == 'processes' else value
    param = _RANGES.get(name)
    if param is not None and not param.low <= value <= param.high:
        unit = f' {param.unit}' if param.unit else ''
        raise DrillError(f'{where}: {name} = {value:g} is outside [{param.low:g}, '
                         f'{param.high:g}]{unit}, the range of {param.name}')
    return value


def _node(value: Any, nodes: Collection[str], where: str) -> str:
    if value == SIMULATOR:
        raise DrillError(f'{where}: {SIMULATOR} is the truck, not a node to stop')
    if not isinstance(value, str) or value not in nodes:
        raise DrillError(f'{where}: node must be one of the graph\'s {", ".join(nodes)}, '
                         f'not {value!r}')
    return value


def _check_overlaps(faults: list[DrillFault], source: str) -> None:
    for i, a in enumerate(faults):
        for j in range(i):
            b = faults[j]
            if a.switch != b.switch:
                continue
            a_end, b_end = (math.inf if f.end is None else f.end for f in (a, b))
            if a.standing or b.standing or (a.at < b_end and b.at < a_end):
                raise DrillError(f'{source}: fault {i + 1} ({a.label}) overlaps fault {j + 1} '
                                 f'({b.label}) on {a.switch}')
