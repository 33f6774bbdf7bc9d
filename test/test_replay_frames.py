"""The replay's output bag carries /tf and /tf_static, so every frame it uses chains to ``map``:
odom -> base_link from the odometry the graph was given, map -> odom as the global frame used
it, base_link -> sensors from the detector's poses."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pedsem_ros.bag import BagReader, BagWriter
from pedsem_ros.cli.main import main as pedsem
from pedsem_ros.conversions.encoding import decode_tracks
from pedsem_ros.conversions.time import time_msg_to_sec
from pedsem_ros.core.geometry import Pose2D, quaternion_to_yaw
from pedsem_ros.replay.frames import odometry_transform, sensor_transforms, tf_message

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / 'bags' / 'demo_campus'


def test_tf_message_is_the_bytes_rosbags_writes_and_round_trips():
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    transforms = sensor_transforms(1_700_000_000_250_000_000, 'base_link',
                                   [('/laser', [1.9, 0.0, 0.35, 0.0, 0.0, math.pi / 2]),
                                    ('camera_optical', [1.8, 0.1, 1.25, -math.pi / 2, 0.0, -math.pi / 2])])
    transforms.append((5, '/odom', 'base_link_with_a_longer_name', (1.0, -2.0, 0.0), (0.0, 0.0, 0.0, 1.0)))
    data = tf_message(transforms)
    msg = store.deserialize_cdr(data, 'tf2_msgs/msg/TFMessage')
    assert store.serialize_cdr(msg, 'tf2_msgs/msg/TFMessage').tobytes() == data   # padding and all
    first, second, third = msg.transforms
    assert (first.header.frame_id, first.child_frame_id) == ('base_link', 'laser')
    assert (first.header.stamp.sec, first.header.stamp.nanosec) == (1_700_000_000, 250_000_000)
    assert first.transform.translation.x == 1.9 and first.transform.translation.z == 0.35
    q = first.transform.rotation
    assert quaternion_to_yaw(np.array([q.x, q.y, q.z, q.w])) == pytest.approx(math.pi / 2)
    assert second.child_frame_id == 'camera_optical' and second.transform.translation.y == 0.1
    assert (third.header.frame_id, third.child_frame_id, third.header.stamp.nanosec) == (
        'odom', 'base_link_with_a_longer_name', 5)
    assert (third.transform.translation.x, third.transform.translation.y, third.transform.rotation.w) == (1.0, -2.0, 1.0)


@pytest.fixture(scope='module')
def replayed(tmp_path_factory) -> tuple[Path, Path]:
    """40 s of the demo drive (LIDAR, laser, odometry, localisation) replayed with recording."""
    import shutil
    root = tmp_path_factory.mktemp('frames')
    with BagReader(DEMO / 'bag') as bag, BagWriter(root / 'drive' / 'bag') as writer:
        for message in bag.messages(raw=True):
            if message.t_ns - bag.start_ns > 40e9:
                break
            if not message.topic.startswith(('camera/', 'ground_truth/')):
                writer.write_raw(message.topic, message.msgtype, message.msg, message.t_ns)
    shutil.copytree(DEMO / 'prior', root / 'drive' / 'prior')
    out = root / 'out'
    assert pedsem(['replay', str(root / 'drive' / 'bag'), '--out', str(out), '--quiet', '--domain-id', '77']) == 0
    return root / 'drive' / 'bag', out / 'bag'


@pytest.mark.skipif(not (DEMO / 'bag' / 'metadata.yaml').exists(), reason='bundled demo bag missing')
def test_every_frame_of_the_output_bag_chains_to_map(replayed):
    _, recorded = replayed
    edges: dict[str, str] = {}   # child -> parent
    frames: set[str] = set()
    with BagReader(recorded) as bag:
        topics = bag.topics()
        assert topics['/tf'][0] == 'tf2_msgs/msg/TFMessage' and topics['/tf_static'][1] == 1
        for message in bag.messages():
            if message.topic in ('/tf', '/tf_static'):
                for t in message.msg.transforms:
                    edges[t.child_frame_id] = t.header.frame_id
                continue
            header = getattr(message.msg, 'header', None)
            if header is not None:
                frames.add(header.frame_id)
            for marker in getattr(message.msg, 'markers', []):
                frames.add(marker.header.frame_id)
    frames.discard('')
    assert {'base_link', 'odom', 'map'} <= frames
    assert {'laser', 'lidar'} <= set(edges)           # the sensors the detector used
    for frame in frames | set(edges):
        seen, node = [frame], frame
        while node != 'map':
            assert node in edges, f'{frame}: no transform from {node} towards map ({seen})'
            node = edges[node]
            seen.append(node)
            assert len(seen) < 10, seen


@pytest.mark.skipif(not (DEMO / 'bag' / 'metadata.yaml').exists(), reason='bundled demo bag missing')
def test_the_transforms_are_the_poses_the_graph_used(replayed):
    played, recorded = replayed
    with BagReader(played) as bag:
        odometry = [odometry_transform(m.msg) for m in bag.messages(topics={'odom'})]
    odom_tf, map_odom, tracked, tracked_map = [], [], {}, {}
    with BagReader(recorded) as bag:
        for message in bag.messages(topics={'/tf', '/pedestrians/tracked', '/pedestrians/tracked_map'}):
            if message.topic == '/tf':
                for t in message.msg.transforms:
                    stamp = t.header.stamp.sec * 1_000_000_000 + t.header.stamp.nanosec
                    tr, q = t.transform.translation, t.transform.rotation
                    pose = (stamp, t.header.frame_id, t.child_frame_id, (tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w))
                    (odom_tf if t.header.frame_id == 'odom' else map_odom).append(pose)
            else:
                rows = decode_tracks(message.msg)
                target = tracked if message.topic.endswith('tracked') else tracked_map
                target[round(time_msg_to_sec(message.msg.header.stamp), 6)] = rows
    # odom -> base_link: exactly the odometry, message for message
    assert len(odom_tf) == len(odometry) > 1000
    for mine, theirs in zip(odom_tf, odometry):
        assert mine[:3] == theirs[:3]
        np.testing.assert_allclose(mine[3] + mine[4], theirs[3] + theirs[4], atol=1e-12)
    # map -> odom: applied to a tracked position in odom it gives that track's position in map
    assert map_odom and all(t[1:3] == ('map', 'odom') for t in map_odom)
    stamps = np.array([t[0] * 1e-9 for t in map_odom])
    errors = []
    for stamp, rows in tracked_map.items():
        if stamp not in tracked:
            continue
        i = int(np.searchsorted(stamps, stamp + 1e-6, side="right")) - 1   # float64 s: 0.2 us steps
        assert i >= 0
        _, _, _, (x, y, _), q = map_odom[i]
        pose = Pose2D(x, y, float(quaternion_to_yaw(np.array(q))))
        odom_rows = {int(r['track_id']): r for r in tracked[stamp]}
        for row in rows:
            source = odom_rows.get(int(row['track_id']))
            if source is not None:
                expected = pose.apply(np.array([[source['x'], source['y']]], dtype=np.float64))[0]
                errors.append(math.hypot(expected[0] - row['x'], expected[1] - row['y']))
    assert len(errors) > 100
    assert max(errors) < 1e-3     # float32 rows


@pytest.mark.skipif(not (DEMO / 'bag' / 'metadata.yaml').exists(), reason='bundled demo bag missing')
def test_the_shipped_foxglove_layout_shows_what_the_bag_holds(replayed):
    import json
    layout = json.loads((REPO / 'config' / 'foxglove_layout.json').read_text())
    panels = layout['configById']
    assert {layout['layout']['first'], layout['layout']['second']} <= set(panels)
    with BagReader(replayed[1]) as bag:
        recorded = set(bag.topics())
        frames = {t.child_frame_id for m in bag.messages(topics={'/tf', '/tf_static'}) for t in m.msg.transforms}
    shown = set(panels['3D!pedsem']['topics']) | {panels['RawMessages!summary']['topicPath']}
    assert shown <= recorded, shown - recorded
    assert panels['3D!pedsem']['followTf'] in frames
