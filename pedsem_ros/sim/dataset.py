"""The simulator's dataset directory (docs/interfaces.md, "Simulator dataset layout").

::

    <dataset>/
      bag/                                rosbag2 (metadata.yaml + *.mcap)
      prior/road_map.yaml (+ .pgm)        road prior: road surface free (0), the rest occupied (100)
      prior/road_links.yaml               road links: id, width, centreline control points
      ground_truth/world.yaml             the world description the run was made from
      ground_truth/layers.npz             GridMap: road, path, entrance_exit, crossing, sidewalk (0/1)
      ground_truth/<layer>.yaml/.pgm      the same layers as map_server maps
      ground_truth/entrance_exit_points.yaml   [{id, x, y, source, area}] in map
      ground_truth/tracks.csv             track-level runs: track_id, agent_id, true_class, direction_group
      ground_truth/generator.yaml         how the run was made (generator, seed, duration, parameters)
      ground_truth/walked.npz             track-level runs: GridMap of the walked truth (path_walked,
                                          entrance_exit_walked, observed: 0/1; walkers: count;
                                          direction_walked: rad, axial, NaN where nobody walked)
      ground_truth/walked_entrance_exit_points.yaml   [{id, x, y, walkers}]: where the true flow
                                          crosses the road boundary (pedsem_ros.sim.walked_truth)

:func:`write_static_files` writes ``prior/`` and ``ground_truth/`` (everything but the bag and the
labels); :func:`write_walked_truth` adds the walked truth of a track-level run;
:func:`load_ground_truth`, :func:`load_walked_truth` and :func:`read_track_labels` read them back. Bags are written
by :class:`pedsem_ros.bag.BagWriter` with ``canonical=True`` (zeroed CDR padding, so the same seed
gives the same bytes) and ``compression='zstd'`` (compressed MCAP chunks, readable by ``ros2 bag``
and by rosbags).
"""
from __future__ import annotations

import csv
import dataclasses
import os
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..core.grid import GridGeometry, GridMap
from .world import World

__all__ = ['DatasetPaths', 'dataset_paths', 'write_static_files', 'load_ground_truth', 'TRACK_LABEL_DTYPE',
           'write_track_labels', 'read_track_labels', 'prepare_output_dir', 'write_walked_truth', 'load_walked_truth',
           'WALKED_LAYERS']

#: Layers of ``ground_truth/walked.npz``.
WALKED_LAYERS = ('path_walked', 'entrance_exit_walked', 'observed', 'walkers', 'direction_walked')

#: Labels of the track-level generator: one row per completed track.
TRACK_LABEL_DTYPE = np.dtype([('track_id', '<u4'), ('agent_id', '<i8'), ('true_class', 'U6'),
                              ('direction_group', 'i1')])
TRUE_CLASSES = ('moving', 'static', 'noisy')


@dataclasses.dataclass(frozen=True)
class DatasetPaths:
    """Paths of a dataset directory."""

    root: Path

    @property
    def bag(self) -> Path:
        return self.root / 'bag'

    @property
    def prior(self) -> Path:
        return self.root / 'prior'

    @property
    def road_map(self) -> Path:
        return self.prior / 'road_map.yaml'

    @property
    def road_links(self) -> Path:
        return self.prior / 'road_links.yaml'

    @property
    def ground_truth(self) -> Path:
        return self.root / 'ground_truth'

    @property
    def layers(self) -> Path:
        return self.ground_truth / 'layers.npz'

    @property
    def entrance_exit_points(self) -> Path:
        return self.ground_truth / 'entrance_exit_points.yaml'

    @property
    def tracks_csv(self) -> Path:
        return self.ground_truth / 'tracks.csv'

    @property
    def world(self) -> Path:
        return self.ground_truth / 'world.yaml'

    @property
    def walked_layers(self) -> Path:
        return self.ground_truth / 'walked.npz'

    @property
    def walked_entrance_exit_points(self) -> Path:
        return self.ground_truth / 'walked_entrance_exit_points.yaml'

    @property
    def generator(self) -> Path:
        return self.ground_truth / 'generator.yaml'


def dataset_paths(root: str | os.PathLike) -> DatasetPaths:
    return DatasetPaths(Path(root))


def prepare_output_dir(root: str | os.PathLike, overwrite: bool = False) -> DatasetPaths:
    """Create ``root`` for a new dataset; an existing dataset there is replaced only if ``overwrite``."""
    paths = dataset_paths(root)
    if paths.root.exists() and any(paths.root.iterdir()):
        if not overwrite:
            raise FileExistsError(f'{paths.root} exists and is not empty (pass overwrite=True / --overwrite)')
        for sub in (paths.bag, paths.prior, paths.ground_truth):
            if sub.exists():
                shutil.rmtree(sub)
    paths.root.mkdir(parents=True, exist_ok=True)
    return paths


