"""The whole semantic vector ``S_ij = (p, e, c, s)`` of every cell (paper Section IV).

:class:`SemanticMapper` takes the activity layers (a :class:`~pedsem_ros.core.grid.GridMap` with
the layers of docs/interfaces.md, "Activity layers") and the road prior
(:class:`~pedsem_ros.semantics.road_prior.RoadPrior`) on the same geometry and runs, in order:

1. pedestrian intensity from ``track_count`` (:mod:`.intensity`);
2. the path MRF: Gaussian unaries whose class parameters come from EM on the observed cells'
   intensities (``path_params='em'``) or from the configuration (``'fixed'``, e.g. learned on a
   labelled world with :func:`fit_path_params`), Potts smoothing, exact minimum cut (:mod:`.mrf`);
3. the per-cell features (:class:`~.feature_models.CellFeatures`);
4. entrance/exit posterior, EE cells (``> ee_threshold``) and EE objects by GMM + BIC;
5. crossing posterior (needs the EE objects), MRF, optional fragment removal;
6. sidewalk posterior, MRF, optional fragment removal.

Output layers (float32, NaN = unknown): ``p_path p_entrance_exit p_crossing p_sidewalk
intensity`` (the lossless ``semantic/layers`` content) and the binary ``path entrance_exit
crossing sidewalk`` (1 class, 0 not). Without an exposure grid path is known on every cell (a
cell no track crossed has intensity 0); with one (``run(..., exposure=...)``, :mod:`.exposure`)
the count is normalised by how long each cell was in view and the cells seen too briefly are
unknown in every layer. The other layers are unknown where the activity model has not observed
the cell.
``p_path`` is the marginal ``p(path)`` of every cell under the path MRF's own distribution
``p(x) ∝ exp(-E(x))`` (Gibbs sampling, :mod:`.marginals`), so that 0.5 is where the evidence and
the smoothing balance; ``path_marginal_sweeps = 0`` publishes the per-cell Gaussian posterior with
equal priors instead (the unsmoothed evidence).
"""
from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from pedsem_ros.core.grid import GridMap, probability_to_occupancy, save_map_server
from pedsem_ros.semantics.crossing import CrossingClassifier, object_road_offsets
from pedsem_ros.semantics.entrance_exit import EntranceExitClassifier, EntranceExitObject, cluster_entrance_exits
from pedsem_ros.semantics.exposure import ExposureError, exposure_normalised_count
from pedsem_ros.semantics.feature_models import CellFeatures
from pedsem_ros.semantics.intensity import expected_count_from_counts, pedestrian_intensity
from pedsem_ros.semantics.marginals import gibbs_marginals
from pedsem_ros.semantics.mrf import (
    MinCutResult,
    TwoClassGaussian,
    minimise_binary_mrf,
    remove_small_fragments,
    smooth_probability,
)
from pedsem_ros.semantics.road_prior import RoadPrior, check_same_geometry
from pedsem_ros.semantics.sidewalk import SidewalkClassifier

__all__ = ['SemanticConfig', 'SemanticResult', 'SemanticMapper', 'SemanticInputError',
           'REQUIRED_ACTIVITY_LAYERS', 'PROBABILITY_LAYERS', 'BINARY_LAYERS', 'fit_path_params',
           'binary_to_occupancy', 'save_semantic_result']

REQUIRED_ACTIVITY_LAYERS = ('direction_mean', 'direction_var', 'track_count', 'observed')
PROBABILITY_LAYERS = ('p_path', 'p_entrance_exit', 'p_crossing', 'p_sidewalk', 'intensity')
BINARY_LAYERS = ('path', 'entrance_exit', 'crossing', 'sidewalk')


class SemanticInputError(ValueError):
    """The activity layers are missing a layer, or do not fit the road prior."""


