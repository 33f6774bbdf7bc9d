"""How fast the simulator's two generators run relative to simulated time.

    python bench/bench_sim_generators.py [--world campus] [--sensor-duration 60] [--track-hours 10]
                                         [--out bench/output/sim] [--profiles demo default]

Prints, for the sensor-level generator (one run per sensor profile) and the track-level
generator (``--track-hours`` of collection), the simulated time, wall-clock and CPU time and
their ratio (> 1 means faster than real time), with the sizes written. Targets: the sensor-level
generator faster than real time; 10 hours of track-level collection in under a minute.
Outputs go under ``--out`` (git-ignored ``bench/output`` by default).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault('AMENT_PREFIX_PATH', str(ROOT / '.venv'))

from pedsem_ros.sim.cli import load_sensor_config  # noqa: E402
from pedsem_ros.sim.sensor_level import generate_sensor_dataset  # noqa: E402
from pedsem_ros.sim.track_level import generate_track_dataset, run_track_simulation  # noqa: E402
from pedsem_ros.sim.world import load_world  # noqa: E402


def _size(path: Path) -> float:
    return sum(p.stat().st_size for p in path.rglob('*') if p.is_file()) / 1e6


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--world', default='campus')
    parser.add_argument('--sensor-duration', type=float, default=60.0, help='simulated seconds per sensor run')
    parser.add_argument('--track-hours', type=float, default=10.0, help='hours of track-level collection')
    parser.add_argument('--profiles', nargs='+', default=['demo', 'default'], help='sensor profiles to time')
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--out', type=Path, default=ROOT / 'bench' / 'output' / 'sim')
    args = parser.parse_args(argv)
    world = load_world(args.world)
    args.out.mkdir(parents=True, exist_ok=True)
    print(f'world {world.name}, {os.cpu_count()} CPUs (shared machine: wall-clock ratios vary with load; '
          f'CPU ratios are this process alone)')
    print(f'{"generator":28s} {"simulated":>10s} {"wall s":>8s} {"cpu s":>8s} {"x real (wall)":>14s} '
          f'{"x real (cpu)":>13s} {"MB":>7s}')
    for profile in args.profiles:
        cfg = load_sensor_config(None, profile)
        out = args.out / f'sensors_{profile}'
        s = generate_sensor_dataset(world, out, args.sensor_duration, args.seed, cfg, overwrite=True)
        print(f'{"sensors (" + profile + ")":28s} {s.duration_s:9.0f}s {s.wall_s:8.1f} {s.cpu_s:8.1f} '
              f'{s.duration_s / s.wall_s:14.2f} {s.duration_s / s.cpu_s:13.2f} {_size(out):7.2f}')
    duration = args.track_hours * 3600.0
    wall, cpu = time.perf_counter(), time.process_time()
    run = run_track_simulation(world, duration, args.seed)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    print(f'{"tracks (simulate_tracks)":28s} {duration / 3600.0:9.1f}h {wall:8.1f} {cpu:8.1f} '
          f'{duration / wall:14.0f} {duration / cpu:13.0f} {"-":>7s}')
    out = args.out / 'tracks'
    wall, cpu = time.perf_counter(), time.process_time()
    run = generate_track_dataset(world, out, duration, args.seed, overwrite=True)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    print(f'{"tracks (dataset with bag)":28s} {duration / 3600.0:9.1f}h {wall:8.1f} {cpu:8.1f} '
          f'{duration / wall:14.0f} {duration / cpu:13.0f} {_size(out):7.2f}')
    counts = run.class_counts()
    total = sum(counts.values())
    print(f'track mix over {args.track_hours:g} h: ' + ', '.join(
        f'{k} {v} ({100.0 * v / total:.1f} %)' for k, v in counts.items())
        + f'; {run.stats["tuples"]} tuples; stages (s): '
        + ', '.join(f'{k} {v:.2f}' for k, v in run.stats['timings_s'].items()))
    return 0


if __name__ == '__main__':
    sys.exit(main())