def write_static_files(world: World, root: str | os.PathLike, geometry: GridGeometry | None = None,
                       generator: Mapping[str, Any] | None = None) -> DatasetPaths:
    """Write ``prior/`` and ``ground_truth/`` of a dataset for ``world`` on ``geometry``."""
    paths = dataset_paths(root)
    g = world.geometry() if geometry is None else geometry
    world.write_prior(paths.prior, g)
    world.write_ground_truth(paths.ground_truth, g)
    if generator is not None:
        paths.generator.write_text(yaml.safe_dump(_plain(generator), sort_keys=False))
    return paths


def _plain(value: Any) -> Any:
    """Dataclasses, tuples and numpy scalars -> plain YAML-safe values."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _plain(dataclasses.asdict(value))
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return value


def load_ground_truth(root: str | os.PathLike) -> tuple[GridMap, list[dict[str, Any]]]:
    """The ground-truth layers and entrance/exit points of a dataset."""
    paths = dataset_paths(root)
    grid = GridMap.load_npz(paths.layers)
    points = yaml.safe_load(paths.entrance_exit_points.read_text()) or []
    return grid, points


def write_walked_truth(world: World, root: str | os.PathLike, walked, observed: np.ndarray) -> DatasetPaths:
    """Write the walked truth of a track-level run (:class:`~pedsem_ros.sim.walked_truth.WalkedTruth`).

    ``path_walked`` is limited to the world's road region (where the truth is scored);
    ``entrance_exit_walked`` is the walked path within ``entrance_radius`` of a walked entrance/exit.
    """
    from scipy.spatial import cKDTree

    paths = dataset_paths(root)
    g = walked.geometry
    region = world.signed_distance_grid(g, far=world.region_margin + 1.0) <= world.region_margin
    path = walked.path & region
    ee = np.zeros(g.shape, dtype=bool)
    if len(walked.ee_points):
        d, _ = cKDTree(walked.ee_points).query(g.cell_centres_flat())
        ee = (d.reshape(g.shape) <= world.entrance_radius) & path
    layers = {'path_walked': path, 'entrance_exit_walked': ee, 'observed': observed,
              'walkers': walked.walkers, 'direction_walked': walked.direction}
    paths.ground_truth.mkdir(parents=True, exist_ok=True)
    GridMap(g, {name: np.asarray(layers[name], dtype=np.float32) for name in WALKED_LAYERS}).save_npz(paths.walked_layers)
    points = [{'id': f'walked_ee_{i:02d}', 'x': round(float(p[0]), 4), 'y': round(float(p[1]), 4), 'walkers': int(n)}
              for i, (p, n) in enumerate(zip(walked.ee_points, walked.ee_support))]
    paths.walked_entrance_exit_points.write_text(yaml.safe_dump(points, sort_keys=False))
    return paths


def load_walked_truth(root: str | os.PathLike) -> tuple[GridMap, list[dict[str, Any]]] | None:
    """The walked truth of a dataset (layers, entrance/exit points), or None if it has none."""
    paths = dataset_paths(root)
    if not paths.walked_layers.exists():
        return None
    grid = GridMap.load_npz(paths.walked_layers)
    points = yaml.safe_load(paths.walked_entrance_exit_points.read_text()) or []
    return grid, points


def write_track_labels(path: str | os.PathLike, labels: np.ndarray) -> Path:
    """Write track labels (:data:`TRACK_LABEL_DTYPE`) as ``tracks.csv``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, 'w', newline='') as f:
        out = csv.writer(f)
        out.writerow(['track_id', 'agent_id', 'true_class', 'direction_group'])
        for row in labels:
            out.writerow([int(row['track_id']), int(row['agent_id']), str(row['true_class']), int(row['direction_group'])])
    return path


def read_track_labels(path: str | os.PathLike) -> np.ndarray:
    """Read ``tracks.csv`` back into a :data:`TRACK_LABEL_DTYPE` array."""
    path = Path(path)
    with open(path, newline='') as f:
        rows = list(csv.DictReader(f))
    out = np.empty(len(rows), dtype=TRACK_LABEL_DTYPE)
    for i, row in enumerate(rows):
        if row['true_class'] not in TRUE_CLASSES:
            raise ValueError(f'{path}: row {i + 2} has unknown true_class {row["true_class"]!r}')
        out[i] = (int(row['track_id']), int(row['agent_id']), row['true_class'], int(row['direction_group']))
    return out


