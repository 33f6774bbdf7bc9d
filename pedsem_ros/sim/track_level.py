"""Track-level generator: hours of completed pedestrian tracks in ``map``, as the aggregator publishes them.

Instead of ray casting every sensor frame, this generator models what a detector and tracker
on the moving golf cart deliver, directly and vectorised, so that 10 hours of collection take
well under a minute:

1. **Who is seen.** The crowd of :mod:`pedsem_ros.sim.pedestrians` walks the campus while the
   vehicle drives its route. A person is in view when within ``sensor_range`` of the 4-layer
   scanner, inside its field of view and not behind a wall (line of sight against every static
   segment at least waist high); a person in view is detected with a probability that falls
   from ``detection_prob_near`` to ``detection_prob_far`` at full range.
2. **What the tracker makes of it.** Detections get range-dependent noise in ``base_link`` and
   are carried into ``map`` through the *estimated* vehicle pose (the localisation error of
   :func:`pedsem_ros.sim.vehicle.simulate_localisation`, with its jumps and dropouts, as the
   global-frame node would use it), then filtered by a constant-velocity alpha-beta filter.
   A track ends when its person goes unseen for more than ``max_gap_s``; tracks are also cut
   at random (``fragmentation_rate_per_min``) as identity losses; tracks with fewer than
   ``min_hits`` detections are never confirmed.
3. **Spurious tracks.** Clutter (poles, bins, trees) and ghosts in view give short erratic
   tracks. Their number is set so that the share of noisy tracks among all completed tracks
   is ``noisy_fraction`` (short fragments of real people count as noisy too).

Ground truth per track (:data:`pedsem_ros.sim.dataset.TRACK_LABEL_DTYPE`): the agent id
(-1 for spurious tracks), the true class and the direction group:

* ``static``: a real person standing for at least 80 % of the track, over ``static_min_duration_s``;
* ``moving``: a real person walking for more than half of the track, over
  ``moving_min_duration_s`` and ``moving_min_displacement`` m (true positions);
* ``noisy``: everything else (spurious tracks, short or mixed fragments);
* ``direction_group`` (moving tracks only, else -1): 0 or 1, the two opposite directions of the
  bidirectional property, relative to the nearest road link. Along a link (within 45 degrees)
  0 means "with the link's direction" (first control point towards the last); across a link 0
  means "towards its left". Each tuple votes with its path length; the majority wins.

Deterministic for a given seed.
"""
from __future__ import annotations

import dataclasses
import math
import shutil
import time as wallclock
from pathlib import Path
from typing import Any

import numpy as np

from ..core.grid import GridGeometry
from ..core.tracks import Track
from .dataset import TRACK_LABEL_DTYPE, prepare_output_dir, write_static_files, write_track_labels, write_walked_truth
from .geom2d import segments_intersect
from .pedestrians import JAYWALKING, STANDING, PedestrianNetwork, PedestrianParams, expand_crowd, plan_crowd
from .vehicle import LocalisationParams, VehicleParams, simulate_localisation, simulate_vehicle
from .walked_truth import WalkedTruth, WalkedTruthBuilder, observed_cells
from .world import World, load_world

__all__ = ['TrackSimParams', 'TrackRun', 'simulate_tracks', 'run_track_simulation', 'direction_groups',
           'generate_track_dataset', 'write_completed_tracks_bag', 'DEFAULT_START_TIME']

DEFAULT_START_TIME = 1_700_000_000.0