@dataclasses.dataclass
class SemanticConfig:
    """Every parameter of the semantic mapping (the node's parameters; defaults documented in
    config/semantic_mapper.yaml). Distances in m, windows and sizes in cells."""

    # pedestrian intensity
    intensity_window: int = 21
    intensity_local: str = 'across'  # 'across' (segment across the flow) or 'square' (paper)
    expected_count: float = 3.0      # tracks; <= 0: from the map's counts (expected_count_from_counts)
    # path MRF
    path_params: str = 'em'          # 'em' or 'fixed'
    path_mean: float = 0.6
    path_std: float = 0.25
    nonpath_mean: float = 0.0
    nonpath_std: float = 0.05
    path_min_std: float = 0.03
    path_beta: float = 1.0
    mrf_connectivity: int = 4
    mrf_scale: float = 1e6
    path_marginal_sweeps: int = 100  # Gibbs sweeps for the p_path marginals; 0: per-cell posterior
    path_marginal_seed: int = 0
    # entrance / exit
    ee_prior: float = 0.15
    ee_epsilon: float = 0.01
    ee_k: float = -1.0               # <= 0: path area / road area
    ee_radius: float = 2.0
    ee_threshold: float = 0.5
    ee_max_components: int = 40
    ee_min_cells: int = 4
    ee_group_distance: float = 5.0   # m; 0: one mixture over the whole map
    ee_merge_distance: float = 2.0   # m; components closer than this are one object; 0: never merge
    ee_random_seed: int = 0
    ee_direction_reference: str = 'boundary'   # 'link' (paper) or 'boundary'
    # crossing
    cr_prior: float = 0.1
    cr_epsilon: float = 0.01
    cr_k: float = -1.0
    cr_sigma: float = 0.0            # m; <= 0: from the EE objects' measured spreads
    cr_span: float = 0.0             # m; <= 0: twice the local road width
    cr_beta: float = 1.0
    cr_min_fragment_cells: int = 0   # 0: no fragment removal
    # sidewalk
    sw_prior: float = 0.3
    sw_epsilon: float = 0.01
    sw_k: float = -1.0
    sw_radius: float = 0.0           # m; <= 0: from the measured walking band and the road width
    sw_beta: float = 1.0
    sw_min_fragment_cells: int = 0
    sw_direction_reference: str = 'link'

    def __post_init__(self) -> None:
        if self.path_params not in ('em', 'fixed'):
            raise ValueError(f"path_params must be 'em' or 'fixed', got {self.path_params!r}")
        for name in ('ee_direction_reference', 'sw_direction_reference'):
            if getattr(self, name) not in ('link', 'boundary'):
                raise ValueError(f"{name} must be 'link' or 'boundary', got {getattr(self, name)!r}")
        if self.intensity_local not in ('across', 'square'):
            raise ValueError(f"intensity_local must be 'across' or 'square', got {self.intensity_local!r}")
        if self.mrf_connectivity not in (4, 8):
            raise ValueError(f'mrf_connectivity must be 4 or 8, got {self.mrf_connectivity!r}')

    @classmethod
    def from_mapping(cls, values: dict[str, Any]) -> SemanticConfig:
        """Build from a mapping, ignoring keys that are not semantic parameters."""
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in values.items() if k in names})


@dataclasses.dataclass
class SemanticResult:
    """Output of :meth:`SemanticMapper.run`."""

    grid: GridMap                              # PROBABILITY_LAYERS + BINARY_LAYERS
    ee_objects: list[EntranceExitObject]
    path_model: TwoClassGaussian
    path_mrf: MinCutResult
    expected_count: float                      # N_exp used, tracks (given or derived)
    crossing_unfiltered: np.ndarray            # bool, MRF output before fragment removal
    sidewalk_unfiltered: np.ndarray
    timings: dict[str, float]                  # seconds per step
    notes: list[str]

    def semantic_vector(self) -> np.ndarray:
        """``(height, width, 4)`` float32 of ``(p, e, c, s)``: 1 class, 0 not, NaN unknown."""
        return np.stack([self.grid[name] for name in BINARY_LAYERS], axis=-1)


def fit_path_params(intensity: np.ndarray, path_truth: np.ndarray, min_std: float = 0.02) -> TwoClassGaussian:
    """Class parameters of the path MRF learned from labelled cells (e.g. a simulator world)."""
    return TwoClassGaussian(min_std=min_std).fit(intensity, path_truth)


def _binary_layer(labels: np.ndarray, known: np.ndarray) -> np.ndarray:
    return np.where(known, labels.astype(np.float32), np.float32(np.nan)).astype(np.float32)


