"""One replay: bags in, a semantic map out, through the real node graph under simulated time.

The session builds the same node classes that run live, in one process and one context,
under simulated time. It drives a ``/clock`` from the bags' receive times (one subscription, of
the first node, sets every node's clock: :class:`~pedsem_ros.replay.clock.SharedSimClock`) and publishes
every input message reliably, pacing by quiescence (:mod:`pedsem_ros.replay.engine`). Several
bags are played one after another, as separate drives: between two drives the perception
nodes are flushed and reset, and the learner keeps everything. At the end the aggregator
completes the tracks still open, the learner learns once on every track, the mapper maps,
and the outputs are written to ``<out>.partial``, which is moved into place only when complete.

Nothing of the user's is ever deleted: before anything plays, an ``--out`` (or its ``.partial``
or ``.failed`` sibling) that exists and is a file, or a non-empty directory without the
:data:`OUTPUT_MARKER` every output carries, is refused. A run that fails keeps what it
collected (the track store, the recorded bag, a report marked failed) in ``<out>.failed``.
"""
from __future__ import annotations

import dataclasses
import json
import os
import shutil
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
import rclpy.logging
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.logging import LoggingSeverity
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import PointCloud2

from .. import topics
from ..bag import BagError, BagReader, message_class
from ..conversions.cdr import CdrError, CdrUnsupported, decode_odometry, type_name, view_reader
from ..conversions.encoding import decode_completed_tracks, encode_completed_tracks
from ..nodes.base import PedsemNode, latched_map
from ..nodes.param_file import ParamFileError, check_params_file
from .clock import SharedSimClock
from .engine import OrderedBatch, Quiescence, ReplayStall
from .frames import TF_TYPE, map_odom_transform, odometry_transform, sensor_transforms, tf_message
from .inputs import BagPlan, ReplayInputError, find_dataset_files, plan_bags
from .output_dir import MARKER_TEXT, OUTPUT_MARKER, check_replaceable, move_into_place
from .player import BagPlayerNode
from .qos import REPLAY_INPUT_DEPTH, replay_input_qos
from .recorder import RecorderNode
from .report import ground_truth_frame

__all__ = ['ReplayOptions', 'ReplaySession', 'ReplayInputError', 'ReplayStall', 'REPLAY_DOMAINS',
           'OUTPUT_MARKER']

#: DDS domain ids a replay picks from by default (the highest ones Fast DDS allows on one host).
REPLAY_DOMAINS = range(201, 233)

#: Said (final line, report) when there is no road prior: what was made, and how to get the rest.
NO_PRIOR_WARNING = ('no road prior: tracks and activity layers only; the semantic layers need a prior '
                    '(--road-map and --road-links, or later: pedsem map OUT --prior DIR --out MAP)')
#: Bag messages published at most before the player waits for the graph to process them
#: (:class:`~pedsem_ros.replay.engine.OrderedBatch`: each node still gets its inputs in bag
#: order). One wait for several messages saves a call into the executor per message. Far below
#: every subscription's history depth, so nothing is overwritten.
PLAY_BATCH = 16
#: Messages a helper process (the detector's engine) may still be working on when the player
#: sends the next one: about 4 s of the demo drive's sensor messages, so that the player rarely
#: waits for the helper where detection is slow and the graph's own work is light (with 64, a
#: tenth of the play went to such waits). The graph handles other messages meanwhile;
#: downstream nodes order their input by stamps, so the outputs do not depend on it (tests
#: compare with the helper off).
HELPER_LEAD = 160
#: ... and at most this far behind the player's clock (s of bag time), nor more than half the
#: odometry the tracker and the global frame keep (``odom_buffer_duration``): detections this
#: late must still find their odometry, whatever the sensors' rate.
HELPER_MAX_LAG = 5.0
# What the player and the helper may have in flight must fit every subscription's history
# (``replay_input_qos``), with room for a node that publishes several messages in one callback.
assert HELPER_LEAD + PLAY_BATCH <= REPLAY_INPUT_DEPTH // 2
#: Ground-truth clouds stored as CDR are read into views (conversions.cdr), not rclpy objects.
_read_cloud = view_reader(PointCloud2, deserialize_message)


