"""Record layouts of the data that flows between the nodes (docs/interfaces.md), as numpy dtypes.

They live here, free of message imports, so that the pure cores (detector, tracker, simulator)
can build the rows that ``pedsem_ros.conversions.encoding`` puts on the wire. The completed-track
layout is :data:`pedsem_ros.core.tracks.COMPLETED_TRACK_DTYPE`.
"""
import numpy as np

__all__ = ['DETECTION_DTYPE', 'TRACK_DTYPE', 'GROUND_TRUTH_DTYPE',
           'CAMERA_NO_VERDICT', 'CAMERA_REJECTED', 'CAMERA_VERIFIED',
           'TRACK_TENTATIVE', 'TRACK_CONFIRMED', 'TRACK_ENDED']

#: ``camera`` field of a detection: no verdict (no image, out of view), rejected, verified.
CAMERA_NO_VERDICT, CAMERA_REJECTED, CAMERA_VERIFIED = -1, 0, 1
#: ``status`` field of a tracked pedestrian.
TRACK_TENTATIVE, TRACK_CONFIRMED, TRACK_ENDED = 0, 1, 2

#: ``pedestrians/detections`` (frame base_link): position m, scores in [0, 1], width m.
DETECTION_DTYPE = np.dtype([
    ('x', '<f4'), ('y', '<f4'), ('z', '<f4'),
    ('score', '<f4'), ('confidence', '<f4'), ('width', '<f4'),
    ('n_points', '<u4'), ('n_layers', 'u1'), ('camera', 'i1'),
])

#: ``pedestrians/tracked`` (odom) and ``pedestrians/tracked_map`` (map): positions m, velocities
#: m/s, covariances m^2 and m^2/s^2, age s.
TRACK_DTYPE = np.dtype([
    ('track_id', '<u4'),
    ('x', '<f4'), ('y', '<f4'), ('z', '<f4'),
    ('vx', '<f4'), ('vy', '<f4'),
    ('cov_xx', '<f4'), ('cov_xy', '<f4'), ('cov_yy', '<f4'),
    ('cov_vxvx', '<f4'), ('cov_vxvy', '<f4'), ('cov_vyvy', '<f4'),
    ('age', '<f4'), ('hits', '<u4'), ('status', 'u1'),
])

#: ``ground_truth/pedestrians`` (map) and ``ground_truth/pedestrians_base`` (base_link); ``kind``:
#: 0 walking, 1 standing, 2 jaywalking.
GROUND_TRUTH_DTYPE = np.dtype([
    ('person_id', '<u4'),
    ('x', '<f4'), ('y', '<f4'), ('z', '<f4'),
    ('vx', '<f4'), ('vy', '<f4'),
    ('kind', 'u1'),
])
