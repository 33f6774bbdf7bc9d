"""Pinhole camera rendering of the simulated campus with OpenCV: ground, buildings, clutter and people.

The camera is level (no pitch or roll relative to the ground: mount it with the optical
convention ``rpy = (-pi/2, 0, -pi/2)`` plus a yaw). Each frame is drawn in three passes:

1. **Sky and ground.** Every pixel ray below the horizon is intersected with the ground plane and
   looks up a ground texture raster of the world (asphalt with edge lines, zebra stripes,
   paving on footpaths, grass) with ``cv2.remap``; above the horizon a sky gradient.
2. **Vertical prisms** (building walls, boxes, poles, trunks, canopies, bins) by column ray
   casting: for a level pinhole camera every image column is a vertical plane, so a prism hit
   at horizontal range ``t`` covers rows ``cy - f (z - zc) / (t cos a)`` for ``z`` in its height
   interval. The four nearest hits of each column are painted far to near, with Lambert
   shading, windows on buildings and a little haze with distance; a depth buffer is kept.
3. **People** as articulated figures (head, torso, arms and legs from
   :func:`pedsem_ros.sim.body.skeleton`, in clothing colours drawn per person), far to near,
   each pixel only where the person is nearer than the static scene.

Finally a slight blur and sensor noise. The figures are shaped so that OpenCV's default HOG
people detector finds them at close range (see docs/simulator.md for the hit rate by
distance). No ROS here.
"""
from __future__ import annotations

import dataclasses
import math
import zlib

import cv2
import numpy as np

from ..core.geometry import Pose2D, Transform3D
from .body import PeopleState, skeleton
from .raycast import Scene, sensor_pose_in_map
from .world import World
from .world_truth import strip_mask

__all__ = ['CameraConfig', 'Camera', 'ground_texture', 'hog_people_detector']

_SKY_TOP = np.array([210, 170, 120], dtype=np.float32)     # BGR
_SKY_HORIZON = np.array([235, 220, 205], dtype=np.float32)
_SHIRTS = np.array([[40, 40, 180], [170, 80, 30], [60, 150, 60], [30, 30, 30], [200, 200, 200],
                    [50, 120, 200], [120, 40, 120], [20, 90, 160], [150, 150, 60], [80, 80, 80]], dtype=np.uint8)
_TROUSERS = np.array([[60, 40, 30], [30, 30, 30], [110, 80, 50], [90, 90, 90], [50, 60, 70],
                      [140, 110, 80]], dtype=np.uint8)
_SKIN = np.array([[110, 140, 190], [80, 110, 160], [60, 80, 120], [140, 170, 215]], dtype=np.uint8)


@dataclasses.dataclass
class CameraConfig:
    """A pinhole camera (``sensor_msgs/Image`` or ``CompressedImage`` + ``CameraInfo``).

    ``pose`` = [x, y, z, roll, pitch, yaw] of ``frame_id`` (optical: z forward, x right, y down)
    in ``base_link`` (m, rad). ``hfov_deg`` sets the focal length; square pixels, principal
    point at the centre, no distortion. ``fmt`` is ``'jpeg'``, ``'png'`` or ``'raw'``.
    """

    frame_id: str = 'camera_optical'
    pose: tuple[float, ...] = (1.8, 0.0, 1.25, -math.pi / 2.0, 0.0, -math.pi / 2.0)
    width: int = 320
    height: int = 240
    hfov_deg: float = 60.0
    rate_hz: float = 5.0
    fmt: str = 'jpeg'
    jpeg_quality: int = 80
    max_distance: float = 120.0
    noise_std: float = 2.0
    blur_sigma: float = 0.6

    def __post_init__(self) -> None:
        if self.width < 16 or self.height < 16:
            raise ValueError(f'camera image {self.width}x{self.height} is too small')
        if not 10.0 <= self.hfov_deg <= 150.0:
            raise ValueError(f'hfov_deg {self.hfov_deg} out of range [10, 150]')
        if self.fmt not in ('jpeg', 'png', 'raw'):
            raise ValueError(f"fmt must be 'jpeg', 'png' or 'raw', got {self.fmt!r}")

    @property
    def fx(self) -> float:
        return 0.5 * self.width / math.tan(math.radians(self.hfov_deg) / 2.0)

    @property
    def K(self) -> np.ndarray:
        """3x3 intrinsic matrix (pixels)."""
        return np.array([[self.fx, 0.0, (self.width - 1) / 2.0],
                         [0.0, self.fx, (self.height - 1) / 2.0],
                         [0.0, 0.0, 1.0]])


