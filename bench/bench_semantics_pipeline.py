"""Time of each semantic-mapping step on the paper's grid size (1099 x 973 cells at 0.5 m).

The input is the synthetic junction scene (:mod:`pedsem_ros.semantics.synthetic`) stretched to
549.5 x 486.5 m, with axial activity layers, or, with ``--activity`` and ``--prior``, an
activity grid (``.npz`` from :meth:`GridMap.save_npz`) and a road prior directory
(``road_map.yaml`` + ``road_links.yaml``) of your own. Every step is timed in one run; the
baselines are measured side by side on the same input:

* path MRF: the exact minimum cut (with the persistency reduction) against the same cut without
  the reduction and against iterated conditional modes (ICM), with their energies;
* road prior nearest link: the distance-transform seeds against a k-d tree query of every cell;
* path MRF, hard case: a noisy two-class field over the whole grid (few cells fixed), cut vs ICM;
* EE objects: the grouped GMM + BIC against one mixture over the map, and sklearn's
  GaussianMixture over the same component counts.

Target (issue 6): all four layers in under 10 s on this machine.

    .venv/bin/python bench/bench_semantics_pipeline.py [--tracks 3000] [--seed 0]
    .venv/bin/python bench/bench_semantics_pipeline.py --activity grid.npz --prior dataset/prior
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import scipy.ndimage as ndi
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pedsem_ros.core.grid import GridMap  # noqa: E402
from pedsem_ros.semantics.entrance_exit import cluster_entrance_exits, select_components_bic  # noqa: E402
from pedsem_ros.semantics.intensity import pedestrian_intensity  # noqa: E402
from pedsem_ros.semantics.mrf import TwoClassGaussian, icm, minimise_binary_mrf, potts_energy  # noqa: E402
from pedsem_ros.semantics.road_prior import build_road_prior, load_road_prior  # noqa: E402
from pedsem_ros.semantics.semantic_map import SemanticConfig, SemanticMapper  # noqa: E402
from pedsem_ros.semantics.synthetic import junction_scene  # noqa: E402

PAPER_SIZE_M = (1099 * 0.5, 973 * 0.5)


def timed(fn, *args, **kwargs):
    start = time.perf_counter()
    value = fn(*args, **kwargs)
    return value, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--tracks', type=int, default=3000, help='synthetic tracks (default 3000)')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--activity', type=Path, help='activity GridMap .npz (instead of the synthetic scene)')
    parser.add_argument('--prior', type=Path, help='directory with road_map.yaml and road_links.yaml')
    parser.add_argument('--icm', action='store_true', default=True, help='also time the ICM baseline')
    args = parser.parse_args()

    if args.activity is not None:
        if args.prior is None:
            parser.error('--activity needs --prior')
        activity = GridMap.load_npz(args.activity)
        (prior, t_prior) = timed(load_road_prior, args.prior / 'road_map.yaml', args.prior / 'road_links.yaml',
                                 geometry=activity.geometry)
        road, links = prior.road, prior.links
        label = f'{args.activity}'
    else:
        (scene, t_scene) = timed(junction_scene, args.tracks, args.seed, 0.5, PAPER_SIZE_M)
        activity, road, links = scene.activity, scene.road, scene.links
        label = f'synthetic junction, {args.tracks} tracks (built in {t_scene:.1f} s)'
        (prior, t_prior) = timed(build_road_prior, road, activity.geometry, links)
    g = activity.geometry
    print(f'input: {label}; grid {g.width} x {g.height} = {g.size / 1e6:.2f} M cells at {g.resolution} m; '
          f'{int(np.sum(activity["observed"] > 0.5))} observed cells')
    print(f'road prior (splines, boundary distance, nearest link, width): {t_prior:.3f} s')

    # Nearest-link baseline: a k-d tree over the spline samples queried at every cell centre.
    # (estimated from every 8th cell, times 8, to keep the benchmark short).
    samples = np.concatenate([s.xy for s in prior.samples])
    centres = g.cell_centres_flat()[::8]
    _, t_tree = timed(lambda: cKDTree(samples).query(centres, workers=1))
    t_tree *= 8.0
    seeds = np.ones(g.shape, dtype=bool)
    rows, cols = g.world_to_cell(samples[:, 0], samples[:, 1])
    inside = g.in_bounds(rows, cols)
    seeds[rows[inside], cols[inside]] = False
    _, t_edt = timed(lambda: ndi.distance_transform_edt(seeds, return_indices=True))
    print(f'  nearest link: distance transform of the sample cells {t_edt:.3f} s vs k-d tree query of every cell '
          f'~{t_tree:.2f} s (estimated from 1/8 of the cells; ratio {t_tree / max(t_edt, 1e-9):.0f}x)')

    config = SemanticConfig()
    result, t_total = timed(SemanticMapper(config).run, activity, prior)
    print('\nSemanticMapper.run, per step:')
    for name, seconds in result.timings.items():
        print(f'  {name:22s} {seconds:8.3f} s')
    print(f'  wall time              {t_total:8.3f} s   (target: all four layers < 10 s) '
          f'{"OK" if t_total < 10.0 else "OVER"}')
    print(f'  path MRF: {result.path_mrf.n_free} of {result.path_mrf.n_cells} cells left in the graph after the '
          f'reduction; suboptimality bound {result.path_mrf.suboptimality_bound:.3g} '
          f'(energy {result.path_mrf.energy:.6g})')
    print(f'  {len(result.ee_objects)} EE objects; layer cells: ' + ', '.join(
        f'{n} {int(np.nansum(result.grid[n]))}' for n in ('path', 'entrance_exit', 'crossing', 'sidewalk')))

    # Path MRF: exact cut with and without the reduction, and ICM, on the same unaries.
    intensity = pedestrian_intensity(activity['track_count'], config.intensity_window, result.expected_count)
    observed = activity['observed'] > 0.5
    model = TwoClassGaussian(min_std=config.path_min_std).fit(intensity[observed].astype(np.float64))
    unary0, unary1 = model.unaries(intensity.astype(np.float64))
    reduced, t_reduced = timed(minimise_binary_mrf, unary0, unary1, config.path_beta, config.mrf_connectivity)
    full, t_full = timed(minimise_binary_mrf, unary0, unary1, config.path_beta, config.mrf_connectivity, reduce=False)
    print('\npath MRF on the same unaries:')
    print(f'  min cut + reduction    {t_reduced:8.3f} s  energy {reduced.energy:.6g}')
    print(f'  min cut, full graph    {t_full:8.3f} s  energy {full.energy:.6g}  '
          f'({t_full / max(t_reduced, 1e-9):.1f}x the reduced cut)')
    if args.icm:
        labels, t_icm = timed(icm, unary0, unary1, config.path_beta, config.mrf_connectivity)
        e_icm = potts_energy(labels, unary0, unary1, config.path_beta, config.mrf_connectivity)
        print(f'  ICM baseline           {t_icm:8.3f} s  energy {e_icm:.6g}  '
              f'({t_icm / max(t_reduced, 1e-9):.2f}x the reduced cut\'s time; energy above the optimum by '
              f'{e_icm - reduced.energy:.4g}; {int(np.sum(labels != reduced.labels))} cells differ)')

    # A hard case for the same solvers: a noisy two-class field on the whole grid, where the
    # reduction fixes few cells and ICM stalls in local minima.
    rng = np.random.default_rng(args.seed)
    truth = np.zeros(g.shape, dtype=bool)
    truth[g.height // 3:g.height // 3 + 40, :] = True
    truth[:, g.width // 2:g.width // 2 + 30] = True
    noisy = np.clip(truth * 0.6 + rng.normal(0.0, 0.3, g.shape), 0.0, 1.0)
    hard0 = (noisy - 0.05) ** 2 / (2 * 0.15**2) + np.log(0.15)
    hard1 = (noisy - 0.6) ** 2 / (2 * 0.25**2) + np.log(0.25)
    cut, t_cut = timed(minimise_binary_mrf, hard0, hard1, 1.0, config.mrf_connectivity)
    print(f'\nhard case (noisy field, all {g.size} cells): min cut {t_cut:.3f} s, {cut.n_free} free cells, '
          f'energy {cut.energy:.6g}, {np.mean(cut.labels == truth):.4f} of cells right')
    if args.icm:
        labels, t_icm = timed(icm, hard0, hard1, 1.0, config.mrf_connectivity)
        e_icm = potts_energy(labels, hard0, hard1, 1.0, config.mrf_connectivity)
        print(f'  ICM {t_icm:.3f} s ({t_icm / max(t_cut, 1e-9):.2f}x the cut\'s time), energy {e_icm:.6g} '
              f'(+{e_icm - cut.energy:.4g} above the optimum), {np.mean(labels == truth):.4f} of cells right')

    # EE objects: BIC search against one fit with the number of connected components.
    ee_cells = np.nan_to_num(result.grid['entrance_exit']) > 0.5
    rows, cols = np.nonzero(ee_cells)
    if rows.size >= 2:
        x, y = g.cell_to_world(rows, cols)
        points = np.column_stack([x, y])
        n_fragments = ndi.label(ee_cells, structure=np.ones((3, 3)))[1]
        (_, bics), t_bic = timed(select_components_bic, points, min(config.ee_max_components, 2 * n_fragments + 1),
                                 g.resolution**2 / 12.0)
        grouped, t_grouped = timed(cluster_entrance_exits, ee_cells, g, config.ee_max_components, config.ee_min_cells,
                                   config.ee_group_distance)
        print(f'\nEE objects from {rows.size} cells in {n_fragments} fragments: one GMM over the map with BIC '
              f'search {t_bic:.3f} s (selected {int(np.argmin(bics)) + 1}) vs fitted group by group '
              f'{t_grouped:.3f} s ({len(grouped)} objects)')
        try:
            from sklearn.mixture import GaussianMixture
            (_, t_sk) = timed(lambda: [GaussianMixture(k, covariance_type='full', n_init=2, random_state=0).fit(points)
                                       for k in range(1, min(config.ee_max_components, 2 * n_fragments + 1) + 1)])
            print(f'  sklearn GaussianMixture over the same counts: {t_sk:.3f} s')
        except ImportError:
            pass


if __name__ == '__main__':
    main()
