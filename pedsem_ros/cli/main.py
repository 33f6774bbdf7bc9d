"""The ``pedsem`` command: replay bags into a semantic map, run live, simulate, inspect bags.

    pedsem replay BAG [BAG ...] --out DIR     the whole node graph on recorded data (sim time)
    pedsem map STORE_OR_BAG ... --prior DIR --out DIR   map the stored tracks of many drives
    pedsem live --params config/golf_cart.yaml every node in one process, on the vehicle
    pedsem node NAME [--ros-args ...]         one node (NAME --help: its parameters)
    pedsem simulate sensors|tracks ...        make simulator datasets (see docs/simulator.md)
    pedsem bag info BAG                       topics, types, counts and span of a bag
    pedsem prior from-osm|from-mask|from-geojson|check ...   road priors (docs/semantics.md)
    pedsem demo --out DIR                     what `make demo` runs

Errors in the input (half a road prior, a corrupt bag, a topic of the wrong type) end with
one clear line on stderr and a non-zero exit status, never a traceback.
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

EXIT_OK, EXIT_ERROR, EXIT_USAGE = 0, 1, 2


def _add_replay(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser('replay', help='replay bags through the node graph and write the semantic map',
                              description='Replay sensor bags (the whole chain runs) or bags of completed '
                                          'tracks (learner and mapper run) under simulated time, as fast as '
                                          'the nodes keep up, never dropping a message.')
    p.add_argument('bags', nargs='+', type=Path, help='rosbag2 directories/files or ROS 1 .bag files')
    p.add_argument('--out', required=True, type=Path, help='output directory (replaced atomically)')
    p.add_argument('--remap', action='append', default=[], metavar='FROM:=TO',
                   help='bag topic -> graph topic (repeatable), e.g. /velodyne/scan:=scan; as ros2 bag play '
                        '--remap: bag topics only, and the source must be in a bag')
    p.add_argument('--remap-file', type=Path, help='YAML mapping of bag topic to graph topic')
    p.add_argument('--mode', choices=('auto', 'sensors', 'tracks'), default='auto',
                   help='what the bags hold (default: decided from their topics)')
    p.add_argument('--params', type=Path, help='ROS parameter file for the nodes (e.g. config/golf_cart.yaml)')
    p.add_argument('--road-map', type=Path, help='road prior map_server YAML (default: prior/ beside the bag; '
                                                 'without a prior: tracks and activity layers only)')
    p.add_argument('--road-links', type=Path, help='road links YAML (default: prior/ beside the bag)')
    p.add_argument('--ground-truth', type=Path, help='simulator ground_truth/ folder (default: beside the bag)')
    p.add_argument('--no-record', action='store_true', help='do not write the output bag')
    p.add_argument('--markers', action='store_true',
                   help='let the detector and tracker publish (and record) RViz markers (slower)')
    p.add_argument('--clock-period', type=float, default=0.025, metavar='S',
                   help='simulated seconds between /clock messages (default 0.025, as ros2 bag play)')
    progress = p.add_mutually_exclusive_group()
    progress.add_argument('--progress', dest='progress', action='store_true', default=None,
                          help='show progress even when not on a terminal')
    progress.add_argument('--quiet', dest='progress', action='store_false', help='never show progress')
    p.add_argument('--executor', choices=('events', 'single'), default='events',
                   help="rclpy executor: 'events' (EventsExecutor, fastest) or 'single'")
    p.add_argument('--domain-id', type=int, help='DDS domain for the private graph (default: one of 201-232, from the pid)')
    p.add_argument('--serial', action='store_true',
                   help='strictly serial: the detector in its own process, a wait after every message '
                        '(slower; same outputs)')
    p.add_argument('--odometry-as-map', action='store_true', default=None,
                   help='no localisation: take the odometry frame as the map frame (automatic, with a '
                        'warning, when the bags have no localization/pose)')
    p.set_defaults(func=_run_replay)


def _run_replay(args: argparse.Namespace) -> int:
    from ..replay.inputs import ReplayInputError, parse_remaps
    from ..replay.session import ReplayOptions, ReplaySession, ReplayStall
    try:
        options = ReplayOptions(bags=args.bags, out=args.out, remap=parse_remaps(args.remap, args.remap_file),
                                mode=args.mode, params_file=args.params, road_map=args.road_map,
                                road_links=args.road_links, ground_truth=args.ground_truth,
                                record=not args.no_record, progress=args.progress, executor=args.executor,
                                domain_id=args.domain_id, markers=args.markers,
                                clock_period=args.clock_period, serial=args.serial,
                                odometry_as_map=args.odometry_as_map)
        report = ReplaySession(options).run()
    except (ReplayInputError, ReplayStall) as err:
        print(f'pedsem replay: error: {err}', file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print('pedsem replay: interrupted; no output was written', file=sys.stderr)
        return 130
    print(f"pedsem replay: wrote {args.out} ({report['counts']['tracks_total']} tracks, "
          f"{report['timings']['total_s']:.1f} s){_perception_summary(report)}{_rejected_summary(report)}"
          + ''.join(f'; warning: {text}' for text in report.get('warnings', [])))
    return EXIT_OK


def _perception_summary(report: dict) -> str:
    """``; 2250 detection messages, ...`` of a sensor replay's report, else empty."""
    counts = report.get('perception')
    if not counts:
        return ''
    return (f"; {counts['detection_messages']} detection, {counts['tracked_messages']} tracked and "
            f"{counts['map_frame_messages']} map-frame messages, {counts['completed_tracks_stored']} tracks stored")