def ground_texture(world: World, resolution: float = 0.2, seed: int = 0) -> tuple[np.ndarray, tuple[float, float, float]]:
    """The world's ground seen from above as a BGR raster (row 0 at the lowest y).

    Returns ``(image, (origin_x, origin_y, resolution))``: grass, asphalt with white edge lines,
    zebra stripes on crossings and paving on footpaths, each with a little texture noise.
    """
    rng = np.random.default_rng(seed)
    g = world.geometry(resolution)
    sd = world.signed_distance_grid(g, far=1.0)
    X, Y = g.cell_centres()
    noise = rng.normal(0.0, 1.0, g.shape).astype(np.float32)
    noise = cv2.GaussianBlur(noise, (0, 0), 1.0) * 2.5
    img = np.empty(g.shape + (3,), dtype=np.float32)
    img[:] = (70, 125, 95)                                # grass
    img += noise[..., None] * np.array([6, 12, 8], dtype=np.float32)
    road = sd <= 0.0
    asphalt = np.array([92, 92, 96], dtype=np.float32) + noise[..., None] * 4.0
    img[road] = asphalt[road]
    edge = (sd <= -0.15) & (sd >= -0.3)
    img[edge] = (205, 205, 205)
    tile = (np.floor(X / 0.6) + np.floor(Y / 0.6)) % 2
    paving = np.where(tile[..., None] > 0, np.float32([150, 160, 172]), np.float32([140, 150, 160]))
    for f in world.footpaths.values():
        mask = strip_mask(g, f.route, f.width / 2.0) & ~road
        img[mask] = paving[mask]
    for c in world.crossings.values():
        lo = c.centre - c.half_span - c.width
        hi = c.centre + c.half_span + c.width
        r0, c0 = (max(int(v), 0) for v in g.world_to_cell(lo[0], lo[1]))
        r1, c1 = g.world_to_cell(hi[0], hi[1])
        sub = (slice(r0, int(r1) + 1), slice(c0, int(c1) + 1))
        pts = np.column_stack([X[sub].ravel(), Y[sub].ravel()])
        across = (pts - c.centre) @ c.across
        inside = c.contains(pts).reshape(X[sub].shape) & road[sub]
        stripe = (np.floor((across + c.half_span) / 0.5) % 2 == 0).reshape(X[sub].shape)
        img[sub][inside & stripe] = (225, 225, 225)
    for b in world.buildings.values():
        poly = np.round((b.polygon - [g.origin_x, g.origin_y]) / resolution - 0.5).astype(np.int32)
        cv2.fillPoly(img, [poly.reshape(-1, 1, 2)], (60, 60, 60))
    return np.clip(img, 0, 255).astype(np.uint8), (g.origin_x, g.origin_y, resolution)


def hog_people_detector() -> cv2.HOGDescriptor:
    """OpenCV's default HOG people detector (64 x 128 window)."""
    hog = cv2.HOGDescriptor()
    hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())
    return hog


