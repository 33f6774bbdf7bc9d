"""``pedsem replay`` without a road prior: tracks, activity layers, a picture and a report.

Known answers: on the same track bag the activity layers without a prior equal those with one,
cell for cell where both grids lie (the learner's grid then fits the tracks instead of the
prior's); a ROS 1 bag with only ``/scan`` and ``/odom`` (ROS 1 frame names), a parameter file,
no prior and no localisation gives completed tracks, activity layers and a report (issue 18,
"done when").
"""
from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from pedsem_ros.bag import BagReader
from pedsem_ros.cli.main import main as pedsem
from pedsem_ros.core.grid import GridMap
from pedsem_ros.perception.track_store import TrackStore

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / 'bags' / 'demo_campus'
SEMANTIC_FILES = ('path.pgm', 'sidewalk.yaml', 'entrance_exit_objects.yaml', 'semantic_map.png')


@pytest.fixture(scope='module')
def small_dataset(tmp_path_factory) -> Path:
    from pedsem_ros.sim.track_level import generate_track_dataset
    root = tmp_path_factory.mktemp('tracks') / 'campus_15min'
    generate_track_dataset('campus', root, duration_s=900.0, seed=4)
    return root


def _report(out: Path) -> dict:
    return json.loads((out / 'report.json').read_text())


def _window(grid: GridMap, x0: float, y0: float, width: int, height: int, name: str) -> np.ndarray:
    """``name`` on the cells of the ``width`` x ``height`` window whose corner is (x0, y0), m."""
    g = grid.geometry
    col, row = int(round((x0 - g.origin_x) / g.resolution)), int(round((y0 - g.origin_y) / g.resolution))
    return grid[name][row:row + height, col:col + width]


def test_track_replay_without_a_prior_learns_the_same_activity(small_dataset, tmp_path, capfd):
    with_prior = tmp_path / 'with_prior'
    assert pedsem(['replay', str(small_dataset / 'bag'), '--out', str(with_prior), '--quiet', '--no-record',
                   '--domain-id', '71']) == 0
    bare = tmp_path / 'bare'
    shutil.copytree(small_dataset / 'bag', bare / 'bag')      # no prior/ beside it
    out = tmp_path / 'out'
    capfd.readouterr()
    assert pedsem(['replay', str(bare / 'bag'), '--out', str(out), '--quiet', '--domain-id', '72']) == 0
    line = capfd.readouterr().out
    assert line.count('warning: no road prior') == 1 and 'pedsem map' in line

    report = _report(out)
    assert report['status'] == 'complete' and report['road_map'] is None
    assert any('no road prior' in text for text in report['warnings'])
    assert report['counts'] == {**_report(with_prior)['counts'], 'entrance_exit_objects': 0}
    for name in ('activity.npz', 'activity_map.png', 'tracks.sqlite3', 'report.md', 'bag/metadata.yaml'):
        assert (out / name).exists(), name
    for name in SEMANTIC_FILES:
        assert not (out / name).exists(), name
    assert '- semantic layers: none (no road prior)' in (out / 'report.md').read_text()
    with BagReader(out / 'bag') as bag:
        recorded = set(bag.topics())
    assert '/activity/layers' in recorded and not any(t.startswith('/semantic/') for t in recorded)

    # The grid covers every track (plus the margin); the layers match the prior's grid cell for cell.
    a, b = GridMap.load_npz(with_prior / 'activity.npz'), GridMap.load_npz(out / 'activity.npz')
    ga, gb = a.geometry, b.geometry
    assert gb.resolution == ga.resolution
    with TrackStore(out / 'tracks.sqlite3') as store:
        xy = np.concatenate([t.xy for t in store.iter_tracks()])
        assert len(store) == report['counts']['tracks_total']
    assert gb.origin_x <= xy[:, 0].min() and xy[:, 0].max() <= gb.origin_x + gb.width * gb.resolution
    assert gb.origin_y <= xy[:, 1].min() and xy[:, 1].max() <= gb.origin_y + gb.height * gb.resolution
    x0, y0 = max(ga.origin_x, gb.origin_x), max(ga.origin_y, gb.origin_y)
    x1 = min(ga.origin_x + ga.width * ga.resolution, gb.origin_x + gb.width * gb.resolution)
    y1 = min(ga.origin_y + ga.height * ga.resolution, gb.origin_y + gb.height * gb.resolution)
    w, h = int(round((x1 - x0) / ga.resolution)), int(round((y1 - y0) / ga.resolution))
    seen_a = _window(a, x0, y0, w, h, 'observed') > 0
    seen_b = _window(b, x0, y0, w, h, 'observed') > 0
    assert seen_a.sum() > 1000
    np.testing.assert_array_equal(seen_a, seen_b)
    assert seen_b.sum() == (b['observed'] > 0).sum()            # nothing observed outside the prior's grid
    for name in ('speed_mean', 'vx_mean', 'vy_mean'):
        np.testing.assert_allclose(_window(b, x0, y0, w, h, name)[seen_b], _window(a, x0, y0, w, h, name)[seen_a],
                                   atol=1e-5, err_msg=name)

    picture = cv2.imread(str(out / 'activity_map.png'))
    assert picture.shape[:2] == (2 * gb.height, 2 * gb.width)
    # observed cells are coloured (viridis), the rest is the grey background
    coloured = np.ptp(picture.astype(int), axis=2) > 20
    assert coloured.sum() >= 0.5 * 4 * seen_b.sum()


