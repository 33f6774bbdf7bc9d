"""Road priors: centre-line quality on test shapes, and the time to build priors.

1. Centre lines from masks of 7 m roads at 0.5 m (the shapes of test/test_semantics_centrelines.py):
   links found, the share of skeleton cells farther than one cell from every link, and the
   largest direction error along a 45-degree road.
2. Time of ``prior_from_osm`` on test/data/small_town.osm and of centre-line extraction on a
   street grid of ``--blocks`` x ``--blocks`` blocks (80 m apart, 7 m roads, every other
   street diagonal-free) at 0.5 m.

    .venv/bin/python bench/bench_priors.py [--blocks 6]
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pedsem_ros.core.grid import GridGeometry  # noqa: E402
from pedsem_ros.priors.local_frame import LocalFrame  # noqa: E402
from pedsem_ros.priors.network import RoadCentreline, rasterise_roads  # noqa: E402
from pedsem_ros.priors.osm import prior_from_osm  # noqa: E402
from pedsem_ros.semantics.centrelines import centreline_links_from_mask, zhang_suen_thinning  # noqa: E402
from pedsem_ros.semantics.road_prior import sample_link  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def arc(cx: float, cy: float, radius: float, a0: float, a1: float, count: int = 240) -> np.ndarray:
    t = np.linspace(a0, a1, count)
    return np.column_stack([cx + radius * np.cos(t), cy + radius * np.sin(t)])


SHAPES = {
    'diagonal bar': [[[10, 10], [70, 70]]],
    'L': [[[10, 10], [60, 10], [60, 70]]],
    'curved arc': [arc(40, 40, 30, -0.3, 2.0)],
    'ring': [arc(40, 40, 20, 0.0, 2 * math.pi)],
    'plus junction': [[[5, 40], [75, 40]], [[40, 5], [40, 75]]],
    'diagonal cross': [[[10, 10], [70, 70]], [[10, 70], [70, 10]]],
    'roundabout, 4 arms': [arc(40, 40, 12, 0.0, 2 * math.pi), [[40, 52], [40, 78]], [[40, 28], [40, 2]],
                           [[52, 40], [78, 40]], [[28, 40], [2, 40]]],
}


def shape_table() -> None:
    g = GridGeometry(0.5, 160, 160)
    print('| shape | links | skeleton cells > 1 cell from a link | max direction error on 45 deg, deg | time, s |')
    print('|---|---|---|---|---|')
    for name, lines in SHAPES.items():
        roads = [RoadCentreline(f'r{i}', np.asarray(line, dtype=float), 7.0) for i, line in enumerate(lines)]
        road = rasterise_roads(roads, g)
        start = time.perf_counter()
        links = centreline_links_from_mask(road, g)
        elapsed = time.perf_counter() - start
        rows, cols = np.nonzero(zhang_suen_thinning(road))
        x, y = g.cell_to_world(rows, cols)
        samples = [sample_link(link, 0.125) for link in links]
        distance, _ = cKDTree(np.vstack([s.xy for s in samples])).query(np.column_stack([x, y]))
        direction = '-'
        if name == 'diagonal bar':
            angle = np.degrees(np.arctan2(samples[0].tangent[:, 1], samples[0].tangent[:, 0])) % 180.0
            direction = f'{np.max(np.abs(angle - 45.0)):.2f}'
        print(f'| {name} | {len(links)} | {100 * np.mean(distance > 0.5):.1f} % | {direction} | {elapsed:.3f} |')


def street_grid(blocks: int) -> None:
    spacing, res = 80.0, 0.5
    size = blocks * spacing
    roads = [RoadCentreline(f'h{i}', np.array([[0.0, i * spacing], [size, i * spacing]]), 7.0) for i in range(blocks + 1)]
    roads += [RoadCentreline(f'v{i}', np.array([[i * spacing, 0.0], [i * spacing, size]]), 7.0) for i in range(blocks + 1)]
    roads.append(RoadCentreline('diagonal', np.array([[0.0, 0.0], [size, size]]), 7.0))
    g = GridGeometry.from_bounds(-20.0, -20.0, size + 20.0, size + 20.0, res)
    road = rasterise_roads(roads, g)
    start = time.perf_counter()
    links = centreline_links_from_mask(road, g)
    elapsed = time.perf_counter() - start
    print(f'street grid {blocks} x {blocks} blocks + a diagonal, {g.width} x {g.height} cells: {len(links)} links '
          f'in {elapsed:.2f} s')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--blocks', type=int, default=6)
    args = parser.parse_args()
    shape_table()
    start = time.perf_counter()
    built = prior_from_osm(REPO / 'test' / 'data' / 'small_town.osm', LocalFrame(47.3769, 8.5417), 0.5)
    print(f'from-osm small_town.osm at 0.5 m: {built.summary} in {time.perf_counter() - start:.2f} s')
    street_grid(args.blocks)


if __name__ == '__main__':
    main()
