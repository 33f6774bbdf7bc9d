"""``pedsem map``: the stored tracks of several drives mapped later as one collection.

Known answer: a collection split into two stores that share some tracks, mapped with the prior,
gives the maps of a replay of the whole collection byte for byte, with the shared tracks
counted once.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from pedsem_ros.cli.main import main as pedsem
from pedsem_ros.perception.track_store import TrackStore, store_tracks
from pedsem_ros.replay.collection import collect_tracks, is_track_store, read_tracks

LAYERS = ('path', 'entrance_exit', 'crossing', 'sidewalk')


@pytest.fixture(scope='module')
def dataset(tmp_path_factory) -> Path:
    from pedsem_ros.sim.track_level import generate_track_dataset
    root = tmp_path_factory.mktemp('tracks') / 'campus_15min'
    generate_track_dataset('campus', root, duration_s=900.0, seed=4)
    return root


def _report(out: Path) -> dict:
    return json.loads((out / 'report.json').read_text())


def test_two_stores_map_as_one_collection_like_a_replay_of_it(dataset, tmp_path, capfd):
    whole = tmp_path / 'whole'
    assert pedsem(['replay', str(dataset / 'bag'), '--out', str(whole), '--quiet', '--no-record',
                   '--domain-id', '74']) == 0
    tracks = read_tracks(dataset / 'bag')
    assert len(tracks) == _report(whole)['counts']['tracks_total'] > 100
    half = len(tracks) // 2
    first, second = tmp_path / 'drive1.sqlite', tmp_path / 'drive2.sqlite'
    with TrackStore(first) as store:
        store_tracks(store, tracks[:half + 10])          # 10 tracks in both stores
    with TrackStore(second) as store:
        store_tracks(store, tracks[half:])
    assert is_track_store(first) and not is_track_store(dataset / 'prior' / 'road_map.yaml')

    out = tmp_path / 'mapped'
    capfd.readouterr()
    assert pedsem(['map', str(first), str(second), '--prior', str(dataset / 'prior'), '--out', str(out),
                   '--quiet', '--domain-id', '75']) == 0
    line = capfd.readouterr().out
    assert f'{len(tracks)} tracks from 2 input(s), 10 duplicates dropped' in line
    report = _report(out)
    assert report['status'] == 'complete' and report['bags'] == [str(first), str(second)]
    assert report['collection'] == {'tracks_per_input': {str(first): half + 10, str(second): len(tracks) - half},
                                    'duplicates_dropped': 10, 'tracks': len(tracks)}
    assert report['counts'] == _report(whole)['counts']
    for name in [*LAYERS, *(f'{layer}_probability' for layer in LAYERS)]:
        assert (out / f'{name}.pgm').read_bytes() == (whole / f'{name}.pgm').read_bytes(), name
    for name in ('activity.npz', 'semantic_map.png', 'entrance_exit_objects.yaml', 'bag/metadata.yaml'):
        assert (out / name).exists(), name
    with TrackStore(out / 'tracks.sqlite3') as store:                # the collection, deduplicated
        assert len(store) == len(tracks)

    # The output is an input again: its store, and a track bag of the same drive, are one collection.
    again, summary = collect_tracks([out, dataset / 'bag'])
    assert len(again) == len(tracks) and summary.duplicates == len(tracks)


def test_map_errors_are_one_line(dataset, tmp_path, capfd):
    def fails(args: list[str], *expected: str) -> None:
        assert pedsem(args) == 1
        err = capfd.readouterr().err
        assert 'Traceback' not in err and err.count('\n') == 1, err
        for text in expected:
            assert text in err, err

    out = tmp_path / 'out'
    fails(['map', str(dataset / 'bag'), '--prior', str(tmp_path), '--out', str(out)], 'no road_map.yaml and no road_links.yaml')
    sensors = Path(__file__).resolve().parents[1] / 'bags' / 'demo_campus' / 'bag'
    if (sensors / 'metadata.yaml').exists():
        fails(['map', str(sensors), '--prior', str(dataset / 'prior'), '--out', str(out)],
              'has no pedestrians/completed_tracks', 'pedsem replay')
    fails(['map', str(tmp_path / 'nowhere.sqlite'), '--prior', str(dataset / 'prior'), '--out', str(out)],
          'does not exist')
    mine = tmp_path / 'mine'
    mine.mkdir()
    (mine / 'notes.txt').write_text('keep me')
    fails(['map', str(dataset / 'bag'), '--prior', str(dataset / 'prior'), '--out', str(mine)], 'not a pedsem output')
    assert (mine / 'notes.txt').read_text() == 'keep me'
    assert not out.exists()
    shutil.rmtree(mine)
