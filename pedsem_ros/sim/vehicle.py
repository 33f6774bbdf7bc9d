"""The simulated golf cart: its route and motion, wheel odometry with drift, and a noisy localisation.

**Route and motion.** The world's ``vehicle.route`` waypoints (on road centrelines) are joined,
each corner rounded with an arc of ``turn_radius``, and the path is offset sideways by
``lane_offset`` towards the side of the road the traffic keeps to. Speed is limited to
``cruise_speed`` on straights and to ``sqrt(a_lat / curvature)`` in turns (``a_lat`` chosen so that
the turn radius is taken at ``turn_speed``); the vehicle stops for ``duration`` seconds at every
stop of the route and, at random, at ``random_stop_rate_per_km``. Accelerations are limited
(forward/backward passes over the station axis), so speed rises and falls smoothly between
0 and the limit. A closed route is driven lap after lap. The pose is that of ``base_link``
(the rear axle) in ``map``.

**Odometry** (``odom`` -> ``base_link``, 50 Hz): wheel speed with a scale error and white noise,
yaw rate with a slowly wandering gyro bias and white noise, integrated from the identity pose,
so the odometry drifts realistically (a few per cent of distance and a few degrees per minute).

**Localisation** (``map``, 5–10 Hz): the true pose plus a correlated error (AR(1) of ~1 s),
occasional jumps that persist for a few seconds and then snap back, and dropouts during which no
fix is published.

Every function takes an explicit seed or generator.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.ndimage import minimum_filter1d
from scipy.signal import lfilter

from ..core.geometry import Pose2D, wrap_angle
from .geom2d import polyline_lengths, resample_polyline
from .world import World, WorldError

__all__ = ['VehicleParams', 'VehicleTrajectory', 'plan_path', 'simulate_vehicle', 'OdometryParams',
           'OdometryStream', 'simulate_odometry', 'LocalisationParams', 'LocalisationStream',
           'simulate_localisation']


@dataclasses.dataclass
class VehicleParams:
    """Driving parameters; ``None`` takes the world's ``vehicle:`` value."""

    cruise_speed: float | None = None      # m/s
    turn_speed: float | None = None        # m/s at the turn radius
    max_accel: float = 0.8                 # m/s^2
    max_decel: float = 1.2                 # m/s^2
    random_stop_rate_per_km: float = 1.0   # extra stops (yielding, waiting), per km
    random_stop_duration_s: tuple[float, float] = (2.0, 8.0)
    start_station: float = 0.0             # m along the route where the drive starts


def plan_path(world: World, spacing: float = 0.1) -> tuple[np.ndarray, np.ndarray, bool]:
    """The vehicle's path in ``map``: points every ``spacing`` m, curvature (1/m) and closedness."""
    spec = world.vehicle
    if spec is None:
        raise WorldError(f'world {world.name!r} has no vehicle route')
    wps = spec.waypoints
    closed = spec.closed
    pts = np.vstack([wps, wps[:1]]) if closed else wps
    radius = spec.turn_radius
    # round every interior corner with an arc tangent to both legs
    pieces = []
    n = len(pts)
    corners = range(n) if closed else range(1, n - 1)
    tangent_pts = {}
    for i in corners:
        prev = pts[i - 1] if i > 0 else pts[-2]
        here = pts[i]
        nxt = pts[i + 1] if i + 1 < n else pts[1]
        if closed and i == n - 1:
            continue
        a = prev - here
        b = nxt - here
        la, lb = np.hypot(*a), np.hypot(*b)
        a, b = a / la, b / lb
        cos_t = float(np.clip(a @ b, -1.0, 1.0))
        theta = math.acos(cos_t)                 # interior angle
        if theta > math.pi - 1e-3:
            continue                             # straight through
        cut = radius / math.tan(theta / 2.0)
        cut = min(cut, 0.45 * la, 0.45 * lb)
        r = cut * math.tan(theta / 2.0)
        p_in, p_out = here + a * cut, here + b * cut
        bis = (a + b) / np.hypot(*(a + b))
        centre = here + bis * (r / math.sin(theta / 2.0))
        a0 = math.atan2(*(p_in - centre)[::-1])
        a1 = math.atan2(*(p_out - centre)[::-1])
        sweep = wrap_angle(a1 - a0)
        k = max(2, int(abs(sweep) * r / spacing) + 1)
        ang = a0 + np.linspace(0.0, sweep, k)
        tangent_pts[i] = centre + r * np.column_stack([np.cos(ang), np.sin(ang)])
    idx = list(range(n - 1)) if closed else list(range(n))
    for i in idx:
        if i in tangent_pts:
            pieces.append(tangent_pts[i])
        else:
            pieces.append(pts[i][None])
    if closed:
        pieces.append(pieces[0][:1])
    path = np.vstack(pieces)
    path = resample_polyline(path, spacing)
    # offset towards the traffic side (left normal for left-hand traffic)
    d = np.gradient(path, axis=0)
    d /= np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)[:, None]
    normal = np.column_stack([-d[:, 1], d[:, 0]])
    side = 1.0 if world.traffic_side == 'left' else -1.0
    path = path + side * spec.lane_offset * normal
    path = resample_polyline(path, spacing)
    heading = np.unwrap(np.arctan2(*np.gradient(path, axis=0).T[::-1]))
    s = polyline_lengths(path)
    curvature = np.gradient(heading, s)
    return path, curvature, closed


