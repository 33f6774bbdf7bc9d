"""Tests of the pure tracker (pedsem_ros.perception.tracking): Kalman filter, GNN, track management."""
import math

import numpy as np
import pytest

from pedsem_ros.evaluation.tracking_data import synthetic_scenario
from pedsem_ros.evaluation.tracking_metrics import evaluate_mot, frames_from_states
from pedsem_ros.perception.tracking import (
    STATUS_CONFIRMED,
    STATUS_ENDED,
    STATUS_TENTATIVE,
    MultiTargetTracker,
    OutOfOrderError,
    TrackingError,
    base_to_odom,
)


def _reference_kf(zs, ts, meas_std, q, v0_std):
    """Textbook constant-velocity Kalman filter with explicit inverses (reference only)."""
    x = np.array([zs[0][0], zs[0][1], 0.0, 0.0])
    P = np.diag([meas_std ** 2] * 2 + [v0_std ** 2] * 2)
    H = np.hstack([np.eye(2), np.zeros((2, 2))])
    R = meas_std ** 2 * np.eye(2)
    for z, t_prev, t in zip(zs[1:], ts[:-1], ts[1:]):
        dt = t - t_prev
        F = np.eye(4)
        F[0, 2] = F[1, 3] = dt
        G = np.array([[dt ** 3 / 3, dt ** 2 / 2], [dt ** 2 / 2, dt]])
        Q = q * np.kron(G, np.eye(2))
        x = F @ x
        P = F @ P @ F.T + Q
        S = H @ P @ H.T + R
        K = P @ H.T @ np.linalg.inv(S)
        x = x + K @ (z - H @ x)
        P = (np.eye(4) - K @ H) @ P
    return x, P


def test_kalman_filter_matches_textbook_reference():
    rng = np.random.default_rng(0)
    ts = np.cumsum(rng.uniform(0.05, 0.15, 15))
    zs = np.column_stack([1.2 * ts, -0.4 * ts]) + rng.normal(0, 0.05, (15, 2))
    trk = MultiTargetTracker(measurement_std=0.1, measurement_std_per_metre=0.0, acceleration_noise=0.7,
                             initial_velocity_std=1.5, max_association_distance=5.0, gate_probability=0.9999)
    for t, z in zip(ts, zs):
        out = trk.step(t, z[None, :])
    assert trk.n_tracks == 1 and trk.stats.births == 1
    ids, x, P = trk.track_covariances()
    x_ref, P_ref = _reference_kf(zs, ts, 0.1, 0.7, 1.5)
    np.testing.assert_allclose(x[0], x_ref, atol=1e-9)
    np.testing.assert_allclose(P[0], P_ref, atol=1e-9)
    row = out[out['track_id'] == ids[0]][0]
    assert row['status'] == STATUS_CONFIRMED and row['hits'] == 15
    assert row['cov_vxvx'] == pytest.approx(P_ref[2, 2], rel=1e-5)
    assert row['age'] == pytest.approx(ts[-1] - ts[0], rel=1e-6)


def test_base_to_odom_rotates_then_translates():
    out = base_to_odom(np.array([[1.0, 0.0], [0.0, 2.0]]), 10.0, -1.0, math.pi / 2)
    np.testing.assert_allclose(out, [[10.0, 0.0], [8.0, -1.0]], atol=1e-12)


def test_ego_motion_is_compensated_velocity_in_odom():
    """A walker seen from a turning, accelerating vehicle: the track's velocity is the walker's."""
    rate, n = 12.5, 120
    t = np.arange(n) / rate
    walker = np.column_stack([5.0 + 1.1 * t, 3.0 - 0.6 * t])
    veh = np.column_stack([0.5 * t ** 2, 0.2 * t, 0.3 * t])           # x, y, yaw of base_link in odom
    trk = MultiTargetTracker()
    for k in range(n):
        c, s = math.cos(veh[k, 2]), math.sin(veh[k, 2])
        rel = walker[k] - veh[k, :2]
        base = np.array([[c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1]]])
        out = trk.step(t[k], base_to_odom(base, *veh[k]))
    row = out[0]
    assert len(out) == 1 and row['status'] == STATUS_CONFIRMED
    assert row['vx'] == pytest.approx(1.1, abs=0.02) and row['vy'] == pytest.approx(-0.6, abs=0.02)
    assert row['x'] == pytest.approx(walker[-1, 0], abs=0.02)


