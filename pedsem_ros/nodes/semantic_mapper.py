"""semantic_mapper_node: path, entrance/exit, crossing and sidewalk layers (paper Section IV).

Subscribes ``activity/layers`` (grid layers with the activity layers, MAP QoS) and, when
``road_map_yaml`` is empty, ``road_prior/grid`` (``OccupancyGrid``, road = free 0, MAP QoS). The
road links always come from ``road_links_yaml``. With ``exposure_sensor_range > 0`` it also
subscribes ``localization/pose`` (``PoseWithCovarianceStamped`` in ``map``, STREAM QoS) and maps
with the exposure of that sensor's view (:mod:`pedsem_ros.semantics.exposure`): cells seen too
briefly are unknown in every layer. Each time new activity arrives (or the road
prior or a parameter changes) it recomputes every layer with
:class:`pedsem_ros.semantics.semantic_map.SemanticMapper` and publishes, all with MAP QoS
(reliable, transient local, depth 1):

* ``semantic/<layer>`` – ``OccupancyGrid`` 100 class, 0 not, -1 unknown, for path,
  entrance_exit, crossing, sidewalk;
* ``semantic/<layer>_probability`` – ``OccupancyGrid`` ``round(100 p)``, -1 unknown;
* ``semantic/layers`` – lossless grid layers ``p_path p_entrance_exit p_crossing p_sidewalk intensity``;
* ``semantic/entrance_exit_objects`` – ``MarkerArray``, one cylinder (namespace
  ``entrance_exit``) and one text (``entrance_exit_labels``) per object, ``id`` = object index.

With ``save_directory`` set, every recomputation also writes the layers as map_server PGM + YAML
pairs, the objects as YAML and a PNG picture of the layers over the road map
(:meth:`SemanticMapperNode.save_outputs`, also the hook ``pedsem replay`` calls at the end;
``result_count`` tells it how many results have been published).

Bad input (undecodable layers, a wrong frame, grids that do not match the road prior, a road
prior without road) is logged, counted by reason in ``error_counts`` and skipped; the last good
result stays published.
"""
from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import OccupancyGrid
from sensor_msgs.msg import PointCloud2
from visualization_msgs.msg import MarkerArray

from pedsem_ros import topics
from pedsem_ros.conversions.encoding import EncodingError, decode_grid_layers, encode_grid_layers
from pedsem_ros.conversions.markers import cylinders, marker_array, texts
from pedsem_ros.conversions.occupancy import (
    OccupancyError,
    grid_to_occupancy_msg,
    occupancy_msg_to_grid,
    probability_to_occupancy_msg,
)
from pedsem_ros.conversions.poses import PoseMessageError, localisation_pose
from pedsem_ros.conversions.time import same_frame
from pedsem_ros.core.grid import GridMap
from pedsem_ros.nodes.base import Param, PedsemNode, run_node
from pedsem_ros.nodes.qos import MAP_QOS, STREAM_QOS
from pedsem_ros.semantics.exposure import ExposureError, sensor_exposure
from pedsem_ros.semantics.road_prior import (
    GeometryMismatchError,
    RoadLink,
    RoadPrior,
    RoadPriorError,
    build_road_prior,
    load_road_links,
    load_road_prior,
    road_mask_from_occupancy,
)
from pedsem_ros.semantics.semantic_map import (
    BINARY_LAYERS,
    PROBABILITY_LAYERS,
    REQUIRED_ACTIVITY_LAYERS,
    SemanticConfig,
    SemanticInputError,
    SemanticMapper,
    SemanticResult,
    binary_to_occupancy,
    save_semantic_result,
)

__all__ = ['SemanticMapperNode', 'main']


def _path_params(value: Any) -> str | None:
    return None if value in ('em', 'fixed') else f"path_params must be 'em' or 'fixed', got {value!r}"


def _intensity_local(value: Any) -> str | None:
    return None if value in ('across', 'square') else f"intensity_local must be 'across' or 'square', got {value!r}"


def _reference(value: Any) -> str | None:
    return None if value in ('link', 'boundary') else f"direction reference must be 'link' or 'boundary', got {value!r}"


def _connectivity(value: Any) -> str | None:
    return None if value in (4, 8) else f'mrf_connectivity must be 4 or 8, got {value!r}'


