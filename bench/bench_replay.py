"""Replay rate against real time: the bundled sensor drive (whole chain) and a 10-hour track collection.

    .venv/bin/python bench/bench_replay.py [--skip-sensors] [--skip-tracks] [--work DIR]
    .venv/bin/python bench/bench_replay.py --baseline DIR [--pairs N]   # side by side with another checkout

Targets (issue 7): the full sensor chain at least 10x real time; the 10-hour collection mapped
(learner + mapper, from the bag to the written output) in under 2 minutes. Each replay is a
``pedsem replay`` session in this process, as ``make demo`` runs it. For comparison the sensor
bag is also replayed with the laser scanner alone (the LIDAR cloud and the camera remapped away),
in the same run, and with the 4-layer LIDAR and the camera but no laser scanner (the paper's
vehicle). Side by side, the full chain is also replayed strictly serially (``serial=True``,
``pedsem replay --serial``: the detector's engine in the node's own process and a wait after
every message, as before the helper process); the ratio of the two is printed. Every
figure comes from the sessions' own timers (report.json).

With ``--baseline DIR`` (a checkout of another commit, e.g. ``git worktree add /tmp/base REV``)
only the full sensor chain is replayed, by ``pedsem replay`` in a new process of each tree,
alternately, ``--pairs`` times: the two codes in the same minutes of this machine.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)

from pedsem_ros.demo import ensure_track_collection  # noqa: E402
from pedsem_ros.replay.session import ReplayOptions, ReplaySession  # noqa: E402

LASER_ONLY = {'lidar/points': 'unused/lidar_points', 'camera/image_raw/compressed': 'unused/image',
              'camera/camera_info': 'unused/camera_info'}
NO_LASER_SCANNER = {'scan': 'unused/scan'}   # the paper's vehicle: 4-layer LIDAR and camera


def replay(bag: Path, out: Path, **kwargs) -> dict:
    options = ReplayOptions(bags=[bag], out=out, progress=False, **kwargs)
    return ReplaySession(options, log=lambda text: None).run()


def replay_in_process_of(tree: Path, bag: Path, out: Path) -> dict:
    """``pedsem replay`` of ``bag`` by the code of ``tree``, in a new process; its report."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    subprocess.run([sys.executable, '-m', 'pedsem_ros.cli.main', 'replay', str(bag), '--out', str(out), '--quiet'],
                   env=env, check=True, cwd=tree, stdout=subprocess.DEVNULL)
    return json.loads((out / 'report.json').read_text())


def side_by_side(baseline: Path, pairs: int, work: Path) -> int:
    bag = ROOT / 'bags' / 'demo_campus' / 'bag'
    rows = []
    for k in range(pairs):
        for name, tree in (('baseline', baseline), ('this tree', ROOT)):
            report = replay_in_process_of(tree, bag, work / f'{name.replace(" ", "_")}_{k}')
            rows.append((name, k, report))
            print(line(f'{name} #{k + 1}', report), flush=True)
    for k in range(pairs):
        old, new = (r['timings'] for name, j, r in rows if j == k)
        print(f'pair {k + 1}: baseline / this tree, play {old["play_s"]:.1f} / {new["play_s"]:.1f} s = '
              f'{old["play_s"] / new["play_s"]:.2f}x; total {old["total_s"]:.1f} / {new["total_s"]:.1f} s = '
              f'{old["total_s"] / new["total_s"]:.2f}x')
    return 0


def line(name: str, report: dict) -> str:
    t = report['timings']
    sim = report['simulated_seconds']
    return (f'{name:34s} {sim:9.1f} s data  play {t["play_s"]:7.1f} s  learn+map {t["learn_and_map_s"]:6.1f} s  '
            f'total {t["total_s"]:7.1f} s  {sim / t["total_s"]:8.1f}x real time (play alone '
            f'{sim / max(t["play_s"], 1e-9):.1f}x)')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--skip-sensors', action='store_true')
    parser.add_argument('--skip-tracks', action='store_true')
    parser.add_argument('--work', type=Path, default=None, help='keep the outputs here (default: a temp dir)')
    parser.add_argument('--pairs', type=int, default=2, help='full-chain runs with and without the helper, alternately')
    parser.add_argument('--baseline', type=Path, default=None,
                        help='another checkout: replay the sensor drive with it and with this tree, alternately')
    args = parser.parse_args()
    work = args.work or Path(tempfile.mkdtemp(prefix='pedsem_bench_replay_'))
    work.mkdir(parents=True, exist_ok=True)
    print(f'cpu count {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}, outputs in {work}')
    if args.baseline is not None:
        status = side_by_side(args.baseline.resolve(), args.pairs, work)
        if args.work is None:
            shutil.rmtree(work, ignore_errors=True)
        return status
    results = []
    if not args.skip_sensors:
        bag = ROOT / 'bags' / 'demo_campus' / 'bag'
        for k in range(args.pairs):   # alternately: this machine's speed drifts within minutes
            results.append((f'sensors: LIDAR + camera + laser #{k + 1}', replay(bag, work / f'sensors_full_{k}')))
            results.append((f'sensors: full, serial (no helper) #{k + 1}',
                            replay(bag, work / f'sensors_serial_{k}', serial=True)))
        results.append(('sensors: laser only', replay(bag, work / 'sensors_laser', remap=LASER_ONLY)))
        results.append(('sensors: LIDAR + camera, no laser', replay(bag, work / 'sensors_lidar_camera',
                                                                    remap=NO_LASER_SCANNER)))
        results.append(('sensors: full, no output bag', replay(bag, work / 'sensors_norecord', record=False)))
    if not args.skip_tracks:
        dataset = ensure_track_collection(ROOT / 'bags', log=print)
        results.append(('tracks: 10 h campus collection', replay(dataset / 'bag', work / 'tracks_10h')))
    print()
    for name, report in results:
        print(line(name, report))
    print()
    named = dict(results)
    for k in range(args.pairs if not args.skip_sensors else 0):
        new = named[f'sensors: LIDAR + camera + laser #{k + 1}']['timings']
        old = named[f'sensors: full, serial (no helper) #{k + 1}']['timings']
        for key in ('play_s', 'total_s'):
            print(f'pair {k + 1}: serial / helper, {key}: {old[key]:.1f} / {new[key]:.1f} s = '
                  f'{old[key] / new[key]:.2f}x')
    for name, report in results:
        if name.startswith('sensors: LIDAR + camera + laser'):
            sim, t = report['simulated_seconds'], report['timings']
            rate, play_rate = sim / t['total_s'], sim / t['play_s']
            print(f'target ({name[-2:]}): full sensor chain >= 10x real time: end to end (start-up, play, '
                  f'learning, mapping) {rate:.1f}x -> {"met" if rate >= 10 else "NOT met"}; '
                  f'the chain playing the bag {play_rate:.1f}x -> {"met" if play_rate >= 10 else "NOT met"}')
        if name.startswith('tracks'):
            total = report['timings']['total_s']
            print(f'target: 10-hour collection mapped in < 120 s: {total:.1f} s -> {"met" if total < 120 else "NOT met"}')
    if args.work is None:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
