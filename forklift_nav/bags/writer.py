"""`BagWriter`: a rosbag2 bag (metadata version 9, MCAP or sqlite3) written from its own thread.

Callers only queue, so a subscription callback never waits on the disk. Every `FLUSH_PERIOD`
the thread puts what it has on disk: for MCAP it closes the pending chunk and flushes the file,
for sqlite3 it commits (the database is in WAL mode while it is written, as rosbag2's
`resilient` preset). A recorder killed with SIGKILL therefore loses at most the last
`FLUSH_PERIOD` of messages, and `forklift_nav.bags.recovery.recover` makes a complete bag of
what is on disk.

rosbags is pinned to 0.11.x (requirements.txt); `_flush` reaches into its storage writers,
which that API does not expose, and the SIGKILL tests guard that.
"""
from __future__ import annotations

from collections.abc import Sequence
import contextlib
from dataclasses import dataclass, field
from pathlib import Path
import queue
import sqlite3
import threading
import time

from rosbags.interfaces import (
    Connection,
    Qos,
)
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer

from forklift_nav.bags.reader import BagError, first_line, known_type, STORAGES, TYPESTORE

FLUSH_PERIOD = 0.2    # [s] the most a killed recorder loses


@dataclass(frozen=True)
class _Topic:
    """A topic to add, queued so that it reaches the bag before its first message."""

    id: int
    name: str
    msgtype: str
    offered: tuple[Qos, ...]


_STOP = object()


@dataclass
class WriterStats:
    """What a `BagWriter` did."""

    messages: dict[str, int] = field(default_factory=dict)   # topic -> written
    max_backlog: int = 0      # most messages waiting in the queue (looked at every flush)


class BagWriter:
    """A new bag at `path`, written by a thread; `add_topic` and `write` never block.

    The thread owns the storage from open to close (sqlite3 connections are bound to the
    thread that opened them).
    """

    def __init__(self, path: Path | str, storage: str = 'mcap',
                 flush_period: float = FLUSH_PERIOD) -> None:
        self.path = Path(path)
        if storage not in STORAGES:
            raise BagError(f"storage must be one of {', '.join(STORAGES)}, not {storage!r}")
        if self.path.exists():
            raise BagError(f'{self.path} exists already; give a new directory')
        self.storage = storage
        self._writer = Writer(self.path, version=9, storage_plugin=STORAGES[storage])
        self._flush_period = flush_period
        self._queue: queue.SimpleQueue[object] = queue.SimpleQueue()   # _Topic, tuple, _STOP
        self._topics: list[str] = []
        self._connections: list[Connection] = []
        self.stats = WriterStats()
        self.error = ''
        self.closed = False
        opened = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(opened,), name='bag writer',
                                        daemon=True)
        self._thread.start()
        opened.wait()
        if self.error:
            self._thread.join()
            raise BagError(self.error)

    # called from any thread

    def add_topic(self, name: str, msgtype: str, offered: Sequence[Qos]) -> int:
        """Queue a new topic; returns the id to `write` its messages with."""
        if not known_type(msgtype):
            raise BagError(f'{name}: type {msgtype} is not in the Jazzy type store')
        topic_id = len(self._topics)
        self._topics.append(name)
        self.stats.messages[name] = 0
        self._queue.put(_Topic(topic_id, name, msgtype, tuple(offered)))
        return topic_id

    def write(self, topic_id: int, timestamp_ns: int, data: bytes) -> None:
        """Queue one serialized message received at `timestamp_ns`."""
        self._queue.put((topic_id, timestamp_ns, data))

    def close(self) -> WriterStats:
        """Write everything queued, close the bag (metadata.yaml) and return the counts."""
        if not self.closed:
            self.closed = True
            self._queue.put(_STOP)
            self._thread.join()
        if self.error:
            raise BagError(self.error)
        return self.stats

    # the writer thread

    def _open(self) -> None:
        try:
            self._writer.open()
        except OSError as exc:
            raise BagError(f'cannot create {self.path}: {exc.strerror or exc}') from None
        storage = self._storage()
        if isinstance(storage, Sqlite3Writer):
            # WAL: the database file only changes at checkpoints, so a killed writer leaves
            # it consistent; NORMAL: no fsync per commit (a process kill loses no commit).
            conn = storage.conn
            conn.execute('PRAGMA journal_mode=WAL')
            conn.execute('PRAGMA synchronous=NORMAL')

    def _run(self, opened: threading.Event) -> None:
        try:
            self._open()
        except Exception as exc:
            self.error = str(exc) if isinstance(exc, BagError) else f'{self.path}: {exc}'
            return
        finally:
            opened.set()
        try:
            self._write_queued()
            self._writer.close()
            if self.storage == 'sqlite3':
                self._plain_journal()
        except Exception as exc:   # disk full, ...: report it and stop writing
            self.error = f'writing {self.path} failed: {first_line(exc)}'
            with contextlib.suppress(Exception):
                self._writer.abort()

    def _write_queued(self) -> None:
        """Write what comes through the queue until _STOP, flushing every flush period."""
        next_flush = time.monotonic() + self._flush_period
        dirty = False
        get, write = self._queue.get, self._writer.write
        counts, names = self.stats.messages, self._topics
        while True:
            try:
                item = get(timeout=max(0.0, next_flush - time.monotonic()))
            except queue.Empty:
                item = None
            if item is _STOP:
                return
            if isinstance(item, tuple):
                write(self._connections[item[0]], item[1], item[2])
                counts[names[item[0]]] += 1
                dirty = True
            elif isinstance(item, _Topic):
                self._connections.append(self._writer.add_connection(
                    item.name, item.msgtype, typestore=TYPESTORE,
                    offered_qos_profiles=list(item.offered)))
                dirty = True
            if time.monotonic() >= next_flush:
                self.stats.max_backlog = max(self.stats.max_backlog, self._queue.qsize())
                if dirty:
                    self._flush()
                    dirty = False
                next_flush = time.monotonic() + self._flush_period

    def _flush(self) -> None:
        """Put everything written so far on disk, in a form `recover` can read back."""
        storage = self._storage()
        if isinstance(storage, Sqlite3Writer):
            storage.conn.commit()
        else:
            if storage.chunk.msgs:            # a chunk only when it holds messages
                storage.close_chunk()
            storage.bio.flush()

    def _storage(self) -> Sqlite3Writer | McapWriter:
        """The open writer's storage: one of the two that `STORAGES` offers."""
        storage = self._writer.storage
        if not isinstance(storage, Sqlite3Writer | McapWriter):
            raise BagError(f'{self.path} has no open {self.storage} storage')
        return storage

    def _plain_journal(self) -> None:
        # A closed bag is one plain .db3 file again: rosbags reads it `immutable`, so it
        # would not see a WAL.
        with contextlib.closing(sqlite3.connect(next(self.path.glob('*.db3')))) as conn:
            conn.execute('PRAGMA journal_mode=DELETE')