def test_birth_confirmation_and_deletion_lifecycle():
    trk = MultiTargetTracker(confirm_hits=3, max_coast_time=0.5, tentative_max_coast_time=0.25)
    statuses = []
    for k in range(4):
        out = trk.step(0.1 * k, [[2.0 + 0.1 * k, 0.0]])
        statuses.append(int(out['status'][0]))
    assert statuses == [STATUS_TENTATIVE, STATUS_TENTATIVE, STATUS_CONFIRMED, STATUS_CONFIRMED]
    tid = int(out['track_id'][0])
    ended_rows = []
    for k in range(4, 12):
        out = trk.step(0.1 * k, np.zeros((0, 2)))
        ended_rows.extend(out[out['status'] == STATUS_ENDED]['track_id'].tolist())
        if k <= 8:                                 # 0.5 s after the last update at 0.3 s
            assert len(out) == 1 and out['status'][0] == STATUS_CONFIRMED
    assert ended_rows == [tid]                     # reported exactly once, then gone
    assert trk.n_tracks == 0 and trk.stats.deletions_confirmed == 1


def test_unconfirmed_track_dies_silently():
    trk = MultiTargetTracker(tentative_max_coast_time=0.15)
    trk.step(0.0, [[1.0, 1.0]])
    outs = [trk.step(0.1 * k, np.zeros((0, 2))) for k in range(1, 4)]
    assert trk.n_tracks == 0 and all((o['status'] != STATUS_ENDED).all() for o in outs)
    assert trk.stats.deletions_tentative == 1


def test_global_nearest_neighbour_beats_greedy():
    """Greedy would give detection 0.6 to track B (nearest) and strand track A; GNN gives the best total."""
    trk = MultiTargetTracker(measurement_std=0.3, measurement_std_per_metre=0.0, max_association_distance=1.0,
                             acceleration_noise=1e-3, initial_velocity_std=0.01, confirm_hits=2)
    for k in range(3):
        out = trk.step(0.1 * k, [[0.0, 0.0], [1.0, 0.0]])
    ids = {int(r['track_id']): float(r['x']) for r in out}
    id_a = min(ids, key=ids.get)
    id_b = max(ids, key=ids.get)
    out = trk.step(0.3, [[0.6, 0.0], [1.5, 0.0]])
    assert trk.stats.births == 2                    # no new track
    x = {int(r['track_id']): float(r['x']) for r in out}
    assert 0.0 < x[id_a] < 0.6 and 1.0 < x[id_b] < 1.5


def test_gating_rejects_far_detection_and_births_a_new_track():
    trk = MultiTargetTracker(max_association_distance=0.8)
    for k in range(3):
        trk.step(0.1 * k, [[0.0, 0.0]])
    out = trk.step(0.3, [[3.0, 0.0]])
    assert trk.stats.births == 2 and len(out) == 2
    assert sorted(out['hits'].tolist()) == [1, 3]


def test_birth_suppressed_near_existing_track_and_low_confidence_ignored():
    trk = MultiTargetTracker(min_birth_separation=0.5, min_confidence=0.5, birth_min_confidence=0.7,
                             max_association_distance=0.3)
    trk.step(0.0, [[0.0, 0.0]])
    trk.step(0.1, [[0.0, 0.0], [0.4, 0.0], [5.0, 0.0], [8.0, 0.0]], confidence=[0.9, 0.9, 0.6, 0.2])
    # 0.4: outside the 0.3 m gate but within 0.5 m of the track -> suppressed;
    # 5.0: confident enough to be kept, not to be born; 8.0: ignored (below min_confidence).
    assert trk.n_tracks == 1
    assert trk.stats.births_suppressed == 1 and trk.stats.low_confidence == 1


