"""Tests of the odom -> map transform logic (pedsem_ros.perception.global_frame)."""
import math

import numpy as np
import pytest

from pedsem_ros.core.geometry import Pose2D
from pedsem_ros.perception.aggregation import TrackAggregator
from pedsem_ros.perception.global_frame import (
    GlobalFrameError,
    GlobalFrameTransformer,
    map_from_odom,
    transform_track_rows,
)
from pedsem_ros.perception.tracking import TRACK_STATE_DTYPE


def _rows(entries):
    """entries: (track_id, x, y, vx, vy, hits, status) in odom"""
    out = np.zeros(len(entries), dtype=TRACK_STATE_DTYPE)
    for i, (tid, x, y, vx, vy, hits, status) in enumerate(entries):
        out[i]['track_id'], out[i]['x'], out[i]['y'], out[i]['vx'], out[i]['vy'] = tid, x, y, vx, vy
        out[i]['hits'], out[i]['status'] = hits, status
        out[i]['cov_xx'], out[i]['cov_yy'] = 0.04, 0.01
        out[i]['cov_vxvx'], out[i]['cov_vxvy'], out[i]['cov_vyvy'] = 0.3, 0.05, 0.1
    return out


def test_transform_rows_known_answer_and_covariance_rotation():
    rows = _rows([(1, 1.0, 0.0, 1.0, 0.0, 3, 1), (2, 0.0, 2.0, 0.0, -1.0, 3, 1)])
    T = Pose2D(10.0, 5.0, math.pi / 2)
    out = transform_track_rows(rows, T)
    np.testing.assert_allclose(np.column_stack([out['x'], out['y']]), [[10, 6], [8, 5]], atol=1e-6)
    np.testing.assert_allclose(np.column_stack([out['vx'], out['vy']]), [[0, 1], [1, 0]], atol=1e-6)
    # position covariance diag(0.04, 0.01) rotated by 90 degrees -> diag(0.01, 0.04)
    assert out['cov_xx'][0] == pytest.approx(0.01) and out['cov_yy'][0] == pytest.approx(0.04)
    # general angle against R C R^T
    T = Pose2D(0.0, 0.0, 0.7)
    out = transform_track_rows(rows, T)
    R = T.rotation()
    C = np.array([[0.3, 0.05], [0.05, 0.1]])
    ref = R @ C @ R.T
    np.testing.assert_allclose([out['cov_vxvx'][0], out['cov_vxvy'][0], out['cov_vyvy'][0]],
                               [ref[0, 0], ref[0, 1], ref[1, 1]], rtol=1e-6)
    back = transform_track_rows(out, T.inverse())
    for name in ('x', 'y', 'vx', 'vy', 'cov_xx', 'cov_xy', 'cov_yy', 'cov_vxvy'):
        np.testing.assert_allclose(back[name], rows[name], atol=1e-6)
    assert (back['track_id'] == rows['track_id']).all() and (back['hits'] == 3).all()


def test_map_from_odom_composition():
    odom = Pose2D(3.0, -1.0, 0.4)
    loc = Pose2D(100.0, 50.0, -2.0)
    T = map_from_odom(loc, odom)
    composed = T @ odom
    assert (composed.x, composed.y) == pytest.approx((loc.x, loc.y))
    assert composed.yaw == pytest.approx(loc.yaw)


class _World:
    """Vehicle on a circle in map; odometry drifts (T_map_odom slowly changes); one walker."""

    def __init__(self, drift=(0.02, -0.01, 0.002)):
        self.drift = drift

    def vehicle_map(self, t):
        return Pose2D(20.0 * math.cos(0.1 * t), 20.0 * math.sin(0.1 * t), 0.1 * t + math.pi / 2)

    def true_map_from_odom(self, t):
        return Pose2D(5.0 + self.drift[0] * t, -3.0 + self.drift[1] * t, 0.3 + self.drift[2] * t)

    def odom_pose(self, t):
        return self.true_map_from_odom(t).inverse() @ self.vehicle_map(t)

    @staticmethod
    def walker_map(t):
        return np.array([2.0 + 1.2 * t, -4.0 + 0.3 * t])

    def walker_odom(self, t):
        return self.true_map_from_odom(t).inverse().apply(self.walker_map(t)[None, :])[0]


