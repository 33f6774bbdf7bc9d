"""``pedsem simulate ...``: the simulator's command line (also ``python -m pedsem_ros.sim.cli ...``).

Subcommands:

* ``sensors``: a sensor-level dataset (bag of scans, points, images, odometry, localisation and
  ground truth, plus the road prior and the ground-truth layers);
* ``tracks``: a track-level dataset (bag of completed tracks with labels, prior, ground truth);
* ``prior``: only the road prior and the ground-truth files of a world;
* ``worlds``: list the bundled worlds.

The lead wires :func:`add_subcommands` into ``pedsem_ros/cli/main.py``; every subcommand sets
``args.func`` to a function of ``args`` returning an exit code.
"""
from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

__all__ = ['add_subcommands', 'main', 'load_sensor_config', 'config_path']


def config_path(name: str = 'simulator.yaml') -> Path:
    """``config/<name>`` of the package (source tree, or the installed share directory)."""
    import os
    candidates = [Path(__file__).resolve().parents[2] / 'config' / name]
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            candidates.append(Path(prefix) / 'share' / 'pedsem_ros' / 'config' / name)
    for c in candidates:
        if c.exists():
            return c
    return candidates[0]


def _merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in (over or {}).items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def load_sensor_config(path: str | Path | None = None, profile: str = 'default'):
    """The :class:`SensorSimConfig` of ``profile`` in ``config/simulator.yaml`` (merged over ``default``)."""
    from .sensor_level import SensorSimConfig
    path = Path(path) if path else config_path()
    data = yaml.safe_load(path.read_text()) or {}
    sections = data.get('sensors') or {}
    if profile not in sections:
        raise ValueError(f'{path}: no sensor profile {profile!r}; profiles: {sorted(sections)}')
    merged = _merge(sections.get('default') or {}, sections[profile] if profile != 'default' else {})
    return SensorSimConfig.from_mapping(merged)


def _guarded(command):
    """Report bad input (a world, a config, an existing output...) as one line and exit code 1."""
    import functools

    @functools.wraps(command)
    def run(args: argparse.Namespace) -> int:
        from ..bag import BagError
        try:
            return int(command(args))
        except (ValueError, FileExistsError, OSError, BagError) as err:
            print(f'pedsem simulate: error: {err}', file=sys.stderr)
            return 1
    return run


def _progress(label: str):
    def report(fraction: float) -> None:
        print(f'\r{label}: {100.0 * fraction:5.1f} %', end='' if fraction < 1.0 else '\n', file=sys.stderr, flush=True)
    return report


def _cmd_sensors(args: argparse.Namespace) -> int:
    from .sensor_level import generate_sensor_dataset
    from .world import load_world
    cfg = load_sensor_config(args.config, args.profile)
    if args.no_camera:
        cfg.camera = None
    if args.no_compress:
        cfg.compress = False
    if args.arrival_rate is not None:
        cfg.pedestrians['arrival_rate_per_min'] = args.arrival_rate
    world = load_world(args.world)
    summary = generate_sensor_dataset(world, args.out, args.duration, args.seed, cfg, overwrite=args.overwrite,
                                      progress=None if args.quiet else _progress('simulating'))
    print(f'wrote {summary.root}: {sum(summary.counts.values())} messages, {summary.bag_bytes / 1e6:.2f} MB bag, '
          f'{summary.n_agents} pedestrians, {summary.duration_s:.0f} s simulated in {summary.wall_s:.1f} s '
          f'({summary.realtime_factor:.2f} x real time)')
    return 0


def _cmd_tracks(args: argparse.Namespace) -> int:
    from .track_level import generate_track_dataset
    mix = {'noisy_fraction': args.noisy_fraction, 'standing_fraction': args.standing_fraction,
           'jaywalker_fraction': args.jaywalker_fraction, 'arrival_rate_per_min': args.arrival_rate,
           'sensor_range': args.sensor_range, 'fragmentation_rate_per_min': args.fragmentation_rate}
    run = generate_track_dataset(args.world, args.out, args.duration, args.seed, overwrite=args.overwrite,
                                 compress=not args.no_compress, **mix)
    counts = run.class_counts()
    total = max(sum(counts.values()), 1)
    mix_text = ', '.join(f'{k} {v} ({100.0 * v / total:.0f} %)' for k, v in counts.items())
    timings = run.stats['timings_s']
    print(f'wrote {args.out}: {total} completed tracks ({mix_text}), {run.stats["tuples"]} tuples, '
          f'{run.duration_s / 3600.0:.2f} h simulated in {sum(timings.values()):.1f} s')
    return 0


