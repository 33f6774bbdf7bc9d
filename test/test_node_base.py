"""Node scaffolding: declared parameters with ranges and validation, error counts, composition."""
import numpy as np
import pytest
import rclpy
from nav_msgs.msg import OccupancyGrid
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter

from pedsem_ros.conversions.occupancy import grid_to_occupancy_msg, occupancy_msg_to_grid
from pedsem_ros.core.grid import GridGeometry
from pedsem_ros.nodes.base import Param, PedsemNode, _with_default_params
from pedsem_ros.nodes.compose import NodeGraph
from pedsem_ros.nodes.qos import MAP_QOS
from pedsem_ros.testing import Collector


def _even(value):
    return None if value % 2 == 0 else f'{value} is not even'


class ToyNode(PedsemNode):
    NODE_NAME = 'toy'
    PARAMETERS = (
        Param('gain', 0.5, 'a gain, 1/s', min=0.0, max=2.0),
        Param('window', 4, 'cells', min=2, max=64, validator=_even),
        Param('pose', [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], 'x y z roll pitch yaw (m, rad)',
              validator=lambda v: None if len(v) == 6 else 'needs 6 values'),
        Param('label', 'abc', 'free text', read_only=True),
    )

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self.changes = []

    def on_parameters_changed(self, names):
        self.changes.append(names)


def test_parameters_declared_with_descriptors(ros):
    node = ros.add(ToyNode(context=ros.context))
    assert node.params.gain == 0.5 and node.params.window == 4 and node.params.label == 'abc'
    desc = node.describe_parameters(['gain', 'window', 'pose'])
    assert desc[0].type == ParameterType.PARAMETER_DOUBLE
    assert desc[0].floating_point_range[0].from_value == 0.0 and desc[0].floating_point_range[0].to_value == 2.0
    assert desc[1].integer_range[0].to_value == 64 and 'cells' in desc[1].description
    assert desc[2].type == ParameterType.PARAMETER_DOUBLE_ARRAY


def test_set_validates_ranges_and_rules(ros):
    node = ros.add(ToyNode(context=ros.context))
    assert node.set_parameters([Parameter('gain', value=1.5)])[0].successful
    assert node.params.gain == 1.5 and node.changes == [['gain']]
    rejected = node.set_parameters([Parameter('gain', value=3.0)])[0]
    assert not rejected.successful and node.params.gain == 1.5
    odd = node.set_parameters([Parameter('window', value=5)])[0]
    assert not odd.successful and 'not even' in odd.reason and node.params.window == 4
    assert not node.set_parameters([Parameter('pose', value=[1.0, 2.0])])[0].successful
    assert not node.set_parameters([Parameter('label', value='x')])[0].successful


def test_invalid_override_at_start_is_refused(ros):
    with pytest.raises(ValueError, match='invalid parameter: 3 is not even'):
        ToyNode(context=ros.context, parameter_overrides=[Parameter('window', value=3)])
    node = ToyNode(context=ros.context, parameter_overrides=[Parameter('gain', value=0.25)])
    assert node.params.gain == 0.25
    node.destroy_node()


def test_count_error_counts_every_occurrence(ros):
    node = ros.add(ToyNode(context=ros.context))
    for _ in range(5):
        node.count_error('bad_scan', 'scan has no valid ranges')
    node.count_error('wrong_frame', 'frame x is not laser')
    assert node.error_counts == {'bad_scan': 5, 'wrong_frame': 1}


def test_default_params_file_is_prepended(tmp_path, monkeypatch):
    class Configured(ToyNode):
        CONFIG_NAME = 'toy_for_test'
    config = tmp_path / 'toy_for_test.yaml'
    config.write_text('toy:\n  ros__parameters:\n    gain: 0.5\n')
    monkeypatch.setattr('pedsem_ros.nodes.base.config_path', lambda name: config)
    argv = _with_default_params(['prog', '--ros-args', '-p', 'gain:=1.0'], Configured)
    assert argv[:4] == ['prog', '--ros-args', '--params-file', str(config)]
    assert argv[-3:] == ['--ros-args', '-p', 'gain:=1.0']


class GridPublisher(PedsemNode):
    NODE_NAME = 'grid_publisher'

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self.publisher = self.create_publisher(OccupancyGrid, 'semantic/path', MAP_QOS)

    def publish_grid(self, values, geometry):
        self.publisher.publish(grid_to_occupancy_msg(values, geometry))


class GridListener(PedsemNode):
    NODE_NAME = 'grid_listener'

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self.received = Collector()
        self.create_subscription(OccupancyGrid, 'semantic/path', self.received, MAP_QOS)


