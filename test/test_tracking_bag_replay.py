"""A sensor-level simulator bag replayed through the four perception nodes, in process.

detector_node (laser only) -> tracker_node -> global_frame_node -> aggregator_node, on one
executor. The bag (``pedsem_ros.sim.sensor_level``) has a 541-beam LaserScan, drifting odometry,
and a localisation with correlated noise and with frequent jumps and drop-outs. The completed
tracks that come out in ``map`` are checked against ``ground_truth/pedestrians``:

* through the four nodes, with the bag's localisation: the pipeline adds at most 0.5 m to the
  localisation's own error for 97 % of the observations, and most tracks follow one person;
* through the tracker, global-frame and aggregation cores with perfect localisation (fixes from
  ``ground_truth/vehicle``) and detections made from ``ground_truth/pedestrians_base`` (noise,
  misses, clutter): the error of tracking and of the transform alone, with a tight tolerance.
"""
import math
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from sensor_msgs.msg import LaserScan, PointCloud2

from pedsem_ros import topics
from pedsem_ros.bag import BagReader
from pedsem_ros.conversions.encoding import (
    DETECTION_DTYPE,
    decode_completed_tracks,
    decode_ground_truth,
    encode_detections,
)
from pedsem_ros.conversions.time import time_msg_to_sec
from pedsem_ros.core.geometry import Pose2D, quaternion_to_yaw
from pedsem_ros.core.pose_buffer import PlanarPoseBuffer
from pedsem_ros.core.tracks import points_to_tracks
from pedsem_ros.evaluation.track_errors import completed_track_errors
from pedsem_ros.nodes.aggregator import AggregatorNode
from pedsem_ros.nodes.detector import DetectorNode
from pedsem_ros.nodes.global_frame import GlobalFrameNode
from pedsem_ros.nodes.qos import SENSOR_QOS, STREAM_QOS, TRACKS_QOS
from pedsem_ros.nodes.tracker import TrackerNode
from pedsem_ros.perception.aggregation import TrackAggregator
from pedsem_ros.perception.global_frame import GlobalFrameTransformer
from pedsem_ros.perception.tracking import MultiTargetTracker, base_to_odom
from pedsem_ros.testing import Collector

DURATION = 20.0
MAX_RANGE = 25.0


@pytest.fixture(scope='module')
def sim_dataset(tmp_path_factory):
    sensor_level = pytest.importorskip('pedsem_ros.sim.sensor_level')
    root = tmp_path_factory.mktemp('sim') / 'dataset'
    from pedsem_ros.sim.raycast import LaserConfig
    from pedsem_ros.sim.vehicle import LocalisationParams
    # more people than the campus default, and a localisation that jumps and drops out often
    config = sensor_level.SensorSimConfig(
        camera=None, lidar=None, laser=LaserConfig(), compress=False, pedestrians={'arrival_rate_per_min': 40.0},
        localisation=LocalisationParams(jump_rate_per_min=4.0, dropout_rate_per_min=2.0))
    sensor_level.generate_sensor_dataset('campus', root, duration_s=DURATION, seed=3, config=config)
    return root


def _pose(msg) -> Pose2D:
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    return Pose2D(p.x, p.y, float(quaternion_to_yaw(np.array([q.x, q.y, q.z, q.w]))))


@pytest.fixture(scope='module')
def bag_messages(sim_dataset):
    """The bag's messages in order, and the ground truth: people in map, vehicle in map (interpolated)."""
    wanted = (topics.SCAN, topics.ODOM, topics.LOCALIZATION_POSE, topics.GT_PEDESTRIANS,
              topics.GT_PEDESTRIANS_BASE, topics.GT_VEHICLE)
    stream, gt_map = [], []
    vehicle = PlanarPoseBuffer(max_duration=DURATION + 10.0, max_extrapolation=0.0, capacity=int(60 * DURATION) + 100)
    with BagReader(sim_dataset / 'bag') as bag:
        for item in bag.messages(topics=wanted):
            if item.topic == topics.GT_PEDESTRIANS:
                people = decode_ground_truth(item.msg)
                gt_map.append((time_msg_to_sec(item.msg.header.stamp), people['person_id'].astype(np.int64),
                               np.column_stack([people['x'], people['y']]).astype(np.float64)))
            elif item.topic == topics.GT_VEHICLE:
                vehicle.add(time_msg_to_sec(item.msg.header.stamp), _pose(item.msg))
            else:
                stream.append((item.topic, item.msg))
    return stream, gt_map, vehicle


