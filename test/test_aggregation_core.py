"""Tests of the track aggregation logic (pedsem_ros.perception.aggregation)."""
import numpy as np
import pytest

from pedsem_ros.perception.aggregation import AggregationError, TrackAggregator
from pedsem_ros.perception.tracking import TRACK_STATE_DTYPE, MultiTargetTracker


def _rows(*entries):
    """entries: (track_id, x, y, hits, status)"""
    out = np.zeros(len(entries), dtype=TRACK_STATE_DTYPE)
    for i, (tid, x, y, hits, status) in enumerate(entries):
        out[i]['track_id'], out[i]['x'], out[i]['y'] = tid, x, y
        out[i]['vx'], out[i]['vy'] = 1.0, 0.0
        out[i]['hits'], out[i]['status'] = hits, status
    return out


def test_collects_confirmed_rows_and_completes_on_tracker_end():
    agg = TrackAggregator(min_points=3, min_duration=0.0)
    assert agg.update(0.0, _rows((1, 0.0, 0, 1, 0))) == []            # tentative: not collected
    for k in range(1, 6):
        assert agg.update(0.1 * k, _rows((1, 0.1 * k, 0, k + 1, 1))) == []
    assert agg.update(0.6, _rows((1, 0.55, 0, 6, 1))) == []            # coasted (hits unchanged)
    done = agg.update(0.7, _rows((1, 0.6, 0, 6, 2)))
    assert len(done) == 1 and done[0].reason == 'ended' and done[0].source_id == 1
    tr = done[0].track
    np.testing.assert_allclose(tr.t, [0.1, 0.2, 0.3, 0.4, 0.5])
    np.testing.assert_allclose(tr.xy[:, 0], [0.1, 0.2, 0.3, 0.4, 0.5], atol=1e-6)
    np.testing.assert_allclose(tr.speed, 1.0)
    assert agg.open_track_ids == [] and agg.counts['coasted_rows'] == 1


def test_timeout_short_tracks_and_flush():
    agg = TrackAggregator(timeout=1.0, min_points=3, min_duration=0.15)
    for k in range(4):
        agg.update(0.1 * k, _rows((1, k, 0, k + 1, 1), (2, k, 5, k + 1, 1) if k < 2 else (3, 0, 9, k, 1)))
    # track 2 last seen at 0.1 s; track 1 and 3 go on
    assert agg.update(1.05, _rows((1, 9, 0, 9, 1))) == []
    done = agg.update(1.15, _rows((1, 9.5, 0, 10, 1)))
    # track 2 (2 points, last seen 0.1 s) times out and is too short -> discarded
    assert done == [] and agg.counts['discarded_short'] == 1
    assert agg.open_track_ids == [1, 3]
    flushed = agg.flush()
    # track 3 (2 points at 0.2, 0.3 s) is discarded too
    assert [c.source_id for c in flushed] == [1] and flushed[0].reason == 'flush'
    assert agg.counts['discarded_short'] == 2
    assert len(flushed[0].track) == 6


def test_out_of_order_messages_and_bad_fields():
    agg = TrackAggregator(min_points=1, min_duration=0.0)
    agg.update(1.0, _rows((1, 0, 0, 1, 1)))
    assert agg.update(0.5, _rows((1, 5, 0, 2, 1))) == []
    assert agg.counts['out_of_order'] == 1
    agg.update(1.0, _rows((1, 5, 0, 3, 1)))                             # same stamp: stale row
    assert agg.counts['stale_rows'] == 1
    bad = np.zeros(1, dtype=[('track_id', '<u4'), ('x', '<f4')])
    with pytest.raises(AggregationError):
        agg.update(2.0, bad)
    with pytest.raises(AggregationError):
        agg.update(float('nan'), _rows())
    nan_row = _rows((1, np.nan, 0, 4, 1))
    agg.update(2.0, nan_row)
    assert agg.counts['non_finite_rows'] == 1
    assert len(agg.flush()[0].track) == 1


def test_max_points_cuts_and_continues():
    agg = TrackAggregator(min_points=2, min_duration=0.0, max_points=4)
    done = []
    for k in range(10):
        done += agg.update(0.1 * k, _rows((7, k, 0, k + 1, 1)))
    assert [len(c.track) for c in done] == [4, 4]
    assert [c.reason for c in done] == ['max_points', 'max_points']
    rest = agg.flush()
    assert len(rest[0].track) == 2
    # no observation is lost or repeated across the cuts
    t = np.concatenate([c.track.t for c in done + rest])
    np.testing.assert_allclose(t, 0.1 * np.arange(10))


def test_split_and_capacity():
    agg = TrackAggregator(min_points=1, min_duration=0.0, max_open_tracks=2)
    agg.update(0.0, _rows((1, 0, 0, 1, 1), (2, 0, 1, 1, 1)))
    done = agg.update(0.1, _rows((3, 0, 2, 1, 1)))
    assert [c.source_id for c in done] == [1] and done[0].reason == 'capacity'
    done = agg.split([2, 99])
    assert [c.source_id for c in done] == [2]
    agg.update(0.2, _rows((2, 5, 5, 2, 1)))
    assert agg.open_track_ids == [2, 3]


def test_tracker_output_end_to_end_into_completed_tracks():
    """Real tracker rows: two walkers become two completed tracks that follow their paths."""
    rng = np.random.default_rng(2)
    trk = MultiTargetTracker()
    agg = TrackAggregator(min_points=5)
    done = []
    for k in range(60):
        t = k / 12.5
        z = []
        if k < 40:
            z.append([1.0 + 1.2 * t, 0.0])
        if k >= 10:
            z.append([5.0, 8.0 - 1.0 * t])
        z = np.array(z) + rng.normal(0, 0.05, (len(z), 2))
        done += agg.update(t, trk.step(t, z))
    done += agg.flush()
    assert len(done) == 2
    first = done[0].track
    np.testing.assert_allclose(first.xy[:, 0], 1.0 + 1.2 * first.t, atol=0.15)
    assert np.median(first.speed) == pytest.approx(1.2, abs=0.1)
    assert done[0].reason == 'ended'
