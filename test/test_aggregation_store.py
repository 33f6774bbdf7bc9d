"""Tests of the durable track store (pedsem_ros.perception.track_store), including a SIGKILL crash."""
import contextlib
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from pedsem_ros.core.tracks import Track
from pedsem_ros.perception.track_store import StoreError, TrackStore, track_digest


def _track(seed: int, n: int = 20) -> Track:
    rng = np.random.default_rng(seed)
    t = 100.0 + seed + np.arange(n) * 0.08
    xy = rng.uniform(-50, 50, 2) + np.cumsum(rng.normal(0, 0.1, (n, 2)), axis=0)
    return Track(0, t, xy, rng.normal(0, 1, (n, 2)))


def test_round_trip_ids_and_pragmas(tmp_path):
    path = tmp_path / 'sub' / 'tracks.sqlite'
    tracks = [_track(s) for s in range(5)]
    with TrackStore(path) as store:
        assert store.pragma('journal_mode') == 'wal'
        assert store.pragma('synchronous') == '2'          # FULL
        ids = [store.add(t, source_id=40 + i) for i, t in enumerate(tracks)]
        assert ids == [(i + 1, True) for i in range(5)]
    with TrackStore(path, synchronous='NORMAL') as store:
        assert store.pragma('synchronous') == '1'
        assert len(store) == 5 and store.ids() == [1, 2, 3, 4, 5]
        back = store.get(3)
        assert back.track_id == 3
        np.testing.assert_array_equal(back.t, tracks[2].t)            # stamps are float64: exact
        np.testing.assert_allclose(back.xy, tracks[2].xy, atol=1e-5)  # positions are float32
        batches = list(store.iter_batches(batch_size=2))
        assert [[t.track_id for t in b] for b in batches] == [[1, 2], [3, 4], [5]]
        assert [t.track_id for t in store.iter_tracks()] == [1, 2, 3, 4, 5]
        assert [t.track_id for b in store.iter_batches(2, after_id=3) for t in b] == [4, 5]
        with pytest.raises(KeyError):
            store.get(99)
        assert store.integrity_ok()


def test_insert_is_idempotent_and_ids_are_never_reused(tmp_path):
    path = tmp_path / 'tracks.sqlite'
    a, b = _track(1), _track(2)
    with TrackStore(path) as store:
        assert store.add(a) == (1, True)
        assert store.add(a) == (1, False)
        # a track read back from the store (float32 round trip) is recognised too
        assert store.add(store.get(1)) == (1, False)
        assert track_digest(store.get(1)) == track_digest(a)
        assert store.add(b) == (2, True)
        assert len(store) == 2
    # ids come from AUTOINCREMENT: deleting the newest row does not free its id
    db = sqlite3.connect(str(path))
    db.execute('DELETE FROM tracks WHERE track_id = 2')
    db.commit()
    db.close()
    with TrackStore(path) as store:
        assert store.add(_track(3)) == (3, True)


def test_bad_arguments_and_foreign_files(tmp_path):
    with pytest.raises(StoreError):
        TrackStore(':memory:')
    with pytest.raises(StoreError):
        TrackStore(tmp_path / 'x.sqlite', synchronous='OFF')
    junk = tmp_path / 'junk.sqlite'
    junk.write_bytes(b'this is not a database' * 100)
    with pytest.raises(StoreError):
        TrackStore(junk)
    with TrackStore(tmp_path / 'ok.sqlite') as store:
        with pytest.raises(ValueError):
            store.add(Track(0, [], np.zeros((0, 2)), np.zeros((0, 2))))
        with pytest.raises(ValueError):
            store.add(Track(0, [1.0, 2.0], [[0, 0], [np.nan, 0]], np.zeros((2, 2))))
        assert len(store) == 0


_CHILD = textwrap.dedent('''
    """Aggregator + store pipeline on deterministic input: commit, then 'publish' (print)."""
    import sys
    import numpy as np
    from pedsem_ros.perception.aggregation import TrackAggregator
    from pedsem_ros.perception.track_store import TrackStore, track_digest
    from pedsem_ros.perception.tracking import TRACK_STATE_DTYPE

    store = TrackStore(sys.argv[1])
    agg = TrackAggregator(timeout=1.0, min_points=3)
    rate, n_tracks = 10.0, int(sys.argv[2])
    # person k is seen for 1.0 s starting at 2 s * k: completed tracks one after the other
    for step in range(int(n_tracks * 2 * rate) + 30):
        t = step / rate
        k = int(t // 2.0)
        rows = np.zeros(0, dtype=TRACK_STATE_DTYPE)
        if k < n_tracks and (t - 2.0 * k) < 1.0:
            rows = np.zeros(1, dtype=TRACK_STATE_DTYPE)
            rows['track_id'] = k + 1
            rows['x'], rows['y'] = 0.5 * k + 1.3 * (t - 2.0 * k), -0.2 * k
            rows['vx'] = 1.3
            rows['hits'] = step + 1
            rows['status'] = 1
        for done in agg.update(t, rows):
            durable, inserted = store.add(done.track, source_id=done.source_id)
            print(durable, done.source_id, track_digest(done.track).hex(), flush=True)
            sys.stdin.readline()   # the parent has read the line: it goes on, or kills us here
    print('finished', flush=True)
''')


def _run_child(script, path, n_tracks, kill_after=None):
    env = dict(os.environ)
    proc = subprocess.Popen([sys.executable, str(script), str(path), str(n_tracks)],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
    published = []
    try:
        for line in proc.stdout:
            if line.startswith('finished'):
                break
            durable, source, digest = line.split()
            published.append((int(durable), int(source), digest))
            if kill_after is not None and len(published) >= kill_after:
                os.kill(proc.pid, signal.SIGKILL)   # between two tracks: it waits for our answer
                break
            proc.stdin.write('\n')
            proc.stdin.flush()
    finally:
        proc.stdout.close()
        with contextlib.suppress(OSError):
            proc.stdin.close()
        proc.wait(timeout=30)
    return published, proc.returncode


def test_store_survives_sigkill_between_tracks_without_loss_or_duplicates(tmp_path):
    script = tmp_path / 'child.py'
    script.write_text(_CHILD)
    path = tmp_path / 'crash.sqlite'
    n_tracks = 12
    published, rc = _run_child(script, path, n_tracks, kill_after=5)
    assert rc == -signal.SIGKILL and len(published) == 5
    with TrackStore(path) as store:
        assert store.integrity_ok()
        stored = {t.track_id: track_digest(t).hex() for t in store.iter_tracks()}
    # every published track is durable (committed before it was published)
    assert all(stored.get(d) == h for d, _, h in published)
    assert len(stored) in (5, 6)             # at most the one being committed at the kill
    # restart: the whole input again; nothing is duplicated, nothing lost
    published2, rc2 = _run_child(script, path, n_tracks)
    assert rc2 == 0 and len(published2) == n_tracks
    with TrackStore(path) as store:
        assert len(store) == n_tracks and store.integrity_ok()
        digests = [track_digest(t).hex() for t in store.iter_tracks()]
        sources = sorted({src for _, src, _ in published2})
    assert len(set(digests)) == n_tracks and sources == list(range(1, n_tracks + 1))
    # the ids given before the crash are the ids given again
    assert [(d, h) for d, _, h in published] == [(d, h) for d, _, h in published2[:5]]
