"""Camera verification of laser pedestrian hypotheses with OpenCV's HOG people detector (paper III-A).

Each hypothesis (a position on the ground in ``base_link``) is a vertical box: ``person_height``
tall and ``person_width`` wide, facing the camera. Its corners are projected into the image with
the camera intrinsics (``CameraInfo`` K and distortion D) and the extrinsic pose of
``camera_optical`` in ``base_link`` (z forward, x right, y down). The image region around that
box is cropped and scaled so that a person of the expected height would be as tall as the people
in the HOG training windows (96 px of the 64 x 128 window, Dalal & Triggs 2005), at a few heights
around the expected one; ``cv2.HOGDescriptor.detect`` with the default people detector then
scores only the windows near the expected place. This costs a few small windows per hypothesis
instead of a full-image pyramid.

Verdicts (the ``camera`` field of docs/interfaces.md): 1 verified (a HOG hit near the expected
place), 0 rejected (the box is in view and large enough, but HOG finds nobody there), -1 no
verdict (behind the camera, mostly outside the image, or too small to judge).

The verdict is fused with the laser score in log-odds: ``logit(confidence) = logit(score) + a``
with ``a = verified_log_odds`` (> 0) for 1, ``rejected_log_odds`` (<= 0) for 0 and 0 for -1.
HOG misses many real people (pose, occlusion, resolution), so a rejection should weigh less than
a verification.

Works on numpy images (H, W) mono or (H, W, 3) colour, uint8; no ROS here.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from pedsem_ros.core.geometry import Transform3D

VERDICT_NONE, VERDICT_REJECTED, VERDICT_VERIFIED = -1, 0, 1

#: Height of a person inside the 64 x 128 HOG training window, px.
HOG_PERSON_HEIGHT_PX = 96.0
HOG_WINDOW = (64, 128)


class CameraError(ValueError):
    """Bad camera data: intrinsics, image size or image type that cannot be used."""


@dataclass(frozen=True)
class CameraModel:
    """A pinhole camera with plumb-bob distortion and its pose in base_link.

    k: (3, 3) intrinsic matrix, px; d: distortion coefficients (k1, k2, p1, p2[, k3, ...]), may be
    empty; width, height: image size, px; pose: pose of ``camera_optical`` in ``base_link``.
    """

    k: np.ndarray
    d: np.ndarray
    width: int
    height: int
    pose: Transform3D

    def __post_init__(self) -> None:
        k = np.asarray(self.k, dtype=np.float64).reshape(3, 3)
        if not (np.all(np.isfinite(k)) and k[0, 0] > 0.0 and k[1, 1] > 0.0):
            raise CameraError('camera matrix K must be finite with positive focal lengths')
        d = np.asarray(self.d, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(d)):
            raise CameraError('distortion coefficients must be finite')
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise CameraError(f'bad image size {self.width} x {self.height}')
        object.__setattr__(self, 'k', k)
        object.__setattr__(self, 'd', d)
        object.__setattr__(self, 'width', int(self.width))
        object.__setattr__(self, 'height', int(self.height))
        # base_link -> camera_optical, inverted once: every projection needs it.
        object.__setattr__(self, '_optical_from_base', self.pose.inverse())
        object.__setattr__(self, '_distorted', bool(self.d.size and np.any(self.d != 0.0)))

    @classmethod
    def from_camera_info(cls, k: Sequence[float], d: Sequence[float], width: int, height: int,
                         camera_pose: Transform3D | Sequence[float]) -> CameraModel:
        """From CameraInfo fields (k row-major 9 values, d) and camera_pose [x, y, z, roll, pitch, yaw]."""
        pose = camera_pose if isinstance(camera_pose, Transform3D) else Transform3D.from_xyz_rpy(camera_pose)
        k = np.asarray(k, dtype=np.float64)
        if k.size != 9:
            raise CameraError(f'K must have 9 values, got {k.size}')
        return cls(k.reshape(3, 3), np.asarray(d, dtype=np.float64), int(width), int(height), pose)

    def project(self, points_base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project (N, 3) base_link points (m): (pixel coordinates (N, 2) [u, v], depth along z_optical (N,) m).

        Points with depth <= 0 (behind the camera) get NaN pixels.
        """
        pts = np.asarray(points_base, dtype=np.float64).reshape(-1, 3)
        cam = self._optical_from_base.apply(pts)
        depth = cam[:, 2]
        uv = np.full((pts.shape[0], 2), np.nan)
        front = depth > 1e-6
        if front.any():
            if self._distorted:
                projected, _ = cv2.projectPoints(cam[front].reshape(-1, 1, 3), np.zeros(3), np.zeros(3),
                                                 self.k, self.d)
                uv[front] = projected.reshape(-1, 2)
            else:
                x = cam[front, 0] / depth[front]
                y = cam[front, 1] / depth[front]
                uv[front, 0] = self.k[0, 0] * x + self.k[0, 1] * y + self.k[0, 2]
                uv[front, 1] = self.k[1, 1] * y + self.k[1, 2]
        return uv, depth


