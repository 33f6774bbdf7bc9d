"""Bidirectional clustering (the paper's Algorithm 1): the fast implementation equals the plain one."""
import math

import numpy as np
import pytest

from pedsem_ros.activity.clustering import (
    CLUSTER_A,
    CLUSTER_B,
    BidirectionalClustering,
    ClusteringError,
    pair_similarity,
    reference_clustering,
)
from pedsem_ros.core.tracks import Track


def literal_algorithm_1(tracks, c):
    """Algorithm 1 transcribed tuple by tuple in plain Python (tiny inputs only)."""
    def sim(p, q):
        d = abs(p[2] - q[2])
        d = min(d, 2 * math.pi - d)
        return (1 - 2 * d / math.pi) / (math.hypot(p[0] - q[0], p[1] - q[1]) + c)

    tuples = [[(x, y, th) for (x, y), th in zip(t.xy, t.heading)] for t in tracks]

    def SIM(k, gamma):
        total = 0.0   # sequential, like the implementations (Python >= 3.12's sum() compensates)
        for t in tuples[k]:
            total += max(sim(t, p) for p in gamma) + min(sim(t, q) for q in gamma)
        return total

    lengths = [float(np.sum(np.hypot(*np.diff(t.xy, axis=0).T))) for t in tracks]
    remaining = list(range(len(tracks)))
    labels = {}
    longest = max(remaining, key=lambda k: (lengths[k], -k))
    labels[longest] = CLUSTER_A
    alpha = list(tuples[longest])
    remaining.remove(longest)
    if not remaining:
        return [labels[k] for k in range(len(tracks))]
    seed_b = min(remaining, key=lambda k: (SIM(k, alpha), k))
    labels[seed_b] = CLUSTER_B
    beta = list(tuples[seed_b])
    remaining.remove(seed_b)
    while remaining:
        p = max(remaining, key=lambda k: (SIM(k, alpha), -k))
        q = max(remaining, key=lambda k: (SIM(k, beta), -k))
        if SIM(p, alpha) >= SIM(q, beta):
            labels[p] = CLUSTER_A
            alpha += tuples[p]
            remaining.remove(p)
        else:
            labels[q] = CLUSTER_B
            beta += tuples[q]
            remaining.remove(q)
    return [labels[k] for k in range(len(tracks))]


def random_tracks(rng, m, extent=40.0, n_max=25):
    tracks = []
    for k in range(m):
        n = int(rng.integers(2, n_max))
        start = rng.uniform(0, extent, 2)
        heading = rng.uniform(-math.pi, math.pi) + rng.normal(0, 0.1) * np.arange(n) * 0.4
        v = rng.uniform(0.8, 1.6) * np.column_stack([np.cos(heading), np.sin(heading)])
        xy = start + np.cumsum(v * 0.4, axis=0) + rng.normal(0, 0.05, (n, 2))
        tracks.append(Track(k, np.arange(n) * 0.4, xy, v + rng.normal(0, 0.1, (n, 2))))
    return tracks


def lane_tracks(rng, n_each=6):
    """Two opposite flows on one corridor, plus its crossing flows."""
    tracks = []
    for _k in range(n_each):
        for direction in (1.0, -1.0):
            n = int(rng.integers(10, 30))
            t = np.arange(n) * 0.4
            x0 = rng.uniform(0, 10) if direction > 0 else rng.uniform(30, 40)
            y = 1.0 if direction > 0 else -1.0
            xy = np.column_stack([x0 + direction * 1.3 * t, np.full(n, y)]) + rng.normal(0, 0.05, (n, 2))
            v = np.tile([direction * 1.3, 0.0], (n, 1)) + rng.normal(0, 0.1, (n, 2))
            tracks.append(Track(len(tracks), t, xy, v))
    return tracks


