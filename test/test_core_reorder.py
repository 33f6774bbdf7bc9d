"""ReorderBuffer: stamp-ordered release of messages from sources with different latencies."""
import numpy as np
import pytest

from pedsem_ros.core.reorder import ReorderBuffer


def test_in_order_stream_with_no_window_is_released_at_once():
    buffer = ReorderBuffer(0.0)
    for k in range(5):
        assert buffer.push(float(k), k)
        assert list(buffer.pop_ready()) == [(float(k), k)]
    assert len(buffer) == 0 and buffer.reordered == 0


def test_a_message_waits_until_one_stamped_a_window_later_arrives():
    buffer = ReorderBuffer(0.2)
    buffer.push(1.0, 'laser')
    buffer.push(1.15, 'laser')
    assert list(buffer.pop_ready()) == []          # 1.15 - 1.0 < 0.2: a LIDAR message may still come
    buffer.push(0.95, 'lidar')                      # arrives late, is put first
    buffer.push(1.25, 'laser')
    assert [stamp for stamp, _ in buffer.pop_ready()] == [0.95, 1.0]
    assert buffer.reordered == 1
    assert not buffer.push(0.9, 'lidar')            # behind what was released: too late
    assert [stamp for stamp, _ in buffer.pop_all()] == [1.15, 1.25]


def test_release_stops_at_until():
    buffer = ReorderBuffer(0.0)
    for stamp in (1.0, 2.0, 3.0):
        buffer.push(stamp, stamp)
    assert [s for s, _ in buffer.pop_ready(until=2.5)] == [1.0, 2.0]
    assert [s for s, _ in buffer.pop_all(until=2.5)] == []
    assert [s for s, _ in buffer.pop_all()] == [3.0]


def test_capacity_releases_the_oldest_early():
    buffer = ReorderBuffer(10.0, capacity=3)
    for stamp in (1.0, 2.0, 3.0, 4.0):
        buffer.push(stamp, stamp)
    assert [s for s, _ in buffer.pop_ready()] == [1.0]
    assert len(buffer) == 3


def test_equal_stamps_keep_their_arrival_order():
    buffer = ReorderBuffer(0.0)
    buffer.push(1.0, 'a')
    buffer.push(1.0, 'b')
    assert [item for _, item in buffer.pop_all()] == ['a', 'b']


@pytest.mark.parametrize('seed', range(5))
def test_any_arrival_order_within_the_window_comes_out_sorted_and_complete(seed):
    """Property: every message arrives at most ``window`` behind the newest one: all of them are
    accepted and released in stamp order, whatever the interleaving."""
    rng = np.random.default_rng(seed)
    window = 0.3
    stamps = np.sort(rng.uniform(0.0, 20.0, 400))
    arrival = stamps + rng.uniform(0.0, window, stamps.size)   # delay below the window
    buffer: ReorderBuffer[int] = ReorderBuffer(window)
    released = []
    for i in np.argsort(arrival, kind='stable'):
        assert buffer.push(float(stamps[i]), int(i))
        released += list(buffer.pop_ready())
    released += list(buffer.pop_all())
    assert [item for _, item in released] == list(range(stamps.size))


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError):
        ReorderBuffer(-0.1)
    with pytest.raises(ValueError):
        ReorderBuffer(0.1, capacity=0)
