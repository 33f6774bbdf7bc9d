"""The detector's engine in a helper process gives what it gives in this process, in order."""
from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from pedsem_ros.nodes.detector import BODY_MODEL, LEG_MODEL, DetectorNode, model_path
from pedsem_ros.perception.camera_verification import CameraModel
from pedsem_ros.perception.detection_worker import DetectionJobRunner, DetectionWorker, JobResult
from test_detection_detector import ANGLE_MIN, INC, N_BEAMS, lidar_body_cloud, person_scan


def _config(**changes) -> dict:
    config = {p.name: p.default for p in DetectorNode.PARAMETERS}
    config['leg_model_path'] = str(model_path('', LEG_MODEL))
    config['body_model_path'] = str(model_path('', BODY_MODEL))
    config.update(changes)
    return config


def _camera() -> CameraModel:
    fx = 160.0 / math.tan(math.radians(30.0))
    return CameraModel.from_camera_info([fx, 0.0, 159.5, 0.0, fx, 119.5, 0.0, 0.0, 1.0], [0.0] * 5, 320, 240,
                                        _config()['camera_pose'])


def _cloud(xyz: np.ndarray, ring: np.ndarray) -> np.ndarray:
    cloud = np.zeros(len(xyz), dtype=[('x', '<f4'), ('y', '<f4'), ('z', '<f4'), ('ring', '<u2')])
    cloud['x'], cloud['y'], cloud['z'], cloud['ring'] = xyz[:, 0], xyz[:, 1], xyz[:, 2], ring
    return cloud


def _jobs() -> list[tuple]:
    """A drive in miniature: scans, clouds and images in stamp order, with bad input among them."""
    rng = np.random.default_rng(11)
    grey = np.full((240, 320, 3), 90, dtype=np.uint8)
    jobs: list[tuple] = [('camera', _camera())]
    for k in range(12):
        t = 10.0 + 0.1 * k
        people = np.array([[2.0 + 0.05 * k, 0.3], [5.0, -1.0 + 0.05 * k]])
        jobs.append(('scan', t, person_scan(people, rng), ANGLE_MIN, INC, 0.05, 30.0))
        xyz, ring = lidar_body_cloud(rng, people + [1.9, 0.0])
        jobs.append(('points', t + 0.02, _cloud(xyz, ring)))
        if k % 2 == 0:
            jobs.append(('image', t + 0.03, 'bgr8', grey))
    jobs.insert(5, ('scan', 9.0, person_scan(np.array([[3.0, 0.0]]), rng), ANGLE_MIN, INC, 0.05, 30.0))  # old
    jobs.insert(8, ('points', 10.5, np.zeros(3, dtype=[('x', '<f4'), ('y', '<f4'), ('z', '<f4')])))     # no ring
    jobs.insert(9, ('scan', 10.25, np.full(N_BEAMS, np.nan), ANGLE_MIN, INC, 0.05, 30.0))            # blind
    jobs.append(('flush',))
    return jobs


def _same(a: JobResult, b: JobResult) -> None:
    assert a.errors == b.errors and a.camera_live == b.camera_live and a.camera_first == b.camera_first
    assert [s for s, _ in a.released] == [s for s, _ in b.released]
    for (_, x), (_, y) in zip(a.released, b.released):
        assert x.dtype == y.dtype and x.tobytes() == y.tobytes()


def test_helper_process_gives_the_results_of_this_process_in_order():
    jobs = _jobs()
    here = DetectionJobRunner(_config())
    expected = [here.run(job) for job in jobs]
    results: list[JobResult] = []
    lost: list[int] = []
    worker = DetectionWorker(_config(), results.append, lambda n, why: lost.append(n))
    try:
        assert all(worker.submit(job) for job in jobs)
        assert worker.wait_idle(30.0) and worker.in_flight == 0
    finally:
        worker.close()
    assert not lost and len(results) == len(expected)
    for a, b in zip(results, expected):
        _same(a, b)
    # the miniature drive exercises what it should: detections, verdicts, and every kind of error
    released = [d for r in expected for _, d in r.released]
    assert sum(len(d) for d in released) > 10 and any(np.any(d['camera'] >= 0) for d in released)
    reasons = {reason for r in expected for reason, _ in r.errors}
    assert reasons == {'out_of_order', 'bad_encoding', 'no_valid_returns'}


def test_rebuild_keeps_the_camera_and_releases_what_waits():
    runner = DetectionJobRunner(_config())
    runner.run(('camera', _camera()))
    runner.run(('image', 0.5, 'bgr8', np.full((240, 320, 3), 90, dtype=np.uint8)))
    rng = np.random.default_rng(3)
    waiting = runner.run(('scan', 1.0, person_scan(np.array([[2.0, 0.0]]), rng), ANGLE_MIN, INC, 0.05, 30.0))
    assert waiting.released == [] and waiting.camera_live  # waits for an image
    rebuilt = runner.run(('rebuild', _config(min_confidence=0.99), True))
    assert [s for s, _ in rebuilt.released] == [1.0]
    assert runner.engine.min_confidence == 0.99 and runner.engine.camera is not None
    runner.run(('rebuild', _config(), False))
    assert runner.engine.camera is None


class _Losses:
    """A worker's ``on_lost``: its ``(count, why)`` calls, and an event the first one sets."""

    def __init__(self) -> None:
        self.calls: list[tuple[int, str]] = []
        self.reported = threading.Event()

    def __call__(self, count: int, why: str) -> None:
        self.calls.append((count, why))
        self.reported.set()


