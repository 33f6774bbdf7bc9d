"""Replay pacing: the incremental quiescence ledger agrees with a recount of the nodes' counters."""
import pytest
from std_msgs.msg import String

from pedsem_ros.nodes.base import PedsemNode
from pedsem_ros.replay.engine import Quiescence, ReplayStall


class Relay(PedsemNode):
    """Republishes every message of ``inp`` on ``out`` (twice when ``fan_out``)."""

    def __init__(self, name, inp, out, fan_out=1, **kwargs):
        self.NODE_NAME = name
        super().__init__(name, **kwargs)
        self.fan_out = fan_out
        self.pub = self.create_publisher(String, out, 100)
        self.create_subscription(String, inp, self._relay, 100)

    def _relay(self, msg):
        for _ in range(self.fan_out):
            self.pub.publish(msg)


class Source(PedsemNode):
    def __init__(self, **kwargs):
        super().__init__('source', **kwargs)
        self.pub = self.create_publisher(String, 'a', 100)


def _graph(ros):
    source = ros.add(Source(context=ros.context))
    first = ros.add(Relay('first', 'a', 'b', fan_out=2, context=ros.context))
    second = ros.add(Relay('second', 'b', 'c', context=ros.context))
    third = ros.add(Relay('third', 'b', 'd', context=ros.context))  # two subscriptions on /b
    nodes = [source, first, second, third]
    assert ros.spin_until(lambda: source.pub.get_subscription_count() == 1
                          and first.pub.get_subscription_count() == 2)
    return source, nodes


def test_ledger_agrees_with_recount_while_messages_flow(ros):
    source, nodes = _graph(ros)
    ledger = Quiescence(nodes)
    assert ledger.quiescent and ledger.missing() == {}
    for i in range(3):
        source.pub.publish(String(data=str(i)))
    assert not ledger.quiescent
    assert ledger.missing() == {'/a': (3, 0)}
    seen_busy = 0
    while not ledger.quiescent:
        ros.executor.spin_once(timeout_sec=0.05)
        assert ledger.quiescent == (ledger.missing() == {})
        seen_busy += 1
    assert seen_busy >= 2  # the chain needs several callbacks: /a, then 6 on /b twice over
    assert ledger.missing() == {}
    counts = ledger._counts()
    assert counts['/a'] == (3, 3) and counts['/b'] == (12, 12)
    ledger.close()
    assert all(ledger not in n.io_listeners for n in nodes)


def test_wait_returns_when_everything_is_processed_and_stalls_otherwise(ros):
    source, nodes = _graph(ros)
    ledger = Quiescence(nodes)
    source.pub.publish(String(data='x'))
    ledger.wait(ros.executor, timeout=5.0)
    assert ledger.quiescent and ledger.missing() == {}
    # A subscription that never gets its messages (its node is not spun) is a stall, with the
    # cumulative counts: 2 messages on /b for each of 2 subscriptions, twice; 'second' missed 2.
    ros.executor.remove_node(nodes[2])
    source.pub.publish(String(data='y'))
    with pytest.raises(ReplayStall, match=r'/b: 6/8'):
        ledger.wait(ros.executor, timeout=0.5)
    ledger.close()


def test_ledger_counts_messages_already_in_flight_when_created(ros):
    source, nodes = _graph(ros)
    source.pub.publish(String(data='early'))
    ledger = Quiescence(nodes)  # the message was published before the ledger existed
    assert not ledger.quiescent
    ledger.wait(ros.executor, timeout=5.0)
    assert ledger.missing() == {}
    ledger.close()


def test_wait_may_leave_background_work_unfinished_up_to_a_bound(ros):
    import threading
    source, nodes = _graph(ros)
    ledger = Quiescence(nodes)
    for _ in range(3):
        nodes[1].background_started()     # e.g. a detector's messages in its helper process
    source.pub.publish(String(data='x'))
    ledger.wait(ros.executor, timeout=5.0, background=3)   # the messages are processed; 3 may run on
    assert ledger.quiescent and ledger.background == 3
    with pytest.raises(ReplayStall, match='3 messages in a helper process'):
        ledger.wait(ros.executor, timeout=0.3)
    # finished from another thread (the helper's reader), the wait returns
    timer = threading.Timer(0.2, lambda: [nodes[1].background_finished() for _ in range(3)])
    timer.start()
    ledger.wait(ros.executor, timeout=5.0)
    assert ledger.background == 0
    timer.join()
    ledger.close()


def test_wait_bounds_how_long_ago_unfinished_background_work_started(ros):
    """The helper may fall behind by a number of messages, and by at most ``max_lag`` seconds of
    simulated time: its late detections must still find the odometry the nodes keep."""
    import threading
    source, nodes = _graph(ros)
    now = [0]
    ledger = Quiescence(nodes, clock_ns=lambda: now[0])
    nodes[1].background_started()                 # at 0 s
    now[0] = 2 * 10**9
    nodes[1].background_started()                 # at 2 s
    now[0] = 4 * 10**9
    source.pub.publish(String(data='x'))
    ledger.wait(ros.executor, timeout=5.0, background=5, max_lag=5.0)   # both began within 5 s
    assert ledger.quiescent and ledger.background == 2
    with pytest.raises(ReplayStall, match='2 messages in a helper process'):
        ledger.wait(ros.executor, timeout=0.3, background=5, max_lag=3.0)   # the first began 4 s ago
    timer = threading.Timer(0.2, nodes[1].background_finished)            # the oldest finishes
    timer.start()
    ledger.wait(ros.executor, timeout=5.0, background=5, max_lag=3.0)
    assert ledger.background == 1
    timer.join()
    with pytest.raises(ReplayStall):
        ledger.wait(ros.executor, timeout=0.3, background=5, max_lag=1.0)   # the other began 2 s ago
    ledger.wait(ros.executor, timeout=5.0, background=1)   # no lag bound: one may stay unfinished
    ledger.close()


def test_ordered_batch_never_gives_a_node_two_topics():
    from pedsem_ros.replay.engine import OrderedBatch
    batch = OrderedBatch({'/odom': ['tracker', 'global_frame'], '/scan': ['detector'],
                          '/points': ['detector'], '/pose': ['global_frame']}, limit=4)
    for topic in ('/odom', '/scan', '/odom', '/scan'):
        assert batch.fits(topic)
        batch.add(topic, topic)
    assert not batch.fits('/odom')                      # full
    assert batch.take() == ['/odom', '/scan', '/odom', '/scan'] and batch.messages == []
    batch.add('/scan', 1)
    assert batch.fits('/odom') and batch.fits('/unsubscribed')
    assert not batch.fits('/points')                    # the detector already has /scan in it
    batch.add('/odom', 2)
    assert not batch.fits('/pose')                      # global_frame has /odom
    batch.take()
    assert batch.fits('/points') and batch.fits('/pose')
