"""Inputs for the tracking benchmarks and tests: synthetic walkers seen from a moving vehicle,
and real ETH/UCY trajectories (``obsmat.txt``).

Positions in metres, stamps in seconds; the synthetic scenario's ground truth is in ``odom`` and
its detections in ``base_link``.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ['Scenario', 'synthetic_scenario', 'load_obsmat']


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
