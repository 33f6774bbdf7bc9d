"""Durable store of completed pedestrian tracks (``map`` frame): SQLite in WAL mode.

Every completed track is committed here *before* it is published, so a crash or a restart of
the aggregator loses no completed track, and a learner that joins late can be sent everything
that was ever completed.

Design:

* One row per track: a durable integer id (``INTEGER PRIMARY KEY AUTOINCREMENT``, so an id is
  never reused), the track's observations as the little-endian bytes of
  :data:`pedsem_ros.core.tracks.COMPLETED_TRACK_DTYPE` rows, and a SHA-256 digest of those bytes
  (with the id column zeroed) under a ``UNIQUE`` constraint. Inserting a track whose content is
  already stored returns the existing id and writes nothing: inserts are idempotent, so a track
  offered twice (a replayed bag, a retry after a crash) is never duplicated.
* ``journal_mode=WAL``: readers (a republish on start, an inspection tool) never block the
  writer, and a commit is one append to the WAL file.
* ``synchronous=FULL`` by default: every commit is fsynced before :meth:`TrackStore.add`
  returns. With ``NORMAL`` a WAL commit survives a killed process but may be lost on a power
  failure or an OS crash, after the track was already published and maybe learnt from; the
  aggregator commits a few tracks per second at most, so the extra fsync is cheap and the
  stronger guarantee is the default. ``NORMAL`` is available as a parameter.
* Each insert is its own transaction (``BEGIN IMMEDIATE`` ... ``COMMIT``).

This module uses only the standard library and numpy; it never imports ROS.
"""
from __future__ import annotations

import hashlib
import os
import sqlite3
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from pedsem_ros.core.tracks import COMPLETED_TRACK_DTYPE, Track, tracks_to_points

__all__ = ['TrackStore', 'StoreError', 'SYNCHRONOUS_MODES', 'track_digest']

SYNCHRONOUS_MODES = ('FULL', 'NORMAL', 'EXTRA')
_SCHEMA_VERSION = 1


class StoreError(RuntimeError):
    """The store cannot be opened, is of another schema, or holds corrupt data."""


def _rows_without_id(track: Track) -> np.ndarray:
    """The stored form: id 0; speed and heading recomputed from the float32 velocities, so that a
    track read back from the store has exactly the bytes (and digest) it was stored with."""
    rows = tracks_to_points([Track(0, track.t, track.xy, track.v)])
    rows = rows.astype(COMPLETED_TRACK_DTYPE.newbyteorder('<'), copy=False)
    vx, vy = rows['vx'].astype(np.float64), rows['vy'].astype(np.float64)
    rows['speed'] = np.hypot(vx, vy)
    rows['heading'] = np.arctan2(vy, vx)
    return rows


def track_digest(track: Track) -> bytes:
    """SHA-256 of the track's observations as stored (float32 positions/velocities, float64 stamps)."""
    return hashlib.sha256(_rows_without_id(track).tobytes()).digest()


