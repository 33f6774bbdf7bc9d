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
import threading
from pathlib import Path
from typing import Any

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, LaserScan, PointCloud2
from visualization_msgs.msg import MarkerArray

from pedsem_ros import topics
from pedsem_ros.conversions import cdr, markers
from pedsem_ros.conversions.encoding import encode_detections
from pedsem_ros.conversions.image import ImageError, image_to_array
from pedsem_ros.conversions.time import same_frame, time_msg_to_sec, to_time_msg
from pedsem_ros.nodes.base import Param, PedsemNode, run_node, share_directory
from pedsem_ros.nodes.qos import SENSOR_QOS, STREAM_QOS
from pedsem_ros.perception.camera_verification import CameraError, CameraModel
from pedsem_ros.perception.detection_worker import (
    DetectionJobRunner,
    DetectionWorker,
    JobResult,
    MessageError,
    cloud_points,
    cloud_xyz_ring,
    detection_pixels,
)
from pedsem_ros.perception.detector import DetectionEngine
from pedsem_ros.perception.leg_classifier import ModelFormatError, TreeEnsembleClassifier

__all__ = ['DetectorNode', 'scan_arrays', 'cloud_arrays', 'image_pixels', 'camera_model', 'model_path', 'main']

_SENSOR_JOBS = ('scan', 'points', 'image')

LEG_MODEL = 'leg_detector.json'
BODY_MODEL = 'body_detector.json'
IMAGE_ENCODINGS = ('bgr8', 'rgb8', 'mono8', '8UC1', '8UC3', 'rgba8', 'bgra8')


def scan_arrays(msg: LaserScan) -> tuple[np.ndarray, float, float, float, float]:
    """``(ranges m, angle_min rad, angle_increment rad, range_min m, range_max m)`` of a LaserScan."""
    return (np.asarray(msg.ranges, dtype=np.float64), float(msg.angle_min), float(msg.angle_increment),
            float(msg.range_min), float(msg.range_max))


def cloud_arrays(msg: PointCloud2) -> tuple[np.ndarray, np.ndarray]:
    """``(points (M, 3) m, ring (M,))`` of a multi-layer cloud with fields x y z ring."""
    return cloud_xyz_ring(msg)


def _image_job_pixels(msg: Image | CompressedImage | cdr.CompressedImage) -> tuple[str | None, Any]:
    """``(encoding, pixels)`` of a raw image, or ``(None, (format, data))`` of a compressed one."""
    if isinstance(msg, (CompressedImage, cdr.CompressedImage)):
        return None, (msg.format, np.frombuffer(memoryview(msg.data).cast('B'), dtype=np.uint8))
    if msg.encoding not in IMAGE_ENCODINGS:
        raise MessageError('bad_image', f'image encoding {msg.encoding!r} is not one of {IMAGE_ENCODINGS}')
    try:
        return msg.encoding, image_to_array(msg)
    except ImageError as err:
        raise MessageError('bad_image', f'image: {err}') from err