def test_similarity_known_values_and_symmetry():
    c = 1.0
    assert pair_similarity(0, 0, 0.3, 0, 0, 0.3, c) == pytest.approx(1.0)
    assert pair_similarity(0, 0, 0.0, 0, 0, math.pi, c) == pytest.approx(-1.0)
    assert pair_similarity(0, 0, 0.0, 3, 4, math.pi / 2, c) == pytest.approx(0.0, abs=1e-15)
    # 1 deg vs 359 deg: 2 deg apart.
    expected = (1 - 2 * math.radians(2.0) / math.pi) / (5.0 + c)
    assert pair_similarity(0, 0, math.radians(1.0), 3, 4, math.radians(-1.0), c) == pytest.approx(expected)
    rng = np.random.default_rng(0)
    a = rng.uniform(-5, 5, (3, 500))
    b = rng.uniform(-5, 5, (3, 500))
    a[2] = np.arctan2(np.sin(a[2]), np.cos(a[2]))
    b[2] = np.arctan2(np.sin(b[2]), np.cos(b[2]))
    assert np.array_equal(pair_similarity(*a, *b, 0.7), pair_similarity(*b, *a, 0.7))


@pytest.mark.parametrize('seed', range(3))
def test_reference_equals_literal_transcription(seed):
    rng = np.random.default_rng(seed)
    tracks = random_tracks(rng, int(rng.integers(3, 9)), n_max=8)
    assert list(reference_clustering(tracks, 1.0)) == literal_algorithm_1(tracks, 1.0)


@pytest.mark.parametrize('seed', range(8))
def test_fast_equals_reference_on_small_inputs(seed):
    rng = np.random.default_rng(100 + seed)
    tracks = random_tracks(rng, int(rng.integers(2, 30)))
    for c in (0.5, 2.0):
        reference = reference_clustering(tracks, c)
        for segment_size, group_size in ((1, 1), (3, 2), (8, 16)):
            fast = BidirectionalClustering(c, segment_size, group_size).fit(tracks)
            np.testing.assert_array_equal(fast.labels_, reference)


def test_fast_equals_reference_on_structured_flows_and_prunes():
    rng = np.random.default_rng(5)
    tracks = lane_tracks(rng, n_each=8) + random_tracks(rng, 20, extent=40.0)
    reference = reference_clustering(tracks, 1.0)
    fast = BidirectionalClustering(1.0).fit(tracks)
    np.testing.assert_array_equal(fast.labels_, reference)
    assert fast.pairs_evaluated_ < 0.2 * fast.pairs_naive_


def test_opposite_flows_are_separated():
    rng = np.random.default_rng(1)
    tracks = lane_tracks(rng)
    fast = BidirectionalClustering(1.0).fit(tracks)
    east = np.array([np.mean(t.v[:, 0]) > 0 for t in tracks])
    labels = fast.labels_
    assert len(set(labels[east])) == 1 and len(set(labels[~east])) == 1
    assert labels[east][0] != labels[~east][0]
    lengths = [float(np.sum(np.hypot(*np.diff(t.xy, axis=0).T))) for t in tracks]
    assert fast.seed_a_ == int(np.argmax(lengths))
    assert labels[fast.seed_a_] == CLUSTER_A and labels[fast.seed_b_] == CLUSTER_B
    assert sorted(fast.order_.tolist()) == list(range(len(tracks)))
    # A new eastbound track joins the eastbound cluster.
    new = Track(99, np.arange(10) * 0.4, np.column_stack([10 + 1.3 * np.arange(10) * 0.4, np.ones(10)]),
                np.tile([1.3, 0.0], (10, 1)))
    assert fast.assign([new])[0] == labels[east][0]


def test_edge_cases():
    assert BidirectionalClustering().fit([]).labels_.shape == (0,)
    one = [Track(0, [0.0, 1.0], [[0, 0], [1, 0]], [[1, 0], [1, 0]])]
    fit = BidirectionalClustering().fit(one)
    assert fit.labels_.tolist() == [CLUSTER_A] and fit.seed_b_ == -1
    # Identical tracks: ties go to the lower index.
    twins = [Track(k, [0.0, 1.0, 2.0], [[0, 0], [1, 0], [2, 0]], [[1, 0]] * 3) for k in range(4)]
    assert BidirectionalClustering().fit(twins).labels_.tolist() == reference_clustering(twins).tolist()
    assert BidirectionalClustering().fit(twins).seed_a_ == 0
    with pytest.raises(ClusteringError):
        BidirectionalClustering(distance_const=0.0).fit(one)
    with pytest.raises(ClusteringError):
        BidirectionalClustering().fit([Track(0, np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2)))])
