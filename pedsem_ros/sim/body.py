"""Human body model of the simulator: horizontal cross-sections for ray casting, 3D joints for the camera.

A person is described by :class:`PeopleState` (position, velocity, body heading, gait phase and
stature, all in ``map``). The body is built from anthropometric proportions of the stature H:
legs (two tapered cylinders about 0.12 m across at shin height, swinging about the hip with a
walking gait), the pelvis and torso (ellipses about 0.34 x 0.22 m), arms swinging against the
legs, neck and head. :func:`cross_sections` gives the ellipses that a horizontal scan plane at a
given height cuts through each person; :func:`skeleton` gives the 3D joints the camera draws.

Gait: step length ``0.35 + 0.27 v`` m (0.70 m at 1.3 m/s), so the step frequency is about
1.9 Hz at 1.3 m/s; the phase advances by pi per step (2 pi per stride).
"""
from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ['PeopleState', 'step_length', 'gait_phase_rate', 'cross_sections', 'skeleton', 'BodyParts',
           'LEG', 'TORSO', 'ARM', 'HEAD']

LEG, TORSO, ARM, HEAD = 0, 1, 2, 3

# Proportions of the stature H (m).
CROTCH = 0.47      # legs are separate below this height
HIP = 0.53         # hip joint: legs swing about it
SHOULDER = 0.82
NECK_TOP = 0.87
HAND = 0.46        # lowest point of a hanging arm
HIP_SPREAD = 0.09  # lateral offset of each leg from the body axis, m


@dataclasses.dataclass
class PeopleState:
    """People at one instant, all arrays of length P (map frame).

    Attributes:
        person_id: uint32 ids.
        xy: positions ``(P, 2)``, m (the point on the ground between the feet).
        velocity: ``(P, 2)``, m/s.
        heading: body yaw, rad in (-pi, pi] (the walking direction, kept while standing).
        phase: gait phase, rad (legs swing as ``sin(phase)``).
        stature: height, m.
        kind: uint8, 0 walking, 1 standing, 2 jaywalking.
    """

    person_id: np.ndarray
    xy: np.ndarray
    velocity: np.ndarray
    heading: np.ndarray
    phase: np.ndarray
    stature: np.ndarray
    kind: np.ndarray

    def __post_init__(self) -> None:
        self.person_id = np.asarray(self.person_id, dtype=np.uint32).reshape(-1)
        n = len(self.person_id)
        self.xy = np.asarray(self.xy, dtype=np.float64).reshape(n, 2)
        self.velocity = np.asarray(self.velocity, dtype=np.float64).reshape(n, 2)
        self.heading = np.asarray(self.heading, dtype=np.float64).reshape(n)
        self.phase = np.asarray(self.phase, dtype=np.float64).reshape(n)
        self.stature = np.asarray(self.stature, dtype=np.float64).reshape(n)
        self.kind = np.asarray(self.kind, dtype=np.uint8).reshape(n)

    def __len__(self) -> int:
        return len(self.person_id)

    @property
    def speed(self) -> np.ndarray:
        return np.hypot(self.velocity[:, 0], self.velocity[:, 1])

    @classmethod
    def empty(cls) -> PeopleState:
        return cls(np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0))

    @classmethod
    def single(cls, x: float, y: float, heading: float = 0.0, speed: float = 0.0, phase: float = 0.0,
               stature: float = 1.75, person_id: int = 1) -> PeopleState:
        """One person (handy in tests): at ``(x, y)`` facing ``heading``, walking at ``speed``."""
        v = speed * np.array([np.cos(heading), np.sin(heading)])
        return cls([person_id], [[x, y]], [v], [heading], [phase], [stature], [0 if speed > 0 else 1])

    def tile(self, n: int) -> PeopleState:
        """The same people repeated ``n`` times (index ``k * P + i`` is person ``i``)."""
        return PeopleState(np.tile(self.person_id, n), np.tile(self.xy, (n, 1)), np.tile(self.velocity, (n, 1)),
                           np.tile(self.heading, n), np.tile(self.phase, n), np.tile(self.stature, n),
                           np.tile(self.kind, n))

    def subset(self, mask: np.ndarray) -> PeopleState:
        return PeopleState(self.person_id[mask], self.xy[mask], self.velocity[mask], self.heading[mask],
                           self.phase[mask], self.stature[mask], self.kind[mask])


