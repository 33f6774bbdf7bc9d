"""Quality of semantic layers and entrance/exit objects against ground truth.

* :func:`layer_metrics` – per-cell precision, recall, IoU (and the counts) of a binary layer,
  optionally inside an evaluation mask. The paper's "crossing accuracy" (80.3 %, 100 % after
  size filtering) is the share of cells labelled crossing that truly are crossing, i.e. the
  precision; it is reported under that name as well.
* :func:`evaluate_semantic_layers` – both, for every layer, over the map and inside each
  evaluation area, as one JSON-ready dict.
* :func:`match_points` – one-to-one matching of predicted to true points (Hungarian assignment
  on Euclidean distance, pairs farther than ``max_distance`` m rejected): precision, recall and
  the mean position error of the matched pairs.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

from pedsem_ros.core.grid import GridGeometry

__all__ = ['LayerMetrics', 'PointMatch', 'layer_metrics', 'match_points', 'evaluate_semantic_layers', 'DatasetTruth', 'load_dataset_truth',
           'EVALUATED_LAYERS']


@dataclasses.dataclass(frozen=True)
class LayerMetrics:
    """Cell counts and ratios of one binary layer (ratios are NaN when undefined)."""

    true_positive: int
    false_positive: int
    false_negative: int
    precision: float
    recall: float
    iou: float

    @property
    def paper_accuracy(self) -> float:
        """The paper's accuracy: the share of labelled cells that are truly of the class."""
        return self.precision

    def as_dict(self) -> dict[str, float | int]:
        return {'tp': self.true_positive, 'fp': self.false_positive, 'fn': self.false_negative,
                'precision': self.precision, 'recall': self.recall, 'iou': self.iou}


def _ratio(num: int, den: int) -> float:
    return float(num) / den if den else math.nan


def layer_metrics(predicted: np.ndarray, truth: np.ndarray, mask: np.ndarray | None = None) -> LayerMetrics:
    """Compare a predicted layer with the truth (values > 0.5 are the class; NaN counts as not).

    ``mask`` restricts the comparison to an evaluation area (bool, same shape).
    """
    predicted = np.nan_to_num(np.asarray(predicted, dtype=np.float64), nan=0.0) > 0.5
    truth = np.nan_to_num(np.asarray(truth, dtype=np.float64), nan=0.0) > 0.5
    if predicted.shape != truth.shape:
        raise ValueError(f'predicted {predicted.shape} and truth {truth.shape} differ in shape')
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != truth.shape:
            raise ValueError('mask shape differs from the layers')
        predicted = predicted & mask
        truth = truth & mask
    tp = int(np.count_nonzero(predicted & truth))
    fp = int(np.count_nonzero(predicted & ~truth))
    fn = int(np.count_nonzero(~predicted & truth))
    return LayerMetrics(tp, fp, fn, _ratio(tp, tp + fp), _ratio(tp, tp + fn), _ratio(tp, tp + fp + fn))


@dataclasses.dataclass(frozen=True)
class PointMatch:
    """Result of :func:`match_points`: indices of matched pairs and the summary figures."""

    pairs: tuple[tuple[int, int], ...]   # (predicted index, true index)
    errors: tuple[float, ...]            # distance of each pair, m
    n_predicted: int
    n_true: int

    @property
    def precision(self) -> float:
        return _ratio(len(self.pairs), self.n_predicted)

    @property
    def recall(self) -> float:
        return _ratio(len(self.pairs), self.n_true)

    @property
    def mean_error(self) -> float:
        return float(np.mean(self.errors)) if self.errors else math.nan

    def as_dict(self) -> dict[str, float | int]:
        return {'predicted': self.n_predicted, 'true': self.n_true, 'matched': len(self.pairs),
                'precision': self.precision, 'recall': self.recall, 'mean_error_m': self.mean_error}


def match_points(predicted: np.ndarray, truth: np.ndarray, max_distance: float = 3.0) -> PointMatch:
    """Optimal one-to-one matching of ``(n, 2)`` predicted and ``(m, 2)`` true points (m, map)."""
    predicted = np.asarray(predicted, dtype=np.float64).reshape(-1, 2)
    truth = np.asarray(truth, dtype=np.float64).reshape(-1, 2)
    if predicted.shape[0] == 0 or truth.shape[0] == 0:
        return PointMatch((), (), predicted.shape[0], truth.shape[0])
    distance = np.hypot(predicted[:, None, 0] - truth[None, :, 0], predicted[:, None, 1] - truth[None, :, 1])
    # Pairs beyond the gate get a cost above any feasible total, so they are used only when
    # nothing else is possible, and are then discarded.
    big = max_distance * (predicted.shape[0] + truth.shape[0] + 1) + 1.0
    cost = np.where(distance <= max_distance, distance, big)
    rows, cols = linear_sum_assignment(cost)
    good = distance[rows, cols] <= max_distance
    pairs = tuple((int(r), int(c)) for r, c in zip(rows[good], cols[good]))
    errors = tuple(float(distance[r, c]) for r, c in pairs)
    return PointMatch(pairs, errors, predicted.shape[0], truth.shape[0])


#: Layers compared cell by cell (the simulator's ground-truth names).
EVALUATED_LAYERS = ('path', 'entrance_exit', 'crossing', 'sidewalk')


