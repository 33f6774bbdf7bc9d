"""Calibrate the laser detector's person scores on real labelled people: ``python -m pedsem_ros.perception.calibrate_detector``.

The data is a labelled scan sequence (:class:`~pedsem_ros.evaluation.detection_metrics.ScanSequence`,
e.g. ``person_following_outdoor_1`` of leg_tracker_benchmarks). It is split by **time blocks**
(:func:`time_block_split`): blocks of ``block_seconds`` from the first scan, the even ones to fit
the calibration, the odd ones held out for the benchmark and the tests. Blocks, not single scans,
because consecutive scans 0.1 s apart show the same person in nearly the same place: a scan-wise
split would test on copies of the fitting data.

On the labelled scans of the calibration blocks every hypothesis before suppression
(:meth:`LaserPersonDetector.candidates`) is labelled 1 when it lies within ``radius`` of a
labelled person of its scan, 0 otherwise. A Platt scaling is fitted per kind (pair, narrow
single, wide single; :mod:`~pedsem_ros.perception.score_calibration`). Then the detector runs
with it (suppression included) on the same scans, and the threshold of the best F1 of that
precision-recall curve becomes ``f1_log_odds``, so that 0.5 is the best-F1 point. The result is
written into the model file's ``"calibration"`` (plain JSON, the model's other numbers unchanged).
"""
from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from pedsem_ros.evaluation.detection_metrics import ScanSequence, pr_curve
from pedsem_ros.perception.detector import LaserPersonDetector, non_maximum_suppression
from pedsem_ros.perception.leg_classifier import ModelFormatError, TreeEnsembleClassifier, write_model_dict
from pedsem_ros.perception.score_calibration import (
    DEFAULT_WIDE_CLUSTER_WIDTH,
    KIND_NAMES,
    KIND_PAIR,
    KIND_SINGLE_NARROW,
    KIND_SINGLE_WIDE,
    CalibrationError,
    PersonScoreCalibration,
    PlattCalibrator,
)
from pedsem_ros.perception.segmentation import ScanError

#: Fewest samples of each class for a kind to get its own Platt scaling; below it the kind
#: shares the fit of all singles (two parameters need a few dozen samples to be stable).
MIN_CLASS_SAMPLES = 30


def time_block_split(stamps: np.ndarray, block_seconds: float = 60.0) -> np.ndarray:
    """(N,) True for scans in the even time blocks (calibration), False in the odd ones (held out).

    Blocks are ``block_seconds`` long from the first stamp (s).
    """
    stamps = np.asarray(stamps, dtype=np.float64)
    if not block_seconds > 0.0:
        raise ValueError(f'block_seconds must be > 0, got {block_seconds}')
    if stamps.size == 0:
        return np.zeros(0, dtype=bool)
    block = np.floor((stamps - stamps.min()) / block_seconds).astype(np.int64)
    return block % 2 == 0