def _localisation_errors(stream, vehicle) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per localisation fix: stamp (s), position error (m), |yaw error| (rad), against the truth."""
    t, dp, dyaw = [], [], []
    for topic, msg in stream:
        if topic != topics.LOCALIZATION_POSE:
            continue
        stamp = time_msg_to_sec(msg.header.stamp)
        truth, fix = vehicle.lookup(stamp), _pose(msg)
        t.append(stamp)
        dp.append(math.hypot(fix.x - truth.x, fix.y - truth.y))
        dyaw.append(abs(math.remainder(fix.yaw - truth.yaw, 2.0 * math.pi)))
    return np.array(t), np.array(dp), np.array(dyaw)


def _excess_over_localisation(tracks, persons, gt_map, vehicle, loc_errors, window):
    """For every observation of a completed track: its error minus the localisation's own error
    there, i.e. the worst fix of the last ``window`` seconds (the fixes the pipeline may have used)
    applied at the person's range: ``|dp| + range * |dyaw|`` (m)."""
    gt_t = np.array([g[0] for g in gt_map])
    lt, ldp, ldyaw = loc_errors
    out = []
    for tr, pid in zip(tracks, persons):
        for t, xy in zip(tr.t, tr.xy):
            j = int(np.argmin(np.abs(gt_t - t)))
            ids, pos = gt_map[j][1], gt_map[j][2]
            if pid < 0 or not (ids == pid).any():
                continue
            true = pos[ids == pid][0]
            veh = vehicle.lookup(t)
            rng = math.hypot(true[0] - veh.x, true[1] - veh.y)
            recent = (lt <= t) & (lt >= t - window)
            if not recent.any():
                recent = lt == lt[lt <= t].max()
            loc = float(np.max(ldp[recent] + rng * ldyaw[recent]))
            out.append(math.hypot(*(xy - true)) - loc)
    return np.array(out)


def _detections_from_ground_truth(msg, rng, fov_deg=110.0, max_range=MAX_RANGE, noise=0.08, p_detect=0.9,
                                  clutter=0.3):
    """What a detector would publish for ``ground_truth/pedestrians_base``: base_link, noisy."""
    people = decode_ground_truth(msg)
    xy = np.column_stack([people['x'], people['y']]).astype(np.float64)
    r = np.hypot(xy[:, 0], xy[:, 1])
    half = math.radians(fov_deg) / 2.0
    visible = (r < max_range) & (r > 0.5) & (np.abs(np.arctan2(xy[:, 1], xy[:, 0])) <= half)
    seen = xy[visible][rng.random(int(visible.sum())) < p_detect]
    seen = seen + rng.normal(0.0, noise, seen.shape)
    n_c = rng.poisson(clutter)
    rc, ac = rng.uniform(1.0, max_range, n_c), rng.uniform(-half, half, n_c)
    det_xy = np.concatenate([seen, np.column_stack([rc * np.cos(ac), rc * np.sin(ac)])])
    det = np.zeros(len(det_xy), dtype=DETECTION_DTYPE)
    det['x'], det['y'] = det_xy[:, 0], det_xy[:, 1]
    det['score'] = det['confidence'] = np.concatenate([rng.uniform(0.7, 1.0, len(seen)), rng.uniform(0.6, 0.9, n_c)])
    det['n_layers'], det['camera'] = 1, -1
    return encode_detections(det, frame_id='base_link', stamp=msg.header.stamp)


