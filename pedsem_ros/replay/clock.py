"""Simulated time for every node of a replay, from one ``/clock`` subscription.

rclpy gives each node with ``use_sim_time`` its own ``/clock`` subscription: in a sensor replay
of six nodes, a third of all callbacks were clock ticks. Here the nodes run without
``use_sim_time`` (so their own time sources stay off and subscribe to nothing), and one
:class:`rclpy.time_source.TimeSource`, attached to one node, subscribes once and sets the clock
of every node attached to it, in the same callback. Only rclpy's public ``TimeSource`` API is
used (``attach_node``, ``ros_time_is_active``, ``attach_clock``).
"""
from __future__ import annotations

from rclpy.node import Node
from rclpy.time_source import USE_SIM_TIME_NAME, TimeSource

__all__ = ['SharedSimClock']


def _own_sim_time(node: Node) -> bool:
    return node.has_parameter(USE_SIM_TIME_NAME) and bool(node.get_parameter(USE_SIM_TIME_NAME).value)


class SharedSimClock:
    """One ``/clock`` subscription, on ``subscriber``, sets the clocks of the :meth:`attach`-ed nodes.

    A node with ``use_sim_time`` set is refused: its own subscription would set its clock too.
    The nodes' ``use_sim_time`` parameter stays false; their clocks read simulated time all the same.
    """

    def __init__(self, subscriber: Node) -> None:
        if _own_sim_time(subscriber):
            raise ValueError(f'{subscriber.get_name()} has use_sim_time set: it has a /clock subscription already')
        self.source = TimeSource(node=subscriber)
        self.source.ros_time_is_active = True   # subscribes to /clock on the subscriber
        self.attach(subscriber)

    def attach(self, node: Node) -> None:
        """``node``'s clock reads the simulated time this source receives."""
        if _own_sim_time(node):
            raise ValueError(f'{node.get_name()} has use_sim_time set: its own /clock subscription would '
                             'set its clock as well')
        self.source.attach_clock(node.get_clock())