def _feed(gf, world, t_end, loc_rate=5.0, loc_latency=0.12, loc_gap=None, jump_at=None, jump=(0.0, 0.0),
          track_id=7, jump_until=float('inf'), track_latency=0.03):
    """Interleave 50 Hz odometry, 12.5 Hz tracked messages and delayed localisation, by arrival time."""
    events = []
    for t in np.arange(0.0, t_end, 0.02):
        events.append((t, 0, 'odom', t))
    for k, t in enumerate(np.arange(0.0, t_end, 0.08)):
        events.append((t + track_latency, 1, 'track', t, k))
    for t in np.arange(0.0, t_end, 1.0 / loc_rate):
        if loc_gap is not None and loc_gap[0] <= t < loc_gap[1]:
            continue
        events.append((t + loc_latency, 2, 'loc', t))
    events.sort(key=lambda e: (e[0], e[1]))
    released = []
    for ev in events:
        kind, t = ev[2], ev[3]
        if kind == 'odom':
            gf.add_odometry(t, world.odom_pose(t))
        elif kind == 'loc':
            p = world.vehicle_map(t)
            if jump_at is not None and jump_at <= t < jump_until:
                p = Pose2D(p.x + jump[0], p.y + jump[1], p.yaw)
            gf.add_localisation(t, p)
        else:
            xy = world.walker_odom(t)
            gf.add_tracks(t, _rows([(track_id, xy[0], xy[1], 1.2, 0.3, ev[4] + 3, 1)]))
        released += gf.process()
    return released


def test_positions_in_map_match_ground_truth_with_drifting_odometry():
    world = _World()
    gf = GlobalFrameTransformer()
    released = _feed(gf, world, 10.0)
    data = [r for r in released if r.kind == 'data']
    assert len(data) >= 120 and gf.counts['jumps'] == 0
    err = [np.hypot(r.rows['x'][0] - world.walker_map(r.stamp)[0], r.rows['y'][0] - world.walker_map(r.stamp)[1])
           for r in data]
    assert max(err) < 0.02                        # drift over one localisation period
    stamps = [r.stamp for r in data]
    assert stamps == sorted(stamps)
    # velocity rotated into map: true map velocity of the walker is (1.2, 0.3) in map, odom frame is
    # rotated by the map->odom yaw, so the rotated odom velocity must not equal the input any more
    # unless the yaw is zero; check against the true rotation instead
    r = data[-1]
    yaw = world.true_map_from_odom(r.stamp).yaw
    v = Pose2D(0, 0, yaw).rotate(np.array([[1.2, 0.3]]))[0]
    assert r.rows['vx'][0] == pytest.approx(v[0], abs=0.01) and r.rows['vy'][0] == pytest.approx(v[1], abs=0.01)
    # every message is held until a fix at or after its stamp arrived: fix age <= 0 never negative
    assert all(0.0 <= r.fix_age < 0.2 + 1e-9 for r in data)


def test_message_is_held_until_a_later_fix_then_released():
    world = _World()
    gf = GlobalFrameTransformer(max_hold_time=1.0)
    for t in np.arange(0.0, 0.5, 0.02):
        gf.add_odometry(t, world.odom_pose(t))
    gf.add_localisation(0.0, world.vehicle_map(0.0))
    gf.add_tracks(0.3, _rows([(1, 0, 0, 0, 0, 3, 1)]))
    assert gf.process() == [] and gf.pending == 1
    gf.add_localisation(0.4, world.vehicle_map(0.4))
    out = gf.process()
    assert len(out) == 1 and out[0].fix_age == pytest.approx(0.3) and gf.pending == 0


