"""Hit rate of OpenCV's default HOG people detector on the simulator's rendered people, by distance.

    python bench/bench_sim_hog.py [--world campus] [--trials 24] [--width 320 --height 240]
                                  [--distances 2.5 3 3.5 4 5 6 7 8 10] [--seed 1]

One person at a time stands or walks in front of the golf cart's camera on area A's road (random
heading, gait phase, stature and lateral offset), over the real background of the campus. A hit
is a HOG window whose centre lies in the person's projected box with a height 0.8-2.2 times the
person's. Columns: the raw frame, the frame after jpeg (quality 65, as in the demo bag), and the
raw frame upscaled 2x (what a verifier can do for far people); plus false positives per frame
on the same frames without the person. HOG runs with winStride (4, 4), padding (8, 8), scale 1.05.
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault('AMENT_PREFIX_PATH', str(ROOT / '.venv'))

from pedsem_ros.core.geometry import Pose2D  # noqa: E402
from pedsem_ros.sim.body import PeopleState, skeleton  # noqa: E402
from pedsem_ros.sim.camera import Camera, CameraConfig, hog_people_detector  # noqa: E402
from pedsem_ros.sim.world import load_world  # noqa: E402


def _hit(rects, box, scale: float = 1.0) -> bool:
    for x, y, w, h in np.asarray(rects, dtype=float).reshape(-1, 4) / scale:
        cx, cy = x + w / 2.0, y + h / 2.0
        if box[0] - 5 <= cx <= box[2] + 5 and box[1] <= cy <= box[3] and 0.8 <= h / max(box[3] - box[1], 1.0) <= 2.2:
            return True
    return False


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--world', default='campus')
    parser.add_argument('--trials', type=int, default=24)
    parser.add_argument('--width', type=int, default=320)
    parser.add_argument('--height', type=int, default=240)
    parser.add_argument('--distances', type=float, nargs='+', default=[2.5, 3, 3.5, 4, 5, 6, 7, 8, 10])
    parser.add_argument('--seed', type=int, default=1)
    args = parser.parse_args(argv)
    world = load_world(args.world)
    camera = Camera(world, CameraConfig(width=args.width, height=args.height))
    hog = hog_people_detector()
    params = dict(winStride=(4, 4), padding=(8, 8), scale=1.05)
    rng = np.random.default_rng(args.seed)
    print(f'camera {args.width}x{args.height}, hfov {camera.config.hfov_deg} deg, f = {camera.fx:.0f} px; '
          f'{args.trials} trials per distance')
    print(f'{"distance m":>10s} {"person px":>9s} {"raw":>6s} {"jpeg":>6s} {"2x up":>6s} {"false/frame":>11s}')
    for d in args.distances:
        hits = np.zeros(3)
        false_pos = 0
        heights = []
        for _ in range(args.trials):
            x0 = rng.uniform(40.0, 170.0)
            base = Pose2D(x0, 41.2, 0.0)
            heading = rng.uniform(-np.pi, np.pi)
            speed = rng.choice([0.0, 1.3])
            person = PeopleState.single(x0 + camera.config.pose[0] + d, 41.2 + rng.uniform(-1.0, 1.5),
                                        heading=heading, speed=speed, phase=rng.uniform(0, 2 * np.pi),
                                        stature=float(np.clip(rng.normal(1.72, 0.08), 1.5, 1.95)), person_id=1)
            uv, _ = camera.project(base, skeleton(person)[0])
            box = np.concatenate([uv.min(axis=0), uv.max(axis=0)])
            heights.append(box[3] - box[1])
            img = camera.render(base, person, rng)
            rects, _ = hog.detectMultiScale(img, **params)
            hits[0] += _hit(rects, box)
            ok, jpg = cv2.imencode('.jpg', img, [cv2.IMWRITE_JPEG_QUALITY, 65])
            rects, _ = hog.detectMultiScale(cv2.imdecode(jpg, cv2.IMREAD_COLOR), **params)
            hits[1] += _hit(rects, box)
            rects, _ = hog.detectMultiScale(cv2.resize(img, None, fx=2.0, fy=2.0, interpolation=cv2.INTER_LINEAR), **params)
            hits[2] += _hit(rects, box, 2.0)
            empty = camera.render(base, PeopleState.empty(), rng)
            rects, _ = hog.detectMultiScale(empty, **params)
            false_pos += len(np.asarray(rects).reshape(-1, 4))
        rate = hits / args.trials
        print(f'{d:10.1f} {np.median(heights):9.0f} {rate[0]:6.2f} {rate[1]:6.2f} {rate[2]:6.2f} '
              f'{false_pos / args.trials:11.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
