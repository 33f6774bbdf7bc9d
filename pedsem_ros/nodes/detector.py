"""detector_node: pedestrian detection from a LaserScan and/or a multi-layer PointCloud2, verified by a camera.

Subscribes ``scan`` (``sensor_msgs/LaserScan``, frame ``laser_frame``), ``lidar/points``
(``PointCloud2`` with x y z ring, frame ``lidar_frame``), ``camera/image_raw`` (``Image``) and
``camera/image_raw/compressed`` (``CompressedImage``) with ``camera/camera_info``; publishes
``pedestrians/detections`` (``base_link``, docs/interfaces.md "Detections") once per scan and
``pedestrians/detection_markers``. The work is done by
:class:`pedsem_ros.perception.detector.DetectionEngine`; this node converts messages, checks
frames, encodings and stamps, and counts what it rejects (``wrong_frame``, ``empty_scan``,
``bad_scan``, ``bad_encoding``, ``bad_image``, ``bad_camera_info``, ``out_of_order``) and the
scans with no valid return at all (``no_valid_returns``; these are still published, empty).

Without ``use_camera``, or until a ``CameraInfo`` arrives, or while images stop coming for
``camera_timeout`` s, the node runs in laser-only mode (``camera = -1``) and says so in its log.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, LaserScan, PointCloud2
from visualization_msgs.msg import MarkerArray

from pedsem_ros import topics
from pedsem_ros.conversions import markers
from pedsem_ros.conversions.encoding import encode_detections
from pedsem_ros.conversions.image import ImageError, compressed_to_array, image_to_array, to_bgr8
from pedsem_ros.conversions.pointcloud import PointCloudError, pointcloud2_to_array
from pedsem_ros.conversions.time import time_msg_to_sec, to_time_msg
from pedsem_ros.nodes.base import Param, PedsemNode, run_node, share_directory
from pedsem_ros.nodes.qos import SENSOR_QOS, STREAM_QOS
from pedsem_ros.perception.camera_verification import (CameraError, CameraModel, HogVerifier, OutOfOrderError,
                                                       VerificationParams)
from pedsem_ros.perception.detector import (DetectionEngine, LaserDetectorParams, LaserPersonDetector,
                                            LidarDetectorParams, LidarPersonDetector)
from pedsem_ros.perception.leg_classifier import ModelFormatError, TreeEnsembleClassifier
from pedsem_ros.perception.segmentation import ScanError, SegmentationParams, valid_return_mask

__all__ = ['DetectorNode', 'scan_arrays', 'cloud_arrays', 'image_pixels', 'camera_model', 'model_path', 'main']

LEG_MODEL = 'leg_detector.json'
BODY_MODEL = 'body_detector.json'
IMAGE_ENCODINGS = ('bgr8', 'rgb8', 'mono8', '8UC1', '8UC3', 'rgba8', 'bgra8')


class MessageError(ValueError):
    """A message the node cannot use; ``reason`` is the error counter."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


def scan_arrays(msg: LaserScan) -> tuple[np.ndarray, float, float, float, float]:
    """``(ranges m, angle_min rad, angle_increment rad, range_min m, range_max m)`` of a LaserScan."""
    return (np.asarray(msg.ranges, dtype=np.float64), float(msg.angle_min), float(msg.angle_increment),
            float(msg.range_min), float(msg.range_max))


def cloud_arrays(msg: PointCloud2) -> tuple[np.ndarray, np.ndarray]:
    """``(points (M, 3) m, ring (M,))`` of a multi-layer cloud with fields x y z ring."""
    try:
        cloud = pointcloud2_to_array(msg, native=True).reshape(-1)
    except PointCloudError as err:
        raise MessageError('bad_encoding', f'point cloud: {err}') from err
    names = cloud.dtype.names or ()
    missing = [n for n in ('x', 'y', 'z', 'ring') if n not in names]
    if missing:
        raise MessageError('bad_encoding', f'point cloud lacks fields {missing} (has {list(names)})')
    if cloud.dtype['ring'].kind not in 'ui':
        raise MessageError('bad_encoding', f"point cloud field ring must be an integer, got {cloud.dtype['ring']}")
    xyz = np.column_stack((cloud['x'], cloud['y'], cloud['z'])).astype(np.float64)
    return xyz, cloud['ring'].astype(np.int64)


