"""``pedsem replay`` end to end, in process: the real node graph on simulator bags, checked
against the simulator's ground truth, plus the reliability cases of the command line.

Thresholds (stated here and in docs/replay.md):

- one simulated hour of completed tracks on the campus (seed 3): path precision >= 0.95 and
  recall >= 0.15, sidewalk precision >= 0.9 and recall >= 0.14, at least 6 of the 16 true
  entrance/exit points found within 3 m (measured: 0.997 / 0.178, 0.980 / 0.172, 8); every
  track classified, stored and counted;
- the bundled 150 s sensor drive through the whole chain: detection precision >= 0.7,
  completed tracks within a median 0.3 m of the true positions, at least 100 completed tracks,
  every stage's output in the output bag.
"""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from pedsem_ros.bag import BagReader
from pedsem_ros.cli.main import main as pedsem
from pedsem_ros.perception.track_store import TrackStore

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / 'bags' / 'demo_campus'
LAYERS = ('path', 'entrance_exit', 'crossing', 'sidewalk')


@pytest.fixture(scope='module')
def track_dataset(tmp_path_factory) -> Path:
    from pedsem_ros.sim.track_level import generate_track_dataset
    root = tmp_path_factory.mktemp('tracks') / 'campus_1h'
    generate_track_dataset('campus', root, duration_s=3600.0, seed=3)
    return root


@pytest.fixture(scope='module')
def small_dataset(tmp_path_factory) -> Path:
    """A quarter of an hour: enough moving tracks to map, quick to replay."""
    from pedsem_ros.sim.track_level import generate_track_dataset
    root = tmp_path_factory.mktemp('tracks') / 'campus_15min'
    generate_track_dataset('campus', root, duration_s=900.0, seed=4)
    return root