@dataclass(frozen=True)
class VerificationParams:
    """Parameters of the HOG verification (m, px, log-odds).

    person_height, person_width: size of the box a person occupies, m.
    min_box_height: boxes smaller than this in the image get no verdict, px.
    min_visible_fraction: boxes with less of their area inside the image get no verdict.
    scale_step, min_scale, max_scale: step and range of the person heights searched, relative to
        the expected height.
    win_stride: HOG window stride, px.
    hit_threshold: SVM margin a HOG window needs to count as a hit.
    max_offset: largest horizontal distance of a hit's centre from the expected one, in box widths.
    verified_log_odds, rejected_log_odds: log-odds added to the laser score.
    max_verifications: at most this many hypotheses (best scores first) are checked per image.
    min_score: hypotheses below this laser score are not checked.
    """

    person_height: float = 1.7
    person_width: float = 0.7
    min_box_height: float = 48.0
    min_visible_fraction: float = 0.6
    scale_step: float = 1.1
    min_scale: float = 0.8
    max_scale: float = 1.25
    win_stride: int = 8
    hit_threshold: float = 0.0
    max_offset: float = 0.5
    verified_log_odds: float = 1.5
    rejected_log_odds: float = -0.5
    max_verifications: int = 10
    min_score: float = 0.05

    def __post_init__(self) -> None:
        if not (self.person_height > 0.0 and self.person_width > 0.0):
            raise ValueError('person_height and person_width must be > 0')
        if not 0.0 < self.min_visible_fraction <= 1.0:
            raise ValueError('min_visible_fraction in (0, 1] is required')
        if not (self.scale_step > 1.0 and 0.0 < self.min_scale <= 1.0 <= self.max_scale):
            raise ValueError('scale_step > 1 and min_scale <= 1 <= max_scale are required')
        if self.win_stride < 1 or self.max_verifications < 0:
            raise ValueError('win_stride >= 1 and max_verifications >= 0 are required')
        if self.verified_log_odds < 0.0 or self.rejected_log_odds > 0.0:
            raise ValueError('verified_log_odds must be >= 0 and rejected_log_odds <= 0')


#: The box's corners: left/right (-1/+1 half widths), at the feet or the head (0/1 heights).
_CORNER_SIDES = np.array([-1.0, 1.0, -1.0, 1.0])
_CORNER_RISE = np.array([0.0, 0.0, 1.0, 1.0])


def person_boxes(camera: CameraModel, ground_xy: np.ndarray, person_height: float,
                 person_width: float) -> tuple[np.ndarray, np.ndarray]:
    """Image boxes of people standing at ground positions (N, 2) in base_link (m).

    Returns (boxes (N, 4) [u0, v0, u1, v1] px, in_front (N,) bool: every corner in front of the camera).
    The box is the bounding rectangle of a vertical rectangle person_width wide, from the ground
    to person_height, turned to face the camera.
    """
    xy = np.asarray(ground_xy, dtype=np.float64).reshape(-1, 2)
    n = xy.shape[0]
    ray = xy - camera.pose.translation[:2]
    norm = np.sqrt((ray * ray).sum(axis=1))
    lateral = np.empty((n, 2))
    lateral[:, 0] = -ray[:, 1]
    lateral[:, 1] = ray[:, 0]
    half = (0.5 * person_width) * (lateral / np.maximum(norm, 1e-9)[:, None])
    corners = np.empty((n, 4, 3))
    corners[:, :, :2] = xy[:, None, :] + _CORNER_SIDES[None, :, None] * half[:, None, :]
    corners[:, :, 2] = _CORNER_RISE * person_height
    uv, depth = camera.project(corners.reshape(-1, 3))
    uv = uv.reshape(n, 4, 2)
    in_front = (depth.reshape(n, 4) > 1e-6).all(axis=1)
    boxes = np.full((n, 4), np.nan)
    if in_front.any():
        corners_uv = uv[in_front]
        boxes[in_front, :2] = corners_uv.min(axis=1)
        boxes[in_front, 2:] = corners_uv.max(axis=1)
    return boxes, in_front


