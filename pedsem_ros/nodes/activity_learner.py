"""activity_learner_node: track classification, clustering and the GP activity model (paper III-B, III-C).

Subscribes ``pedestrians/completed_tracks`` (completed tracks in ``map``, TRACKS QoS) and keeps
every distinct track it has seen (deduplicated by ``track_id``; with ``store_path`` set, the
aggregation store is read once at start as well). It relearns the activity model
(:class:`pedsem_ros.activity.activity_model.ActivityModel`) when ``min_new_tracks`` new tracks
have arrived since the last learning, or every ``relearn_period`` seconds (wall time) if any new
track arrived. Learning runs in a worker thread, so the executor keeps receiving tracks; the
result is published from the executor, all with MAP QoS (reliable, transient local, depth 1):

* ``activity/layers`` - ``PointCloud2`` grid layers (lossless float32, docs/interfaces.md) with
  the activity layers ``speed_mean speed_var vx_mean vx_var vy_mean vy_var direction_mean
  direction_var track_count observed p_a_mean p_a_var`` (``p_a_*``: the travel sense);
* ``activity/speed_grid`` - ``OccupancyGrid``: mean speed, 0..100 = 0..``display_max_speed``,
  -1 where unobserved;
* ``activity/direction_markers`` - ``MarkerArray``: arrows along the mean direction on observed
  cells, one every ``arrow_spacing`` m, length proportional to the mean speed;
* ``activity/summary`` - ``std_msgs/String``, JSON: track classes, cluster sizes, tuples,
  hyperparameters and the learning time (also kept as ``node.summary``).

:meth:`ActivityLearnerNode.learn_now` learns synchronously from every track (``pedsem replay``
uses it once at the end, with the count and timer triggers switched off).

The grid comes from ``road_map_yaml`` (a map_server YAML, as the semantic mapper uses), else from
``width``/``height``/``resolution``/``origin_x``/``origin_y``; with a zero width or height it
covers the tracks' bounding box plus ``auto_margin`` (what ``pedsem replay`` and ``pedsem live``
use without a road prior). Bad input (undecodable messages, a wrong
frame, non-finite rows) is logged, counted by reason in ``error_counts`` and skipped.
"""
from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from nav_msgs.msg import OccupancyGrid
from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from pedsem_ros import topics
from pedsem_ros.activity.activity_model import ACTIVITY_LAYERS, ActivityModel, ActivityModelError, LearningStopped
from pedsem_ros.activity.clustering import ClusteringError
from pedsem_ros.activity.gp import GPError
from pedsem_ros.activity.track_classification import TrackClassifier
from pedsem_ros.activity.workers import BACKENDS, shutdown_process_pool, warm_up_process_pool
from pedsem_ros.conversions.encoding import EncodingError, decode_completed_tracks, encode_grid_layers
from pedsem_ros.conversions.markers import arrows, marker_array
from pedsem_ros.conversions.occupancy import grid_to_occupancy_msg
from pedsem_ros.conversions.time import same_frame
from pedsem_ros.core.grid import GridGeometry, GridMap, MapFileError, load_map_server
from pedsem_ros.core.tracks import Track, points_to_tracks
from pedsem_ros.nodes.base import Param, PedsemNode, run_node
from pedsem_ros.nodes.qos import MAP_QOS, TRACKS_QOS

__all__ = ['ActivityLearnerNode', 'main', 'speed_occupancy', 'direction_arrow_cells']

_D = TrackClassifier()


def _gp_backend(value: Any) -> str | None:
    return None if value in BACKENDS else f'{value!r} is not one of {BACKENDS}'


_CLASSIFIER_NAMES = ('min_points', 'min_duration', 'max_plausible_speed', 'max_implausible_fraction',
                     'static_max_displacement', 'static_max_median_speed', 'static_min_duration',
                     'moving_min_displacement', 'moving_min_median_speed', 'moving_min_straightness',
                     'max_heading_change_rate', 'max_speed_iqr', 'heading_min_speed')
_GP_NAMES = {'gp_length_scale_init': 'length_scale', 'gp_max_hyper_points': 'max_hyper_points',
             'gp_hyper_block_size': 'hyper_block_size', 'gp_n_restarts': 'n_restarts',
             'gp_tile_size': 'tile_size', 'gp_variance_margin': 'variance_margin',
             'gp_mean_density': 'mean_density', 'gp_variance_density': 'variance_density'}