class TrackStore:
    """Completed tracks in an SQLite database (WAL mode).

    Args:
        path: database file; its directory is created if needed. ``':memory:'`` is refused
            (it would not be durable).
        synchronous: SQLite ``synchronous`` pragma, one of :data:`SYNCHRONOUS_MODES`.
        busy_timeout: seconds to wait for a lock held by another connection.
    """

    def __init__(self, path: str | os.PathLike, synchronous: str = 'FULL',
                 busy_timeout: float = 5.0) -> None:
        self.path = Path(path)
        self.synchronous = synchronous.upper()
        if str(path) == ':memory:' or not str(path):
            raise StoreError('the track store needs a file path (an in-memory store is not durable)')
        if self.synchronous not in SYNCHRONOUS_MODES:
            raise StoreError(f'synchronous must be one of {SYNCHRONOUS_MODES}, got {synchronous!r}')
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            # One connection, usable from any thread (a multi-threaded executor runs a node's
            # callbacks on several threads, one at a time); self._lock serialises its use.
            self._lock = threading.RLock()
            self._db = sqlite3.connect(str(self.path), timeout=busy_timeout, isolation_level=None,
                                       check_same_thread=False)
            mode = self._db.execute('PRAGMA journal_mode=WAL').fetchone()[0]
            if str(mode).lower() != 'wal':
                raise StoreError(f'{self.path}: SQLite refused WAL mode (got {mode!r}); '
                                 'is it on a network file system?')
            self._db.execute(f'PRAGMA synchronous={self.synchronous}')
            self._create_schema()
        except sqlite3.DatabaseError as exc:
            raise StoreError(f'{self.path}: cannot open track store: {exc}') from exc

    def _create_schema(self) -> None:
        db = self._db
        db.execute('BEGIN IMMEDIATE')
        try:
            db.execute('CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)')
            db.execute('''CREATE TABLE IF NOT EXISTS tracks (
                track_id INTEGER PRIMARY KEY AUTOINCREMENT,
                digest BLOB NOT NULL UNIQUE,
                source_id INTEGER,
                n_points INTEGER NOT NULL,
                t_start REAL NOT NULL,
                t_end REAL NOT NULL,
                stored_at REAL NOT NULL,
                data BLOB NOT NULL)''')
            row = db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
            if row is None:
                db.execute("INSERT INTO meta VALUES ('schema_version', ?)", (str(_SCHEMA_VERSION),))
            elif int(row[0]) != _SCHEMA_VERSION:
                raise StoreError(f'{self.path}: schema version {row[0]}, expected {_SCHEMA_VERSION}')
            db.execute('COMMIT')
        except BaseException:
            db.execute('ROLLBACK')
            raise

    # ------------------------------------------------------------------ writing
    def add(self, track: Track, source_id: int | None = None) -> tuple[int, bool]:
        """Make one completed track durable.

        Args:
            track: the track in ``map`` (its ``track_id`` is ignored).
            source_id: the tracker's id of the track, kept for diagnostics.

        Returns:
            ``(durable_id, inserted)``; ``inserted`` is False when the same track was already
            stored (nothing is written then). When this returns, the track is committed.
        """
        if len(track) == 0:
            raise ValueError('cannot store an empty track')
        rows = _rows_without_id(track)
        if not (np.all(np.isfinite(rows['stamp'])) and np.all(np.isfinite(rows['x']))
                and np.all(np.isfinite(rows['y']))):
            raise ValueError('track has non-finite stamps or positions')
        digest = hashlib.sha256(rows.tobytes()).digest()
        with self._lock:
            return self._insert(rows, digest, source_id)

    def _insert(self, rows: np.ndarray, digest: bytes, source_id: int | None) -> tuple[int, bool]:
        db = self._db
        db.execute('BEGIN IMMEDIATE')
        try:
            # Look up first (inside the write transaction, so no other writer can interleave):
            # an ignored INSERT would still consume an AUTOINCREMENT id.
            existing = db.execute('SELECT track_id FROM tracks WHERE digest = ?', (digest,)).fetchone()
            if existing is None:
                cur = db.execute(
                    'INSERT INTO tracks (digest, source_id, n_points, t_start, t_end, stored_at, data) '
                    'VALUES (?, ?, ?, ?, ?, ?, ?)',
                    (digest, None if source_id is None else int(source_id), len(rows),
                     float(rows['stamp'][0]), float(rows['stamp'][-1]), time.time(), rows.tobytes()))
                durable_id, inserted = cur.lastrowid, True
            else:
                durable_id, inserted = existing[0], False
            db.execute('COMMIT')
        except BaseException:
            db.execute('ROLLBACK')
            raise
        return int(durable_id), inserted

    # ------------------------------------------------------------------ reading
    def __len__(self) -> int:
        with self._lock:
            return int(self._db.execute('SELECT COUNT(*) FROM tracks').fetchone()[0])

    def ids(self) -> list[int]:
        """Durable ids in ascending order."""
        with self._lock:
            return [int(r[0]) for r in self._db.execute('SELECT track_id FROM tracks ORDER BY track_id')]

    @staticmethod
    def _decode(track_id: int, blob: bytes, n_points: int) -> Track:
        if len(blob) != n_points * COMPLETED_TRACK_DTYPE.itemsize:
            raise StoreError(f'track {track_id}: stored data has {len(blob)} bytes, '
                             f'expected {n_points} rows')
        rows = np.frombuffer(blob, dtype=COMPLETED_TRACK_DTYPE.newbyteorder('<'))
        return Track(int(track_id), rows['stamp'], np.column_stack([rows['x'], rows['y']]),
                     np.column_stack([rows['vx'], rows['vy']]))

    def get(self, track_id: int) -> Track:
        """The stored track with this durable id (``KeyError`` if absent)."""
        with self._lock:
            row = self._db.execute('SELECT track_id, data, n_points FROM tracks WHERE track_id = ?',
                                   (int(track_id),)).fetchone()
        if row is None:
            raise KeyError(track_id)
        return self._decode(*row)

    def iter_batches(self, batch_size: int = 50, after_id: int = 0) -> Iterator[list[Track]]:
        """Stored tracks in id order, ``batch_size`` at a time, starting after ``after_id``.

        Each batch is read by its own query, so a long republish does not hold a read
        transaction (and the writer is never blocked, WAL).
        """
        if batch_size < 1:
            raise ValueError('batch_size must be >= 1')
        last = int(after_id)
        while True:
            with self._lock:
                rows = self._db.execute(
                    'SELECT track_id, data, n_points FROM tracks WHERE track_id > ? ORDER BY track_id LIMIT ?',
                    (last, int(batch_size))).fetchall()
            if not rows:
                return
            yield [self._decode(*r) for r in rows]
            last = int(rows[-1][0])

    def iter_tracks(self) -> Iterator[Track]:
        """Every stored track, in id order."""
        for batch in self.iter_batches():
            yield from batch

    def integrity_ok(self) -> bool:
        """SQLite's own integrity check."""
        with self._lock:
            return self._db.execute('PRAGMA integrity_check').fetchone()[0] == 'ok'

    def pragma(self, name: str) -> str:
        """Current value of a pragma (``journal_mode``, ``synchronous``) as text."""
        if name not in ('journal_mode', 'synchronous'):
            raise ValueError(name)
        with self._lock:
            return str(self._db.execute(f'PRAGMA {name}').fetchone()[0])

    # ------------------------------------------------------------------ life cycle
    def close(self) -> None:
        """Checkpoint the WAL and close (safe to call twice)."""
        if getattr(self, '_db', None) is None:
            return
        with self._lock:
            if self._db is None:
                return
            try:
                self._db.execute('PRAGMA wal_checkpoint(TRUNCATE)')
            except sqlite3.OperationalError:
                pass  # another connection is reading; the WAL stays, which is harmless
            self._db.close()
            self._db = None

    def __enter__(self) -> TrackStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def store_tracks(store: TrackStore, tracks: Sequence[Track]) -> list[int]:
    """Add several tracks (each in its own transaction); returns their durable ids."""
    return [store.add(t, source_id=t.track_id)[0] for t in tracks]
