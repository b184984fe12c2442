"""Reading rosbag2 bags with one-line `BagError`s, and the Jazzy type store the bag tools share.

`open_bag` and `read_messages` turn the storage libraries' many exceptions for missing,
unclosed and damaged bags into a `BagError` with one line for the user.
"""
from __future__ import annotations

from collections.abc import Iterator, Sequence
import importlib
from pathlib import Path
from typing import TypeVar

from rosbags.interfaces import (
    Connection,
)
from rosbags.rosbag2 import Reader, StoragePlugin
from rosbags.typesys import get_typestore, Stores

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)   # Stores.LATEST would be Kilted
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
SUFFIXES = {'.mcap': 'mcap', '.db3': 'sqlite3'}

_Message = TypeVar('_Message')


class BagError(Exception):
    """A bag that cannot be used, with a message for the user (one line)."""


def known_type(msgtype: str) -> bool:
    """Whether the Jazzy type store (and so the bag writer) knows `msgtype`."""
    return msgtype in TYPESTORE.fielddefs


def deserialize(data: bytes, msgtype: str, cls: type[_Message]) -> _Message:
    """`data` (CDR) as a `msgtype` of the type store, whose class for it is `cls`."""
    msg = TYPESTORE.deserialize_cdr(data, msgtype)
    if not isinstance(msg, cls):
        raise TypeError(f'{msgtype} deserialized as {type(msg).__name__}, not {cls.__name__}')
    return msg


def message_class(msgtype: str) -> type:
    """The rclpy message class of 'pkg/msg/Name'.

    rosidl_runtime_py is not in the wheels; this is the only place of `bags` that imports
    ROS, on demand.
    """
    try:
        package, kind, name = msgtype.split('/')
        cls: type = getattr(importlib.import_module(f'{package}.{kind}'), name)
        return cls
    except (ValueError, ImportError, AttributeError):
        raise BagError(f'message type {msgtype} is not installed') from None


# --- QoS ---------------------------------------------------------------------------------


def storage_files(path: Path) -> list[Path]:
    """The .mcap and .db3 files of a bag directory."""
    return sorted(p for p in path.iterdir() if p.suffix in SUFFIXES)


def open_bag(path: Path | str) -> Reader:
    """An open rosbags `Reader` of a bag directory (or one storage file), or a `BagError`."""
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    if path.is_dir() and not (path / 'metadata.yaml').exists():
        if storage_files(path):
            raise BagError(f'{path} has no metadata.yaml: its recorder did not close it '
                           f'(killed?); rebuild it with `bag_record --recover {path}`')
        raise BagError(f'{path} is not a rosbag2 bag (no metadata.yaml)')
    try:
        reader = Reader(path)
        reader.open()
    except Exception as exc:   # the storage libraries raise many kinds on a damaged file
        raise BagError(f'cannot read bag {path}: {first_line(exc)}') from None
    return reader


def first_line(exc: BaseException) -> str:
    """The first line of an exception's message, for a one-line error."""
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def read_messages(reader: Reader, connections: Sequence[Connection],
                  start: int | None = None) -> Iterator[tuple[Connection, int, bytes]]:
    """`reader.messages(...)` in time order, with damage found while reading as `BagError`."""
    try:
        yield from reader.messages(connections=connections, start=start)
    except Exception as exc:   # a damaged chunk shows only when it is read
        raise BagError(f'damaged bag {reader.path}: {first_line(exc)}') from None


def find_topic(reader: Reader, name: str, msgtype: str | None = None) -> Connection | None:
    """The connection of topic `name`; a `BagError` if it has another type than `msgtype`."""
    for conn in reader.connections:
        if conn.topic == name:
            if msgtype is not None and conn.msgtype != msgtype:
                raise BagError(f'{reader.path}: topic {name} has type {conn.msgtype}, '
                               f'not {msgtype}')
            return conn
    return None