@pytest.fixture(scope='module')
def track_replay(track_dataset, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp('replay') / 'out'
    assert pedsem(['replay', str(track_dataset / 'bag'), '--out', str(out), '--quiet', '--domain-id', '61']) == 0
    return out


def _report(out: Path) -> dict:
    return json.loads((out / 'report.json').read_text())


def _load_layers(out: Path) -> dict[str, np.ndarray]:
    images = {}
    for name in LAYERS:
        for suffix in ('', '_probability'):
            image = cv2.imread(str(out / f'{name}{suffix}.pgm'), cv2.IMREAD_UNCHANGED)
            assert image is not None, f'{name}{suffix}.pgm unreadable'
            images[name + suffix] = image
    with np.load(out / 'activity.npz') as npz:
        for key in npz.files:
            images['activity/' + key] = npz[key]
    return images


# ---------------------------------------------------------------- track-level replay
def test_track_bag_replay_maps_the_campus_within_thresholds(track_replay):
    report = _report(track_replay)
    assert report['mode'] == 'tracks'
    counts = report['counts']
    assert counts['tracks_total'] == counts['moving'] + counts['static'] + counts['noisy']
    assert counts['cluster_a'] + counts['cluster_b'] == counts['moving']
    assert counts['tracks_total'] > 500 and counts['moving'] >= 0.6 * counts['tracks_total']
    # measured: path P 0.997 / R 0.178, sidewalk P 0.980 / R 0.172, 8 of 16 points (seed 3)
    semantic = report['quality']['semantic']['unfiltered']['all']
    assert semantic['path']['precision'] >= 0.95
    assert semantic['path']['recall'] >= 0.15
    assert semantic['sidewalk']['precision'] >= 0.9
    assert semantic['sidewalk']['recall'] >= 0.14
    assert semantic['entrance_exit_objects']['matched'] >= 6
    assert semantic['entrance_exit_objects']['true'] == 16


def test_track_replay_writes_every_output(track_replay):
    files = set(_report(track_replay)['outputs'])
    for name in LAYERS:
        for suffix in ('', '_probability'):
            assert f'{name}{suffix}.yaml' in files and f'{name}{suffix}.pgm' in files
    for name in ('activity.npz', 'entrance_exit_objects.yaml', 'semantic_map.png', 'tracks.sqlite3',
                 'bag/metadata.yaml'):
        assert name in files, name
    assert (track_replay / 'report.json').exists()
    assert (track_replay / 'report.md').read_text().startswith('# pedsem replay report')
    picture = cv2.imread(str(track_replay / 'semantic_map.png'))
    path = cv2.imread(str(track_replay / 'path.pgm'), cv2.IMREAD_UNCHANGED)
    assert picture is not None and picture.shape[0] >= path.shape[0] and picture.shape[1] >= path.shape[1]
    # The store holds exactly the tracks that were counted, and is sound.
    with TrackStore(track_replay / 'tracks.sqlite3') as store:
        assert store.integrity_ok()
        assert len(store) == _report(track_replay)['counts']['tracks_total']
    # The output bag holds the latest maps, once each, as the nodes published them.
    with BagReader(track_replay / 'bag') as bag:
        recorded = {topic: count for topic, (_, count) in bag.topics().items()}
        grid = next(m.msg for m in bag.messages(topics={'/semantic/path'}))
    for name in LAYERS:
        assert recorded[f'/semantic/{name}'] == 1
    assert recorded['/activity/layers'] == 1
    values = np.frombuffer(bytes(grid.data), dtype=np.int8).reshape(grid.info.height, grid.info.width)
    expected = np.where(path[::-1] == 0, 100, np.where(path[::-1] == 254, 0, -1))  # trinary PGM, +y up
    np.testing.assert_array_equal(values, expected)
    assert not (track_replay.parent / (track_replay.name + '.partial')).exists()


def test_killed_replay_leaves_no_output_and_a_rerun_gives_the_same_maps(track_dataset, track_replay, tmp_path):
    out = tmp_path / 'out'
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', AMENT_PREFIX_PATH=sys.prefix)
    proc = subprocess.Popen([sys.executable, '-m', 'pedsem_ros.cli.main', 'replay', str(track_dataset / 'bag'),
                             '--out', str(out), '--progress', '--domain-id', '62'],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    partial = tmp_path / 'out.partial'
    # Midway: the progress line says a third of the messages have been replayed.
    progress = b''
    while proc.poll() is None:
        chunk = os.read(proc.stderr.fileno(), 4096)
        progress = (progress + chunk)[-4096:]
        shares = [float(m) for m in re.findall(rb'\[\s*([0-9.]+)%\]', progress)]
        if not chunk or (shares and shares[-1] >= 33.0):
            break
    assert proc.poll() is None and (partial / 'bag').exists(), 'the replay ended before it could be killed'
    os.kill(proc.pid, signal.SIGKILL)
    proc.stderr.close()
    proc.wait(timeout=30)
    assert not out.exists(), 'a killed replay must not leave an output that looks complete'
    assert pedsem(['replay', str(track_dataset / 'bag'), '--out', str(out), '--quiet', '--domain-id', '63']) == 0
    assert not partial.exists()
    first, second = _load_layers(track_replay), _load_layers(out)
    assert first.keys() == second.keys()
    for key in first:
        np.testing.assert_array_equal(first[key], second[key], err_msg=key)
    assert (track_replay / 'entrance_exit_objects.yaml').read_text() == (out / 'entrance_exit_objects.yaml').read_text()
    with TrackStore(out / 'tracks.sqlite3') as store:
        assert store.integrity_ok()


def test_two_bags_are_one_collection(small_dataset, tmp_path):
    """The same bag twice: track ids are renumbered per bag, so every track counts twice."""
    out = tmp_path / 'twice'
    bag = str(small_dataset / 'bag')
    assert pedsem(['replay', bag, bag, '--out', str(out), '--quiet', '--no-record', '--domain-id', '64']) == 0
    single = _report_counts_from_bag(small_dataset)
    assert _report(out)['counts']['tracks_total'] == 2 * single


def test_both_executors_pace_the_replay_to_the_same_maps(small_dataset, tmp_path):
    """The pacing waits on a future the ledger completes; the single-threaded executor honours it too."""
    bag = str(small_dataset / 'bag')
    outs = {}
    for executor, domain in (('events', '65'), ('single', '66')):
        outs[executor] = tmp_path / executor
        assert pedsem(['replay', bag, '--out', str(outs[executor]), '--quiet', '--no-record', '--executor', executor,
                       '--domain-id', domain]) == 0
    assert _report(outs['events'])['counts'] == _report(outs['single'])['counts']
    for name in ('path', 'sidewalk', 'crossing', 'entrance_exit'):
        assert (outs['events'] / f'{name}.pgm').read_bytes() == (outs['single'] / f'{name}.pgm').read_bytes()


def _report_counts_from_bag(dataset: Path) -> int:
    from pedsem_ros.conversions.encoding import decode_completed_tracks
    ids = set()
    with BagReader(dataset / 'bag') as bag:
        for message in bag.messages():
            ids.update(int(i) for i in decode_completed_tracks(message.msg)['track_id'])
    return len(ids)


# ---------------------------------------------------------------- sensor-level replay
@pytest.mark.skipif(not (DEMO / 'bag' / 'metadata.yaml').exists(), reason='bundled demo bag missing')
def test_sensor_bag_replay_runs_the_whole_chain(tmp_path):
    out = tmp_path / 'sensors'
    assert pedsem(['replay', str(DEMO / 'bag'), '--out', str(out), '--quiet', '--domain-id', '65']) == 0
    report = _report(out)
    assert report['mode'] == 'sensors'
    with BagReader(DEMO / 'bag') as bag:
        inputs = sum(n for topic, (_, n) in bag.topics().items() if not topic.startswith('ground_truth'))
    assert report['messages_replayed'] == inputs
    quality = report['quality']
    assert quality['detection']['precision'] >= 0.7
    assert quality['tracking']['completed_track_error']['median_m'] <= 0.3
    assert report['counts']['tracks_total'] >= 100
    with BagReader(out / 'bag') as bag:
        recorded = {topic: count for topic, (_, count) in bag.topics().items()}
    for topic in ('/pedestrians/detections', '/pedestrians/tracked', '/pedestrians/tracked_map',
                  '/pedestrians/completed_tracks', '/activity/layers', '/semantic/path'):
        assert recorded[topic] > 0, topic
    assert recorded['/pedestrians/completed_tracks'] >= 1
    with TrackStore(out / 'tracks.sqlite3') as store:
        assert store.integrity_ok() and len(store) == report['counts']['tracks_total']
    assert not (out / 'tracks.sqlite3-wal').exists()

    # The detector's engine ran in a helper process, ahead of the rest of the graph; in this
    # process, with the player waiting after every message, the maps are the same, bit for bit.
    serial = tmp_path / 'serial'
    assert pedsem(['replay', str(DEMO / 'bag'), '--out', str(serial), '--quiet', '--no-record', '--serial',
                   '--domain-id', '66']) == 0
    assert _report(serial)['counts'] == report['counts']
    for name in [*LAYERS, *(f'{layer}_probability' for layer in LAYERS)]:
        assert (serial / f'{name}.pgm').read_bytes() == (out / f'{name}.pgm').read_bytes(), name
    assert (serial / 'activity.npz').read_bytes() == (out / 'activity.npz').read_bytes()


# ---------------------------------------------------------------- reliability
def _fails_cleanly(args: list[str], out: Path, capsys, *expected: str) -> str:
    status = pedsem(args)
    err = capsys.readouterr().err
    assert status == 1
    assert 'Traceback' not in err
    assert 'error:' in err
    for text in expected:
        assert text in err, err
    assert not out.exists() and not out.with_name(out.name + '.partial').exists()
    return err


def _failed_report(out: Path) -> dict:
    """The report of a failed run, kept with what it collected in ``<out>.failed``."""
    failed = out.with_name(out.name + '.failed')
    assert (failed / '.pedsem-output').is_file()
    report = json.loads((failed / 'report.json').read_text())
    assert report['status'] == 'failed'
    return report


def _copy_dataset(src: Path, dst: Path, with_prior: bool = True) -> Path:
    import shutil
    shutil.copytree(src / 'bag', dst / 'bag')
    if with_prior:
        shutil.copytree(src / 'prior', dst / 'prior')
    return dst


def test_truncated_bag_is_a_clear_error(small_dataset, tmp_path, capsys):
    root = _copy_dataset(small_dataset, tmp_path / 'truncated')
    mcap = next((root / 'bag').glob('*.mcap'))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    out = tmp_path / 'out'
    _fails_cleanly(['replay', str(root / 'bag'), '--out', str(out), '--quiet'], out, capsys, 'pedsem replay: error')
    assert not out.with_name('out.failed').exists()   # refused before anything played: nothing collected


def test_out_that_is_not_a_pedsem_output_is_refused_before_anything_plays(small_dataset, tmp_path, capsys):
    users = tmp_path / 'my_documents'
    users.mkdir()
    (users / 'thesis.tex').write_text('years of work')
    err = _fails_cleanly(['replay', str(small_dataset / 'bag'), '--out', str(users), '--quiet'],
                         tmp_path / 'nothing', capsys, 'is not a pedsem output')
    assert err.count('\n') == 1
    assert sorted(p.name for p in users.iterdir()) == ['thesis.tex']
    assert (users / 'thesis.tex').read_text() == 'years of work'
    a_file = tmp_path / 'notes.txt'
    a_file.write_text('keep me')
    _fails_cleanly(['replay', str(small_dataset / 'bag'), '--out', str(a_file), '--quiet'], tmp_path / 'nothing',
                   capsys, 'is not a directory')
    assert a_file.read_text() == 'keep me'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['my_documents', 'notes.txt']


def test_a_previous_output_and_an_empty_directory_are_replaced(small_dataset, tmp_path, capfd):
    out = tmp_path / 'out'
    out.mkdir()    # empty: used
    assert pedsem(['replay', str(small_dataset / 'bag'), '--out', str(out), '--quiet']) == 0
    assert (out / '.pedsem-output').is_file() and json.loads((out / 'report.json').read_text())['status'] == 'complete'
    first = (out / 'path.pgm').read_bytes()
    mine = tmp_path / 'out.old'          # a user's folder with the name of the usual backup
    mine.mkdir()
    (mine / 'notes.txt').write_text('mine')
    assert pedsem(['replay', str(small_dataset / 'bag'), '--out', str(out), '--quiet']) == 0   # ours: replaced
    assert (out / 'path.pgm').read_bytes() == first
    assert (mine / 'notes.txt').read_text() == 'mine'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['out', 'out.old']


def test_corrupt_bag_is_a_clear_error(small_dataset, tmp_path, capsys):
    root = _copy_dataset(small_dataset, tmp_path / 'corrupt')
    mcap = next((root / 'bag').glob('*.mcap'))
    data = bytearray(mcap.read_bytes())
    rng = np.random.default_rng(5)
    data[64:-64] = rng.integers(0, 256, len(data) - 128, dtype=np.uint8).tobytes()
    mcap.write_bytes(bytes(data))
    out = tmp_path / 'out'
    _fails_cleanly(['replay', str(root / 'bag'), '--out', str(out), '--quiet'], out, capsys, 'pedsem replay: error')


def _write_bag_with(path: Path, topic: str, msgtype: str, msgdef: str | None = None) -> None:
    """A one-message bag; ``msgdef`` registers a type nobody has installed."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    if msgdef is not None:
        store.register(get_types_from_msg(msgdef, msgtype))
    cls = store.types[msgtype]
    header = store.types['std_msgs/msg/Header'](stamp=store.types['builtin_interfaces/msg/Time'](sec=1, nanosec=0),
                                                 frame_id='laser')
    if msgdef is not None:
        msg = cls(header=header, value=1.0)
    else:  # an Odometry where a LaserScan is expected
        msg = store.types['nav_msgs/msg/Odometry'](header=header, child_frame_id='base_link', pose=store.types[
            'geometry_msgs/msg/PoseWithCovariance'](pose=store.types['geometry_msgs/msg/Pose'](
                position=store.types['geometry_msgs/msg/Point'](x=0.0, y=0.0, z=0.0),
                orientation=store.types['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)),
            covariance=np.zeros(36)), twist=store.types['geometry_msgs/msg/TwistWithCovariance'](
                twist=store.types['geometry_msgs/msg/Twist'](
                    linear=store.types['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0),
                    angular=store.types['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0)),
                covariance=np.zeros(36)))
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection(topic, msgtype, typestore=store)
        writer.write(connection, 1_000_000_000, store.serialize_cdr(msg, msgtype))


def test_unknown_message_type_is_a_clear_error(small_dataset, tmp_path, capsys):
    root = tmp_path / 'unknown'
    _write_bag_with(root / 'bag', '/scan', 'acme_msgs/msg/Scan', 'std_msgs/Header header\nfloat64 value\n')
    import shutil
    shutil.copytree(small_dataset / 'prior', root / 'prior')
    out = tmp_path / 'out'
    _fails_cleanly(['replay', str(root / 'bag'), '--out', str(out), '--quiet'], out, capsys,
                   'unknown message type acme_msgs/msg/Scan')


def test_topic_of_the_wrong_type_is_a_clear_error(small_dataset, tmp_path, capsys):
    root = tmp_path / 'wrong'
    _write_bag_with(root / 'bag', '/scan', 'nav_msgs/msg/Odometry')
    import shutil
    shutil.copytree(small_dataset / 'prior', root / 'prior')
    out = tmp_path / 'out'
    _fails_cleanly(['replay', str(root / 'bag'), '--out', str(out), '--quiet'], out, capsys,
                   "has type nav_msgs/msg/Odometry, but the graph expects sensor_msgs/msg/LaserScan")


def test_remapped_topic_names_are_replayed(small_dataset, tmp_path):
    """A bag with other topic names works with --remap (here: the tracks under another name)."""
    from pedsem_ros.bag import BagWriter
    renamed = tmp_path / 'renamed'
    with BagReader(small_dataset / 'bag') as bag, BagWriter(renamed / 'bag') as writer:
        for message in bag.messages():
            writer.write('/cart/ped_tracks', message.msg, message.t_ns)
    import shutil
    shutil.copytree(small_dataset / 'prior', renamed / 'prior')
    out = tmp_path / 'out'
    assert pedsem(['replay', str(renamed / 'bag'), '--out', str(out), '--quiet', '--no-record',
                   '--remap', '/cart/ped_tracks:=pedestrians/completed_tracks', '--domain-id', '66']) == 0
    assert _report(out)['counts']['tracks_total'] == _report_counts_from_bag(small_dataset)


def test_remap_file_and_command_line_remaps_combine(tmp_path):
    from pedsem_ros.replay.inputs import ReplayInputError, parse_remaps
    remap_file = tmp_path / 'remap.yaml'
    remap_file.write_text('/ldmrs/cloud: lidar/points\n/cart/odom: /odom\n')
    mapping = parse_remaps(['/amcl_pose:=localization/pose', '/cart/odom:=odom_fused'], remap_file)
    # names are compared without the leading slash; the command line wins over the file
    assert mapping == {'ldmrs/cloud': 'lidar/points', 'cart/odom': 'odom_fused', 'amcl_pose': 'localization/pose'}
    for bad in (['no_separator'], [':=target'], ['source:=']):
        with pytest.raises(ReplayInputError):
            parse_remaps(bad)
    remap_file.write_text('- not a mapping\n')
    with pytest.raises(ReplayInputError):
        parse_remaps([], remap_file)


def test_undecodable_message_in_a_sound_bag_is_counted_and_skipped(small_dataset, tmp_path, capfd):
    """A message whose bytes are not its type, in a container that reads fine, is one rejected
    input of the node that subscribes to it; the replay maps the rest.

    (capfd, not capsys: the events executor needs a real stderr for its fault handler.)
    """
    from pedsem_ros.bag import BagWriter
    root = tmp_path / 'garbage'
    with BagReader(small_dataset / 'bag') as bag, BagWriter(root / 'bag') as writer:
        for index, message in enumerate(bag.messages(raw=True)):
            data = b'\x00\x01\x00\x00' + b'\xff' * 7 if index == 3 else message.msg
            writer.write_raw(message.topic, message.msgtype, data, message.t_ns)
    import shutil
    shutil.copytree(small_dataset / 'prior', root / 'prior')
    out = tmp_path / 'out'
    assert pedsem(['replay', str(root / 'bag'), '--out', str(out), '--quiet']) == 0
    err = capfd.readouterr().err
    assert 'Traceback' not in err
    assert 'that are not a sensor_msgs/msg/PointCloud2 skipped' in err
    report = _report(out)
    assert report['rejected_inputs'] == {'activity_learner_node': {'undecodable': 1}}
    assert 0 < report['counts']['tracks_total'] < _report_counts_from_bag(small_dataset) + 1


def test_a_run_that_fails_after_playing_keeps_what_it_collected(small_dataset, tmp_path):
    """A classifier for which no track moves (a median speed of 10 m/s at least): the run fails
    after the whole replay, at the learning; the recorded bag and a report marked failed are kept."""
    from pedsem_ros.replay.session import ReplayInputError, ReplayOptions, ReplaySession
    params = tmp_path / 'nobody_moves.yaml'
    params.write_text('activity_learner_node:\n  ros__parameters:\n    moving_min_median_speed: 10.0\n')
    out = tmp_path / 'out'
    session = ReplaySession(ReplayOptions(bags=[small_dataset / 'bag'], out=out, params_file=params,
                                          stall_timeout=3.0, progress=False), log=lambda text: None)
    with pytest.raises(ReplayInputError, match='no moving pedestrian tracks'):
        session.run()
    assert not out.exists() and not out.with_name('out.partial').exists()
    report = _failed_report(out)
    assert report['phase'] == 'learn_and_map' and report['error'].startswith('ReplayInputError')
    assert report['simulated_seconds_replayed'] > 800.0            # the 15 minutes were replayed
    assert 'bag/metadata.yaml' in report['outputs']
    assert (out.with_name('out.failed') / 'bag' / 'metadata.yaml').is_file()     # closed ...
    with BagReader(out.with_name('out.failed') / 'bag') as bag:                  # ... and readable
        list(bag.messages())
    with TrackStore(out.with_name('out.failed') / 'tracks.sqlite3') as store:   # closed cleanly
        assert store.integrity_ok()
    # a second failure replaces the first failed output (it is ours), and refuses nothing else
    with pytest.raises(ReplayInputError):
        ReplaySession(session.options, log=lambda text: None).run()
    assert _failed_report(out)['phase'] == 'learn_and_map'


def _first_minute(root: Path, leave_out: tuple[str, ...] = ()) -> Path:
    """The bundled drive's first 60 s (without the camera and the topics ``leave_out``) with its
    prior beside it, as a dataset in ``root``."""
    import shutil

    from pedsem_ros.bag import BagWriter
    with BagReader(DEMO / 'bag') as bag, BagWriter(root / 'bag') as writer:
        start = None
        for message in bag.messages(raw=True):
            start = message.t_ns if start is None else start
            if message.t_ns - start > 60e9:
                break
            if message.topic not in ('camera/image_raw/compressed', 'camera/camera_info', *leave_out):
                writer.write_raw(message.topic, message.msgtype, message.msg, message.t_ns)
    shutil.copytree(DEMO / 'prior', root / 'prior')
    return root


@pytest.mark.skipif(not (DEMO / 'bag' / 'metadata.yaml').exists(), reason='bundled demo bag missing')
def test_a_rerun_under_a_competing_cpu_load_gives_byte_identical_outputs(tmp_path):
    """Replay takes no decision from wall time: with both cores kept busy by other processes the
    same drive gives the same layers, activity grids, tracks and counts, byte for byte."""
    root = _first_minute(tmp_path / 'minute')
    quiet, loaded = tmp_path / 'quiet', tmp_path / 'loaded'
    assert pedsem(['replay', str(root / 'bag'), '--out', str(quiet), '--quiet', '--no-record']) == 0
    hogs = [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(2)]
    try:
        assert pedsem(['replay', str(root / 'bag'), '--out', str(loaded), '--quiet', '--no-record']) == 0
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    assert _report(loaded)['counts'] == _report(quiet)['counts']
    assert _report(loaded)['perception'] == _report(quiet)['perception']
    for name in [*LAYERS, *(f'{layer}_probability' for layer in LAYERS)]:
        assert (loaded / f'{name}.pgm').read_bytes() == (quiet / f'{name}.pgm').read_bytes(), name
    assert (loaded / 'activity.npz').read_bytes() == (quiet / 'activity.npz').read_bytes()
    with TrackStore(quiet / 'tracks.sqlite3') as a, TrackStore(loaded / 'tracks.sqlite3') as b:
        tracks_a, tracks_b = list(a.iter_tracks()), list(b.iter_tracks())
    assert len(tracks_a) == len(tracks_b) > 0
    for x, y in zip(tracks_a, tracks_b):
        assert np.array_equal(x.t, y.t) and np.array_equal(x.xy, y.xy)


@pytest.mark.skipif(not (DEMO / 'bag' / 'metadata.yaml').exists(), reason='bundled demo bag missing')
def test_a_sensor_bag_without_localisation_maps_in_the_odometry_frame(tmp_path, capfd):
    """No localization/pose in the bag: the odometry frame becomes the map frame, automatically
    and said so in the final line and the report; the tracks still come through."""
    root = _first_minute(tmp_path / 'no_localisation', leave_out=('localization/pose',))
    out = tmp_path / 'out'
    assert pedsem(['replay', str(root / 'bag'), '--out', str(out), '--quiet', '--no-record']) == 0
    captured = capfd.readouterr()
    assert 'warning: no localisation: the odometry frame is the map frame' in captured.out
    report = _report(out)
    assert report['warnings'] and 'no localisation' in report['warnings'][0]
    assert report['counts']['tracks_total'] >= 10
    perception = report['perception']
    with BagReader(root / 'bag') as bag:
        scans = sum(1 for _ in bag.messages(topics={'scan'}, raw=True))
    assert perception['detection_messages'] >= scans   # every scan (and cloud) gave its detections
    assert perception['tracked_messages'] >= perception['map_frame_messages'] > 0
    assert perception['completed_tracks_stored'] == report['counts']['tracks_total']
    assert f"{perception['detection_messages']} detection, {perception['tracked_messages']} tracked" in captured.out
    rejected = report.get('rejected_inputs', {}).get('global_frame_node', {})
    assert 'no_localisation' not in rejected and 'stale_localisation' not in rejected, rejected


def test_the_final_line_names_the_most_frequent_rejected_inputs():
    from pedsem_ros.cli.main import _rejected_summary
    report = {'rejected_inputs': {'detector_node': {'wrong_frame': 873, 'empty_scan': 2},
                                  'tracker_node': {'out_of_order': 5, 'no_odometry': 1}}}
    assert _rejected_summary(report) == ('; rejected: detector_node wrong_frame 873, tracker_node out_of_order 5, '
                                         'detector_node empty_scan 2 (+1 more in report.json)')
    assert _rejected_summary({'rejected_inputs': {}}) == ''