def image_pixels(msg: Image | CompressedImage) -> np.ndarray:
    """8-bit pixels (H, W) or (H, W, 3) BGR of an Image or CompressedImage."""
    try:
        if isinstance(msg, CompressedImage):
            pixels, encoding = compressed_to_array(msg)
        else:
            if msg.encoding not in IMAGE_ENCODINGS:
                raise MessageError('bad_image', f'image encoding {msg.encoding!r} is not one of {IMAGE_ENCODINGS}')
            pixels, encoding = image_to_array(msg), msg.encoding
        if encoding in ('mono8', '8UC1'):
            return pixels.reshape(pixels.shape[0], pixels.shape[1])
        return to_bgr8(pixels, encoding)
    except ImageError as err:
        raise MessageError('bad_image', f'image: {err}') from err


def camera_model(msg: CameraInfo, camera_pose: list[float]) -> CameraModel:
    """Camera model of a CameraInfo and the camera_optical pose [x, y, z, roll, pitch, yaw] in base_link."""
    try:
        return CameraModel.from_camera_info(list(msg.k), list(msg.d), int(msg.width), int(msg.height), camera_pose)
    except (CameraError, ValueError) as err:
        raise MessageError('bad_camera_info', f'camera info: {err}') from err


def model_path(override: str, file_name: str) -> Path:
    """The model file: ``override`` if set, else ``<share>/models/<file_name>``, else the source tree's."""
    if override:
        return Path(override)
    share = share_directory()
    if share is not None and (share / 'models' / file_name).exists():
        return share / 'models' / file_name
    return Path(__file__).resolve().parents[2] / 'models' / file_name


def _pose(value: Any) -> str | None:
    if len(value) != 6 or not all(math.isfinite(v) for v in value):
        return f'{value!r} must be 6 finite numbers [x, y, z, roll, pitch, yaw]'
    return None


def _loadable(file_name: str):
    def check(value: Any) -> str | None:
        try:
            TreeEnsembleClassifier.load(model_path(value, file_name))
        except (OSError, ModelFormatError) as err:
            return f'cannot load model {value!r}: {err}'
        return None
    return check


def _scale_range(value: Any) -> str | None:
    return None if value > 1.0 else f'{value!r} must be > 1'