_D = SemanticConfig()
#: Parameters that configure the core, in the order of :class:`SemanticConfig`.
_CORE_PARAMETERS = (
    Param('intensity_window', _D.intensity_window, 'l: side of the local window of the intensity, cells', min=1, max=1001),
    Param('intensity_local', _D.intensity_local, "local window: 'across' (l cells across the cell's walking "
          "direction) or 'square' (the paper's l x l)", validator=_intensity_local),
    Param('expected_count', _D.expected_count, 'N_exp: expected distinct-track count on a path cell; <= 0: from the map\'s counts', min=0.0, max=1e4),
    Param('path_params', _D.path_params, "path MRF class parameters: 'em' (EM on the observed cells) or 'fixed'",
          validator=_path_params),
    Param('path_mean', _D.path_mean, "fixed mean intensity of path cells (path_params 'fixed', or EM fallback)",
          min=0.0, max=1.0),
    Param('path_std', _D.path_std, 'fixed standard deviation of path-cell intensity', min=1e-4, max=1.0),
    Param('nonpath_mean', _D.nonpath_mean, 'fixed mean intensity of non-path cells', min=0.0, max=1.0),
    Param('nonpath_std', _D.nonpath_std, 'fixed standard deviation of non-path intensity', min=1e-4, max=1.0),
    Param('path_min_std', _D.path_min_std, 'floor of the EM standard deviations', min=1e-4, max=0.5),
    Param('path_beta', _D.path_beta, 'beta: Potts weight of the path MRF', min=0.0, max=100.0),
    Param('mrf_connectivity', _D.mrf_connectivity, 'MRF neighbourhood: 4 or 8 (diagonals weigh beta/sqrt 2)',
          validator=_connectivity),
    Param('mrf_scale', _D.mrf_scale, 'integer capacity units per energy unit of the min cut (precision 0.5/scale)',
          min=1.0, max=1e8),
    Param('path_marginal_sweeps', _D.path_marginal_sweeps, 'Gibbs sweeps estimating the path_probability marginals '
          'of the path MRF; 0: the per-cell Gaussian posterior', min=0, max=100000),
    Param('path_marginal_seed', _D.path_marginal_seed, 'seed of the Gibbs sampler', min=0, max=2**31 - 1),
    Param('ee_prior', _D.ee_prior, 'p(EE): class prior of entrance/exit', min=1e-4, max=0.9999),
    Param('ee_epsilon', _D.ee_epsilon, 'epsilon: p(non-path | EE)', min=1e-6, max=0.5),
    Param('ee_k', _D.ee_k, 'k_ee = p(path | non-EE); <= 0: path area / road area', min=-1.0, max=0.9999),
    Param('ee_radius', _D.ee_radius, 'EE_r: entrance/exit cells lie within this distance of the road boundary, m',
          min=0.1, max=50.0),
    Param('ee_threshold', _D.ee_threshold, 'cells with p(EE | F) above this are entrance/exit cells', min=0.0, max=1.0),
    Param('ee_max_components', _D.ee_max_components, 'largest number of GMM components tried for EE objects',
          min=1, max=200),
    Param('ee_min_cells', _D.ee_min_cells, 'EE objects with fewer cells are dropped', min=1, max=100000),
    Param('ee_group_distance', _D.ee_group_distance, 'EE fragments closer than this share one mixture fit, m; '
          '0: one mixture over the whole map', min=0.0, max=1000.0),
    Param('ee_merge_distance', _D.ee_merge_distance, 'GMM components whose centres are closer than this are one '
          'entrance/exit object, m; 0: never merge', min=0.0, max=100.0),
    Param('ee_random_seed', _D.ee_random_seed, 'seed of the GMM initialisation', min=0, max=2**31 - 1),
    Param('ee_direction_reference', _D.ee_direction_reference,
          "entrance/exit direction feature against the nearest road 'link' (paper) or road 'boundary'",
          validator=_reference),
    Param('cr_prior', _D.cr_prior, 'p(CR): class prior of crossing', min=1e-4, max=0.9999),
    Param('cr_epsilon', _D.cr_epsilon, 'epsilon: p(non-path | CR)', min=1e-6, max=0.5),
    Param('cr_k', _D.cr_k, 'k_cr = p(path | non-CR); <= 0: path area / road area', min=-1.0, max=0.9999),
    Param('cr_sigma', _D.cr_sigma, 'std of (sum of distances to the two nearest EE objects - their expected sum '
          'across the road), m; <= 0: from the objects\' measured spreads', min=-1.0, max=50.0),
    Param('cr_span', _D.cr_span, 'the non-crossing density of that excess is 1/span, m; <= 0: twice the local '
          'road width', min=-1.0, max=1000.0),
    Param('cr_beta', _D.cr_beta, 'beta: Potts weight of the crossing MRF', min=0.0, max=100.0),
    Param('cr_min_fragment_cells', _D.cr_min_fragment_cells,
          'crossing fragments smaller than this are removed; 0: keep all', min=0, max=1000000),
    Param('sw_prior', _D.sw_prior, 'p(SW): class prior of sidewalk', min=1e-4, max=0.9999),
    Param('sw_epsilon', _D.sw_epsilon, 'epsilon: p(non-path | SW)', min=1e-6, max=0.5),
    Param('sw_k', _D.sw_k, 'k_sw = p(path | non-SW); <= 0: path area / road area', min=-1.0, max=0.9999),
    Param('sw_radius', _D.sw_radius, 'SW_r: sidewalk cells lie within this distance of the road boundary, m; '
          '<= 0: per cell from the measured walking band and the local road width', min=-1.0, max=50.0),
    Param('sw_beta', _D.sw_beta, 'beta: Potts weight of the sidewalk MRF', min=0.0, max=100.0),
    Param('sw_min_fragment_cells', _D.sw_min_fragment_cells,
          'sidewalk fragments smaller than this are removed; 0: keep all', min=0, max=1000000),
    Param('sw_direction_reference', _D.sw_direction_reference,
          "sidewalk direction feature against the nearest road 'link' (paper) or road 'boundary'",
          validator=_reference),
)
_CORE_NAMES = tuple(p.name for p in _CORE_PARAMETERS)
assert set(_CORE_NAMES) == {f.name for f in dataclasses.fields(SemanticConfig)}


