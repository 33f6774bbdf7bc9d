"""The detector's work as jobs, run in this process or in a helper process on another core.

The detector node turns each input message into a *job*: a tuple of arrays and numbers, after
the checks that need the message itself (frames, stamps, the scan's angles). A
:class:`DetectionJobRunner` holds the :class:`~pedsem_ros.perception.detector.DetectionEngine`
(its models, the scan-image pairing, the camera model) and runs jobs one after the other; each
gives a :class:`JobResult`: the detections it released, the input errors it found (a counter
reason and a log line), and whether images were in use.

A :class:`DetectionWorker` runs a runner in a helper process (the graph's one helper mechanism,
:class:`pedsem_ros.core.processes.HelperProcess`). Jobs go through a pipe in the order they are
submitted (those waiting together in one message), and results come back in that order, to a
callback on a reader thread of the parent.
The engine sees the same jobs in the same order as in-process, so it gives the same detections;
only the moment they come out changes. The node keeps working while the engine detects, and the
engine's numpy and OpenCV work no longer holds the node graph's interpreter lock.

Jobs (``kind`` first):

* ``('scan', stamp, ranges, angle_min, angle_increment, range_min, range_max)``: a LaserScan
  (s, m, rad);
* ``('points', stamp, cloud)``: a multi-layer cloud with x y z ring, a structured array or a
  :class:`pedsem_ros.conversions.cdr.PointCloud2` whose ``data`` is bytes;
* ``('image', stamp, encoding, pixels)``: 8-bit pixels of a raw image, or
  ``('image', stamp, None, (format, data))``: a compressed image, decoded by the runner;
* ``('camera', model)``: a :class:`~pedsem_ros.perception.camera_verification.CameraModel`;
* ``('flush',)``: release every detection array still waiting for an image;
* ``('rebuild', config, keep_camera)``: flush, then a new engine from ``config``.

No rclpy imports (the message conversions it uses import message packages only).
"""
from __future__ import annotations

import dataclasses
import types
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from pedsem_ros.conversions.image import ImageError, decode_compressed, to_bgr8
from pedsem_ros.conversions.pointcloud import PointCloudError, pointcloud2_to_array
from pedsem_ros.core import processes
from pedsem_ros.perception.camera_verification import CameraError, HogVerifier, OutOfOrderError, VerificationParams
from pedsem_ros.perception.detector import (
    DetectionEngine,
    LaserDetectorParams,
    LaserPersonDetector,
    LidarDetectorParams,
    LidarPersonDetector,
)
from pedsem_ros.perception.leg_classifier import TreeEnsembleClassifier
from pedsem_ros.perception.segmentation import ScanError, SegmentationParams, valid_return_mask

__all__ = ['MessageError', 'JobResult', 'build_engine', 'cloud_points', 'cloud_xyz_ring', 'detection_pixels',
           'DetectionJobRunner', 'DetectionWorker']


