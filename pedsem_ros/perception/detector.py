"""End-to-end pedestrian detection core (paper III-A): scan or point arrays -> detections.

Two detectors share the segmentation, features and exported classifier:

* :class:`LaserPersonDetector`, for a 2D ``LaserScan`` at leg height. Returns outside
  ``[min_range, max_range]`` are ignored. Clusters are classified as legs; a person hypothesis is
  either a pair of leg clusters at most ``max_leg_separation`` apart (at their midpoint) or a
  single leg-like cluster (at its centroid: the other leg occluded, or both legs merged into one
  wide cluster). A model with a calibration (:mod:`~pedsem_ros.perception.score_calibration`)
  scores each kind with its own Platt scaling, 0.5 being the best-F1 point on real labelled
  people; without one, a pair scores ``sqrt(p1 p2)`` and a single ``single_leg_weight * p``.
* :class:`LidarPersonDetector`, for a multi-layer ``PointCloud2`` (LD-MRS-like, waist height).
  Each layer is segmented, clusters are merged across layers, and each merged object is scored
  as a whole body by a classifier on :data:`~pedsem_ros.perception.features.GROUP_FEATURE_NAMES`.

Hypotheses closer than ``nms_radius`` are reduced to the best one (greedy non-maximum
suppression). Hypotheses are in the sensor frame; :func:`to_detections` puts them in
``base_link`` with the sensor's extrinsic pose and fills the "Detections" table of
docs/interfaces.md.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.special import expit

from pedsem_ros.core.geometry import Transform3D, close_pairs
from pedsem_ros.core.records import CAMERA_NO_VERDICT, DETECTION_DTYPE
from pedsem_ros.perception.camera_verification import (
    CameraError,
    CameraModel,
    HogVerifier,
    NearestImageMatcher,
    OutOfOrderError,
    fuse_confidence,
)
from pedsem_ros.perception.features import (
    CLUSTER_FEATURE_NAMES,
    GROUP_FEATURE_NAMES,
    cluster_features,
    cluster_features_and_centroids,
    group_features,
)
from pedsem_ros.perception.leg_classifier import TreeEnsembleClassifier
from pedsem_ros.perception.score_calibration import KIND_PAIR, KIND_SINGLE_NARROW, pair_log_odds
from pedsem_ros.perception.segmentation import (
    ScanError,
    Segmentation,
    SegmentationParams,
    merge_layers,
    segment_layered_points,
    segment_scan,
)


class DetectorError(ValueError):
    """The detector cannot run: a model that does not fit the features, bad parameters."""


@dataclass
class Hypotheses:
    """Person hypotheses in the sensor frame.

    xy: (H, 2) position, m; z: (H,) height of the scan plane(s) there, m; score: (H,) person
    score in [0, 1] (a calibrated leg model: 0.5 is the best-F1 threshold); width: (H,) extent, m;
    n_points, n_layers: (H,) returns and layers used.
    """

    xy: np.ndarray
    z: np.ndarray
    score: np.ndarray
    width: np.ndarray
    n_points: np.ndarray
    n_layers: np.ndarray

    @classmethod
    def empty(cls) -> Hypotheses:
        z = np.zeros(0)
        return cls(np.zeros((0, 2)), z, z.copy(), z.copy(), np.zeros(0, np.int64), np.zeros(0, np.int64))

    def __len__(self) -> int:
        return int(self.score.shape[0])

    def select(self, index: np.ndarray) -> Hypotheses:
        """Subset (boolean mask or indices)."""
        return Hypotheses(self.xy[index], self.z[index], self.score[index], self.width[index],
                          self.n_points[index], self.n_layers[index])


def non_maximum_suppression(xy: np.ndarray, score: np.ndarray, radius: float) -> np.ndarray:
    """Indices of the hypotheses kept by greedy NMS (best first; a kept one removes all within radius m)."""
    n = score.shape[0]
    order = np.argsort(-score, kind='stable')
    if n <= 1 or radius <= 0.0:
        return order
    first, second, _ = close_pairs(xy[order], radius)
    if first.size == 0:
        return order
    # Pairs come ordered by the better hypothesis (i < j in score order): when the pairs of i are
    # reached, every pair that could suppress i has been seen, so one pass is the greedy result.
    suppressed = [False] * n
    for i, j in zip(first.tolist(), second.tolist()):
        if not suppressed[i]:
            suppressed[j] = True
    return order[~np.array(suppressed)]


def _feature_columns(model: TreeEnsembleClassifier, names: Sequence[str]) -> np.ndarray:
    missing = [n for n in model.feature_names if n not in names]
    if missing:
        raise DetectorError(f'model uses unknown features {missing}; available: {list(names)}')
    return np.array([list(names).index(n) for n in model.feature_names], dtype=np.int64)


@dataclass(frozen=True)
class LaserDetectorParams:
    """Parameters of :class:`LaserPersonDetector` (m, probabilities in [0, 1]).

    min_range: returns nearer than this (or than the scan's range_min) are ignored, m.
    max_range: returns at or beyond this (or the scan's range_max) are ignored, m; 0 = the
        scan's range_max, so by default the sensor alone sets the limit.
    max_cluster_width: clusters wider than this are never legs (not classified).
    min_leg_probability: clusters below this leg probability are not used for hypotheses.
    max_leg_separation: largest centroid distance of two legs of one person.
    single_leg_weight: factor on the score of a one-cluster hypothesis (uncalibrated models only).
    nms_radius: hypotheses closer than this are one person.
    min_score: hypotheses below this score are dropped.
    """

    segmentation: SegmentationParams = field(default_factory=SegmentationParams)
    min_range: float = 0.0
    max_range: float = 0.0
    max_cluster_width: float = 0.6
    min_leg_probability: float = 0.01
    max_leg_separation: float = 0.6
    single_leg_weight: float = 0.6
    nms_radius: float = 0.45
    min_score: float = 0.0

    def __post_init__(self) -> None:
        for name in ('max_cluster_width', 'max_leg_separation'):
            if not getattr(self, name) > 0.0:
                raise ValueError(f'{name} must be > 0')
        if not (np.isfinite(self.min_range) and self.min_range >= 0.0):
            raise ValueError(f'min_range must be >= 0, got {self.min_range}')
        if not (np.isfinite(self.max_range) and self.max_range >= 0.0):
            raise ValueError(f'max_range must be >= 0 (0 = the scan\'s range_max), got {self.max_range}')
        if self.max_range > 0.0 and not self.min_range < self.max_range:
            raise ValueError(f'min_range ({self.min_range} m) must be below max_range ({self.max_range} m)')
        for name in ('min_leg_probability', 'single_leg_weight', 'min_score'):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f'{name} must be in [0, 1]')
        if not self.nms_radius >= 0.0:
            raise ValueError('nms_radius must be >= 0')


class LaserPersonDetector:
    """Leg-based person detector for a 2D LaserScan (sensor frame)."""

    def __init__(self, model: TreeEnsembleClassifier, params: LaserDetectorParams | None = None) -> None:
        self.model = model
        self.params = params or LaserDetectorParams()
        self._columns = _feature_columns(model, CLUSTER_FEATURE_NAMES)

    def leg_probabilities(self, seg: Segmentation) -> tuple[Segmentation, np.ndarray, np.ndarray, np.ndarray]:
        """Classify the clusters narrow enough to be legs.

        Returns (those clusters as a Segmentation, their features, centroids (K', 2) m, leg probabilities).
        Wider clusters are dropped before any feature is computed.
        """
        return self._classify(seg.subset(seg.widths() <= self.params.max_cluster_width))

    def _classify(self, sub: Segmentation) -> tuple[Segmentation, np.ndarray, np.ndarray, np.ndarray]:
        feats, centroids = cluster_features_and_centroids(sub)
        prob = self.model.predict_proba(feats[:, self._columns]) if sub.n_clusters else np.zeros(0)
        return sub, feats, centroids, prob

    def range_interval(self, range_min: float, range_max: float) -> tuple[float, float]:
        """The returns used, ``[low, high)`` m: the scan's interval narrowed by min_range and max_range."""
        p = self.params
        high = min(range_max, p.max_range) if p.max_range > 0.0 else range_max
        return max(range_min, p.min_range), high

    def segment(self, ranges: np.ndarray, angle_min: float, angle_increment: float,
                range_min: float, range_max: float) -> Segmentation:
        """The clusters of one scan no wider than max_cluster_width, within the range interval."""
        low, high = self.range_interval(range_min, range_max)
        if not low < high:
            raise ScanError(f'no return can be used: the detector range [{self.params.min_range}, '
                            f'{self.params.max_range}] m does not meet the scan\'s [{range_min}, {range_max}] m')
        return segment_scan(ranges, angle_min, angle_increment, low, high, self.params.segmentation,
                            max_width=self.params.max_cluster_width)

    def detect(self, ranges: np.ndarray, angle_min: float, angle_increment: float,
               range_min: float, range_max: float) -> Hypotheses:
        """Person hypotheses of one scan (ranges m, angles rad; NaN/inf/0/max-range returns and
        returns outside [min_range, max_range] ignored)."""
        return self._hypotheses(self.segment(ranges, angle_min, angle_increment, range_min, range_max))

    def detect_segmentation(self, seg: Segmentation) -> Hypotheses:
        """Person hypotheses from an existing single-layer segmentation (its returns are taken as
        they are: min_range and max_range act in :meth:`detect`)."""
        return self._hypotheses(seg.subset(seg.widths() <= self.params.max_cluster_width))

    def candidates(self, narrow: Segmentation) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Every hypothesis before suppression, from clusters no wider than max_cluster_width.

        Returns (xy (H, 2) m, kind (H,) of :mod:`~pedsem_ros.perception.score_calibration`, raw
        log-odds (H,), width (H,) m, n_points (H,)); singles first, then pairs. The raw log-odds
        are the leg log-odds of a single and the log-odds of ``sqrt(p1 p2)`` of a pair.
        """
        empty = (np.zeros((0, 2)), np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.zeros(0, np.int64))
        if narrow.n_clusters == 0:
            return empty
        p = self.params
        feats, centroids = cluster_features_and_centroids(narrow)
        raw = self.model.decision_function(feats[:, self._columns])
        cand = (expit(raw) >= max(p.min_leg_probability, 1e-12)).nonzero()[0]
        if cand.size == 0:
            return empty
        c = centroids[cand]
        rc = raw[cand]
        width = feats[cand, _WIDTH]
        npts = narrow.counts[cand]
        cal = self.model.calibration
        kind = cal.kind_of_single(width) if cal is not None else np.full(cand.size, KIND_SINGLE_NARROW)
        xy, wid, cnt = c, width, npts
        if cand.size > 1:
            i, j, d2 = close_pairs(c, p.max_leg_separation, inclusive=True)
            if i.size:
                log_p = -np.logaddexp(0.0, -rc)
                xy = np.concatenate((c, 0.5 * (c[i] + c[j])))
                kind = np.concatenate((kind, np.full(i.size, KIND_PAIR)))
                rc = np.concatenate((rc, pair_log_odds(log_p[i], log_p[j])))
                wid = np.concatenate((width, np.sqrt(d2) + 0.5 * (width[i] + width[j])))
                cnt = np.concatenate((npts, npts[i] + npts[j]))
        return xy, kind, rc, wid, cnt

    def scores(self, kind: np.ndarray, raw: np.ndarray) -> np.ndarray:
        """Person scores in [0, 1] of candidates: calibrated if the model has a calibration."""
        cal = self.model.calibration
        if cal is not None:
            return cal.score(kind, raw)
        prob = expit(raw)
        return np.where(kind == KIND_PAIR, prob, self.params.single_leg_weight * prob)

    def _hypotheses(self, narrow: Segmentation) -> Hypotheses:
        """Hypotheses from the clusters of ``narrow`` (none wider than max_cluster_width)."""
        xy, kind, raw, wid, cnt = self.candidates(narrow)
        if kind.size == 0:
            return Hypotheses.empty()
        score = self.scores(kind, raw)
        keep = non_maximum_suppression(xy, score, self.params.nms_radius)
        keep = keep[score[keep] >= self.params.min_score]
        return Hypotheses(xy[keep], np.zeros(keep.size), score[keep], wid[keep], cnt[keep],
                          np.ones(keep.size, dtype=np.int64))


_WIDTH = CLUSTER_FEATURE_NAMES.index('width')


@dataclass(frozen=True)
class LidarDetectorParams:
    """Parameters of :class:`LidarPersonDetector` (m, rad, probabilities in [0, 1]).

    angle_increment: horizontal resolution of the LIDAR, rad (beam index of unorganised points).
    min_range, max_range: points whose planar range is below min_range or at/beyond max_range
        are ignored, m; max_range 0 = no limit (a PointCloud2 states no range of its own).
    layer_merge_distance: per-layer clusters whose centroids are this close are one object.
    max_object_width: objects wider than this are never people (not classified).
    nms_radius, min_score: as for the laser detector.
    """

    segmentation: SegmentationParams = field(default_factory=lambda: SegmentationParams(
        jump_distance=0.2, jump_distance_per_m=0.01, max_beam_gap=2, min_points=2))
    angle_increment: float = float(np.deg2rad(0.25))
    min_range: float = 0.0
    max_range: float = 0.0
    layer_merge_distance: float = 0.4
    max_object_width: float = 1.2
    nms_radius: float = 0.45
    min_score: float = 0.0

    def __post_init__(self) -> None:
        if not self.angle_increment > 0.0:
            raise ValueError('angle_increment must be > 0')
        if not (self.layer_merge_distance > 0.0 and self.max_object_width > 0.0 and self.nms_radius >= 0.0):
            raise ValueError('distances must be positive')
        if not 0.0 <= self.min_score <= 1.0:
            raise ValueError('min_score must be in [0, 1]')
        if not (np.isfinite(self.min_range) and self.min_range >= 0.0):
            raise ValueError(f'min_range must be >= 0, got {self.min_range}')
        if not (np.isfinite(self.max_range) and self.max_range >= 0.0):
            raise ValueError(f'max_range must be >= 0 (0 = no limit), got {self.max_range}')
        if self.max_range > 0.0 and not self.min_range < self.max_range:
            raise ValueError(f'min_range ({self.min_range} m) must be below max_range ({self.max_range} m)')


class LidarPersonDetector:
    """Whole-body person detector for a multi-layer point cloud (sensor frame)."""

    def __init__(self, model: TreeEnsembleClassifier, params: LidarDetectorParams | None = None) -> None:
        self.model = model
        self.params = params or LidarDetectorParams()
        self._columns = _feature_columns(model, GROUP_FEATURE_NAMES)

    def objects(self, points_xyz: np.ndarray, ring: np.ndarray) -> tuple[np.ndarray, np.ndarray, Segmentation, np.ndarray]:
        """Merged objects: (group features (G, F), centroids (G, 3) m, per-layer segmentation, group of each cluster)."""
        p = self.params
        if p.min_range > 0.0 or p.max_range > 0.0:
            points_xyz = np.asarray(points_xyz, dtype=np.float64)
            ring = np.asarray(ring)
            if points_xyz.ndim == 2 and points_xyz.shape[1] == 3 and ring.shape == (points_xyz.shape[0],):
                planar = np.hypot(points_xyz[:, 0], points_xyz[:, 1])
                with np.errstate(invalid='ignore'):
                    keep = (planar >= p.min_range) & ((planar < p.max_range) if p.max_range > 0.0 else True)
                points_xyz, ring = points_xyz[keep], ring[keep]
        seg = segment_layered_points(points_xyz, ring, p.angle_increment, p.segmentation)
        feats = cluster_features(seg)
        group, n_groups = merge_layers(seg, p.layer_merge_distance)
        gfeat, centroids = group_features(seg, feats, group, n_groups)
        return gfeat, centroids, seg, group

    def detect(self, points_xyz: np.ndarray, ring: np.ndarray) -> Hypotheses:
        """Person hypotheses of one multi-layer cloud ((M, 3) m in the sensor frame, ring (M,))."""
        p = self.params
        gfeat, centroids, _, _ = self.objects(points_xyz, ring)
        if gfeat.shape[0] == 0:
            return Hypotheses.empty()
        width = gfeat[:, GROUP_FEATURE_NAMES.index('width')]
        cand = np.flatnonzero(width <= p.max_object_width)
        if cand.size == 0:
            return Hypotheses.empty()
        score = self.model.predict_proba(gfeat[cand][:, self._columns])
        hyp = Hypotheses(centroids[cand, :2], centroids[cand, 2], score, width[cand],
                         gfeat[cand, GROUP_FEATURE_NAMES.index('n_points')].astype(np.int64),
                         gfeat[cand, GROUP_FEATURE_NAMES.index('n_layers')].astype(np.int64))
        keep = non_maximum_suppression(hyp.xy, hyp.score, p.nms_radius)
        keep = keep[hyp.score[keep] >= p.min_score]
        return hyp.select(keep)


_U32_MAX = float(np.iinfo(np.uint32).max)


def to_detections(hyp: Hypotheses, sensor_pose: Transform3D | Sequence[float]) -> np.ndarray:
    """Hypotheses (sensor frame) -> :data:`DETECTION_DTYPE` array in ``base_link``.

    sensor_pose: the sensor's pose in base_link, a Transform3D or [x, y, z, roll, pitch, yaw]
    (m, rad). ``confidence`` starts equal to ``score`` and ``camera`` at -1 (no verdict).
    """
    pose = sensor_pose if isinstance(sensor_pose, Transform3D) else Transform3D.from_xyz_rpy(sensor_pose)
    n = len(hyp)
    out = np.zeros(n, dtype=DETECTION_DTYPE)
    if n == 0:
        return out
    base = pose.apply(np.column_stack((hyp.xy, hyp.z)))
    out['x'], out['y'], out['z'] = base[:, 0], base[:, 1], base[:, 2]
    score = np.minimum(np.maximum(hyp.score, 0.0), 1.0)
    out['score'] = score
    out['confidence'] = score
    out['width'] = hyp.width
    out['n_points'] = np.minimum(hyp.n_points, _U32_MAX)
    out['n_layers'] = np.minimum(hyp.n_layers, 255)
    out['camera'] = CAMERA_NO_VERDICT
    return out


class DetectionEngine:
    """Detection with optional camera verification, on arrays: what the detector node runs.

    Each scan (LaserScan or multi-layer cloud) gives one detection array in base_link. With a
    verifier and a camera model, the array waits in a :class:`NearestImageMatcher` for the
    nearest image within ``max_time_offset`` and is then verified and fused; without them (or
    while no image arrives) it is released at once with ``camera = -1``. Released arrays keep
    the detections with ``confidence >= min_confidence``.

    Every method returns the list of released ``(stamp s, detections)``, in stamp order.
    """

    def __init__(self, laser: LaserPersonDetector | None = None, lidar: LidarPersonDetector | None = None,
                 laser_pose: Transform3D | Sequence[float] = (0.0,) * 6,
                 lidar_pose: Transform3D | Sequence[float] = (0.0,) * 6,
                 verifier: HogVerifier | None = None, max_time_offset: float = 0.1,
                 camera_timeout: float = 1.0, min_confidence: float = 0.0) -> None:
        self.laser = laser
        self.lidar = lidar
        self.laser_pose = laser_pose if isinstance(laser_pose, Transform3D) else Transform3D.from_xyz_rpy(laser_pose)
        self.lidar_pose = lidar_pose if isinstance(lidar_pose, Transform3D) else Transform3D.from_xyz_rpy(lidar_pose)
        self.verifier = verifier
        self.camera: CameraModel | None = None
        self.matcher = NearestImageMatcher(max_time_offset, camera_timeout)
        self.min_confidence = float(min_confidence)
        self._last_stamp: dict[str, float] = {}

    @property
    def camera_enabled(self) -> bool:
        """Whether images are used (a verifier and a camera model are set)."""
        return self.verifier is not None and self.camera is not None

    def _check_order(self, stream: str, stamp: float) -> None:
        last = self._last_stamp.get(stream)
        if last is not None and stamp <= last:
            raise OutOfOrderError(f'{stream} stamp {stamp:.6f} s is not newer than the previous {last:.6f} s')
        self._last_stamp[stream] = stamp

    def process_scan(self, stamp: float, ranges: np.ndarray, angle_min: float, angle_increment: float,
                     range_min: float, range_max: float) -> list[tuple[float, np.ndarray]]:
        """Detect people in a LaserScan (laser frame, m, rad). Raises OutOfOrderError, ScanError."""
        if self.laser is None:
            raise DetectorError('no laser detector configured')
        hyp = self.laser.detect(ranges, angle_min, angle_increment, range_min, range_max)
        self._check_order('scan', stamp)
        return self._submit(stamp, to_detections(hyp, self.laser_pose))

    def process_points(self, stamp: float, points_xyz: np.ndarray, ring: np.ndarray) -> list[tuple[float, np.ndarray]]:
        """Detect people in a multi-layer cloud (lidar frame, m). Raises OutOfOrderError, ScanError."""
        if self.lidar is None:
            raise DetectorError('no LIDAR detector configured')
        hyp = self.lidar.detect(points_xyz, ring)
        self._check_order('points', stamp)
        return self._submit(stamp, to_detections(hyp, self.lidar_pose))

    def add_image(self, stamp: float, image: np.ndarray) -> list[tuple[float, np.ndarray]]:
        """Add a camera image (uint8, the camera model's size). Raises CameraError, OutOfOrderError."""
        if not self.camera_enabled:
            return []
        img = np.asarray(image)
        if img.ndim < 2 or img.shape[0] != self.camera.height or img.shape[1] != self.camera.width:
            raise CameraError(f'image is {img.shape[1] if img.ndim > 1 else "?"} x {img.shape[0]} but the camera '
                              f'info says {self.camera.width} x {self.camera.height}')
        if img.dtype != np.uint8:
            raise CameraError(f'image must be 8-bit, got {img.dtype}')
        return self._finish(self.matcher.add_image(stamp, (img, self.camera)))

    def flush(self) -> list[tuple[float, np.ndarray]]:
        """Release everything still waiting for an image."""
        return self._finish(self.matcher.flush())

    def _submit(self, stamp: float, detections: np.ndarray) -> list[tuple[float, np.ndarray]]:
        if not self.camera_enabled:
            return self._finish(self.matcher.flush() + [(stamp, detections, None)])
        return self._finish(self.matcher.add_item(stamp, detections))

    def _finish(self, released: list) -> list[tuple[float, np.ndarray]]:
        out = []
        for stamp, det, image in released:
            if image is not None and len(det) and self.verifier is not None:
                pixels, camera = image
                xy = np.column_stack((det['x'], det['y'])).astype(np.float64)
                verdict = self.verifier.verify(pixels, camera, xy, det['score'].astype(np.float64))
                det['camera'] = verdict
                p = self.verifier.params
                det['confidence'] = fuse_confidence(det['score'], verdict, p.verified_log_odds, p.rejected_log_odds)
            out.append((stamp, det[det['confidence'] >= self.min_confidence]))
        return out


__all__ = ['DETECTION_DTYPE', 'CAMERA_NO_VERDICT', 'DetectorError', 'ScanError', 'Hypotheses',
           'non_maximum_suppression', 'LaserDetectorParams', 'LaserPersonDetector',
           'LidarDetectorParams', 'LidarPersonDetector', 'to_detections', 'DetectionEngine',
           'OutOfOrderError', 'CameraError']
