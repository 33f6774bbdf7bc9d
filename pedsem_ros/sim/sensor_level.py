"""Sensor-level generator: a rosbag2 bag of what the golf cart's sensors see, with ground truth.

:func:`generate_sensor_dataset` simulates the crowd, the vehicle, its odometry and localisation,
and ray-casts / renders every sensor frame, writing the dataset layout of docs/interfaces.md:

==================================  ================================================  ==========================
topic                               type                                              rate
==================================  ================================================  ==========================
``scan``                            ``sensor_msgs/LaserScan`` (frame ``laser``)       ``laser.rate_hz`` (15 Hz)
``lidar/points``                    ``sensor_msgs/PointCloud2`` x y z intensity ring  ``lidar.rate_hz`` (12.5 Hz)
``camera/image_raw/compressed``     ``sensor_msgs/CompressedImage`` (jpeg)            ``camera.rate_hz`` (5 Hz)
 (or ``camera/image_raw``)          ``sensor_msgs/Image`` (``bgr8``) if fmt is raw
``camera/camera_info``              ``sensor_msgs/CameraInfo``                        with each image
``odom``                            ``nav_msgs/Odometry`` odom -> base_link           50 Hz
``localization/pose``               ``geometry_msgs/PoseWithCovarianceStamped`` map   8 Hz, jumps, dropouts
``ground_truth/pedestrians``        PointCloud2 (person_id x y z vx vy kind), map     with each scan
``ground_truth/pedestrians_base``   the same in base_link                             with each scan
``ground_truth/vehicle``            ``nav_msgs/Odometry`` map -> base_link            50 Hz
==================================  ================================================  ==========================

Everything is deterministic for a given seed: each stream draws from its own generator spawned
from ``numpy.random.SeedSequence(seed)``. Message stamps start at ``start_time`` (s); bag times
equal the stamps. The bag is written with :class:`pedsem_ros.bag.BagWriter` with canonical CDR
padding, so that the same seed gives byte-identical messages, into zstd-compressed MCAP chunks
unless ``compress`` is off.
"""
from __future__ import annotations

import array
import dataclasses
import math
import time as wallclock
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import CameraInfo, LaserScan

from .. import topics
from ..bag import BagWriter
from ..conversions.encoding import GROUND_TRUTH_DTYPE, encode_ground_truth
from ..conversions.image import array_to_compressed, array_to_image
from ..conversions.pointcloud import array_to_pointcloud2
from ..conversions.time import ns_to_time_msg
from ..core.geometry import yaw_to_quaternion
from .camera import Camera, CameraConfig
from .dataset import prepare_output_dir, write_static_files
from .pedestrians import PedestrianNetwork, PedestrianParams, simulate_crowd
from .raycast import LaserConfig, LaserScanner, LidarConfig, MultiLayerLidar
from .vehicle import (
    LocalisationParams,
    OdometryParams,
    VehicleParams,
    simulate_localisation,
    simulate_odometry,
    simulate_vehicle,
)
from .world import World, load_world

__all__ = ['SensorSimConfig', 'SensorRunSummary', 'generate_sensor_dataset', 'DEFAULT_START_TIME']

DEFAULT_START_TIME = 1_700_000_000.0


@dataclasses.dataclass
class SensorSimConfig:
    """Everything the sensor-level generator can vary (see the module docstring for the topics).

    ``pedestrians`` overrides the world's ``pedestrians:`` section (keys of
    :class:`pedsem_ros.sim.pedestrians.PedestrianParams`). Set ``laser``/``lidar``/``camera`` to
    ``None`` to leave a sensor out.
    """

    laser: LaserConfig | None = dataclasses.field(default_factory=LaserConfig)
    lidar: LidarConfig | None = dataclasses.field(default_factory=LidarConfig)
    camera: CameraConfig | None = dataclasses.field(default_factory=CameraConfig)
    odometry: OdometryParams = dataclasses.field(default_factory=OdometryParams)
    localisation: LocalisationParams = dataclasses.field(default_factory=LocalisationParams)
    vehicle: VehicleParams = dataclasses.field(default_factory=VehicleParams)
    pedestrians: dict[str, Any] = dataclasses.field(default_factory=dict)
    start_time: float = DEFAULT_START_TIME
    crowd_dt: float = 0.1
    compress: bool = True

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None) -> SensorSimConfig:
        """Build from nested mappings (``config/simulator.yaml``'s ``sensors:`` section).

        A sensor given as ``false`` or ``null`` is left out; unknown keys raise ``ValueError``.
        """
        values = dict(values or {})
        out = cls()
        sections = {'laser': LaserConfig, 'lidar': LidarConfig, 'camera': CameraConfig,
                    'odometry': OdometryParams, 'localisation': LocalisationParams, 'vehicle': VehicleParams}
        for key, value in values.items():
            if key in sections:
                if value is False or value is None:
                    if key in ('laser', 'lidar', 'camera'):
                        setattr(out, key, None)
                        continue
                    raise ValueError(f'{key} cannot be disabled')
                names = {f.name for f in dataclasses.fields(sections[key])}
                unknown = sorted(set(value) - names)
                if unknown:
                    raise ValueError(f'unknown {key} setting(s) {unknown}; known: {sorted(names)}')
                fixed = {k: tuple(v) if isinstance(v, list) else v for k, v in value.items()}
                setattr(out, key, sections[key](**fixed))
            elif key == 'pedestrians':
                out.pedestrians = dict(value or {})
            elif key in ('start_time', 'crowd_dt'):
                setattr(out, key, float(value))
            elif key == 'compress':
                out.compress = bool(value)
            else:
                raise ValueError(f'unknown sensor-generator setting {key!r}')
        return out


