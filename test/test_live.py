"""``pedsem live``: the golf-cart parameter file fits the nodes, and a live graph maps tracks it is
sent, then keeps its store and maps over a Ctrl-C."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from pedsem_ros.live import NODES, node_class

REPO = Path(__file__).resolve().parents[1]
GOLF_CART = REPO / 'config' / 'golf_cart.yaml'


EXAMPLES = sorted((REPO / 'config' / 'examples').glob('*.yaml'))


@pytest.mark.parametrize('path', [GOLF_CART, *EXAMPLES], ids=lambda p: p.name)
def test_shipped_vehicle_parameters_are_declared_with_the_right_types(path):
    from pedsem_ros.nodes.param_file import check_params_file
    document = yaml.safe_load(path.read_text())
    classes = {node_class(role).NODE_NAME: node_class(role) for role in NODES}
    check_params_file(path, classes.values())
    assert set(document) <= set(classes), 'sections named as the nodes'
    if path == GOLF_CART:
        assert set(document) == set(classes), 'one section per node'
    for node_name, section in document.items():
        declared = {p.name: p for p in classes[node_name].PARAMETERS}
        for name, value in section['ros__parameters'].items():
            assert name in declared, f'{node_name}.{name} is not a parameter of the node'
            spec = declared[name]
            assert type(value) is type(spec.default), f'{node_name}.{name} must be a {type(spec.default).__name__}'
            assert spec.check(value) is None, f'{node_name}.{name} = {value!r}: {spec.check(value)}'


@pytest.fixture
def live_params(tmp_path) -> tuple[Path, Path]:
    """golf_cart.yaml as shipped, a data directory under tmp_path with a campus prior in prior/."""
    import shutil

    from pedsem_ros.sim.track_level import generate_track_dataset
    dataset = tmp_path / 'dataset'
    generate_track_dataset('campus', dataset, duration_s=900.0, seed=4)
    shutil.copytree(dataset / 'prior', tmp_path / 'var' / 'prior')
    return GOLF_CART, dataset


def test_live_graph_maps_received_tracks_and_survives_ctrl_c(live_params, tmp_path, ros):
    from sensor_msgs.msg import PointCloud2

    from pedsem_ros import topics
    from pedsem_ros.bag import BagReader
    from pedsem_ros.nodes.qos import TRACKS_QOS
    from pedsem_ros.perception.track_store import TrackStore
    params, dataset = live_params
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               AMENT_PREFIX_PATH=sys.prefix)
    log = open(tmp_path / 'live.log', 'w')
    proc = subprocess.Popen([sys.executable, '-m', 'pedsem_ros.cli.main', 'live', '--params', str(params),
                             '--data-dir', str(tmp_path / 'var')], env=env, stdout=log, stderr=subprocess.STDOUT)
    try:
        node = ros.node('track_source')
        publisher = node.create_publisher(PointCloud2, topics.COMPLETED_TRACKS, TRACKS_QOS)
        assert ros.spin_until(lambda: publisher.get_subscription_count() >= 1, timeout=60), \
            (tmp_path / 'live.log').read_text()
        with BagReader(dataset / 'bag') as bag:
            for message in bag.messages():
                publisher.publish(message.msg)
                ros.executor.spin_once(timeout_sec=0.001)
        saved = tmp_path / 'var' / 'semantic_map'
        deadline = time.monotonic() + 180
        while not (saved / 'path.yaml').exists() and time.monotonic() < deadline and proc.poll() is None:
            ros.executor.spin_once(timeout_sec=0.1)
        assert (saved / 'path.yaml').exists(), (tmp_path / 'live.log').read_text()[-3000:]
        first_save = (saved / 'path.yaml').stat().st_mtime_ns
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        log.close()
    output = (tmp_path / 'live.log').read_text()
    assert 'Traceback' not in output
    for name in ('path', 'entrance_exit', 'crossing', 'sidewalk'):
        assert (saved / f'{name}.yaml').exists() and (saved / f'{name}_probability.pgm').exists()
    assert (saved / 'semantic_map.png').exists()
    assert (saved / 'path.yaml').stat().st_mtime_ns >= first_save  # saved again at shutdown
    with TrackStore(tmp_path / 'var' / 'completed_tracks.sqlite') as store:
        assert store.integrity_ok()


@pytest.mark.skipif(not (REPO / 'bags' / 'demo_campus' / 'bag' / 'metadata.yaml').exists(),
                    reason='bundled demo bag missing')
@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['sigint', 'sigterm'])
def test_a_signal_mid_drive_stores_the_open_tracks_and_exits_cleanly(tmp_path, ros, signum):
    """SIGINT or SIGTERM in the middle of a drive: the tracks are stored, the store is closed,
    every node is destroyed, exit 0 and not a line of traceback. (test_shutdown.py
    checks, in process, that every stage's pending work reaches the store, with the detection
    engine in its helper and in the node's process.)"""
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import LaserScan, PointCloud2

    from pedsem_ros import topics
    from pedsem_ros.bag import BagReader
    from pedsem_ros.nodes.qos import SENSOR_QOS, STREAM_QOS
    from pedsem_ros.perception.track_store import TrackStore
    from pedsem_ros.testing import Collector
    store = tmp_path / 'tracks.sqlite'
    params = tmp_path / 'params.yaml'
    params.write_text(yaml.safe_dump({
        'detector_node': {'ros__parameters': {'use_point_cloud': False, 'use_camera': False}},
        'aggregator_node': {'ros__parameters': {'store_path': str(store), 'idle_flush_time': 600.0}},
        'global_frame_node': {'ros__parameters': {'idle_flush_time': 600.0}}}))
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               AMENT_PREFIX_PATH=sys.prefix)
    log_path = tmp_path / 'live.log'
    with open(log_path, 'w') as log:
        proc = subprocess.Popen([sys.executable, '-m', 'pedsem_ros.cli.main', 'live', '--params', str(params),
                                 '--nodes', 'detector', 'tracker', 'global_frame', 'aggregator'],
                                env=env, stdout=log, stderr=subprocess.STDOUT)
        try:
            node = ros.node('drive')
            classes = {topics.SCAN: LaserScan, topics.ODOM: Odometry, topics.LOCALIZATION_POSE: PoseWithCovarianceStamped}
            pubs = {t: node.create_publisher(c, t, STREAM_QOS if c is PoseWithCovarianceStamped else SENSOR_QOS)
                    for t, c in classes.items()}
            detections = Collector()   # the live detector publishes one message per scan it takes
            node.create_subscription(PointCloud2, topics.DETECTIONS, detections, STREAM_QOS, raw=True)
            assert ros.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()), timeout=60), \
                log_path.read_text()
            with BagReader(REPO / 'bags' / 'demo_campus' / 'bag') as bag:
                stream = []
                for message in bag.messages(topics=set(classes), raw=True):
                    if stream and message.t_ns - stream[0][0] > 40e9:   # people are in view and tracked then
                        break
                    stream.append((message.t_ns, message.topic, message.msg))
            first_scan = next(data for _, topic, data in stream if topic == topics.SCAN)
            # A best-effort reader misses what comes before it has matched the writer: the first
            # scan again until the graph detects in it.
            for _ in range(100):
                pubs[topics.SCAN].publish(first_scan)
                if ros.spin_until(lambda: len(detections) > 0, timeout=0.2):
                    break
            assert len(detections) > 0, log_path.read_text()[-3000:]
            scans = len(detections)
            for _, topic, data in stream:
                if data is first_scan:
                    continue
                pubs[topic].publish(data)
                if topic == topics.SCAN:
                    scans += 1
                    # flow control on the graph's output: at most 10 scans (0.7 s) ahead of the detector
                    assert ros.spin_until(lambda: len(detections) >= scans - 10, timeout=30), log_path.read_text()[-3000:]
                else:
                    ros.executor.spin_once(timeout_sec=0)
            proc.send_signal(signum)
            assert proc.wait(timeout=60) == 0, log_path.read_text()[-3000:]
        finally:
            if proc.poll() is None:
                proc.kill()
    output = log_path.read_text()
    assert 'Traceback' not in output and 'RCLError' not in output, output[-3000:]
    assert f'{signal.Signals(signum).name}: flushing every node in pipeline order' in output
    import re
    flushed = re.search(r'shutdown: (\d+) open tracks completed and stored; the store holds (\d+) tracks', output)
    assert flushed is not None, output[-3000:]
    # How many tracks are still open at the signal depends on how far behind a loaded machine
    # lets the live graph fall; test_shutdown.py pins that every open one is stored.
    assert int(flushed.group(2)) >= max(1, int(flushed.group(1)))
    with TrackStore(store) as opened:
        assert opened.integrity_ok() and len(opened) == int(flushed.group(2))