def test_bag_through_detector_tracker_global_frame_aggregator(ros, bag_messages, tmp_path):
    models = Path(__file__).resolve().parents[1] / 'models' / 'leg_detector.json'
    if not models.exists():
        pytest.skip(f'no trained leg model at {models}')
    detector = ros.add(DetectorNode(context=ros.context, parameter_overrides=[
        Parameter('use_point_cloud', value=False), Parameter('use_camera', value=False),
        Parameter('leg_model_path', value=str(models))]))
    tracker = ros.add(TrackerNode(context=ros.context, parameter_overrides=[  # one sensor: the laser
        Parameter('reorder_window', value=0.0)]))
    # wall-clock idle flushes well above any stall of the replay on a loaded machine
    gf = ros.add(GlobalFrameNode(context=ros.context, parameter_overrides=[Parameter('idle_flush_time', value=3.0)]))
    agg = ros.add(AggregatorNode(context=ros.context, parameter_overrides=[
        Parameter('store_path', value=str(tmp_path / 'tracks.sqlite')), Parameter('idle_flush_time', value=3.0)]))
    helper = ros.node('replay')
    pub_scan = helper.create_publisher(LaserScan, topics.SCAN, SENSOR_QOS)
    pub_odom = helper.create_publisher(Odometry, topics.ODOM, SENSOR_QOS)
    pub_loc = helper.create_publisher(PoseWithCovarianceStamped, topics.LOCALIZATION_POSE, STREAM_QOS)
    completed = Collector()
    helper.create_subscription(PointCloud2, topics.COMPLETED_TRACKS, completed, TRACKS_QOS)
    assert ros.spin_until(lambda: pub_scan.get_subscription_count() > 0 and pub_odom.get_subscription_count() > 1
                          and pub_loc.get_subscription_count() > 0)
    # the first scan is repeated until it comes through: the engine's helper must be up first, or
    # the repeats pile up in it while it starts (and are dropped as engine_busy)
    assert detector.wait_for_engine(timeout=60.0)
    stream, gt_map, vehicle = bag_messages
    first = {topics.ODOM: True, topics.SCAN: True}
    odom_sent, odom_unconfirmed = 0.0, 0

    def odometry_delivered():
        # both nodes hold the newest odometry sent (waited on before anything that needs it, and
        # at least every 4 messages: the SENSOR QoS keeps 5)
        assert ros.spin_until(lambda: tracker.odometry.newest >= odom_sent - 1e-6
                              and gf.core.odometry.newest >= odom_sent - 1e-6)

    def repeat_until(pub, msg, condition):
        # best-effort messages are lost until discovery completes on both sides: repeat the first
        # one until it arrives (the duplicates are counted as out of order and ignored)
        for _ in range(200):
            pub.publish(msg)
            ros.spin_for(0.02)
            if condition():
                return
        raise AssertionError('the first best-effort message never arrived')

    for topic, msg in stream:
        if topic == topics.GT_PEDESTRIANS_BASE:
            continue
        if topic == topics.ODOM:
            if first[topic]:
                first[topic] = False
                repeat_until(pub_odom, msg, lambda: len(tracker.odometry) and len(gf.core.odometry))
                continue
            pub_odom.publish(msg)
            odom_sent, odom_unconfirmed = time_msg_to_sec(msg.header.stamp), odom_unconfirmed + 1
            if odom_unconfirmed >= 4:
                odometry_delivered()
                odom_unconfirmed = 0
            continue
        if odom_unconfirmed:
            odometry_delivered()
            odom_unconfirmed = 0
        if topic == topics.LOCALIZATION_POSE:
            n = gf.core.counts['fixes_resolved'] + len(gf.core._pending_fixes)
            pub_loc.publish(msg)
            assert ros.spin_until(lambda: gf.core.counts['fixes_resolved'] + len(gf.core._pending_fixes) > n)
        else:
            n_det, n_trk = detector.processed, tracker.processed + len(tracker._held)
            if first[topic]:
                first[topic] = False
                repeat_until(pub_scan, msg, lambda: detector.processed > n_det)
            else:
                pub_scan.publish(msg)
            # the scan went through the detector, and its detections reached the tracker
            assert ros.spin_until(lambda: detector.processed > n_det and tracker.processed + len(tracker._held) > n_trk)
    # the input stops: the global frame decides what it holds, the aggregator completes the rest
    assert ros.spin_until(lambda: gf.core.pending == 0 and not agg.core.open_track_ids and not agg.republishing,
                          timeout=15.0)

    def received():
        return {tr.track_id: tr for m in completed.messages for tr in points_to_tracks(decode_completed_tracks(m))}

    assert ros.spin_until(lambda: len(received()) == len(agg.store))   # every stored track delivered
    tracks = received()
    assert len(tracks) >= 10 and len(agg.store) == len(tracks)
    res = completed_track_errors(list(tracks.values()), gt_map, threshold=5.0, max_offset=1e-3)
    summary = res.summary()
    # the fixes the pipeline may have used: up to max_localisation_age + max_hold_time old
    window = gf.params.max_localisation_age + gf.params.max_hold_time
    excess = _excess_over_localisation(list(tracks.values()), res.matched_person, gt_map, vehicle,
                                       _localisation_errors(stream, vehicle), window)
    # Stated tolerance: the pipeline adds at most 0.5 m to the localisation's own error (worst fix it
    # may have used, at that person's range) for 97 % of the observations; the rest are identity
    # swaps inside walking groups. Most tracks follow a single person.
    assert len(excess) == summary['points'] and np.percentile(excess, 97) < 0.5, summary
    assert summary['median_purity'] > 0.95
    # every completed track follows a person, or is static (a pole the leg detector took for legs:
    # the learner's track classification removes those, as in the paper)
    static = np.array([np.median(tr.speed) < 0.2 for tr in tracks.values()])
    assert ((res.matched_person >= 0) | static).all() and static.sum() <= 2
    # the bag's localisation did jump (or drop out), and the node dealt with it
    assert gf.core.counts['jumps'] + gf.core.counts['jumps_rejected'] >= 1
    assert gf.core.counts['released_dead_reckoned'] > 0
    # counted, expected reasons only (the repeated first messages; messages without a usable fix)
    assert detector.error_counts.keys() <= {'out_of_order'}
    assert tracker.error_counts.keys() <= {'odometry_out_of_order'}
    assert gf.error_counts.keys() <= {'odometry_out_of_order', 'no_localisation', 'stale_localisation'}
    assert agg.error_counts == {}


