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

Synthetic walking scenarios and the ETH/UCY loader are in :mod:`.tracking_data`; the position
errors of completed tracks in :mod:`.track_errors`.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

__all__ = ['Frame', 'MOTResult', 'evaluate_mot', 'frames_from_states', 'pair_frames_by_stamp', 'nearest_stamp']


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
