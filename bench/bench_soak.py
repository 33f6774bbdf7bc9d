"""Soak: an hour of simulated sensor data through the whole graph, with the process's memory over time.

    .venv/bin/python bench/bench_soak.py [--dataset DIR] [--minutes 60] [--seed 11]

Without ``--dataset`` the hour is generated first (campus world, the ``demo`` sensor profile,
deterministic; it takes about as long as the data lasts) into ``bags/generated/soak_<minutes>min``.
A sampler thread reads the resident set size (``/proc/self/status``) once a second while
``pedsem replay`` runs in this process, and the peak RSS is printed at 10, 30 and 60 simulated
minutes, with the growth between 10 and 60 minutes. Completed tracks accumulate in the learner
by design (one record per track); everything else must stay flat.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)

from pedsem_ros.replay.session import ReplayOptions, ReplaySession  # noqa: E402


def rss_mib() -> float:
    with open('/proc/self/status') as status:
        for row in status:
            if row.startswith('VmRSS:'):
                return int(row.split()[1]) / 1024.0
    return float('nan')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--dataset', type=Path, default=None)
    parser.add_argument('--minutes', type=float, default=60.0)
    parser.add_argument('--seed', type=int, default=11)
    args = parser.parse_args()
    dataset = args.dataset or ROOT / 'bags' / 'generated' / f'soak_{args.minutes:g}min'
    if not (dataset / 'bag' / 'metadata.yaml').exists():
        from pedsem_ros.sim.cli import load_sensor_config
        from pedsem_ros.sim.sensor_level import generate_sensor_dataset
        print(f'generating {args.minutes:g} min of sensor data into {dataset} ...', flush=True)
        started = time.monotonic()
        generate_sensor_dataset('campus', dataset, duration_s=60.0 * args.minutes, seed=args.seed,
                                config=load_sensor_config(profile='demo'), overwrite=True)
        print(f'generated in {time.monotonic() - started:.0f} s', flush=True)
    out = Path(tempfile.mkdtemp(prefix='pedsem_soak_')) / 'out'
    session = ReplaySession(ReplayOptions(bags=[dataset / 'bag'], out=out, progress=False, record=False),
                            log=lambda text: None)
    samples: list[tuple[float, float, float]] = []   # (wall s, simulated s, RSS MiB)
    done = threading.Event()
    started = time.monotonic()

    def sample() -> None:
        while not done.is_set():
            samples.append((time.monotonic() - started, session.replayed_sim_s, rss_mib()))
            done.wait(1.0)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    try:
        report = session.run()
    finally:
        done.set()
        sampler.join()
    samples.append((time.monotonic() - started, session.replayed_sim_s, rss_mib()))
    print(f"replayed {report['simulated_seconds'] / 60:.1f} min of data in {report['timings']['total_s'] / 60:.1f} min "
          f"({report['simulated_seconds'] / report['timings']['total_s']:.2f}x real time); "
          f"{report['counts']['tracks_total']} completed tracks")
    print('simulated minute   peak RSS so far (MiB)')
    marks = [m for m in (1, 10, 30, 60) if m <= args.minutes] + ['end']
    for mark in marks:
        limit = float('inf') if mark == 'end' else 60.0 * mark
        during = [rss for _, sim, rss in samples if sim <= limit]
        print(f'{str(mark):>16s}   {max(during):8.1f}')
    at10 = max(rss for _, sim, rss in samples if sim <= 600.0) if args.minutes >= 10 else float('nan')
    play_peak = max(rss for _, sim, rss in samples if sim < report['simulated_seconds'] - 1.0)
    print(f'growth of the peak from minute 10 to the end of play: {play_peak - at10:+.1f} MiB')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
