"""The replay's ``report.json`` and ``report.md``: counts, timings and, with ground truth, quality.

Counts come from the nodes (tracks by class, cluster sizes, rejected inputs by reason). Timings
come from the session. When the simulator's ground truth lies beside the bag, every quality
figure of the earlier stages is computed from what the nodes published, read back from the
output bag: detection precision/recall at 0.5 m, tracking MOTA/IDF1, the error of completed
tracks in ``map``, the activity model's direction and speed against the true flows, and the
semantic layers and entrance/exit objects against the true layers.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__, topics

__all__ = ['build_report', 'write_report', 'ground_truth_frame', 'FRAGMENT_CELLS', 'DETECTION_RANGE', 'DETECTION_HALF_FOV']

#: Fragment size removed in the "fragments removed" semantic figures (cells, as docs/semantics.md).
FRAGMENT_CELLS = 12
#: Detections are scored where the LIDAR can see: this far in front of base_link (m) ...
DETECTION_RANGE = 20.0
#: ... and within this bearing (rad), the LD-MRS's half field of view.
DETECTION_HALF_FOV = math.radians(42.5)


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        return None if not math.isfinite(float(value)) else round(float(value), 6)
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    return value


def _recorded(work: Path, wanted: set[str]) -> dict[str, list[tuple[int, Any]]]:
    """Messages of ``wanted`` topics (resolved names) from the output bag."""
    from ..bag import BagReader
    out: dict[str, list[tuple[int, Any]]] = {t: [] for t in wanted}
    bag = work / 'bag'
    if not bag.exists():
        return out
    with BagReader(bag) as reader:
        for m in reader.messages(topics=wanted):
            out[m.topic].append((m.t_ns, m.msg))
    return out


def ground_truth_frame(msg: Any) -> tuple[float, np.ndarray, np.ndarray]:
    """One ``ground_truth/pedestrians*`` message -> ``(stamp s, person ids, (n, 2) positions m)``."""
    from ..conversions.encoding import decode_ground_truth
    from ..conversions.time import time_msg_to_sec
    rows = decode_ground_truth(msg)
    return (time_msg_to_sec(msg.header.stamp), rows['person_id'].astype(np.int64),
            np.column_stack([rows['x'], rows['y']]).astype(np.float64))


def _detection_quality(detections: list[tuple[int, Any]], gt_base: list[tuple[float, np.ndarray, np.ndarray]]) -> dict:
    """Precision/recall at 0.5 m and AP of the published detections, in front of the LIDAR."""
    from ..conversions.encoding import decode_detections
    from ..conversions.time import time_msg_to_sec
    from ..evaluation.detection_metrics import pr_curve, precision_recall
    from ..evaluation.tracking_metrics import nearest_stamp
    if not detections or not gt_base:
        return {}
    gt_t = np.array([g[0] for g in gt_base])

    def visible(xy: np.ndarray) -> np.ndarray:
        return (np.hypot(xy[:, 0], xy[:, 1]) <= DETECTION_RANGE) & (xy[:, 0] > 0) \
            & (np.abs(np.arctan2(xy[:, 1], xy[:, 0])) <= DETECTION_HALF_FOV)

    det_frame, det_xy, det_score, gt_frame, gt_xy = [], [], [], [], []
    for frame, (_, msg) in enumerate(detections):
        j = nearest_stamp(gt_t, time_msg_to_sec(msg.header.stamp), 0.04)
        if j is None:
            continue
        rows = decode_detections(msg)
        xy = np.column_stack([rows['x'], rows['y']]).astype(np.float64)
        keep = visible(xy)
        det_frame.append(np.full(int(keep.sum()), frame))
        det_xy.append(xy[keep])
        det_score.append(rows['confidence'][keep].astype(np.float64))
        truth = gt_base[j][2][visible(gt_base[j][2])]
        gt_frame.append(np.full(len(truth), frame))
        gt_xy.append(truth)
    if not det_frame:
        return {}
    args = (np.concatenate(det_frame), np.concatenate(det_xy).reshape(-1, 2), np.concatenate(det_score),
            np.concatenate(gt_frame), np.concatenate(gt_xy).reshape(-1, 2))
    pr = precision_recall(*args, radius=0.5, threshold=0.5)
    curve = pr_curve(*args, radius=0.5)
    return {'region': f'base_link, x > 0, range <= {DETECTION_RANGE:g} m, |bearing| <= '
                      f'{math.degrees(DETECTION_HALF_FOV):g} deg',
            'radius_m': 0.5, 'threshold': 0.5, 'precision': pr.precision, 'recall': pr.recall,
            'average_precision': curve.ap, 'true_people': int(sum(len(g) for g in gt_xy)),
            'note': 'occluded people count as misses, so recall is a lower bound'}


def _tracking_quality(tracked_map: list[tuple[int, Any]], gt_map: list[tuple[float, np.ndarray, np.ndarray]],
                      tracks: list) -> dict:
    from ..conversions.encoding import TRACK_CONFIRMED, decode_tracks
    from ..conversions.time import time_msg_to_sec
    from ..evaluation.track_errors import completed_track_errors
    from ..evaluation.tracking_metrics import evaluate_mot, pair_frames_by_stamp
    out: dict[str, Any] = {}
    if tracked_map and gt_map:
        hyp = []
        for _, msg in tracked_map:
            rows = decode_tracks(msg)
            rows = rows[rows['status'] == TRACK_CONFIRMED]
            hyp.append((time_msg_to_sec(msg.header.stamp), rows['track_id'].astype(np.int64),
                        np.column_stack([rows['x'], rows['y']]).astype(np.float64)))
        frames = pair_frames_by_stamp(gt_map, hyp, max_offset=0.04)
        # Score the people the vehicle could have tracked: those within range of a hypothesis
        # frame's confirmed tracks would bias the figure, so keep every person and report it.
        mot = evaluate_mot(frames, threshold=0.5).as_dict()
        out['mot'] = {k: mot[k] for k in ('frames', 'mota', 'motp', 'idf1', 'id_switches', 'false_positives',
                                          'misses', 'matches', 'gt_tracks', 'hyp_tracks')}
        out['mot']['note'] = ('every simulated person counts, also those never in view: MOTA and recall are '
                              'lower bounds; precision-type figures are meaningful')
    if tracks and gt_map:
        out['completed_track_error'] = completed_track_errors(tracks, gt_map, threshold=1.0, max_offset=0.04).summary()
    return out


def build_report(session: Any, result: dict[str, Any], nodes: list, mode: str, files: dict[str, Path | None],
                 work: Path, sim_seconds: float) -> dict[str, Any]:
    """Everything ``report.json`` holds (see the module docstring)."""
    learner, mapper = result['learner'], result['mapper']
    summary = dict(getattr(learner, 'summary', {}) or {})
    play = session.timings.get('play_s', float('nan'))
    report: dict[str, Any] = {
        'pedsem_ros': __version__,
        'mode': mode,
        'bags': [str(p.path) for p in session.plans],
        'road_map': str(files['road_map']) if files['road_map'] else None,
        'road_links': str(files['road_links']) if files['road_links'] else None,
        'simulated_seconds': sim_seconds,
        'messages_replayed': sum(p.message_count for p in session.plans),
        'timings': dict(session.timings),
        'replay_rate_x_real_time': sim_seconds / play if play and play > 0 else None,
        'counts': {
            'tracks_total': summary.get('tracks_total', 0),
            'moving': summary.get('moving', 0), 'static': summary.get('static', 0), 'noisy': summary.get('noisy', 0),
            'cluster_a': summary.get('cluster_a', 0), 'cluster_b': summary.get('cluster_b', 0),
            'tuples': summary.get('tuples', 0),
            'entrance_exit_objects': len(mapper.result.ee_objects) if getattr(mapper, 'result', None) else 0,
        },
        'activity_hyperparameters': summary.get('hyperparameters', {}),
        'semantic_timings_s': getattr(getattr(mapper, 'result', None), 'timings', {}),
        'rejected_inputs': {n.get_name(): dict(n.error_counts) for n in nodes if n.error_counts},
        'outputs': sorted(str(p.relative_to(work)) for p in work.rglob('*') if p.is_file() and p.name != 'report.md'),
    }
    ground_truth = files.get('ground_truth')
    if ground_truth is not None and Path(ground_truth).exists():
        report['quality'] = _quality(session, result, mode, files, work)
    return _jsonable(report)


def _quality(session: Any, result: dict[str, Any], mode: str, files: dict[str, Path | None], work: Path) -> dict:
    from ..core.tracks import points_to_tracks
    from ..evaluation.semantic_metrics import evaluate_against_dataset
    mapper = result['mapper']
    dataset_root = Path(files['ground_truth']).parent
    quality: dict[str, Any] = {}
    if mapper is not None:   # None: no road prior, so no semantic layers to score
        quality['semantic'] = evaluate_against_dataset(mapper.result, mapper.road, dataset_root,
                                                       fragment_cells=FRAGMENT_CELLS)
    if mode == 'sensors':
        recorded = _recorded(work, {'/' + topics.DETECTIONS, '/' + topics.TRACKED_MAP, '/' + topics.COMPLETED_TRACKS})
        truth = session.read_ground_truth_frames()
        gt_base = truth.get(topics.GT_PEDESTRIANS_BASE, [])
        gt_map = truth.get(topics.GT_PEDESTRIANS, [])
        quality['detection'] = _detection_quality(recorded['/' + topics.DETECTIONS], gt_base)
        from ..conversions.encoding import decode_completed_tracks
        rows = [decode_completed_tracks(m) for _, m in recorded['/' + topics.COMPLETED_TRACKS]]
        tracks = points_to_tracks(np.concatenate(rows)) if rows else []
        quality['tracking'] = _tracking_quality(recorded['/' + topics.TRACKED_MAP], gt_map, tracks)
    activity = _activity_quality(result, dataset_root)
    if activity:
        quality['activity'] = activity
    return quality


def _activity_quality(result: dict[str, Any], dataset_root: Path) -> dict:
    """Direction and speed of the learned model against the ground truth."""
    from ..evaluation.activity_metrics import evaluate_activity_against_dataset
    return evaluate_activity_against_dataset(result['learner'], result['layers'], dataset_root)


def _fmt(value: Any, digits: int = 3) -> str:
    if value is None:
        return '—'
    if isinstance(value, float):
        return f'{value:.{digits}f}'
    return str(value)


def write_report(report: dict[str, Any], work: Path) -> None:
    """``report.json`` (everything) and a short ``report.md`` (the figures people read first)."""
    (work / 'report.json').write_text(json.dumps(report, indent=2, sort_keys=False) + '\n')
    c = report['counts']
    lines = [
        '# pedsem replay report', '',
        f"- bags: {', '.join(report['bags'])} ({report['mode']})",
        f"- replayed {report['messages_replayed']} messages, {report['simulated_seconds']:.1f} s of data, "
        f"played at {_fmt(report['replay_rate_x_real_time'], 1)}x real time; total {report['timings'].get('total_s', 0):.1f} s",
        f"- tracks: {c['tracks_total']} ({c['moving']} moving, {c['static']} static, {c['noisy']} noisy); "
        f"clusters A/B: {c['cluster_a']}/{c['cluster_b']}; {c['tuples']} tuples",
        (f"- entrance/exit objects: {c['entrance_exit_objects']}" if report.get('road_map')
         else '- semantic layers: none (no road prior)'),
        f"- timings: playing the bags {report['timings'].get('play_s', 0):.1f} s, learning and mapping "
        f"{report['timings'].get('learn_and_map_s', 0):.1f} s",
    ]
    lines += [f'- warning: {text}' for text in report.get('warnings', [])]
    if report.get('rejected_inputs'):
        lines.append('- rejected inputs: ' + '; '.join(f'{node}: ' + ', '.join(f'{k} {v}' for k, v in counts.items())
                                                      for node, counts in report['rejected_inputs'].items()))
    quality = report.get('quality')
    if quality:
        lines += ['', '## Quality against the ground truth', '']
        sem = quality.get('semantic', {}).get('unfiltered', {}).get('all', {})
        if sem:
            lines += ['| layer | precision | recall | IoU |', '|---|---|---|---|']
        for name in ('path', 'entrance_exit', 'crossing', 'sidewalk'):
            if name in sem:
                m = sem[name]
                lines.append(f"| {name} | {_fmt(m['precision'])} | {_fmt(m['recall'])} | {_fmt(m['iou'])} |")
        ee = sem.get('entrance_exit_objects', {})
        if ee:
            lines += ['', f"Entrance/exit objects within 3 m: {ee['matched']} of {ee['true']} true points found, "
                          f"{ee['predicted']} predicted, mean error {_fmt(ee['mean_error_m'], 2)} m."]
        filtered = quality.get('semantic', {}).get('fragments_removed', {}).get('all', {})
        if 'crossing' in filtered:
            lines.append(f"Crossing accuracy (share of labelled cells truly crossing): "
                         f"{_fmt(sem['crossing']['precision'])}, {_fmt(filtered['crossing']['precision'])} after "
                         f"removing fragments under {quality['semantic'].get('fragment_cells')} cells.")
        det = quality.get('detection') or {}
        if det:
            lines.append(f"Detection at 0.5 m ({det['region']}): P {_fmt(det['precision'])}, "
                         f"R {_fmt(det['recall'])}, AP {_fmt(det['average_precision'])}.")
        trk = quality.get('tracking') or {}
        if 'mot' in trk:
            m = trk['mot']
            lines.append(f"Tracking in map: MOTA {_fmt(m['mota'])}, IDF1 {_fmt(m['idf1'])}, "
                         f"{m['id_switches']} ID switches (every simulated person counts).")
        if 'completed_track_error' in trk:
            e = trk['completed_track_error']
            lines.append(f"Completed tracks vs true positions: median {_fmt(e['median_m'], 2)} m, "
                         f"95th percentile {_fmt(e['p95_m'], 2)} m over {e['points']} observations.")
        act = quality.get('activity') or {}
        if 'axial_direction_error_deg' in act:
            lines.append(f"Learned direction on the true walking ways ({act['way_cells']} cells, "
                         f"{_fmt(100 * act['observed_fraction'], 0)} % observed): axial error median "
                         f"{_fmt(act['axial_direction_error_deg']['median'], 1)} deg, 90th percentile "
                         f"{_fmt(act['axial_direction_error_deg']['p90'], 1)} deg; mean speed there "
                         f"{_fmt(act['speed_mean_on_ways']['median'], 2)} m/s (median over cells).")
    lines += ['', 'Files: ' + ', '.join(f'`{p}`' for p in report['outputs'] if '/' not in p)
              + (', `bag/` (everything the nodes published, mcap)' if any(p.startswith('bag/') for p in report['outputs'])
                 else '')]
    (work / 'report.md').write_text('\n'.join(lines) + '\n')
