"""aggregator_node: completed pedestrian tracks in ``map``, made durable, then published.

Subscribes ``pedestrians/tracked_map``; publishes ``pedestrians/completed_tracks`` (TRACKS QoS:
reliable, transient local). Each completed track is committed to the SQLite store
(:class:`pedsem_ros.perception.track_store.TrackStore`, WAL) *before* it is published, one
message per track with the store's durable id. If the store cannot be written, the track is kept
in memory and retried every ``retry_period`` seconds; it is published only once stored.

Late joiners: with ``republish_on_start`` the whole store is published once at start, in
messages of ``republish_batch_size`` tracks; with ``republish_on_new_subscriber`` it is published
again whenever the number of subscribers grows. Consumers deduplicate by ``track_id``.

Tracks in progress are not durable: a crash loses them (only completed tracks are). On a
graceful shutdown (``flush_on_shutdown``) they are completed, stored and published.
"""
from __future__ import annotations

import os
import sqlite3
import time
from pathlib import Path
from typing import Any

from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import PointCloud2

from pedsem_ros import topics
from pedsem_ros.conversions.encoding import EncodingError, decode_tracks, encode_completed_tracks
from pedsem_ros.conversions.time import same_frame, time_msg_to_sec
from pedsem_ros.core.tracks import Track, tracks_to_points
from pedsem_ros.nodes.base import Param, PedsemNode, run_node
from pedsem_ros.nodes.qos import STREAM_QOS, TRACKS_QOS
from pedsem_ros.perception.aggregation import AggregationError, CompletedTrack, TrackAggregator
from pedsem_ros.perception.track_store import SYNCHRONOUS_MODES, StoreError, TrackStore

__all__ = ['AggregatorNode', 'default_store_path', 'main']

CORE_KEYS = ('timeout', 'min_points', 'min_duration', 'max_points', 'keep_coasted', 'max_open_tracks')
_MIRRORED = {
    'out_of_order': 'tracked message older than the previous one, skipped',
    'stale_rows': 'row not newer than the track\'s last observation, skipped',
    'non_finite_rows': 'row with non-finite position or velocity, skipped',
}


def default_store_path() -> Path:
    """``$ROS_HOME/pedsem_ros/completed_tracks.sqlite`` (``ROS_HOME`` defaults to ``~/.ros``)."""
    ros_home = os.environ.get('ROS_HOME') or os.path.join(os.path.expanduser('~'), '.ros')
    return Path(ros_home) / 'pedsem_ros' / 'completed_tracks.sqlite'


def _synchronous(value: Any) -> str | None:
    return None if str(value).upper() in SYNCHRONOUS_MODES else f'{value!r} is not one of {SYNCHRONOUS_MODES}'