class DetectorNode(PedsemNode):
    """Pedestrian detector (see the module docstring)."""

    NODE_NAME = 'detector_node'
    CONFIG_NAME = 'detector'
    PARAMETERS = (
        # inputs and frames
        Param('use_laser_scan', True, 'detect in the 2D LaserScan (legs)', read_only=True),
        Param('use_point_cloud', True, 'detect in the multi-layer PointCloud2 (bodies)', read_only=True),
        Param('use_camera', True, 'verify hypotheses with camera images and HOG', read_only=True),
        Param('base_frame', 'base_link', 'frame of the published detections', read_only=True),
        Param('laser_frame', 'laser', 'expected frame_id of the LaserScan', read_only=True),
        Param('lidar_frame', 'lidar', 'expected frame_id of the PointCloud2', read_only=True),
        Param('camera_frame', 'camera_optical', 'expected frame_id of images and CameraInfo', read_only=True),
        Param('laser_pose', [1.9, 0.0, 0.35, 0.0, 0.0, 0.0],
              'laser pose in base_link [x, y, z, roll, pitch, yaw], m and rad', validator=_pose),
        Param('lidar_pose', [1.95, 0.0, 0.9, 0.0, 0.0, 0.0],
              'LIDAR pose in base_link [x, y, z, roll, pitch, yaw], m and rad', validator=_pose),
        Param('camera_pose', [1.8, 0.0, 1.25, -1.5707963267948966, 0.0, -1.5707963267948966],
              'camera_optical pose in base_link [x, y, z, roll, pitch, yaw], m and rad', validator=_pose),
        Param('leg_model_path', '', 'leg model JSON; empty = <share>/models/leg_detector.json',
              validator=_loadable(LEG_MODEL)),
        Param('body_model_path', '', 'body model JSON; empty = <share>/models/body_detector.json',
              validator=_loadable(BODY_MODEL)),
        # laser segmentation and hypotheses
        Param('laser_jump_distance', 0.13, 'laser: break distance between consecutive returns, m', min=0.01, max=2.0),
        Param('laser_jump_distance_per_m', 0.0, 'laser: extra break distance per metre of range, m/m',
              min=0.0, max=0.2),
        Param('laser_max_beam_gap', 2, 'laser: returns more beams apart start a new cluster', min=1, max=50),
        Param('laser_min_points', 3, 'laser: fewest returns in a cluster', min=1, max=100),
        Param('max_cluster_width', 0.6, 'laser: widest cluster classified as a leg, m', min=0.05, max=3.0),
        Param('min_leg_probability', 0.01, 'laser: leg probability below which a cluster is not used',
              min=0.0, max=1.0),
        Param('max_leg_separation', 0.6, 'laser: largest distance between the two legs of a person, m',
              min=0.05, max=2.0),
        Param('single_leg_weight', 0.6, 'laser: score factor of a hypothesis made of one cluster', min=0.0, max=1.0),
        # LIDAR segmentation and hypotheses
        Param('lidar_jump_distance', 0.2, 'LIDAR: break distance between consecutive returns, m', min=0.01, max=2.0),
        Param('lidar_jump_distance_per_m', 0.01, 'LIDAR: extra break distance per metre of range, m/m',
              min=0.0, max=0.2),
        Param('lidar_max_beam_gap', 2, 'LIDAR: returns more beams apart start a new cluster', min=1, max=50),
        Param('lidar_min_points', 2, 'LIDAR: fewest returns in a per-layer cluster', min=1, max=100),
        Param('lidar_angle_increment', 0.004363323129985824, 'LIDAR: horizontal resolution, rad',
              min=0.0001, max=0.1),
        Param('lidar_layer_merge_distance', 0.4, 'LIDAR: clusters of different layers this close are one object, m',
              min=0.05, max=2.0),
        Param('lidar_max_object_width', 1.2, 'LIDAR: widest object classified as a person, m', min=0.1, max=5.0),
        # both
        Param('nms_radius', 0.45, 'hypotheses closer than this are one person, m', min=0.0, max=3.0),
        Param('min_confidence', 0.1, 'detections with a lower confidence are not published', min=0.0, max=1.0),
        # camera verification
        Param('camera_max_time_offset', 0.1, 'largest stamp difference between a scan and its image, s',
              min=0.0, max=1.0),
        Param('camera_timeout', 1.0, 'laser-only mode when no image came for this long, s', min=0.05, max=60.0),
        Param('person_height', 1.7, 'height of the box a person occupies in the image, m', min=0.5, max=2.5),
        Param('person_width', 0.7, 'width of that box, m', min=0.1, max=2.0),
        Param('hog_min_box_height', 48.0, 'boxes lower than this get no camera verdict, px', min=16.0, max=2000.0),
        Param('hog_min_visible_fraction', 0.6, 'boxes with less area in the image get no camera verdict',
              min=0.05, max=1.0),
        Param('hog_scale_step', 1.1, 'step between the person heights searched', min=1.01, max=2.0,
              validator=_scale_range),
        Param('hog_min_scale', 0.8, 'smallest person searched, relative to the expected height', min=0.3, max=1.0),
        Param('hog_max_scale', 1.25, 'largest person searched, relative to the expected height', min=1.0, max=3.0),
        Param('hog_win_stride', 8, 'HOG window stride, px', min=1, max=64),
        Param('hog_hit_threshold', 0.0, 'SVM margin a HOG window needs to count as a hit', min=-2.0, max=5.0),
        Param('hog_max_offset', 0.5, 'largest horizontal offset of a HOG hit from the box centre, box widths',
              min=0.0, max=3.0),
        Param('camera_verified_log_odds', 1.5, 'log-odds added to the score of a verified hypothesis',
              min=0.0, max=10.0),
        Param('camera_rejected_log_odds', -0.5, 'log-odds added to the score of a rejected hypothesis',
              min=-10.0, max=0.0),
        Param('camera_max_verifications', 10, 'hypotheses checked per image at most (best first)', min=0, max=200),
        Param('camera_min_score', 0.05, 'hypotheses with a lower laser score are not checked', min=0.0, max=1.0),
        Param('publish_markers', True, 'publish pedestrians/detection_markers for RViz'),
    )

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(self.NODE_NAME, **kwargs)
        self.processed = 0
        self.engine = self._build_engine()
        self._camera_live = False
        self.pub_detections = self.create_publisher(PointCloud2, topics.DETECTIONS, STREAM_QOS)
        self.pub_markers = self.create_publisher(MarkerArray, topics.DETECTION_MARKERS, STREAM_QOS)
        p = self.params
        if p.use_laser_scan:
            self.create_subscription(LaserScan, topics.SCAN, self._on_scan, SENSOR_QOS)
        if p.use_point_cloud:
            self.create_subscription(PointCloud2, topics.LIDAR_POINTS, self._on_points, SENSOR_QOS, view=True)
        if p.use_camera:
            self.create_subscription(CameraInfo, topics.CAMERA_INFO, self._on_camera_info, SENSOR_QOS)
            self.create_subscription(Image, topics.CAMERA_IMAGE, self._on_image, SENSOR_QOS)
            self.create_subscription(CompressedImage, topics.CAMERA_IMAGE_COMPRESSED, self._on_image, SENSOR_QOS)
            self.get_logger().info('laser-only mode until a CameraInfo and images arrive on '
                                   f'{self.resolve_topic_name(topics.CAMERA_INFO)}')
        else:
            self.get_logger().info('laser-only mode: use_camera is false')
        sources = [name for name, on in (('LaserScan', p.use_laser_scan), ('PointCloud2', p.use_point_cloud)) if on]
        if not sources:
            self.get_logger().warning('use_laser_scan and use_point_cloud are both false: nothing to detect')

    def reset(self) -> None:
        """Forget every per-drive state (scan and image pairing, stamps); used between replayed drives."""
        self.engine = self._build_engine()
        self._camera_live = False

    # ------------------------------------------------------------------ configuration
    def _build_engine(self) -> DetectionEngine:
        p = self.params
        laser = lidar = None
        if p.use_laser_scan:
            seg = SegmentationParams(jump_distance=p.laser_jump_distance, jump_distance_per_m=p.laser_jump_distance_per_m,
                                     max_beam_gap=p.laser_max_beam_gap, min_points=p.laser_min_points)
            laser = LaserPersonDetector(
                TreeEnsembleClassifier.load(model_path(p.leg_model_path, LEG_MODEL)),
                LaserDetectorParams(segmentation=seg, max_cluster_width=p.max_cluster_width,
                                    min_leg_probability=p.min_leg_probability, max_leg_separation=p.max_leg_separation,
                                    single_leg_weight=p.single_leg_weight, nms_radius=p.nms_radius))
        if p.use_point_cloud:
            seg = SegmentationParams(jump_distance=p.lidar_jump_distance, jump_distance_per_m=p.lidar_jump_distance_per_m,
                                     max_beam_gap=p.lidar_max_beam_gap, min_points=p.lidar_min_points)
            lidar = LidarPersonDetector(
                TreeEnsembleClassifier.load(model_path(p.body_model_path, BODY_MODEL)),
                LidarDetectorParams(segmentation=seg, angle_increment=p.lidar_angle_increment,
                                    layer_merge_distance=p.lidar_layer_merge_distance,
                                    max_object_width=p.lidar_max_object_width, nms_radius=p.nms_radius))
        verifier = None
        if p.use_camera:
            verifier = HogVerifier(VerificationParams(
                person_height=p.person_height, person_width=p.person_width, min_box_height=p.hog_min_box_height,
                min_visible_fraction=p.hog_min_visible_fraction, scale_step=p.hog_scale_step,
                min_scale=p.hog_min_scale, max_scale=p.hog_max_scale, win_stride=p.hog_win_stride,
                hit_threshold=p.hog_hit_threshold, max_offset=p.hog_max_offset,
                verified_log_odds=p.camera_verified_log_odds, rejected_log_odds=p.camera_rejected_log_odds,
                max_verifications=p.camera_max_verifications, min_score=p.camera_min_score))
        return DetectionEngine(laser, lidar, p.laser_pose, p.lidar_pose, verifier,
                               max_time_offset=p.camera_max_time_offset, camera_timeout=p.camera_timeout,
                               min_confidence=p.min_confidence)

    def on_parameters_changed(self, names: list[str]) -> None:
        # Rebuild the detectors with the new values; keep the camera model and publish what waits.
        camera = self.engine.camera
        self._publish(self.engine.flush())
        self.engine = self._build_engine()
        self.engine.camera = camera

    # ------------------------------------------------------------------ callbacks
    def _check_frame(self, frame_id: str, expected: str, what: str) -> bool:
        if frame_id != expected:
            self.count_error('wrong_frame', f'{what} in frame {frame_id!r}, expected {expected!r}')
            return False
        return True

    def _on_scan(self, msg: LaserScan) -> None:
        if not self._check_frame(msg.header.frame_id, self.params.laser_frame, 'LaserScan'):
            return
        ranges, angle_min, angle_increment, range_min, range_max = scan_arrays(msg)
        if ranges.size == 0:
            self.count_error('empty_scan', 'LaserScan with no ranges rejected')
            return
        span = angle_min + angle_increment * (ranges.size - 1) - float(msg.angle_max)
        if not abs(span) <= 1.5 * abs(angle_increment):
            self.count_error('bad_scan', f'LaserScan rejected: {ranges.size} ranges do not span angle_min '
                                         f'{angle_min:.4f} .. angle_max {msg.angle_max:.4f} rad at {angle_increment:.6f}')
            return
        if not np.any(valid_return_mask(ranges, range_min, range_max)):
            # Still a scan ("nothing this cycle"), published empty; counted because a blind sensor is news.
            self.count_error('no_valid_returns', 'LaserScan has no valid return (all NaN, inf, 0 or max range)')
        try:
            released = self.engine.process_scan(time_msg_to_sec(msg.header.stamp), ranges, angle_min,
                                                angle_increment, range_min, range_max)
        except ScanError as err:
            self.count_error('bad_scan', f'LaserScan rejected: {err}')
            return
        except OutOfOrderError as err:
            self.count_error('out_of_order', f'LaserScan rejected: {err}')
            return
        self._note_camera_state(time_msg_to_sec(msg.header.stamp))
        self._publish(released)

    def _on_points(self, msg: PointCloud2) -> None:
        if not self._check_frame(msg.header.frame_id, self.params.lidar_frame, 'PointCloud2'):
            return
        try:
            xyz, ring = cloud_arrays(msg)
            if len(xyz) and not np.any(np.all(np.isfinite(xyz), axis=1)):
                self.count_error('no_valid_returns', 'PointCloud2 has no finite point')
            released = self.engine.process_points(time_msg_to_sec(msg.header.stamp), xyz, ring)
        except MessageError as err:
            self.count_error(err.reason, str(err))
            return
        except ScanError as err:
            self.count_error('bad_scan', f'PointCloud2 rejected: {err}')
            return
        except OutOfOrderError as err:
            self.count_error('out_of_order', f'PointCloud2 rejected: {err}')
            return
        self._note_camera_state(time_msg_to_sec(msg.header.stamp))
        self._publish(released)

    def _on_camera_info(self, msg: CameraInfo) -> None:
        if not self._check_frame(msg.header.frame_id, self.params.camera_frame, 'CameraInfo'):
            return
        try:
            model = camera_model(msg, list(self.params.camera_pose))
        except MessageError as err:
            self.count_error(err.reason, str(err))
            return
        first = self.engine.camera is None
        self.engine.camera = model
        if first:
            self.get_logger().info(f'camera info received ({model.width} x {model.height}): camera verification on')

    def _on_image(self, msg: Image | CompressedImage) -> None:
        if not self._check_frame(msg.header.frame_id, self.params.camera_frame, 'image'):
            return
        if self.engine.camera is None:
            return  # no intrinsics yet: laser-only mode (logged at start-up)
        try:
            released = self.engine.add_image(time_msg_to_sec(msg.header.stamp), image_pixels(msg))
        except MessageError as err:
            self.count_error(err.reason, str(err))
            return
        except CameraError as err:
            self.count_error('bad_image', f'image rejected: {err}')
            return
        except OutOfOrderError as err:
            self.count_error('out_of_order', f'image rejected: {err}')
            return
        self._publish(released)

    def _note_camera_state(self, stamp: float) -> None:
        live = self.engine.camera_enabled and self.engine.matcher.camera_active(stamp)
        if live != self._camera_live and self.params.use_camera:
            if live:
                self.get_logger().info('images arriving: detections are camera-verified')
            else:
                self.get_logger().warning(f'no image for {self.params.camera_timeout} s: laser-only mode')
        self._camera_live = live

    # ------------------------------------------------------------------ output
    def _publish(self, released: list[tuple[float, np.ndarray]]) -> None:
        frame = self.params.base_frame
        for stamp, detections in released:
            header_stamp = to_time_msg(stamp)
            self.pub_detections.publish(encode_detections(detections, frame_id=frame, stamp=header_stamp,
                                                         serialized=True))
            self.processed += 1
            if self.params.publish_markers:
                self.pub_markers.publish(self._markers(detections, header_stamp))

    def _markers(self, detections: np.ndarray, stamp) -> MarkerArray:
        frame = self.params.base_frame
        out = []
        xy = np.column_stack((detections['x'], detections['y'])).astype(np.float64)
        for verdict, ns, rgba in ((1, 'verified', (0.1, 0.9, 0.2, 0.8)), (0, 'rejected', (0.9, 0.2, 0.1, 0.6)),
                                  (-1, 'laser_only', (1.0, 0.6, 0.0, 0.7))):
            sel = detections['camera'] == verdict
            if np.any(sel):
                out.append(markers.sphere_list(xy[sel], frame, stamp, ns=ns, scale=0.35, rgba=rgba))
        if len(detections):
            out += markers.texts(xy, [f'{c:.2f}' for c in detections['confidence']], frame, stamp, ns='confidence',
                                 size=0.3, z=1.0)
        return markers.marker_array(out, frame, stamp)

    def on_shutdown(self) -> None:
        self._publish(self.engine.flush())


def main(args: list[str] | None = None) -> int:
    """Console entry point ``detector_node``."""
    return run_node(DetectorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