def _cmd_prior(args: argparse.Namespace) -> int:
    from .dataset import prepare_output_dir, write_static_files
    from .world import load_world
    world = load_world(args.world)
    paths = prepare_output_dir(args.out, args.overwrite)
    g = world.geometry(args.resolution)
    write_static_files(world, paths.root, g, generator={'generator': 'prior', 'world': world.name,
                                                        'resolution': g.resolution})
    print(f'wrote {paths.prior} and {paths.ground_truth} ({g.width} x {g.height} cells at {g.resolution} m)')
    return 0


def _cmd_worlds(args: argparse.Namespace) -> int:
    from .world import list_worlds, load_world, world_path
    for name in list_worlds():
        w = load_world(name)
        g = w.geometry()
        print(f'{name:12s} {g.width} x {g.height} cells  {len(w.roads)} roads  {len(w.crossings)} crossings  '
              f'{len(w.entrance_exit_points())} entrances/exits  areas {sorted(w.areas)}  ({world_path(name)})')
    return 0


def add_subcommands(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``simulate`` (with ``sensors``, ``tracks``, ``prior`` and ``worlds``) to a ``pedsem`` parser."""
    sim = subparsers.add_parser('simulate', help='generate simulated campus datasets',
                                description='Generate simulated campus datasets (docs/simulator.md).')
    sub = sim.add_subparsers(dest='simulate_command', metavar='WHAT', required=True)

    def common(p: argparse.ArgumentParser, duration: float) -> None:
        p.add_argument('--world', default='campus', help='bundled world name or a world YAML file (default: campus)')
        p.add_argument('--out', required=True, type=Path, help='dataset directory to create')
        p.add_argument('--duration', type=float, default=duration, help=f'simulated seconds (default {duration:g})')
        p.add_argument('--seed', type=int, default=0, help='random seed (default 0); the same seed gives the same data')
        p.add_argument('--overwrite', action='store_true', help='replace an existing dataset in --out')
        p.add_argument('--no-compress', action='store_true', help='write uncompressed MCAP chunks')
        p.add_argument('--arrival-rate', type=float, default=None, help='pedestrian parties per minute')

    p = sub.add_parser('sensors', help='sensor-level bag (scan, points, camera, odometry, localisation, ground truth)')
    common(p, 180.0)
    p.add_argument('--config', type=Path, default=None, help='simulator settings (default config/simulator.yaml)')
    p.add_argument('--profile', default='default', help='sensor profile in the settings file (default, demo, vga)')
    p.add_argument('--no-camera', action='store_true', help='leave the camera out')
    p.add_argument('--quiet', action='store_true', help='no progress output')
    p.set_defaults(func=_guarded(_cmd_sensors))

    p = sub.add_parser('tracks', help='track-level bag of completed tracks with labels (hours at once)')
    common(p, 36000.0)
    p.add_argument('--noisy-fraction', type=float, default=None, help='share of noisy tracks (default 0.30)')
    p.add_argument('--standing-fraction', type=float, default=None, help='share of parties that stand for minutes')
    p.add_argument('--jaywalker-fraction', type=float, default=None, help='share of parties that jaywalk')
    p.add_argument('--sensor-range', type=float, default=None, help='detection range, m (default 25)')
    p.add_argument('--fragmentation-rate', type=float, default=None, help='track breaks per minute of track')
    p.set_defaults(func=_guarded(_cmd_tracks))

    p = sub.add_parser('prior', help='road prior and ground-truth files of a world only')
    p.add_argument('--world', default='campus')
    p.add_argument('--out', required=True, type=Path)
    p.add_argument('--resolution', type=float, default=None, help='grid resolution, m (default: the world\'s)')
    p.add_argument('--overwrite', action='store_true')
    p.set_defaults(func=_guarded(_cmd_prior))

    p = sub.add_parser('worlds', help='list the bundled worlds')
    p.set_defaults(func=_guarded(_cmd_worlds))
    return sim


def main(argv: list[str] | None = None) -> int:
    """``python -m pedsem_ros.sim.cli sensors|tracks|prior|worlds ...`` (the same as ``pedsem simulate ...``)."""
    parser = argparse.ArgumentParser(prog='pedsem', description='pedsem_ros simulator')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND', required=True)
    add_subcommands(sub)
    args_list = list(sys.argv[1:] if argv is None else argv)
    if not args_list or args_list[0] != 'simulate':
        args_list = ['simulate'] + args_list
    args = parser.parse_args(args_list)
    return int(args.func(args))


if __name__ == '__main__':
    sys.exit(main())
