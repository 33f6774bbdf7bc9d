"""Simulated legs against real ones: what a 2D scanner sees of a walking person, by range.

    python bench/bench_sim_legs_real.py ../shared/data/laser/person_following_outdoor_1 [--height 0.3]

The real data (Leigh et al., ICRA 2015, BSD-3-Clause; see ../shared/data/README.md) is a robot
following one person outdoors with a 245-beam scanner (0.35 deg, 5.6 m), with hand-labelled
person positions. For every labelled position (aligned to the nearest scan on bag time) this
counts the returns within 0.5 m of the person and measures their extent across the beam
(the cluster's width) and how many separate pieces (legs) they form (a gap of more than
0.1 m splits them). The simulator's scanner, with the same beam pattern and mounted at
``--height``, does the same for its walking people placed at the same ranges and bearings,
seen from behind and in front. Prints medians (and quartiles) per range bin, side by side.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault('AMENT_PREFIX_PATH', str(ROOT / '.venv'))

from pedsem_ros.core.geometry import Pose2D  # noqa: E402
from pedsem_ros.sim.body import PeopleState  # noqa: E402
from pedsem_ros.sim.raycast import LaserConfig, LaserScanner, Scene  # noqa: E402


def _cluster_stats(xy: np.ndarray, centre: np.ndarray) -> tuple[int, float, int]:
    """(points, width across the line of sight m, pieces) of the returns near ``centre``."""
    if len(xy) == 0:
        return 0, 0.0, 0
    los = centre / max(np.hypot(*centre), 1e-9)
    across = xy @ np.array([-los[1], los[0]])
    order = np.sort(across)
    pieces = 1 + int(np.sum(np.diff(order) > 0.1))
    return len(xy), float(order[-1] - order[0]), pieces


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('data', type=Path, help='directory of person_following_outdoor_1')
    parser.add_argument('--height', type=float, default=0.3, help='simulated scanner height, m')
    parser.add_argument('--seed', type=int, default=1)
    args = parser.parse_args(argv)
    base = args.data
    meta = json.loads((base / 'person_following_outdoor_1_meta.json').read_text())['scan_meta']
    scans = np.load(base / 'person_following_outdoor_1_scans.npz')
    with open(base / 'person_following_outdoor_1_gt_people.csv') as f:
        rows = [r for r in csv.reader(f) if r and not r[0].startswith('bag_time')]
    gt = np.array([[float(r[0]), float(r[2]), float(r[3])] for r in rows])
    angles = meta['angle_min'] + meta['angle_increment'] * np.arange(scans['ranges'].shape[1])
    k = np.clip(np.searchsorted(scans['bag_time'], gt[:, 0]), 0, len(scans['bag_time']) - 1)
    real = []
    for (_t, x, y), i in zip(gt, k):
        r = scans['ranges'][i]
        ok = np.isfinite(r) & (r > meta['range_min']) & (r < meta['range_max'])
        pts = np.column_stack([r[ok] * np.cos(angles[ok]), r[ok] * np.sin(angles[ok])])
        near = np.hypot(pts[:, 0] - x, pts[:, 1] - y) < 0.5
        real.append((np.hypot(x, y), *_cluster_stats(pts[near], np.array([x, y]))))
    real = np.array(real)
    # the simulator: same beams, one walking person at each labelled range and bearing
    cfg = LaserConfig(pose=(0.0, 0.0, args.height, 0.0, 0.0, 0.0),
                      fov_deg=float(np.degrees(angles[-1] - angles[0])),
                      resolution_deg=float(np.degrees(meta['angle_increment'])), range_max=meta['range_max'],
                      range_min=meta['range_min'], intensities=False)
    laser = LaserScanner(cfg)
    offset = angles[0] - laser.config.angles[0]
    rng = np.random.default_rng(args.seed)
    scene = Scene.empty()
    sim = []
    for _, x, y in gt[::3]:
        bearing = np.arctan2(y, x)
        heading = bearing + (0.0 if rng.random() < 0.8 else np.pi) + rng.normal(0.0, 0.3)   # mostly walking away
        person = PeopleState.single(x, y, heading=heading, speed=float(rng.uniform(0.8, 1.5)),
                                    phase=float(rng.uniform(0, 2 * np.pi)), stature=float(rng.normal(1.72, 0.07)))
        ranges, _, _ = laser.scan(scene, person, Pose2D(0.0, 0.0, offset), rng)
        a = laser.config.angles + offset
        ok = np.isfinite(ranges)
        pts = np.column_stack([ranges[ok] * np.cos(a[ok]), ranges[ok] * np.sin(a[ok])])
        near = np.hypot(pts[:, 0] - x, pts[:, 1] - y) < 0.5
        sim.append((np.hypot(x, y), *_cluster_stats(pts[near], np.array([x, y]))))
    sim = np.array(sim)
    print(f'real: {len(real)} labelled positions; simulated: {len(sim)} (scanner at {args.height} m, '
          f'{cfg.resolution_deg:.3f} deg)')
    print(f'{"range m":>9s} | {"points real":>11s} {"sim":>5s} | {"width real":>10s} {"sim":>5s} | '
          f'{"pieces real":>11s} {"sim":>5s} | {"missed real":>11s} {"sim":>5s}')
    for lo, hi in ((0.5, 1.0), (1.0, 1.5), (1.5, 2.0), (2.0, 3.0), (3.0, 4.5)):
        rb = real[(real[:, 0] >= lo) & (real[:, 0] < hi)]
        sb = sim[(sim[:, 0] >= lo) & (sim[:, 0] < hi)]
        if len(rb) < 5 or len(sb) < 5:
            continue
        seen_r, seen_s = rb[rb[:, 1] > 0], sb[sb[:, 1] > 0]
        print(f'{lo:4.1f}-{hi:<4.1f} | {np.median(rb[:, 1]):11.0f} {np.median(sb[:, 1]):5.0f} | '
              f'{np.median(seen_r[:, 2]):10.2f} {np.median(seen_s[:, 2]):5.2f} | '
              f'{np.median(seen_r[:, 3]):11.0f} {np.median(seen_s[:, 3]):5.0f} | '
              f'{np.mean(rb[:, 1] == 0):11.2f} {np.mean(sb[:, 1] == 0):5.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
