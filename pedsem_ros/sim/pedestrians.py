"""Simulated pedestrians: a walking network derived from the world, and a crowd that walks it.

**Network.** Every walkway, crossing and footpath of the world is sampled every metre; samples
along a way are joined in order, and samples of different ways closer than 1.3 m are joined too
(unless the link would cross a building), so that footpaths meet walking margins, margins meet
crossings and margins meet each other at junctions. A second graph adds *jaywalk* links straight
(or diagonally) across each road between its two walking margins, away from the crossings.

**Demand.** A pedestrian starts at a footpath's outer end (a building door or a gate) and walks
to another one along the shortest path. Origin–destination pairs are drawn with probability
proportional to ``weight_o * weight_d * exp(-length / route_length_scale)``, so pedestrians
leave and enter buildings, enter the road region at entrances, walk along the road edges and
cross at crossings, in both directions. Arrivals are a Poisson process.

**Motion.** Each pedestrian has a preferred speed drawn from a normal distribution (1.3 m/s,
s.d. 0.2 by default, clipped to [0.6, 2.2]) with slow fluctuations (AR(1), 5 %), and a lateral
wander about the way's centre line (a twice-filtered AR(1), s.d. 0.15 m, 4 s) that is kept inside
the way (half its width less 0.25 m) and fades out at the doors. Some arrive in groups of two or
three walking side by side or one behind; a share stands still for minutes at a point of its
route in the road region; jaywalkers use the jaywalk graph and cross off the crossings.

All randomness comes from one ``numpy.random.Generator`` seeded explicitly: the same seed gives
the same crowd. The crowd is simulated for every agent at once (vectorised over all samples).
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.signal import lfilter
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.spatial import cKDTree

from .body import PeopleState, gait_phase_rate
from .geom2d import polygon_edges, polyline_lengths, resample_polyline, segments_intersect
from .world import World, WorldError

__all__ = ['PedestrianParams', 'PedestrianNetwork', 'Route', 'Crowd', 'CrowdPlan', 'plan_crowd', 'expand_crowd',
           'simulate_crowd',
           'WALKING', 'STANDING', 'JAYWALKING']

WALKING, STANDING, JAYWALKING = 0, 1, 2


@dataclasses.dataclass
class PedestrianParams:
    """Crowd parameters (units in the names; rates per minute of simulated time).

    ``arrival_rate_per_min`` counts arrivals of walking parties (a group counts once);
    ``*_fraction`` are shares of those arrivals. ``standing_duration_s`` is the range of a
    uniform draw.
    """

    arrival_rate_per_min: float = 6.0
    group_fraction: float = 0.2
    standing_fraction: float = 0.06
    standing_duration_s: tuple[float, float] = (60.0, 400.0)
    jaywalker_fraction: float = 0.08
    speed_mean: float = 1.3
    speed_std: float = 0.2
    speed_min: float = 0.6
    speed_max: float = 2.2
    group_speed_factor: float = 0.92
    speed_fluctuation: float = 0.05
    speed_fluctuation_time_s: float = 10.0
    wander_std: float = 0.15
    wander_time_s: float = 4.0
    route_length_scale: float = 150.0
    stature_mean: float = 1.72
    stature_std: float = 0.08

    def __post_init__(self) -> None:
        checks = {
            'arrival_rate_per_min': self.arrival_rate_per_min >= 0.0,
            'group_fraction': 0.0 <= self.group_fraction <= 1.0,
            'standing_fraction': 0.0 <= self.standing_fraction <= 1.0,
            'jaywalker_fraction': 0.0 <= self.jaywalker_fraction <= 1.0,
            'standing_fraction + jaywalker_fraction': self.standing_fraction + self.jaywalker_fraction <= 1.0,
            'speed_mean': self.speed_min <= self.speed_mean <= self.speed_max,
            'speed_std': self.speed_std >= 0.0,
            'speed_min': 0.1 <= self.speed_min <= self.speed_max,
            'standing_duration_s': 0.0 <= self.standing_duration_s[0] <= self.standing_duration_s[1],
            'wander_std': self.wander_std >= 0.0,
            'wander_time_s': self.wander_time_s > 0.0,
            'speed_fluctuation_time_s': self.speed_fluctuation_time_s > 0.0,
            'route_length_scale': self.route_length_scale > 0.0,
        }
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f'invalid pedestrian parameters: {bad} ({self})')
        self.standing_duration_s = tuple(float(v) for v in self.standing_duration_s)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None, **overrides: Any) -> PedestrianParams:
        """Build from a world's ``pedestrians:`` section plus keyword overrides (unknown keys rejected)."""
        merged = dict(values or {})
        merged.update({k: v for k, v in overrides.items() if v is not None})
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(merged) - names)
        if unknown:
            raise ValueError(f'unknown pedestrian parameter(s) {unknown}; known: {sorted(names)}')
        return cls(**merged)


