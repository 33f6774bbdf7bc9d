"""Camera verification: projection, person boxes, HOG verdicts, fusion, image pairing."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pedsem_ros.core.geometry import Transform3D
from pedsem_ros.perception.camera_verification import (
    VERDICT_NONE,
    VERDICT_REJECTED,
    VERDICT_VERIFIED,
    CameraError,
    CameraModel,
    HogVerifier,
    NearestImageMatcher,
    OutOfOrderError,
    VerificationParams,
    as_gray_image,
    fuse_confidence,
    person_boxes,
)

# The simulator's camera: 320 x 240, 60 deg horizontal FOV, optical frame 1.8 m ahead, 1.25 m up.
FX = 160.0 / math.tan(math.radians(30.0))
K = [FX, 0.0, 159.5, 0.0, FX, 119.5, 0.0, 0.0, 1.0]
POSE = [1.8, 0.0, 1.25, -math.pi / 2, 0.0, -math.pi / 2]


def sim_camera(**kwargs) -> CameraModel:
    args = dict(k=K, d=[], width=320, height=240, camera_pose=POSE)
    args.update(kwargs)
    return CameraModel.from_camera_info(**args)


def test_projection_known_answers():
    cam = sim_camera()
    # a point straight ahead at camera height lands on the principal point
    uv, depth = cam.project(np.array([[6.0, 0.0, 1.25]]))
    np.testing.assert_allclose(uv, [[159.5, 119.5]], atol=1e-9)
    assert depth[0] == pytest.approx(4.2)
    # left in base_link (+y) is left in the image (smaller u); up (+z) is up (smaller v)
    uv, _ = cam.project(np.array([[6.0, 1.0, 1.25], [6.0, 0.0, 2.25]]))
    assert uv[0, 0] == pytest.approx(159.5 - FX / 4.2)
    assert uv[1, 1] == pytest.approx(119.5 - FX / 4.2)
    # behind the camera: no pixel
    uv, depth = cam.project(np.array([[0.0, 0.0, 1.0]]))
    assert np.all(np.isnan(uv)) and depth[0] < 0


def test_distortion_goes_through_opencv():
    cam = sim_camera(d=[0.1, 0.0, 0.0, 0.0, 0.0])
    plain = sim_camera()
    uv_d, _ = cam.project(np.array([[6.0, 1.0, 0.25]]))
    uv_p, _ = plain.project(np.array([[6.0, 1.0, 0.25]]))
    r2 = ((uv_p - [159.5, 119.5]) / FX) ** 2
    expected = [159.5, 119.5] + (uv_p - [159.5, 119.5]) * (1 + 0.1 * r2.sum())
    np.testing.assert_allclose(uv_d, expected, rtol=1e-9)


def test_person_box_height_and_placement():
    cam = sim_camera()
    boxes, front = person_boxes(cam, np.array([[6.0, 0.0], [-3.0, 0.0]]), 1.7, 0.7)
    assert front.tolist() == [True, False]
    u0, v0, u1, v1 = boxes[0]
    assert v1 - v0 == pytest.approx(FX * 1.7 / 4.2, rel=1e-3)   # height f H / depth
    assert v1 == pytest.approx(119.5 + FX * 1.25 / 4.2, rel=1e-3)  # feet on the ground
    assert 0.5 * (u0 + u1) == pytest.approx(159.5, abs=1e-6)
    assert u1 - u0 == pytest.approx(FX * 0.7 / 4.2, rel=1e-2)


@pytest.mark.parametrize('bad', [dict(k=[0.0] * 9), dict(k=[1.0] * 4), dict(width=0), dict(d=[np.nan])])
def test_bad_camera_info_raises(bad):
    with pytest.raises(CameraError):
        sim_camera(**bad)


def test_image_checks():
    with pytest.raises(CameraError):
        as_gray_image(np.zeros((10, 10), dtype=np.float32))
    with pytest.raises(CameraError):
        as_gray_image(np.zeros((10, 10, 2), dtype=np.uint8))
    assert as_gray_image(np.zeros((10, 12, 3), dtype=np.uint8)).shape == (10, 12)
    assert as_gray_image(np.zeros((10, 12, 4), dtype=np.uint8)).shape == (10, 12)
    verifier = HogVerifier()
    with pytest.raises(CameraError):  # 240 x 320 expected
        verifier.verify(np.zeros((100, 100, 3), dtype=np.uint8), sim_camera(), np.array([[6.0, 0.0]]), np.ones(1))


def test_hog_verdicts_on_a_real_frame(shared_data):
    cv2 = pytest.importorskip('cv2')
    path = shared_data / 'camera' / 'ucy_zara01_clean.png'
    if not path.exists():
        pytest.skip(f'{path} not found')
    image = cv2.imread(str(path))
    # Boxes (u0, v0, u1, v1) around people that OpenCV's HOG finds in this frame (hog_baseline.txt),
    # and around empty pavement, a shop front and a parked car.
    people = [[514, 302, 568, 411], [197, 208, 235, 283], [300, 320, 345, 430]]
    empty = [[600, 430, 654, 539], [380, 440, 434, 549], [30, 330, 84, 439], [640, 150, 690, 250]]
    verifier = HogVerifier()
    verdict = verifier.verify_boxes(image, np.array(people + empty, dtype=float))
    np.testing.assert_array_equal(verdict[:3], VERDICT_VERIFIED)
    np.testing.assert_array_equal(verdict[3:], VERDICT_REJECTED)
    # too small, or mostly outside the image: no verdict
    tiny_or_out = np.array([[100, 100, 110, 130], [700, 100, 760, 220], [np.nan, 0, 1, 1]], dtype=float)
    np.testing.assert_array_equal(verifier.verify_boxes(image, tiny_or_out), VERDICT_NONE)


def test_verify_respects_score_and_count_limits_and_caches():
    verifier = HogVerifier(VerificationParams(max_verifications=2, min_score=0.3))
    image = np.full((240, 320), 128, dtype=np.uint8)
    xy = np.array([[6.0, 0.0], [7.0, 1.0], [8.0, -1.0], [6.5, 0.5]])
    score = np.array([0.9, 0.2, 0.8, 0.7])
    verdict = verifier.verify(image, sim_camera(), xy, score)
    # the two best scores above 0.3 are judged (a flat grey image has nobody), the rest not
    np.testing.assert_array_equal(verdict, [VERDICT_REJECTED, VERDICT_NONE, VERDICT_REJECTED, VERDICT_NONE])
    searches = verifier.searches
    assert np.array_equal(verifier.verify(image, sim_camera(), xy, score), verdict)
    assert verifier.searches == searches  # same image, same boxes: served from the cache


def test_fuse_confidence():
    score = np.array([0.5, 0.5, 0.5, 0.9])
    verdict = np.array([1, 0, -1, 1])
    conf = fuse_confidence(score, verdict, 1.5, -0.5)
    assert conf[0] == pytest.approx(1 / (1 + math.exp(-1.5)))
    assert conf[1] == pytest.approx(1 / (1 + math.exp(0.5)))
    assert conf[2] == 0.5
    assert conf[3] > 0.9
    assert np.all((conf >= 0) & (conf <= 1))


def test_nearest_image_matcher():
    m = NearestImageMatcher(max_time_offset=0.1, camera_timeout=1.0)
    # no camera yet: released at once without an image
    assert m.add_item(0.0, 'a') == [(0.0, 'a', None)]
    assert m.add_image(0.05, 'img1') == []
    # an item after the newest image waits for the next image
    assert m.add_item(0.10, 'b') == []
    assert m.add_item(0.13, 'c') == []
    out = m.add_image(0.12, 'img2')  # >= 0.10: b is decided (nearest img2); c still waits
    assert out == [(0.10, 'b', 'img2')]
    out = m.add_item(0.30, 'd')       # 0.30 > 0.13 + 0.1: c gets the nearest within the slop
    assert out == [(0.13, 'c', 'img2')]
    assert m.pending() == 1
    assert m.flush() == [(0.30, 'd', None)]  # no image within 0.1 s
    with pytest.raises(OutOfOrderError):
        m.add_image(0.12, 'again')
    # the camera went silent: items pass without waiting
    assert m.add_item(2.0, 'e') == [(2.0, 'e', None)]
    with pytest.raises(ValueError):
        NearestImageMatcher(-1.0, 1.0)


def test_camera_model_pose_is_used():
    # the same camera mounted 1 m further left sees the point 1 m to the right of its axis
    cam = CameraModel.from_camera_info(K, [], 320, 240, Transform3D.from_xyz_rpy([1.8, 1.0, 1.25] + POSE[3:]))
    uv, _ = cam.project(np.array([[6.0, 0.0, 1.25]]))
    assert uv[0, 0] == pytest.approx(159.5 + FX / 4.2)