def test_missing_localisation_drops_after_bounded_hold():
    world = _World()
    gf = GlobalFrameTransformer(max_hold_time=0.5)
    released = []
    for k, t in enumerate(np.arange(0.0, 3.0, 0.02)):
        gf.add_odometry(t, world.odom_pose(t))
        if k % 4 == 0:
            gf.add_tracks(t, _rows([(1, 0, 0, 0, 0, k, 1)]))
        released += gf.process()
        assert gf.pending <= 0.5 / 0.08 + 1        # bounded hold
    assert released == []
    assert gf.counts['dropped_no_localisation'] == 38 - gf.pending


def test_localisation_dropout_dead_reckoned_then_stale():
    world = _World()
    gf = GlobalFrameTransformer(max_hold_time=0.5, max_localisation_age=1.0)
    released = _feed(gf, world, 8.0, loc_gap=(2.0, 5.0))
    data = [r for r in released if r.kind == 'data']
    assert gf.counts['released_dead_reckoned'] > 5
    assert gf.counts['dropped_stale_localisation'] > 10
    # nothing older than max_localisation_age was used
    assert max(r.fix_age for r in data) <= 1.0 + 1e-9
    # dead-reckoned positions are still close (odometry drift only)
    err = [np.hypot(*(np.array([r.rows['x'][0], r.rows['y'][0]]) - world.walker_map(r.stamp))) for r in data]
    assert max(err) < 0.1


def test_localisation_jump_splits_the_track_instead_of_a_streak():
    world = _World()
    gf = GlobalFrameTransformer(jump_distance=1.0, jump_confirm_time=1.0)
    released = _feed(gf, world, 10.0, jump_at=5.0, jump=(6.0, -4.0))
    assert gf.counts['jumps'] == 1 and gf.epoch == 1 and gf.counts['jumps_rejected'] == 0
    kinds = [r.kind for r in released]
    assert kinds.count('split') == 1
    i = kinds.index('split')
    split = released[i]
    assert len(split.rows) == 1 and split.rows['status'][0] == 2 and split.rows['track_id'][0] == 7
    assert released[i + 1].kind == 'data' and released[i + 1].epoch == 1 and released[i - 1].epoch == 0
    # the jump is accepted once its fixes agreed for 1 s; until then the old fix + odometry is used
    assert 5.0 <= released[i + 1].stamp <= 6.2
    before = [r for r in released[:i] if r.stamp >= 5.0]
    assert before and all(r.fix_age > 0.0 for r in before)
    # through the aggregator: two completed tracks, neither with a jump inside
    agg = TrackAggregator(min_points=3)
    done = []
    for r in released:
        done += agg.update(r.stamp, r.rows)
    done += agg.flush()
    assert len(done) == 2 and done[0].reason == 'ended'
    for c in done:
        steps = np.hypot(*np.diff(c.track.xy, axis=0).T)
        assert steps.max() < 0.3
    # a transformer that never splits would put a 7 m step into one track
    assert np.hypot(*(done[1].track.xy[0] - done[0].track.xy[-1])) > 5.0


def test_transient_localisation_jump_is_rejected_without_a_split():
    world = _World()
    gf = GlobalFrameTransformer(jump_distance=1.0, jump_confirm_time=1.0)
    released = _feed(gf, world, 8.0, jump_at=4.0, jump=(2.0, 1.0), jump_until=4.7)
    assert gf.counts['jumps'] == 0 and gf.counts['jumps_rejected'] == 1 and gf.epoch == 0
    data = [r for r in released if r.kind == 'data']
    assert [r.kind for r in released].count('split') == 0
    err = [np.hypot(*(np.array([r.rows['x'][0], r.rows['y'][0]]) - world.walker_map(r.stamp))) for r in data]
    assert len(data) > 90 and max(err) < 0.05          # the jumped fixes were never used
    # with jump_confirm_time 0 the same input splits twice (jump, then snap back)
    gf0 = GlobalFrameTransformer(jump_distance=1.0, jump_confirm_time=0.0)
    released0 = _feed(gf0, world, 8.0, jump_at=4.0, jump=(2.0, 1.0), jump_until=4.7)
    assert gf0.counts['jumps'] == 2 and [r.kind for r in released0].count('split') == 2


