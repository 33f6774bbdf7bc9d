"""Multi-target pedestrian tracking in ``odom`` (paper Section III-A, tracking half).

One constant-velocity Kalman filter per person, state ``[x, y, vx, vy]`` in ``odom`` (m, m/s).
Detections arrive in ``base_link`` and are moved into ``odom`` with the odometry pose at the
detection stamp (:func:`base_to_odom`), so the vehicle's own motion does not enter the
pedestrian's motion model: ``odom`` is continuous, and over the life of a track its drift is
negligible.

Each cycle (:meth:`MultiTargetTracker.step`):

1. *predict* every track to the detection stamp (white-noise-acceleration process noise);
2. *gate* each track-detection pair on the squared Mahalanobis distance of the innovation
   (chi-square quantile ``gate_probability`` with 2 degrees of freedom) and on a Euclidean
   distance ``max_association_distance``;
3. *assign* by global nearest neighbour: one linear assignment
   (:func:`scipy.optimize.linear_sum_assignment`) over the augmented cost matrix
   ``[[D, miss], [new, 0]]`` in which leaving a track or a detection unassigned costs half the
   gate, so a pair is only assigned when it is inside the gate and the total is minimal;
4. *update* the assigned tracks (Joseph form);
5. *manage*: unassigned confident detections far enough from every track start tentative
   tracks; a tentative track is confirmed after ``confirm_hits`` detections; tracks are deleted
   when unobserved for longer than their coast time or when their position becomes too
   uncertain.

Separable filter. The measurement noise is isotropic (``sigma^2 I``, with ``sigma`` growing with
range), the initial covariance is diagonal with equal axes, and the white-noise-acceleration
process noise is ``Q = q G (x) I_2``. Under these three conditions the x and the y filters are
independent and have the same covariance, so the 4 x 4 covariance is exactly
``P = [[p_pp, p_pv], [p_pv, p_vv]] (x) I_2`` at every step. The filter keeps the three numbers
per track and does the predict/update algebra in closed form (the innovation covariance is the
scalar ``s = p_pp + sigma^2`` times ``I_2``, so the Mahalanobis distance is ``|nu|^2 / s``). It is
the same filter as the full 4-state one, only without 4 x 4 products (``test_tracking_core``
checks it against a textbook implementation). In ``odom`` (and after any rotation into ``map``)
the published ``cov_xy`` and ``cov_vxvy`` are therefore 0 and ``cov_xx = cov_yy``.

Everything is vectorised over tracks and detections. The module is pure numpy/scipy.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.optimize import linear_sum_assignment

from pedsem_ros.core.records import TRACK_CONFIRMED, TRACK_DTYPE, TRACK_ENDED, TRACK_TENTATIVE

__all__ = [
    'TRACK_STATE_DTYPE', 'STATUS_TENTATIVE', 'STATUS_CONFIRMED', 'STATUS_ENDED',
    'TrackingError', 'OutOfOrderError', 'TrackerStats', 'MultiTargetTracker',
    'base_to_odom',
]

#: One row per track and cycle: the "tracked pedestrians" encoding of docs/interfaces.md
#: (positions m, velocities m/s, covariances m^2 and m^2/s^2, age s, in the tracker's frame).
TRACK_STATE_DTYPE = TRACK_DTYPE
STATUS_TENTATIVE, STATUS_CONFIRMED, STATUS_ENDED = TRACK_TENTATIVE, TRACK_CONFIRMED, TRACK_ENDED


class TrackingError(ValueError):
    """Input the tracker cannot use (shapes, non-finite values)."""


class OutOfOrderError(TrackingError):
    """A detection stamp earlier than the last processed one."""


def base_to_odom(xy_base: np.ndarray, pose_x: float, pose_y: float, pose_yaw: float) -> np.ndarray:
    """Move points from ``base_link`` into ``odom``.

    Args:
        xy_base: points in ``base_link``, m, shape ``(n, 2)``.
        pose_x, pose_y, pose_yaw: pose of ``base_link`` in ``odom`` at the points' stamp (m, rad).

    Returns:
        The points in ``odom``, m, shape ``(n, 2)``.
    """
    xy_base = np.asarray(xy_base, dtype=np.float64).reshape(-1, 2)
    c, s = math.cos(pose_yaw), math.sin(pose_yaw)
    out = np.empty_like(xy_base)
    out[:, 0] = pose_x + c * xy_base[:, 0] - s * xy_base[:, 1]
    out[:, 1] = pose_y + s * xy_base[:, 0] + c * xy_base[:, 1]
    return out


@dataclasses.dataclass
class TrackerStats:
    """Counters over the life of a tracker."""

    cycles: int = 0
    detections: int = 0
    low_confidence: int = 0
    associations: int = 0
    births: int = 0
    births_suppressed: int = 0
    births_refused_capacity: int = 0
    confirmations: int = 0
    deletions_tentative: int = 0
    deletions_confirmed: int = 0


_EMPTY_INDEX = np.zeros(0, dtype=np.intp)
# Columns of the per-track state matrix: position and velocity in odom (m, m/s); the per-axis
# covariance (m^2, m^2/s, m^2/s^2); birth and last-update stamps (s); id, hits, confirmed (0/1),
# all exactly representable in float64.
_X, _Y, _VX, _VY, _PPP, _PPV, _PVV, _BIRTH, _LAST, _ID, _HITS, _CONF = range(12)
_NCOL = 12


class MultiTargetTracker:
    """Constant-velocity Kalman filters with global-nearest-neighbour assignment, in ``odom``.

    Args:
        measurement_std: standard deviation of a detection's position at range 0, m.
        measurement_std_per_metre: growth of that standard deviation with range, m per m.
        acceleration_noise: spectral density of the white-noise acceleration, m^2/s^3.
        initial_velocity_std: velocity standard deviation of a new track, m/s.
        gate_probability: chi-square (2 dof) probability of the association gate, (0, 1).
        max_association_distance: Euclidean gate between prediction and detection, m.
        min_confidence: detections with a lower ``confidence`` are ignored, [0, 1].
        birth_min_confidence: only detections at least this confident start tracks, [0, 1].
        min_birth_separation: no track is started within this distance of a predicted track, m.
        confirm_hits: detections needed to confirm a tentative track.
        tentative_max_coast_time: a tentative track unobserved for longer is deleted, s.
        max_coast_time: a confirmed track unobserved for longer is deleted, s.
        max_position_std: a track whose position standard deviation exceeds this is deleted, m.
        max_tracks: live tracks at most; further births are refused.
    """

    def __init__(self, *, measurement_std: float = 0.1, measurement_std_per_metre: float = 0.005,
                 acceleration_noise: float = 1.0, initial_velocity_std: float = 1.0,
                 gate_probability: float = 0.99, max_association_distance: float = 1.0,
                 min_confidence: float = 0.2, birth_min_confidence: float = 0.3,
                 min_birth_separation: float = 0.4, confirm_hits: int = 3,
                 tentative_max_coast_time: float = 0.3, max_coast_time: float = 1.0,
                 max_position_std: float = 1.0, max_tracks: int = 500) -> None:
        self.measurement_std = measurement_std
        self.measurement_std_per_metre = measurement_std_per_metre
        self.acceleration_noise = acceleration_noise
        self.initial_velocity_std = initial_velocity_std
        self.gate_probability = gate_probability
        self.max_association_distance = max_association_distance
        self.min_confidence = min_confidence
        self.birth_min_confidence = birth_min_confidence
        self.min_birth_separation = min_birth_separation
        self.confirm_hits = confirm_hits
        self.tentative_max_coast_time = tentative_max_coast_time
        self.max_coast_time = max_coast_time
        self.max_position_std = max_position_std
        self.max_tracks = max_tracks
        self._validate()
        self._next_id = 1
        self.reset()

    # ------------------------------------------------------------------ set-up
    def _validate(self) -> None:
        positive = ('measurement_std', 'acceleration_noise', 'initial_velocity_std',
                    'max_association_distance', 'tentative_max_coast_time', 'max_coast_time',
                    'max_position_std')
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be a positive finite number, got {value!r}')
        for name in ('measurement_std_per_metre', 'min_birth_separation'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'{name} must be >= 0, got {value!r}')
        if not 0.0 < self.gate_probability < 1.0:
            raise ValueError(f'gate_probability must be in (0, 1), got {self.gate_probability!r}')
        for name in ('min_confidence', 'birth_min_confidence'):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f'{name} must be in [0, 1], got {value!r}')
        if int(self.confirm_hits) < 1 or int(self.max_tracks) < 1:
            raise ValueError('confirm_hits and max_tracks must be >= 1')

    @property
    def gate_(self) -> float:
        """Squared-Mahalanobis gate: the chi-square (2 dof) quantile ``-2 ln(1 - p)``."""
        return -2.0 * math.log1p(-self.gate_probability)

    def reset(self) -> None:
        """Forget every track (ids keep counting up)."""
        self.t_: float | None = None
        # One row per live track, columns _X.._CONF (see below): one array, so that selecting,
        # appending and deleting tracks are single numpy operations.
        self._s = np.zeros((0, _NCOL))
        self.stats = TrackerStats()

    @property
    def n_tracks(self) -> int:
        """Number of live tracks (tentative and confirmed)."""
        return len(self._s)

    @property
    def _ids(self) -> np.ndarray:
        return self._s[:, _ID].astype(np.uint32)

    # ------------------------------------------------------------------ filter
    def _predict(self, dt: float) -> None:
        if dt <= 0.0 or not len(self._s):
            return
        q, S = self.acceleration_noise, self._s
        S[:, _X:_Y + 1] += dt * S[:, _VX:_VY + 1]
        S[:, _PPP] += dt * (2.0 * S[:, _PPV] + dt * S[:, _PVV]) + q * dt ** 3 / 3.0
        S[:, _PPV] += dt * S[:, _PVV] + q * dt ** 2 / 2.0
        S[:, _PVV] += q * dt

    def _update(self, rows: np.ndarray, z: np.ndarray, r_var: np.ndarray, t: float) -> None:
        """Kalman update (Joseph form) of tracks ``rows`` with positions ``z`` (n, 2), variances ``r_var``."""
        sub = self._s[rows]
        ppp, ppv, pvv = sub[:, _PPP], sub[:, _PPV], sub[:, _PVV]
        s = ppp + r_var                      # innovation covariance s * I_2
        kp, kv = ppp / s, ppv / s            # gain [kp, kv]^T per axis
        nu = z - sub[:, _X:_Y + 1]
        new = sub.copy()
        new[:, _X:_Y + 1] += kp[:, None] * nu
        new[:, _VX:_VY + 1] += kv[:, None] * nu
        # P' = (I - K H) P (I - K H)^T + K r K^T with H = [1, 0], per axis
        one_kp = 1.0 - kp
        new[:, _PPP] = one_kp * one_kp * ppp + r_var * kp * kp
        new[:, _PPV] = one_kp * (ppv - kv * ppp) + r_var * kp * kv
        new[:, _PVV] = pvv - 2.0 * kv * ppv + kv * kv * s
        new[:, _LAST] = t
        new[:, _HITS] += 1.0
        self._s[rows] = new

    # ------------------------------------------------------------------ cycle
    def step(self, t: float, xy_odom: np.ndarray, *, confidence: np.ndarray | None = None,
             ranges: np.ndarray | None = None) -> np.ndarray:
        """Fuse one cycle of detections.

        Args:
            t: stamp of the detections, s; not earlier than the previous cycle.
            xy_odom: detection positions in ``odom``, m, shape ``(n, 2)`` (``n`` may be 0).
            confidence: detection confidences in [0, 1], shape ``(n,)``; all 1 when omitted.
            ranges: detection distances from the sensor, m, for the range-dependent noise.

        Returns:
            A :data:`TRACK_STATE_DTYPE` array: every live track (status 0 or 1), then every
            confirmed track deleted this cycle (status 2, its last predicted state).

        Raises:
            OutOfOrderError: ``t`` is earlier than the previous cycle's stamp.
            TrackingError: shapes or values are invalid.
        """
        t = float(t)
        if not math.isfinite(t):
            raise TrackingError(f'stamp is not finite: {t!r}')
        if self.t_ is not None and t < self.t_:
            raise OutOfOrderError(f'detections at {t:.6f} s are older than the last cycle at {self.t_:.6f} s')
        xy = np.asarray(xy_odom, dtype=np.float64)
        if xy.size == 0:
            xy = xy.reshape(0, 2)
        if xy.ndim != 2 or xy.shape[1] != 2:
            raise TrackingError(f'detections must have shape (n, 2), got {xy.shape}')
        n_det = len(xy)
        conf = np.ones(n_det) if confidence is None else np.asarray(confidence, dtype=np.float64).reshape(-1)
        rng = np.zeros(n_det) if ranges is None else np.asarray(ranges, dtype=np.float64).reshape(-1)
        if len(conf) != n_det or len(rng) != n_det:
            raise TrackingError('confidence/ranges lengths differ from the number of detections')
        if n_det and not (np.isfinite(xy).all() and np.isfinite(conf).all() and np.isfinite(rng).all()):
            raise TrackingError('detections contain non-finite values')

        self.stats.cycles += 1
        self.stats.detections += n_det
        keep = conf >= self.min_confidence
        n_keep = int(np.count_nonzero(keep))
        if n_keep < n_det:
            self.stats.low_confidence += n_det - n_keep
            xy, conf, rng = xy[keep], conf[keep], rng[keep]

        dt = 0.0 if self.t_ is None else t - self.t_
        self._predict(dt)
        self.t_ = t
        std = self.measurement_std + self.measurement_std_per_metre * rng
        r_var = std * std

        track_rows, det_cols = self._associate(xy, r_var)
        if len(track_rows):
            self.stats.associations += len(track_rows)
            self._update(track_rows, xy[det_cols], r_var[det_cols], t)
            newly = (self._s[:, _CONF] == 0.0) & (self._s[:, _HITS] >= int(self.confirm_hits))
            if newly.any():
                self.stats.confirmations += int(np.count_nonzero(newly))
                self._s[newly, _CONF] = 1.0

        ended = self._delete(t)
        unassigned = np.ones(len(xy), dtype=bool)
        unassigned[det_cols] = False
        if unassigned.any():
            self._birth(t, xy[unassigned], conf[unassigned], r_var[unassigned])
        live = self._snapshot(t, self._s)
        return np.concatenate([live, ended]) if len(ended) else live

    def _associate(self, xy: np.ndarray, r_var: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Global nearest neighbour: returns matched ``(track_rows, detection_indices)``."""
        n_trk, n_det = len(self._s), len(xy)
        if n_trk == 0 or n_det == 0:
            return _EMPTY_INDEX, _EMPTY_INDEX
        dx = xy[None, :, 0] - self._s[:, _X, None]
        dy = xy[None, :, 1] - self._s[:, _Y, None]
        dist2 = dx * dx + dy * dy
        d2 = dist2 / (self._s[:, _PPP, None] + r_var[None, :])    # squared Mahalanobis distance
        gate = self.gate_
        feasible = (d2 <= gate) & (dist2 <= self.max_association_distance ** 2)
        per_track = feasible.sum(axis=1)
        t_idx = np.flatnonzero(per_track)
        if not len(t_idx):
            return _EMPTY_INDEX, _EMPTY_INDEX
        per_det = feasible.sum(axis=0)
        if per_track.max() == 1 and per_det.max() == 1:
            # no conflicts: every gated track has one candidate, and no detection is shared
            return t_idx, feasible[t_idx].argmax(axis=1)
        d_idx = np.flatnonzero(per_det)
        sub_feasible = feasible[t_idx][:, d_idx]
        sub = np.where(sub_feasible, d2[t_idx][:, d_idx], np.inf)
        n, m = sub.shape
        # Augmented square problem: leaving a track or a detection unassigned costs half the gate,
        # so a pair is only worth assigning inside the gate.
        cost = np.full((n + m, m + n), np.inf)
        cost[:n, :m] = sub
        cost[np.arange(n), m + np.arange(n)] = 0.5 * gate
        cost[n + np.arange(m), np.arange(m)] = 0.5 * gate
        cost[n:, m:] = 0.0
        rows, cols = linear_sum_assignment(cost)
        real = (rows < n) & (cols < m)
        return t_idx[rows[real]], d_idx[cols[real]]

    def _delete(self, t: float) -> np.ndarray:
        S = self._s
        since = t - S[:, _LAST]
        confirmed = S[:, _CONF] > 0.0
        too_uncertain = S[:, _PPP] > self.max_position_std ** 2
        dead = too_uncertain | np.where(confirmed, since > self.max_coast_time,
                                        since > self.tentative_max_coast_time)
        if not dead.any():
            return np.zeros(0, dtype=TRACK_STATE_DTYPE)
        confirmed_dead = dead & confirmed
        n_confirmed = int(np.count_nonzero(confirmed_dead))
        self.stats.deletions_confirmed += n_confirmed
        self.stats.deletions_tentative += int(np.count_nonzero(dead)) - n_confirmed
        ended = self._snapshot(t, S[confirmed_dead])
        ended['status'] = STATUS_ENDED
        self._s = S[~dead]
        return ended

    def _birth(self, t: float, xy: np.ndarray, conf: np.ndarray, r_var: np.ndarray) -> None:
        candidates = conf >= self.birth_min_confidence
        if not candidates.any():
            return
        xy, r_var = xy[candidates], r_var[candidates]
        # No birth near an existing track, nor near an earlier kept candidate of this cycle.
        sep2 = self.min_birth_separation ** 2
        ok = np.ones(len(xy), dtype=bool)
        if sep2 > 0.0:
            if len(self._s):
                dx = xy[:, 0, None] - self._s[None, :, _X]
                dy = xy[:, 1, None] - self._s[None, :, _Y]
                ok &= ~(dx * dx + dy * dy < sep2).any(axis=1)
            if len(xy) > 1:
                d = xy[:, None, :] - xy[None, :, :]
                close = np.tril(np.einsum('ijk,ijk->ij', d, d) < sep2, k=-1)
                for j in np.flatnonzero(close.any(axis=1)):       # rare: two candidates within sep
                    if (close[j] & ok).any():
                        ok[j] = False
        n_suppressed = len(ok) - int(np.count_nonzero(ok))
        if n_suppressed:
            self.stats.births_suppressed += n_suppressed
            xy, r_var = xy[ok], r_var[ok]
        room = max(0, int(self.max_tracks) - len(self._s))
        if len(xy) > room:
            self.stats.births_refused_capacity += len(xy) - room
            xy, r_var = xy[:room], r_var[:room]
        n = len(xy)
        if not n:
            return
        if self._next_id + n - 1 > np.iinfo(np.uint32).max:
            raise TrackingError('track ids exhausted (uint32)')
        new = np.zeros((n, _NCOL))
        new[:, _X:_Y + 1] = xy
        new[:, _PPP] = r_var
        new[:, _PVV] = self.initial_velocity_std ** 2
        new[:, _BIRTH] = new[:, _LAST] = t
        new[:, _ID] = np.arange(self._next_id, self._next_id + n)
        new[:, _HITS] = 1.0
        confirmed = int(self.confirm_hits) <= 1
        new[:, _CONF] = float(confirmed)
        self._next_id += n
        self._s = np.concatenate([self._s, new])
        self.stats.births += n
        if confirmed:
            self.stats.confirmations += n

    def _snapshot(self, t: float, S: np.ndarray) -> np.ndarray:
        """Rows of :data:`TRACK_STATE_DTYPE` for state rows ``S``."""
        out = np.zeros(len(S), dtype=TRACK_STATE_DTYPE)
        if not len(S):
            return out
        out['track_id'] = S[:, _ID]
        out['x'], out['y'] = S[:, _X], S[:, _Y]
        out['vx'], out['vy'] = S[:, _VX], S[:, _VY]
        out['cov_xx'] = out['cov_yy'] = S[:, _PPP]
        out['cov_vxvx'] = out['cov_vyvy'] = S[:, _PVV]
        out['age'] = t - S[:, _BIRTH]
        out['hits'] = S[:, _HITS]
        out['status'] = np.where(S[:, _CONF] > 0.0, STATUS_CONFIRMED, STATUS_TENTATIVE)
        return out

    def track_covariances(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Full state of the live tracks: ``(ids, states (n, 4) [x, y, vx, vy], covariances (n, 4, 4))``
        in ``odom`` (m, m/s)."""
        S = self._s
        P = np.zeros((len(S), 4, 4))
        for axis in (0, 1):
            P[:, axis, axis] = S[:, _PPP]
            P[:, axis, axis + 2] = P[:, axis + 2, axis] = S[:, _PPV]
            P[:, axis + 2, axis + 2] = S[:, _PVV]
        return self._ids, S[:, _X:_VY + 1].copy(), P