@dataclasses.dataclass
class TrackSimParams:
    """Parameters of the track-level generator (m, s, rad in degrees where named ``_deg``)."""

    rate_hz: float = 5.0                  # tracker output rate (samples per second of a track)
    sensor_range: float = 25.0            # detection range of the 4-layer scanner
    fov_deg: float = 100.0
    sensor_x: float = 1.95                # scanner position ahead of base_link
    min_range: float = 0.8
    detection_prob_near: float = 0.95
    detection_prob_far: float = 0.55
    occlusion: bool = True
    noise_base: float = 0.04              # detection noise s.d. at 0 m, m
    noise_per_metre: float = 0.004        # extra s.d. per metre of range
    max_gap_s: float = 1.0
    min_hits: int = 5
    fragmentation_rate_per_min: float = 1.5
    alpha: float = 0.6                    # alpha-beta filter gains
    beta: float = 0.2
    noisy_fraction: float = 0.30          # share of noisy tracks among all completed tracks
    spurious_clutter_share: float = 0.6   # spurious tracks that come from clutter (the rest: ghosts)
    spurious_duration_median_s: float = 1.6
    moving_min_duration_s: float = 3.0
    moving_min_displacement: float = 2.0
    static_min_duration_s: float = 5.0
    publish_delay_s: float = 0.5          # completed track published this long after its last point
    start_time: float = DEFAULT_START_TIME
    batch_parties: int = 600
    localisation: LocalisationParams = dataclasses.field(default_factory=LocalisationParams)
    vehicle: VehicleParams = dataclasses.field(default_factory=VehicleParams)
    pedestrians: dict[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        checks = {
            'rate_hz': 0.5 <= self.rate_hz <= 50.0, 'sensor_range': self.sensor_range > self.min_range,
            'fov_deg': 1.0 <= self.fov_deg <= 360.0,
            'detection_prob_near': 0.0 < self.detection_prob_near <= 1.0,
            'detection_prob_far': 0.0 <= self.detection_prob_far <= 1.0,
            'noisy_fraction': 0.0 <= self.noisy_fraction < 0.95, 'min_hits': self.min_hits >= 1,
            'max_gap_s': self.max_gap_s >= 0.0, 'alpha': 0.0 < self.alpha <= 1.0, 'beta': 0.0 <= self.beta < 2.0,
            'fragmentation_rate_per_min': self.fragmentation_rate_per_min >= 0.0,
            'spurious_clutter_share': 0.0 <= self.spurious_clutter_share <= 1.0,
        }
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f'invalid track-level parameters: {bad}')

    @classmethod
    def with_overrides(cls, base: TrackSimParams | None = None, **mix: Any) -> TrackSimParams:
        """A copy of ``base`` with keyword overrides; pedestrian parameters (``standing_fraction``,
        ``arrival_rate_per_min``, ...) go into ``pedestrians``."""
        out = dataclasses.replace(base or cls())
        ped_names = {f.name for f in dataclasses.fields(PedestrianParams)}
        own = {f.name for f in dataclasses.fields(cls)}
        peds = dict(out.pedestrians)
        changes = {}
        for key, value in mix.items():
            if value is None:
                continue
            if key in own:
                changes[key] = value
            elif key in ped_names:
                peds[key] = value
            else:
                raise ValueError(f'unknown track-level parameter {key!r}; known: {sorted(own | ped_names)}')
        changes['pedestrians'] = peds
        return dataclasses.replace(out, **changes)


@dataclasses.dataclass
class TrackRun:
    """Result of :func:`run_track_simulation`: tracks in ``map``, their labels, and run statistics."""

    tracks: list[Track]
    labels: np.ndarray
    duration_s: float
    seed: int
    params: TrackSimParams
    stats: dict[str, Any]
    walked: WalkedTruth | None = None        # where the pedestrians truly walked (``truth_geometry`` given)
    observed: np.ndarray | None = None       # bool cells in the sensor's range and field of view at some pose
    sensor_poses: np.ndarray | None = None   # (n, 3) x, y (m), yaw (rad) of the 4-layer scanner in map, 5 Hz

    def class_counts(self) -> dict[str, int]:
        return {c: int(np.sum(self.labels['true_class'] == c)) for c in ('moving', 'static', 'noisy')}