def test_half_a_prior_is_a_clear_error(small_dataset, tmp_path, capsys):
    bare = tmp_path / 'bare'
    shutil.copytree(small_dataset / 'bag', bare / 'bag')
    out = tmp_path / 'out'
    status = pedsem(['replay', str(bare / 'bag'), '--out', str(out), '--quiet',
                     '--road-map', str(small_dataset / 'prior' / 'road_map.yaml')])
    err = capsys.readouterr().err
    assert status == 1 and 'Traceback' not in err and '--road-links is missing' in err
    status = pedsem(['replay', str(bare / 'bag'), '--out', str(out), '--quiet',
                     '--road-map', str(tmp_path / 'nowhere.yaml'), '--road-links', str(tmp_path / 'nowhere.yaml')])
    assert status == 1 and 'no such file' in capsys.readouterr().err
    assert not out.exists() and not out.with_name('out.failed').exists()


def test_an_unusable_prior_is_refused_before_anything_plays(small_dataset, tmp_path, capsys):
    """The checks of `pedsem prior check` run first: a links file with no link, or links that are
    not on this map's roads, is one line, and nothing is played or written."""
    bare = tmp_path / 'bare'
    shutil.copytree(small_dataset / 'bag', bare / 'bag')
    empty = tmp_path / 'empty_links.yaml'
    empty.write_text('frame_id: map\nlinks: []\n')
    elsewhere = tmp_path / 'elsewhere.yaml'
    elsewhere.write_text('frame_id: map\nlinks:\n  - {id: far, width: 7.0, points: [[5000.0, 5000.0], [5100.0, 5000.0]]}\n')
    for links in (empty, elsewhere):
        out = tmp_path / f'out_{links.stem}'
        status = pedsem(['replay', str(bare / 'bag'), '--out', str(out), '--quiet',
                         '--road-map', str(small_dataset / 'prior' / 'road_map.yaml'), '--road-links', str(links)])
        err = capsys.readouterr().err
        assert status == 1 and 'Traceback' not in err and 'the road prior is unusable' in err, err
        assert len(err.strip().splitlines()) == 1
        assert not out.exists() and not out.with_name(out.name + '.failed').exists()


# ---------------------------------------------------------------- a user's ROS 1 bag
def _to_ros1(value, store, frame_ids: dict[str, str], seq: int):
    """A rosbags ROS 2 message as the ROS 1 typestore's class: same fields, plus Header.seq."""
    fields = {}
    ros1_class = store.types[value.__msgtype__]
    for field in dataclasses.fields(ros1_class):
        if field.name == 'seq' and not hasattr(value, 'seq'):
            fields['seq'] = seq
            continue
        source = getattr(value, field.name)
        if dataclasses.is_dataclass(source):
            fields[field.name] = _to_ros1(source, store, frame_ids, seq)
        elif field.name in ('frame_id', 'child_frame_id'):
            fields[field.name] = frame_ids.get(source, source)
        else:
            fields[field.name] = source
    return ros1_class(**fields)


