"""``pedsem prior ...``: build a road prior from what users have, and check one before playing.

    pedsem prior from-osm FILE.osm[.pbf] --origin LAT LON [--heading DEG] --resolution M --out DIR
    pedsem prior from-mask MAP.yaml|IMAGE [--road-value V ...] [--resolution M] [--origin X Y] --out DIR
    pedsem prior from-geojson FILE.geojson --resolution M [--origin LAT LON] --out DIR
    pedsem prior check PRIOR_DIR [BAG ...]

Every ``from-*`` command writes ``road_map.yaml``/``.pgm`` and ``road_links.yaml`` into DIR (the
formats of docs/interfaces.md, "Road prior"), replacing only those files, and then runs the
check on them. Every error is one line on stderr and exit status 1.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from .. import topics

__all__ = ['add_subcommands', 'bag_positions']

EXIT_OK, EXIT_ERROR = 0, 1


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'not a finite number: {text!r}')
    return value


def _positive(text: str) -> float:
    value = _finite(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f'must be positive, got {text}')
    return value


def _non_negative(text: str) -> float:
    value = _finite(text)
    if value < 0.0:
        raise argparse.ArgumentTypeError(f'must not be negative, got {text}')
    return value


class _OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr and exit status 1."""

    def error(self, message: str) -> None:  # type: ignore[override]
        print(f'{self.prog}: error: {message} (see {self.prog} --help)', file=sys.stderr)
        raise SystemExit(EXIT_ERROR)


def add_subcommands(subparsers: argparse._SubParsersAction) -> None:
    """Register ``pedsem prior`` and its subcommands."""
    from ..priors.network import DEFAULT_MARGIN_M

    p = subparsers.add_parser('prior', help='build a road prior (OSM, mask, GeoJSON) or check one',
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest='prior_command', metavar='COMMAND', required=True, parser_class=_OneLineParser)
    margin_help = (f'grid margin around the roads, m (default {DEFAULT_MARGIN_M:g}: about the range of the laser '
                   'scanners the detector is made for, beyond which no pedestrian is seen from the road)')

    osm = sub.add_parser('from-osm', help='OpenStreetMap highways -> road surface and centre-line links')
    osm.add_argument('file', type=Path, help='.osm (XML) or .osm.pbf extract')
    osm.add_argument('--origin', nargs=2, type=_finite, required=True, metavar=('LAT', 'LON'),
                     help='map origin, degrees WGS84 (the map frame is centred there)')
    osm.add_argument('--heading', type=_finite, default=0.0, metavar='DEG',
                     help='yaw of the map x axis, degrees counter-clockwise from east (default 0: x east, y north)')
    osm.add_argument('--resolution', type=_positive, required=True, metavar='M', help='cell size, m')
    osm.add_argument('--margin', type=_non_negative, default=DEFAULT_MARGIN_M, metavar='M', help=margin_help)
    osm.add_argument('--out', type=Path, required=True, help='output directory')
    osm.set_defaults(func=_run_from_osm)

    mask = sub.add_parser('from-mask', help='a map_server map (road = free) or a labelled image -> prior')
    mask.add_argument('file', type=Path, help='map_server YAML, or a one-channel label image (PNG, PGM, ...)')
    mask.add_argument('--road-value', type=int, action='append', default=[], metavar='V',
                      help='pixel value meaning road in a labelled image (repeatable)')
    mask.add_argument('--resolution', type=_positive, metavar='M', help='metres per pixel of a labelled image')
    mask.add_argument('--origin', nargs=2, type=_finite, default=(0.0, 0.0), metavar=('X', 'Y'),
                      help="map position of the image's bottom-left corner, m (default 0 0)")
    mask.add_argument('--control-spacing', type=_positive, default=3.0, metavar='M',
                      help='distance between the links\' control points, m (default 3)')
    mask.add_argument('--out', type=Path, required=True, help='output directory')
    mask.set_defaults(func=_run_from_mask)

    gj = sub.add_parser('from-geojson', help='GeoJSON road polygons and/or centre lines -> prior')
    gj.add_argument('file', type=Path, help='.geojson / .json file')
    gj.add_argument('--resolution', type=_positive, required=True, metavar='M', help='cell size, m')
    gj.add_argument('--origin', nargs=2, type=_finite, metavar=('LAT', 'LON'),
                    help='the coordinates are longitude/latitude: map origin, degrees (default: they are map metres)')
    gj.add_argument('--heading', type=_finite, default=0.0, metavar='DEG',
                    help='with --origin: yaw of the map x axis, degrees counter-clockwise from east (default 0)')
    gj.add_argument('--default-width', type=_positive, metavar='M',
                    help='width of centre lines with no width property and no highway class, m')
    gj.add_argument('--margin', type=_non_negative, default=DEFAULT_MARGIN_M, metavar='M', help=margin_help)
    gj.add_argument('--out', type=Path, required=True, help='output directory')
    gj.set_defaults(func=_run_from_geojson)

    check = sub.add_parser('check', help='validate a prior (and its overlap with bags) before playing')
    check.add_argument('prior', type=Path, help='directory with road_map.yaml and road_links.yaml')
    check.add_argument('bags', nargs='*', type=Path,
                       help='bags whose vehicle or track positions must lie on the prior (map frame)')
    check.set_defaults(func=_run_check)