@dataclasses.dataclass(frozen=True, eq=False)
class Route:
    """A walking route: dense polyline (every 0.25 m), its stations, left normals, the lateral
    room on each side (m) and a jaywalk flag per point."""

    origin: int
    destination: int
    points: np.ndarray
    s: np.ndarray
    normals: np.ndarray
    room: np.ndarray
    jaywalk: np.ndarray
    in_region: np.ndarray

    @property
    def length(self) -> float:
        return float(self.s[-1])


class PedestrianNetwork:
    """The walking graph of a world (see the module docstring) with cached shortest routes."""

    NODE_SPACING = 1.0
    LINK_RADIUS = 1.3
    JAYWALK_MAX_SKEW = 4.0       # m along the road between the two ends of a jaywalk link
    JAYWALK_CROSSING_CLEARANCE = 10.0  # m from a crossing within which nobody jaywalks

    def __init__(self, world: World) -> None:
        self.world = world
        nodes, way_of, room, kind = [], [], [], []
        edges: list[tuple[int, int]] = []
        self.way_nodes: dict[str, np.ndarray] = {}
        self.way_kind: dict[str, str] = {}
        count = 0
        for way_kind, way_id, line, width in world.pedestrian_ways():
            pts = resample_polyline(line, self.NODE_SPACING)
            idx = np.arange(count, count + len(pts))
            nodes.append(pts)
            way_of.extend([way_id] * len(pts))
            room.append(np.full(len(pts), max(0.0, width / 2.0 - 0.25)))
            kind.extend([way_kind] * len(pts))
            edges.extend(zip(idx[:-1], idx[1:]))
            self.way_nodes[way_id] = idx
            self.way_kind[way_id] = way_kind
            count += len(pts)
        if count == 0:
            raise WorldError(f'world {world.name!r} has no walkways, crossings or footpaths')
        self.nodes = np.vstack(nodes)
        self.node_way = np.array(way_of)
        self.node_room = np.concatenate(room)
        self.node_kind = np.array(kind)
        self.node_in_region = world.signed_distance(self.nodes) <= world.region_margin
        # links between different ways that come close, unless they would cross a building wall
        pairs = cKDTree(self.nodes).query_pairs(self.LINK_RADIUS, output_type='ndarray')
        pairs = pairs[self.node_way[pairs[:, 0]] != self.node_way[pairs[:, 1]]]
        if len(pairs) and world.buildings:
            walls_a = np.vstack([polygon_edges(b.polygon)[0] for b in world.buildings.values()])
            walls_b = np.vstack([polygon_edges(b.polygon)[1] for b in world.buildings.values()])
            blocked = segments_intersect(self.nodes[pairs[:, 0]], self.nodes[pairs[:, 1]], walls_a, walls_b).any(axis=1)
            pairs = pairs[~blocked]
        edges.extend(map(tuple, pairs))
        edges_arr = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
        self.graph = self._matrix(edges_arr)
        self.jaywalk_edges = self._jaywalk_edges()
        all_edges = np.vstack([edges_arr, self.jaywalk_edges]) if len(self.jaywalk_edges) else edges_arr
        self.jaywalk_graph = self._matrix(all_edges)
        self._jay_set = {tuple(e) for e in self.jaywalk_edges} | {tuple(e[::-1]) for e in self.jaywalk_edges}
        # origins and destinations: the outer end of every footpath
        self.endpoints = [f.id for f in world.footpaths.values()]
        if len(self.endpoints) < 2:
            raise WorldError(f'world {world.name!r} needs at least two footpaths (origins/destinations)')
        self.endpoint_nodes = np.array([self.way_nodes[f][0] for f in self.endpoints])
        self.endpoint_weights = np.array([world.footpaths[f].weight for f in self.endpoints])
        n_comp, labels = connected_components(self.graph, directed=False)
        comp = labels[self.endpoint_nodes]
        main = np.bincount(comp).argmax()
        cut_off = [f for f, c in zip(self.endpoints, comp) if c != main]
        if cut_off:
            raise WorldError(f'footpaths {cut_off} are not connected to the rest of the walking network')
        self.distances, self.predecessors = dijkstra(self.graph, indices=self.endpoint_nodes, return_predecessors=True)
        self.jay_distances, self.jay_predecessors = dijkstra(self.jaywalk_graph, indices=self.endpoint_nodes,
                                                             return_predecessors=True)
        self._routes: dict[tuple[int, int, bool], Route] = {}

    def _matrix(self, edges: np.ndarray):
        a, b = edges[:, 0], edges[:, 1]
        w = np.hypot(*(self.nodes[a] - self.nodes[b]).T) + 1e-6
        n = len(self.nodes)
        m = coo_matrix((np.concatenate([w, w]), (np.concatenate([a, b]), np.concatenate([b, a]))), shape=(n, n))
        return m.tocsr()

    def _jaywalk_edges(self) -> np.ndarray:
        """Links across each road between nodes of its left and right walkways, off the crossings."""
        world = self.world
        out = []
        for road in world.roads.values():
            left = [w for w in world.walkways.values() if w.road == road.id and w.side == 'left' and w.offset > 0]
            right = [w for w in world.walkways.values() if w.road == road.id and w.side == 'right' and w.offset > 0]
            if not left or not right:
                continue
            crossings = np.array([c.station for c in world.crossings.values() if c.road == road.id])
            li = np.concatenate([self.way_nodes[w.id] for w in left])
            ri = np.concatenate([self.way_nodes[w.id] for w in right])
            ls, _, _ = road.curve.station_and_offset(self.nodes[li])
            rs, _, _ = road.curve.station_and_offset(self.nodes[ri])
            # every second node is enough for a choice of jaywalking points
            li, ls = li[::2], ls[::2]
            diff = np.abs(ls[:, None] - rs[None, :])
            ok = diff <= self.JAYWALK_MAX_SKEW
            if len(crossings):
                far_l = np.min(np.abs(ls[:, None] - crossings[None, :]), axis=1) > self.JAYWALK_CROSSING_CLEARANCE
                far_r = np.min(np.abs(rs[:, None] - crossings[None, :]), axis=1) > self.JAYWALK_CROSSING_CLEARANCE
                ok &= far_l[:, None] & far_r[None, :]
            ii, jj = np.nonzero(ok)
            out.append(np.column_stack([li[ii], ri[jj]]))
        return np.vstack(out) if out else np.zeros((0, 2), dtype=np.int64)

    # -- routes ------------------------------------------------------------------------------------
    def route_lengths(self, jaywalk: bool = False) -> np.ndarray:
        """Shortest route lengths (m) between endpoints, ``(n_endpoints, n_endpoints)`` (inf if none)."""
        d = self.jay_distances if jaywalk else self.distances
        return d[:, self.endpoint_nodes]

    def uses_jaywalk(self) -> np.ndarray:
        """Boolean ``(n, n)``: does the jaywalk-graph route between two endpoints use a jaywalk link?"""
        return self.route_lengths(True) < self.route_lengths(False) - 1e-3

    def route(self, origin: int, destination: int, jaywalk: bool = False) -> Route:
        """The (cached) route from endpoint ``origin`` to endpoint ``destination`` (indices)."""
        key = (origin, destination, jaywalk)
        if key in self._routes:
            return self._routes[key]
        pred = (self.jay_predecessors if jaywalk else self.predecessors)[origin]
        target = self.endpoint_nodes[destination]
        if pred[target] < 0 and target != self.endpoint_nodes[origin]:
            raise WorldError(f'no route from {self.endpoints[origin]} to {self.endpoints[destination]}')
        chain = [target]
        while chain[-1] != self.endpoint_nodes[origin]:
            chain.append(pred[chain[-1]])
        chain = np.array(chain[::-1])
        jay_edge = np.array([(a, b) in self._jay_set for a, b in zip(chain[:-1], chain[1:])] + [False])
        pts = self.nodes[chain]
        s_nodes = polyline_lengths(pts)
        dense = resample_polyline(pts, 0.25)
        s_dense = polyline_lengths(dense)
        # smooth the corners (moving average over +-1 m), keeping the ends fixed
        k = 4
        if len(dense) > 2 * k + 1:
            kernel = np.ones(2 * k + 1) / (2 * k + 1)
            padded = np.vstack([np.repeat(dense[:1], k, axis=0), dense, np.repeat(dense[-1:], k, axis=0)])
            smooth = np.column_stack([np.convolve(padded[:, 0], kernel, 'valid'),
                                      np.convolve(padded[:, 1], kernel, 'valid')])
            w = np.clip(np.minimum(s_dense, s_dense[-1] - s_dense) / 1.5, 0.0, 1.0)[:, None]
            dense = (1.0 - w) * dense + w * smooth
            dense = resample_polyline(dense, 0.25)
        s = polyline_lengths(dense)
        # per-point lateral room and jaywalk flag, from the nearest node of the chain
        frac = np.interp(s / max(s[-1], 1e-9), s_nodes / max(s_nodes[-1], 1e-9), np.arange(len(chain)))
        lo = np.floor(frac).astype(int)
        hi = np.minimum(lo + 1, len(chain) - 1)
        room = np.minimum(self.node_room[chain[lo]], self.node_room[chain[hi]])
        jay = jay_edge[lo]
        room = np.where(jay, np.minimum(room, 0.3), room)
        d = np.gradient(dense, axis=0)
        d /= np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)[:, None]
        normals = np.column_stack([-d[:, 1], d[:, 0]])
        in_region = self.node_in_region[chain[lo]] & self.node_in_region[chain[hi]]
        r = Route(origin, destination, dense, s, normals, room, jay, in_region)
        self._routes[key] = r
        return r

    def od_probabilities(self, length_scale: float, jaywalk: bool = False) -> np.ndarray:
        """Origin–destination probabilities ``(n, n)`` of the gravity model (see the module docstring)."""
        lengths = self.route_lengths(jaywalk)
        w = self.endpoint_weights
        p = w[:, None] * w[None, :] * np.exp(-np.where(np.isfinite(lengths), lengths, np.inf) / length_scale)
        np.fill_diagonal(p, 0.0)
        if jaywalk:
            p = p * self.uses_jaywalk()
        total = p.sum()
        return p / total if total > 0 else p