def test_same_bag_with_perfect_localisation_isolates_tracking_and_transform_error(bag_messages):
    """The cores alone, message by message, with fixes from ground_truth/vehicle at the bag's fix stamps."""
    stream, gt_map, vehicle = bag_messages
    rng = np.random.default_rng(0)                 # the same detections as the node test
    odom = PlanarPoseBuffer(max_duration=10.0, max_extrapolation=0.05)
    trk, gf, agg = MultiTargetTracker(), GlobalFrameTransformer(), TrackAggregator()
    done = []

    def consume(released):
        for r in released:
            done.extend(c.track for c in agg.update(r.stamp, r.rows))

    for topic, msg in stream:
        if topic == topics.SCAN:
            continue
        t = time_msg_to_sec(msg.header.stamp)
        if topic == topics.ODOM:
            odom.add(t, _pose(msg))
            gf.add_odometry(t, _pose(msg))
        elif topic == topics.LOCALIZATION_POSE:
            gf.add_localisation(t, vehicle.lookup(t))
        else:
            from pedsem_ros.conversions.encoding import decode_detections
            det = decode_detections(_detections_from_ground_truth(msg, rng))
            xy = np.column_stack([det['x'], det['y']]).astype(np.float64)
            p = odom.lookup(t)
            gf.add_tracks(t, trk.step(t, base_to_odom(xy, p.x, p.y, p.yaw), confidence=det['confidence'],
                                      ranges=np.hypot(xy[:, 0], xy[:, 1])))
        consume(gf.process())
    consume(gf.process(force=True))
    done.extend(c.track for c in agg.flush())
    res = completed_track_errors(done, gt_map, threshold=1.0, max_offset=1e-3)
    summary = res.summary()
    assert summary['tracks'] >= 20
    # Stated tolerance without localisation error: median 0.12 m, 95 % within 0.3 m and 98 % within
    # 0.5 m (8 cm detection noise, filter lag when a person turns, odometry drift between 8 Hz
    # fixes); the last 1-2 % are identity swaps between people walking side by side in a group.
    assert summary['median_m'] < 0.12 and summary['p95_m'] < 0.3, summary
    assert np.percentile(res.errors, 98) < 0.5 and summary['median_purity'] > 0.95, summary
    assert gf.counts['jumps'] == 0 and gf.counts['jumps_rejected'] == 0