def _undecodable(message: Any, error: Any) -> ReplayInputError:
    """The input error of a bag message whose bytes are not its type."""
    return ReplayInputError(f'cannot decode the {message.msgtype} message on {message.topic!r} '
                            f'at {message.t_ns * 1e-9:.3f} s: {error}')


@dataclasses.dataclass
class ReplayOptions:
    """Everything ``pedsem replay`` can be told (see ``pedsem replay --help``)."""

    bags: list[Path]
    out: Path
    remap: dict[str, str] = dataclasses.field(default_factory=dict)
    mode: str = 'auto'
    params_file: Path | None = None
    road_map: Path | None = None
    road_links: Path | None = None
    ground_truth: Path | None = None
    record: bool = True
    progress: bool | None = None
    executor: str = 'events'
    domain_id: int | None = None
    clock_period: float = 0.025
    markers: bool = False
    stall_timeout: float = 120.0
    #: Strictly serial: the detector's engine in its node's process, and a wait after every
    #: message. Slower; the outputs are the same (a check of that, and a baseline for benches).
    serial: bool = False
    #: The odometry frame is the map frame (no localisation): True, False, or None for "when the
    #: sensor bags have no localisation topic" (then with a warning).
    odometry_as_map: bool | None = None
    #: Entries put over the complete report's (``pedsem map`` names its inputs there).
    report_extra: dict[str, Any] = dataclasses.field(default_factory=dict)