def _fail(command: str, message: str) -> int:
    print(f'pedsem prior {command}: error: {message}', file=sys.stderr)
    return EXIT_ERROR


def _write_and_check(command: str, built, out: Path) -> int:
    from ..priors.network import write_prior
    from ..semantics.prior_check import check_prior, prior_files

    write_prior(out, built.road, built.geometry, built.links)
    report = check_prior(*prior_files(out))
    print(f'pedsem prior {command}: wrote {out}: {built.summary}')
    for line in report.warnings:
        print(f'  warning: {line}')
    if not report.usable:
        return _fail(command, f'the prior written to {out} is not usable: ' + '; '.join(report.problems))
    return EXIT_OK


def _run_from_osm(args: argparse.Namespace) -> int:
    from ..priors.local_frame import LocalFrame, LocalFrameError
    from ..priors.network import PriorBuildError
    from ..priors.osm import prior_from_osm

    try:
        frame = LocalFrame(args.origin[0], args.origin[1], args.heading)
        return _write_and_check('from-osm', prior_from_osm(args.file, frame, args.resolution, args.margin), args.out)
    except (PriorBuildError, LocalFrameError) as err:
        return _fail('from-osm', str(err))


def _run_from_mask(args: argparse.Namespace) -> int:
    from ..priors.mask_source import prior_from_map_or_image
    from ..priors.network import PriorBuildError

    try:
        built = prior_from_map_or_image(args.file, args.road_value, args.resolution, tuple(args.origin),
                                        args.control_spacing)
        return _write_and_check('from-mask', built, args.out)
    except PriorBuildError as err:
        return _fail('from-mask', str(err))


def _run_from_geojson(args: argparse.Namespace) -> int:
    from ..priors.geojson import prior_from_geojson
    from ..priors.local_frame import LocalFrame, LocalFrameError
    from ..priors.network import PriorBuildError

    try:
        frame = None if args.origin is None else LocalFrame(args.origin[0], args.origin[1], args.heading)
        built = prior_from_geojson(args.file, args.resolution, frame, args.margin, args.default_width)
        return _write_and_check('from-geojson', built, args.out)
    except (PriorBuildError, LocalFrameError) as err:
        return _fail('from-geojson', str(err))


def bag_positions(bags: list[Path]) -> tuple[np.ndarray, str]:
    """Map-frame positions of the bags: localisation poses, else odometry, else completed tracks.

    Returns the (n, 2) positions (m) and which source they came from. Raises ``BagError``.
    """
    from ..bag import BagReader
    from ..conversions.encoding import decode_completed_tracks

    sources = [(topics.LOCALIZATION_POSE, 'geometry_msgs/msg/PoseWithCovarianceStamped', 'localisation poses'),
               (topics.ODOM, 'nav_msgs/msg/Odometry', 'odometry (its frame taken as the map frame)'),
               (topics.COMPLETED_TRACKS, 'sensor_msgs/msg/PointCloud2', 'completed tracks')]
    with BagReader(bags) as reader:
        present = {name.lstrip('/'): (name, msgtype) for name, (msgtype, _) in reader.topics().items()}
        for topic, msgtype, label in sources:
            if topic not in present or present[topic][1] != msgtype:
                continue
            points = []
            for message in reader.messages([present[topic][0]]):
                if topic == topics.COMPLETED_TRACKS:
                    rows = decode_completed_tracks(message.msg)
                    points.append(np.column_stack([rows['x'], rows['y']]).astype(np.float64))
                else:
                    position = message.msg.pose.pose.position
                    points.append(np.array([[position.x, position.y]]))
            if points:
                return np.vstack(points), label
    return np.zeros((0, 2)), 'no localisation, odometry or completed tracks'


def _run_check(args: argparse.Namespace) -> int:
    from ..bag import BagError
    from ..semantics.prior_check import check_prior, prior_files

    if not args.prior.is_dir():
        return _fail('check', f'{args.prior}: not a directory (a prior is a directory with road_map.yaml and '
                              'road_links.yaml)')
    extent, source = None, ''
    if args.bags:
        try:
            extent, source = bag_positions(args.bags)
        except BagError as err:
            return _fail('check', str(err))
    report = check_prior(*prior_files(args.prior), extent_xy=extent)
    print(f'pedsem prior check: {args.prior}' + (f' against {len(extent)} positions from {source}' if args.bags else ''))
    for line in report.lines():
        print(f'  {line}')
    if not report.usable:
        return _fail('check', f'{args.prior} is not a usable prior: ' + '; '.join(report.problems))
    print(f'pedsem prior check: {args.prior} is usable')
    return EXIT_OK