class SemanticMapper:
    """Runs the semantic mapping of Section IV with one :class:`SemanticConfig`."""

    def __init__(self, config: SemanticConfig | None = None) -> None:
        self.config = config or SemanticConfig()

    def check_inputs(self, activity: GridMap, road: RoadPrior) -> None:
        """Raise :class:`SemanticInputError` / ``GeometryMismatchError`` on unusable inputs."""
        missing = [name for name in REQUIRED_ACTIVITY_LAYERS if name not in activity]
        if missing:
            raise SemanticInputError(f'activity grid lacks layers {missing} (has {activity.layer_names})')
        check_same_geometry(road.geometry, activity.geometry, 'activity grid')

    def path_model(self, intensity: np.ndarray, observed: np.ndarray, notes: list[str]) -> TwoClassGaussian:
        """The Gaussian class model of the path MRF (EM on observed cells, or fixed)."""
        cfg = self.config
        model = TwoClassGaussian(min_std=cfg.path_min_std)
        if cfg.path_params == 'em':
            values = intensity[observed]
            if values.size >= 4 and np.ptp(values) > cfg.path_min_std:
                model.fit(values)
                if model.mean_[1] - model.mean_[0] >= 2.0 * cfg.path_min_std:
                    return model
                notes.append('EM found no separate path component; using the fixed path parameters')
            else:
                notes.append('too few observed cells for EM; using the fixed path parameters')
        return model.set_params((cfg.nonpath_mean, cfg.path_mean), (cfg.nonpath_std, cfg.path_std))

    def run(self, activity: GridMap, road: RoadPrior, exposure: np.ndarray | None = None) -> SemanticResult:
        """Compute every semantic layer; see the module docstring for the steps.

        ``exposure``: optional ``(height, width)`` seconds each cell was in view of the vehicle's
        sensors (:func:`~.exposure.sensor_exposure`). With it the count is normalised to a
        reference exposure and cells seen too briefly to judge are unknown in every layer
        (:func:`~.exposure.exposure_normalised_count`); ``None``: every cell is known for path.
        """
        cfg = self.config
        self.check_inputs(activity, road)
        if exposure is not None and np.shape(exposure) != activity.geometry.shape:
            raise SemanticInputError(f'exposure grid has shape {np.shape(exposure)}, the map is '
                                     f'{activity.geometry.shape} (rows, cols)')
        geometry = activity.geometry
        timings: dict[str, float] = {}
        notes: list[str] = []
        clock = time.perf_counter()

        def lap(name: str) -> None:
            nonlocal clock
            now = time.perf_counter()
            timings[name] = now - clock
            clock = now

        observed = np.nan_to_num(activity['observed'], nan=0.0) > 0.5
        expected = cfg.expected_count
        if expected <= 0.0:
            derived = expected_count_from_counts(activity['track_count'])
            counts = np.nan_to_num(activity['track_count'])
            expected = derived if derived is not None else max(float(np.median(counts[counts >= 1.0])) if
                                                               np.any(counts >= 1.0) else 1.0, 1.0)
            notes.append(f'expected count N_exp {expected:.2f} tracks from the map\'s counts'
                         + ('' if derived is not None else ' (median: no mixture of strays and walked ways)'))
        count = activity['track_count']
        known = np.ones(geometry.shape, dtype=bool)
        if exposure is not None:
            try:
                count, known, reference = exposure_normalised_count(count, exposure, expected)
            except ExposureError as error:
                raise SemanticInputError(str(error)) from error
            notes.append(f'exposure: reference {reference:.1f} s, {np.count_nonzero(~known)} of {known.size} cells '
                         'seen too briefly to judge (unknown)')
            observed = observed & known
        direction = activity['direction_mean'] if cfg.intensity_local == 'across' else None
        intensity = pedestrian_intensity(count, cfg.intensity_window, expected, direction)
        lap('intensity')
        model = self.path_model(intensity.astype(np.float64), observed, notes)
        unary0, unary1 = model.unaries(intensity.astype(np.float64))
        field = None if exposure is None else known
        path_cut = minimise_binary_mrf(unary0, unary1, cfg.path_beta, cfg.mrf_connectivity, mask=field,
                                       scale=cfg.mrf_scale)
        path = path_cut.labels
        lap('path_mrf')
        if cfg.path_marginal_sweeps > 0:
            p_path = gibbs_marginals(unary0, unary1, cfg.path_beta, cfg.mrf_connectivity, mask=field, init=path,
                                     n_sweeps=cfg.path_marginal_sweeps, random_state=cfg.path_marginal_seed)
        else:
            p_path = np.where(known, model.posterior(intensity.astype(np.float64)), np.nan)
        lap('path_marginals')

        features = CellFeatures.build(path, activity['direction_mean'], activity['direction_var'], observed,
                                      road.link_direction, road.boundary_distance, road.road_width, road.road,
                                      road.boundary_direction)
        valid = features.valid
        lap('features')

        ee = EntranceExitClassifier(cfg.ee_prior, cfg.ee_epsilon, cfg.ee_k, cfg.ee_radius, cfg.ee_direction_reference)
        p_ee = ee.posterior(features)
        ee_cells = valid & (np.nan_to_num(p_ee, nan=0.0) > cfg.ee_threshold)
        lap('entrance_exit_bayes')
        objects = cluster_entrance_exits(ee_cells, geometry, cfg.ee_max_components, cfg.ee_min_cells,
                                         cfg.ee_group_distance, cfg.ee_merge_distance,
                                         random_state=cfg.ee_random_seed)
        lap('entrance_exit_gmm')

        cr = CrossingClassifier(cfg.cr_prior, cfg.cr_epsilon, cfg.cr_k, cfg.cr_sigma, cfg.cr_span)
        positions = np.array([o.position for o in objects]).reshape(-1, 2)
        offsets = object_road_offsets(positions, geometry, road.road, road.boundary_distance)
        spreads = np.array([0.5 * o.radius for o in objects])   # radius = 2 std along the major axis
        p_cr = cr.posterior(features, geometry, positions, offsets, spreads, road=road.road)
        if positions.shape[0] < 2:
            notes.append(f'{positions.shape[0]} entrance/exit object(s): no crossing can be placed')
        crossing_raw = smooth_probability(p_cr, cfg.cr_beta, cfg.mrf_connectivity, valid, scale=cfg.mrf_scale).labels
        crossing = remove_small_fragments(crossing_raw, cfg.cr_min_fragment_cells)
        lap('crossing')

        sw = SidewalkClassifier(cfg.sw_prior, cfg.sw_epsilon, cfg.sw_k, cfg.sw_radius, cfg.sw_direction_reference)
        p_sw = sw.posterior(features)
        if cfg.sw_radius <= 0.0:
            notes.append('sidewalk walking band ' + ('not measured (too few along-road path cells): a quarter of the '
                                                     'road width' if sw.band_ is None else f'{sw.band_:.2f} m'))
        sidewalk_raw = smooth_probability(p_sw, cfg.sw_beta, cfg.mrf_connectivity, valid, scale=cfg.mrf_scale).labels
        sidewalk = remove_small_fragments(sidewalk_raw, cfg.sw_min_fragment_cells)
        lap('sidewalk')

        grid = GridMap(geometry)
        grid['p_path'] = p_path
        grid['p_entrance_exit'] = p_ee
        grid['p_crossing'] = p_cr
        grid['p_sidewalk'] = p_sw
        grid['intensity'] = np.where(known, intensity, np.float32(np.nan)).astype(np.float32)
        grid['path'] = _binary_layer(path, known)
        grid['entrance_exit'] = _binary_layer(ee_cells, valid)
        grid['crossing'] = _binary_layer(crossing, valid)
        grid['sidewalk'] = _binary_layer(sidewalk, valid)
        timings['total'] = float(sum(timings.values()))
        return SemanticResult(grid=grid, ee_objects=objects, path_model=model, path_mrf=path_cut,
                              expected_count=float(expected),
                              crossing_unfiltered=crossing_raw, sidewalk_unfiltered=sidewalk_raw,
                              timings=timings, notes=notes)