class MessageError(ValueError):
    """A message the detector cannot use; ``reason`` is the error counter."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


@dataclasses.dataclass
class JobResult:
    """What one job gave.

    released: ``(stamp s, detections)`` arrays ready to publish, in stamp order; errors:
    ``(reason, log line)`` of the input problems found (the job may still have released
    detections); camera_live: after a scan or cloud, whether images are in use at its stamp
    (None for other jobs); camera_first: a ``camera`` job set the first camera model.
    """

    released: list[tuple[float, np.ndarray]] = dataclasses.field(default_factory=list)
    errors: list[tuple[str, str]] = dataclasses.field(default_factory=list)
    camera_live: bool | None = None
    camera_first: bool = False


def build_engine(config: Mapping[str, Any]) -> DetectionEngine:
    """A detection engine from the detector node's parameter values (by name).

    ``leg_model_path`` and ``body_model_path`` must name the model files (resolved by the node).
    """
    p = types.SimpleNamespace(**config)

    def segmentation(sensor: str) -> SegmentationParams:  # 'laser_...' or 'lidar_...' parameters
        return SegmentationParams(**{key: config[f'{sensor}_{key}'] for key in
                                     ('jump_distance', 'jump_distance_per_m', 'max_beam_gap', 'min_points')})

    laser = lidar = None
    if p.use_laser_scan:
        laser = LaserPersonDetector(
            TreeEnsembleClassifier.load(p.leg_model_path),
            LaserDetectorParams(segmentation=segmentation('laser'), min_range=p.laser_min_range,
                                max_range=p.laser_max_range, max_cluster_width=p.max_cluster_width,
                                min_leg_probability=p.min_leg_probability, max_leg_separation=p.max_leg_separation,
                                single_leg_weight=p.single_leg_weight, nms_radius=p.nms_radius))
    if p.use_point_cloud:
        lidar = LidarPersonDetector(
            TreeEnsembleClassifier.load(p.body_model_path),
            LidarDetectorParams(segmentation=segmentation('lidar'), angle_increment=p.lidar_angle_increment,
                                min_range=p.lidar_min_range, max_range=p.lidar_max_range,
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


def cloud_points(cloud: Any) -> np.ndarray:
    """The structured point array of a cloud: a ``PointCloud2`` message or view, or the array itself."""
    if isinstance(cloud, np.ndarray):
        return cloud
    try:
        return pointcloud2_to_array(cloud, native=True)
    except PointCloudError as err:
        raise MessageError('bad_encoding', f'point cloud: {err}') from err


def cloud_xyz_ring(cloud: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(points (M, 3) m, ring (M,))`` of a cloud (see :func:`cloud_points`) with fields x y z ring."""
    cloud = cloud_points(cloud).reshape(-1)
    names = cloud.dtype.names or ()
    missing = [n for n in ('x', 'y', 'z', 'ring') if n not in names]
    if missing:
        raise MessageError('bad_encoding', f'point cloud lacks fields {missing} (has {list(names)})')
    if cloud.dtype['ring'].kind not in 'ui':
        raise MessageError('bad_encoding', f"point cloud field ring must be an integer, got {cloud.dtype['ring']}")
    xyz = np.column_stack((cloud['x'], cloud['y'], cloud['z'])).astype(np.float64)
    return xyz, cloud['ring'].astype(np.int64)


def detection_pixels(encoding: str | None, pixels: Any) -> np.ndarray:
    """8-bit pixels (H, W) or (H, W, 3) BGR from raw pixels and their encoding, or, with
    ``encoding`` None, from a compressed image's ``(format, data)``."""
    try:
        if encoding is None:
            pixels, encoding = decode_compressed(*pixels)
        if encoding in ('mono8', '8UC1'):
            return pixels.reshape(pixels.shape[0], pixels.shape[1])
        return to_bgr8(pixels, encoding)
    except ImageError as err:
        raise MessageError('bad_image', f'image: {err}') from err