def _rejected_summary(report: dict, top: int = 3) -> str:
    """``; rejected: tracker_node out_of_order 3, ...``: the most frequent rejected inputs."""
    rows = [(count, f'{node} {reason}') for node, reasons in report.get('rejected_inputs', {}).items()
            for reason, count in reasons.items()]
    if not rows:
        return ''
    rows.sort(key=lambda row: -row[0])
    more = f' (+{len(rows) - top} more in report.json)' if len(rows) > top else ''
    return '; rejected: ' + ', '.join(f'{name} {count}' for count, name in rows[:top]) + more


def _add_live(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser('live', help='run every node in one process (on the vehicle)',
                              description='Run the node graph in one process. Everything after --ros-args goes '
                                          'to rcl (--params-file, -p, -r), as with ros2 run.')
    p.add_argument('--params', type=Path, help='ROS parameter file with a section per node')
    p.add_argument('--data-dir', type=Path, default=None,
                   help='where relative file parameters (store, road prior, saved maps) and the ROS log are '
                        '(default: $XDG_DATA_HOME/pedsem or ~/.local/share/pedsem)')
    p.add_argument('--nodes', nargs='+', help='run only these nodes (default: all six)')
    p.add_argument('--threads', type=int, default=None,
                   help='executor threads (default: one, a single-threaded executor; with more, rclpy\'s '
                        'multi-threaded executor loses messages at the sensors\' rates)')
    p.set_defaults(func=_run_live, ros_args=[])


def _run_live(args: argparse.Namespace) -> int:
    from ..live import LiveError, run_live
    try:
        return run_live(params_file=args.params, node_names=args.nodes, threads=args.threads,
                        ros_args=args.ros_args, data_dir=args.data_dir)
    except LiveError as err:
        print(f'pedsem live: error: {err}', file=sys.stderr)
        return EXIT_ERROR


def _add_bag(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser('bag', help='inspect bags')
    sub = p.add_subparsers(dest='bag_command', metavar='COMMAND', required=True)
    info = sub.add_parser('info', help='topics, types, counts and time span')
    info.add_argument('bags', nargs='+', type=Path)
    info.set_defaults(func=_run_bag_info)


def _run_bag_info(args: argparse.Namespace) -> int:
    from ..bag import BagError, BagReader
    try:
        with BagReader(args.bags) as bag:
            span = (bag.end_ns - bag.start_ns) * 1e-9
            print(f'{", ".join(map(str, args.bags))}: {bag.message_count()} messages over {span:.1f} s')
            for topic, (msgtype, count) in sorted(bag.topics().items()):
                print(f'  {topic:45s} {msgtype:45s} {count:8d}')
    except BagError as err:
        print(f'pedsem bag info: error: {err}', file=sys.stderr)
        return EXIT_ERROR
    return EXIT_OK


def _add_demo(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser('demo', help='replay the bundled demo data (what `make demo` runs)')
    p.add_argument('--out', type=Path, default=Path('demo_output'))
    p.add_argument('--bags', type=Path, default=None, help='folder with the bundled datasets (default: bags/)')
    p.set_defaults(func=_run_demo)


def _run_demo(args: argparse.Namespace) -> int:
    from ..demo import DemoError, run_demo
    try:
        return run_demo(args.out, args.bags)
    except DemoError as err:
        print(f'pedsem demo: error: {err}', file=sys.stderr)
        return EXIT_ERROR


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='pedsem', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND')
    _add_replay(subparsers)
    _add_live(subparsers)
    _add_bag(subparsers)
    _add_demo(subparsers)
    from .map import add_subcommand as add_map
    add_map(subparsers)
    from .node import add_subcommand as add_node
    add_node(subparsers)
    from ..sim.cli import add_subcommands
    add_subcommands(subparsers)
    from . import prior
    prior.add_subcommands(subparsers)
    return parser


def _default_ament_prefix() -> None:
    """Let ``pedsem`` run from its venv without set-up: the venv prefix holds the ament index."""
    if not os.environ.get('AMENT_PREFIX_PATH'):
        index = Path(sys.prefix) / 'share' / 'ament_index' / 'resource_index' / 'packages'
        if (index / 'pedsem_ros').exists():
            os.environ['AMENT_PREFIX_PATH'] = sys.prefix


def main(argv: list[str] | None = None) -> int:
    _default_ament_prefix()
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args: list[str] = []
    if '--ros-args' in argv:   # rcl's arguments, as ros2 run passes them: only commands that run nodes take them
        at = argv.index('--ros-args')
        argv, ros_args = argv[:at], argv[at:]
    args = parser.parse_args(argv)
    if ros_args:
        if not hasattr(args, 'ros_args'):
            parser.error(f'{args.command or "pedsem"} takes no --ros-args (pedsem live and pedsem node do)')
        args.ros_args = ros_args
    if getattr(args, 'func', None) is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        return args.func(args)
    except BrokenPipeError:  # e.g. `pedsem bag info BAG | head`: the reader left, not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
