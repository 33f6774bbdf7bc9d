"""``pedsem map INPUT [INPUT ...] --prior DIR --out DIR``: map later, from the tracks of many drives.

The inputs (track stores, replay outputs, track or output bags) are one collection: their
tracks are read, deduplicated and renumbered (:mod:`pedsem_ros.replay.collection`), then the
learner and the mapper run on them as in a replay of track bags, and the same outputs are
written (layers, activity, objects, picture, the collection's store, bag, report).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

EXIT_OK, EXIT_ERROR = 0, 1


def add_subcommand(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser('map', help='map the stored tracks of many drives with a road prior',
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('inputs', nargs='+', type=Path,
                   help='track stores (*.sqlite), replay outputs (their tracks.sqlite3), track bags or output bags')
    p.add_argument('--prior', required=True, type=Path, help='directory with road_map.yaml and road_links.yaml')
    p.add_argument('--out', required=True, type=Path, help='output directory (as pedsem replay --out)')
    p.add_argument('--params', type=Path, help='ROS parameter file for the learner and the mapper')
    p.add_argument('--no-record', action='store_true', help='do not write the output bag')
    p.add_argument('--domain-id', type=int, help='DDS domain for the private graph (default: one of 201-232)')
    p.add_argument('--quiet', dest='progress', action='store_false', default=None, help='never show progress')
    p.set_defaults(func=run)


def _prior_files(prior: Path) -> tuple[Path, Path]:
    from ..replay.inputs import ReplayInputError
    files = (prior / 'road_map.yaml', prior / 'road_links.yaml')
    missing = [f.name for f in files if not f.is_file()]
    if missing:
        raise ReplayInputError(f'--prior {prior}: no {" and no ".join(missing)} there '
                               '(a prior directory holds road_map.yaml and road_links.yaml)')
    return files


def run(args: argparse.Namespace) -> int:
    from ..replay.collection import collect_tracks
    from ..replay.inputs import ReplayInputError
    from ..replay.output_dir import check_replaceable
    from ..replay.session import ReplayOptions, ReplaySession, ReplayStall
    from ..sim.track_level import write_completed_tracks_bag
    try:
        road_map, road_links = _prior_files(args.prior)
        for path in (args.out, args.out.with_name(args.out.name + '.partial')):
            check_replaceable(path)       # before reading anything: nothing of the user's is replaced
        tracks, summary = collect_tracks(args.inputs)
        if not tracks:
            raise ReplayInputError('the inputs hold no completed tracks: nothing to map')
        with tempfile.TemporaryDirectory(prefix='pedsem-map-') as tmp:
            bag = write_completed_tracks_bag(tracks, Path(tmp) / 'bag', compress=False)
            extra = {'bags': [str(p) for p in args.inputs],
                     'collection': {'tracks_per_input': summary.per_input, 'duplicates_dropped': summary.duplicates,
                                    'tracks': summary.kept}}
            options = ReplayOptions(bags=[bag], out=args.out, mode='tracks', params_file=args.params,
                                    road_map=road_map, road_links=road_links, record=not args.no_record,
                                    progress=args.progress, domain_id=args.domain_id, report_extra=extra)
            report = ReplaySession(options, log=lambda text: print(text.replace("pedsem replay", "pedsem map"),
                                                                   file=sys.stderr)).run()
    except (ReplayInputError, ReplayStall) as err:
        print(f'pedsem map: error: {err}', file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print('pedsem map: interrupted; no output was written', file=sys.stderr)
        return 130
    dropped = f', {summary.duplicates} duplicates dropped' if summary.duplicates else ''
    print(f"pedsem map: wrote {args.out} ({report['counts']['tracks_total']} tracks from {len(args.inputs)} "
          f"input(s){dropped}, {report['counts']['entrance_exit_objects']} entrance/exit objects, "
          f"{report['timings']['total_s']:.1f} s)")
    return EXIT_OK