class DetectionJobRunner:
    """Runs detection jobs (see the module docstring) on one engine, in order."""

    def __init__(self, config: Mapping[str, Any]) -> None:
        self.engine = build_engine(config)

    def run(self, job: tuple) -> JobResult:
        """The result of one job; input problems are in ``errors``, never raised."""
        kind = job[0]
        if kind == 'scan':
            return self._scan(*job[1:])
        if kind == 'points':
            return self._points(job[1], job[2])
        if kind == 'image':
            return self._image(*job[1:])
        if kind == 'camera':
            first = self.engine.camera is None
            self.engine.camera = job[1]
            return JobResult(camera_first=first)
        if kind == 'flush':
            return JobResult(released=self.engine.flush())
        if kind == 'rebuild':
            _, config, keep_camera = job
            released = self.engine.flush()
            camera = self.engine.camera
            self.engine = build_engine(config)
            if keep_camera:
                self.engine.camera = camera
            return JobResult(released=released)
        raise ValueError(f'unknown detection job {kind!r}')

    def _camera_live(self, stamp: float) -> bool:
        return self.engine.camera_enabled and self.engine.matcher.camera_active(stamp)

    def _detect(self, what: str, stamp: float, method: Callable[..., list], *args: Any,
                errors: list[tuple[str, str]] | None = None) -> JobResult:
        errors = [] if errors is None else errors
        try:
            released = method(*args)
        except ScanError as err:
            errors.append(('bad_scan', f'{what} rejected: {err}'))
            return JobResult(errors=errors)
        except OutOfOrderError as err:
            errors.append(('out_of_order', f'{what} rejected: {err}'))
            return JobResult(errors=errors)
        return JobResult(released=released, errors=errors, camera_live=self._camera_live(stamp))

    def _scan(self, stamp: float, ranges: np.ndarray, angle_min: float, angle_increment: float,
              range_min: float, range_max: float) -> JobResult:
        errors = []
        if not np.any(valid_return_mask(ranges, range_min, range_max)):
            # Still a scan ("nothing this cycle"), published empty; counted because a blind sensor is news.
            errors.append(('no_valid_returns', 'LaserScan has no valid return (all NaN, inf, 0 or max range)'))
        return self._detect('LaserScan', stamp, self.engine.process_scan, stamp, ranges, angle_min, angle_increment,
                            range_min, range_max, errors=errors)

    def _points(self, stamp: float, cloud: Any) -> JobResult:
        try:
            xyz, ring = cloud_xyz_ring(cloud)
        except MessageError as err:
            return JobResult(errors=[(err.reason, str(err))])
        errors = []
        if len(xyz) and not np.any(np.all(np.isfinite(xyz), axis=1)):
            errors.append(('no_valid_returns', 'PointCloud2 has no finite point'))
        return self._detect('PointCloud2', stamp, self.engine.process_points, stamp, xyz, ring, errors=errors)

    def _image(self, stamp: float, encoding: str | None, pixels: Any) -> JobResult:
        if self.engine.camera is None:
            return JobResult()  # no intrinsics yet: laser-only mode (the node logged it at start-up)
        try:
            released = self.engine.add_image(stamp, detection_pixels(encoding, pixels))
        except MessageError as err:
            return JobResult(errors=[(err.reason, str(err))])
        except CameraError as err:
            return JobResult(errors=[('bad_image', f'image rejected: {err}')])
        except OutOfOrderError as err:
            return JobResult(errors=[('out_of_order', f'image rejected: {err}')])
        return JobResult(released=released)


def _engine_handler(config: Mapping[str, Any]) -> Callable[[tuple], JobResult]:
    """In the helper process: the runner's :meth:`~DetectionJobRunner.run`, where a failing job
    becomes a result with an ``engine_error`` (it must not end the engine)."""
    runner = DetectionJobRunner(config)

    def run(job: tuple) -> JobResult:
        try:
            return runner.run(job)
        except Exception as err:  # noqa: BLE001 - reported as an input error of this job
            return JobResult(errors=[('engine_error', f'detection job {job[0]!r} failed: {type(err).__name__}: {err}')])
    return run


class DetectionWorker(processes.HelperProcess):
    """A :class:`DetectionJobRunner` in a helper process (:class:`~pedsem_ros.core.processes.HelperProcess`).

    ``on_result(result)`` is called for every job, in submission order, on a reader thread.
    When the helper ends unexpectedly, ``on_lost(count, why)`` is called once (on that thread)
    with the number of jobs that will never have a result; :meth:`submit` then returns False.
    """

    #: Jobs written to the helper at most in one message (all that wait, up to this many).
    MAX_BATCH = 32

    def __init__(self, config: Mapping[str, Any], on_result: Callable[[JobResult], None],
                 on_lost: Callable[[int, str], None]) -> None:
        super().__init__(_engine_handler, (dict(config),), lambda result, error: on_result(result), on_lost,
                         name='detection engine', max_batch=self.MAX_BATCH)