class _Progress:
    """One status line on a terminal (messages, simulated time, rate, ETA); silent otherwise."""

    def __init__(self, total_messages: int, total_sim_s: float, enabled: bool, stream=sys.stderr) -> None:
        self.total = max(1, total_messages)
        self.total_sim = total_sim_s
        self.enabled = enabled
        self.stream = stream
        self.started = time.monotonic()
        self.last = 0.0

    def update(self, done: int, sim_s: float, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if not force and now - self.last < 0.5:
            return
        self.last = now
        elapsed = max(now - self.started, 1e-6)
        rate = sim_s / elapsed
        remaining = (self.total - done) / max(done, 1) * elapsed
        self.stream.write(f'\r[{100 * done / self.total:5.1f}%] {done}/{self.total} msgs  '
                          f'sim {sim_s:7.1f}/{self.total_sim:.1f} s  {rate:6.1f}x real time  '
                          f'ETA {int(remaining) // 60}:{int(remaining) % 60:02d}   ')
        self.stream.flush()

    def finish(self, note: str) -> None:
        if self.enabled:
            self.stream.write('\n' + note + '\n')
            self.stream.flush()


def _call_hook(node: Any, name: str, *args: Any) -> Any:
    hook = getattr(node, name, None)
    if hook is None:
        raise ReplayStall(f'node {node.get_name()} has no {name}() hook, which replay needs')
    return hook(*args)


class ReplaySession:
    """Run one replay (:meth:`run`) and return its report dictionary."""

    def __init__(self, options: ReplayOptions, log: Callable[[str], None] | None = None) -> None:
        self.options = options
        self.log = log or (lambda text: print(text, file=sys.stderr))
        self.plans: list[BagPlan] = []
        self.timings: dict[str, float] = {}
        self._track_ids: dict[tuple[int, int], int] = {}
        self.warnings: list[str] = []   #: said in the final line and in report.json
        self.replayed_sim_s = 0.0  #: simulated seconds replayed so far (read by benchmarks' samplers)
        self.phase = 'setup'       #: 'setup', 'play', 'learn_and_map', 'done' (ditto)
        self.has_prior = True      #: False: no road prior, so tracks and activity only (set by run())
        self._recorder: RecorderNode | None = None

    # ---- set-up -------------------------------------------------------------------------------
    def _resolve_files(self) -> dict[str, Path | None]:
        """The road prior (both files, or neither: then :attr:`has_prior` is False) and the ground truth."""
        o = self.options
        found = find_dataset_files(self.plans[0].path)
        given = {'road_map': o.road_map, 'road_links': o.road_links}
        for key, flag in (('road_map', '--road-map'), ('road_links', '--road-links')):
            if given[key] is not None and not Path(given[key]).is_file():
                raise ReplayInputError(f'{flag} {given[key]}: no such file')
        if (o.road_map is None) != (o.road_links is None):
            missing = '--road-links' if o.road_links is None else '--road-map'
            found_key = 'road_links' if o.road_links is None else 'road_map'
            if found_key not in found:   # half a prior is a mistake, not a collection without one
                raise ReplayInputError(f'a road prior needs both --road-map and --road-links; {missing} is missing')
        road_map = o.road_map or found.get('road_map')
        road_links = o.road_links or found.get('road_links')
        if (road_map is None) != (road_links is None):
            present, absent = ('road_map.yaml', 'road_links.yaml') if road_map else ('road_links.yaml', 'road_map.yaml')
            raise ReplayInputError(f'the prior/ beside the bag has {present} but no {absent}: add it, or give '
                                   '--road-map and --road-links')
        self.has_prior = road_map is not None
        if not self.has_prior:
            self.warnings.append(NO_PRIOR_WARNING)
        else:   # the checks of `pedsem prior check`, before anything plays
            from ..semantics.prior_check import check_prior
            checked = check_prior(road_map, road_links)
            if not checked.usable:
                raise ReplayInputError(f'the road prior is unusable: {checked.problems[0]}'
                                       + (f' (and {len(checked.problems) - 1} more problems: pedsem prior check)'
                                          if len(checked.problems) > 1 else ''))
            self.warnings.extend(f'road prior: {warning}' for warning in checked.warnings)
        ground_truth = o.ground_truth or found.get('ground_truth')
        return {'road_map': Path(road_map) if road_map else None, 'road_links': Path(road_links) if road_links else None,
                'ground_truth': Path(ground_truth) if ground_truth else None}

    def _roles(self, mode: str) -> list[str]:
        """The nodes a mode runs, by role (the keys of :data:`pedsem_ros.live.NODES`), in pipeline
        order; without a road prior the semantic mapper is not started."""
        from ..live import NODES
        roles = list(NODES)
        roles = roles[-2:] if mode == 'tracks' else roles
        return roles if self.has_prior else [role for role in roles if role != 'semantic_mapper']

    def _overrides(self, role: str, cls: type[PedsemNode], work: Path, files: dict[str, Path | None]) -> list[Parameter]:
        """Parameters replay sets, by role: sim time, the work directory's store, the road prior,
        and one learning pass at the end instead of periodic relearning."""
        # No decision from wall time: the idle flushes of the aggregator and the global frame
        # (a live safeguard for a sensor outage) are off; replay completes the tracks and decides
        # the held messages at the end of each drive, in data order.
        per_role: dict[str, dict[str, Any]] = {
            'global_frame': {'idle_flush_time': 0.0},
            'aggregator': {'store_path': str(work / 'tracks.sqlite3'),
                           'idle_flush_time': 0.0,
                           'republish_on_start': False,          # a fresh store: nothing to republish
                           'republish_on_new_subscriber': False},
            # Without a prior the learner's grid fits the tracks (its width/height 0, auto_margin).
            'activity_learner': {'road_map_yaml': str(files['road_map'] or ''),
                                 'store_path': '',               # the tracks of these bags only
                                 'relearn_period': 0.0,          # never on a timer ...
                                 'min_new_tracks': 10_000_000},  # ... nor on a count: once, at the end
            'semantic_mapper': {'road_map_yaml': str(files['road_map']),
                                'road_links_yaml': str(files['road_links']),
                                'save_directory': ''},           # the session saves into --out
        }
        if role == 'global_frame' and self._odometry_as_map():
            per_role['global_frame']['localisation_source'] = 'odometry'
        mine = per_role.setdefault(role, {})
        if role in ('detector', 'tracker') and not self.options.markers:
            # Display markers cost about a sixth of a sensor replay; the clouds they are drawn
            # from are recorded anyway (Foxglove shows PointCloud2 fields directly).
            mine['publish_markers'] = False
        if role == 'detector' and self.options.serial:
            mine['worker_process'] = False     # the engine in the node's process
        elif role == 'detector':
            # The helper may fall behind by up to HELPER_LEAD messages and one batch more.
            mine['engine_backlog'] = HELPER_LEAD + PLAY_BATCH
        declared = {p.name for p in cls.PARAMETERS}
        values: dict[str, Any] = {}   # simulated time: SharedSimClock, not use_sim_time
        for name, value in mine.items():
            if name not in declared:
                raise ReplayStall(f'{cls.__name__} has no parameter {name!r}, which replay sets')
            values[name] = value
        return [Parameter(k, value=v) for k, v in values.items()]

    def _odometry_as_map(self) -> bool:
        """Whether the global frame takes the odometry frame as the map frame (see ReplayOptions)."""
        if self.options.odometry_as_map is not None:
            return self.options.odometry_as_map
        return not any(topics.LOCALIZATION_POSE in {t.lstrip('/') for t in plan.types} for plan in self.plans)

    # ---- the run -----------------------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        o = self.options
        started = time.monotonic()
        self.plans = plan_bags(o.bags, o.remap, o.mode)
        mode = self.plans[0].mode
        if mode == 'sensors' and self._odometry_as_map():
            self.warnings.append(
                'no localisation: the odometry frame is the map frame, so the tracks and maps drift as the '
                'odometry does' + ('' if o.odometry_as_map else f' (the bags have no {topics.LOCALIZATION_POSE}; '
                                   'remap yours onto it, or pass --odometry-as-map to say so)'))
        if o.params_file is not None:
            from ..live import NODES, node_class
            try:
                check_params_file(Path(o.params_file), [node_class(role) for role in NODES])
            except ParamFileError as err:
                raise ReplayInputError(str(err)) from err
        files = self._resolve_files()
        out = Path(o.out)
        work = out.with_name(out.name + '.partial')
        failed = out.with_name(out.name + '.failed')
        for path in (out, work, failed):   # before anything plays: nothing of the user's is replaced
            check_replaceable(path)
        if work.exists():
            shutil.rmtree(work)            # what a killed replay left (checked: it holds the marker)
        work.mkdir(parents=True)
        (work / OUTPUT_MARKER).write_text(MARKER_TEXT)
        try:
            return self._run_in(work, out, files, mode, started)
        except BaseException as err:
            self._keep_failed(work, failed, err)
            raise

    def _run_in(self, work: Path, out: Path, files: dict[str, Path | None], mode: str, started: float) -> dict[str, Any]:
        o = self.options
        context = Context()
        # A private DDS domain. 201..232 is outside the range the test harness cycles through
        # (pedsem_ros.testing, 1..200) and above the usual vehicle domains: a replay next to a
        # live graph or a test run must not exchange messages with it.
        domain = o.domain_id if o.domain_id is not None else REPLAY_DOMAINS[os.getpid() % len(REPLAY_DOMAINS)]
        # Only these arguments reach rcl, never the command line's: a bag remap such as
        # ``a:=b`` on sys.argv would otherwise be taken as an rcl remap of the graph's own topics.
        rclpy.init(args=['pedsem-replay'], context=context, domain_id=domain)
        from ..live import node_class
        nodes: list[PedsemNode] = []
        self.roles: dict[str, PedsemNode] = {}
        executor: Executor | None = None
        everyone: list[PedsemNode] = []
        try:
            cli_args = ['--ros-args', '--params-file', str(o.params_file)] if o.params_file else None
            for role in self._roles(mode):
                cls = node_class(role)
                # Off a terminal the replay stays quiet: only the nodes' warnings and errors.
                rclpy.logging.set_logger_level(
                    cls.NODE_NAME, LoggingSeverity.INFO if self._show_progress() else LoggingSeverity.WARN)
                try:
                    node = cls(context=context, input_qos=replay_input_qos, cli_args=cli_args,
                               parameter_overrides=self._overrides(role, cls, work, files),
                               start_parameter_services=False)
                except (ValueError, TypeError, ParameterException) as err:  # a parameter, an unreadable model/prior
                    raise ReplayInputError(' '.join(str(err).split())) from err
                nodes.append(node)
                self.roles[role] = node
            # One /clock subscription sets every node's clock: a tick is one delivery, not one
            # per node (a third of a sensor replay's callbacks were ticks).
            clock = SharedSimClock(nodes[0])
            for node in nodes[1:]:
                clock.attach(node)
            graph_topics = sorted({t for plan in self.plans for t in plan.types.items()})
            # The player makes simulated time and the recorder stamps with it: neither listens to
            # /clock (each listener costs a delivery per tick); the graph's first node does.
            player = BagPlayerNode(context=context, track_topics=frozenset({topics.COMPLETED_TRACKS}),
                                   start_parameter_services=False)
            for topic, msgtype in graph_topics:
                player.publisher_for(topic, message_class(msgtype))
            recorder = None
            if o.record:
                recorded = []
                for node in nodes:
                    for pub in node.publishers:
                        if pub.topic_name not in ('/rosout', '/parameter_events'):
                            recorded.append((pub.topic_name, type_name(pub.msg_type), pub.msg_type))
                recorder = RecorderNode(work / 'bag', sorted(set(recorded), key=lambda r: r[0]),
                                        latched=_latched_topics(nodes), clock_ns=lambda: player.clock_ns or 0,
                                        context=context, input_qos=replay_input_qos, start_parameter_services=False)
            self._recorder = recorder
            if recorder is not None and mode == 'sensors':
                self._record_sensor_frames(recorder)
            everyone = nodes + [player] + ([recorder] if recorder else [])
            executor = self._make_executor(context)
            for node in everyone:
                executor.add_node(node)
            self._wait_for_matching(executor, everyone)
            quiescence = Quiescence(everyone, ignore_topics=_latched_topics(everyone),
                                    clock_ns=lambda: player.clock_ns or 0)
            play_started = time.monotonic()
            self.phase = 'play'
            sim_seconds = self._play(executor, player, quiescence, nodes, mode)
            self.timings['play_s'] = time.monotonic() - play_started
            finish_started = time.monotonic()
            self.phase = 'learn_and_map'
            result = self._finish(executor, quiescence, nodes, mode, work)
            quiescence.close()
            self.timings['learn_and_map_s'] = time.monotonic() - finish_started
            if recorder is not None:
                self._flush_latched(executor, everyone)
                recorder.close()
            self.timings['total_s'] = time.monotonic() - started
            report = self._report(result, nodes, mode, files, work, sim_seconds)
        finally:
            if executor is not None:
                executor.shutdown()
            for node in everyone or nodes:   # the recorder too: a failed run's bag is closed, readable
                node.on_shutdown()
            for node in everyone or nodes:
                node.destroy_node()
            rclpy.try_shutdown(context=context)
        move_into_place(work, out)
        self.phase = 'done'
        return report

    def _keep_failed(self, work: Path, failed: Path, err: BaseException) -> None:
        """Keep what a failed run collected (the track store, the bag, a report marked failed)
        in ``failed``, which replaces an older failed output."""
        report = {
            'status': 'failed', 'error': f'{type(err).__name__}: {" ".join(str(err).split())}',
            'phase': self.phase, 'bags': [str(p.path) for p in self.plans],
            'simulated_seconds_replayed': self.replayed_sim_s, 'timings': dict(self.timings),
            # by the nodes' default names: the nodes are destroyed by now
            'rejected_inputs': {type(n).NODE_NAME: dict(n.error_counts) for n in getattr(self, 'roles', {}).values()
                                if n.error_counts},
            'outputs': sorted(str(p.relative_to(work)) for p in work.rglob('*') if p.is_file()),
        }
        try:
            (work / 'report.json').write_text(json.dumps(report, indent=2) + '\n')
            (work / 'report.md').write_text(f"# pedsem replay report: FAILED\n\n- {report['error']}\n"
                                            f"- in phase {self.phase}, after {self.replayed_sim_s:.1f} s of data\n")
            if failed.exists():
                shutil.rmtree(failed)   # an older failed output (checked: it holds the marker)
            os.replace(work, failed)
        except OSError as move_err:
            self.log(f'pedsem replay: what was collected stays in {work} ({move_err})')
            return
        self.log(f'pedsem replay: the run failed; what it collected (tracks, bag, report) is kept in {failed}')

    def _show_progress(self) -> bool:
        return sys.stderr.isatty() if self.options.progress is None else bool(self.options.progress)

    def _make_executor(self, context: Context) -> Executor:
        if self.options.executor == 'events':
            from rclpy.experimental import EventsExecutor
            return EventsExecutor(context=context)
        if self.options.executor == 'single':
            return SingleThreadedExecutor(context=context)
        raise ReplayInputError(f"executor must be 'events' or 'single', not {self.options.executor!r}")

    def _wait_for_matching(self, executor: Executor, nodes: list[PedsemNode], timeout: float = 20.0) -> None:
        """Wait until every publisher sees every in-graph subscription of its topic (discovery)."""
        wanted: dict[str, int] = {}
        for node in nodes:
            for topic in node.subscribed_topics:
                wanted[topic] = wanted.get(topic, 0) + 1
        publishers = [p for n in nodes for p in n.publishers if p.topic_name in wanted]
        deadline = time.monotonic() + timeout
        while True:
            unmatched = [p.topic_name for p in publishers if p.get_subscription_count() < wanted[p.topic_name]]
            if not unmatched:
                return
            if time.monotonic() > deadline:
                raise ReplayStall(f'publishers and subscriptions did not match within {timeout:.0f} s '
                                  f'(check QoS compatibility): {sorted(set(unmatched))}')
            executor.spin_once(timeout_sec=0.01)

    def _play(self, executor: Executor, player: BagPlayerNode, quiescence: Quiescence,
              nodes: list[PedsemNode], mode: str) -> float:
        o = self.options
        total = sum(p.message_count for p in self.plans)
        progress = _Progress(total, sum(p.duration_s for p in self.plans), self._show_progress())
        period_ns = max(1, int(o.clock_period * 1e9))
        # How far the detector's helper may fall behind the player: fixed for the whole play.
        self._helper_lead = {'background': HELPER_LEAD, 'max_lag': self._helper_max_lag()}
        done = 0
        sim_seconds = 0.0
        subscribers: dict[str, list[str]] = {}
        for node in nodes:
            for topic in node.subscribed_topics:
                subscribers.setdefault(topic, []).append(node.get_name())
        for index, plan in enumerate(self.plans):
            if index > 0 and mode == 'sensors':
                self._between_drives(executor, quiescence, nodes)
            next_tick = None
            batch = OrderedBatch(subscribers, 1 if o.serial else PLAY_BATCH)   # published since the last wait
            try:
                with BagReader(plan.path) as reader:
                    # A ROS 2 bag's messages go into the graph as the CDR bytes they are stored
                    # as: decoding them here only for rclpy to encode them again costs time and
                    # changes nothing. Track messages of several bags are renumbered: decoded.
                    raw = set() if reader.is_ros1 else {
                        t for t, target in plan.play.items()
                        if not (target == topics.COMPLETED_TRACKS and len(self.plans) > 1)}
                    for message in reader.messages(topics=set(plan.play), raw=raw):
                        if next_tick is None or message.t_ns >= next_tick:
                            player.publish_clock(message.t_ns)
                            next_tick = message.t_ns + period_ns
                        target = plan.play[message.topic]
                        msg = message.msg
                        if target == topics.COMPLETED_TRACKS and len(self.plans) > 1:
                            msg = self._renumber_tracks(index, msg)  # ids are unique within one bag
                        resolved = player.resolved(target)
                        if not batch.fits(resolved):
                            batch.take()
                            self._wait_after_publish(executor, quiescence)
                        player.publish(target, msg)
                        batch.add(resolved, message)
                        if target == topics.ODOM and self._recorder is not None:
                            self._record_odometry_frame(message)
                        done += 1
                        self.replayed_sim_s = sim_seconds + (message.t_ns - plan.start_ns) * 1e-9
                        progress.update(done, self.replayed_sim_s)
                    if batch.messages:
                        batch.take()
                        self._wait_after_publish(executor, quiescence)
            except BagError as err:
                raise ReplayInputError(f'{plan.path}: {err}') from err
            sim_seconds += plan.duration_s
        progress.update(done, sim_seconds, force=True)
        progress.finish(f'replayed {done} messages, {sim_seconds:.1f} s of data')
        return sim_seconds

    def read_ground_truth_frames(self) -> dict[str, list[tuple[float, np.ndarray, np.ndarray]]]:
        """The bags' ground-truth people, per ground-truth topic: ``(stamp s, person ids, (n, 2)
        positions)`` per message, bag after bag.

        Read for the report, after the replay (scoring is not part of the replay's work), and
        only when there is an output bag whose detections and tracks they can score."""
        frames: dict[str, list[tuple[float, np.ndarray, np.ndarray]]] = {}
        for plan in self.plans if self.options.record else ():
            truth_topics = {t for t, g in plan.ground_truth.items()
                            if g in (topics.GT_PEDESTRIANS, topics.GT_PEDESTRIANS_BASE)}
            if not truth_topics:
                continue
            try:
                with BagReader(plan.path) as reader:
                    for message in reader.messages(topics=truth_topics, raw=not reader.is_ros1):
                        frames.setdefault(plan.ground_truth[message.topic], []).append(
                            ground_truth_frame(self._truth_message(message)))
            except BagError as err:
                raise ReplayInputError(f'{plan.path}: {err}') from err
        return frames

    @staticmethod
    def _truth_message(message: Any) -> Any:
        """A ground-truth cloud of the bag as a message or a CDR view (stored bytes are read directly)."""
        if not isinstance(message.msg, bytes):
            return message.msg
        try:
            return _read_cloud(message.msg)
        except CdrError as err:
            raise _undecodable(message, err) from err

    def _wait_after_publish(self, executor: Executor, quiescence: Quiescence) -> None:
        """Wait until the graph has processed what the player published (bytes a node cannot
        decode are counted by that node as rejected input, and processed all the same)."""
        quiescence.wait(executor, timeout=self.options.stall_timeout, **self._helper_lead)
        self._record_map_frames()

    # ---- frames in the output bag (replay/frames.py) ------------------------------------------
    def _record_sensor_frames(self, recorder: RecorderNode) -> None:
        """``/tf_static``: base_link -> each sensor the detector uses, at its configured pose."""
        p = self.roles['detector'].params
        sensors = [(frame, pose) for used, frame, pose in (
            (p.use_laser_scan, p.laser_frame, p.laser_pose), (p.use_point_cloud, p.lidar_frame, p.lidar_pose),
            (p.use_camera, p.camera_frame, p.camera_pose)) if used]
        start = self.plans[0].start_ns
        recorder.record_raw('/tf_static', TF_TYPE, tf_message(sensor_transforms(start, p.base_frame, sensors)), start)

    def _record_odometry_frame(self, message: Any) -> None:
        """``/tf``: odom -> base_link of one odometry message the graph was given."""
        msg = message.msg
        if isinstance(msg, bytes):
            try:
                msg = decode_odometry(msg)
            except CdrUnsupported:   # another encapsulation: rclpy reads it
                msg = deserialize_message(msg, Odometry)
            except CdrError:         # undecodable bytes: the tracker counts them as rejected
                return
        self._recorder.record_raw('/tf', TF_TYPE, tf_message([odometry_transform(msg)]), message.t_ns)

    def _record_map_frames(self) -> None:
        """``/tf``: map -> odom each time the global frame's transform changed."""
        node = self.roles.get('global_frame') if self._recorder is not None else None
        if node is None:
            return
        p = node.params
        for stamp, pose in node.take_transforms_used():
            self._recorder.record_raw('/tf', TF_TYPE, tf_message([map_odom_transform(stamp, pose, p.map_frame,
                                                                                      p.odom_frame)]))

    def _helper_max_lag(self) -> float:
        """How far (s of bag time) the detector's helper may fall behind the player."""
        buffers = [node.params.odom_buffer_duration for role, node in self.roles.items()
                   if role in ('tracker', 'global_frame')]
        return min([HELPER_MAX_LAG] + [0.5 * duration for duration in buffers])

    def _renumber_tracks(self, bag_index: int, msg: Any) -> Any:
        """Give every (bag, track id) a new id, so tracks of different bags never collide."""
        rows = decode_completed_tracks(msg)
        if rows.size == 0:
            return msg
        new_ids = np.empty(len(rows), dtype=np.uint32)
        for i, old in enumerate(rows['track_id']):
            key = (bag_index, int(old))
            if key not in self._track_ids:
                self._track_ids[key] = len(self._track_ids) + 1
            new_ids[i] = self._track_ids[key]
        rows['track_id'] = new_ids
        return encode_completed_tracks(rows, frame_id=msg.header.frame_id or 'map', stamp=msg.header.stamp)

    def _end_of_drive(self, executor: Executor, quiescence: Quiescence) -> None:
        """The whole drive through the graph: the helper's last detections, the tracker's last
        held ones, the global frame's held ones, then the aggregator completes every live track."""
        quiescence.wait(executor, timeout=self.options.stall_timeout)
        for role in ('tracker', 'global_frame', 'aggregator'):
            _call_hook(self.roles[role], 'flush')
            quiescence.wait(executor, timeout=self.options.stall_timeout)
        self._record_map_frames()

    def _between_drives(self, executor: Executor, quiescence: Quiescence, nodes: list[PedsemNode]) -> None:
        self._end_of_drive(executor, quiescence)
        for role in ('detector', 'tracker', 'global_frame', 'aggregator'):
            _call_hook(self.roles[role], 'reset')

    def _finish(self, executor: Executor, quiescence: Quiescence, nodes: list[PedsemNode], mode: str,
                work: Path) -> dict[str, Any]:
        if mode == 'sensors':
            self._end_of_drive(executor, quiescence)
        learner, mapper = self.roles['activity_learner'], self.roles.get('semantic_mapper')
        before = getattr(mapper, 'result_count', 0)
        layers = _call_hook(learner, 'learn_now')
        if layers is None:
            raise ReplayInputError('no moving pedestrian tracks were found in the bags: nothing to map')
        deadline = time.monotonic() + self.options.stall_timeout
        while mapper is not None and getattr(mapper, 'result_count', 0) <= before:
            if time.monotonic() > deadline:
                raise ReplayStall('the semantic mapper produced no map from the final activity layers')
            executor.spin_once(timeout_sec=0.01)
        quiescence.wait(executor, timeout=self.options.stall_timeout)
        model = learner.model
        moving = getattr(model, 'moving_tracks_', None) or list(learner.tracks.values())
        if mode == 'sensors':
            self.roles['aggregator'].on_shutdown()  # every track is stored: checkpoint and close the store
        if mapper is not None:
            files = mapper.save_outputs(work, tracks=[t.xy for t in moving])
        else:
            files = {'picture': self._activity_picture(work, layers, learner, [t.xy for t in moving])}
        layers.save_npz(work / 'activity.npz')
        if mode == 'tracks':
            # The aggregator did not run: the store of the output holds the replayed tracks.
            self._write_store(work / 'tracks.sqlite3', list(learner.tracks.values()))
        return {'layers': layers, 'files': files, 'learner': learner, 'mapper': mapper}

    @staticmethod
    def _activity_picture(work: Path, layers: Any, learner: Any, tracks: list[np.ndarray]) -> Path:
        """``activity_map.png``: the mean speed where observed, with the moving tracks (no prior)."""
        from ..semantics.render import render_activity_map, write_png
        image = render_activity_map(layers.geometry, layers['speed_mean'], layers['observed'], tracks,
                                    max_speed=learner.params.display_max_speed)
        return write_png(work / 'activity_map.png', image)

    def _flush_latched(self, executor: Executor, everyone: list[PedsemNode]) -> None:
        """Wait until the recorder (and every other subscriber) has the final maps as well.

        Pacing ignores latched topics; at the end each has been published a known number of
        times (one learning pass, one mapping pass), so every count can be waited for.
        """
        everything = Quiescence(everyone)
        try:
            everything.wait(executor, timeout=min(30.0, self.options.stall_timeout))
        except ReplayStall as err:
            self.log(f'pedsem replay: warning: the output bag may miss some final maps ({err})')
        finally:
            everything.close()

    @staticmethod
    def _write_store(path: Path, tracks: list) -> None:
        from ..perception.track_store import TrackStore, store_tracks
        with TrackStore(path, synchronous='NORMAL') as store:  # in .partial: made whole by the final move
            store_tracks(store, sorted(tracks, key=lambda t: t.track_id))

    def _report(self, result: dict[str, Any], nodes: list[PedsemNode], mode: str, files: dict[str, Path | None],
                work: Path, sim_seconds: float) -> dict[str, Any]:
        from .report import build_report, write_report
        report = {'status': 'complete', 'warnings': list(self.warnings),
                  **build_report(self, result, nodes, mode, files, work, sim_seconds), **self.options.report_extra}
        if mode == 'sensors':   # how much made it through each stage
            report['perception'] = {
                'detection_messages': self.roles['detector'].processed,
                'tracked_messages': self.roles['tracker'].processed,
                'map_frame_messages': self.roles['global_frame'].published,
                'completed_tracks_stored': self.roles['aggregator'].stored,
            }
        write_report(report, work)
        return report


def _latched_topics(nodes: Iterable[PedsemNode]) -> set[str]:
    """Topics with a depth-1 transient-local publisher: latest-wins maps, excluded from pacing."""
    return {pub.topic_name for node in nodes for pub in node.publishers if latched_map(pub.qos_profile)}