def test_a_helper_that_dies_reports_its_lost_messages_and_takes_no_more():
    lost = _Losses()
    worker = DetectionWorker(_config(), lambda result: None, lost)
    try:
        rng = np.random.default_rng(5)
        scan = person_scan(np.array([[2.0, 0.0]]), rng)
        assert worker.submit(('scan', 1.0, scan, ANGLE_MIN, INC, 0.05, 30.0))
        assert worker.wait_idle(30.0)
        worker.process.kill()
        assert lost.reported.wait(10.0)
        assert lost.calls[0][0] == 0 and 'exit code' in lost.calls[0][1]
        assert not worker.alive and not worker.submit(('flush',))
    finally:
        worker.close()


def test_a_job_that_cannot_be_sent_ends_the_helper_and_says_why():
    """Without a sender no job would reach the helper and the node would wait forever: the
    helper is ended, and every job in flight is reported lost, with the reason."""
    lost = _Losses()
    worker = DetectionWorker(_config(), lambda result: None, lost)
    try:
        assert worker.submit(('camera', lambda: None))   # a lambda cannot be pickled
        assert lost.reported.wait(30.0)
        assert lost.calls[0][0] == 1 and 'could not be sent' in lost.calls[0][1]
        assert not worker.alive and not worker.submit(('flush',))
    finally:
        worker.close()


def test_a_helper_that_cannot_build_its_engine_says_why():
    lost = _Losses()
    worker = DetectionWorker(_config(leg_model_path='/no/such/model.json'), lambda result: None, lost)
    try:
        assert lost.reported.wait(30.0)
        why = lost.calls[0][1]
        assert 'could not start' in why and '/no/such/model.json' in why
    finally:
        worker.close()


def test_unknown_jobs_are_refused():
    with pytest.raises(ValueError, match='unknown detection job'):
        DetectionJobRunner(_config()).run(('teleport',))


def test_where_no_process_can_start_the_node_detects_in_its_own_process(ros, monkeypatch):
    """A machine that cannot make processes: the helper's jobs are reported lost once, and the
    node goes on in its own process (counted, logged) with the same detections."""
    from rclpy.parameter import Parameter

    from pedsem_ros.conversions.cdr import decode_pointcloud2
    from pedsem_ros.conversions.encoding import decode_detections
    from pedsem_ros.core import processes
    from test_detection_node import scan_msg

    def refuse(name):
        raise OSError('no processes here')
    monkeypatch.setattr(processes, 'start_process', refuse)
    node = DetectorNode(context=ros.context, parameter_overrides=[
        Parameter('use_point_cloud', value=False), Parameter('use_camera', value=False)])
    sent = []
    node.pub_detections.publish = sent.append
    rng = np.random.default_rng(9)
    scan = person_scan(np.array([[2.5, 0.0]]), rng)
    assert node.wait_for_engine(30.0)         # the start failed, and the node has taken over
    assert not node.uses_worker
    node._on_scan(scan_msg(scan, 2.0))        # detected here, at once
    assert len(sent) == 1
    plain = DetectorNode(context=ros.context, parameter_overrides=[
        Parameter('use_point_cloud', value=False), Parameter('use_camera', value=False),
        Parameter('worker_process', value=False)])
    expected = []
    plain.pub_detections.publish = expected.append
    plain._on_scan(scan_msg(scan, 2.0))
    assert decode_detections(decode_pointcloud2(sent[-1])).tobytes() == \
        decode_detections(decode_pointcloud2(expected[0])).tobytes()
    assert len(decode_detections(decode_pointcloud2(expected[0]))) >= 1
    assert node.error_counts.get('engine_lost', 0) == 0   # nothing was in flight when it failed
    node.destroy_node()
    plain.destroy_node()


def test_a_full_backlog_drops_sensor_messages_not_the_camera(ros):
    """Live, a helper slower than the sensors must not queue without bound: past the backlog a
    scan is dropped and counted (engine_busy); a CameraInfo still goes through."""
    from rclpy.parameter import Parameter

    from test_detection_node import info_msg, scan_msg

    node = DetectorNode(context=ros.context, parameter_overrides=[Parameter('use_point_cloud', value=False),
                                                                  Parameter('engine_backlog', value=1)])
    try:
        assert node.uses_worker
        rng = np.random.default_rng(4)
        for stamp in (1.0, 1.1):   # the first is taken, the second finds it still waiting
            node._on_scan(scan_msg(person_scan(np.array([[2.5, 0.0]]), rng), stamp))
        node._on_camera_info(info_msg(1.0))
        assert node.error_counts == {'engine_busy': 1}
        assert node._worker.wait_idle(30.0)
    finally:
        node.destroy_node()


def test_the_helper_ends_when_its_parent_is_killed(tmp_path):
    """SIGKILL leaves the node no chance to end its helper: the helper must end by itself."""
    import subprocess
    import sys
    import textwrap
    from pathlib import Path

    from test_activity_workers import process_alive, wait_for_exit

    script = tmp_path / 'parent.py'
    script.write_text(textwrap.dedent(f"""
        import sys
        sys.path[:0] = {[str(Path(__file__).resolve().parents[1]), str(Path(__file__).resolve().parent)]!r}
        from test_detection_worker import _config
        from pedsem_ros.perception.detection_worker import DetectionWorker
        worker = DetectionWorker(_config(), lambda result: None, lambda count, why: None)
        worker.submit(('flush',))
        assert worker.wait_idle(60.0)
        print(worker.process.pid, flush=True)
        sys.stdin.read()   # until it is killed
    """))
    parent = subprocess.Popen([sys.executable, str(script)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              text=True, cwd=tmp_path)
    try:
        pid = int(parent.stdout.readline())
        assert process_alive(pid)
    finally:
        parent.kill()
        parent.wait(timeout=30)
    assert wait_for_exit(pid, timeout=20.0), 'orphaned detection helper'