# ---- the crowd -----------------------------------------------------------------------------------------
def _segment_ids(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Segment index and segment start of every sample of concatenated segments of ``counts``."""
    counts = np.asarray(counts, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    seg = np.repeat(np.arange(len(counts)), counts)
    return seg, starts


def _ar1(noise: np.ndarray, a: float, counts: np.ndarray) -> np.ndarray:
    """AR(1) ``x_k = a x_{k-1} + sqrt(1-a^2) e_k`` over concatenated segments of lengths ``counts``.

    Each segment restarts from the stationary distribution (unit variance). Vectorised: one
    ``lfilter`` over everything, then the carry-over from the previous segment (which decays as
    ``a^k``) is subtracted.
    """
    seg, starts = _segment_ids(counts)
    e = noise * math.sqrt(1.0 - a * a)
    e[starts] = noise[starts]
    x = lfilter([1.0], [1.0, -a], e)
    first = starts[seg]
    k = np.arange(len(x)) - first
    carry = np.where(first > 0, x[np.maximum(first - 1, 0)], 0.0)
    return x - carry * a ** (k + 1)


def _segment_cumsum(values: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Exclusive cumulative sum restarted at each segment (the first value of a segment is 0)."""
    seg, starts = _segment_ids(counts)
    c = np.cumsum(values)
    base = np.concatenate([[0.0], c])[starts][seg]
    return c - base - values


@dataclasses.dataclass
class Crowd:
    """Simulated pedestrians: per-agent arrays and their samples on a common time grid.

    Agent arrays (length A): ``agent_id``, ``group_id`` (agents walking together share it),
    ``agent_kind`` (0 walker, 1 stander, 2 jaywalker), ``t0`` and ``t1`` (first and last sample
    time, s), ``offset`` and ``count`` (their samples), ``stature`` (m), ``speed`` (preferred, m/s),
    ``origin`` and ``destination`` (footpath ids).
    Sample arrays (length N): ``t`` (s), ``xy`` (m, map), ``velocity`` (m/s), ``heading`` (rad),
    ``phase`` (gait, rad), ``state`` (0 walking, 1 standing, 2 jaywalking).
    """

    dt: float
    agent_id: np.ndarray
    group_id: np.ndarray
    agent_kind: np.ndarray
    t0: np.ndarray
    t1: np.ndarray
    offset: np.ndarray
    count: np.ndarray
    stature: np.ndarray
    speed: np.ndarray
    origin: np.ndarray
    destination: np.ndarray
    t: np.ndarray
    xy: np.ndarray
    velocity: np.ndarray
    heading: np.ndarray
    phase: np.ndarray
    state: np.ndarray

    def __len__(self) -> int:
        return len(self.agent_id)

    def samples_of(self, index: int) -> slice:
        """Sample slice of the agent at position ``index``."""
        return slice(int(self.offset[index]), int(self.offset[index] + self.count[index]))

    def agent_of_sample(self) -> np.ndarray:
        """Agent position of every sample, ``(N,)``."""
        return np.repeat(np.arange(len(self.agent_id)), self.count)

    def state_at(self, t: float) -> PeopleState:
        """Everybody present at time ``t`` (s), interpolated between samples."""
        active = np.flatnonzero((self.t0 <= t) & (self.t1 >= t))
        if len(active) == 0:
            return PeopleState.empty()
        f = (t - self.t0[active]) / self.dt
        k = np.minimum(np.floor(f).astype(np.int64), self.count[active] - 1)
        k1 = np.minimum(k + 1, self.count[active] - 1)
        w = np.clip(f - k, 0.0, 1.0)
        i0 = self.offset[active] + k
        i1 = self.offset[active] + k1
        xy = (1.0 - w)[:, None] * self.xy[i0] + w[:, None] * self.xy[i1]
        vel = (1.0 - w)[:, None] * self.velocity[i0] + w[:, None] * self.velocity[i1]
        dh = np.angle(np.exp(1j * (self.heading[i1] - self.heading[i0])))
        heading = np.angle(np.exp(1j * (self.heading[i0] + w * dh)))
        phase = (1.0 - w) * self.phase[i0] + w * self.phase[i1]
        state = np.where(w < 0.5, self.state[i0], self.state[i1])
        return PeopleState(self.agent_id[active], xy, vel, heading, phase, self.stature[active], state)


def _empty_crowd(dt: float) -> Crowd:
    z = np.zeros(0)
    zi = np.zeros(0, dtype=np.int64)
    return Crowd(dt, np.zeros(0, np.uint32), zi, np.zeros(0, np.uint8), z, z, zi, zi, z, z,
                 np.zeros(0, object), np.zeros(0, object), z, np.zeros((0, 2)), np.zeros((0, 2)), z, z,
                 np.zeros(0, np.uint8))


@dataclasses.dataclass
class CrowdPlan:
    """Who walks where and when (cheap), before any sample is drawn: see :func:`plan_crowd`.

    Party arrays (length n_parties, in arrival order): ``arrival`` (s), ``kind`` (0 walker,
    1 stander, 2 jaywalker), ``size``, ``origin``/``destination`` (endpoint indices), ``speed``
    (m/s), ``stand_s`` (m along the route), ``stand_duration`` (s), ``phase0``, ``route_of``.
    Agent arrays (length n_agents, grouped by party): ``agent_party``, ``agent_lateral`` (m),
    ``agent_lag`` (samples), ``agent_id``, ``agent_stature`` (m).
    """

    dt: float
    t_start: float
    t_end: float
    params: PedestrianParams
    network: PedestrianNetwork
    arrival: np.ndarray
    kind: np.ndarray
    size: np.ndarray
    origin: np.ndarray
    destination: np.ndarray
    speed: np.ndarray
    stand_s: np.ndarray
    stand_duration: np.ndarray
    phase0: np.ndarray
    route_of: np.ndarray
    route_length: np.ndarray
    route_base: np.ndarray
    table_s: np.ndarray
    table: dict
    agent_party: np.ndarray
    agent_lateral: np.ndarray
    agent_lag: np.ndarray
    agent_id: np.ndarray
    agent_stature: np.ndarray

    @property
    def n_parties(self) -> int:
        return len(self.arrival)


def plan_crowd(world: World, t_start: float, t_end: float, seed: int | np.random.Generator,
               params: PedestrianParams | None = None, dt: float = 0.1,
               network: PedestrianNetwork | None = None, warmup_s: float | None = None,
               first_agent_id: int = 1) -> CrowdPlan:
    """Draw the parties of ``[t_start - warmup_s, t_end]``: arrivals, kinds, groups, routes, speeds."""
    params = params or PedestrianParams.from_mapping(world.pedestrian_defaults)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    net = network or PedestrianNetwork(world)
    if warmup_s is None:
        lengths_all = net.route_lengths()
        warmup_s = float(np.max(lengths_all[np.isfinite(lengths_all)])) / params.speed_min \
            + params.standing_duration_s[1]
        warmup_s = min(warmup_s, 1800.0)
    span = (t_end - t_start) + warmup_s
    n_parties = int(rng.poisson(params.arrival_rate_per_min * span / 60.0))
    arrivals = np.sort(rng.uniform(t_start - warmup_s, t_end, n_parties))
    u = rng.random(n_parties)
    party_kind = np.where(u < params.standing_fraction, 1,
                          np.where(u < params.standing_fraction + params.jaywalker_fraction, 2, 0))
    is_group = (party_kind == 0) & (rng.random(n_parties) < params.group_fraction)
    size = np.where(is_group, rng.choice([2, 3], n_parties, p=[0.7, 0.3]), 1).astype(np.int64)
    p_walk = net.od_probabilities(params.route_length_scale, jaywalk=False).ravel()
    p_jay = net.od_probabilities(params.route_length_scale, jaywalk=True).ravel()
    n_end = len(net.endpoints)
    od = rng.choice(n_end * n_end, n_parties, p=p_walk)
    if p_jay.sum() > 0:
        jay_od = rng.choice(n_end * n_end, n_parties, p=p_jay)
        od = np.where(party_kind == 2, jay_od, od)
    else:
        party_kind = np.where(party_kind == 2, 0, party_kind)
    origin, destination = od // n_end, od % n_end
    speed = np.clip(rng.normal(params.speed_mean, params.speed_std, n_parties), params.speed_min, params.speed_max)
    speed = np.where(is_group, np.maximum(speed * params.group_speed_factor, params.speed_min), speed)
    stand_duration = rng.uniform(*params.standing_duration_s, n_parties)
    stand_u = rng.random(n_parties)
    phase0 = rng.uniform(0.0, 2.0 * np.pi, n_parties)
    # routes (cached per origin-destination pair) in one concatenated table
    keys = [(int(o), int(d), bool(k == 2)) for o, d, k in zip(origin, destination, party_kind)]
    route_keys = sorted(set(keys))
    routes = [net.route(*key) for key in route_keys]
    key_index = {key: i for i, key in enumerate(route_keys)}
    route_of = np.array([key_index[k] for k in keys], dtype=np.int64).reshape(-1)
    lengths = np.array([r.length for r in routes])
    base = np.concatenate([[0.0], np.cumsum(lengths + 1.0)])[:-1] if routes else np.zeros(0)
    table_s = np.concatenate([r.s + b for r, b in zip(routes, base)]) if routes else np.zeros(0)
    table = {name: (np.concatenate([getattr(r, name) for r in routes]) if routes else np.zeros(0))
             for name in ('points', 'normals', 'room', 'jaywalk')}
    # where standers stop: a random point of the route inside the road region
    stand_s = np.zeros(n_parties)
    for i in np.flatnonzero(party_kind == 1):
        r = routes[route_of[i]]
        cand = r.s[r.in_region]
        stand_s[i] = cand[int(stand_u[i] * len(cand))] if len(cand) else r.length * stand_u[i]
    # members: side by side (lateral offsets, m), the third one a step (0.9 m) behind
    agent_party = np.repeat(np.arange(n_parties), size)
    rank = np.arange(len(agent_party)) - np.repeat(np.cumsum(size) - size, size)
    lat_table = np.array([[0.0, 0.0, 0.0], [0.3, -0.3, 0.0], [0.35, -0.35, 0.0]])
    lag_table = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.9]])
    sz = size[agent_party] - 1
    agent_lateral = lat_table[sz, rank] if len(agent_party) else np.zeros(0)
    agent_lag = np.round(lag_table[sz, rank] / (speed[agent_party] * dt)).astype(np.int64) if len(agent_party) \
        else np.zeros(0, np.int64)
    n_agents = len(agent_party)
    return CrowdPlan(
        dt=dt, t_start=t_start, t_end=t_end, params=params, network=net, arrival=arrivals,
        kind=party_kind.astype(np.int64), size=size, origin=origin, destination=destination, speed=speed,
        stand_s=stand_s, stand_duration=stand_duration, phase0=phase0, route_of=route_of,
        route_length=lengths, route_base=base, table_s=table_s, table=table,
        agent_party=agent_party, agent_lateral=agent_lateral, agent_lag=agent_lag,
        agent_id=np.arange(first_agent_id, first_agent_id + n_agents, dtype=np.uint32),
        agent_stature=np.clip(rng.normal(params.stature_mean, params.stature_std, n_agents), 1.5, 1.98))


