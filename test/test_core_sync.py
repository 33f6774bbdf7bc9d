"""Approximate-time pairing: known answers and invariance to arrival interleaving."""

import numpy as np
import pytest

from pedsem_ros.core.sync import ApproximateTimePairer


def run(stamps_a, stamps_b, slop, order=None, queue_size=100):
    pairer = ApproximateTimePairer(slop, queue_size)
    events = sorted([(t, 0) for t in stamps_a] + [(t, 1) for t in stamps_b]) if order is None else order
    pairs = []
    for t, stream in events:
        pairs += pairer.add_first(t, t) if stream == 0 else pairer.add_second(t, t)
    return pairs, pairer


def test_known_pairs():
    # Scans at 12.5 Hz against images at 10 Hz, 20 ms slop.
    scans = [0.00, 0.08, 0.16, 0.24, 0.32, 0.40]
    images = [0.005, 0.105, 0.205, 0.305, 0.405]
    pairs, pairer = run(scans, images, slop=0.02)
    # (0.40, 0.405) is not certain yet: a scan at 0.404 could still arrive.
    assert pairs == [(0.00, 0.005), (0.32, 0.305)]
    assert pairer.dropped == [3, 2]  # scans 0.08-0.24, images 0.105 and 0.205
    pairs, _ = run(scans + [0.48], images, slop=0.02)
    assert pairs == [(0.00, 0.005), (0.32, 0.305), (0.40, 0.405)]


def test_each_item_once_mutual_nearest_and_monotonic():
    rng = np.random.default_rng(4)
    a = np.cumsum(rng.uniform(0.05, 0.12, 60))
    b = np.cumsum(rng.uniform(0.07, 0.15, 45))
    pairs, _ = run(a, b, slop=0.03)
    assert pairs
    ta, tb = np.array(pairs).T
    assert np.all(np.abs(ta - tb) <= 0.03 + 1e-12)
    assert np.all(np.diff(ta) > 0) and np.all(np.diff(tb) > 0)
    assert len(set(ta)) == len(ta) and len(set(tb)) == len(tb)
    # Each pair's members are each other's nearest among the items not used by earlier pairs.
    for x, y in pairs:
        nearest_b = b[np.argmin(np.abs(b - x))]
        nearest_a = a[np.argmin(np.abs(a - y))]
        assert nearest_b == y and nearest_a == x


def test_result_does_not_depend_on_arrival_interleaving():
    rng = np.random.default_rng(5)
    a = list(np.round(np.cumsum(rng.uniform(0.05, 0.1, 12)), 4))
    b = list(np.round(np.cumsum(rng.uniform(0.06, 0.11, 10)), 4))
    reference, _ = run(a, b, slop=0.025)
    for seed in range(20):
        r = np.random.default_rng(seed)
        ia, ib, order = 0, 0, []
        while ia < len(a) or ib < len(b):
            if ib >= len(b) or (ia < len(a) and r.random() < 0.5):
                order.append((a[ia], 0))
                ia += 1
            else:
                order.append((b[ib], 1))
                ib += 1
        pairs, _ = run(a, b, slop=0.025, order=order)
        assert pairs == reference


def test_out_of_order_and_bounded_queue():
    pairer = ApproximateTimePairer(0.01, queue_size=3)
    for t in (1.0, 2.0, 3.0, 4.0, 5.0):
        assert pairer.add_first(t, t) == []
    assert pairer.pending() == (3, 0) and pairer.dropped[0] == 2
    assert pairer.add_first(4.5, 4.5) == [] and pairer.rejected_out_of_order[0] == 1
    # 5.0 and 5.001 are within slop, but a scan nearer to 5.001 could still come ...
    assert pairer.add_second(5.001, 'img') == []
    # ... until a later scan arrives.
    assert pairer.add_first(5.5, 5.5) == [(5.0, 'img')]
    with pytest.raises(ValueError):
        ApproximateTimePairer(-1.0)