# ---- helpers ------------------------------------------------------------------------------------------
def _alpha_beta(z: np.ndarray, t: np.ndarray, starts: np.ndarray, counts: np.ndarray, alpha: float,
                beta: float) -> tuple[np.ndarray, np.ndarray]:
    """Constant-velocity alpha-beta filter over concatenated tracks (vectorised across tracks).

    ``z (N, 2)`` measurements at times ``t`` (s); tracks are the segments ``starts``/``counts``.
    Returns filtered positions and velocities ``(N, 2)``. The loop runs over the index within
    a track, each step updating every track that is that long.
    """
    x = np.zeros_like(z)
    v = np.zeros_like(z)
    order = np.argsort(-counts, kind='stable')
    sorted_counts = counts[order]
    sorted_starts = starts[order]
    x_state = z[sorted_starts].copy()
    # the velocity starts from the first two measurements (a tracker's two-point initialisation)
    nxt = np.minimum(sorted_starts + 1, sorted_starts + np.maximum(sorted_counts - 1, 0))
    dt0 = np.maximum(t[nxt] - t[sorted_starts], 1e-3)[:, None]
    v_state = np.where(sorted_counts[:, None] > 1, (z[nxt] - z[sorted_starts]) / dt0, 0.0)
    x[sorted_starts] = x_state
    v[sorted_starts] = v_state
    max_len = int(sorted_counts[0]) if len(counts) else 0
    n_active = len(counts)
    for k in range(1, max_len):
        while n_active and sorted_counts[n_active - 1] <= k:
            n_active -= 1
        idx = sorted_starts[:n_active] + k
        dt = np.maximum(t[idx] - t[idx - 1], 1e-3)[:, None]
        xs, vs = x_state[:n_active], v_state[:n_active]
        pred = xs + vs * dt
        r = z[idx] - pred
        xs = pred + alpha * r
        vs = vs + (beta / dt) * r
        x_state[:n_active], v_state[:n_active] = xs, vs
        x[idx], v[idx] = xs, vs
    return x, v