@pytest.mark.parametrize('form', ['--params', '--ros-args'])
def test_golf_cart_config_as_shipped_runs_without_a_prior_and_writes_only_into_the_data_dir(tmp_path, ros, form):
    """``--params config/golf_cart.yaml`` or ``--ros-args --params-file ...`` with a fresh HOME:
    the paths land in ~/.local/share/pedsem, the missing prior is one line (no mapper), Ctrl-C exits 0."""
    from sensor_msgs.msg import PointCloud2

    from pedsem_ros import topics
    from pedsem_ros.nodes.qos import TRACKS_QOS
    home, cwd = tmp_path / 'home', tmp_path / 'cwd'
    home.mkdir()
    cwd.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ('XDG_DATA_HOME', 'ROS_LOG_DIR', 'ROS_HOME')}
    env.update(HOME=str(home), ROS_DOMAIN_ID=str(ros.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               AMENT_PREFIX_PATH=sys.prefix)
    log_path = tmp_path / 'live.log'
    with open(log_path, 'w') as log:
        args = (['--params', str(GOLF_CART)] if form == '--params' else
                ['--ros-args', '--params-file', str(GOLF_CART), '-p', 'aggregator_node:timeout:=3.0'])
        proc = subprocess.Popen([sys.executable, '-m', 'pedsem_ros.cli.main', 'live', *args],
                                env=env, cwd=cwd, stdout=log, stderr=subprocess.STDOUT)
        try:
            node = ros.node('probe')
            publisher = node.create_publisher(PointCloud2, topics.COMPLETED_TRACKS, TRACKS_QOS)
            assert ros.spin_until(lambda: publisher.get_subscription_count() >= 1, timeout=60), log_path.read_text()
            assert node.count_subscribers(topics.ACTIVITY_LAYERS) == 0   # no semantic mapper
            proc.send_signal(signal.SIGINT)
            assert proc.wait(timeout=60) == 0, log_path.read_text()
        finally:
            if proc.poll() is None:
                proc.kill()
    output = log_path.read_text()
    assert 'Traceback' not in output
    assert output.count('no road prior') == 1, output
    data = home / '.local' / 'share' / 'pedsem'
    created = [p for p in home.rglob('*') if p.is_file()]
    assert created and all(data in p.parents for p in created), created
    assert (data / 'completed_tracks.sqlite').exists()
    assert not any(cwd.iterdir())