def frame_candidates(detector: LaserPersonDetector, seq: ScanSequence, frames: np.ndarray,
                     wide_cluster_width: float) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per frame: (xy (H, 2) m, kind (H,), raw log-odds (H,)) of every hypothesis before suppression.

    Singles wider than ``wide_cluster_width`` (m) are of the wide kind, whatever the model holds.
    """
    out = []
    for k in frames:  # one scan at a time, as the detector runs
        try:
            seg = detector.segment(seq.ranges[k], seq.angle_min, seq.angle_increment, seq.range_min, seq.range_max)
        except ScanError:
            seg = None
        if seg is None:
            out.append((np.zeros((0, 2)), np.zeros(0, np.int64), np.zeros(0)))
            continue
        xy, kind, raw, width, _ = detector.candidates(seg)
        single = kind != KIND_PAIR
        kind = np.where(single, np.where(width > wide_cluster_width, KIND_SINGLE_WIDE, KIND_SINGLE_NARROW), kind)
        out.append((xy, kind, raw))
    return out


def _near_person(xy: np.ndarray, people: np.ndarray, radius: float) -> np.ndarray:
    if people.shape[0] == 0 or xy.shape[0] == 0:
        return np.zeros(xy.shape[0], dtype=bool)
    d = np.hypot(xy[:, None, 0] - people[None, :, 0], xy[:, None, 1] - people[None, :, 1])
    return d.min(axis=1) <= radius


def fit_person_calibration(detector: LaserPersonDetector, seq: ScanSequence, frames: np.ndarray, *,
                           radius: float = 0.5, wide_cluster_width: float = DEFAULT_WIDE_CLUSTER_WIDTH,
                           info: dict[str, Any] | None = None) -> PersonScoreCalibration:
    """Per-kind Platt scaling and best-F1 shift fitted on the labelled scans ``frames`` of ``seq``.

    radius: match radius of a hypothesis to a labelled person, m (the benchmark's).
    Raises CalibrationError when the frames hold too few hypotheses of a class.
    """
    frames = np.asarray(frames, dtype=np.int64)
    gt_by_frame = {int(f): seq.gt_xy[seq.gt_frame == f] for f in np.unique(seq.gt_frame)}
    cands = frame_candidates(detector, seq, frames, wide_cluster_width)
    kinds, raws, labels = [], [], []
    for k, (xy, kind, raw) in zip(frames.tolist(), cands):
        kinds.append(kind)
        raws.append(raw)
        labels.append(_near_person(xy, gt_by_frame.get(k, np.zeros((0, 2))), radius))
    kind, raw, label = np.concatenate(kinds), np.concatenate(raws), np.concatenate(labels)
    counts = {name: {'hypotheses': int((kind == i).sum()), 'near_a_person': int(label[kind == i].sum())}
              for i, name in enumerate(KIND_NAMES)}

    def enough(mask: np.ndarray) -> bool:
        n_pos = int(label[mask].sum())
        return n_pos >= MIN_CLASS_SAMPLES and int(mask.sum()) - n_pos >= MIN_CLASS_SAMPLES

    slope, intercept, shared = [], [], []
    singles = kind != KIND_PAIR
    for i, name in enumerate(KIND_NAMES):
        mask = kind == i
        if not enough(mask):
            if i == KIND_PAIR or not enough(singles):
                raise CalibrationError(f'too few {name} hypotheses to calibrate ({counts[name]}; '
                                       f'{MIN_CLASS_SAMPLES} of each class needed)')
            mask = singles
            shared.append(name)
        platt = PlattCalibrator().fit(raw[mask], label[mask])
        if not platt.coef_ > 0.0:
            raise CalibrationError(f'the {name} scores do not rank people above the rest (Platt slope '
                                   f'{platt.coef_:.3g})')
        slope.append(platt.coef_)
        intercept.append(platt.intercept_)
    cal = PersonScoreCalibration(tuple(slope), tuple(intercept), 0.0, wide_cluster_width)

    # The best-F1 threshold of the calibrated detector, suppression included.
    det_f, det_xy, det_s = [], [], []
    for k, (xy, kd, rw) in zip(frames.tolist(), cands):
        if kd.size == 0:
            continue
        score = cal.probability(kd, rw)
        keep = non_maximum_suppression(xy, score, detector.params.nms_radius)
        det_f.append(np.full(keep.size, k))
        det_xy.append(xy[keep])
        det_s.append(score[keep])
    in_frames = np.isin(seq.gt_frame, frames)
    curve = pr_curve(np.concatenate(det_f), np.concatenate(det_xy), np.concatenate(det_s),
                     seq.gt_frame[in_frames], seq.gt_xy[in_frames], radius=radius)
    best = curve.best_f1()
    if not 0.0 < best.threshold < 1.0:
        raise CalibrationError(f'no usable best-F1 threshold ({best.threshold})')
    # Midway (in log-odds) between the best point's score and the next lower one, so that the
    # published 0.5 falls between two hypotheses, not on one (rounding cannot move it across).
    lower = curve.scores[curve.scores < best.threshold]
    z_best = np.log(best.threshold) - np.log1p(-best.threshold)
    if lower.size and 0.0 < lower[0] < 1.0:
        z_best = 0.5 * (z_best + np.log(lower[0]) - np.log1p(-lower[0]))
    meta = dict(info or {})
    meta.update({'labelled_scans': int(frames.size), 'people': int(in_frames.sum()), 'match_radius_m': radius,
                 'hypotheses': counts, 'kinds_sharing_the_singles_fit': shared,
                 'best_f1': round(best.f1, 4), 'best_f1_precision': round(best.precision, 4),
                 'best_f1_recall': round(best.recall, 4), 'best_f1_probability_threshold': round(best.threshold, 4),
                 'ap': round(curve.ap, 4)})
    return replace(cal, f1_log_odds=float(z_best), info=meta)


def calibrate_model_file(model_path: str | Path, data_dir: str | Path, out_path: str | Path | None = None, *,
                         block_seconds: float = 60.0, radius: float = 0.5,
                         wide_cluster_width: float = DEFAULT_WIDE_CLUSTER_WIDTH,
                         detector_params: Any = None) -> tuple[Path, PersonScoreCalibration]:
    """Fit the calibration of a leg model on ``data_dir`` (person_following benchmark layout) and
    write the model with it to ``out_path`` (default: in place). Returns (path, calibration)."""
    from pedsem_ros.evaluation.detection_metrics import load_person_following_benchmark
    from pedsem_ros.perception.detector import LaserDetectorParams

    model_path = Path(model_path)
    data = json.loads(model_path.read_text(encoding='utf-8'))
    data.pop('calibration', None)  # the leg probabilities alone are calibrated
    model = TreeEnsembleClassifier(data)
    detector = LaserPersonDetector(model, detector_params or LaserDetectorParams())
    seq = load_person_following_benchmark(str(data_dir))
    split = time_block_split(seq.stamp, block_seconds)
    labelled = seq.labelled_frames
    fit_frames = labelled[split[labelled]]
    info = {'data': Path(data_dir).name,
            'split': f'time blocks of {block_seconds:g} s from the first scan: even blocks fit the calibration, '
                     f'odd blocks are held out',
            'block_seconds': block_seconds,
            'held_out_labelled_scans': int((~split[labelled]).sum())}
    cal = fit_person_calibration(detector, seq, fit_frames, radius=radius, wide_cluster_width=wide_cluster_width,
                                 info=info)
    data['calibration'] = cal.to_dict()
    TreeEnsembleClassifier(data)  # the file that is written reads back
    return write_model_dict(data, out_path or model_path), cal


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m pedsem_ros.perception.calibrate_detector',
                                     description='Calibrate the leg model\'s person scores on real labelled scans.')
    parser.add_argument('--data', type=Path, required=True,
                        help='labelled scans: a person_following_outdoor_1 directory (leg_tracker_benchmarks)')
    parser.add_argument('--model', type=Path, default=Path('models') / 'leg_detector.json',
                        help='leg model JSON (default models/leg_detector.json)')
    parser.add_argument('--out', type=Path, default=None, help='output model file (default: the model, in place)')
    parser.add_argument('--block-seconds', type=float, default=60.0, help='time-block length of the split, s')
    parser.add_argument('--radius', type=float, default=0.5, help='match radius to a labelled person, m')
    parser.add_argument('--wide-cluster-width', type=float, default=DEFAULT_WIDE_CLUSTER_WIDTH,
                        help='singles wider than this are two merged legs, m')
    args = parser.parse_args(argv)
    try:
        path, cal = calibrate_model_file(args.model, args.data, args.out, block_seconds=args.block_seconds,
                                         radius=args.radius, wide_cluster_width=args.wide_cluster_width)
    except (OSError, ValueError, KeyError, ModelFormatError) as err:  # CalibrationError is a ValueError
        print(f'calibrate_detector: error: {err}', file=sys.stderr)
        return 1
    info = cal.info or {}
    print(f"calibrated on {info.get('labelled_scans')} labelled scans ({info.get('split')}); "
          f"{info.get('held_out_labelled_scans')} held out")
    for i, name in enumerate(KIND_NAMES):
        print(f'  {name:14s} slope {cal.slope[i]:.3f} intercept {cal.intercept[i]:+.3f}  '
              f"{info['hypotheses'][name]}")
    print(f"  best F1 {info['best_f1']:.3f} at probability {info['best_f1_probability_threshold']:.3f} "
          f'-> score 0.5 (log-odds shift {cal.f1_log_odds:+.3f})')
    print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