def direction_groups(world: World, xy: np.ndarray, v: np.ndarray, owner: np.ndarray, n_tracks: int) -> np.ndarray:
    """Direction group (0/1) of each track from its tuples (see the module docstring)."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    best = np.full(len(xy), np.inf)
    tangent = np.zeros((len(xy), 2))
    for road in world.roads.values():
        st, _, d = road.curve.station_and_offset(xy)
        _, t, _ = road.curve.at(st)
        closer = d < best
        best[closer] = d[closer]
        tangent[closer] = t[closer]
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    along = np.einsum('ij,ij->i', v, tangent)
    across = np.einsum('ij,ij->i', v, normal)
    sign = np.where(np.abs(along) >= np.abs(across), np.sign(along), np.sign(across))
    weight = np.hypot(v[:, 0], v[:, 1])
    votes = np.bincount(owner, weights=sign * weight, minlength=n_tracks)
    return np.where(votes >= 0.0, 0, 1).astype(np.int8)


def _wall_segments(world: World) -> np.ndarray:
    """Static segments tall enough to hide a person at waist height (buildings, vehicles, hedges)."""
    scene = world.static_scene()
    tall = scene.segment_z[:, 1] >= 1.0
    return scene.segments[tall]


def _occluded(sensor: np.ndarray, target: np.ndarray, walls: np.ndarray, chunk: int = 20000) -> np.ndarray:
    out = np.zeros(len(sensor), dtype=bool)
    if len(walls) == 0:
        return out
    for a in range(0, len(sensor), chunk):
        b = min(a + chunk, len(sensor))
        # only walls near the line of sight matter: prefilter by bounding boxes
        lo = np.minimum(sensor[a:b], target[a:b]).min(axis=0) - 1.0
        hi = np.maximum(sensor[a:b], target[a:b]).max(axis=0) + 1.0
        wl = np.minimum(walls[:, :2], walls[:, 2:])
        wh = np.maximum(walls[:, :2], walls[:, 2:])
        near = np.all((wh >= lo) & (wl <= hi), axis=1)
        if not np.any(near):
            continue
        w = walls[near]
        out[a:b] = segments_intersect(sensor[a:b], target[a:b], w[:, :2], w[:, 2:]).any(axis=1)
    return out


# ---- the generator -------------------------------------------------------------------------------------
def run_track_simulation(world: World | str, duration_s: float, seed: int = 0,
                         params: TrackSimParams | None = None, truth_geometry: GridGeometry | None = None,
                         **mix: Any) -> TrackRun:
    """Simulate ``duration_s`` seconds of collection; returns tracks, labels and statistics.

    With ``truth_geometry`` the run also returns the walked truth of every pedestrian (jaywalking
    excluded, :mod:`pedsem_ros.sim.walked_truth`) and the cells the scanner covered, on that grid.
    """
    if isinstance(world, (str, Path)):
        world = load_world(world)
    if not (duration_s > 0.0 and math.isfinite(duration_s)):
        raise ValueError(f'duration_s must be a positive number of seconds, got {duration_s!r}')
    p = TrackSimParams.with_overrides(params, **mix)
    streams = np.random.SeedSequence(int(seed)).spawn(8)
    rng = {n: np.random.default_rng(s) for n, s in
           zip(('plan', 'expand', 'vehicle', 'loc', 'detect', 'spurious', 'frag', 'spare'), streams)}
    dt = 1.0 / p.rate_hz
    t0 = p.start_time
    timers: dict[str, float] = {}
    clock = wallclock.perf_counter()

    def lap(name: str) -> None:
        nonlocal clock
        now = wallclock.perf_counter()
        timers[name] = timers.get(name, 0.0) + now - clock
        clock = now

    truth = simulate_vehicle(world, t0, duration_s, rng['vehicle'], p.vehicle, rate_hz=p.rate_hz)
    loc = simulate_localisation(truth, rng['loc'], p.localisation)
    # the map error of the pose the global-frame node uses at each step: the latest fix's error
    fix_x, fix_y, fix_yaw, _, _ = truth.sample(loc.t)
    ex_fix, ey_fix = loc.x - fix_x, loc.y - fix_y
    eyaw_fix = np.angle(np.exp(1j * (loc.yaw - fix_yaw)))
    last_fix = np.clip(np.searchsorted(loc.t, truth.t, side='right') - 1, 0, max(len(loc.t) - 1, 0))
    if len(loc.t):
        err = np.column_stack([ex_fix[last_fix], ey_fix[last_fix], eyaw_fix[last_fix]])
    else:
        err = np.zeros((len(truth.t), 3))
    cyaw, syaw = np.cos(truth.yaw), np.sin(truth.yaw)
    sensor_xy = np.column_stack([truth.x + p.sensor_x * cyaw, truth.y + p.sensor_x * syaw])
    lap('vehicle')
    ped_params = PedestrianParams.from_mapping(world.pedestrian_defaults, **p.pedestrians)
    network = PedestrianNetwork(world)
    plan = plan_crowd(world, t0, t0 + duration_s, rng['plan'], ped_params, dt, network)
    walls = _wall_segments(world) if p.occlusion else np.zeros((0, 4))
    half_fov = math.radians(p.fov_deg) / 2.0
    builder = None
    if truth_geometry is not None:
        builder = WalkedTruthBuilder(truth_geometry, world.signed_distance_grid(truth_geometry, far=world.region_margin + 1.0))
    lap('plan')
    det_parts: list[dict[str, np.ndarray]] = []
    for a in range(0, plan.n_parties, p.batch_parties):
        crowd = expand_crowd(plan, np.arange(a, min(a + p.batch_parties, plan.n_parties)), rng['expand'])
        if len(crowd.t) == 0:
            continue
        k = np.round((crowd.t - t0) / dt).astype(np.int64)
        inside = (k >= 0) & (k < len(truth.t))
        k = np.clip(k, 0, len(truth.t) - 1)
        rel = crowd.xy - sensor_xy[k]
        c, s = cyaw[k], syaw[k]
        bx = c * rel[:, 0] + s * rel[:, 1]
        by = -s * rel[:, 0] + c * rel[:, 1]
        r = np.hypot(bx, by)
        cand = inside & (r < p.sensor_range) & (r > p.min_range) & (np.abs(np.arctan2(by, bx)) < half_fov)
        idx = np.flatnonzero(cand)
        if len(idx) and p.occlusion:
            idx = idx[~_occluded(sensor_xy[k[idx]], crowd.xy[idx], walls)]
        p_det = p.detection_prob_near - (p.detection_prob_near - p.detection_prob_far) * (r[idx] / p.sensor_range) ** 2
        idx = idx[rng['detect'].random(len(idx)) < p_det]
        agent_pos = np.repeat(np.arange(len(crowd)), crowd.count)
        if builder is not None:
            builder.add(crowd.xy, crowd.agent_id[agent_pos], crowd.state != JAYWALKING)
        det_parts.append({
            'agent': crowd.agent_id[agent_pos[idx]].astype(np.int64), 'k': k[idx],
            'bx': bx[idx] + p.sensor_x, 'by': by[idx], 'r': r[idx],
            'xy': crowd.xy[idx], 'v': crowd.velocity[idx], 'standing': crowd.state[idx] == STANDING,
        })
    lap('visibility')
    det = {key: np.concatenate([d[key] for d in det_parts]) for key in det_parts[0]} if det_parts else None
    tracks_rows = []
    n_real = 0
    if det is not None and len(det['k']):
        order = np.lexsort((det['k'], det['agent']))
        det = {key: val[order] for key, val in det.items()}
        n = len(det['k'])
        gap = np.diff(det['k']) * dt > p.max_gap_s + 1e-9
        new_agent = np.diff(det['agent']) != 0
        frag = rng['frag'].random(n - 1) < p.fragmentation_rate_per_min / 60.0 * dt
        start = np.concatenate([[True], gap | new_agent | frag])
        tid = np.cumsum(start) - 1
        counts = np.bincount(tid)
        keep_track = counts >= p.min_hits
        keep = keep_track[tid]
        det = {key: val[keep] for key, val in det.items()}
        tid = np.cumsum(np.concatenate([[True], np.diff(tid[keep]) != 0])) - 1 if np.any(keep) else tid[:0]
        n_real = int(tid[-1] + 1) if len(tid) else 0
        if n_real:
            # measurement noise in base_link, then into map through the estimated vehicle pose
            sigma = p.noise_base + p.noise_per_metre * det['r']
            zb = np.column_stack([det['bx'], det['by']]) + rng['detect'].normal(0.0, 1.0, (len(tid), 2)) * sigma[:, None]
            kk = det['k']
            yaw_e = truth.yaw[kk] + err[kk, 2]
            ce, se = np.cos(yaw_e), np.sin(yaw_e)
            zx = truth.x[kk] + err[kk, 0] + ce * zb[:, 0] - se * zb[:, 1]
            zy = truth.y[kk] + err[kk, 1] + se * zb[:, 0] + ce * zb[:, 1]
            tracks_rows.append({'tid': tid, 't': t0 + kk * dt, 'z': np.column_stack([zx, zy]),
                                'agent': det['agent'], 'xy': det['xy'], 'v': det['v'], 'standing': det['standing']})
    lap('tracking')
    # -- labels of the real tracks ---------------------------------------------------------------------
    labels_real = np.zeros(0, dtype=TRACK_LABEL_DTYPE)
    if n_real:
        rows = tracks_rows[0]
        tid = rows['tid']
        counts = np.bincount(tid, minlength=n_real)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        ends = starts + counts - 1
        duration = rows['t'][ends] - rows['t'][starts]
        disp = np.hypot(*(rows['xy'][ends] - rows['xy'][starts]).T)
        stand_frac = np.bincount(tid, weights=rows['standing'].astype(float), minlength=n_real) / counts
        cls = np.full(n_real, 'noisy', dtype='U6')
        static = (stand_frac >= 0.8) & (duration >= p.static_min_duration_s)
        moving = (stand_frac < 0.5) & (duration >= p.moving_min_duration_s) & (disp >= p.moving_min_displacement)
        cls[static] = 'static'
        cls[moving] = 'moving'
        groups = direction_groups(world, rows['xy'], rows['v'], tid, n_real)
        labels_real = np.zeros(n_real, dtype=TRACK_LABEL_DTYPE)
        labels_real['agent_id'] = rows['agent'][starts]
        labels_real['true_class'] = cls
        labels_real['direction_group'] = np.where(moving, groups, -1)
    # -- spurious tracks ------------------------------------------------------------------------------------
    n_noisy_real = int(np.sum(labels_real['true_class'] == 'noisy'))
    f = p.noisy_fraction
    n_spurious = max(0, int(round((f * n_real - n_noisy_real) / (1.0 - f)))) if f > 0 else 0
    spur = _spurious_tracks(world, truth, err, sensor_xy, n_spurious, p, rng['spurious'], dt, t0) if n_spurious else None
    lap('spurious')
    # -- filter, order by completion, assign ids ----------------------------------------------------------------
    parts_t, parts_z, parts_tid = [], [], []
    if n_real:
        parts_t.append(tracks_rows[0]['t'])
        parts_z.append(tracks_rows[0]['z'])
        parts_tid.append(tracks_rows[0]['tid'])
    labels = labels_real
    if spur is not None:
        parts_t.append(spur['t'])
        parts_z.append(spur['z'])
        parts_tid.append(spur['tid'] + n_real)
        lab = np.zeros(spur['n'], dtype=TRACK_LABEL_DTYPE)
        lab['agent_id'] = -1
        lab['true_class'] = 'noisy'
        lab['direction_group'] = -1
        labels = np.concatenate([labels_real, lab])
    tracks: list[Track] = []
    if parts_t:
        t_all = np.concatenate(parts_t)
        z_all = np.concatenate(parts_z)
        tid_all = np.concatenate(parts_tid)
        order = np.lexsort((t_all, tid_all))
        t_all, z_all, tid_all = t_all[order], z_all[order], tid_all[order]
        n_tracks = int(tid_all.max()) + 1
        counts = np.bincount(tid_all, minlength=n_tracks)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        xf, vf = _alpha_beta(z_all, t_all, starts, counts, p.alpha, p.beta)
        end_t = t_all[starts + counts - 1]
        by_end = np.lexsort((np.arange(n_tracks), end_t))
        labels = labels[by_end]
        labels['track_id'] = np.arange(1, n_tracks + 1)
        for new_id, old in enumerate(by_end, start=1):
            a, b = starts[old], starts[old] + counts[old]
            tracks.append(Track(new_id, t_all[a:b], xf[a:b], vf[a:b]))
    lap('filter')
    stats = {'n_parties': plan.n_parties, 'n_agents': len(plan.agent_id), 'n_real_tracks': n_real,
             'n_spurious_tracks': n_spurious, 'tuples': int(sum(len(t) for t in tracks)),
             'vehicle_distance_m': float(truth.s[-1]),
             'localisation_jumps': int(np.sum(np.diff(loc.jumping.astype(int)) == 1)),
             'timings_s': timers}
    walked = observed = None
    if builder is not None:
        walked = builder.finish(world.entrance_merge_radius)
        observed = observed_cells(truth_geometry, sensor_xy, truth.yaw, p.sensor_range, math.radians(p.fov_deg), p.min_range)
        lap('walked truth')
    poses = np.column_stack([sensor_xy, truth.yaw])
    return TrackRun(tracks, labels, float(duration_s), int(seed), p, stats, walked, observed, poses)


def _spurious_tracks(world: World, truth, err: np.ndarray, sensor_xy: np.ndarray, n: int, p: TrackSimParams,
                     rng: np.random.Generator, dt: float, t0: float) -> dict[str, Any]:
    """Short erratic tracks from clutter in view and from ghosts (see the module docstring)."""
    n_steps = len(truth.t)
    dur = np.clip(rng.lognormal(math.log(p.spurious_duration_median_s), 0.6, n), 0.4, 10.0)
    length = np.maximum(np.round(dur / dt).astype(np.int64), p.min_hits)
    k0 = rng.integers(0, max(n_steps - int(length.max()) - 1, 1), n)
    half_fov = math.radians(p.fov_deg) / 2.0
    clutter = np.array([[c.x, c.y] for c in world.clutter]) if world.clutter else np.zeros((0, 2))
    # a source for each: a clutter item in view at the start, or a ghost point in view
    src = np.zeros((n, 2))
    yaw0 = truth.yaw[k0]
    use_clutter = rng.random(n) < p.spurious_clutter_share
    if len(clutter):
        rel = clutter[None, :, :] - sensor_xy[k0][:, None, :]
        r = np.hypot(rel[..., 0], rel[..., 1])
        bearing = np.abs(np.angle(np.exp(1j * (np.arctan2(rel[..., 1], rel[..., 0]) - yaw0[:, None]))))
        in_view = (r < p.sensor_range) & (r > p.min_range) & (bearing < half_fov)
        score = np.where(in_view, rng.random(in_view.shape), -1.0)
        pick = np.argmax(score, axis=1)
        has = in_view[np.arange(n), pick]
        use_clutter &= has
        src[use_clutter] = clutter[pick[use_clutter]]
    ghosts = ~use_clutter
    rr = p.min_range + (p.sensor_range - p.min_range) * np.sqrt(rng.random(n))
    aa = yaw0 + rng.uniform(-half_fov, half_fov, n)
    ghost_xy = sensor_xy[k0] + np.column_stack([rr * np.cos(aa), rr * np.sin(aa)])
    src[ghosts] = ghost_xy[ghosts]
    # samples: the source seen from the moving vehicle, with jitter and erratic drift
    tid = np.repeat(np.arange(n), length)
    kk = k0[tid] + (np.arange(len(tid)) - np.repeat(np.cumsum(length) - length, length))
    kk = np.minimum(kk, n_steps - 1)
    drift_speed = np.where(ghosts, rng.uniform(0.0, 2.5, n), rng.uniform(0.0, 0.4, n))
    heading = rng.uniform(-np.pi, np.pi, len(tid)) + np.repeat(rng.uniform(-np.pi, np.pi, n), length)
    step = drift_speed[tid][:, None] * dt * np.column_stack([np.cos(heading), np.sin(heading)])
    walk = np.cumsum(step, axis=0)
    first = np.repeat(np.cumsum(length) - length, length)
    walk -= walk[first] - step[first]
    jitter = rng.normal(0.0, 0.12, (len(tid), 2))
    target = src[tid] + walk + jitter
    # through the estimated vehicle pose, like every track
    rel = target - np.column_stack([truth.x[kk], truth.y[kk]])
    c, s = np.cos(truth.yaw[kk]), np.sin(truth.yaw[kk])
    bx, by = c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]
    yaw_e = truth.yaw[kk] + err[kk, 2]
    ce, se = np.cos(yaw_e), np.sin(yaw_e)
    z = np.column_stack([truth.x[kk] + err[kk, 0] + ce * bx - se * by, truth.y[kk] + err[kk, 1] + se * bx + ce * by])
    return {'n': n, 'tid': tid, 't': t0 + kk * dt, 'z': z}


def simulate_tracks(world: World | str, duration_s: float, seed: int = 0, params: TrackSimParams | None = None,
                    **mix: Any) -> tuple[list[Track], np.ndarray]:
    """``(tracks, labels)`` of ``duration_s`` seconds of collection (see :func:`run_track_simulation`).

    ``mix`` overrides :class:`TrackSimParams` fields (``noisy_fraction=0.3``, ``sensor_range=20``)
    and pedestrian parameters (``standing_fraction=0.1``, ``arrival_rate_per_min=12``).
    """
    run = run_track_simulation(world, duration_s, seed, params, **mix)
    return run.tracks, run.labels


# ---- writing ----------------------------------------------------------------------------------------------
def write_completed_tracks_bag(tracks: list[Track], bag_dir: str | Path, publish_delay_s: float = 0.5,
                               frame_id: str = 'map', compress: bool = True) -> Path:
    """Write one ``pedestrians/completed_tracks`` message per track, at its completion time.

    The encoding is that of docs/interfaces.md (:func:`pedsem_ros.conversions.encoding.encode_completed_tracks`);
    the header stamp and the bag time are the publication time (last point + ``publish_delay_s``).
    """
    from .. import topics
    from ..bag import BagWriter
    from ..conversions.encoding import encode_completed_tracks
    from ..conversions.time import ns_to_time_msg
    from ..core.tracks import tracks_to_points

    bag_dir = Path(bag_dir)
    if bag_dir.exists():
        shutil.rmtree(bag_dir)
    order = sorted(range(len(tracks)), key=lambda i: (float(tracks[i].t[-1]), tracks[i].track_id))
    with BagWriter(bag_dir, canonical=True, compression='zstd' if compress else None) as bag:
        msg = None
        for i in order:
            track = tracks[i]
            t_pub = float(track.t[-1]) + publish_delay_s
            t_ns = int(round(t_pub * 1e9))
            rows = tracks_to_points([track])
            if msg is None:
                msg = encode_completed_tracks(rows, frame_id, ns_to_time_msg(t_ns))
            else:
                # same fields: only the rows and the stamp change (building messages is slow)
                msg.header.stamp = ns_to_time_msg(t_ns)
                msg.width = len(rows)
                msg.row_step = msg.point_step * len(rows)
                msg.data = rows.tobytes()
            bag.write(topics.COMPLETED_TRACKS, msg, t_ns)
    return bag_dir


def generate_track_dataset(world: World | str, out_dir: str | Path, duration_s: float = 36000.0, seed: int = 0,
                           params: TrackSimParams | None = None, overwrite: bool = False, compress: bool = True,
                           **mix: Any) -> TrackRun:
    """Simulate and write a track-level dataset (bag of completed tracks, prior, ground truth, tracks.csv)."""
    if isinstance(world, (str, Path)):
        world = load_world(world)
    paths = prepare_output_dir(out_dir, overwrite)
    run = run_track_simulation(world, duration_s, seed, params, truth_geometry=world.geometry(), **mix)
    t = wallclock.perf_counter()
    write_completed_tracks_bag(run.tracks, paths.bag, run.params.publish_delay_s, world.frame_id, compress)
    write_track_labels(paths.tracks_csv, run.labels)
    generator = {'generator': 'tracks', 'world': world.name, 'seed': int(seed), 'duration_s': float(duration_s),
                 'start_time': run.params.start_time, 'class_counts': run.class_counts(),
                 # wall-clock timings stay out of the file, so that the same seed gives the same bytes
                 'stats': {k: v for k, v in run.stats.items() if k != 'timings_s'},
                 'params': dataclasses.asdict(run.params)}
    write_static_files(world, paths.root, generator=generator)
    write_walked_truth(world, paths.root, run.walked, run.observed)
    run.stats['timings_s']['write'] = wallclock.perf_counter() - t
    return run