def write_ros1_scan_odom_bag(path: Path, seconds: float) -> dict[str, int]:
    """The first ``seconds`` of the demo drive's ``scan`` and ``odom`` as a ROS 1 bag: ``/scan``
    in ``/left_laser``, ``/odom`` from ``/odom`` to ``/base_link``; returns messages per topic."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore
    ros2 = get_typestore(Stores.ROS2_JAZZY)
    ros1 = get_typestore(Stores.ROS1_NOETIC)
    frames = {'laser': '/left_laser', 'odom': '/odom', 'base_link': '/base_link'}
    counts = {'/scan': 0, '/odom': 0}
    with BagReader(DEMO / 'bag') as bag, Writer(path) as writer:
        connections = {'scan': writer.add_connection('/scan', 'sensor_msgs/msg/LaserScan', typestore=ros1),
                       'odom': writer.add_connection('/odom', 'nav_msgs/msg/Odometry', typestore=ros1)}
        start = bag.start_ns
        for message in bag.messages(topics={'scan', 'odom'}, raw=True):
            if message.t_ns - start > seconds * 1e9:
                break
            msg = ros2.deserialize_cdr(message.msg, message.msgtype)
            topic = '/' + message.topic
            converted = _to_ros1(msg, ros1, frames, counts[topic])
            writer.write(connections[message.topic], message.t_ns, ros1.serialize_ros1(converted, message.msgtype))
            counts[topic] += 1
    return counts


@pytest.mark.skipif(not (DEMO / 'bag' / 'metadata.yaml').exists(), reason='bundled demo bag missing')
def test_a_ros1_scan_and_odom_bag_without_prior_or_localisation_gives_tracks_and_activity(tmp_path, capfd):
    """Issue 18, "done when": a ROS 1 bag with only /scan and /odom (ROS 1 frame names), a
    parameter file, no prior and no localisation -> completed tracks, activity layers, a report."""
    drive = tmp_path / 'drive'
    drive.mkdir()
    counts = write_ros1_scan_odom_bag(drive / 'laser_drive.bag', seconds=150.0)
    with BagReader(drive / 'laser_drive.bag') as bag:
        assert bag.is_ros1 and set(bag.topics()) == {'/scan', '/odom'}
        first_scan = next(m.msg for m in bag.messages(topics={'/scan'}))
        assert first_scan.header.frame_id == '/left_laser'
    params = tmp_path / 'robot.yaml'
    params.write_text('detector_node:\n  ros__parameters:\n    use_point_cloud: false\n    use_camera: false\n'
                      '    laser_frame: left_laser\n    laser_pose: [1.9, 0.0, 0.35, 0.0, 0.0, 0.0]\n')
    out = tmp_path / 'out'
    capfd.readouterr()
    assert pedsem(['replay', str(drive / 'laser_drive.bag'), '--params', str(params), '--out', str(out),
                   '--quiet', '--domain-id', '73']) == 0
    line = capfd.readouterr().out
    assert 'warning: no localisation' in line and 'warning: no road prior' in line
    report = _report(out)
    assert report['mode'] == 'sensors' and report['status'] == 'complete'
    assert report['messages_replayed'] == counts['/scan'] + counts['/odom']
    perception = report['perception']
    assert perception['detection_messages'] == counts['/scan']     # no scan rejected (frame names)
    assert perception['completed_tracks_stored'] == report['counts']['tracks_total'] >= 10
    # The low laser sees legs only: most of the 150 s drive's tracks are short (noisy); with the
    # detector's scores calibrated on real scans (best F1 at 0.5) one or two are moving.
    assert report['counts']['moving'] >= 1
    assert 'wrong_frame' not in json.dumps(report.get('rejected_inputs', {}))
    with TrackStore(out / 'tracks.sqlite3') as store:
        assert store.integrity_ok() and len(store) == report['counts']['tracks_total']
    layers = GridMap.load_npz(out / 'activity.npz')
    assert layers.geometry.frame_id == 'map' and (layers['observed'] > 0).sum() > 30
    speeds = layers['speed_mean'][layers['observed'] > 0]
    assert 0.5 < float(np.median(speeds)) < 2.0       # people walk: about 1.3 m/s
    assert (out / 'activity_map.png').exists() and (out / 'report.md').exists()


def test_a_vehicle_parameter_file_writes_nothing_outside_out(small_dataset, tmp_path, monkeypatch, capfd):
    """config/golf_cart.yaml in a replay: its store, prior and save directory (relative, in the
    vehicle's data directory) are neither read nor written; the maps go into --out."""
    home, cwd = tmp_path / 'home', tmp_path / 'cwd'
    home.mkdir()
    cwd.mkdir()
    monkeypatch.setenv('HOME', str(home))
    monkeypatch.delenv('XDG_DATA_HOME', raising=False)
    monkeypatch.chdir(cwd)
    out = tmp_path / 'out'
    assert pedsem(['replay', str(small_dataset / 'bag'), '--params', str(REPO / 'config' / 'golf_cart.yaml'),
                   '--out', str(out), '--quiet', '--no-record', '--domain-id', '78']) == 0
    assert (out / 'path.pgm').exists() and (out / 'tracks.sqlite3').exists()
    assert not any(cwd.iterdir())
    # rcl's own log (~/.ros/log, or ROS_LOG_DIR) is all a replay writes outside --out
    assert {p.relative_to(home).parts[:2] for p in home.rglob('*') if p.is_file()} <= {('.ros', 'log')}
