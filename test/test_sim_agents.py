"""Simulated pedestrians and vehicle: where and how they move, and the vehicle's odometry and localisation."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from pedsem_ros.core.geometry import Pose2D, wrap_angle
from pedsem_ros.sim.body import PeopleState, cross_sections, skeleton
from pedsem_ros.sim.pedestrians import (
    JAYWALKING,
    STANDING,
    WALKING,
    PedestrianNetwork,
    PedestrianParams,
    simulate_crowd,
)
from pedsem_ros.sim.vehicle import (
    LocalisationParams,
    plan_path,
    simulate_localisation,
    simulate_odometry,
    simulate_vehicle,
)
from pedsem_ros.sim.world import load_world


@pytest.fixture(scope='module')
def campus():
    return load_world('campus')


@pytest.fixture(scope='module')
def crowd(campus):
    params = PedestrianParams.from_mapping(campus.pedestrian_defaults, arrival_rate_per_min=12.0,
                                           standing_fraction=0.1, jaywalker_fraction=0.15)
    return simulate_crowd(campus, 0.0, 900.0, seed=3, params=params, dt=0.2)


def test_pedestrians_never_walk_through_buildings(campus, crowd):
    assert len(crowd) > 100
    assert not np.any(campus.inside_building(crowd.xy))
    # and never through clutter: every position keeps clear of poles, trees, bins and boxes
    outline = np.vstack([c.outline() for c in campus.clutter])
    d, _ = cKDTree(outline).query(crowd.xy)
    assert np.min(d) > 0.15


def test_walks_start_and_end_at_doors_or_gates(campus, crowd):
    starts_of = {f.id: f.route[0] for f in campus.footpaths.values()}
    complete = (crowd.t0 > 0.0) & (crowd.t1 < 900.0)   # whole walks inside the window
    for i in np.flatnonzero(complete)[:60]:
        sl = crowd.samples_of(i)
        first, last = crowd.xy[sl][0], crowd.xy[sl][-1]
        assert np.hypot(*(first - starts_of[crowd.origin[i]])) < 0.05
        assert np.hypot(*(last - starts_of[crowd.destination[i]])) < 0.05


def test_speeds_wander_and_both_directions(campus, crowd):
    walking = crowd.state == WALKING
    speed = np.hypot(*crowd.velocity[walking].T)
    assert 1.15 < np.median(speed) < 1.45
    assert 0.1 < np.std(crowd.speed) < 0.3              # natural spread of preferred speeds
    # along the north margin of area A people walk both ways, with lateral wander inside the strip
    w = campus.walkways['main_n']
    on = walking & (np.abs(crowd.xy[:, 1] - w.line[0, 1]) < 0.7) & (crowd.xy[:, 0] > 30) & (crowd.xy[:, 0] < 185)
    vx = crowd.velocity[on, 0]
    assert np.sum(vx > 0.5) > 200 and np.sum(vx < -0.5) > 200
    lateral = crowd.xy[on, 1] - w.line[0, 1]
    assert 0.05 < np.std(lateral) < 0.4
    assert np.max(np.abs(lateral)) <= w.width / 2.0


def test_standing_groups_and_jaywalkers(campus, crowd):
    # a share stands still for minutes
    standers = np.flatnonzero(crowd.agent_kind == 1)
    assert len(standers) >= 3
    longest = []
    for i in standers:
        st = crowd.state[crowd.samples_of(i)] == STANDING
        longest.append(st.sum() * crowd.dt)
        if st.any():
            xy = crowd.xy[crowd.samples_of(i)][st]
            assert np.ptp(xy[:, 0]) < 0.6 and np.ptp(xy[:, 1]) < 0.6   # standing means standing
    assert max(longest) >= 60.0
    # groups: members share the group id and stay within a couple of metres of each other
    ids, counts = np.unique(crowd.group_id, return_counts=True)
    groups = ids[counts > 1]
    assert len(groups) >= 5
    g = groups[0]
    members = np.flatnonzero(crowd.group_id == g)
    t = max(crowd.t0[members]) + 5.0
    state = crowd.state_at(t)
    pos = state.xy[np.isin(state.person_id, crowd.agent_id[members])]
    assert len(pos) == len(members)
    assert np.max(np.hypot(*(pos[:, None] - pos[None]).transpose(2, 0, 1))) < 2.5
    # jaywalkers cross the road away from the crossings
    jay = crowd.state == JAYWALKING
    assert jay.sum() > 50
    xy = crowd.xy[jay]
    assert np.mean(campus.on_road(xy)) > 0.9
    for c in campus.crossings.values():
        assert np.all(np.hypot(*(xy - c.centre).T) > 8.0)


def test_crowd_is_deterministic(campus):
    a = simulate_crowd(campus, 0.0, 120.0, seed=5, dt=0.2)
    b = simulate_crowd(campus, 0.0, 120.0, seed=5, dt=0.2)
    c = simulate_crowd(campus, 0.0, 120.0, seed=6, dt=0.2)
    np.testing.assert_array_equal(a.xy, b.xy)
    np.testing.assert_array_equal(a.agent_id, b.agent_id)
    assert len(a.xy) != len(c.xy) or not np.array_equal(a.xy, c.xy)


def test_network_routes_cross_at_crossings(campus):
    net = PedestrianNetwork(campus)
    # from the west side of the crossing in area B to the building across the road
    o = net.endpoints.index('fp_b_west')
    d = net.endpoints.index('fp_b_east')
    route = net.route(o, d)
    crossing = campus.crossings['b_crossing']
    assert np.any(crossing.contains(route.points))
    assert not np.any(route.jaywalk)


def test_body_cross_sections_and_gait():
    walker = PeopleState.single(0.0, 0.0, heading=0.0, speed=1.3, phase=np.pi / 2, stature=1.75)
    legs = cross_sections(walker, np.array([0.3]))
    assert len(legs.ellipses) == 2
    # two legs about 0.12 m across, split along the walking direction by the swing
    np.testing.assert_allclose(legs.ellipses[:, 2], legs.ellipses[:, 3])
    assert 0.05 < legs.ellipses[0, 2] < 0.07
    assert abs(legs.ellipses[0, 0] - legs.ellipses[1, 0]) > 0.3
    # at waist height a single torso (plus arms), wider than deep
    waist = cross_sections(walker, np.array([0.95]))
    torso = waist.ellipses[waist.part == 1]
    assert len(torso) == 1 and torso[0, 2] > torso[0, 3]
    # standing: legs together, no swing
    stander = PeopleState.single(0.0, 0.0, heading=0.0, speed=0.0, phase=np.pi / 2)
    legs = cross_sections(stander, np.array([0.3]))
    assert abs(legs.ellipses[0, 0] - legs.ellipses[1, 0]) < 1e-9
    joints = skeleton(walker)[0]
    assert abs(joints[0, 2] - 1.75) < 1e-9 and np.all(joints[:, 2] >= -1e-9)


def test_vehicle_drives_the_route(campus):
    truth = simulate_vehicle(campus, 0.0, 400.0, seed=1)
    assert np.all(truth.v >= -1e-6) and np.max(truth.v) <= 5.0 + 1e-6
    moving = truth.v > 0.1
    assert 2.0 < np.median(truth.v[moving]) <= 5.0
    assert np.any(truth.v < 0.01)                          # it stops
    turning = np.abs(truth.omega) > 0.2
    assert turning.mean() > 0.02                           # and turns
    # the whole golf cart (2.5 x 1.2 m) stays on the road
    c, s = np.cos(truth.yaw), np.sin(truth.yaw)
    for fx, fy in ((2.1, 0.6), (2.1, -0.6), (-0.4, 0.6), (-0.4, -0.6)):
        corner = np.column_stack([truth.x + fx * c - fy * s, truth.y + fx * s + fy * c])
        assert np.all(campus.on_road(corner))
    # keeps left: the left of the centreline on main_road when driving east
    east = (np.abs(wrap_angle(truth.yaw)) < 0.05) & (truth.x > 40) & (truth.x < 190)
    assert np.all(truth.y[east] > 40.0)
    path, curvature, closed = plan_path(campus)
    assert closed and np.max(np.abs(curvature)) < 1.0


def test_odometry_drifts_but_is_locally_accurate(campus):
    truth = simulate_vehicle(campus, 0.0, 300.0, seed=2)
    odom = simulate_odometry(truth, seed=3)
    assert np.allclose(np.diff(odom.t), 0.02)
    start = Pose2D(truth.x[0], truth.y[0], truth.yaw[0])
    # over one second the relative motion is accurate to a few centimetres
    i, j = 5000, 5050
    rel_true = Pose2D(truth.x[i], truth.y[i], truth.yaw[i]).inverse() @ Pose2D(truth.x[j], truth.y[j], truth.yaw[j])
    rel_odom = odom.pose(i).inverse() @ odom.pose(j)
    assert rel_true.distance_to(rel_odom) < 0.1
    # over minutes it drifts away from the truth
    end = start @ odom.pose(len(odom.t) - 1)
    assert np.hypot(end.x - truth.x[-1], end.y - truth.y[-1]) > 0.5


def test_localisation_noise_jumps_and_dropouts(campus):
    truth = simulate_vehicle(campus, 0.0, 1800.0, seed=4, rate_hz=10.0)
    loc = simulate_localisation(truth, seed=5, params=LocalisationParams(rate_hz=8.0))
    gaps = np.diff(loc.t)
    assert np.isclose(np.median(gaps), 1.0 / 8.0)
    assert len(loc.dropouts) >= 5 and gaps.max() >= 1.0      # dropouts
    x, y, yaw, _, _ = truth.sample(loc.t)
    err = np.hypot(loc.x - x, loc.y - y)
    calm = ~loc.jumping
    assert 0.05 < np.sqrt(np.mean(err[calm] ** 2)) < 0.2      # noise of the order of 0.1 m
    assert loc.jumping.sum() > 10 and np.median(err[loc.jumping]) > 0.4   # occasional jumps