@dataclasses.dataclass
class VehicleTrajectory:
    """The true motion of ``base_link`` in ``map``, sampled on a regular time grid.

    ``t`` (s), ``x``, ``y`` (m), ``yaw`` (rad in (-pi, pi]), ``v`` (m/s, forward), ``omega``
    (rad/s), ``s`` (m driven).
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    s: np.ndarray

    def __len__(self) -> int:
        return len(self.t)

    def __post_init__(self) -> None:
        self._yaw_unwrapped = np.unwrap(self.yaw)

    def sample(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(x, y, yaw, v, omega)`` at arbitrary times (linear interpolation; yaw unwrapped)."""
        times = np.asarray(times, dtype=np.float64)
        return (np.interp(times, self.t, self.x), np.interp(times, self.t, self.y),
                wrap_angle(np.interp(times, self.t, self._yaw_unwrapped)),
                np.interp(times, self.t, self.v), np.interp(times, self.t, self.omega))

    def pose_at(self, time: float) -> Pose2D:
        """The pose of ``base_link`` in ``map`` at ``time`` (s)."""
        k = int(np.clip(np.searchsorted(self.t, time) - 1, 0, len(self.t) - 2))
        w = (time - self.t[k]) / (self.t[k + 1] - self.t[k])
        w = min(max(w, 0.0), 1.0)
        yaw = self._yaw_unwrapped[k] * (1.0 - w) + self._yaw_unwrapped[k + 1] * w
        return Pose2D(self.x[k] * (1.0 - w) + self.x[k + 1] * w, self.y[k] * (1.0 - w) + self.y[k + 1] * w, yaw)