def step_length(speed: np.ndarray) -> np.ndarray:
    """Step length (m) at walking speed (m/s)."""
    return np.clip(0.35 + 0.27 * np.asarray(speed, dtype=np.float64), 0.35, 0.95)


def gait_phase_rate(speed: np.ndarray) -> np.ndarray:
    """Gait phase rate (rad/s): pi per step."""
    speed = np.asarray(speed, dtype=np.float64)
    return np.pi * speed / step_length(speed)


def _swing(people: PeopleState) -> np.ndarray:
    """Leg swing angle amplitude times sin(phase) (rad), zero when standing."""
    hip = HIP * people.stature
    sin_a = np.clip(step_length(people.speed) / (2.0 * hip), 0.0, 0.6)
    ramp = np.clip(people.speed / 0.4, 0.0, 1.0)
    return np.arcsin(sin_a) * ramp * np.sin(people.phase)


@dataclasses.dataclass
class BodyParts:
    """Ellipses cut by a scan plane: ``ellipses (K, 5)`` = cx, cy, semi-axis a (along ``angle``),
    semi-axis b, angle (rad); ``part`` (LEG/TORSO/ARM/HEAD) and ``owner`` (index into the people)."""

    ellipses: np.ndarray
    part: np.ndarray
    owner: np.ndarray


def cross_sections(people: PeopleState, z: np.ndarray) -> BodyParts:
    """The body ellipses each person shows at height ``z`` (m, one value per person).

    Legs are circles of radius 0.045–0.08 m (tapering downwards) below the crotch, displaced
    along the heading by the swing; pelvis and torso are ellipses across the heading; arms hang
    at the sides and swing against the legs; neck and head on top.
    """
    n = len(people)
    if n == 0:
        return BodyParts(np.zeros((0, 5)), np.zeros(0, dtype=np.int16), np.zeros(0, dtype=np.int64))
    z = np.broadcast_to(np.asarray(z, dtype=np.float64), (n,))
    H = people.stature
    c, s = np.cos(people.heading), np.sin(people.heading)
    fwd = np.column_stack([c, s])
    left = np.column_stack([-s, c])
    swing = _swing(people)
    parts, kinds, owners = [], [], []

    def add(mask: np.ndarray, centre: np.ndarray, a: np.ndarray, b: np.ndarray, kind: int) -> None:
        idx = np.flatnonzero(mask)
        if len(idx):
            parts.append(np.column_stack([centre[idx], a[idx], b[idx], people.heading[idx] + np.pi / 2.0]))
            kinds.append(np.full(len(idx), kind, dtype=np.int16))
            owners.append(idx)

    # Legs: pivot at the hip, so the horizontal displacement grows towards the foot.
    hip = HIP * H
    legs = (z >= 0.0) & (z < CROTCH * H)
    leg_r = 0.045 + 0.035 * np.clip(z / (CROTCH * H), 0.0, 1.0)
    for sign in (1.0, -1.0):
        along = (hip - z) * np.tan(sign * swing)
        centre = people.xy + along[:, None] * fwd + (sign * HIP_SPREAD) * left
        add(legs, centre, leg_r, leg_r, LEG)
    # Pelvis and torso: widest at the hips and the shoulders, narrower at the waist.
    torso = (z >= CROTCH * H) & (z < SHOULDER * H)
    u = np.clip((z - CROTCH * H) / ((SHOULDER - CROTCH) * H), 0.0, 1.0)
    half_width = np.interp(u, [0.0, 0.15, 0.45, 0.85, 1.0], [0.175, 0.17, 0.15, 0.17, 0.20])
    half_depth = np.interp(u, [0.0, 0.45, 0.8, 1.0], [0.11, 0.10, 0.12, 0.11])
    add(torso, people.xy, half_width, half_depth, TORSO)
    # Arms: from the shoulder down to the hand, swinging opposite to the legs.
    shoulder = SHOULDER * H
    arms = (z >= HAND * H) & (z < shoulder - 0.05)
    arm_r = np.full(n, 0.045)
    for sign in (1.0, -1.0):
        along = (shoulder - z) * np.tan(-0.7 * sign * swing)
        side = 0.175 + 0.06
        centre = people.xy + along[:, None] * fwd + (sign * side) * left
        add(arms, centre, arm_r, arm_r, ARM)
    # Neck and head.
    neck = (z >= SHOULDER * H) & (z < NECK_TOP * H)
    add(neck, people.xy, np.full(n, 0.06), np.full(n, 0.06), HEAD)
    head = (z >= NECK_TOP * H) & (z <= H)
    add(head, people.xy, np.full(n, 0.08), np.full(n, 0.10), HEAD)
    if not parts:
        return BodyParts(np.zeros((0, 5)), np.zeros(0, dtype=np.int16), np.zeros(0, dtype=np.int64))
    return BodyParts(np.vstack(parts), np.concatenate(kinds), np.concatenate(owners))