def as_gray_image(image: np.ndarray) -> np.ndarray:
    """Check and convert a uint8 image (H, W), (H, W, 1), (H, W, 3) or (H, W, 4) to grey."""
    img = np.asarray(image)
    if img.dtype != np.uint8:
        raise CameraError(f'image must be uint8, got {img.dtype}')
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if img.ndim == 2:
        return np.ascontiguousarray(img)
    if img.ndim == 3 and img.shape[2] == 3:
        return cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_BGR2GRAY)
    if img.ndim == 3 and img.shape[2] == 4:
        return cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_BGRA2GRAY)
    raise CameraError(f'unsupported image shape {img.shape}')


class HogVerifier:
    """Verifies person boxes in an image with OpenCV's default HOG people detector."""

    def __init__(self, params: VerificationParams | None = None) -> None:
        self.params = params or VerificationParams()
        self.hog = cv2.HOGDescriptor()
        self.hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())
        # Verdicts of the last image, by box rounded to cache_quantum px: an image that serves
        # several scans is searched once per place.
        self.cache_quantum = 4.0
        self._cache_image: np.ndarray | None = None
        self._cache_gray: np.ndarray | None = None
        self._cache: dict[tuple[int, int, int, int], int] = {}
        self.searches = 0

    def verify_boxes(self, image: np.ndarray, boxes: np.ndarray) -> np.ndarray:
        """Verdicts (N,) int8 for person boxes (N, 4) [u0, v0, u1, v1] px in the image.

        A box is judged (0 or 1) only if it is tall enough and mostly inside the image; else -1.
        """
        return self._verify_gray(as_gray_image(image), boxes)

    def _verify_gray(self, gray: np.ndarray, boxes: np.ndarray) -> np.ndarray:
        p = self.params
        h_img, w_img = gray.shape
        boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
        verdict = np.full(boxes.shape[0], VERDICT_NONE, dtype=np.int8)
        u0, v0, u1, v1 = boxes.T
        with np.errstate(invalid='ignore'):
            box_h, box_w = v1 - v0, u1 - u0
            inside_w = np.maximum(0.0, np.minimum(u1, w_img) - np.maximum(u0, 0.0))
            inside_h = np.maximum(0.0, np.minimum(v1, h_img) - np.maximum(v0, 0.0))
            judged = (np.isfinite(boxes).all(axis=1) & (box_h >= p.min_box_height) & (box_w > 0.0)
                      & (inside_w * inside_h >= p.min_visible_fraction * box_w * box_h))
        for i in np.flatnonzero(judged).tolist():  # one HOG search per hypothesis
            found = self._search(gray, *boxes[i].tolist())
            verdict[i] = VERDICT_VERIFIED if found else VERDICT_REJECTED
            self.searches += 1
        return verdict

    def _search(self, gray: np.ndarray, u0: float, v0: float, u1: float, v1: float) -> bool:
        """Whether a HOG window at one of the expected places and sizes scores above hit_threshold.

        For each person height from min_scale to max_scale times the box height (steps of
        scale_step), the image around the box is resized so that this person would be 96 px
        tall, and only the windows within max_offset box widths horizontally (and one stride
        vertically) of the expected place are evaluated (``HOGDescriptor.detect`` on a small canvas).
        """
        p = self.params
        box_h, box_w = v1 - v0, u1 - u0
        cu, cv = 0.5 * (u0 + u1), 0.5 * (v0 + v1)
        win_w, win_h = HOG_WINDOW
        h_img, w_img = gray.shape
        scale = p.min_scale
        while scale <= p.max_scale * (1.0 + 1e-9):
            s = HOG_PERSON_HEIGHT_PX / (scale * box_h)   # image -> canvas resize factor
            canvas_w = win_w + 2 * math.ceil(p.max_offset * box_w * s / p.win_stride) * p.win_stride
            canvas_h = win_h + 2 * p.win_stride
            half_w, half_h = 0.5 * canvas_w / s, 0.5 * canvas_h / s
            x0, x1 = math.floor(cu - half_w), math.ceil(cu + half_w)
            y0, y1 = math.floor(cv - half_h), math.ceil(cv + half_h)
            crop = gray[max(0, y0):min(h_img, y1), max(0, x0):min(w_img, x1)]
            pad = (max(0, -y0), max(0, y1 - h_img), max(0, -x0), max(0, x1 - w_img))
            if any(pad):
                crop = cv2.copyMakeBorder(crop, pad[0], pad[1], pad[2], pad[3], cv2.BORDER_REPLICATE)
            canvas = cv2.resize(crop, (canvas_w, canvas_h),
                                interpolation=cv2.INTER_AREA if s < 1.0 else cv2.INTER_LINEAR)
            _, weights = self.hog.detect(canvas, hitThreshold=p.hit_threshold, winStride=(p.win_stride, p.win_stride),
                                         padding=(0, 0))
            if len(weights) and float(weights.max()) >= p.hit_threshold:
                return True
            scale *= p.scale_step
        return False

    def verify(self, image: np.ndarray, camera: CameraModel, ground_xy: np.ndarray,
               score: np.ndarray) -> np.ndarray:
        """Verdicts (N,) int8 of hypotheses at ground positions (N, 2) base_link (m) with laser scores (N,).

        Checks the image against the camera's size; only the ``max_verifications`` best
        hypotheses with score >= ``min_score`` are checked, the others get -1.
        """
        p = self.params
        img = np.asarray(image)
        if img.ndim < 2 or img.shape[0] != camera.height or img.shape[1] != camera.width:
            raise CameraError(f'image is {img.shape[:2]} (rows, cols) but the camera is '
                              f'{camera.height} x {camera.width}')
        score = np.asarray(score, dtype=np.float64).reshape(-1)
        verdict = np.full(score.shape[0], VERDICT_NONE, dtype=np.int8)
        order = np.argsort(-score, kind='stable')
        order = order[score[order] >= p.min_score][:p.max_verifications]
        if order.size == 0:
            return verdict
        boxes, in_front = person_boxes(camera, np.asarray(ground_xy, dtype=np.float64)[order],
                                       p.person_height, p.person_width)
        boxes[~in_front] = np.nan
        if self._cache_image is not img:  # a new image: grey once, and no verdicts yet
            self._cache_image, self._cache_gray, self._cache = img, as_gray_image(img), {}
        # Boxes rounded to cache_quantum px are the cache keys; a box behind the camera has none.
        finite = np.isfinite(boxes).all(axis=1)
        rounded = np.rint(np.where(finite[:, None], boxes, 0.0) / self.cache_quantum).astype(np.int64).tolist()
        keys = [tuple(r) if f else None for r, f in zip(rounded, finite.tolist())]
        cache = self._cache
        todo = [i for i, k in enumerate(keys) if k is None or k not in cache]
        found = self._verify_gray(self._cache_gray, boxes[todo]).tolist() if todo else []
        for i, v in zip(todo, found):
            if keys[i] is not None:
                cache[keys[i]] = v
        fresh = dict(zip(todo, found))
        verdict[order] = [fresh[i] if i in fresh else cache[k] for i, k in enumerate(keys)]
        return verdict