def test_latched_grid_reaches_a_late_subscriber_in_one_process(ros):
    geometry = GridGeometry(0.5, 8, 5, origin_x=-1.0)
    values = np.random.default_rng(0).choice([-1, 0, 100], size=geometry.shape).astype(np.int8)
    graph = NodeGraph([GridPublisher], context=ros.context, multithreaded=False)
    try:
        graph.node('grid_publisher').publish_grid(values, geometry)
        for _ in range(20):
            graph.spin_once(0.01)
        # The listener joins after the grid was published; transient-local QoS delivers it.
        late = GridListener(context=ros.context)
        graph.add([late])
        deadline_steps = 500
        while not late.received.messages and deadline_steps:
            graph.spin_once(0.01)
            deadline_steps -= 1
        assert len(late.received) == 1
        got, got_geometry = occupancy_msg_to_grid(late.received.last)
        np.testing.assert_array_equal(got, values)
        assert got_geometry == geometry
    finally:
        graph.shutdown()


def test_node_graph_passes_parameters_by_node_name(ros):
    graph = NodeGraph([ToyNode, GridListener], context=ros.context, parameters={'toy': {'gain': 1.25}})
    try:
        assert graph.node('toy').params.gain == 1.25
        with pytest.raises(KeyError):
            graph.node('nobody')
    finally:
        graph.shutdown()


def test_message_accounting_and_an_input_qos_policy(ros):
    from std_msgs.msg import String

    from pedsem_ros.nodes.qos import SENSOR_QOS

    class Echo(PedsemNode):
        NODE_NAME = 'echo'

        def __init__(self, **kwargs):
            super().__init__(self.NODE_NAME, **kwargs)
            self.out = self.create_publisher(String, 'echo_out', 10)
            self.sub = self.create_subscription(String, 'echo_in', lambda m: self.out.publish(m), SENSOR_QOS)

    from pedsem_ros.replay.qos import replay_input_qos
    echo = ros.add(Echo(context=ros.context, input_qos=replay_input_qos))
    assert echo.sub.qos_profile.reliability == rclpy.qos.ReliabilityPolicy.RELIABLE
    assert echo.subscribed_topics == ['/echo_in']
    source = ros.node('source')
    pub = source.create_publisher(String, 'echo_in', 10)
    sink = Collector()
    source.create_subscription(String, 'echo_out', sink, 10)
    assert ros.spin_until(lambda: pub.get_subscription_count() == 1 and echo.out.get_subscription_count() == 1)
    for i in range(5):
        pub.publish(String(data=str(i)))
    assert ros.spin_until(lambda: len(sink) == 5)
    inputs, outputs = echo.io_snapshot()
    assert inputs == {'/echo_in': 5} and outputs == {'/echo_out': 5}
    plain = Echo(context=ros.context)
    assert plain.sub.qos_profile.reliability == rclpy.qos.ReliabilityPolicy.BEST_EFFORT
    plain.destroy_node()


def test_replay_input_qos_deepens_every_history_but_a_latched_maps(ros):
    """Replay may have more than a stream's 50 messages in flight to one subscription (the
    detector's helper running ahead): a shallower history would overwrite some, and the replay
    would wait for them until it stalls. Maps keep depth 1: the latest wins by design."""
    from std_msgs.msg import String

    from pedsem_ros.nodes.qos import MAP_QOS, SENSOR_QOS, STREAM_QOS, TRACKS_QOS
    from pedsem_ros.replay.qos import REPLAY_INPUT_DEPTH, replay_input_qos

    class Inputs(PedsemNode):
        NODE_NAME = 'inputs'

        def __init__(self, **kwargs):
            super().__init__(self.NODE_NAME, **kwargs)
            self.subs = {name: self.create_subscription(String, name, lambda m: None, qos) for name, qos in
                         (('sensor', SENSOR_QOS), ('stream', STREAM_QOS), ('tracks', TRACKS_QOS), ('map', MAP_QOS))}

    node = ros.add(Inputs(context=ros.context, input_qos=replay_input_qos))
    depths = {name: sub.qos_profile.depth for name, sub in node.subs.items()}
    assert depths == {'sensor': REPLAY_INPUT_DEPTH, 'stream': REPLAY_INPUT_DEPTH, 'tracks': REPLAY_INPUT_DEPTH, 'map': 1}
    assert all(sub.qos_profile.reliability == rclpy.qos.ReliabilityPolicy.RELIABLE for sub in node.subs.values())
    assert node.subs['tracks'].qos_profile.durability == rclpy.qos.DurabilityPolicy.TRANSIENT_LOCAL
    live = Inputs(context=ros.context)
    assert live.subs['stream'].qos_profile.depth == STREAM_QOS.depth
    live.destroy_node()


