"""geometry_msgs poses as planar poses: known yaws, normalisation, refusals."""
import math

import numpy as np
import pytest
from geometry_msgs.msg import Pose

from pedsem_ros.conversions.poses import PoseMessageError, planar_pose
from pedsem_ros.core.geometry import yaw_to_quaternion


def _pose(x, y, q):
    m = Pose()
    m.position.x, m.position.y = x, y
    m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w = (float(v) for v in q)
    return m


@pytest.mark.parametrize('yaw', [0.0, 0.5, -2.0, math.pi - 1e-9, -math.pi / 2])
def test_yaw_round_trips_through_the_quaternion(yaw):
    pose = planar_pose(_pose(1.5, -2.0, yaw_to_quaternion(yaw)))
    assert (pose.x, pose.y) == (1.5, -2.0)
    assert pose.yaw == pytest.approx(yaw, abs=1e-9)


def test_an_unnormalised_quaternion_gives_the_same_yaw():
    q = 3.0 * np.asarray(yaw_to_quaternion(0.7))
    assert planar_pose(_pose(0.0, 0.0, q)).yaw == pytest.approx(0.7, abs=1e-12)


@pytest.mark.parametrize('x,q', [(0.0, (0, 0, 0, 0)), (float('nan'), (0, 0, 0, 1)), (0.0, (0, 0, float('inf'), 1))])
def test_unusable_poses_are_refused(x, q):
    with pytest.raises(PoseMessageError):
        planar_pose(_pose(x, 0.0, q))
