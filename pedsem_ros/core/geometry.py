"""2D and 3D rigid-body maths: angles, quaternions, poses (REP-103: metres, radians, right-handed).

Quaternions are ``(x, y, z, w)`` arrays, as in ``geometry_msgs/Quaternion``. Roll-pitch-yaw are
fixed-axis angles (R = Rz(yaw) · Ry(pitch) · Rx(roll)), as in ROS. Every function accepts
arrays of poses where that makes sense, so whole scans or tracks are transformed at once.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import numpy.typing as npt

from .arrays import BoolArray, FloatArray, IntArray

__all__ = [
    'wrap_angle', 'angle_difference',
    'yaw_to_quaternion', 'quaternion_to_yaw', 'rpy_to_quaternion', 'quaternion_to_rpy',
    'quaternion_to_matrix', 'matrix_to_quaternion', 'quaternion_multiply', 'quaternion_conjugate',
    'quaternion_slerp', 'normalize_quaternion',
    'Pose2D', 'Transform3D',
]


def wrap_angle(angle: npt.ArrayLike) -> FloatArray | float:
    """Wrap angles (rad) into (-pi, pi]."""
    # One Python float (a pose per message): the same arithmetic, without numpy. Exactly float:
    # np.float64, a subclass, takes the numpy path (isinstance is there for the type checker).
    if isinstance(angle, float) and type(angle) is float:
        return math.pi - (math.pi - angle) % (2.0 * math.pi)   # float % is numpy's mod, bit for bit
    wrapped: FloatArray = np.pi - np.mod(np.pi - np.asarray(angle, dtype=np.float64), 2.0 * np.pi)
    return float(wrapped) if np.ndim(wrapped) == 0 else wrapped


def _wrap_scalar(angle: float) -> float:
    """:func:`wrap_angle` for one float, without numpy (poses are built per message)."""
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def angle_difference(a: npt.ArrayLike, b: npt.ArrayLike) -> FloatArray | float:
    """Signed smallest difference ``a - b`` in (-pi, pi] (rad)."""
    return wrap_angle(np.asarray(a) - np.asarray(b))


def axial_angle_difference(a: npt.ArrayLike, b: npt.ArrayLike) -> FloatArray:
    """Acute angle between two undirected lines given by their angles (rad), in [0, pi/2]."""
    difference: FloatArray = np.mod(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64), math.pi)
    acute: FloatArray = np.minimum(difference, math.pi - difference)
    return acute


def normalize_quaternion(q: npt.ArrayLike) -> FloatArray:
    """Unit quaternion(s); raises ``ValueError`` on a zero or non-finite quaternion."""
    quaternion = np.asarray(q, dtype=np.float64)
    norm = np.linalg.norm(quaternion, axis=-1, keepdims=True)
    if not np.all(np.isfinite(norm)) or np.any(norm < 1e-12):
        raise ValueError('quaternion has zero or non-finite norm')
    unit: FloatArray = quaternion / norm
    return unit


def yaw_to_quaternion(yaw: npt.ArrayLike) -> FloatArray:
    """Rotation about +z by ``yaw`` (rad) -> quaternion(s) ``(..., 4)``."""
    half = 0.5 * np.asarray(yaw, dtype=np.float64)
    zeros = np.zeros_like(half)
    return np.stack([zeros, zeros, np.sin(half), np.cos(half)], axis=-1)


def quaternion_to_yaw(q: npt.ArrayLike) -> FloatArray | float:
    """Yaw (rad, in (-pi, pi]) of quaternion(s): the heading of the rotated x axis in the xy plane."""
    quaternion = np.asarray(q, dtype=np.float64)
    x, y, z, w = quaternion[..., 0], quaternion[..., 1], quaternion[..., 2], quaternion[..., 3]
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return wrap_angle(yaw)


def rpy_to_quaternion(roll: npt.ArrayLike, pitch: npt.ArrayLike, yaw: npt.ArrayLike) -> FloatArray:
    """Fixed-axis roll, pitch, yaw (rad) -> quaternion(s) ``(..., 4)``."""
    cr, sr = np.cos(0.5 * np.asarray(roll)), np.sin(0.5 * np.asarray(roll))
    cp, sp = np.cos(0.5 * np.asarray(pitch)), np.sin(0.5 * np.asarray(pitch))
    cy, sy = np.cos(0.5 * np.asarray(yaw)), np.sin(0.5 * np.asarray(yaw))
    # One component per statement: nested numpy expressions in one call are slow to type-check.
    qx = sr * cp * cy - cr * sp * sy
    qy = cr * sp * cy + sr * cp * sy
    qz = cr * cp * sy - sr * sp * cy
    qw = cr * cp * cy + sr * sp * sy
    return np.stack([qx, qy, qz, qw], axis=-1)


def quaternion_to_rpy(q: npt.ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Quaternion(s) -> fixed-axis ``(roll, pitch, yaw)`` (rad)."""
    unit = normalize_quaternion(q)
    x, y, z, w = unit[..., 0], unit[..., 1], unit[..., 2], unit[..., 3]
    roll: FloatArray = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch: FloatArray = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw: FloatArray = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def quaternion_to_matrix(q: npt.ArrayLike) -> FloatArray:
    """Unit quaternion(s) -> rotation matrices ``(..., 3, 3)``."""
    unit = normalize_quaternion(q)
    x, y, z, w = unit[..., 0], unit[..., 1], unit[..., 2], unit[..., 3]
    m = np.empty(unit.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (y * y + z * z)
    m[..., 0, 1] = 2 * (x * y - z * w)
    m[..., 0, 2] = 2 * (x * z + y * w)
    m[..., 1, 0] = 2 * (x * y + z * w)
    m[..., 1, 1] = 1 - 2 * (x * x + z * z)
    m[..., 1, 2] = 2 * (y * z - x * w)
    m[..., 2, 0] = 2 * (x * z - y * w)
    m[..., 2, 1] = 2 * (y * z + x * w)
    m[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return m


def matrix_to_quaternion(matrix: npt.ArrayLike) -> FloatArray:
    """Rotation matrix ``(3, 3)`` -> unit quaternion with ``w >= 0`` (Shepperd's method)."""
    m = np.asarray(matrix, dtype=np.float64)
    if m.shape != (3, 3):
        raise ValueError(f'expected a 3x3 rotation matrix, got shape {m.shape}')
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    unit = normalize_quaternion(np.array(q))
    return -unit if unit[3] < 0 else unit


def quaternion_multiply(a: npt.ArrayLike, b: npt.ArrayLike) -> FloatArray:
    """Hamilton product ``a ⊗ b`` (apply ``b`` first, then ``a``)."""
    qa = np.asarray(a, dtype=np.float64)
    qb = np.asarray(b, dtype=np.float64)
    ax, ay, az, aw = qa[..., 0], qa[..., 1], qa[..., 2], qa[..., 3]
    bx, by, bz, bw = qb[..., 0], qb[..., 1], qb[..., 2], qb[..., 3]
    qx = aw * bx + ax * bw + ay * bz - az * by
    qy = aw * by - ax * bz + ay * bw + az * bx
    qz = aw * bz + ax * by - ay * bx + az * bw
    qw = aw * bw - ax * bx - ay * by - az * bz
    return np.stack([qx, qy, qz, qw], axis=-1)


def quaternion_conjugate(q: npt.ArrayLike) -> FloatArray:
    """Inverse of unit quaternion(s)."""
    conjugate: FloatArray = np.asarray(q, dtype=np.float64) * np.array([-1.0, -1.0, -1.0, 1.0])
    return conjugate


def quaternion_slerp(q0: npt.ArrayLike, q1: npt.ArrayLike, fraction: npt.ArrayLike) -> FloatArray:
    """Spherical linear interpolation from ``q0`` (fraction 0) to ``q1`` (fraction 1), shortest arc.

    Vectorised over leading dimensions; falls back to normalised linear interpolation for
    nearly identical rotations, where slerp is numerically ill-conditioned.
    """
    start = normalize_quaternion(q0)
    end = normalize_quaternion(q1)
    s = np.asarray(fraction, dtype=np.float64)[..., None]
    dot = np.sum(start * end, axis=-1, keepdims=True)
    end = np.where(dot < 0.0, -end, end)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_theta = np.sin(theta)
    close = sin_theta < 1e-9
    safe = np.where(close, 1.0, sin_theta)
    w0 = np.where(close, 1.0 - s, np.sin((1.0 - s) * theta) / safe)
    w1 = np.where(close, s, np.sin(s * theta) / safe)
    return normalize_quaternion(w0 * start + w1 * end)


@dataclasses.dataclass(frozen=True)
class Pose2D:
    """A planar pose ``(x, y, yaw)``: the pose of a child frame in a parent frame (m, rad).

    ``a @ b`` composes (``T_parent_child = T_parent_mid @ T_mid_child``); ``apply`` maps points
    given in the child frame into the parent frame.
    """

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, 'x', float(self.x))
        object.__setattr__(self, 'y', float(self.y))
        object.__setattr__(self, 'yaw', _wrap_scalar(float(self.yaw)))

    def __matmul__(self, other: Pose2D) -> Pose2D:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2D(self.x + c * other.x - s * other.y,
                      self.y + s * other.x + c * other.y,
                      self.yaw + other.yaw)

    def inverse(self) -> Pose2D:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2D(-(c * self.x + s * self.y), s * self.x - c * self.y, -self.yaw)

    def rotation(self) -> FloatArray:
        """2x2 rotation matrix of the yaw."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([[c, -s], [s, c]])

    def apply(self, points: npt.ArrayLike) -> FloatArray:
        """Points ``(n, 2)`` in the child frame -> the parent frame."""
        parent: FloatArray = np.asarray(points, dtype=np.float64) @ self.rotation().T + np.array([self.x, self.y])
        return parent

    def rotate(self, vectors: npt.ArrayLike) -> FloatArray:
        """Free vectors (velocities) ``(n, 2)``: rotation only."""
        rotated: FloatArray = np.asarray(vectors, dtype=np.float64) @ self.rotation().T
        return rotated

    def as_matrix(self) -> FloatArray:
        """3x3 homogeneous matrix."""
        m = np.eye(3)
        m[:2, :2] = self.rotation()
        m[:2, 2] = (self.x, self.y)
        return m

    @classmethod
    def from_matrix(cls, matrix: npt.ArrayLike) -> Pose2D:
        """From a 3x3 homogeneous matrix."""
        m = np.asarray(matrix, dtype=np.float64)
        return cls(m[0, 2], m[1, 2], math.atan2(m[1, 0], m[0, 0]))

    def distance_to(self, other: Pose2D) -> float:
        """Euclidean distance between the two positions, m."""
        return math.hypot(self.x - other.x, self.y - other.y)


@dataclasses.dataclass(frozen=True)
class Transform3D:
    """A rigid transform: the pose of a child frame in a parent frame.

    ``translation`` is ``(3,)`` metres; ``rotation`` a unit quaternion ``(x, y, z, w)``. Both are
    converted to float64 arrays (any array-like is accepted).
    """

    translation: FloatArray = dataclasses.field(default_factory=lambda: np.zeros(3))
    rotation: FloatArray = dataclasses.field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))
    # The rotation matrix, made once in __post_init__: transforms are built once and applied per message.
    _matrix: FloatArray = dataclasses.field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.translation, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(t)):
            raise ValueError('translation must be finite')
        object.__setattr__(self, 'translation', t)
        object.__setattr__(self, 'rotation', normalize_quaternion(np.asarray(self.rotation).reshape(4)))
        matrix = quaternion_to_matrix(self.rotation)
        matrix.flags.writeable = False
        object.__setattr__(self, '_matrix', matrix)

    @classmethod
    def from_xyz_rpy(cls, values: npt.ArrayLike) -> Transform3D:
        """From ``[x, y, z, roll, pitch, yaw]`` (m, rad), the extrinsic parameter convention."""
        v = np.asarray(values, dtype=np.float64).reshape(-1)
        if v.size != 6:
            raise ValueError(f'expected [x, y, z, roll, pitch, yaw], got {v.size} values')
        return cls(v[:3], rpy_to_quaternion(v[3], v[4], v[5]))

    @classmethod
    def from_pose2d(cls, pose: Pose2D, z: float = 0.0) -> Transform3D:
        """The planar pose at height ``z`` (m)."""
        return cls(np.array([pose.x, pose.y, z]), yaw_to_quaternion(pose.yaw))

    def matrix(self) -> FloatArray:
        """3x3 rotation matrix (read-only)."""
        return self._matrix

    def __matmul__(self, other: Transform3D) -> Transform3D:
        return Transform3D(self.translation + self.matrix() @ other.translation,
                           quaternion_multiply(self.rotation, other.rotation))

    def inverse(self) -> Transform3D:
        r_inv = quaternion_conjugate(self.rotation)
        return Transform3D(-(self._matrix.T @ self.translation), r_inv)

    def apply(self, points: npt.ArrayLike) -> FloatArray:
        """Points ``(n, 3)`` in the child frame -> the parent frame."""
        parent: FloatArray = np.asarray(points, dtype=np.float64) @ self.matrix().T + self.translation
        return parent

    def to_pose2d(self) -> Pose2D:
        """Projection onto the ground plane: position x, y and the yaw of the rotated x axis."""
        return Pose2D(self.translation[0], self.translation[1], float(quaternion_to_yaw(self.rotation)))


_UPPER: dict[int, BoolArray] = {}


def _upper_triangle(n: int) -> BoolArray:
    """(n, n) boolean mask of i < j, cached for the small sizes that recur every scan."""
    mask = _UPPER.get(n)
    if mask is None:
        mask = np.triu(np.ones((n, n), dtype=bool), 1)
        if n <= 512:
            _UPPER[n] = mask
    return mask


def close_pairs(xy: FloatArray, radius: float, inclusive: bool = False,
                allowed: BoolArray | None = None) -> tuple[IntArray, IntArray, FloatArray]:
    """Pairs ``i < j`` of the points ``xy`` (n, 2) closer than ``radius`` (at most, if inclusive).

    allowed: optional (n, n) boolean mask of the pairs that may be reported. Returns
    (i, j, squared distance in the units of xy squared), ordered by i, then j. All-pairs: meant
    for the few dozen objects of one scan.
    """
    x, y = xy[:, 0], xy[:, 1]
    dx = x[:, None] - x[None, :]
    dy = y[:, None] - y[None, :]
    d2 = dx * dx + dy * dy
    r2 = radius * radius
    close = d2 <= r2 if inclusive else d2 < r2
    close &= _upper_triangle(xy.shape[0])
    if allowed is not None:
        close &= allowed
    i, j = close.nonzero()
    return i, j, d2[i, j]