def expand_crowd(plan: CrowdPlan, parties: np.ndarray | None, seed: int | np.random.Generator) -> Crowd:
    """Draw the samples of the given parties (indices into the plan; all if ``None``).

    Agents that are gone before ``plan.t_start`` or arrive after ``plan.t_end`` are left out.
    """
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    params, dt, net = plan.params, plan.dt, plan.network
    parties = np.arange(plan.n_parties) if parties is None else np.asarray(parties, dtype=np.int64)
    if len(parties) == 0:
        return _empty_crowd(dt)
    kind = plan.kind[parties]
    speed = plan.speed[parties]
    L = plan.route_length[plan.route_of[parties]]
    n_stand = np.where(kind == 1, np.round(plan.stand_duration[parties] / dt).astype(np.int64), 0)
    # -- samples of each party's leader (members copy them with an offset) ------------------------
    count = np.ceil(L / (speed * dt) * 1.15).astype(np.int64) + n_stand + 10
    starts = np.concatenate([[0], np.cumsum(count)[:-1]]).astype(np.int64)
    total = int(count.sum())
    party = np.repeat(np.arange(len(parties)), count)
    k = np.arange(total) - starts[party]
    a_v = math.exp(-dt / params.speed_fluctuation_time_s)
    fluct = 1.0 + params.speed_fluctuation * _ar1(rng.standard_normal(total), a_v, count)
    k_stand = np.round(plan.stand_s[parties] / (speed * dt)).astype(np.int64)
    standing = (k >= k_stand[party]) & (k < (k_stand + n_stand)[party])
    step = np.where(standing, 0.0, speed[party] * np.clip(fluct, 0.5, 1.5) * dt)
    s = _segment_cumsum(step, count)
    a_w = math.exp(-dt / params.wander_time_s)
    wander = _ar1(_ar1(rng.standard_normal(total), a_w, count), a_w, count)
    # the twice-filtered AR(1) has variance (1 + a^2) / (1 - a^2); scale it to wander_std
    wander *= params.wander_std / math.sqrt((1.0 + a_w * a_w) / (1.0 - a_w * a_w))
    # a standing person keeps the place where they stopped, swaying by a few centimetres
    if np.any(standing):
        hold = wander[starts + np.minimum(k_stand, count - 1)]
        sway = 0.03 * _ar1(rng.standard_normal(total), math.exp(-dt / 2.0), count)
        wander = np.where(standing, hold[party] + sway, wander)
    # -- agents of these parties --------------------------------------------------------------
    local = np.full(plan.n_parties, -1, dtype=np.int64)
    local[parties] = np.arange(len(parties))
    agents = np.flatnonzero(local[plan.agent_party] >= 0)
    ag_party = local[plan.agent_party[agents]]
    n_agents = len(agents)
    t0 = np.round(plan.arrival[parties][ag_party] / dt) * dt + plan.agent_lag[agents] * dt
    a_count = count[ag_party]
    a_starts = np.concatenate([[0], np.cumsum(a_count)[:-1]]).astype(np.int64)
    n_total = int(a_count.sum())
    agent = np.repeat(np.arange(n_agents), a_count)
    src = starts[ag_party][agent] + (np.arange(n_total) - a_starts[agent])
    own_wander = params.wander_std * 0.3 * _ar1(rng.standard_normal(n_total), a_w, a_count)
    s_a = s[src]
    route_a = plan.route_of[parties][ag_party][agent]
    L_a = L[ag_party][agent]
    arrived = s_a >= L_a
    s_a = np.minimum(s_a, L_a)
    g = plan.route_base[route_a] + s_a
    table, table_s = plan.table, plan.table_s
    px = np.interp(g, table_s, table['points'][:, 0])
    py = np.interp(g, table_s, table['points'][:, 1])
    nx = np.interp(g, table_s, table['normals'][:, 0])
    ny = np.interp(g, table_s, table['normals'][:, 1])
    nn = np.maximum(np.hypot(nx, ny), 1e-9)
    nx, ny = nx / nn, ny / nn
    room = np.interp(g, table_s, table['room'])
    jay = np.interp(g, table_s, table['jaywalk'].astype(np.float64)) > 0.5
    taper = np.clip(np.minimum(s_a, L_a - s_a) / 2.0, 0.0, 1.0)
    is_single = (plan.size[parties][ag_party] == 1)[agent]
    lateral = plan.agent_lateral[agents][agent] + np.where(is_single, wander[src], 0.5 * wander[src] + own_wander)
    lim = room * taper
    lateral = np.clip(lateral, -lim, lim)
    xy = np.column_stack([px + nx * lateral, py + ny * lateral])
    # keep every sample up to (and including) the arrival at the destination
    first_arrival = np.minimum.reduceat(np.where(arrived, np.arange(n_total), n_total), a_starts)
    end = np.where(first_arrival < n_total, first_arrival, a_starts + a_count - 1)
    keep_count = end - a_starts + 1
    keep = np.arange(n_total) <= end[agent]
    # drop agents that are gone before t_start, or arrive after t_end
    t_sample = t0[agent] + (np.arange(n_total) - a_starts[agent]) * dt
    t1 = t0 + (keep_count - 1) * dt
    present = (t1 >= plan.t_start) & (t0 <= plan.t_end)
    keep &= present[agent]
    idx = np.flatnonzero(keep)
    if len(idx) == 0:
        return _empty_crowd(dt)
    agent_k = agent[idx]
    xy_k = xy[idx]
    new_count = np.bincount(agent_k, minlength=n_agents)[present]
    new_offset = np.concatenate([[0], np.cumsum(new_count)[:-1]]).astype(np.int64)
    n_kept = len(idx)
    seg_start = np.zeros(n_kept, dtype=bool)
    seg_start[new_offset] = True
    seg_end = np.zeros(n_kept, dtype=bool)
    seg_end[new_offset + new_count - 1] = True
    # velocities: central differences inside an agent's samples, one-sided at its ends
    diff = np.zeros_like(xy_k)
    diff[:-1] = (xy_k[1:] - xy_k[:-1]) / dt
    fwd = np.where(seg_end[:, None], 0.0, diff)
    back = np.zeros_like(xy_k)
    back[1:] = fwd[:-1]
    back = np.where(seg_start[:, None], 0.0, back)
    vel = np.where((seg_start | seg_end)[:, None], fwd + back, 0.5 * (fwd + back))
    speed_k = np.hypot(vel[:, 0], vel[:, 1])
    # heading: the walking direction, held while (nearly) still
    moving = speed_k > 0.2
    raw_heading = np.arctan2(vel[:, 1], vel[:, 0])
    last = np.maximum.accumulate(np.where(moving | seg_start, np.arange(n_kept), 0))
    heading = raw_heading[last]
    phase = plan.phase0[parties][ag_party][agent_k] + _segment_cumsum(gait_phase_rate(speed_k) * dt, new_count)
    state = np.where(standing[src[idx]], STANDING, np.where(jay[idx], JAYWALKING, WALKING)).astype(np.uint8)
    fp_ids = np.array(net.endpoints, dtype=object)
    pa = parties[ag_party][present]
    return Crowd(
        dt=dt, agent_id=plan.agent_id[agents][present], group_id=pa.astype(np.int64),
        agent_kind=plan.kind[pa].astype(np.uint8), t0=t0[present], t1=t1[present], offset=new_offset,
        count=new_count, stature=plan.agent_stature[agents][present], speed=plan.speed[pa],
        origin=fp_ids[plan.origin[pa]], destination=fp_ids[plan.destination[pa]],
        t=t_sample[idx], xy=xy_k, velocity=vel, heading=heading, phase=phase, state=state)


def simulate_crowd(world: World, t_start: float, t_end: float, seed: int | np.random.Generator,
                   params: PedestrianParams | None = None, dt: float = 0.1,
                   network: PedestrianNetwork | None = None, warmup_s: float | None = None,
                   first_agent_id: int = 1) -> Crowd:
    """Simulate the crowd of ``world`` over ``[t_start, t_end]`` (s) on a ``dt`` grid.

    Parties arrive from ``t_start - warmup_s`` on (by default long enough for the scene to be
    full at ``t_start``); agents that are gone before ``t_start`` are dropped. Deterministic for
    a given seed.
    """
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    plan = plan_crowd(world, t_start, t_end, rng, params, dt, network, warmup_s, first_agent_id)
    return expand_crowd(plan, None, rng)