#: Joint names of :func:`skeleton`, in array order.
JOINTS = ('head_top', 'neck', 'shoulder_l', 'shoulder_r', 'elbow_l', 'elbow_r', 'hand_l', 'hand_r',
          'hip_l', 'hip_r', 'knee_l', 'knee_r', 'foot_l', 'foot_r', 'pelvis')


def skeleton(people: PeopleState) -> np.ndarray:
    """3D joints ``(P, len(JOINTS), 3)`` in ``map`` (m): the articulated figure the camera draws.

    Legs swing about the hips with a knee bend in the swing phase; arms swing opposite the legs.
    """
    n = len(people)
    H = people.stature[:, None]
    c, s = np.cos(people.heading), np.sin(people.heading)
    fwd = np.stack([c, s, np.zeros(n)], axis=1)
    left = np.stack([-s, c, np.zeros(n)], axis=1)
    up = np.array([0.0, 0.0, 1.0])
    base = np.column_stack([people.xy, np.zeros(n)])
    swing = _swing(people)
    out = np.zeros((n, len(JOINTS), 3))

    def at(height: np.ndarray, forward: np.ndarray, lateral: np.ndarray) -> np.ndarray:
        return base + height[:, None] * up + forward[:, None] * fwd + lateral[:, None] * left

    h = H[:, 0]
    zero = np.zeros(n)
    out[:, 0] = at(h, zero, zero)
    out[:, 1] = at(SHOULDER * h + 0.03 * h, zero, zero)
    out[:, 14] = at(HIP * h, zero, zero)
    for k, sign in ((0, 1.0), (1, -1.0)):
        # arms: upper arm and forearm swing opposite to the leg on the same side
        arm = -0.7 * sign * swing
        sh = SHOULDER * h
        upper = 0.19 * h
        fore = 0.16 * h
        out[:, 2 + k] = at(sh, zero, sign * 0.2 * np.ones(n))
        out[:, 4 + k] = at(sh - upper * np.cos(arm), upper * np.sin(arm), sign * 0.22 * np.ones(n))
        bend = np.clip(arm, 0.0, None) * 0.8 + 0.1
        out[:, 6 + k] = (out[:, 4 + k] + (-fore * np.cos(arm + bend))[:, None] * up
                         + (fore * np.sin(arm + bend))[:, None] * fwd)
        # legs: thigh and shank; the knee bends while the leg swings forward
        leg = sign * swing
        hip_h = HIP * h
        thigh = 0.245 * h
        shank = 0.285 * h
        out[:, 8 + k] = at(hip_h, zero, sign * HIP_SPREAD * np.ones(n))
        out[:, 10 + k] = out[:, 8 + k] + (-thigh * np.cos(leg))[:, None] * up + (thigh * np.sin(leg))[:, None] * fwd
        knee_bend = (0.5 * np.clip(np.sin(people.phase * sign + np.pi / 2.0), 0.0, None)
                     * np.clip(people.speed / 0.4, 0.0, 1.0))
        shank_angle = leg - knee_bend
        out[:, 12 + k] = (out[:, 10 + k] + (-shank * np.cos(shank_angle))[:, None] * up
                          + (shank * np.sin(shank_angle))[:, None] * fwd)
    return out
