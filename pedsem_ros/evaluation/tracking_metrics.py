"""Multi-object tracking metrics against ground truth: CLEAR-MOT and identity measures.

* CLEAR-MOT (Bernardin & Stiefelhagen, "Evaluating multiple object tracking performance: the
  CLEAR MOT metrics", EURASIP JIVP 2008): per frame, correspondences of the previous frame are
  kept while both objects are present and within the distance threshold; the remaining objects
  and hypotheses are matched by a minimum-distance assignment within the threshold. A match of a
  ground-truth object to a hypothesis other than the one it was last matched to is an identity
  switch. ``MOTA = 1 - (FN + FP + IDSW) / GT``, ``MOTP`` = mean distance of the matches (m).
* Identity measures (Ristani et al., "Performance measures and a data set for multi-target,
  multi-camera tracking", ECCV 2016 workshops): one global one-to-one assignment of
  ground-truth trajectories to hypothesis trajectories maximising the number of frames in which
  the pair is within the threshold (IDTP); ``IDF1 = 2 IDTP / (GT + HYP)`` counted in detections.

Positions are 2D, in one common frame (``map`` for the simulator's ground truth), in metres.
A "frame" is one instant at which both ground truth and hypotheses are given.

The module also builds synthetic walking scenarios for tests and benchmarks
(:func:`synthetic_scenario`).
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

__all__ = ['Frame', 'MOTResult', 'evaluate_mot', 'Scenario', 'synthetic_scenario', 'frames_from_states',
           'pair_frames_by_stamp', 'nearest_stamp', 'TrackPositionErrors', 'completed_track_errors', 'load_obsmat']


@dataclasses.dataclass
class Frame:
    """Ground truth and hypotheses at one instant (ids unique within each side)."""

    gt_ids: np.ndarray
    gt_xy: np.ndarray
    hyp_ids: np.ndarray
    hyp_xy: np.ndarray

    def __post_init__(self) -> None:
        self.gt_ids = np.asarray(self.gt_ids, dtype=np.int64).reshape(-1)
        self.hyp_ids = np.asarray(self.hyp_ids, dtype=np.int64).reshape(-1)
        self.gt_xy = np.asarray(self.gt_xy, dtype=np.float64).reshape(-1, 2)
        self.hyp_xy = np.asarray(self.hyp_xy, dtype=np.float64).reshape(-1, 2)
        if len(self.gt_ids) != len(self.gt_xy) or len(self.hyp_ids) != len(self.hyp_xy):
            raise ValueError('ids and positions differ in length')
        if len(np.unique(self.gt_ids)) != len(self.gt_ids) or len(np.unique(self.hyp_ids)) != len(self.hyp_ids):
            raise ValueError('ids repeat within a frame')


@dataclasses.dataclass
class MOTResult:
    """CLEAR-MOT and identity measures (counts are in detections, i.e. object-frames)."""

    frames: int
    num_gt: int
    num_hyp: int
    matches: int
    false_positives: int
    misses: int
    id_switches: int
    fragmentations: int
    mota: float
    motp: float
    idtp: int
    idfp: int
    idfn: int
    idf1: float
    idp: float
    idr: float
    gt_tracks: int
    hyp_tracks: int

    def as_dict(self) -> dict:
        """Plain dict (for printing and JSON)."""
        return dataclasses.asdict(self)


def _distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=2))


def evaluate_mot(frames: Iterable[Frame], threshold: float = 0.5) -> MOTResult:
    """CLEAR-MOT and identity measures over a sequence of frames.

    Args:
        frames: the frames in time order.
        threshold: largest distance between a ground-truth object and a hypothesis that still
            counts as a match, m.

    Returns:
        The measures; ``mota`` is ``nan`` when there is no ground truth.
    """
    if not (math.isfinite(threshold) and threshold > 0.0):
        raise ValueError(f'threshold must be positive, got {threshold!r}')
    frames = list(frames)
    matched_prev: dict[int, int] = {}       # gt id -> hyp id in the previous frame
    last_match: dict[int, int] = {}         # gt id -> hyp id of its last match (any earlier frame)
    was_tracked: dict[int, bool] = {}      # gt id -> tracked in the last frame it was present
    num_gt = num_hyp = matches = fp = fn = idsw = frag = 0
    dist_sum = 0.0
    # identity bookkeeping: (gt id, hyp id) -> frames within the threshold
    pair_hits: dict[tuple[int, int], int] = {}
    gt_count: dict[int, int] = {}
    hyp_count: dict[int, int] = {}

    for fr in frames:
        n_g, n_h = len(fr.gt_ids), len(fr.hyp_ids)
        num_gt += n_g
        num_hyp += n_h
        for g in fr.gt_ids.tolist():
            gt_count[g] = gt_count.get(g, 0) + 1
        for h in fr.hyp_ids.tolist():
            hyp_count[h] = hyp_count.get(h, 0) + 1
        if n_g == 0 or n_h == 0:
            fn += n_g
            fp += n_h
            for g in fr.gt_ids.tolist():
                if was_tracked.get(g, False):
                    frag += 1
                was_tracked[g] = False
            matched_prev = {}
            continue
        D = _distances(fr.gt_xy, fr.hyp_xy)
        within = D <= threshold
        gi, hi = np.nonzero(within)
        for a, b in zip(fr.gt_ids[gi].tolist(), fr.hyp_ids[hi].tolist()):
            pair_hits[(a, b)] = pair_hits.get((a, b), 0) + 1

        gt_index = {g: i for i, g in enumerate(fr.gt_ids.tolist())}
        hyp_index = {h: j for j, h in enumerate(fr.hyp_ids.tolist())}
        pairs: list[tuple[int, int]] = []
        used_g = np.zeros(n_g, dtype=bool)
        used_h = np.zeros(n_h, dtype=bool)
        # 1. keep last frame's correspondences that are still valid
        for g, h in matched_prev.items():
            i, j = gt_index.get(g), hyp_index.get(h)
            if i is not None and j is not None and within[i, j]:
                pairs.append((i, j))
                used_g[i] = used_h[j] = True
        # 2. minimum-distance assignment of the rest, inside the threshold
        free_g, free_h = np.flatnonzero(~used_g), np.flatnonzero(~used_h)
        if len(free_g) and len(free_h):
            sub = D[np.ix_(free_g, free_h)]
            big = threshold * 1e3 + sub.max()
            cost = np.where(within[np.ix_(free_g, free_h)], sub, big)
            r, c = linear_sum_assignment(cost)
            ok = cost[r, c] < big
            new_pairs = [(int(free_g[a]), int(free_h[b])) for a, b in zip(r[ok], c[ok])]
        else:
            new_pairs = []
        for i, j in new_pairs:
            g, h = int(fr.gt_ids[i]), int(fr.hyp_ids[j])
            if g in last_match and last_match[g] != h:
                idsw += 1
            used_g[i] = used_h[j] = True
        pairs.extend(new_pairs)

        current: dict[int, int] = {}
        for i, j in pairs:
            g, h = int(fr.gt_ids[i]), int(fr.hyp_ids[j])
            current[g] = h
            last_match[g] = h
            dist_sum += float(D[i, j])
        for i, g in enumerate(fr.gt_ids.tolist()):
            if was_tracked.get(g, False) and not used_g[i]:
                frag += 1           # tracked -> not tracked, counted over the frames it is present
            was_tracked[g] = bool(used_g[i])
        matches += len(pairs)
        fn += int((~used_g).sum())
        fp += int((~used_h).sum())
        matched_prev = current

    mota = 1.0 - (fn + fp + idsw) / num_gt if num_gt else float('nan')
    motp = dist_sum / matches if matches else float('nan')

    # Identity: maximise the frames in which assigned trajectories coincide.
    gts, hyps = sorted(gt_count), sorted(hyp_count)
    idtp = 0
    if gts and hyps and pair_hits:
        gi = {g: i for i, g in enumerate(gts)}
        hj = {h: j for j, h in enumerate(hyps)}
        overlap = np.zeros((len(gts), len(hyps)))
        for (g, h), n in pair_hits.items():
            overlap[gi[g], hj[h]] = n
        r, c = linear_sum_assignment(overlap, maximize=True)
        idtp = int(overlap[r, c].sum())
    idfn, idfp = num_gt - idtp, num_hyp - idtp
    denom = num_gt + num_hyp
    return MOTResult(
        frames=len(frames), num_gt=num_gt, num_hyp=num_hyp, matches=matches,
        false_positives=fp, misses=fn, id_switches=idsw, fragmentations=frag,
        mota=mota, motp=motp, idtp=idtp, idfp=idfp, idfn=idfn,
        idf1=2.0 * idtp / denom if denom else float('nan'),
        idp=idtp / num_hyp if num_hyp else float('nan'),
        idr=idtp / num_gt if num_gt else float('nan'),
        gt_tracks=len(gts), hyp_tracks=len(hyps))


# ---------------------------------------------------------------------- synthetic scenarios
@dataclasses.dataclass
class Scenario:
    """Synthetic walkers seen from a moving vehicle, frame by frame.

    Attributes:
        t: frame stamps, s, shape ``(n_frames,)``.
        vehicle: pose of ``base_link`` in ``odom`` per frame ``(x, y, yaw)``, shape ``(n_frames, 3)``.
        gt: per frame, ``(ids, xy_odom)`` of the people visible to the sensor.
        detections_base: per frame, detections in ``base_link``, shape ``(k, 2)``.
        confidence: per frame, confidences of those detections, shape ``(k,)``.
    """

    t: np.ndarray
    vehicle: np.ndarray
    gt: list[tuple[np.ndarray, np.ndarray]]
    detections_base: list[np.ndarray]
    confidence: list[np.ndarray]


def synthetic_scenario(seed: int, *, n_people: int = 8, duration: float = 20.0, rate: float = 12.5,
                       noise_std: float = 0.08, p_detect: float = 0.9, clutter_rate: float = 0.5,
                       sensor_range: float = 25.0, vehicle_speed: float = 2.0,
                       vehicle_yaw_rate: float = 0.05) -> Scenario:
    """People walking straight lines at 0.8-1.6 m/s, seen from a vehicle on a gentle curve.

    Detections (in ``base_link``) are the true positions plus Gaussian noise ``noise_std`` (m),
    each missed with probability ``1 - p_detect``; ``clutter_rate`` false detections per frame
    (Poisson) are spread over the sensor's range. Everything is drawn from ``seed``.
    """
    rng = np.random.default_rng(seed)
    n_frames = int(round(duration * rate))
    t = np.arange(n_frames) / rate
    yaw = vehicle_yaw_rate * t
    if abs(vehicle_yaw_rate) > 1e-12:
        vx_ = vehicle_speed / vehicle_yaw_rate * np.sin(yaw)
        vy_ = vehicle_speed / vehicle_yaw_rate * (1.0 - np.cos(yaw))
    else:
        vx_, vy_ = vehicle_speed * t, np.zeros_like(t)
    vehicle = np.column_stack([vx_, vy_, yaw])
    centre = vehicle[n_frames // 2, :2]
    starts = centre + rng.uniform(-15.0, 15.0, size=(n_people, 2))
    heading = rng.uniform(-math.pi, math.pi, n_people)
    speed = rng.uniform(0.8, 1.6, n_people)
    t_on = rng.uniform(0.0, 0.4 * duration, n_people)
    t_off = t_on + rng.uniform(0.4 * duration, 0.8 * duration, n_people)
    vel = np.column_stack([speed * np.cos(heading), speed * np.sin(heading)])
    gt, dets, confs = [], [], []
    for k in range(n_frames):
        alive = (t[k] >= t_on) & (t[k] <= t_off)
        pos = starts + vel * (t[k] - 0.5 * duration)
        x0, y0, th = vehicle[k]
        c, s = math.cos(th), math.sin(th)
        rel = pos - [x0, y0]
        base = np.column_stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]])
        visible = alive & (np.hypot(base[:, 0], base[:, 1]) < sensor_range)
        ids = np.flatnonzero(visible)
        gt.append((ids + 1, pos[ids]))
        seen = ids[rng.random(len(ids)) < p_detect]
        d = base[seen] + rng.normal(0.0, noise_std, size=(len(seen), 2))
        n_clutter = rng.poisson(clutter_rate)
        r = rng.uniform(1.0, sensor_range, n_clutter)
        a = rng.uniform(-math.pi, math.pi, n_clutter)
        clutter = np.column_stack([r * np.cos(a), r * np.sin(a)])
        dets.append(np.concatenate([d, clutter]))
        confs.append(np.concatenate([rng.uniform(0.7, 1.0, len(seen)), rng.uniform(0.5, 0.9, n_clutter)]))
    return Scenario(t=t, vehicle=vehicle, gt=gt, detections_base=dets, confidence=confs)


def frames_from_states(gt: Sequence[tuple[np.ndarray, np.ndarray]], states: Sequence[np.ndarray],
                       confirmed_only: bool = True, updated_only: bool = False) -> list[Frame]:
    """Pair per-frame ground truth with per-frame tracker output (``TRACK_STATE_DTYPE`` rows).

    Rows with status 2 (ended) are never hypotheses; with ``confirmed_only`` tentative rows are
    left out too. With ``updated_only`` only rows whose ``hits`` grew since the track's previous
    row count (the rows the aggregator keeps: no coasted predictions).
    """
    if len(gt) != len(states):
        raise ValueError('ground truth and tracker output differ in frame count')
    out = []
    last_hits: dict[int, int] = {}
    for (ids, xy), st in zip(gt, states):
        keep = st['status'] == 1 if confirmed_only else st['status'] != 2
        if updated_only:
            fresh = np.array([last_hits.get(int(i), -1) != int(h) for i, h in zip(st['track_id'], st['hits'])],
                             dtype=bool)
            last_hits.update({int(i): int(h) for i, h in zip(st['track_id'], st['hits'])})
            keep &= fresh
        st = st[keep]
        out.append(Frame(ids, xy, st['track_id'].astype(np.int64), np.column_stack([st['x'], st['y']])))
    return out


def load_obsmat(path) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
    """Real pedestrian trajectories from an ETH/UCY ``obsmat.txt`` (OpenTraj layout).

    Rows are ``frame ped_id pos_x pos_z pos_y v_x v_z v_y`` (m, m/s) sampled every 0.4 s.
    Returns ``(stamps s, [(ids, xy m)] per sample)``, with empty samples where no one is
    annotated, so that time advances evenly.
    """
    a = np.loadtxt(path, ndmin=2)
    if a.shape[1] < 5:
        raise ValueError(f'{path}: expected at least 5 columns, got {a.shape[1]}')
    a = a[np.argsort(a[:, 0], kind='stable')]
    frames, starts = np.unique(a[:, 0], return_index=True)
    step = float(np.min(np.diff(frames))) if len(frames) > 1 else 1.0
    frame_t = 0.4 * (frames - frames[0]) / step        # the frame numbers are not always on one grid
    ends = np.r_[starts[1:], len(a)]
    stamps: list[float] = []
    samples: list[tuple[np.ndarray, np.ndarray]] = []
    empty = (np.zeros(0, dtype=np.int64), np.zeros((0, 2)))
    for k, (t0, i, j) in enumerate(zip(frame_t, starts, ends)):
        if k:                                            # empty samples in the gaps, every 0.4 s
            for tg in np.arange(stamps[-1] + 0.4, t0 - 0.2, 0.4):
                stamps.append(float(tg))
                samples.append(empty)
        stamps.append(float(t0))
        samples.append((a[i:j, 1].astype(np.int64), a[i:j][:, [2, 4]]))
    return np.array(stamps), samples


# ---------------------------------------------------------------------- ground truth from bags
def pair_frames_by_stamp(gt: Sequence[tuple[float, np.ndarray, np.ndarray]],
                         hyp: Sequence[tuple[float, np.ndarray, np.ndarray]],
                         max_offset: float = 0.005) -> list[Frame]:
    """Pair hypothesis frames with the ground-truth frame nearest in time.

    Args:
        gt: ``(stamp s, ids, xy)`` per ground-truth message, in time order.
        hyp: ``(stamp s, ids, xy)`` per tracker output message (same frame as ``gt``).
        max_offset: largest stamp difference of a pair, s. A hypothesis frame without a partner
            is left out, and so is a ground-truth frame (the tracker said nothing then: for
            example its output was dropped); both are counted by the caller if needed.

    Returns:
        One :class:`Frame` per paired hypothesis message, in time order.
    """
    if not gt:
        return []
    gt_t = np.array([g[0] for g in gt])
    out = []
    for t, ids, xy in hyp:
        j = nearest_stamp(gt_t, t, max_offset)
        if j is not None:
            out.append(Frame(gt[j][1], gt[j][2], ids, xy))
    return out


def nearest_stamp(stamps: np.ndarray, t: float, max_offset: float) -> int | None:
    """Index of the entry of the sorted ``stamps`` (s) nearest ``t`` (the earlier on a tie), or
    None when it is more than ``max_offset`` s away."""
    if len(stamps) == 0:
        return None
    i = int(np.searchsorted(stamps, t))
    cands = [j for j in (i - 1, i) if 0 <= j < len(stamps)]
    j = min(cands, key=lambda k: abs(stamps[k] - t))
    return j if abs(stamps[j] - t) <= max_offset else None


@dataclasses.dataclass
class TrackPositionErrors:
    """Position errors of completed tracks against the person each one follows.

    Attributes:
        errors: every observation's distance to its person's true position, m.
        per_track_median: median error of each evaluated track, m.
        purity: per track, the fraction of observations whose nearest true person (within the
            threshold) is the track's person.
        matched_person: per track, the ground-truth id it follows (-1 if none within the threshold).
        unmatched_points: observations with no ground-truth frame within ``max_offset``.
    """

    errors: np.ndarray
    per_track_median: np.ndarray
    purity: np.ndarray
    matched_person: np.ndarray
    unmatched_points: int

    def summary(self) -> dict:
        """Median, 95th percentile and maximum of the errors (m), and the median purity."""
        e = self.errors
        return {'points': int(len(e)), 'tracks': int(len(self.per_track_median)),
                'median_m': float(np.median(e)) if len(e) else float('nan'),
                'p95_m': float(np.percentile(e, 95)) if len(e) else float('nan'),
                'max_m': float(e.max()) if len(e) else float('nan'),
                'median_purity': float(np.median(self.purity)) if len(self.purity) else float('nan')}


def completed_track_errors(tracks: Sequence, gt: Sequence[tuple[float, np.ndarray, np.ndarray]],
                           threshold: float = 1.0, max_offset: float = 0.005) -> TrackPositionErrors:
    """Distances between completed tracks (``map``) and the true positions of the people they follow.

    Each track is assigned the ground-truth person that is nearest (within ``threshold``) at most
    of its observations; its errors are then the distances to that person at every observation
    where the person's true position is known.

    Args:
        tracks: :class:`pedsem_ros.core.tracks.Track` objects in ``map``.
        gt: ``(stamp s, ids, xy)`` per ground-truth message in ``map``, in time order.
        threshold: nearest-person radius for the assignment, m.
        max_offset: largest stamp difference between an observation and a ground-truth frame, s.
    """
    gt_t = np.array([g[0] for g in gt]) if gt else np.zeros(0)
    all_err, medians, purity, person = [], [], [], []
    unmatched = 0
    for tr in tracks:
        nearest_ids, frames = [], []
        for t, xy in zip(tr.t, tr.xy):
            if not len(gt_t):
                unmatched += 1
                continue
            i = int(np.clip(np.searchsorted(gt_t, t), 1, len(gt_t) - 1)) if len(gt_t) > 1 else 0
            j = i if len(gt_t) == 1 or abs(gt_t[i] - t) < abs(gt_t[i - 1] - t) else i - 1
            if abs(gt_t[j] - t) > max_offset:
                unmatched += 1
                continue
            ids, pos = gt[j][1], gt[j][2]
            frames.append((xy, ids, pos))
            if len(ids):
                d = np.hypot(pos[:, 0] - xy[0], pos[:, 1] - xy[1])
                k = int(d.argmin())
                nearest_ids.append(int(ids[k]) if d[k] <= threshold else -1)
            else:
                nearest_ids.append(-1)
        valid = [i for i in nearest_ids if i >= 0]
        if not valid:
            person.append(-1)
            purity.append(0.0)
            continue
        values, counts = np.unique(valid, return_counts=True)
        pid = int(values[counts.argmax()])
        person.append(pid)
        purity.append(float(counts.max()) / len(nearest_ids))
        errs = [float(np.hypot(*(pos[ids == pid][0] - xy))) for xy, ids, pos in frames if (ids == pid).any()]
        all_err.extend(errs)
        medians.append(float(np.median(errs)))
    return TrackPositionErrors(np.array(all_err), np.array(medians), np.array(purity), np.array(person), unmatched)