def _person_colours(person_id: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    h = zlib.crc32(int(person_id).to_bytes(4, 'little'))
    return _SHIRTS[h % len(_SHIRTS)], _TROUSERS[(h >> 8) % len(_TROUSERS)], _SKIN[(h >> 16) % len(_SKIN)]


class Camera:
    """Renders frames of a world from the vehicle (see the module docstring)."""

    def __init__(self, world: World, config: CameraConfig | None = None, texture_resolution: float = 0.2) -> None:
        self.world = world
        self.config = c = config or CameraConfig()
        self.mount = Transform3D.from_xyz_rpy(c.pose)
        self.scene = world.static_scene()
        self.texture, (self.tex_x0, self.tex_y0, self.tex_res) = ground_texture(world, texture_resolution)
        K = c.K
        self.fx, self.cx, self.cy = K[0, 0], K[0, 2], K[1, 2]
        u, v = np.meshgrid(np.arange(c.width, dtype=np.float64), np.arange(c.height, dtype=np.float64))
        rays = np.stack([(u - self.cx) / self.fx, (v - self.cy) / self.fx, np.ones_like(u)], axis=-1)
        self._rays = rays.astype(np.float32)
        rows = np.arange(c.height, dtype=np.float32)
        above = np.clip((self.cy - rows) / max(self.cy, 1.0), 0.0, 1.0)[:, None]
        self._sky = (_SKY_HORIZON * (1.0 - above) + _SKY_TOP * above)[:, None, :].repeat(c.width, axis=1)
        self._col_angle = np.arctan((np.arange(c.width) - self.cx) / self.fx)  # right of the axis = positive
        self._rng = np.random.default_rng(0)
        bank_rng = np.random.default_rng(12345)
        self._noise_bank = []
        for _ in range(4 if c.noise_std > 0 else 0):
            n = np.rint(bank_rng.normal(0.0, c.noise_std, (c.height, c.width, 3)))
            self._noise_bank.append((np.clip(n, 0, 255).astype(np.uint8), np.clip(-n, 0, 255).astype(np.uint8)))

    def _ground_cache(self, zc: float) -> dict[str, np.ndarray]:
        """Per-pixel ground geometry of a level camera at height ``zc`` (m): optical depth, the
        ground point ahead of / right of the camera (m), and the haze blend."""
        key = round(float(zc), 6)
        cache = self.__dict__.setdefault('_ground', {})
        if key not in cache:
            c = self.config
            down = self._rays[..., 1]                      # optical y is down for a level camera
            with np.errstate(divide='ignore', invalid='ignore'):
                t = np.where(down > 1e-6, zc / down, np.inf).astype(np.float32)
            ground = t <= c.max_distance
            haze = np.clip(np.where(ground, t, c.max_distance) / (1.6 * c.max_distance), 0.0, 0.6)
            haze = haze.astype(np.float32)[..., None]
            cache[key] = {
                'ground': ground, 'depth': np.where(ground, t, np.inf),
                'ahead': np.where(ground, t, 0.0).astype(np.float32),
                'right': np.where(ground, t * self._rays[..., 0], 0.0).astype(np.float32),
                'keep': 1.0 - haze, 'haze_colour': _SKY_HORIZON * haze,
            }
        return cache[key]

    # -- geometry --------------------------------------------------------------------------------
    def camera_pose(self, base: Pose2D) -> tuple[np.ndarray, np.ndarray]:
        """Camera position ``(3,)`` and rotation (optical -> map) at vehicle pose ``base``."""
        return sensor_pose_in_map(base, self.mount)

    def project(self, base: Pose2D, points_map: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels ``(n, 2)`` (u, v) and depths ``(n,)`` (m along the optical axis) of map points ``(n, 3)``."""
        origin, rot = self.camera_pose(base)
        p = (np.asarray(points_map, dtype=np.float64) - origin) @ rot
        z = p[:, 2]
        with np.errstate(divide='ignore', invalid='ignore'):
            uv = np.column_stack([self.fx * p[:, 0] / z + self.cx, self.fx * p[:, 1] / z + self.cy])
        return uv, z

    # -- rendering ----------------------------------------------------------------------------------
    def render(self, base: Pose2D, people: PeopleState, rng: np.random.Generator | None = None) -> np.ndarray:
        """One BGR frame ``(height, width, 3)`` uint8 seen from vehicle pose ``base`` (map)."""
        c = self.config
        rng = rng or self._rng
        origin, rot = self.camera_pose(base)
        zc = float(origin[2])
        W = c.width
        # 1. sky and ground: for a level camera at a fixed height, every pixel's ground point is
        # fixed in the camera's own horizontal frame; only its rotation by the heading changes
        g = self._ground_cache(zc)
        fwd = rot[:2, 2]
        fwd = fwd / max(float(np.hypot(fwd[0], fwd[1])), 1e-12)
        right = np.array([fwd[1], -fwd[0]])
        map_x = g['ahead'] * np.float32(fwd[0] / self.tex_res) + g['right'] * np.float32(right[0] / self.tex_res) \
            + np.float32((origin[0] - self.tex_x0) / self.tex_res - 0.5)
        map_y = g['ahead'] * np.float32(fwd[1] / self.tex_res) + g['right'] * np.float32(right[1] / self.tex_res) \
            + np.float32((origin[1] - self.tex_y0) / self.tex_res - 0.5)
        map_x[~g['ground']] = -1.0
        map_y[~g['ground']] = -1.0
        tex = cv2.remap(self.texture, map_x, map_y, cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_CONSTANT, borderValue=(70, 125, 95)).astype(np.float32)
        depth = g['depth'].copy()
        img = np.where(g['ground'][..., None], tex * g['keep'] + g['haze_colour'], self._sky)
        # 2. vertical prisms, by column
        self._paint_prisms(img, depth, origin, rot)
        # 3. people
        self._paint_people(img, depth, base, people, origin, rot)
        out = np.clip(img, 0, 255).astype(np.uint8)
        if c.blur_sigma > 0:
            out = cv2.GaussianBlur(out, (0, 0), c.blur_sigma)
        if c.noise_std > 0:
            # sensor noise from a fixed bank of noise images, picked and shifted at random
            plus, minus = self._noise_bank[int(rng.integers(len(self._noise_bank)))]
            shift = int(rng.integers(W))
            out = cv2.subtract(cv2.add(out, np.roll(plus, shift, axis=1)), np.roll(minus, shift, axis=1))
        return out

    def _paint_prisms(self, img: np.ndarray, depth: np.ndarray, origin: np.ndarray, rot: np.ndarray) -> None:
        c = self.config
        scene = self.scene
        H, W = c.height, c.width
        fwd = rot[:, 2]                            # optical axis in map (horizontal for a level camera)
        heading = math.atan2(fwd[1], fwd[0])
        col_az = heading - self._col_angle         # image x grows to the right = decreasing azimuth
        cos_a = np.cos(self._col_angle)
        half_fov = float(np.max(np.abs(self._col_angle))) + 0.02
        seg_idx, circ_idx = scene.nearby(origin, c.max_distance, heading, half_fov)
        ux, uy = np.cos(col_az)[:, None], np.sin(col_az)[:, None]
        ox, oy = origin[0], origin[1]
        hits_t = []
        # segments: all hits (not only the nearest)
        segs = scene.segments[seg_idx]
        if len(segs):
            px, py = segs[None, :, 0] - ox, segs[None, :, 1] - oy
            ex, ey = segs[None, :, 2] - segs[None, :, 0], segs[None, :, 3] - segs[None, :, 1]
            denom = ux * ey - uy * ex
            with np.errstate(divide='ignore', invalid='ignore'):
                t = (px * ey - py * ex) / denom
                s = (px * uy - py * ux) / denom
            ok = (np.abs(denom) > 1e-12) & (t > 0.05) & (s >= 0.0) & (s <= 1.0)
            hits_t.append(np.where(ok, t, np.inf))
            seg_s = s
        else:
            seg_s = np.zeros((W, 0))
        circ = scene.circles[circ_idx]
        if len(circ):
            cx, cy = circ[None, :, 0] - ox, circ[None, :, 1] - oy
            r = circ[None, :, 2]
            b = ux * cx + uy * cy
            disc = b * b - (cx * cx + cy * cy - r * r)
            with np.errstate(invalid='ignore'):
                t = b - np.sqrt(disc)
            ok = (disc >= 0.0) & (t > 0.05)
            hits_t.append(np.where(ok, t, np.inf))
        if not hits_t:
            return
        T = np.hstack(hits_t)                      # (W, S + C)
        n_seg = len(segs)
        n_circ = len(circ_idx)
        K = min(4, T.shape[1])
        if T.shape[1] > K:
            nearest = np.argpartition(T, K - 1, axis=1)[:, :K]
        else:
            nearest = np.tile(np.arange(T.shape[1]), (W, 1))
        tk = np.take_along_axis(T, nearest, axis=1)
        order = np.argsort(tk, axis=1)            # near to far
        prim = np.take_along_axis(nearest, order, axis=1).T      # (K, W)
        t = np.take_along_axis(tk, order, axis=1).T              # (K, W)
        valid = np.isfinite(t) & (t < c.max_distance)
        t = np.where(valid, t, c.max_distance)
        cols = np.arange(W)
        is_seg = prim < n_seg
        si = np.clip(prim, 0, max(n_seg - 1, 0))
        ci = np.clip(prim - n_seg, 0, max(n_circ - 1, 0))
        # per (rank, column): height interval, colour, material, normal
        zr = np.zeros((K, W, 2))
        colour = np.zeros((K, W, 3), dtype=np.float32)
        material = np.zeros((K, W), dtype=np.int16)
        nx = np.zeros((K, W))
        ny = np.zeros((K, W))
        along = np.zeros((K, W))
        hx = ox + t * np.cos(col_az)[None, :]
        hy = oy + t * np.sin(col_az)[None, :]
        if n_seg:
            g = seg_idx[si]
            sg = segs[si]
            zr = np.where(is_seg[..., None], scene.segment_z[g], zr)
            colour = np.where(is_seg[..., None], scene.segment_color[g].astype(np.float32), colour)
            material = np.where(is_seg, scene.segment_material[g], material)
            nx = np.where(is_seg, -(sg[..., 3] - sg[..., 1]), nx)
            ny = np.where(is_seg, sg[..., 2] - sg[..., 0], ny)
            seg_len = np.hypot(sg[..., 2] - sg[..., 0], sg[..., 3] - sg[..., 1])
            along = np.where(is_seg, seg_s[cols[None, :], si] * seg_len, 0.0)
        if n_circ:
            g = circ_idx[ci]
            cc = circ[ci]
            zc_ = scene.circle_z[g]
            mat_c = scene.circle_material[g]
            # tree canopies are ellipsoids: the column's chord sets the vertical extent
            off = np.abs(-np.sin(col_az)[None, :] * (cc[..., 0] - ox) + np.cos(col_az)[None, :] * (cc[..., 1] - oy))
            frac = np.sqrt(np.clip(1.0 - (off / cc[..., 2]) ** 2, 0.0, 1.0))
            mid = 0.5 * (zc_[..., 0] + zc_[..., 1])
            half = 0.5 * (zc_[..., 1] - zc_[..., 0]) * frac
            canopy = mat_c == Scene.FOLIAGE
            zc_ = np.where(canopy[..., None], np.stack([mid - half, mid + half], axis=-1), zc_)
            circ_mask = ~is_seg
            zr = np.where(circ_mask[..., None], zc_, zr)
            colour = np.where(circ_mask[..., None], scene.circle_color[g].astype(np.float32), colour)
            material = np.where(circ_mask, mat_c, material)
            nx = np.where(circ_mask, hx - cc[..., 0], nx)
            ny = np.where(circ_mask, hy - cc[..., 1], ny)
        nn = np.maximum(np.hypot(nx, ny), 1e-9)
        sun = (0.45, 0.75)
        lam = 0.55 + 0.45 * np.abs((nx * sun[0] + ny * sun[1]) / nn)
        haze = np.clip(t / (1.6 * c.max_distance), 0.0, 0.6)[..., None]
        colour = (colour * lam[..., None]) * (1.0 - haze) + _SKY_HORIZON * haze
        z_opt = t * cos_a[None, :]
        top = self.cy - self.fx * (zr[..., 1] - origin[2]) / z_opt
        bot = self.cy - self.fx * (zr[..., 0] - origin[2]) / z_opt
        rows = np.arange(H, dtype=np.float32)[:, None, None]
        top_wk = np.ascontiguousarray(np.where(valid, top, np.inf).T, dtype=np.float32)[None]
        bot_wk = np.ascontiguousarray(bot.T, dtype=np.float32)[None]
        z_wk = np.ascontiguousarray(z_opt.T, dtype=np.float32)[None]
        cover = (rows >= top_wk) & (rows <= bot_wk) & (z_wk < depth.astype(np.float32)[:, :, None])  # (H, W, K)
        hit = cover.any(axis=2)
        if not np.any(hit):
            return
        win = np.argmax(cover, axis=2)           # nearest covering rank of each pixel
        vv, uu = np.nonzero(hit)
        kk = win[vv, uu]
        pix = colour[kk, uu]
        zo = z_opt[kk, uu]
        # windows on buildings: a grid of darker panes on every floor
        z_pix = origin[2] - (vv - self.cy) * zo / self.fx
        a = np.mod(along[kk, uu], 3.2)
        zf = np.mod(z_pix, 3.5)
        window = (material[kk, uu] == Scene.BUILDING) & (a > 0.9) & (a < 2.5) & (zf > 1.1) & (zf < 2.6) & (z_pix > 1.0)
        pix[window] = pix[window] * 0.45 + np.float32([60, 50, 40])
        leaf = material[kk, uu] == Scene.FOLIAGE
        if np.any(leaf):
            pix[leaf] += (np.sin(vv[leaf] * 1.7 + uu[leaf] * 2.3) * np.cos(vv[leaf] * 0.9 - uu[leaf] * 1.1) * 18.0)[:, None]
        img[vv, uu] = pix
        depth[vv, uu] = zo

    def _paint_people(self, img: np.ndarray, depth: np.ndarray, base: Pose2D, people: PeopleState,
                      origin: np.ndarray, rot: np.ndarray) -> None:
        if len(people) == 0:
            return
        c = self.config
        H, W = c.height, c.width
        joints = skeleton(people)                  # (P, J, 3)
        P, J, _ = joints.shape
        uv, z = self.project(base, joints.reshape(-1, 3))
        uv = uv.reshape(P, J, 2)
        z = z.reshape(P, J)
        centre_depth = z[:, 14]
        order = np.argsort(-centre_depth)
        for p in order:
            d = centre_depth[p]
            if not (0.5 < d < 60.0) or np.any(z[p] < 0.2):
                continue
            pts = uv[p]
            lo = np.floor(pts.min(axis=0)).astype(int) - 8
            hi = np.ceil(pts.max(axis=0)).astype(int) + 8
            if hi[0] < 0 or hi[1] < 0 or lo[0] >= W or lo[1] >= H:
                continue
            x0, y0 = max(lo[0], 0), max(lo[1], 0)
            x1, y1 = min(hi[0], W - 1), min(hi[1], H - 1)
            if x1 <= x0 or y1 <= y0:
                continue
            patch = np.zeros((y1 - y0 + 1, x1 - x0 + 1, 3), dtype=np.uint8)
            mask = np.zeros(patch.shape[:2], dtype=np.uint8)
            self._draw_figure(patch, mask, pts - np.array([x0, y0]), d, int(people.person_id[p]), people.stature[p])
            region = (slice(y0, y1 + 1), slice(x0, x1 + 1))
            visible = (mask > 0) & (d < depth[region])
            img_region = img[region]
            img_region[visible] = patch[visible]
            depth[region][visible] = d

    def _draw_figure(self, patch: np.ndarray, mask: np.ndarray, pts: np.ndarray, depth: float, person_id: int,
                     stature: float) -> None:
        """Draw one figure into ``patch`` (and its silhouette into ``mask``); ``pts`` are the joints in
        patch pixels (order of :data:`pedsem_ros.sim.body.JOINTS`)."""
        shirt, trousers, skin = _person_colours(person_id)
        px_per_m = self.fx / depth
        S = 8  # fixed-point shift for sub-pixel drawing
        q = np.round(pts * (1 << S)).astype(np.int32)

        def thick(metres: float) -> int:
            return max(1, int(round(metres * px_per_m)))

        def line(a: int, b: int, colour, width_m: float) -> None:
            for canvas, col in ((patch, tuple(int(v) for v in colour)), (mask, 255)):
                cv2.line(canvas, tuple(q[a]), tuple(q[b]), col, thick(width_m), cv2.LINE_AA, S)

        def poly(idx, colour) -> None:
            pts_i = q[list(idx)].reshape(-1, 1, 2)
            for canvas, col in ((patch, tuple(int(v) for v in colour)), (mask, 255)):
                cv2.fillConvexPoly(canvas, pts_i, col, cv2.LINE_AA, S)

        # legs (thigh wide, shank narrower), then the torso over the hips, then arms and head
        for hip, knee, foot in ((8, 10, 12), (9, 11, 13)):
            line(hip, knee, trousers, 0.15)
            line(knee, foot, trousers, 0.12)
            line(foot, foot, (30, 30, 30), 0.12)
        poly((2, 3, 9, 8), shirt)
        line(14, 1, shirt, 0.30)
        for sh, el, ha in ((2, 4, 6), (3, 5, 7)):
            line(sh, el, shirt, 0.10)
            line(el, ha, skin, 0.08)
        head_c = pts[0] + (pts[1] - pts[0]) * 0.45
        radius = max(1, int(round(0.11 * px_per_m)))
        centre = tuple(np.round(head_c * (1 << S)).astype(np.int32))
        cv2.circle(patch, centre, radius << S, tuple(int(v) for v in skin), -1, cv2.LINE_AA, S)
        cv2.circle(mask, centre, radius << S, 255, -1, cv2.LINE_AA, S)
        hair = tuple(np.round((head_c + (pts[0] - pts[1]) * 0.12) * (1 << S)).astype(np.int32))
        cv2.ellipse(patch, hair, (radius << S, max(1, radius * 2 // 3) << S), 0, 180, 360, (30, 35, 40), -1, cv2.LINE_AA, S)
