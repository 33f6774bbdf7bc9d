"""Soak: an hour of simulated sensor data through the whole graph, with the process's memory over time.

    .venv/bin/python bench/bench_soak.py [--dataset DIR] [--minutes 60] [--seed 11]

Without ``--dataset`` the hour is generated first (campus world, the ``demo`` sensor profile,
deterministic; it takes about as long as the data lasts) into ``bags/generated/soak_<minutes>min``.
A sampler thread reads the resident set size (``/proc/self/status``) once a second while
``pedsem replay`` runs in this process (without an output bag). The peak RSS of the play phase is
printed at 1, 10, 30 and 60 simulated minutes, with the growth from minute 10 to the end, and the
peak of the final learning and mapping separately. Completed tracks accumulate in the learner
by design (one record per track); everything else must stay flat. The helper processes (the
detector's engine and the learner's GP workers, docs/architecture.md) are sampled too, as the
summed RSS of this process's descendants.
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


def rss_mib(pid: int | str = 'self') -> float:
    """Resident set size of a process, MiB (NaN once it has gone)."""
    try:
        with open(f'/proc/{pid}/status') as status:
            for row in status:
                if row.startswith('VmRSS:'):
                    return int(row.split()[1]) / 1024.0
    except OSError:
        pass
    return float('nan')


def descendants(pid: int) -> list[int]:
    """Every process started below ``pid`` (the GP forkserver and its worker processes)."""
    found: list[int] = []
    try:
        tasks = os.listdir(f'/proc/{pid}/task')
    except OSError:
        return found
    for task in tasks:
        try:
            with open(f'/proc/{pid}/task/{task}/children') as children:
                for child in children.read().split():
                    found.append(int(child))
                    found.extend(descendants(int(child)))
        except OSError:
            continue
    return found


def helpers_rss_mib() -> float:
    """Summed RSS of the helper processes, MiB (pages they share with each other count in each)."""
    return sum(r for r in (rss_mib(pid) for pid in descendants(os.getpid())) if r == r)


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
        print(f'generated in {time.monotonic() - started:.0f} s; the generator ran in this process, so its '
              f'memory counts in the RSS below (run again, or pass --dataset, for clean figures)', flush=True)
    out = Path(tempfile.mkdtemp(prefix='pedsem_soak_')) / 'out'
    session = ReplaySession(ReplayOptions(bags=[dataset / 'bag'], out=out, progress=False, record=False),
                            log=lambda text: None)
    # (wall s, simulated s, RSS of this process MiB, phase, RSS of its helper processes MiB)
    samples: list[tuple[float, float, float, str, float]] = []
    done = threading.Event()
    started = time.monotonic()

    def sample() -> None:
        while not done.is_set():
            samples.append((time.monotonic() - started, session.replayed_sim_s, rss_mib(), session.phase,
                            helpers_rss_mib()))
            done.wait(1.0)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    try:
        report = session.run()
    finally:
        done.set()
        sampler.join()
    print(f"replayed {report['simulated_seconds'] / 60:.1f} min of data in {report['timings']['total_s'] / 60:.1f} min "
          f"({report['simulated_seconds'] / report['timings']['total_s']:.2f}x real time); "
          f"{report['counts']['tracks_total']} completed tracks")
    play = [(sim, rss) for _, sim, rss, phase, _ in samples if phase == 'play']
    play_helpers = [(sim, rss) for _, sim, _, phase, rss in samples if phase == 'play']
    print('while playing: simulated minute   peak RSS so far (MiB)   helper processes (MiB)')
    data_minutes = report['simulated_seconds'] / 60.0   # --dataset may hold more or less than --minutes
    for mark in [m for m in (1, 2, 5, 10, 30, 60) if m <= data_minutes + 1e-6]:
        during = [rss for sim, rss in play if sim <= 60.0 * mark]
        helpers_during = [rss for sim, rss in play_helpers if sim <= 60.0 * mark]
        print(f'{mark:>30d}   {max(during):8.1f}   {max(helpers_during):8.1f}')
    play_peak = max(rss for _, rss in play)
    print(f'{"end of play":>30s}   {play_peak:8.1f}')
    learning = [rss for _, _, rss, phase, _ in samples if phase == 'learn_and_map']
    if learning:
        print(f'{"learning and mapping (peak)":>30s}   {max(learning):8.1f}')
    helpers = [(phase, rss) for *_, phase, rss in samples]
    for name in ('play', 'learn_and_map'):
        during = [rss for phase, rss in helpers if phase == name]
        if during:
            print(f'helper processes (forkserver, detection engine, GP workers), peak summed RSS during {name}: '
                  f'{max(during):.1f} MiB')
    if data_minutes >= 10:
        at10 = max(rss for sim, rss in play if sim <= 600.0)
        print(f'growth of the peak from minute 10 to the end of play: {play_peak - at10:+.1f} MiB '
              f'({(play_peak - at10) / max(data_minutes - 10, 1e-9):.1f} MiB per simulated minute)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