def simulate_vehicle(world: World, t_start: float, duration_s: float, seed: int | np.random.Generator,
                     params: VehicleParams | None = None, rate_hz: float = 50.0) -> VehicleTrajectory:
    """Drive the world's route for ``duration_s`` seconds from ``t_start``; samples at ``rate_hz``."""
    params = params or VehicleParams()
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    spec = world.vehicle
    path, curvature, closed = plan_path(world)
    lap = polyline_lengths(path)
    lap_len = float(lap[-1])
    cruise = params.cruise_speed or spec.cruise_speed
    turn = params.turn_speed or spec.turn_speed
    a_lat = turn ** 2 / spec.turn_radius
    # enough laps to cover the duration, with margin (stops included)
    n_laps = int(math.ceil(cruise * duration_s / lap_len)) + 2 if closed else 1
    ds = 0.1
    total = lap_len * n_laps if closed else lap_len
    s = np.arange(params.start_station, params.start_station + total, ds)
    s_lap = np.mod(s, lap_len) if closed else np.minimum(s, lap_len)
    kappa = np.interp(s_lap, lap, curvature)
    limit = np.minimum(cruise, np.sqrt(a_lat / np.maximum(np.abs(kappa), 1e-9)))
    # anticipate curvature a little (the vehicle slows before the corner, not in it)
    window = int(3.0 / ds)
    limit = minimum_filter1d(limit, size=2 * window + 1, mode='nearest')
    # stops: the route's own, every lap, and random ones
    stop_s, stop_t = [], []
    lap_stops = []
    for at, duration in spec.stops:
        k = int(np.argmin(np.hypot(path[:, 0] - at[0], path[:, 1] - at[1])))
        lap_stops.append((lap[k], duration))
    for j in range(n_laps):
        for st, duration in lap_stops:
            g = st + j * lap_len
            if params.start_station < g < s[-1]:
                stop_s.append(g)
                stop_t.append(duration)
    n_random = rng.poisson(params.random_stop_rate_per_km * total / 1000.0)
    stop_s.extend(rng.uniform(s[0] + 20.0, s[-1], n_random))
    stop_t.extend(rng.uniform(*params.random_stop_duration_s, n_random))
    order = np.argsort(stop_s)
    stop_s = np.asarray(stop_s)[order]
    stop_t = np.asarray(stop_t)[order]
    stop_idx = np.clip(np.round((stop_s - s[0]) / ds).astype(np.int64), 0, len(s) - 1)
    limit[stop_idx] = 0.0
    limit[0] = 0.0
    if not closed:
        limit[-1] = 0.0
    # forward (acceleration) and backward (braking) passes: v^2 grows by at most 2 a ds
    # (a min-plus scan: v2[k] = min_j<=k (limit2[j] + c (k - j)), done with a cumulative minimum)
    k_idx = np.arange(len(limit), dtype=np.float64)
    c_up, c_down = 2.0 * params.max_accel * ds, 2.0 * params.max_decel * ds
    v2 = c_up * k_idx + np.minimum.accumulate(limit ** 2 - c_up * k_idx)
    rev = v2[::-1]
    v2 = (c_down * k_idx + np.minimum.accumulate(rev - c_down * k_idx))[::-1]
    v = np.sqrt(np.maximum(v2, 0.0))
    # time along the stations (trapezoid of 1/v), plus the dwell at each stop
    v_mid = np.maximum(0.5 * (v[1:] + v[:-1]), 0.05)
    dt_step = ds / v_mid
    dwell = np.zeros(len(s))
    np.add.at(dwell, stop_idx, stop_t)
    t_at = np.concatenate([[0.0], np.cumsum(dt_step + dwell[:-1])])
    # at a stop the vehicle waits: station constant while the clock runs (insert the dwell)
    t_arr = np.concatenate([t_at, t_at[stop_idx] + dwell[stop_idx]])
    s_arr = np.concatenate([s, s[stop_idx]])
    order = np.lexsort((s_arr, t_arr))
    t_arr, s_arr = t_arr[order], s_arr[order]
    # regular time grid
    n_t = int(math.floor(duration_s * rate_hz + 1e-9)) + 1
    times = t_start + np.arange(n_t) / rate_hz
    if t_arr[-1] < duration_s and closed:
        raise WorldError('internal: the planned drive is shorter than the duration')
    s_t = np.interp(times - t_start, t_arr, s_arr)
    s_l = np.mod(s_t, lap_len) if closed else np.minimum(s_t, lap_len)
    x = np.interp(s_l, lap, path[:, 0])
    y = np.interp(s_l, lap, path[:, 1])
    heading = np.unwrap(np.arctan2(*np.gradient(path, axis=0).T[::-1]))
    yaw_u = np.interp(s_l, lap, heading)
    # speed and yaw rate from the motion itself (consistent with the poses)
    v_t = np.gradient(s_t, times)
    yaw_cont = np.unwrap(wrap_angle(yaw_u))
    omega = np.gradient(yaw_cont, times)
    return VehicleTrajectory(times, x, y, wrap_angle(yaw_u), v_t, omega, s_t - s_t[0])


# ---- odometry ------------------------------------------------------------------------------------
@dataclasses.dataclass
class OdometryParams:
    """Wheel odometry errors: speed scale error s.d., speed noise (m/s), gyro bias s.d. (rad/s),
    its random walk (rad/s/sqrt(s)) and yaw-rate noise (rad/s)."""

    rate_hz: float = 50.0
    speed_scale_std: float = 0.01
    speed_noise_std: float = 0.03
    gyro_bias_std: float = 0.001
    gyro_bias_walk: float = 0.0001
    yaw_rate_noise_std: float = 0.005


