"""Marker builders: points, poses and ids land where the inputs say (no ROS graph needed)."""
import math

import numpy as np
from visualization_msgs.msg import Marker

from pedsem_ros.conversions import markers


def test_sphere_list_keeps_every_point_and_pads_z():
    planar = markers.sphere_list(np.array([[1.0, 2.0], [3.5, -4.0]]), 'map', scale=0.5)
    assert [(p.x, p.y, p.z) for p in planar.points] == [(1.0, 2.0, 0.0), (3.5, -4.0, 0.0)]
    assert planar.scale.x == planar.scale.y == planar.scale.z == 0.5
    spatial = markers.sphere_list([[1.0, 2.0, 3.0]], 'map')
    assert [(p.x, p.y, p.z) for p in spatial.points] == [(1.0, 2.0, 3.0)]


def test_sphere_list_of_no_points_is_an_empty_marker():
    for empty in ([], np.zeros((0, 2)), np.zeros((0, 3))):
        marker = markers.sphere_list(empty, 'base_link')
        assert marker.points == [] and marker.header.frame_id == 'base_link'


def test_arrows_point_along_their_angles():
    angles = np.array([0.0, math.pi / 2, -3.0])
    out = markers.arrows(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, -1.0]]), angles, [1.0, 0.0, 2.5], 'odom', first_id=7)
    assert [m.id for m in out] == [7, 8, 9]
    for m, angle in zip(out, angles):
        q = m.pose.orientation
        assert math.isclose(2.0 * math.atan2(q.z, q.w), angle, abs_tol=1e-12)
    assert [m.scale.x for m in out] == [1.0, 1e-3, 2.5]   # a zero length is drawn at 1 mm


def test_marker_array_leads_with_delete_all_when_replacing():
    spheres = markers.sphere_list([[0.0, 0.0]], 'map')
    replaced = markers.marker_array([spheres], 'map')
    assert [m.action for m in replaced.markers] == [Marker.DELETEALL, Marker.ADD]
    assert len(markers.marker_array([spheres], 'map', replace=False).markers) == 1
