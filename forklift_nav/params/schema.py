"""One declarative parameter schema per node, the single source of its parameters.

A `Schema` lists a node's `Param`s: name, default (whose type is the parameter's type), unit,
range or choices, description and whether it is read-only at run time. From it come
(`forklift_nav.ros.parameters`) the ROS parameter declarations with their descriptors, the
values the plain-Python tools (scenario runner, replay, emulators) use, the check of the
shipped params file (`config/forklift_nav.yaml`) and the parameter tables of the docs
(`forklift_nav/tools/param_docs.py`). No ROS here.
"""
from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
import math
from pathlib import Path
from typing import Any

from forklift_nav.params.params_file import node_params

Value = bool | int | float | str


class ParamError(ValueError):
    """A parameter value the schema refuses; the message names the parameter and the value."""


@dataclass(frozen=True)
class Param:
    """One parameter: its type is the type of `default`."""

    name: str
    default: Value
    description: str
    unit: str = ''                       # SI unit as written in the docs, '' if none
    low: float | None = None             # inclusive bounds of a number
    high: float | None = None
    choices: tuple[str, ...] = ()        # the allowed values of a string
    read_only: bool = False              # set only at start (params file), never at run time

    def __post_init__(self) -> None:
        self.check(self.default)

    @property
    def kind(self) -> type[Value]:
        """bool, int, float or str."""
        return type(self.default)

    def check(self, value: Any) -> Value:
        """`value` if the parameter takes it (an int passes for a float), else `ParamError`."""
        kind = self.kind
        if kind is float and type(value) is int:
            value = float(value)
        if type(value) is not kind:
            raise ParamError(f'parameter {self.name} must be a {kind.__name__}, '
                             f'not {value!r}')
        if isinstance(value, float) and not math.isfinite(value):     # kind is float
            raise ParamError(f'parameter {self.name} must be finite, not {value}')
        if not isinstance(value, str) and ((self.low is not None and value < self.low)
                                           or (self.high is not None and value > self.high)):
            raise ParamError(f'parameter {self.name} = {value} is outside '
                             f'{self.constraint()}{self._unit()}')
        if self.choices and value not in self.choices:
            raise ParamError(f'parameter {self.name} must be one of '
                             f'{", ".join(self.choices)}, not {value!r}')
        return value

    def _unit(self) -> str:
        return f' {self.unit}' if self.unit else ''

    def constraint(self) -> str:
        """The range or the choices, as the docs and the ROS descriptor show them."""
        if self.choices:
            return 'one of ' + ', '.join(self.choices)
        low = '-inf' if self.low is None else f'{self.low:g}'
        high = 'inf' if self.high is None else f'{self.high:g}'
        return '' if self.low is None and self.high is None else f'[{low}, {high}]'


class Schema:
    """The parameters of one node, in declaration order."""

    def __init__(self, node: str, params: Iterable[Param]) -> None:
        self.node = node
        self.params: dict[str, Param] = {}
        for param in params:
            if param.name in self.params:
                raise ValueError(f'{node}: parameter {param.name} declared twice')
            self.params[param.name] = param

    def __iter__(self) -> Iterator[Param]:
        return iter(self.params.values())

    def __contains__(self, name: object) -> bool:
        return name in self.params

    def __getitem__(self, name: str) -> Param:
        return self.params[name]

    def defaults(self) -> dict[str, Value]:
        """Every parameter at its default."""
        return {p.name: p.default for p in self}

    def check(self, values: Mapping[str, Any]) -> dict[str, Value]:
        """The values checked one by one; an unknown name is a `ParamError`."""
        unknown = sorted(set(values) - set(self.params))
        if unknown:
            raise ParamError(f'{self.node} has no parameter {unknown[0]!r}')
        return {name: self.params[name].check(value) for name, value in values.items()}

    def resolve(self, params_file: Path | str | None = None, namespace: str = '',
                overrides: Mapping[str, Any] | None = None) -> dict[str, Value]:
        """What the node starts with: the defaults, then a params file, then `overrides`.

        The file's sections apply as rcl applies them (`params.params_file.node_params`);
        names the node does not declare are ignored there, as rcl ignores them. Without a
        file the shipped one is read, so that the plain-Python tools see what the nodes see.
        """
        values = self.defaults()
        from_file = node_params(self.node, params_file, namespace)
        values.update(self.check({k: v for k, v in from_file.items() if k in self}))
        values.update(self.check(dict(overrides or {})))
        return values

    def markdown_table(self) -> str:
        """The parameter table of the docs."""
        rows = ['| parameter | default | unit | range | read-only | meaning |',
                '|---|---|---|---|---|---|']
        for p in self:
            default = str(p.default).lower() if p.kind is bool else p.default
            rows.append(f'| `{p.name}` | {default} | {p.unit} | {p.constraint()} | '
                        f'{"yes" if p.read_only else ""} | {p.description} |')
        return '\n'.join(rows)