@dataclasses.dataclass
class OdometryStream:
    """Odometry messages: pose of ``base_link`` in ``odom`` (m, rad) and the measured twist."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    params: OdometryParams

    def pose(self, i: int) -> Pose2D:
        return Pose2D(self.x[i], self.y[i], self.yaw[i])


def simulate_odometry(truth: VehicleTrajectory, seed: int | np.random.Generator,
                      params: OdometryParams | None = None) -> OdometryStream:
    """Integrate noisy wheel speed and yaw rate at ``params.rate_hz`` from the identity pose."""
    params = params or OdometryParams()
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    n = int(math.floor((truth.t[-1] - truth.t[0]) * params.rate_hz + 1e-9)) + 1
    t = truth.t[0] + np.arange(n) / params.rate_hz
    _, _, _, v, omega = truth.sample(t)
    dt = 1.0 / params.rate_hz
    scale = 1.0 + rng.normal(0.0, params.speed_scale_std)
    moving = np.abs(v) > 0.01
    v_m = v * scale + np.where(moving, rng.normal(0.0, params.speed_noise_std, n), 0.0)
    bias = rng.normal(0.0, params.gyro_bias_std) + np.cumsum(rng.normal(0.0, params.gyro_bias_walk * math.sqrt(dt), n))
    w_m = omega + np.where(moving, bias + rng.normal(0.0, params.yaw_rate_noise_std, n), 0.0)
    yaw = np.concatenate([[0.0], np.cumsum(w_m[:-1] * dt)])
    mid = yaw[:-1] + 0.5 * w_m[:-1] * dt
    x = np.concatenate([[0.0], np.cumsum(v_m[:-1] * dt * np.cos(mid))])
    y = np.concatenate([[0.0], np.cumsum(v_m[:-1] * dt * np.sin(mid))])
    return OdometryStream(t, x, y, wrap_angle(yaw), v_m, w_m, params)


# ---- localisation ---------------------------------------------------------------------------------
@dataclasses.dataclass
class LocalisationParams:
    """Localisation fixes: rate (Hz, 5–10), correlated noise (m, rad, correlation time s), jumps
    and dropouts (Poisson rates per minute, magnitudes and durations)."""

    rate_hz: float = 8.0
    position_std: float = 0.08
    yaw_std: float = 0.01
    correlation_time_s: float = 1.0
    jump_rate_per_min: float = 0.4
    jump_std: float = 1.0
    jump_yaw_std: float = 0.04
    jump_duration_s: tuple[float, float] = (1.0, 4.0)
    dropout_rate_per_min: float = 0.4
    dropout_duration_s: tuple[float, float] = (1.0, 5.0)


@dataclasses.dataclass
class LocalisationStream:
    """Localisation fixes of ``base_link`` in ``map`` (m, rad) with the covariance they report
    (``std_xy``, ``std_yaw``), and ground-truth flags: ``jumping`` (inside a jump)."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    std_xy: float
    std_yaw: float
    jumping: np.ndarray
    dropouts: list[tuple[float, float]]


def simulate_localisation(truth: VehicleTrajectory, seed: int | np.random.Generator,
                          params: LocalisationParams | None = None) -> LocalisationStream:
    """Noisy fixes at ``params.rate_hz``, with jumps and dropouts (no fix during a dropout)."""
    params = params or LocalisationParams()
    if not 0.1 <= params.rate_hz <= 100.0:
        raise ValueError(f'localisation rate {params.rate_hz} Hz is out of range')
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    t0, t1 = truth.t[0], truth.t[-1]
    n = int(math.floor((t1 - t0) * params.rate_hz + 1e-9)) + 1
    t = t0 + np.arange(n) / params.rate_hz
    x, y, yaw, _, _ = truth.sample(t)
    a = math.exp(-1.0 / (params.rate_hz * params.correlation_time_s))

    def ar1(std: float) -> np.ndarray:
        e = rng.normal(0.0, std * math.sqrt(1.0 - a * a), n)
        e[0] = rng.normal(0.0, std)
        return lfilter([1.0], [1.0, -a], e)
    ex, ey, eyaw = ar1(params.position_std), ar1(params.position_std), ar1(params.yaw_std)
    span_min = (t1 - t0) / 60.0
    jumping = np.zeros(n, dtype=bool)
    for _ in range(rng.poisson(params.jump_rate_per_min * span_min)):
        start = rng.uniform(t0, t1)
        end = start + rng.uniform(*params.jump_duration_s)
        inside = (t >= start) & (t < end)
        ex[inside] += rng.normal(0.0, params.jump_std)
        ey[inside] += rng.normal(0.0, params.jump_std)
        eyaw[inside] += rng.normal(0.0, params.jump_yaw_std)
        jumping |= inside
    keep = np.ones(n, dtype=bool)
    dropouts = []
    for _ in range(rng.poisson(params.dropout_rate_per_min * span_min)):
        start = rng.uniform(t0, t1)
        end = start + rng.uniform(*params.dropout_duration_s)
        keep &= ~((t >= start) & (t < end))
        dropouts.append((float(start), float(end)))
    return LocalisationStream(t[keep], (x + ex)[keep], (y + ey)[keep], wrap_angle(yaw + eyaw)[keep],
                              params.position_std, params.yaw_std, jumping[keep], sorted(dropouts))