def image_pixels(msg: Image | CompressedImage | cdr.CompressedImage) -> np.ndarray:
    """8-bit pixels (H, W) or (H, W, 3) BGR of an Image or CompressedImage."""
    return detection_pixels(*_image_job_pixels(msg))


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
        Param('laser_min_range', 0.0, 'laser: returns nearer than this (or the scan\'s range_min) are ignored, m',
              min=0.0, max=1000.0),
        Param('laser_max_range', 0.0, 'laser: returns at or beyond this are ignored, m; 0 = the scan\'s range_max',
              min=0.0, max=1000.0),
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
        Param('lidar_min_range', 0.0, 'LIDAR: points nearer than this (planar range) are ignored, m',
              min=0.0, max=1000.0),
        Param('lidar_max_range', 0.0, 'LIDAR: points at or beyond this planar range are ignored, m; 0 = no limit',
              min=0.0, max=1000.0),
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
        Param('worker_process', True, 'run the detection engine in a helper process, on another core; '
              'detections are then published, in order, as the engine finishes them', read_only=True),
        Param('engine_backlog', 32, 'sensor messages the helper process may have waiting; more are dropped '
              '(engine_busy). 32 is about a second of the golf cart\'s sensors', min=1, max=100000),
    )

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(self.NODE_NAME, **kwargs)
        self.processed = 0
        # The engine runs here, or in a helper process (worker_process); the runner here then
        # only mirrors the configuration (``engine``) and takes over if the helper ends.
        self._runner = DetectionJobRunner(self._engine_config())
        self._worker: DetectionWorker | None = None
        self._worker_lock = threading.Lock()
        self._camera_model: CameraModel | None = None
        self._camera_key: tuple | None = None   # the CameraInfo and pose the model was made from
        self._camera_live = False
        self.pub_detections = self.create_publisher(PointCloud2, topics.DETECTIONS, STREAM_QOS)
        self.pub_markers = self.create_publisher(MarkerArray, topics.DETECTION_MARKERS, STREAM_QOS)
        p = self.params
        if p.worker_process:
            self._start_worker()
        if p.use_laser_scan:
            self.create_subscription(LaserScan, topics.SCAN, self._on_scan, SENSOR_QOS, view=True)
        if p.use_point_cloud:
            self.create_subscription(PointCloud2, topics.LIDAR_POINTS, self._on_points, SENSOR_QOS, view=True)
        if p.use_camera:
            self.create_subscription(CameraInfo, topics.CAMERA_INFO, self._on_camera_info, SENSOR_QOS, view=True)
            self.create_subscription(Image, topics.CAMERA_IMAGE, self._on_image, SENSOR_QOS)
            self.create_subscription(CompressedImage, topics.CAMERA_IMAGE_COMPRESSED, self._on_image, SENSOR_QOS,
                                     view=True)
            self.get_logger().info('laser-only mode until a CameraInfo and images arrive on '
                                   f'{self.resolve_topic_name(topics.CAMERA_INFO)}')
        else:
            self.get_logger().info('laser-only mode: use_camera is false')
        laser = self.engine.laser
        if laser is not None:
            self.get_logger().info('leg model: calibrated person scores (0.5 = the best-F1 threshold of its '
                                   'calibration data)' if laser.model.calibration is not None else
                                   'leg model without a score calibration: uncalibrated person scores '
                                   '(single_leg_weight applies)')
        sources = [name for name, on in (('LaserScan', p.use_laser_scan), ('PointCloud2', p.use_point_cloud)) if on]
        if not sources:
            self.get_logger().warning('use_laser_scan and use_point_cloud are both false: nothing to detect')

    @property
    def engine(self) -> DetectionEngine:
        """The engine of this process (with ``worker_process``, its configuration only)."""
        return self._runner.engine

    def wait_for_engine(self, timeout: float) -> bool:
        """Wait until it is settled where the engine runs: its helper process started, or the
        node detects in its own process (the helper could not start); False after ``timeout`` s."""
        worker = self._worker
        return worker is None or worker.wait_settled(timeout)

    @property
    def uses_worker(self) -> bool:
        """Whether the engine runs in a helper process now."""
        return self._worker is not None

    def reset(self) -> None:
        """Forget every per-drive state (scan and image pairing, stamps); used between replayed drives."""
        self._camera_model = None
        self._camera_key = None
        self._camera_live = False
        self._run(('rebuild', self._engine_config(), False))

    # ------------------------------------------------------------------ configuration
    def _engine_config(self) -> dict[str, Any]:
        """The parameter values the engine is built from, with the model files resolved."""
        config = dict(vars(self.params))
        config['leg_model_path'] = str(model_path(self.params.leg_model_path, LEG_MODEL))
        config['body_model_path'] = str(model_path(self.params.body_model_path, BODY_MODEL))
        return config

    def _validate_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        result = super()._validate_parameters(parameters)
        if not result.successful:
            return result
        new = {p.name: p.value for p in parameters}
        for sensor in ('laser', 'lidar'):
            low = new.get(f'{sensor}_min_range', getattr(self.params, f'{sensor}_min_range'))
            high = new.get(f'{sensor}_max_range', getattr(self.params, f'{sensor}_max_range'))
            if high > 0.0 and not low < high:
                return SetParametersResult(successful=False, reason=f'{sensor}_min_range ({low} m) must be '
                                                                    f'below {sensor}_max_range ({high} m)')
        return result

    def on_parameters_changed(self, names: list[str]) -> None:
        # A new engine with the new values; it keeps the camera model, and what waits is published.
        self._run(('rebuild', self._engine_config(), True))

    def _start_worker(self) -> None:
        try:
            worker = DetectionWorker(self._engine_config(), self._on_worker_result, self._on_worker_lost)
        except (OSError, RuntimeError) as err:  # no pipe or thread here: detect in this process
            self.get_logger().warning(f'detection engine stays in this process (no helper process: {err})')
            return
        with self._worker_lock:  # a helper that failed to start may already have been reported lost
            if worker.alive:
                self._worker = worker

    # ------------------------------------------------------------------ jobs
    def _run(self, job: tuple) -> None:
        """Run a job in the helper process (its result comes back later) or here, at once."""
        worker = self._worker
        if worker is not None:
            backlog = self.params.engine_backlog
            if job[0] in _SENSOR_JOBS and worker.in_flight >= backlog:
                # Live, a helper slower than the sensors would queue without bound: drop, as a
                # sensor-data subscription does (replay never gets here: it waits for the helper
                # and sets a backlog larger than it lets the helper fall behind).
                self.count_error('engine_busy', f'{job[0]} at {job[1]:.3f} s dropped: the detection engine '
                                                f'has {backlog} messages waiting')
                return
            if job[0] == 'rebuild':  # the runner here keeps mirroring the configuration
                self._runner.run(job)
            self.background_started()
            if worker.submit(job):
                return
            self.background_finished()
        self._handle(self._runner.run(job))

    def _on_worker_result(self, result: JobResult) -> None:
        """A result from the helper process (on its reader thread): nothing it raises may end
        that thread, so a failure is counted (``result_failed``) and logged in one line."""
        try:
            self._handle(result)
        except Exception as err:  # noqa: BLE001 - the reader thread must go on
            self.count_error('result_failed', f'a detection result could not be published: '
                                              f'{type(err).__name__}: {err}')
        finally:
            self.background_finished()

    def _on_worker_lost(self, lost: int, why: str) -> None:
        """The helper process ended: detect in this process from now on (on the reader thread)."""
        with self._worker_lock:
            self._worker = None
        self._runner.engine.camera = self._camera_model  # the runner here has the configuration already
        for _ in range(lost):
            self.count_error('engine_lost', f'{why}: a message it was detecting in is lost')
            self.background_finished()
        self.get_logger().error(f'{why}; {lost} messages lost, detecting in this process from now on')

    def _handle(self, result: JobResult) -> None:
        for reason, text in result.errors:
            self.count_error(reason, text)
        if result.camera_first and self._camera_model is not None:
            self.get_logger().info(f'camera info received ({self._camera_model.width} x '
                                   f'{self._camera_model.height}): camera verification on')
        if result.camera_live is not None:
            self._note_camera_state(result.camera_live)
        self._publish(result.released)

    # ------------------------------------------------------------------ callbacks
    def _check_frame(self, frame_id: str, expected: str, what: str) -> bool:
        if not same_frame(frame_id, expected):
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
        self._run(('scan', time_msg_to_sec(msg.header.stamp), ranges, angle_min, angle_increment,
                   range_min, range_max))

    def _on_points(self, msg: PointCloud2) -> None:
        if not self._check_frame(msg.header.frame_id, self.params.lidar_frame, 'PointCloud2'):
            return
        if isinstance(msg, cdr.PointCloud2):  # the runner decodes the points
            # A job for the helper is pickled: its data must be bytes, not a view of the received ones.
            cloud = msg._replace(data=bytes(msg.data)) if self._worker is not None else msg
        else:  # an rclpy message (another CDR encapsulation): decoded here
            try:
                cloud = cloud_points(msg)
            except MessageError as err:
                self.count_error(err.reason, str(err))
                return
        self._run(('points', time_msg_to_sec(msg.header.stamp), cloud))

    def _on_camera_info(self, msg: CameraInfo) -> None:
        if not self._check_frame(msg.header.frame_id, self.params.camera_frame, 'CameraInfo'):
            return
        key = (tuple(msg.k), tuple(msg.d), int(msg.width), int(msg.height), tuple(self.params.camera_pose))
        if key == self._camera_key:
            return  # the camera the engine has (CameraInfo comes with every image)
        try:
            model = camera_model(msg, list(self.params.camera_pose))
        except MessageError as err:
            self.count_error(err.reason, str(err))
            return
        self._camera_model, self._camera_key = model, key
        self._run(('camera', model))

    def _on_image(self, msg: Image | CompressedImage) -> None:
        if not self._check_frame(msg.header.frame_id, self.params.camera_frame, 'image'):
            return
        if self._camera_model is None:
            return  # no intrinsics yet: laser-only mode (logged at start-up)
        try:
            encoding, pixels = _image_job_pixels(msg)
        except MessageError as err:
            self.count_error(err.reason, str(err))
            return
        self._run(('image', time_msg_to_sec(msg.header.stamp), encoding, pixels))

    def _note_camera_state(self, live: bool) -> None:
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
        """Publish what still waits for an image, and end the helper process."""
        self._run(('flush',))
        self._stop_worker()

    def _stop_worker(self, timeout: float = 10.0) -> None:
        worker, self._worker = self._worker, None
        if worker is None:
            return
        if not worker.wait_idle(timeout):
            self.get_logger().error(f'the detection engine did not finish within {timeout:.0f} s')
        worker.close()

    def destroy_node(self) -> None:
        self._stop_worker(timeout=1.0)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Console entry point ``detector_node``."""
    return run_node(DetectorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