@dataclasses.dataclass
class SensorRunSummary:
    """What a run wrote: the dataset directory, message counts per topic, sizes and timings."""

    root: Path
    duration_s: float
    seed: int
    counts: dict[str, int]
    bag_bytes: int
    wall_s: float
    cpu_s: float
    n_agents: int

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second (> 1 is faster than real time)."""
        return self.duration_s / self.wall_s if self.wall_s > 0 else math.inf


# ---- message builders ----------------------------------------------------------------------------
def _covariance6(diag: tuple[float, ...]) -> np.ndarray:
    cov = np.zeros(36)
    cov[::7] = diag
    return cov


def _pose_msg(target, x: float, y: float, yaw: float) -> None:
    target.position.x, target.position.y, target.position.z = float(x), float(y), 0.0
    q = yaw_to_quaternion(yaw)
    target.orientation.x, target.orientation.y, target.orientation.z, target.orientation.w = (float(v) for v in q)


def _odometry(stamp_ns: int, frame: str, child: str, x: float, y: float, yaw: float, v: float, omega: float,
              pose_cov: np.ndarray, twist_cov: np.ndarray, reuse: Odometry | None = None) -> Odometry:
    """An Odometry message (``reuse`` is filled in place: building rclpy messages is slow, and the
    bag writer serialises each message as soon as it is written)."""
    msg = reuse if reuse is not None else Odometry()
    msg.header.stamp = ns_to_time_msg(stamp_ns)
    if reuse is None:
        msg.header.frame_id = frame
        msg.child_frame_id = child
        msg.pose.covariance = pose_cov
        msg.twist.covariance = twist_cov
    _pose_msg(msg.pose.pose, x, y, yaw)
    msg.twist.twist.linear.x = float(v)
    msg.twist.twist.angular.z = float(omega)
    return msg


def _laser_scan(stamp_ns: int, cfg: LaserConfig, ranges: np.ndarray, intensities: np.ndarray) -> LaserScan:
    msg = LaserScan()
    msg.header.stamp = ns_to_time_msg(stamp_ns)
    msg.header.frame_id = cfg.frame_id
    angles = cfg.angles
    msg.angle_min = float(angles[0])
    msg.angle_max = float(angles[-1])
    msg.angle_increment = float(math.radians(cfg.resolution_deg))
    msg.scan_time = float(1.0 / cfg.rate_hz)
    msg.time_increment = 0.0  # the simulated sweep is instantaneous
    msg.range_min = float(cfg.range_min)
    msg.range_max = float(cfg.range_max)
    msg.ranges = array.array('f', np.asarray(ranges, dtype=np.float32).tobytes())
    msg.intensities = array.array('f', np.asarray(intensities, dtype=np.float32).tobytes())
    return msg


def _camera_info(stamp_ns: int, cfg: CameraConfig) -> CameraInfo:
    msg = CameraInfo()
    msg.header.stamp = ns_to_time_msg(stamp_ns)
    msg.header.frame_id = cfg.frame_id
    msg.width, msg.height = int(cfg.width), int(cfg.height)
    msg.distortion_model = 'plumb_bob'
    msg.d = [0.0] * 5
    K = cfg.K
    msg.k = K.ravel().astype(np.float64)
    msg.r = np.eye(3).ravel()
    msg.p = np.hstack([K, np.zeros((3, 1))]).ravel()
    return msg


def _stream_times(t0: float, duration: float, rate: float, phase: float) -> np.ndarray:
    n = int(math.floor((duration - phase) * rate + 1e-9)) + 1
    return t0 + phase + np.arange(max(n, 0)) / rate


def _quantise(values: np.ndarray, quantum: float = 1.0 / 1024.0) -> np.ndarray:
    """Round to a binary fraction (1/1024 m is about 1 mm): harmless, and the bag compresses better."""
    return np.round(np.asarray(values) / quantum) * quantum


def _ns(t: float) -> int:
    return int(round(t * 1e9))


# ---- the generator --------------------------------------------------------------------------------
def generate_sensor_dataset(world: World | str, out_dir: str | Path, duration_s: float = 180.0, seed: int = 0,
                            config: SensorSimConfig | None = None, overwrite: bool = False,
                            progress: Callable[[float], None] | None = None) -> SensorRunSummary:
    """Simulate ``duration_s`` seconds and write a sensor-level dataset to ``out_dir``.

    ``world`` is a :class:`World` or a world name/path. ``progress`` (optional) is called with the
    fraction done. Returns a :class:`SensorRunSummary`.
    """
    if isinstance(world, (str, Path)):
        world = load_world(world)
    if not (duration_s > 0.0 and math.isfinite(duration_s)):
        raise ValueError(f'duration_s must be a positive number of seconds, got {duration_s!r}')
    cfg = config or SensorSimConfig()
    wall0, cpu0 = wallclock.perf_counter(), wallclock.process_time()
    paths = prepare_output_dir(out_dir, overwrite)
    streams = np.random.SeedSequence(int(seed)).spawn(8)
    rng = {name: np.random.default_rng(s) for name, s in
           zip(('vehicle', 'crowd', 'odom', 'loc', 'laser', 'lidar', 'camera', 'spare'), streams)}
    t0 = cfg.start_time
    truth = simulate_vehicle(world, t0, duration_s, rng['vehicle'], cfg.vehicle, rate_hz=cfg.odometry.rate_hz)
    params = PedestrianParams.from_mapping(world.pedestrian_defaults, **cfg.pedestrians)
    network = PedestrianNetwork(world)
    crowd = simulate_crowd(world, t0, t0 + duration_s, rng['crowd'], params, dt=cfg.crowd_dt, network=network)
    odom = simulate_odometry(truth, rng['odom'], cfg.odometry)
    loc = simulate_localisation(truth, rng['loc'], cfg.localisation)
    scene = world.static_scene()
    laser = LaserScanner(cfg.laser) if cfg.laser else None
    lidar = MultiLayerLidar(cfg.lidar) if cfg.lidar else None
    camera = Camera(world, cfg.camera) if cfg.camera else None
    # the timeline: every message of every stream, in time order
    times: dict[str, np.ndarray] = {
        'odom': odom.t, 'loc': loc.t, 'gt_vehicle': truth.t,
    }
    if laser:
        times['laser'] = _stream_times(t0, duration_s, cfg.laser.rate_hz, 0.003)
    if lidar:
        times['lidar'] = _stream_times(t0, duration_s, cfg.lidar.rate_hz, 0.011)
    if camera:
        times['camera'] = _stream_times(t0, duration_s, cfg.camera.rate_hz, 0.017)
    gt_rate = cfg.laser.rate_hz if laser else (cfg.lidar.rate_hz if lidar else 10.0)
    times['gt_people'] = _stream_times(t0, duration_s, gt_rate, 0.003)
    names = list(times)
    all_t = np.concatenate([times[n] for n in names])
    which = np.concatenate([np.full(len(times[n]), i) for i, n in enumerate(names)])
    index = np.concatenate([np.arange(len(times[n])) for n in names])
    order = np.lexsort((which, all_t))
    # covariances reported in the messages
    op = cfg.odometry
    odom_pose_cov = _covariance6((0.05 ** 2, 0.05 ** 2, 1e-6, 1e-6, 1e-6, 0.02 ** 2))
    odom_twist_cov = _covariance6((op.speed_noise_std ** 2, 1e-4, 1e-6, 1e-6, 1e-6, op.yaw_rate_noise_std ** 2))
    loc_cov = _covariance6((loc.std_xy ** 2, loc.std_xy ** 2, 1e-6, 1e-6, 1e-6, loc.std_yaw ** 2))
    zero_cov = np.zeros(36)
    odom_msg = _odometry(0, 'odom', 'base_link', 0.0, 0.0, 0.0, 0.0, 0.0, odom_pose_cov, odom_twist_cov)
    gt_msg = _odometry(0, world.frame_id, 'base_link', 0.0, 0.0, 0.0, 0.0, 0.0, zero_cov, zero_cov)
    loc_msg = PoseWithCovarianceStamped()
    loc_msg.header.frame_id = world.frame_id
    loc_msg.pose.covariance = loc_cov
    info_msg = _camera_info(0, cfg.camera) if cfg.camera else None
    counts: dict[str, int] = {}
    image_topic = topics.CAMERA_IMAGE if (camera and cfg.camera.fmt == 'raw') else topics.CAMERA_IMAGE_COMPRESSED
    with BagWriter(paths.bag, canonical=True, compression='zstd' if cfg.compress else None) as bag:
        def write(topic: str, msg: Any, t_ns: int) -> None:
            bag.write(topic, msg, t_ns)
            counts[topic] = counts.get(topic, 0) + 1

        n_events = len(order)
        for step, k in enumerate(order):
            name, i = names[which[k]], int(index[k])
            t = float(all_t[k])
            t_ns = _ns(t)
            if name == 'odom':
                write(topics.ODOM, _odometry(t_ns, 'odom', 'base_link', odom.x[i], odom.y[i], odom.yaw[i],
                                             odom.v[i], odom.omega[i], odom_pose_cov, odom_twist_cov, odom_msg), t_ns)
            elif name == 'gt_vehicle':
                write(topics.GT_VEHICLE, _odometry(t_ns, world.frame_id, 'base_link', truth.x[i], truth.y[i],
                                                   truth.yaw[i], truth.v[i], truth.omega[i], zero_cov, zero_cov,
                                                   gt_msg), t_ns)
            elif name == 'loc':
                loc_msg.header.stamp = ns_to_time_msg(t_ns)
                _pose_msg(loc_msg.pose.pose, loc.x[i], loc.y[i], loc.yaw[i])
                write(topics.LOCALIZATION_POSE, loc_msg, t_ns)
            else:
                base = truth.pose_at(t)
                people = crowd.state_at(t)
                if name == 'laser':
                    ranges, intensities, _ = laser.scan(scene, people, base, rng['laser'])
                    write(topics.SCAN, _laser_scan(t_ns, cfg.laser, ranges, intensities), t_ns)
                elif name == 'lidar':
                    points, _ = lidar.scan(scene, people, base, rng['lidar'])
                    write(topics.LIDAR_POINTS, array_to_pointcloud2(points, cfg.lidar.frame_id, ns_to_time_msg(t_ns)), t_ns)
                elif name == 'camera':
                    pixels = camera.render(base, people, rng['camera'])
                    stamp = ns_to_time_msg(t_ns)
                    if cfg.camera.fmt == 'raw':
                        msg = array_to_image(pixels, 'bgr8', cfg.camera.frame_id, stamp)
                    else:
                        msg = array_to_compressed(pixels, 'bgr8', cfg.camera.fmt, cfg.camera.jpeg_quality,
                                                  cfg.camera.frame_id, stamp)
                    write(image_topic, msg, t_ns)
                    info_msg.header.stamp = stamp
                    write(topics.CAMERA_INFO, info_msg, t_ns)
                elif name == 'gt_people':
                    rows = np.zeros(len(people), dtype=GROUND_TRUTH_DTYPE)
                    rows['person_id'] = people.person_id
                    rows['x'], rows['y'] = _quantise(people.xy[:, 0]), _quantise(people.xy[:, 1])
                    rows['vx'] = _quantise(people.velocity[:, 0], 1 / 256)
                    rows['vy'] = _quantise(people.velocity[:, 1], 1 / 256)
                    rows['kind'] = people.kind
                    stamp = ns_to_time_msg(t_ns)
                    write(topics.GT_PEDESTRIANS, encode_ground_truth(rows, world.frame_id, stamp), t_ns)
                    inv = base.inverse()
                    local = inv.apply(people.xy) if len(people) else np.zeros((0, 2))
                    vel = inv.rotate(people.velocity) if len(people) else np.zeros((0, 2))
                    rows_b = rows.copy()
                    rows_b['x'], rows_b['y'] = _quantise(local[:, 0]), _quantise(local[:, 1])
                    rows_b['vx'], rows_b['vy'] = _quantise(vel[:, 0], 1 / 256), _quantise(vel[:, 1], 1 / 256)
                    write(topics.GT_PEDESTRIANS_BASE, encode_ground_truth(rows_b, 'base_link', stamp), t_ns)
            if progress is not None and step % 2000 == 0:
                progress(step / max(n_events, 1))
    generator = {
        'generator': 'sensors', 'world': world.name, 'seed': int(seed), 'duration_s': float(duration_s),
        'start_time': cfg.start_time, 'agents': int(len(crowd)), 'counts': counts,
        'config': dataclasses.asdict(cfg),
    }
    write_static_files(world, paths.root, generator=generator)
    if progress is not None:
        progress(1.0)
    bag_bytes = sum(p.stat().st_size for p in paths.bag.rglob('*') if p.is_file())
    return SensorRunSummary(paths.root, float(duration_s), int(seed), counts, bag_bytes,
                            wallclock.perf_counter() - wall0, wallclock.process_time() - cpu0, len(crowd))