def test_view_subscription_reads_bytes_counts_garbage_and_refuses_unknown_types(ros):
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from pedsem_ros.conversions import cdr

    got = []
    node = ros.add(ToyNode(context=ros.context))
    node.create_subscription(Odometry, 'odom_in', got.append, 10, view=True)
    with pytest.raises(ValueError, match='no CDR view'):
        node.create_subscription(String, 'text_in', got.append, 10, view=True)
    source = ros.node('odom_source')
    pub = source.create_publisher(Odometry, 'odom_in', 10)
    assert ros.spin_until(lambda: pub.get_subscription_count() == 1)
    odom = Odometry()
    odom.header.frame_id, odom.child_frame_id = 'odom', 'base_link'
    odom.pose.pose.position.x = 4.5
    pub.publish(odom)                                  # a message object: sent serialized all the same
    pub.publish(b'\x00\x01\x00\x00' + b'\xff' * 7)     # bytes that are no Odometry
    pub.publish(serialize_message(odom))
    assert ros.spin_until(lambda: node.input_counts['/odom_in'] == 3)
    assert len(got) == 2 and all(isinstance(m, cdr.Odometry) for m in got)
    assert got[0].pose.pose.position.x == 4.5 and got[1].child_frame_id == 'base_link'
    assert node.error_counts == {'undecodable': 1}


def test_a_callback_that_raises_is_counted_and_the_node_goes_on(ros):
    from std_msgs.msg import String

    got = []

    def callback(msg):
        if msg.data == 'boom':
            raise KeyError('no such key')
        got.append(msg.data)

    node = ros.add(ToyNode(context=ros.context))
    node.create_subscription(String, 'text_in', callback, 10)
    pub = ros.node('text_source').create_publisher(String, 'text_in', 10)
    assert ros.spin_until(lambda: pub.get_subscription_count() == 1)
    for text in ('a', 'boom', 'b'):
        pub.publish(String(data=text))
    assert ros.spin_until(lambda: node.input_counts['/text_in'] == 3)
    assert got == ['a', 'b']
    assert node.error_counts == {'callback_failed': 1}


def test_closed_inputs_are_counted_and_not_processed(ros):
    from std_msgs.msg import String

    got = []
    node = ros.add(ToyNode(context=ros.context))
    node.create_subscription(String, 'text_in', got.append, 10)
    pub = ros.node('text_source').create_publisher(String, 'text_in', 10)
    assert ros.spin_until(lambda: pub.get_subscription_count() == 1)
    pub.publish(String(data='before'))
    assert ros.spin_until(lambda: node.input_counts['/text_in'] == 1)
    node.close_inputs()
    pub.publish(String(data='after'))
    assert ros.spin_until(lambda: node.input_counts['/text_in'] == 2)
    assert [m.data for m in got] == ['before']


def test_nodes_sharing_one_clock_read_the_ticks_it_receives(ros):
    """Replay gives the graph one /clock subscription: every attached node's clock reads each
    tick as soon as the subscriber's subscription takes it, and the others subscribe to nothing."""
    from rosgraph_msgs.msg import Clock

    from pedsem_ros.replay.clock import SharedSimClock

    source = ros.add(ToyNode(context=ros.context))
    followers = [ros.add(PedsemNode(f'follower_{i}', context=ros.context)) for i in range(2)]
    clock = SharedSimClock(source)
    for node in followers:
        clock.attach(node)
        clock.attach(node)   # twice: nothing more happens
    assert source.subscribed_topics == ['/clock'] and all(n.subscribed_topics == [] for n in followers)
    ticker = ros.node('ticker')
    clock_pub = ticker.create_publisher(Clock, '/clock', 10)
    assert ros.spin_until(lambda: clock_pub.get_subscription_count() >= 1)
    assert ros.node('counter').count_subscribers('/clock') == 1
    for seconds in (3, 7, 12):
        msg = Clock()
        msg.clock.sec = seconds
        clock_pub.publish(msg)
        assert ros.spin_until(lambda: source.get_clock().now().nanoseconds == seconds * 10**9)
        assert [n.get_clock().now().nanoseconds for n in followers] == [seconds * 10**9] * 2
    assert source.io_snapshot()[0] == {'/clock': 3}


def test_a_shared_clock_refuses_nodes_with_a_clock_subscription_of_their_own(ros):
    from pedsem_ros.replay.clock import SharedSimClock

    sim = [Parameter('use_sim_time', value=True)]
    a, b = (ros.add(PedsemNode(name, context=ros.context)) for name in 'ab')
    own = ros.add(PedsemNode('own', context=ros.context, parameter_overrides=sim))
    with pytest.raises(ValueError, match='use_sim_time'):
        SharedSimClock(own)
    clock = SharedSimClock(a)
    with pytest.raises(ValueError, match='use_sim_time'):
        clock.attach(own)
    clock.attach(b)
    assert a.subscribed_topics == ['/clock'] and b.subscribed_topics == [] and own.subscribed_topics == ['/clock']