def evaluate_semantic_layers(layers: Mapping[str, np.ndarray], truth: Mapping[str, np.ndarray],
                             ee_positions: np.ndarray, ee_truth: np.ndarray, geometry: GridGeometry,
                             areas: Mapping[str, Sequence[float]] | None = None,
                             max_distance: float = 3.0, domain: np.ndarray | None = None) -> dict:
    """Every figure of the semantic evaluation in one JSON-ready dict.

    ``layers`` and ``truth`` map layer names to arrays on ``geometry`` (values > 0.5 are the
    class); EE objects (``(n, 2)``, m, map) are matched to the true points within
    ``max_distance`` m. ``areas`` (``name: (x_min, y_min, x_max, y_max)``, m) repeat the figures
    inside each evaluation area: cells whose centre lies in the box, and the predicted and true
    points that lie in it. ``domain`` (bool) limits the per-cell figures to the cells where the
    ground truth is defined (e.g. the simulator's road region); ``outside_domain`` then counts
    each layer's predicted cells beyond it.
    """
    predicted = np.asarray(ee_positions, dtype=np.float64).reshape(-1, 2)
    true_points = np.asarray(ee_truth, dtype=np.float64).reshape(-1, 2)
    names = [name for name in EVALUATED_LAYERS if name in layers and name in truth]
    everywhere = np.ones(geometry.shape, dtype=bool) if domain is None else np.asarray(domain, dtype=bool)
    out: dict = {'all': {name: layer_metrics(layers[name], truth[name], everywhere).as_dict() for name in names}}
    out['all']['entrance_exit_objects'] = match_points(predicted, true_points, max_distance).as_dict()
    if domain is not None:
        out['outside_domain'] = {name: int(np.count_nonzero((np.nan_to_num(np.asarray(layers[name], dtype=float))
                                                              > 0.5) & ~everywhere)) for name in names}
    x, y = geometry.cell_centres()
    for area, (x0, y0, x1, y1) in (areas or {}).items():
        mask = (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1) & everywhere
        figures = {name: layer_metrics(layers[name], truth[name], mask).as_dict() for name in names}

        def inside(points: np.ndarray, x0: float = x0, y0: float = y0, x1: float = x1, y1: float = y1) -> np.ndarray:
            return (points[:, 0] >= x0) & (points[:, 0] <= x1) & (points[:, 1] >= y0) & (points[:, 1] <= y1)

        figures['entrance_exit_objects'] = match_points(predicted[inside(predicted)], true_points[inside(true_points)],
                                                        max_distance).as_dict()
        out[area] = figures
    return out


@dataclasses.dataclass
class DatasetTruth:
    """What a simulator dataset says the semantic map should be, on one grid.

    layers: true boolean layers by name; ee_points: (n, 2) true entrance/exit points, m;
    areas: the world's evaluation areas (name -> box); region: (H, W) cells where the truth is
    defined (road surface + the world's region margin).
    """

    layers: dict[str, np.ndarray]
    ee_points: np.ndarray
    areas: dict[str, tuple]
    region: np.ndarray


def load_dataset_truth(dataset_root, geometry) -> DatasetTruth:
    """The ground truth of a simulator dataset (``ground_truth/``) on ``geometry``."""
    from pedsem_ros.semantics.semantic_map import BINARY_LAYERS
    from pedsem_ros.sim.dataset import dataset_paths, load_ground_truth
    from pedsem_ros.sim.world import World

    truth_grid, ee_points = load_ground_truth(dataset_root)
    world = World.from_yaml_text((dataset_paths(dataset_root).ground_truth / 'world.yaml').read_text())
    # Beyond the road region a footpath to a door is walked but not labelled path: not scored.
    region = (world.signed_distance(geometry.cell_centres_flat()) <= world.region_margin).reshape(geometry.shape)
    return DatasetTruth({name: truth_grid[name] > 0.5 for name in BINARY_LAYERS if name in truth_grid},
                        np.array([[p['x'], p['y']] for p in ee_points]).reshape(-1, 2),
                        {name: tuple(box) for name, box in world.areas.items()}, region)


def evaluate_against_dataset(result, prior, dataset_root, fragment_cells: int = 0,
                             truth: DatasetTruth | None = None) -> dict:
    """Score a :class:`~pedsem_ros.semantics.semantic_map.SemanticResult` against a simulator dataset.

    The ground truth (``ground_truth/layers.npz``, ``entrance_exit_points.yaml`` and the world's
    evaluation areas; ``truth`` if already loaded) is defined in the road region, so per-cell
    figures are limited to it. Returns ``{'unfiltered': ..., 'fragments_removed': ...}`` (the
    second only when ``fragment_cells`` > 0), each as :func:`evaluate_semantic_layers` gives.
    """
    from pedsem_ros.semantics.mrf import remove_small_fragments
    from pedsem_ros.semantics.semantic_map import BINARY_LAYERS

    geometry = prior.geometry
    truth = truth or load_dataset_truth(dataset_root, geometry)
    positions = np.array([o.position for o in result.ee_objects]).reshape(-1, 2)
    layers = {name: result.grid[name] for name in BINARY_LAYERS}

    def score(candidate: dict[str, np.ndarray]) -> dict:
        return evaluate_semantic_layers(candidate, truth.layers, positions, truth.ee_points, geometry, truth.areas,
                                        domain=truth.region)

    out = {'unfiltered': score(layers)}
    if fragment_cells > 0:
        filtered = dict(layers)
        filtered['crossing'] = remove_small_fragments(result.crossing_unfiltered, fragment_cells)
        filtered['sidewalk'] = remove_small_fragments(result.sidewalk_unfiltered, fragment_cells)
        out['fragments_removed'] = score(filtered)
        out['fragment_cells'] = int(fragment_cells)
    return out