class AggregatorNode(PedsemNode):
    """Track aggregation with a durable store (see the module docstring)."""

    NODE_NAME = 'aggregator_node'
    CONFIG_NAME = 'aggregator'
    PARAMETERS = (
        Param('map_frame', 'map', 'frame of the input and of the completed tracks', read_only=True),
        Param('store_path', '', 'SQLite file of completed tracks; empty: '
              '$ROS_HOME/pedsem_ros/completed_tracks.sqlite', read_only=True),
        Param('store_synchronous', 'FULL', 'SQLite synchronous mode: FULL (survives power loss) or NORMAL '
              '(survives a crashed process)', validator=_synchronous, read_only=True),
        Param('timeout', 2.0, 'a track unseen for this long (message time) is completed, s', min=0.05, max=600.0),
        Param('min_points', 5, 'completed tracks with fewer observations are discarded', min=1, max=100000),
        Param('min_duration', 0.5, 'completed tracks shorter than this are discarded, s', min=0.0, max=3600.0),
        Param('max_points', 10000, 'a track with this many observations is completed and continues anew',
              min=2, max=10000000),
        Param('keep_coasted', False, 'also collect rows without a new detection (predictions)'),
        Param('max_open_tracks', 1000, 'tracks collected at once at most', min=1, max=1000000),
        Param('republish_on_start', True, 'publish every stored track once at start (late joiners)'),
        Param('republish_on_new_subscriber', True, 'publish every stored track again when a subscriber joins'),
        Param('republish_batch_size', 20, 'tracks per message when republishing the store', min=1, max=10000),
        Param('republish_period', 0.05, 'seconds between two republished batches (wall time)', min=0.001, max=10.0),
        Param('idle_flush_time', 5.0, 'with no input for this long (wall time) every open track is completed, s '
              '(0: never; replay sets 0 and completes the tracks at the end of each drive)', min=0.0, max=3600.0),
        Param('flush_on_shutdown', True, 'complete, store and publish the open tracks on a graceful shutdown'),
        Param('retry_period', 1.0, 'seconds between retries of a failed store write', min=0.01, max=600.0),
    )

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(self.NODE_NAME, **kwargs)
        self.core = TrackAggregator(**{k: getattr(self.params, k) for k in CORE_KEYS})
        path = Path(self.params.store_path) if self.params.store_path else default_store_path()
        self.store = TrackStore(path, synchronous=self.params.store_synchronous)
        self.get_logger().info(f'track store {path} holds {len(self.store)} completed tracks')
        self.stored = 0
        self.published_tracks = 0
        self._retry: list[CompletedTrack] = []
        self._last_retry = 0.0
        self._last_input_wall = time.monotonic()
        self._reported: dict[str, int] = {}
        self._republish_after: int | None = 0 if self.params.republish_on_start else None
        self._republish_again = False
        self._subscribers = 0
        self.pub = self.create_publisher(PointCloud2, topics.COMPLETED_TRACKS, TRACKS_QOS)
        self.create_subscription(PointCloud2, topics.TRACKED_MAP, self._on_tracks, STREAM_QOS, view=True)
        self._timer = self.create_timer(self.params.republish_period, self._on_timer,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))

    def on_parameters_changed(self, names: list[str]) -> None:
        for name in names:
            if name in CORE_KEYS:
                setattr(self.core, name, getattr(self.params, name))

    # ------------------------------------------------------------------ input
    def _on_tracks(self, msg: PointCloud2) -> None:
        self._last_input_wall = time.monotonic()
        if self.store is None:          # shut down
            return
        if not same_frame(msg.header.frame_id, self.params.map_frame):
            self.count_error('wrong_frame', f'tracked pedestrians in {msg.header.frame_id!r}, expected '
                                            f'{self.params.map_frame!r}')
            return
        try:
            rows = decode_tracks(msg)
            done = self.core.update(time_msg_to_sec(msg.header.stamp), rows)
        except (EncodingError, AggregationError) as err:
            self.count_error('bad_encoding', str(err))
            return
        self._mirror_counts()
        self._complete(done)

    def _mirror_counts(self) -> None:
        for key, text in _MIRRORED.items():
            new = self.core.counts[key] - self._reported.get(key, 0)
            if new > 0:
                self._reported[key] = self.core.counts[key]
                for _ in range(new):
                    self.count_error(key, text)

    # ------------------------------------------------------------------ store, then publish
    def _complete(self, done: list[CompletedTrack]) -> None:
        for completed in done:
            try:
                durable_id, inserted = self.store.add(completed.track, source_id=completed.source_id)
            except (sqlite3.Error, StoreError) as err:
                self.count_error('store_error', f'cannot store track {completed.source_id} (kept for retry): {err}')
                self._retry.append(completed)
                continue
            except ValueError as err:
                self.count_error('bad_track', f'track {completed.source_id} not stored: {err}')
                continue
            self.stored += int(inserted)
            track = completed.track
            self._publish([Track(durable_id, track.t, track.xy, track.v)])

    def _publish(self, tracks: list[Track]) -> None:
        if not self.context.ok():
            return
        msg = encode_completed_tracks(tracks_to_points(tracks), frame_id=self.params.map_frame,
                                      stamp=self.get_clock().now().to_msg())
        self.pub.publish(msg)
        self.published_tracks += len(tracks)

    # ------------------------------------------------------------------ timer: republish, idle, retry
    def _on_timer(self) -> None:
        if self.store is None:          # shut down
            return
        now = time.monotonic()
        if self._retry and now - self._last_retry >= self.params.retry_period:
            self._last_retry = now
            pending, self._retry = self._retry, []
            self._complete(pending)
        idle = self.params.idle_flush_time
        if idle > 0.0 and self.core.open_track_ids and now - self._last_input_wall >= idle:
            self._complete(self.core.flush())
        count = self.pub.get_subscription_count()
        if count > self._subscribers and self.params.republish_on_new_subscriber:
            if self._republish_after is None:
                self._republish_after = 0
            else:
                self._republish_again = True
        self._subscribers = count
        if self._republish_after is not None:
            self._republish_batch()

    def _republish_batch(self) -> None:
        batch = next(self.store.iter_batches(self.params.republish_batch_size, after_id=self._republish_after), None)
        if batch is None:
            self._republish_after = 0 if self._republish_again else None
            self._republish_again = False
            return
        self._publish(batch)
        self._republish_after = batch[-1].track_id

    @property
    def republishing(self) -> bool:
        """True while the store is being republished."""
        return self._republish_after is not None

    def flush(self) -> None:
        """Complete, store and publish every open track now (end of a drive or of a replay)."""
        if self.store is not None:
            self._complete(self.core.flush())

    def reset(self) -> None:
        """Forget the open tracks and stamps without storing (after :meth:`flush`, between drives)."""
        self.core = TrackAggregator(**{k: getattr(self.params, k) for k in CORE_KEYS})
        self._reported = {}

    # ------------------------------------------------------------------ life cycle
    def on_shutdown(self) -> None:
        """Complete and store the open tracks (if configured), retry failed writes, close the store."""
        if getattr(self, 'store', None) is None:
            return
        stored = self.stored
        if self.params.flush_on_shutdown:
            self._complete(self.core.flush())
        if self._retry:
            pending, self._retry = self._retry, []
            self._complete(pending)
        if self._retry:
            self.get_logger().error(f'{len(self._retry)} completed tracks could not be stored')
        total = len(self.store)
        self.store.close()
        self.store = None
        self.get_logger().info(f'shutdown: {self.stored - stored} open tracks completed and stored; '
                               f'the store holds {total} tracks and is closed')

    def destroy_node(self) -> None:
        if getattr(self, 'store', None) is not None:
            self.store.close()
            self.store = None
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Console entry point ``aggregator_node``."""
    return run_node(AggregatorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
