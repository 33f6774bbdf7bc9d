"""The quality of service replay gives every node's inputs (attached from outside the nodes).

Live, sensor inputs are best effort with shallow histories: the latest scan matters, an old one
may go. Replay must lose nothing: :func:`replay_input_qos`, passed to every node as its
``input_qos`` policy, makes each input reliable and at least :data:`REPLAY_INPUT_DEPTH` deep,
except the latched maps (depth 1, transient local: the latest wins by design).
"""
from __future__ import annotations

import copy

from rclpy.qos import QoSProfile, ReliabilityPolicy

from ..nodes.base import latched_map

__all__ = ['REPLAY_INPUT_DEPTH', 'replay_input_qos']

#: History depth of every replayed input: replay's bursts stay far below it (the player's
#: batches, the detector's helper running ahead, a tracker releasing held detections).
REPLAY_INPUT_DEPTH = 400


def replay_input_qos(profile: QoSProfile) -> QoSProfile:
    """``profile`` made reliable and at least :data:`REPLAY_INPUT_DEPTH` deep (a copy), or
    unchanged for a latched map."""
    if latched_map(profile) or (profile.reliability == ReliabilityPolicy.RELIABLE
                                and profile.depth >= REPLAY_INPUT_DEPTH):
        return profile
    profile = copy.copy(profile)
    profile.reliability = ReliabilityPolicy.RELIABLE
    profile.depth = max(profile.depth, REPLAY_INPUT_DEPTH)
    return profile
