"""What a bag holds, seen by the replay: which topics feed the graph, with which types, in which mode.

Bag topic names are matched after remapping (``--remap bag_topic:=graph_topic``), and with or
without a leading slash. As with ``ros2 bag play --remap``, a rule renames a bag's topic and
nothing else (rcl never sees it: the graph's own topics keep their names), and a rule whose
source topic is in no bag is an error. A topic the graph consumes must carry the type the graph expects.
A mismatch, or a type nobody can decode, is a :class:`ReplayInputError`, never a traceback.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from pathlib import Path

import yaml

from .. import topics
from ..bag import BagError, BagReader, message_class

__all__ = ['ReplayInputError', 'SENSOR_INPUTS', 'TRACK_INPUTS', 'GROUND_TRUTH_INPUTS', 'BagPlan', 'plan_bags',
           'parse_remaps', 'find_dataset_files']


class ReplayInputError(RuntimeError):
    """The bags or files given to ``pedsem replay`` cannot be used (the message says why)."""


#: graph topic -> expected type, for the full sensor chain.
SENSOR_INPUTS: dict[str, str] = {
    topics.SCAN: 'sensor_msgs/msg/LaserScan',
    topics.LIDAR_POINTS: 'sensor_msgs/msg/PointCloud2',
    topics.CAMERA_IMAGE: 'sensor_msgs/msg/Image',
    topics.CAMERA_IMAGE_COMPRESSED: 'sensor_msgs/msg/CompressedImage',
    topics.CAMERA_INFO: 'sensor_msgs/msg/CameraInfo',
    topics.ODOM: 'nav_msgs/msg/Odometry',
    topics.LOCALIZATION_POSE: 'geometry_msgs/msg/PoseWithCovarianceStamped',
}
#: graph topic -> expected type, for bags of completed tracks (learner and mapper only).
TRACK_INPUTS: dict[str, str] = {topics.COMPLETED_TRACKS: 'sensor_msgs/msg/PointCloud2'}
#: ground truth read by the session itself (not published into the graph).
GROUND_TRUTH_INPUTS: dict[str, str] = {
    topics.GT_PEDESTRIANS: 'sensor_msgs/msg/PointCloud2',
    topics.GT_PEDESTRIANS_BASE: 'sensor_msgs/msg/PointCloud2',
    topics.GT_VEHICLE: 'nav_msgs/msg/Odometry',
}


def _normal(topic: str) -> str:
    return topic.lstrip('/')


def parse_remaps(pairs: Iterable[str] = (), remap_file: str | Path | None = None) -> dict[str, str]:
    """``['from:=to', ...]`` plus an optional YAML file ``{from: to}`` -> normalised mapping."""
    mapping: dict[str, str] = {}
    if remap_file is not None:
        try:
            data = yaml.safe_load(Path(remap_file).read_text()) or {}
        except (OSError, yaml.YAMLError) as err:
            raise ReplayInputError(f'cannot read remap file {remap_file}: {err}') from err
        if not isinstance(data, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in data.items()):
            raise ReplayInputError(f'{remap_file}: expected a mapping of bag topic to graph topic')
        mapping.update({_normal(k): _normal(v) for k, v in data.items()})
    for pair in pairs:
        if ':=' not in pair:
            raise ReplayInputError(f'bad remap {pair!r}: expected from:=to')
        source, target = pair.split(':=', 1)
        if not source or not target:
            raise ReplayInputError(f'bad remap {pair!r}: expected from:=to')
        mapping[_normal(source)] = _normal(target)
    return mapping


@dataclasses.dataclass
class BagPlan:
    """One bag, inspected: what will be played into the graph and what is ground truth."""

    path: Path
    mode: str                               # 'sensors' or 'tracks'
    play: dict[str, str]                    # bag topic -> graph topic
    types: dict[str, str]                   # graph topic -> msgtype
    ground_truth: dict[str, str]            # bag topic -> ground-truth topic name
    ignored: dict[str, str]                 # bag topic -> why it is not used
    message_count: int
    start_ns: int
    end_ns: int

    @property
    def duration_s(self) -> float:
        return max(0.0, (self.end_ns - self.start_ns) * 1e-9)


def _inspect(path: Path, remap: Mapping[str, str], mode: str) -> BagPlan:
    try:
        with BagReader(path) as reader:
            bag_topics = reader.topics()
            start, end = reader.start_ns, reader.end_ns
    except BagError as err:
        raise ReplayInputError(str(err)) from err
    graph_name = {t: remap.get(_normal(t), _normal(t)) for t in bag_topics}
    present = set(graph_name.values())
    if mode == 'auto':
        if present & {topics.SCAN, topics.LIDAR_POINTS}:
            mode = 'sensors'
        elif topics.COMPLETED_TRACKS in present:
            mode = 'tracks'
        else:
            raise ReplayInputError(
                f'{path}: no LIDAR ({topics.SCAN}, {topics.LIDAR_POINTS}) and no completed tracks '
                f'({topics.COMPLETED_TRACKS}) in the bag; its topics are {sorted(bag_topics)}. '
                'Use --remap bag_topic:=graph_topic if your topics have other names.')
    wanted = SENSOR_INPUTS if mode == 'sensors' else TRACK_INPUTS
    play, types, ground_truth, ignored = {}, {}, {}, {}
    count = 0
    for bag_topic, (msgtype, n) in sorted(bag_topics.items()):
        target = graph_name[bag_topic]
        if target in wanted:
            if message_class(msgtype) is None:
                raise ReplayInputError(f'{path}: topic {bag_topic!r} has the unknown message type {msgtype} '
                                       f'(no such message definition is installed); the graph expects '
                                       f'{wanted[target]} on {target!r}')
            if msgtype != wanted[target]:
                raise ReplayInputError(f'{path}: topic {bag_topic!r} has type {msgtype}, but the graph expects '
                                       f'{wanted[target]} on {target!r}')
            if target in types:
                raise ReplayInputError(f'{path}: two bag topics map onto {target!r}')
            play[bag_topic] = target
            types[target] = msgtype
            count += n
        elif target in GROUND_TRUTH_INPUTS and msgtype == GROUND_TRUTH_INPUTS[target]:
            ground_truth[bag_topic] = target
        else:
            ignored[bag_topic] = 'not an input of the graph'
    if mode == 'sensors' and topics.ODOM not in types:
        raise ReplayInputError(f'{path}: the sensor chain needs odometry on {topics.ODOM!r} (nav_msgs/msg/Odometry)')
    if not play:
        raise ReplayInputError(f'{path}: nothing to replay')
    return BagPlan(path, mode, play, types, ground_truth, ignored, count, start, end)


def plan_bags(paths: Iterable[str | Path], remap: Mapping[str, str] | None = None, mode: str = 'auto') -> list[BagPlan]:
    """Inspect every bag; all must be of the same mode."""
    if mode not in ('auto', 'sensors', 'tracks'):
        raise ReplayInputError(f"mode must be auto, sensors or tracks, not {mode!r}")
    plans = [_inspect(Path(p), remap or {}, mode) for p in paths]
    if not plans:
        raise ReplayInputError('no bag given')
    in_bags = {_normal(t) for plan in plans for t in (*plan.play, *plan.ground_truth, *plan.ignored)}
    unknown = sorted(source for source in (remap or {}) if source not in in_bags)
    if unknown:   # as ros2 bag play --remap: a rule renames bag topics only, so it must name one
        raise ReplayInputError(f'--remap of {", ".join(repr(t) for t in unknown)}: no such topic in the bags '
                               f'(they have {sorted(in_bags)})')
    modes = {p.mode for p in plans}
    if len(modes) > 1:
        raise ReplayInputError('all bags must be of one kind (sensor bags or completed-track bags); got '
                               + ', '.join(f'{p.path}: {p.mode}' for p in plans))
    return plans


def find_dataset_files(bag: Path) -> dict[str, Path]:
    """Files the simulator puts beside a bag (docs/interfaces.md, "Simulator dataset layout")."""
    bag = Path(bag)
    root = bag.parent if bag.is_dir() or bag.suffix else bag.parent
    out = {}
    for key, rel in (('road_map', 'prior/road_map.yaml'), ('road_links', 'prior/road_links.yaml'),
                     ('ground_truth', 'ground_truth')):
        candidate = root / rel
        if candidate.exists():
            out[key] = candidate
    return out
