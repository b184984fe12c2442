"""`recover`: a bag whose recorder died, rebuilt from every complete message on disk.

It writes a `metadata.yaml` and, for MCAP, the index and footer; the storage file is replaced
only once the rebuilt one is complete. The old file is streamed into the new one, topic by
topic and message by message as they come: memory stays at about one MCAP record (a chunk) or
one database row, however long the recording.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
import functools
import os
from pathlib import Path
import shutil
import sqlite3
import struct
from typing import BinaryIO

from rosbags.interfaces import (
    Connection,
    Qos,
)
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.metadata import parse_qos
from rosbags.rosbag2.storage_mcap import decompress

from forklift_nav.bags.reader import (
    BagError,
    first_line,
    known_type,
    storage_files,
    STORAGES,
    SUFFIXES,
    TYPESTORE,
)

_U16, _U32, _U64 = struct.Struct('<H'), struct.Struct('<I'), struct.Struct('<Q')


@dataclass
class _Salvaged:
    """One topic found in a storage file, with what the writer needs to add it again."""

    key: int                     # the file's id of the topic (MCAP channel, sqlite row)
    name: str
    msgtype: str
    serialization_format: str
    offered: list[Qos]
    msgdef: str = ''
    rihs01: str = ''


Message = tuple[int, int, bytes]       # (topic key, timestamp [ns], data)
Found = _Salvaged | Message            # what a storage file gives, in file order


@dataclass
class Recovered:
    """What `recover` put back together."""

    path: Path
    storage: str
    messages: dict[str, int]     # topic -> messages
    skipped: list[str]           # topics whose type could not be written


def recover(path: Path | str) -> Recovered:
    """Rebuild a bag whose recorder died from every complete message on disk.

    It gets a new index and `metadata.yaml`; the storage file is replaced only once the
    rebuilt one is complete.
    """
    path = Path(path)
    if not path.is_dir():
        raise BagError(f'{path}: no such bag directory')
    if (path / 'metadata.yaml').exists():
        raise BagError(f'{path} has a metadata.yaml: it was closed, nothing to recover')
    files = storage_files(path)
    if len(files) != 1:
        raise BagError(f'{path}: expected one .mcap or .db3 file, found {len(files)}')
    source = files[0]
    storage = SUFFIXES[source.suffix]
    found = _read(source, _salvage_mcap if storage == 'mcap' else _salvage_sqlite)
    work = path.parent / f'.{path.name}.recovering'
    shutil.rmtree(work, ignore_errors=True)
    target = work / path.name
    counts: dict[str, int] = {}
    skipped: list[str] = []
    try:
        with Writer(target, version=9, storage_plugin=STORAGES[storage]) as writer:
            connections: dict[int, tuple[Connection, str]] = {}
            for item in found:
                if isinstance(item, _Salvaged):
                    connection = _add_salvaged(writer, item)
                    if connection is None:
                        skipped.append(item.name)
                    else:
                        connections[item.key] = (connection, item.name)
                        counts[item.name] = 0
                elif item[0] in connections:
                    connection, name = connections[item[0]]
                    writer.write(connection, item[1], item[2])
                    counts[name] += 1
    except BagError:             # the original could not be read; it stays untouched
        shutil.rmtree(work, ignore_errors=True)
        raise
    except Exception as exc:     # the original stays untouched
        shutil.rmtree(work, ignore_errors=True)
        raise BagError(f'cannot rebuild {path}: {first_line(exc)}') from None
    rebuilt = next(target.glob(f'*{source.suffix}'))
    for leftover in (source.with_name(source.name + '-wal'),
                     source.with_name(source.name + '-shm')):
        leftover.unlink(missing_ok=True)     # must not be applied to the rebuilt database
    os.replace(rebuilt, path / rebuilt.name)
    if rebuilt.name != source.name:
        source.unlink()
    os.replace(target / 'metadata.yaml', path / 'metadata.yaml')   # last: the bag is complete
    shutil.rmtree(work, ignore_errors=True)
    return Recovered(path, storage, counts, skipped)


def _read(source: Path, salvage: Callable[[Path], Iterator[Found]]) -> Iterator[Found]:
    """`salvage(source)`, with whatever a damaged file makes the parsers raise as `BagError`."""
    try:
        yield from salvage(source)
    except BagError:
        raise
    except Exception as exc:
        raise BagError(f'cannot read {source}: {first_line(exc)}') from None


def _add_salvaged(writer: Writer, topic: _Salvaged) -> Connection | None:
    add = functools.partial(writer.add_connection, topic.name, topic.msgtype,
                            serialization_format=topic.serialization_format,
                            offered_qos_profiles=topic.offered)
    if topic.msgdef and topic.rihs01:
        return add(msgdef=topic.msgdef, rihs01=topic.rihs01)
    if known_type(topic.msgtype):
        return add(typestore=TYPESTORE)
    return None


def _salvage_sqlite(db: Path) -> Iterator[Found]:
    """Topics, then messages in time order, of a .db3 as far as they were committed."""
    conn = sqlite3.connect(db)   # read-write, so that the WAL the writer left is applied
    try:
        columns = {row[1] for row in conn.execute('PRAGMA table_info(topics)')}
        if not columns:
            raise BagError(f'{db} is not a rosbag2 database (no topics table)')
        hashes = 'type_description_hash' in columns
        definitions: dict[str, tuple[str, str]] = {}
        if conn.execute("SELECT name FROM sqlite_master WHERE name='message_definitions'"
                        ).fetchone():
            definitions = {row[0]: (row[1], row[2]) for row in conn.execute(
                'SELECT topic_type, encoded_message_definition, type_description_hash '
                'FROM message_definitions')}
        query = ('SELECT id, name, type, serialization_format, offered_qos_profiles'
                 + (', type_description_hash' if hashes else '') + ' FROM topics')
        for row in conn.execute(query).fetchall():
            msgdef, rihs01 = definitions.get(row[2], ('', ''))
            yield _Salvaged(row[0], row[1], row[2], row[3], parse_qos(row[4] or ''), msgdef,
                            (row[5] if hashes else '') or rihs01)
        # The cursor hands over one row at a time.
        yield from conn.execute(
            'SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id')
    finally:
        conn.close()


MCAP_MAGIC = b'\x89MCAP0\r\n'


def _records(data: memoryview, pos: int, end: int) -> Iterator[tuple[int, memoryview]]:
    """(opcode, body) of the MCAP records in data[pos:end], up to the first incomplete one."""
    while pos + 9 <= end:
        op = data[pos]
        (length,) = _U64.unpack_from(data, pos + 1)
        if op == 0 or pos + 9 + length > end:
            return                 # cut off by the kill (or zero-filled by the file system)
        yield op, data[pos + 9:pos + 9 + length]
        pos += 9 + length


def _file_records(f: BinaryIO, end: int) -> Iterator[tuple[int, memoryview]]:
    """(opcode, body) of the MCAP records of an open file after its magic, read one by one."""
    pos = f.tell()
    while pos + 9 <= end:
        header = f.read(9)
        (length,) = _U64.unpack_from(header, 1)
        if header[0] == 0 or pos + 9 + length > end:
            return                 # cut off by the kill (or zero-filled by the file system)
        body = f.read(length)
        if len(body) != length:
            return
        yield header[0], memoryview(body)
        pos += 9 + length


class _Cursor:
    """Reads the MCAP primitive types from a record body."""

    def __init__(self, body: memoryview) -> None:
        self.body, self.pos = body, 0

    def take(self, unpacker: struct.Struct) -> int:
        value: int = unpacker.unpack_from(self.body, self.pos)[0]   # _U16, _U32 or _U64
        self.pos += unpacker.size
        return value

    def raw(self, size: int) -> bytes:
        value = bytes(self.body[self.pos:self.pos + size])
        if len(value) != size:
            raise struct.error('record ends early')
        self.pos += size
        return value

    def string(self) -> str:
        return self.raw(self.take(_U32)).decode()

    def string_map(self) -> dict[str, str]:
        end = self.take(_U32) + self.pos
        items = {}
        while self.pos < end:
            key = self.string()
            items[key] = self.string()
        return items


def _salvage_mcap(path: Path) -> Iterator[Found]:
    """Topics and messages of an MCAP file in file order, as far as its records are complete."""
    schemas: dict[int, tuple[str, str]] = {}
    with path.open('rb') as f:
        if f.read(8) != MCAP_MAGIC:
            raise BagError(f'{path} is not an MCAP file')
        for op, body in _file_records(f, os.fstat(f.fileno()).st_size):
            found, more = _decode(op, body, schemas)
            yield from found
            if not more:
                return


def _decode(op: int, body: memoryview,
            schemas: dict[int, tuple[str, str]]) -> tuple[list[Found], bool]:
    """What one record holds (a chunk: the records inside), and whether the file goes on.

    False where it stops making sense: a footer, a record cut off or garbled.
    """
    cursor = _Cursor(body)
    try:
        if op == 0x03:      # schema
            schema_id = cursor.take(_U16)
            name, _encoding = cursor.string(), cursor.string()
            schemas[schema_id] = (name, cursor.raw(cursor.take(_U32)).decode())
        elif op == 0x04:    # channel
            channel_id, schema_id = cursor.take(_U16), cursor.take(_U16)
            topic, encoding, meta = cursor.string(), cursor.string(), cursor.string_map()
            if schema_id in schemas:
                msgtype, msgdef = schemas[schema_id]
                return [_Salvaged(channel_id, topic, msgtype, encoding,
                                  parse_qos(meta.get('offered_qos_profiles', '')), msgdef,
                                  meta.get('topic_type_hash', ''))], True
        elif op == 0x05:    # message
            channel_id, _sequence = cursor.take(_U16), cursor.take(_U32)
            log_time = cursor.take(_U64)
            return [(channel_id, log_time, bytes(body[22:]))], True
        elif op == 0x06:    # chunk: the records inside, if it decompresses whole
            cursor.take(_U64), cursor.take(_U64)
            size, crc = cursor.take(_U64), cursor.take(_U32)
            compression = cursor.string()
            try:
                inner = decompress(cursor.raw(cursor.take(_U64)), compression, size, crc)
            except Exception:   # a chunk cut off mid-write
                return [], False
            view, found = memoryview(inner), []
            for inner_op, inner_body in _records(view, 0, len(view)):
                more_found, more = _decode(inner_op, inner_body, schemas)
                found += more_found
                if not more:
                    return found, False
            return found, True
    except (struct.error, UnicodeDecodeError):
        return [], False
    return [], op != 0x02     # footer: the end
