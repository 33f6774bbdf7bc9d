"""The completed tracks of many drives as one collection, for ``pedsem map``.

An input is a track store (the aggregator's SQLite file, ``tracks.sqlite3`` of a replay output),
a replay output directory (its store), or a bag with ``pedestrians/completed_tracks`` (a track
bag, or the ``bag/`` a replay recorded). Every track is read, duplicates are dropped by content
(the store's digest of the observations, so the same drive given twice, or as its store and its
bag, counts once), and the rest are renumbered ``1..n`` and written as one track bag, which a
replay in tracks mode maps (:mod:`pedsem_ros.replay.session`).
"""
from __future__ import annotations

import dataclasses
import sqlite3
from collections.abc import Iterable, Iterator
from pathlib import Path

from .. import topics
from ..bag import BagError, BagReader
from ..core.tracks import Track, points_to_tracks
from .inputs import ReplayInputError

__all__ = ['CollectionSummary', 'is_track_store', 'read_tracks', 'collect_tracks', 'STORE_NAME']

#: The store inside a replay output directory.
STORE_NAME = 'tracks.sqlite3'
_SQLITE_MAGIC = b'SQLite format 3\x00'


@dataclasses.dataclass
class CollectionSummary:
    """What :func:`collect_tracks` read: tracks per input, duplicates dropped, tracks kept."""

    per_input: dict[str, int]
    duplicates: int
    kept: int


def is_track_store(path: Path) -> bool:
    """Whether ``path`` is a pedsem track store (read-only check: a rosbag2 ``.db3`` is SQLite too)."""
    path = Path(path)
    try:
        with open(path, 'rb') as f:
            if f.read(16) != _SQLITE_MAGIC:
                return False
        db = sqlite3.connect(f'{path.resolve().as_uri()}?mode=ro', uri=True)
        try:
            names = {row[0] for row in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        finally:
            db.close()
    except (OSError, sqlite3.DatabaseError):
        return False
    return {'tracks', 'meta'} <= names


def _store_tracks(path: Path) -> list[Track]:
    from ..perception.track_store import StoreError, TrackStore
    try:
        with TrackStore(path) as store:
            return list(store.iter_tracks())
    except (StoreError, OSError) as err:
        raise ReplayInputError(f'cannot read the track store {path}: {err}') from err


def _bag_tracks(path: Path) -> list[Track]:
    from ..conversions.encoding import EncodingError, decode_completed_tracks
    try:
        with BagReader(path) as reader:
            wanted = {t for t in reader.topics() if t.lstrip('/') == topics.COMPLETED_TRACKS}
            if not wanted:
                raise ReplayInputError(
                    f'{path} has no {topics.COMPLETED_TRACKS}: replay a sensor bag first '
                    f'(pedsem replay {path} --out OUT), then pedsem map OUT')
            tracks: dict[int, Track] = {}
            for message in reader.messages(topics=wanted):
                try:
                    for track in points_to_tracks(decode_completed_tracks(message.msg)):
                        tracks.setdefault(track.track_id, track)   # a republished track: the same one
                except (EncodingError, ValueError) as err:
                    raise ReplayInputError(f'{path}: a completed-tracks message at {message.t_ns * 1e-9:.3f} s '
                                           f'cannot be decoded: {err}') from err
    except BagError as err:
        raise ReplayInputError(f'{path}: {err}') from err
    return list(tracks.values())


def read_tracks(path: Path) -> list[Track]:
    """Every completed track of one input (see the module docstring), ids as stored there."""
    path = Path(path)
    if not path.exists():
        raise ReplayInputError(f'{path} does not exist')
    if path.is_dir() and (path / STORE_NAME).is_file():
        return _store_tracks(path / STORE_NAME)
    if path.is_file() and is_track_store(path):
        return _store_tracks(path)
    return _bag_tracks(path)


def _unique(groups: Iterable[list[Track]]) -> Iterator[Track]:
    from ..perception.track_store import track_digest
    seen: set[bytes] = set()
    for tracks in groups:
        for track in tracks:
            digest = track_digest(track)
            if digest not in seen:
                seen.add(digest)
                yield track


def collect_tracks(paths: Iterable[Path]) -> tuple[list[Track], CollectionSummary]:
    """The tracks of every input, duplicates (same observations) dropped, renumbered ``1..n``."""
    groups: dict[str, list[Track]] = {}
    for path in paths:
        groups[str(path)] = read_tracks(Path(path))
    total = sum(len(tracks) for tracks in groups.values())
    unique = [Track(i + 1, t.t, t.xy, t.v) for i, t in enumerate(_unique(groups.values()))]
    return unique, CollectionSummary({name: len(tracks) for name, tracks in groups.items()},
                                     total - len(unique), len(unique))
