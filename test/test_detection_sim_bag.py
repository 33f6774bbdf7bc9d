"""Detection on the bundled sensor-level simulator bag: messages in, detections scored against ground truth."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pedsem_ros import topics
from pedsem_ros.bag import BagReader
from pedsem_ros.conversions.encoding import decode_ground_truth
from pedsem_ros.conversions.time import time_msg_to_sec
from pedsem_ros.evaluation.detection_metrics import precision_recall
from pedsem_ros.nodes.detector import DetectorNode, camera_model, cloud_arrays, image_pixels
from pedsem_ros.perception.camera_verification import HogVerifier
from pedsem_ros.perception.detector import DetectionEngine, LidarPersonDetector
from pedsem_ros.perception.leg_classifier import TreeEnsembleClassifier

REPO = Path(__file__).resolve().parents[1]
BAG = REPO / 'bags' / 'demo_campus' / 'bag'
DEFAULTS = {p.name: p.default for p in DetectorNode.PARAMETERS}


def test_lidar_and_camera_on_the_demo_bag():
    if not BAG.exists() or not (REPO / 'models' / 'body_detector.json').exists():
        pytest.skip('demo bag or body model missing')
    wanted = [topics.LIDAR_POINTS, topics.CAMERA_IMAGE_COMPRESSED, topics.CAMERA_INFO, topics.GT_PEDESTRIANS_BASE]
    engine = DetectionEngine(lidar=LidarPersonDetector(TreeEnsembleClassifier.load(REPO / 'models' /
                                                                                   'body_detector.json')),
                             lidar_pose=DEFAULTS['lidar_pose'], verifier=HogVerifier(),
                             max_time_offset=DEFAULTS['camera_max_time_offset'], min_confidence=0.5)
    released, gt_t, gt = [], [], []
    with BagReader(BAG) as bag:
        start = bag.start_ns + int(50e9)  # 20 s in the busy part of the drive
        for m in bag.messages(wanted, start_ns=start, stop_ns=start + int(20e9)):
            stamp = time_msg_to_sec(m.msg.header.stamp)
            if m.topic == topics.GT_PEDESTRIANS_BASE:
                gt_t.append(stamp)
                gt.append(decode_ground_truth(m.msg))
            elif m.topic == topics.CAMERA_INFO:
                if engine.camera is None:
                    engine.camera = camera_model(m.msg, DEFAULTS['camera_pose'])
            elif m.topic == topics.LIDAR_POINTS:
                released += engine.process_points(stamp, *cloud_arrays(m.msg))
            else:
                released += engine.add_image(stamp, image_pixels(m.msg))
    released += engine.flush()
    assert len(released) >= 240  # 12.5 Hz for 20 s, every cloud answered
    gt_t = np.asarray(gt_t)
    cam_x = DEFAULTS['camera_pose'][0]

    def in_camera_view(xy):  # the camera's 60 deg view, 10 m
        d = xy - [cam_x, 0.0]
        return (np.hypot(d[:, 0], d[:, 1]) <= 10.0) & (np.abs(np.arctan2(d[:, 1], d[:, 0])) <= math.radians(30))

    det_f, det_xy, det_s, gt_f, gt_xy = [], [], [], [], []
    verdicts = []
    for k, (stamp, det) in enumerate(released):
        g = gt[int(np.argmin(np.abs(gt_t - stamp)))]  # GT at the laser rate: nearest within 1/30 s
        g_xy = np.column_stack((g['x'], g['y'])).astype(np.float64)
        g_xy = g_xy[in_camera_view(g_xy)]
        xy = np.column_stack((det['x'], det['y'])).astype(np.float64)
        keep = in_camera_view(xy)
        det_f.append(np.full(int(keep.sum()), k))
        det_xy.append(xy[keep])
        det_s.append(det['confidence'][keep].astype(np.float64))
        gt_f.append(np.full(len(g_xy), k))
        gt_xy.append(g_xy)
        verdicts.append(det['camera'])
    pr = precision_recall(np.concatenate(det_f), np.concatenate(det_xy), np.concatenate(det_s),
                          np.concatenate(gt_f), np.concatenate(gt_xy), radius=0.5, threshold=0.5)
    verdicts = np.concatenate(verdicts)
    assert pr.tp + pr.fn >= 200, 'people were in front of the cart'
    assert pr.precision >= 0.85 and pr.recall >= 0.75
    assert np.sum(verdicts == 1) >= 10, 'the camera verified some of them'