def fuse_confidence(score: np.ndarray, verdict: np.ndarray, verified_log_odds: float,
                    rejected_log_odds: float) -> np.ndarray:
    """Confidence in [0, 1] from laser scores and camera verdicts (log-odds update, see module doc)."""
    s = np.clip(np.asarray(score, dtype=np.float64), 1e-6, 1.0 - 1e-6)
    v = np.asarray(verdict)
    logit = np.log(s) - np.log1p(-s)
    logit = logit + np.where(v == VERDICT_VERIFIED, verified_log_odds,
                             np.where(v == VERDICT_REJECTED, rejected_log_odds, 0.0))
    fused = 1.0 / (1.0 + np.exp(-logit))
    return np.where(v == VERDICT_NONE, np.asarray(score, dtype=np.float64), fused)


class OutOfOrderError(ValueError):
    """A stamp older than one already received on the same stream."""


class NearestImageMatcher:
    """Pairs stamped items (detection sets) with the nearest image in time, within a slop.

    Unlike one-to-one approximate-time pairing, an image may serve several items: a 15 Hz laser
    and a 5 Hz camera would otherwise leave two scans in three without a verdict. An item at
    time t is released as soon as its nearest image is certain: when an image stamped >= t has
    arrived (later images can only be farther), or when an item stamped > t + max_time_offset
    arrives (the camera is late or silent). When the newest image is more than camera_timeout
    older than t (no camera, or it stopped), the item is released at once without an image.
    Items are released in stamp order. Stamps in s.
    """

    def __init__(self, max_time_offset: float, camera_timeout: float, image_queue_size: int = 4) -> None:
        if not (max_time_offset >= 0.0 and camera_timeout > 0.0 and image_queue_size >= 1):
            raise ValueError('max_time_offset >= 0, camera_timeout > 0 and image_queue_size >= 1 are required')
        self.max_time_offset = float(max_time_offset)
        self.camera_timeout = float(camera_timeout)
        self.image_queue_size = int(image_queue_size)
        self._images: list[tuple[float, object]] = []
        self._pending: list[tuple[float, object]] = []
        self._newest_item: float | None = None

    @property
    def newest_image_stamp(self) -> float | None:
        """Stamp of the newest image received, s."""
        return self._images[-1][0] if self._images else None

    def pending(self) -> int:
        """Items waiting for an image."""
        return len(self._pending)

    def camera_active(self, stamp: float) -> bool:
        """Whether an image newer than stamp - camera_timeout has arrived."""
        newest = self.newest_image_stamp
        return newest is not None and newest >= stamp - self.camera_timeout

    def add_image(self, stamp: float, image: object) -> list[tuple[float, object, object | None]]:
        """Add an image (stamps must increase); returns the items released, with their image or None."""
        stamp = float(stamp)
        newest = self.newest_image_stamp
        if newest is not None and stamp <= newest:
            raise OutOfOrderError(f'image at {stamp:.3f} s is not newer than {newest:.3f} s')
        self._images.append((stamp, image))
        del self._images[:-self.image_queue_size]
        return self._release()

    def add_item(self, stamp: float, item: object) -> list[tuple[float, object, object | None]]:
        """Add an item; returns the items released (possibly including this one)."""
        stamp = float(stamp)
        k = len(self._pending)
        while k > 0 and self._pending[k - 1][0] > stamp:
            k -= 1
        self._pending.insert(k, (stamp, item))
        self._newest_item = stamp if self._newest_item is None else max(self._newest_item, stamp)
        return self._release()

    def flush(self) -> list[tuple[float, object, object | None]]:
        """Release every pending item with the nearest image within the slop (or None)."""
        out = [(t, item, self._nearest(t)) for t, item in self._pending]
        self._pending = []
        return out

    def _nearest(self, stamp: float) -> object | None:
        best, best_gap = None, self.max_time_offset
        for t, image in self._images:  # a handful of images
            gap = abs(t - stamp)
            if gap <= best_gap:
                best, best_gap = image, gap
        return best

    def _release(self) -> list[tuple[float, object, object | None]]:
        out = []
        newest_image = self.newest_image_stamp
        while self._pending:
            t, item = self._pending[0]
            if not self.camera_active(t):
                out.append((t, item, None))
            elif newest_image is not None and newest_image >= t:
                out.append((t, item, self._nearest(t)))
            elif self._newest_item is not None and self._newest_item > t + self.max_time_offset:
                out.append((t, item, self._nearest(t)))
            else:
                break
            self._pending.pop(0)
        return out


__all__ = ['VERDICT_NONE', 'VERDICT_REJECTED', 'VERDICT_VERIFIED', 'CameraError', 'CameraModel',
           'VerificationParams', 'person_boxes', 'as_gray_image', 'HogVerifier', 'fuse_confidence',
           'OutOfOrderError', 'NearestImageMatcher']