def test_capacity_limit_refuses_births():
    trk = MultiTargetTracker(max_tracks=3, min_birth_separation=0.0)
    trk.step(0.0, np.column_stack([np.arange(5) * 3.0, np.zeros(5)]))
    assert trk.n_tracks == 3 and trk.stats.births_refused_capacity == 2


def test_bad_input_raises_specific_errors():
    trk = MultiTargetTracker()
    trk.step(1.0, [[0.0, 0.0]])
    with pytest.raises(OutOfOrderError):
        trk.step(0.5, [[0.0, 0.0]])
    with pytest.raises(TrackingError):
        trk.step(2.0, [[np.nan, 0.0]])
    with pytest.raises(TrackingError):
        trk.step(2.0, np.zeros((2, 3)))
    with pytest.raises(TrackingError):
        trk.step(2.0, [[0.0, 0.0]], confidence=[0.5, 0.5])
    with pytest.raises(ValueError):
        MultiTargetTracker(gate_probability=1.0)
    assert trk.n_tracks == 1                      # state untouched by the rejected inputs
    trk.step(1.0, [[0.0, 0.0]])                   # equal stamps are accepted


def test_crossing_walkers_keep_their_identities():
    rate, n = 12.5, 100
    t = np.arange(n) / rate
    a = np.column_stack([-4.0 + 1.0 * t, -4.0 + 1.0 * t])
    b = np.column_stack([4.0 - 1.0 * t, -4.0 + 1.0 * t])            # they cross at t = 4 s
    rng = np.random.default_rng(5)
    trk = MultiTargetTracker()
    states, gt = [], []
    for k in range(n):
        z = np.vstack([a[k], b[k]]) + rng.normal(0, 0.05, (2, 2))
        states.append(trk.step(t[k], z))
        gt.append((np.array([1, 2]), np.vstack([a[k], b[k]])))
    r = evaluate_mot(frames_from_states(gt, states), threshold=0.5)
    assert r.id_switches == 0 and r.hyp_tracks == 2 and r.idf1 > 0.97


def test_synthetic_scenario_tracking_quality_and_covariance_consistency():
    sc = synthetic_scenario(11, n_people=10, clutter_rate=1.0, duration=16.0)
    trk = MultiTargetTracker()
    states = []
    inside, total = 0, 0
    for k, t in enumerate(sc.t):
        d = sc.detections_base[k]
        out = trk.step(t, base_to_odom(d, *sc.vehicle[k]), confidence=sc.confidence[k],
                       ranges=np.hypot(d[:, 0], d[:, 1]))
        states.append(out)
        ids, xy = sc.gt[k]
        conf = out[(out['status'] == STATUS_CONFIRMED) & (out['age'] > 1.0)]
        if len(conf) and len(ids):
            dist = np.hypot(conf['x'][:, None] - xy[None, :, 0], conf['y'][:, None] - xy[None, :, 1])
            j = dist.argmin(axis=1)
            ok = dist[np.arange(len(conf)), j] < 0.5
            err = np.column_stack([conf['x'] - xy[j, 0], conf['y'] - xy[j, 1]])[ok]
            c = conf[ok]
            det = c['cov_xx'] * c['cov_yy'] - c['cov_xy'] ** 2
            nees = (c['cov_yy'] * err[:, 0] ** 2 - 2 * c['cov_xy'] * err[:, 0] * err[:, 1]
                    + c['cov_xx'] * err[:, 1] ** 2) / det
            inside += int((nees < 13.8).sum())        # chi2(2) 99.9 %
            total += len(nees)
    r = evaluate_mot(frames_from_states(sc.gt, states), threshold=0.5)
    assert r.mota > 0.85 and r.idf1 > 0.9 and r.id_switches <= 1
    assert r.motp < 0.1
    assert total > 500 and inside / total > 0.97