def test_odometry_lagging_behind_localisation():
    world = _World()
    gf = GlobalFrameTransformer()
    for t in np.arange(0.0, 1.0, 0.02):
        gf.add_odometry(t, world.odom_pose(t))
    gf.add_localisation(1.5, world.vehicle_map(1.5))       # odometry has not got there yet
    gf.add_tracks(1.4, _rows([(1, 0, 0, 0, 0, 3, 1)]))
    assert gf.process() == [] and gf.latest_fix is None
    for t in np.arange(1.0, 1.6, 0.02):
        gf.add_odometry(t, world.odom_pose(t))
    out = gf.process()
    assert gf.latest_fix is not None and gf.latest_fix.stamp == 1.5
    # the only fix is after the message: nothing at or before 1.4 -> held, then dropped
    assert out == []
    for t in np.arange(1.6, 2.6, 0.02):
        gf.add_odometry(t, world.odom_pose(t))
    assert gf.process() == [] and gf.counts['dropped_no_localisation'] == 1


def test_bad_input_is_rejected_with_reasons():
    world = _World()
    gf = GlobalFrameTransformer(max_pending=3)
    gf.add_odometry(0.0, world.odom_pose(0.0))
    with pytest.raises(GlobalFrameError) as err:
        gf.add_odometry(0.0, world.odom_pose(0.0))
    assert err.value.reason == 'odometry_out_of_order'
    with pytest.raises(GlobalFrameError) as err:
        gf.add_odometry(0.1, Pose2D(float('nan'), 0.0, 0.0))
    assert err.value.reason == 'non_finite'
    gf.add_localisation(1.0, world.vehicle_map(1.0))
    with pytest.raises(GlobalFrameError) as err:
        gf.add_localisation(0.5, world.vehicle_map(0.5))
    assert err.value.reason == 'localisation_out_of_order'
    gf.add_tracks(2.0, _rows([]))
    with pytest.raises(GlobalFrameError) as err:
        gf.add_tracks(1.0, _rows([]))
    assert err.value.reason == 'out_of_order'
    with pytest.raises(GlobalFrameError):
        gf.add_tracks(float('inf'), _rows([]))
    for t in (2.1, 2.2, 2.3):
        gf.add_tracks(t, _rows([]))
    assert gf.pending == 3 and gf.counts['dropped_queue_full'] == 1
    with pytest.raises(ValueError):
        GlobalFrameTransformer(max_hold_time=0.0)


@pytest.mark.parametrize('scenario', [dict(loc_gap=(2.0, 5.0)), dict(jump_at=3.0, jump=(2.0, 0.0)),
                                      dict(jump_at=3.0, jump=(2.0, 0.0), jump_until=3.5)],
                         ids=['dropout', 'jump', 'transient_jump'])
def test_how_late_tracked_messages_arrive_does_not_change_what_is_released(scenario):
    """The hold is counted from each message's stamp: a tracker that publishes later (a detector in
    a helper process, a batched replay) gives the same map-frame messages, splits and drops."""
    world = _World()
    results = []
    for latency in (0.03, 0.4):
        gf = GlobalFrameTransformer(max_hold_time=0.5, max_localisation_age=1.0, jump_confirm_time=1.0)
        released = _feed(gf, world, 8.0, track_latency=latency, **scenario)
        results.append(([(r.stamp, r.kind, r.epoch, r.fix_age, r.rows.tobytes()) for r in released],
                        dict(gf.counts)))
    assert results[0] == results[1]
    assert len(results[0][0]) > 50
