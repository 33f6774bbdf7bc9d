"""``make bench``: every benchmark that needs no external data, one after another.

    .venv/bin/python bench/run_all.py [--only NAME ...] [--list]

Each benchmark's output goes to ``bench/output/<name>.txt`` as well as to the terminal. The
benchmarks on the shared real data (``../shared/data``: detection on real scans, ETH/UCY
trajectories, the SDD scene) and the hour-long soak (``bench_soak.py``) are listed by ``--list``
with their commands and run only when named with ``--only``. The figures are discussed in
``docs/*.md``; nothing here asserts a time.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / 'shared' / 'data'

#: name -> (arguments after the script, run by default)
BENCHMARKS: dict[str, tuple[list[str], bool]] = {
    'bench_sim_generators': ([], True),
    'bench_sim_hog': ([], True),
    'bench_tracking': ([], True),
    'bench_tracking_sim': ([], True),
    'bench_activity_clustering': ([], True),
    'bench_activity_gp': ([], True),
    'bench_semantics_pipeline': ([], True),
    'bench_priors': ([], True),
    'bench_message_codecs': ([], True),
    'bench_replay': ([], True),
    'bench_live_delivery': (['--seconds', '20'], True),
    'bench_detection_speed': (['--leg-scans', str(SHARED / 'laser' / 'leg_training_scans'), '--eval-scans',
                               str(SHARED / 'laser' / 'person_following_outdoor_1'), '--sim-dataset',
                               str(ROOT / 'bags' / 'demo_campus')], False),
    'bench_detection_real': (['--data', str(SHARED / 'laser' / 'person_following_outdoor_1')], False),
    'bench_tracking_real_trajectories': ([str(SHARED / 'tracks')], False),
    'bench_semantics_sdd': ([], False),
    'bench_map_quality': ([], False),
    'bench_soak': ([], False),
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--only', nargs='+', choices=sorted(BENCHMARKS), help='run just these')
    parser.add_argument('--list', action='store_true', help='print the commands and exit')
    args = parser.parse_args()
    if args.list:
        for name, (extra, default) in BENCHMARKS.items():
            print(f"{'default ' if default else 'on demand'}  {sys.executable} bench/{name}.py {' '.join(extra)}")
        return 0
    names = args.only or [n for n, (_, default) in BENCHMARKS.items() if default]
    out_dir = ROOT / 'bench' / 'output'
    out_dir.mkdir(parents=True, exist_ok=True)
    failed = []
    for name in names:
        extra, _ = BENCHMARKS[name]
        command = [sys.executable, str(ROOT / 'bench' / f'{name}.py'), *extra]
        print(f'=== {name}: {" ".join(command)}', flush=True)
        started = time.monotonic()
        with open(out_dir / f'{name.removeprefix("bench_")}.txt', 'w') as log:
            proc = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            for line in proc.stdout:
                sys.stdout.write(line)
                log.write(line)
            status = proc.wait()
        print(f'=== {name}: exit {status} after {time.monotonic() - started:.0f} s', flush=True)
        if status != 0:
            failed.append(name)
    if failed:
        print('failed: ' + ', '.join(failed))
    return 1 if failed else 0


if __name__ == '__main__':
    raise SystemExit(main())