class SemanticMapperNode(PedsemNode):
    """Semantic mapping from activity layers and the road prior (see the module docstring)."""

    NODE_NAME = 'semantic_mapper_node'
    CONFIG_NAME = 'semantic_mapper'
    PARAMETERS = (
        Param('map_frame', 'map', 'frame of the activity layers, the road prior and the outputs', read_only=True),
        Param('road_map_yaml', '', 'map_server YAML of the road surface (road = free); empty: subscribe road_prior/grid',
              read_only=True),
        Param('road_links_yaml', '', 'road_links.yaml with the spline control points of the road links', read_only=True),
        Param('save_directory', '', 'if set, every result is also written here (PGM + YAML per layer, PNG)'),
        Param('picture_pixels_per_cell', 2, 'pixels per cell of the saved PNG picture', min=1, max=16),
        Param('marker_height', 1.0, 'height of the entrance/exit cylinders, m', min=0.01, max=20.0),
        Param('exposure_sensor_range', 0.0, 'range of the sensor whose view makes the exposure, m; 0: no exposure '
              '(localization/pose is not used)', min=0.0, max=1000.0, read_only=True),
        Param('exposure_sensor_min_range', 0.0, 'minimum range of that sensor, m', min=0.0, max=1000.0, read_only=True),
        Param('exposure_sensor_fov_deg', 360.0, 'horizontal field of view of that sensor, degrees', min=1.0, max=360.0,
              read_only=True),
        Param('exposure_sensor_x', 0.0, 'that sensor\'s position ahead of base_link, m', min=-100.0, max=100.0,
              read_only=True),
    ) + _CORE_PARAMETERS

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(self.NODE_NAME, **kwargs)
        self.mapper = SemanticMapper(self._config())
        self.links: list[RoadLink] | None = None
        self.road: RoadPrior | None = None
        self.activity: GridMap | None = None
        self.activity_stamp = None
        self.result: SemanticResult | None = None
        self.recomputations = 0
        self.poses: list[tuple[float, float, float, float]] = []   # (t s, x m, y m, yaw rad) of base_link in map
        self._load_files()
        self.layer_pubs = {name: self.create_publisher(OccupancyGrid, topics.semantic_layer_topic(name), MAP_QOS)
                           for name in BINARY_LAYERS}
        self.probability_pubs = {name: self.create_publisher(OccupancyGrid, topics.semantic_probability_topic(name),
                                                             MAP_QOS) for name in BINARY_LAYERS}
        self.layers_pub = self.create_publisher(PointCloud2, topics.SEMANTIC_LAYERS, MAP_QOS)
        self.objects_pub = self.create_publisher(MarkerArray, topics.SEMANTIC_ENTRANCE_EXIT_OBJECTS, MAP_QOS)
        self.create_subscription(PointCloud2, topics.ACTIVITY_LAYERS, self._on_activity, MAP_QOS)
        if not self.params.road_map_yaml:
            self.create_subscription(OccupancyGrid, topics.ROAD_PRIOR_GRID, self._on_road_grid, MAP_QOS)
        if self.params.exposure_sensor_range > 0.0:
            self.create_subscription(PoseWithCovarianceStamped, topics.LOCALIZATION_POSE, self._on_pose, STREAM_QOS)

    # ------------------------------------------------------------------ configuration
    def _config(self) -> SemanticConfig:
        return SemanticConfig(**{name: getattr(self.params, name) for name in _CORE_NAMES})

    def on_parameters_changed(self, names: list[str]) -> None:
        if any(name in _CORE_NAMES for name in names):
            self.mapper = SemanticMapper(self._config())
            self._recompute()

    def _load_files(self) -> None:
        if not self.params.road_links_yaml:
            self.get_logger().warning('road_links_yaml is not set: no semantic layers can be computed')
            return
        try:
            if self.params.road_map_yaml:
                self.road = load_road_prior(self.params.road_map_yaml, self.params.road_links_yaml)
                self.links = self.road.links
                self.get_logger().info(f'road prior {self.params.road_map_yaml}: {self.road.geometry.width}x'
                                       f'{self.road.geometry.height} cells, {len(self.links)} links')
            else:
                self.links = load_road_links(self.params.road_links_yaml, expected_frame=self.params.map_frame)
        except RoadPriorError as err:
            self.count_error('bad_road_prior', f'cannot load the road prior: {err}')
            self.road = None

    # ------------------------------------------------------------------ inputs
    def _on_road_grid(self, msg: OccupancyGrid) -> None:
        if not same_frame(msg.header.frame_id, self.params.map_frame):
            self.count_error('wrong_frame', f'road prior in {msg.header.frame_id!r}, expected {self.params.map_frame!r}')
            return
        if self.links is None:
            self.count_error('no_road_links', 'road prior grid received but no road links are loaded')
            return
        try:
            occupancy, geometry = occupancy_msg_to_grid(msg)
            self.road = build_road_prior(road_mask_from_occupancy(occupancy), geometry, self.links)
        except (OccupancyError, RoadPriorError) as err:
            self.count_error('bad_road_prior', f'road prior grid rejected: {err}')
            return
        self._recompute()

    def _on_activity(self, msg: PointCloud2) -> None:
        if not same_frame(msg.header.frame_id, self.params.map_frame):
            self.count_error('wrong_frame', f'activity layers in {msg.header.frame_id!r}, expected '
                                            f'{self.params.map_frame!r}')
            return
        try:
            activity = decode_grid_layers(msg, required=REQUIRED_ACTIVITY_LAYERS)
        except EncodingError as err:
            self.count_error('bad_encoding', str(err))
            return
        self.activity = activity
        self.activity_stamp = msg.header.stamp
        self._recompute()

    def _on_pose(self, msg: PoseWithCovarianceStamped) -> None:
        try:
            stamp, pose = localisation_pose(msg, self.params.map_frame)
        except PoseMessageError as err:
            self.count_error(err.reason, str(err))
            return
        if self.poses and stamp <= self.poses[-1][0]:
            self.count_error('pose_out_of_order', 'localisation pose not newer than the previous one')
            return
        self.poses.append((stamp, pose.x, pose.y, pose.yaw))

    def exposure(self, geometry) -> np.ndarray | None:
        """Seconds each cell was in the configured sensor's view since the node started, or
        ``None`` without exposure (range 0 or fewer than two poses)."""
        if self.params.exposure_sensor_range <= 0.0 or len(self.poses) < 2:
            return None
        t, x, y, yaw = np.asarray(self.poses, dtype=np.float64).T
        offset = self.params.exposure_sensor_x
        return sensor_exposure(t, x + offset * np.cos(yaw), y + offset * np.sin(yaw), yaw, geometry,
                               self.params.exposure_sensor_range, math.radians(self.params.exposure_sensor_fov_deg),
                               self.params.exposure_sensor_min_range)

    # ------------------------------------------------------------------ hooks (pedsem replay)
    @property
    def result_count(self) -> int:
        """How many results have been computed and published so far."""
        return self.recomputations

    def save_outputs(self, directory: str | Path, tracks: Iterable[np.ndarray] = ()) -> dict[str, Path]:
        """Write the latest result into ``directory`` (layers, objects, picture); {} if none yet.

        ``tracks`` are ``(n, 2)`` positions in ``map`` (m), drawn thinly over the picture.
        """
        if self.result is None or self.road is None:
            return {}
        return save_semantic_result(Path(directory), self.result, self.road, tracks=tracks,
                                    pixels_per_cell=self.params.picture_pixels_per_cell)

    def on_shutdown(self) -> None:
        """Save the latest maps (if ``save_directory`` is set): a clean Ctrl-C keeps them."""
        if self.params.save_directory and self.result is not None:
            try:
                self.save_outputs(self.params.save_directory)
            except OSError as err:
                self.get_logger().error(f'cannot save the semantic layers at shutdown: {err}')

    # ------------------------------------------------------------------ work
    def _recompute(self) -> None:
        if self.activity is None:
            return
        if self.road is None:
            self.count_error('no_road_prior', 'activity received but no road prior is available yet')
            return
        started = time.perf_counter()
        try:
            result = self.mapper.run(self.activity, self.road, self.exposure(self.activity.geometry))
        except GeometryMismatchError as err:
            self.count_error('geometry_mismatch', str(err))
            return
        except (SemanticInputError, RoadPriorError, ExposureError) as err:
            self.count_error('bad_activity', str(err))
            return
        self.result = result
        self.recomputations += 1
        self._publish(result)
        for note in result.notes:
            self.get_logger().warning(note)
        self.get_logger().info(
            f'semantic layers #{self.recomputations} in {time.perf_counter() - started:.2f} s: '
            f'{int(np.nansum(result.grid["path"]))} path, {int(np.nansum(result.grid["entrance_exit"]))} EE, '
            f'{int(np.nansum(result.grid["crossing"]))} crossing, {int(np.nansum(result.grid["sidewalk"]))} '
            f'sidewalk cells; {len(result.ee_objects)} EE objects')
        if self.params.save_directory:
            try:
                self.save_outputs(self.params.save_directory)
            except OSError as err:
                self.count_error('save_failed', f'cannot save the semantic layers: {err}')

    def _publish(self, result: SemanticResult) -> None:
        if not self.context.ok():
            return
        stamp = self.activity_stamp
        geometry = result.grid.geometry
        for name in BINARY_LAYERS:
            self.layer_pubs[name].publish(grid_to_occupancy_msg(binary_to_occupancy(result.grid[name]), geometry, stamp))
            self.probability_pubs[name].publish(probability_to_occupancy_msg(result.grid[f'p_{name}'], geometry, stamp))
        self.layers_pub.publish(encode_grid_layers(result.grid, list(PROBABILITY_LAYERS), stamp=stamp))
        frame = geometry.frame_id
        positions = np.array([o.position for o in result.ee_objects]).reshape(-1, 2)
        diameters = np.array([max(2.0 * o.radius, geometry.resolution) for o in result.ee_objects])
        markers = cylinders(positions, diameters, frame, stamp, ns='entrance_exit', height=self.params.marker_height,
                            rgba=(0.9, 0.1, 0.1, 0.6))
        markers += texts(positions, [f'EE {o.index}' for o in result.ee_objects], frame, stamp,
                         ns='entrance_exit_labels', z=self.params.marker_height + 0.5)
        self.objects_pub.publish(marker_array(markers, frame, stamp))


def main(args: list[str] | None = None) -> int:
    return run_node(SemanticMapperNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