def speed_occupancy(speed: np.ndarray, observed: np.ndarray, max_speed: float) -> np.ndarray:
    """int8 display values: 0..100 for speeds 0..``max_speed`` (m/s) where observed, else -1."""
    value = np.rint(100.0 * np.clip(np.nan_to_num(speed) / max_speed, 0.0, 1.0)).astype(np.int8)
    return np.where(np.asarray(observed) > 0, value, np.int8(-1)).astype(np.int8)


def direction_arrow_cells(grid: GridMap, spacing: float, max_arrows: int) -> tuple[np.ndarray, np.ndarray]:
    """(row, col) of the observed cells on a lattice of ``spacing`` m (at most ``max_arrows``)."""
    step = max(1, int(round(spacing / grid.geometry.resolution)))
    observed = grid['observed'][::step, ::step] > 0
    rows, cols = np.nonzero(observed)
    rows, cols = rows * step, cols * step
    if rows.size > max_arrows:
        keep = np.linspace(0, rows.size - 1, max_arrows).astype(np.int64)
        rows, cols = rows[keep], cols[keep]
    return rows, cols


class ActivityLearnerNode(PedsemNode):
    """Activity learning from completed tracks (see the module docstring)."""

    NODE_NAME = 'activity_learner_node'
    CONFIG_NAME = 'activity_learner'
    PARAMETERS = (
        Param('map_frame', 'map', 'frame of the completed tracks and of the activity layers', read_only=True),
        Param('road_map_yaml', '', 'map_server YAML whose geometry the layers use; empty: width/height/... below',
              read_only=True),
        Param('resolution', 0.5, 'cell size when road_map_yaml is empty (0.5: about the width of one walking '
              'person), m', min=0.05, max=10.0, read_only=True),
        Param('origin_x', 0.0, 'x of the grid corner when road_map_yaml is empty, m', min=-1e7, max=1e7,
              read_only=True),
        Param('origin_y', 0.0, 'y of the grid corner when road_map_yaml is empty, m', min=-1e7, max=1e7,
              read_only=True),
        Param('width', 0, 'grid columns when road_map_yaml is empty; 0: fit the tracks', min=0, max=100000,
              read_only=True),
        Param('height', 0, 'grid rows when road_map_yaml is empty; 0: fit the tracks', min=0, max=100000,
              read_only=True),
        Param('auto_margin', 10.0, 'margin around the tracks of an automatic grid (10: five initial GP length '
              'scales, beyond the observed cells, about one length scale from the tracks), m', min=0.0, max=1000.0),
        Param('store_path', '', 'aggregation store (SQLite) read once at start; empty: only the topic',
              read_only=True),
        Param('min_tracks', 5, 'no learning before this many distinct tracks', min=1, max=10000000),
        Param('min_new_tracks', 20, 'relearn when this many new distinct tracks have arrived', min=1, max=10000000),
        Param('relearn_period', 60.0, 'relearn this often (wall time) if any new track arrived; 0: never, s',
              min=0.0, max=86400.0),
        Param('min_points', _D.min_points, 'classification: fewer observations is noisy', min=1, max=100000),
        Param('min_duration', _D.min_duration, 'classification: shorter is noisy, s', min=0.0, max=3600.0),
        Param('max_plausible_speed', _D.max_plausible_speed, 'classification: a faster step is implausible, m/s',
              min=0.1, max=100.0),
        Param('max_implausible_fraction', _D.max_implausible_fraction,
              'classification: more implausible steps is noisy', min=0.0, max=1.0),
        Param('static_max_displacement', _D.static_max_displacement,
              'classification: static needs a net displacement at most this, m', min=0.0, max=100.0),
        Param('static_max_median_speed', _D.static_max_median_speed,
              'classification: static needs a median speed at most this, m/s', min=0.0, max=10.0),
        Param('static_min_duration', _D.static_min_duration, 'classification: static needs at least this, s',
              min=0.0, max=3600.0),
        Param('moving_min_displacement', _D.moving_min_displacement,
              'classification: moving needs a net displacement at least this, m', min=0.0, max=1000.0),
        Param('moving_min_median_speed', _D.moving_min_median_speed,
              'classification: moving needs a median speed at least this, m/s', min=0.0, max=10.0),
        Param('moving_min_straightness', _D.moving_min_straightness,
              'classification: moving needs net / path length at least this', min=0.0, max=1.0),
        Param('max_heading_change_rate', _D.max_heading_change_rate,
              'classification: moving needs a heading change rate at most this, rad/s', min=0.0, max=100.0),
        Param('max_speed_iqr', _D.max_speed_iqr, 'classification: moving needs a speed IQR at most this, m/s',
              min=0.0, max=100.0),
        Param('heading_min_speed', _D.heading_min_speed,
              'classification: headings below this speed are ignored, m/s', min=0.0, max=10.0),
        Param('distance_const', 1.0, 'clustering: the constant c of sim = (1 - 2 dtheta/pi) / (d + c), m',
              min=1e-3, max=1000.0),
        Param('gp_length_scale_init', 2.0, 'GP: initial length scale, m', min=0.05, max=1000.0),
        Param('gp_length_scale_min', 0.25, 'GP: smallest length scale, m', min=0.01, max=1000.0),
        Param('gp_length_scale_max', 50.0, 'GP: largest length scale, m', min=0.05, max=10000.0),
        Param('gp_max_hyper_points', 3000, 'GP: subsample of the hyperparameter objective', min=10, max=1000000),
        Param('gp_hyper_block_size', 600, 'GP: block size of the composite likelihood', min=10, max=10000),
        Param('gp_n_restarts', 0, 'GP: extra optimiser starts', min=0, max=100),
        Param('gp_tile_size', 4.0, 'GP: variance tile side, length scales', min=0.5, max=100.0),
        Param('gp_variance_margin', 4.0, 'GP: data margin of a variance tile, length scales', min=0.0, max=20.0),
        Param('gp_mean_density', 2.0, 'GP: lattice nodes per length scale of the mean solve', min=0.5, max=8.0),
        Param('gp_variance_density', 1.5, 'GP: inducing nodes per length scale of variance tiles',
              min=0.5, max=8.0),
        Param('observed_var_ratio', 0.5, 'a cell is observed when every GP variance is below this x its prior',
              min=1e-6, max=1.0),
        Param('n_jobs', 2, 'threads or worker processes that learn and predict the three GPs', min=1, max=64),
        Param('gp_backend', 'processes', "where the GPs run: 'processes' (worker processes, in parallel and off "
              "the nodes' interpreter lock) or 'threads' (of this process)", validator=_gp_backend, read_only=True),
        Param('blas_threads', 1, 'BLAS threads while learning; 0: library default', min=0, max=256),
        Param('random_seed', 0, 'seed of the GP subsampling and restarts', min=0, max=2**31 - 1),
        Param('display_max_speed', 2.0, 'speed shown as 100 in activity/speed_grid, m/s', min=0.01, max=100.0),
        Param('arrow_spacing', 2.0, 'distance between direction arrows, m', min=0.05, max=1000.0),
        Param('arrow_length_per_speed', 1.0, 'arrow length per m/s of mean speed, s', min=0.01, max=100.0),
        Param('max_arrows', 5000, 'largest number of direction arrows', min=1, max=1000000),
    )

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(self.NODE_NAME, **kwargs)
        self.tracks: dict[int, Track] = {}
        self._lock = threading.Lock()
        self._new_since_learning = 0
        self._worker: threading.Thread | None = None
        self._finished: tuple[ActivityModel, GridMap] | None = None
        self._failure: str | None = None
        self.model: ActivityModel | None = None
        self.layers: GridMap | None = None
        self.summary: dict[str, Any] = {}
        self.learn_count = 0
        self._last_learn_wall = time.monotonic()
        self.geometry: GridGeometry | None = None
        if self.params.road_map_yaml:
            try:
                _, geometry = load_map_server(self.params.road_map_yaml, frame_id=self.params.map_frame)
                self.geometry = geometry
            except MapFileError as err:
                raise ValueError(f'cannot read road_map_yaml: {err}') from err
        elif self.params.width > 0 and self.params.height > 0:
            self.geometry = GridGeometry(self.params.resolution, self.params.width, self.params.height,
                                         self.params.origin_x, self.params.origin_y, self.params.map_frame)
        if self.params.store_path:
            self._load_store(Path(self.params.store_path))
        self.layers_pub = self.create_publisher(PointCloud2, topics.ACTIVITY_LAYERS, MAP_QOS)
        self.speed_pub = self.create_publisher(OccupancyGrid, topics.ACTIVITY_SPEED_GRID, MAP_QOS)
        self.markers_pub = self.create_publisher(MarkerArray, topics.ACTIVITY_DIRECTION_MARKERS, MAP_QOS)
        self.summary_pub = self.create_publisher(String, topics.ACTIVITY_SUMMARY, MAP_QOS)
        self.create_subscription(PointCloud2, topics.COMPLETED_TRACKS, self._on_tracks, TRACKS_QOS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._poll_timer = self.create_timer(0.05, self._poll, clock=steady)
        if self.params.gp_backend == 'processes':
            warm_up_process_pool(self.params.n_jobs)  # in the background: ready by the first learning

    # ------------------------------------------------------------------ input
    def _load_store(self, path: Path) -> None:
        if not path.exists():
            self.get_logger().warning(f'track store {path} does not exist (yet); using the topic only')
            return
        from pedsem_ros.perception.track_store import StoreError, TrackStore
        try:
            store = TrackStore(path)
            try:
                for track in store.iter_tracks():
                    self._add_track(track)
            finally:
                store.close()
        except (StoreError, OSError) as err:
            self.count_error('store_error', f'cannot read the track store {path}: {err}')
        self.get_logger().info(f'{len(self.tracks)} tracks read from the store {path}')

    def _add_track(self, track: Track) -> bool:
        if not (np.all(np.isfinite(track.xy)) and np.all(np.isfinite(track.v)) and np.all(np.isfinite(track.t))):
            self.count_error('bad_track', f'track {track.track_id} has non-finite values, skipped')
            return False
        with self._lock:
            if track.track_id in self.tracks:
                return False
            self.tracks[track.track_id] = track
            self._new_since_learning += 1
        return True

    def _on_tracks(self, msg: PointCloud2) -> None:
        if not same_frame(msg.header.frame_id, self.params.map_frame):
            self.count_error('wrong_frame', f'completed tracks in {msg.header.frame_id!r}, expected '
                                            f'{self.params.map_frame!r}')
            return
        try:
            tracks = points_to_tracks(decode_completed_tracks(msg))
        except (EncodingError, ValueError) as err:
            self.count_error('bad_encoding', str(err))
            return
        for track in tracks:
            self._add_track(track)
        if self._new_since_learning >= self.params.min_new_tracks:
            self._start_learning()

    # ------------------------------------------------------------------ learning
    def _grid_geometry(self, tracks: list[Track]) -> GridGeometry:
        if self.geometry is not None:
            return self.geometry
        xy = np.concatenate([t.xy for t in tracks])
        m = self.params.auto_margin
        lo, hi = xy.min(axis=0) - m, xy.max(axis=0) + m
        res = self.params.resolution
        lo = np.floor(lo / res) * res
        geometry = GridGeometry.from_bounds(lo[0], lo[1], hi[0], hi[1], res, self.params.map_frame)
        if geometry.width < 2 or geometry.height < 2:
            geometry = GridGeometry(res, max(2, geometry.width), max(2, geometry.height), lo[0], lo[1],
                                    self.params.map_frame)
        return geometry

    def _model(self) -> ActivityModel:
        p = self.params
        classifier = TrackClassifier(**{name: getattr(p, name) for name in _CLASSIFIER_NAMES})
        gp = {target: getattr(p, name) for name, target in _GP_NAMES.items()}
        gp['length_scale_bounds'] = (p.gp_length_scale_min, max(p.gp_length_scale_max, p.gp_length_scale_min * 1.01))
        gp['length_scale'] = min(max(gp['length_scale'], p.gp_length_scale_min), p.gp_length_scale_max)
        return ActivityModel(classifier, distance_const=p.distance_const, gp_params=gp,
                             observed_var_ratio=p.observed_var_ratio, n_jobs=p.n_jobs, backend=p.gp_backend,
                             blas_threads=p.blas_threads if p.blas_threads > 0 else None,
                             random_state=p.random_seed)

    def _start_learning(self) -> None:
        if self._worker is not None and self._worker.is_alive():
            return
        with self._lock:
            if len(self.tracks) < self.params.min_tracks or self._new_since_learning == 0:
                return
            tracks = list(self.tracks.values())
            self._new_since_learning = 0
        model = self._model()
        geometry = self._grid_geometry(tracks)
        self._last_learn_wall = time.monotonic()
        self._worker = threading.Thread(target=self._learn, args=(model, tracks, geometry),
                                        name='activity_learning', daemon=True)
        self._worker.start()

    def learn_now(self) -> GridMap | None:
        """Learn from every track now, in the calling thread, publish and return the layers.

        For replay and batch use (``pedsem replay`` calls it once at the end). Waits for a running
        worker first. Returns None (and counts ``learning_failed``) when nothing can be learned,
        e.g. no moving track.
        """
        worker = self._worker
        if worker is not None:
            worker.join()
        self._poll_results()
        with self._lock:
            tracks = list(self.tracks.values())
            self._new_since_learning = 0
        if not tracks:
            self.count_error('learning_failed', 'no tracks to learn from')
            return None
        self._learn(self._model(), tracks, self._grid_geometry(tracks))
        learned = self._finished is not None
        self._poll_results()
        return self.layers if learned else None

    def _learn(self, model: ActivityModel, tracks: list[Track], geometry: GridGeometry) -> None:
        """Worker thread: no ROS calls here; the executor publishes the result in :meth:`_poll`."""
        try:
            layers = model.fit_predict_layers(tracks, geometry)   # predicts each GP once it is fitted
        except LearningStopped:
            return  # the node is shutting down: nothing to count or publish
        except (ActivityModelError, ClusteringError, GPError, ValueError, np.linalg.LinAlgError) as err:
            self._failure = f'learning from {len(tracks)} tracks failed: {err}'
            return
        self._finished = (model, layers)

    def _poll_results(self) -> None:
        """Count a failed learning, or adopt and publish a finished one (executor thread)."""
        if self._failure is not None:
            message, self._failure = self._failure, None
            self.count_error('learning_failed', message)
        if self._finished is not None:
            (model, layers), self._finished = self._finished, None
            self.model, self.layers = model, layers
            self.learn_count += 1
            self._publish(model, layers)

    def _poll(self) -> None:
        self._poll_results()
        period = self.params.relearn_period
        if period > 0.0 and time.monotonic() - self._last_learn_wall >= period and self._new_since_learning > 0:
            self._start_learning()
        elif self._new_since_learning >= self.params.min_new_tracks:
            self._start_learning()

    # ------------------------------------------------------------------ output
    def _publish(self, model: ActivityModel, layers: GridMap) -> None:
        if not self.context.ok():
            return
        stamp = self.get_clock().now().to_msg()
        geometry = layers.geometry
        self.layers_pub.publish(encode_grid_layers(layers, list(ACTIVITY_LAYERS), stamp=stamp))
        occupancy = speed_occupancy(layers['speed_mean'], layers['observed'], self.params.display_max_speed)
        self.speed_pub.publish(grid_to_occupancy_msg(occupancy, geometry, stamp))
        rows, cols = direction_arrow_cells(layers, self.params.arrow_spacing, self.params.max_arrows)
        x, y = geometry.cell_to_world(rows, cols)
        speed = np.clip(layers['speed_mean'][rows, cols], 0.05, None)
        markers = arrows(np.column_stack([x, y]), layers['direction_mean'][rows, cols],
                         speed * self.params.arrow_length_per_speed, geometry.frame_id, stamp, ns='activity_direction')
        self.markers_pub.publish(marker_array(markers, geometry.frame_id, stamp, replace=True))
        summary = {'stamp': stamp.sec + 1e-9 * stamp.nanosec, **model.summary()}
        self.summary = summary
        self.summary_pub.publish(String(data=json.dumps(summary)))
        self.get_logger().info(
            f'activity model #{self.learn_count}: {summary["moving"]} moving of {summary["tracks_total"]} tracks '
            f'(A {summary["cluster_a"]}, B {summary["cluster_b"]}), {summary["tuples"]} tuples, '
            f'{geometry.width}x{geometry.height} cells, {summary["learn_seconds"]:.1f} s')

    def on_shutdown(self) -> None:
        if self.params.gp_backend == 'processes':
            shutdown_process_pool()  # ends a fit in progress: its result is not wanted any more
        worker = self._worker
        if worker is not None and worker.is_alive():
            worker.join(timeout=0.1)


def main(args: list[str] | None = None) -> int:
    return run_node(ActivityLearnerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