def binary_to_occupancy(layer: np.ndarray) -> np.ndarray:
    """Binary layer (1 class, 0 not, NaN unknown) -> int8 occupancy 100 / 0 / -1."""
    layer = np.asarray(layer, dtype=np.float64)
    out = np.full(layer.shape, -1, dtype=np.int8)
    known = np.isfinite(layer)
    out[known] = np.where(layer[known] > 0.5, 100, 0).astype(np.int8)
    return out


def save_semantic_result(directory: str | os.PathLike[str], result: SemanticResult, road: RoadPrior,
                         tracks: Iterable[np.ndarray] = (), pixels_per_cell: int = 2) -> dict[str, Path]:
    """Write every layer as a map_server pair, the EE objects as YAML and a PNG picture.

    Binary layers (``<name>.yaml/.pgm``) use ``trinary`` mode (class black, not white, unknown
    grey); probability layers (``<name>_probability.yaml/.pgm``) use ``raw`` mode
    (``round(100 p)``, 255 unknown); ``entrance_exit_objects.yaml`` lists ``{id, x, y, radius,
    n_cells}`` in ``map`` (m); ``semantic_map.png`` is :func:`~.render.render_semantic_map`.
    """
    from pedsem_ros.semantics.render import render_semantic_map, write_png

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    geometry = result.grid.geometry
    written: dict[str, Path] = {}
    for name in BINARY_LAYERS:
        written[name] = save_map_server(directory / f'{name}.yaml', binary_to_occupancy(result.grid[name]),
                                        geometry, mode='trinary')
        written[f'{name}_probability'] = save_map_server(
            directory / f'{name}_probability.yaml', probability_to_occupancy(result.grid[f'p_{name}']),
            geometry, mode='raw')
    objects = [{'id': o.index, 'x': round(o.x, 3), 'y': round(o.y, 3), 'radius': round(o.radius, 3),
                'n_cells': o.n_cells} for o in result.ee_objects]
    ee_path = directory / 'entrance_exit_objects.yaml'
    ee_path.write_text(yaml.safe_dump({'frame_id': geometry.frame_id, 'objects': objects}, sort_keys=False))
    written['entrance_exit_objects'] = ee_path
    image = render_semantic_map(geometry, road.road, {name: result.grid[name] for name in BINARY_LAYERS},
                                result.ee_objects, tracks, pixels_per_cell=pixels_per_cell)
    written['picture'] = write_png(directory / 'semantic_map.png', image)
    return written
