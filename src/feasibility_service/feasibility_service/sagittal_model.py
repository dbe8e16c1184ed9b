"""The sagittal 2-D model of both legs and feet, built from hrp2_description (no copies).

Coordinates are (x forward, z up) [m]. A leg is hip → thigh → knee → shank → ankle → foot;
pitch angles follow the URDF: a positive rotation about +y turns a link that points down
(-z) towards -x, so hip flexion is negative. Link outlines are the URDF collision boxes
projected on the x-z plane (the same boxes MuJoCo collides), and the quasi-static CoM uses
the masses and CoM offsets of the whole Pinocchio model: the legs link by link, the rest of
the robot (waist, chest, head, arms in half-sitting) lumped at its CoM relative to the waist.
The waist stays upright (pitch 0), as in the paper's plans.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Sequence

import numpy as np

from feasibility_service.signed_area import Point, rectangle

@dataclasses.dataclass(frozen=True)
class Box2D:
    """A rectangle fixed in a link frame (``frame``: 'thigh', 'shank' or 'foot'): centre
    (x, z) and half extents [m], turned by ``angle`` [rad] in that frame."""

    cx: float
    cz: float
    half_x: float
    half_z: float
    frame: str = ''
    angle: float = 0.0


# The thigh rises at most to the horizontal with the waist upright: the URDF's hip pitch goes
# to -125 deg, but the real HRP-2's thigh meets its waist and trunk before that (our boxes do
# not model that contact: the waist box reaches 50 mm below the hip axis and overlaps the
# thigh box at every angle). Both the database and the planner use this limit.
MAX_HIP_FLEXION = math.pi / 2.0

# The collision boxes of a leg, by link: each link's own box, then the octagons (two boxes)
# that cover the knee and the ankle.
LEG_BOXES = ('thigh', 'knee', 'knee_45', 'shank', 'ankle', 'ankle_45', 'foot', 'sole')

# The upper body is free to move the CoM (paper §III): a lean of -1 is LEAN_BACK (chest
# upright at its limit, both arms swung back, elbows straight), +1 LEAN_FORWARD (chest pitched
# forward, both arms raised forward), 0 half-sitting; between them every joint angle blends
# linearly. Angles stay 0.04 rad or more inside the URDF limits (the controller keeps 0.01
# rad off them). With the URDF's masses, -1 moves the whole CoM 36 mm back and +1 66 mm
# forward (waist fixed).
LEAN_BACK = {'chest_pitch': -0.04, 'l_shoulder_pitch': 1.0, 'r_shoulder_pitch': 1.0,
             'l_elbow': -0.01, 'r_elbow': -0.01}
LEAN_FORWARD = {'chest_pitch': 0.35, 'l_shoulder_pitch': -1.0, 'r_shoulder_pitch': -1.0,
                'l_elbow': -0.524, 'r_elbow': -0.524}
LEAN_JOINTS = tuple(LEAN_BACK)
LEAN_GRID = np.linspace(-1.0, 1.0, 41)   # leans at which the upper body's CoM is tabulated


@dataclasses.dataclass(frozen=True)
class PointMass:
    """A mass [kg] at (x, z) in a link frame [m]."""

    mass: float
    x: float
    z: float


@dataclasses.dataclass(frozen=True)
class SagittalModel:
    """Leg geometry, limits and mass model (see module docstring)."""

    thigh: float                 # hip to knee [m]
    shank: float                 # knee to ankle [m]
    ankle_to_sole: float         # [m]
    foot_front: float            # d1 [m]
    foot_back: float             # d2 [m]
    boxes: dict[str, Box2D]      # thigh (hip frame), shank (knee), foot and sole (ankle frame)
    hip_limits: tuple[float, float]    # [rad]
    knee_limits: tuple[float, float]
    ankle_limits: tuple[float, float]
    upper_body: PointMass        # everything but the legs, in the waist frame
    upper_body_lean: np.ndarray  # (len(LEAN_GRID), 2) its CoM (x, z) at each lean
    leg_masses: dict[str, PointMass]   # 'hip' (waist frame at the hip), 'thigh', 'shank', 'foot'
    total_mass: float            # [kg]


@dataclasses.dataclass(frozen=True)
class Leg:
    """A leg posture: points [m] and pitch angles [rad]."""

    hip: Point
    knee_point: Point
    ankle: Point
    hip_pitch: float
    knee: float
    ankle_pitch: float

    @property
    def foot_angle(self) -> float:
        """Sole pitch in the world [rad] (0 = flat)."""
        return self.hip_pitch + self.knee + self.ankle_pitch


def _rotate(angle: float, x: float, z: float) -> Point:
    c, s = math.cos(angle), math.sin(angle)
    return (x * c + z * s, -x * s + z * c)


@functools.lru_cache(maxsize=1)
def build_sagittal_model() -> SagittalModel:
    """Read the left leg (the right one is its mirror) and the mass model from the robot."""
    import pinocchio as pin

    from hrp2_description.robot_model import (
        half_sitting_q, joint_limits, link_collision_boxes, load_pinocchio_model, robot_geometry)
    g = robot_geometry()

    def boxes_of(link: str, frame: str, frame_z: float = 0.0) -> list[Box2D]:
        return [Box2D(float(centre[0]), float(centre[2] + frame_z), size[0] / 2.0,
                      size[2] / 2.0, frame, float(pitch))
                for size, centre, pitch in link_collision_boxes(link)]

    found = (boxes_of('l_thigh_link', 'thigh') + boxes_of('l_shank_link', 'shank')
             + boxes_of('l_foot_link', 'foot') + boxes_of('l_sole', 'foot', -g.ankle_to_sole))
    if len(found) != len(LEG_BOXES):
        raise ValueError(f'the leg has {len(found)} collision boxes in the URDF; the sagittal '
                         f'model expects {len(LEG_BOXES)}: {", ".join(LEG_BOXES)}')
    boxes = dict(zip(LEG_BOXES, found))
    model = load_pinocchio_model()

    def point_mass(*joints: str) -> PointMass:
        inertias = [model.inertias[model.getJointId(j)] for j in joints]
        mass = sum(i.mass for i in inertias)
        x = sum(i.mass * i.lever[0] for i in inertias) / mass
        z = sum(i.mass * i.lever[2] for i in inertias) / mass
        return PointMass(mass, x, z)

    leg_masses = {'hip': point_mass('l_hip_yaw', 'l_hip_roll'), 'thigh': point_mass('l_hip_pitch'),
                  'shank': point_mass('l_knee'), 'foot': point_mass('l_ankle_pitch',
                                                                     'l_ankle_roll')}
    data = model.createData()
    q0 = half_sitting_q(model)
    q0[:3] = 0.0

    def upper_body_com(q):
        pin.centerOfMass(model, data, q, True)  # True: subtree CoMs in data.com[j] too
        moment, legs = data.mass[0] * data.com[0], 0.0
        for side in 'lr':
            j = model.getJointId(f'{side}_hip_yaw')
            moment = moment - data.mass[j] * data.com[j]
            legs += data.mass[j]
        return moment / (data.mass[0] - legs), float(data.mass[0]), legs
    upper, total, legs_mass = upper_body_com(q0)
    lean_table = np.array([upper_body_com(lean_configuration(model, q0, lean))[0][[0, 2]]
                           for lean in LEAN_GRID])
    hip_lo, hip_hi = joint_limits('l_hip_pitch')
    return SagittalModel(
        thigh=g.thigh_length, shank=g.shank_length, ankle_to_sole=g.ankle_to_sole,
        foot_front=g.foot_front, foot_back=g.foot_back, boxes=boxes,
        hip_limits=(max(hip_lo, -MAX_HIP_FLEXION), hip_hi), knee_limits=joint_limits('l_knee'),
        ankle_limits=joint_limits('l_ankle_pitch'),
        upper_body=PointMass(total - legs_mass, float(upper[0]), float(upper[2])),
        upper_body_lean=lean_table, leg_masses=leg_masses, total_mass=float(total))


def lean_angles(lean) -> np.ndarray:
    """(N, len(LEAN_JOINTS)) joint angles [rad] of the upper body at each lean in [-1, 1]."""
    from hrp2_description.robot_model import half_sitting_joint_positions
    from hrp2_description.joint_names import JOINT_NAMES
    rest = half_sitting_joint_positions()
    neutral = np.array([rest[JOINT_NAMES.index(j)] for j in LEAN_JOINTS])
    back = np.array([LEAN_BACK[j] for j in LEAN_JOINTS])
    forward = np.array([LEAN_FORWARD[j] for j in LEAN_JOINTS])
    lean = np.clip(np.atleast_1d(np.asarray(lean, float)), -1.0, 1.0)[:, None]
    return neutral + np.where(lean < 0.0, -lean * (back - neutral), lean * (forward - neutral))


def lean_configuration(model, q, lean: float) -> np.ndarray:
    """Pinocchio configuration ``q`` with the upper body at ``lean``."""
    from hrp2_description.joint_names import JOINT_NAMES
    from hrp2_description.robot_model import joint_q_indices
    q = q.copy()
    index = joint_q_indices(model)
    for name, angle in zip(LEAN_JOINTS, lean_angles(lean)[0]):
        q[index[JOINT_NAMES.index(name)]] = angle
    return q


def upper_body_at(m: SagittalModel, lean) -> np.ndarray:
    """(N, 2) CoM (x, z) of the upper body in the waist frame at each lean [m]."""
    lean = np.clip(np.atleast_1d(np.asarray(lean, float)), -1.0, 1.0)
    return np.column_stack([np.interp(lean, LEAN_GRID, m.upper_body_lean[:, i])
                            for i in (0, 1)])


def leg_from_hip(m: SagittalModel, hip: Point, hip_pitch: float, knee: float,
                 ankle_pitch: float) -> Leg:
    """Forward kinematics from the hip."""
    dx, dz = _rotate(hip_pitch, 0.0, -m.thigh)
    knee_point = (hip[0] + dx, hip[1] + dz)
    dx, dz = _rotate(hip_pitch + knee, 0.0, -m.shank)
    ankle = (knee_point[0] + dx, knee_point[1] + dz)
    return Leg(hip, knee_point, ankle, hip_pitch, knee, ankle_pitch)


def support_leg(m: SagittalModel, ankle_x: float, hip_pitch: float, knee: float) -> Leg:
    """A stance leg: foot flat on the floor with the ankle at ``ankle_x``, waist upright."""
    ankle = (ankle_x, m.ankle_to_sole)
    dx1, dz1 = _rotate(hip_pitch, 0.0, -m.thigh)
    dx2, dz2 = _rotate(hip_pitch + knee, 0.0, -m.shank)
    hip = (ankle[0] - dx1 - dx2, ankle[1] - dz1 - dz2)
    return Leg(hip, (hip[0] + dx1, hip[1] + dz1), ankle, hip_pitch, knee, -(hip_pitch + knee))


def leg_ik(m: SagittalModel, hip: Point, ankle: Point, foot_angle: float = 0.0) -> Leg | None:
    """Leg reaching ``ankle`` from ``hip`` with the knee bent forward and the sole pitched
    by ``foot_angle`` [rad] in the world (0 = flat; > 0 toe down). Joint limits not checked.

    Returns:
        The leg, or None when out of reach.
    """
    dx, dz = ankle[0] - hip[0], ankle[1] - hip[1]
    d2 = dx * dx + dz * dz
    cos_knee = (d2 - m.thigh ** 2 - m.shank ** 2) / (2.0 * m.thigh * m.shank)
    if not -1.0 <= cos_knee <= 1.0:
        return None
    knee = math.acos(cos_knee)  # >= 0: knee bends with the shank going back
    # direction of hip→ankle measured like a link angle: (dx, dz) = R(phi)(0, -d)
    phi = math.atan2(-dx, -dz)
    hip_pitch = phi - math.atan2(m.shank * math.sin(knee), m.thigh + m.shank * math.cos(knee))
    return leg_from_hip(m, hip, hip_pitch, knee, foot_angle - (hip_pitch + knee))


def leg_ik_flat(m: SagittalModel, hip: Point, ankle: Point) -> Leg | None:
    """:func:`leg_ik` with the foot flat."""
    return leg_ik(m, hip, ankle, 0.0)


def within_limits(m: SagittalModel, leg: Leg) -> bool:
    """Are the leg's hip, knee and ankle pitch angles inside the URDF limits?"""
    return (m.hip_limits[0] <= leg.hip_pitch <= m.hip_limits[1]
            and m.knee_limits[0] <= leg.knee <= m.knee_limits[1]
            and m.ankle_limits[0] <= leg.ankle_pitch <= m.ankle_limits[1])


def leg_polygons(m: SagittalModel, leg: Leg) -> dict[str, list[Point]]:
    """World outlines of every collision box of a leg (:data:`LEG_BOXES`)."""
    out = {}
    frames = {'thigh': (leg.hip, leg.hip_pitch), 'shank': (leg.knee_point, leg.hip_pitch + leg.knee),
              'foot': (leg.ankle, leg.foot_angle)}
    for name in LEG_BOXES:
        b = m.boxes[name]
        origin, angle = frames[b.frame]
        cx, cz = _rotate(angle, b.cx, b.cz)
        out[name] = rectangle((origin[0] + cx, origin[1] + cz), b.half_x, b.half_z,
                              angle + b.angle)
    return out


def foot_outline(m: SagittalModel) -> np.ndarray:
    """(8, 2) corners of the foot and sole boxes around the ankle, sole flat [m]."""
    return np.array([(b.cx + sx * b.half_x, b.cz + sz * b.half_z)
                     for b in (m.boxes['sole'], m.boxes['foot']) for sx in (-1, 1)
                     for sz in (-1, 1)])


def foot_extent(m: SagittalModel, alpha: float) -> tuple[float, float, float]:
    """min x, max x and min z of the foot outline around the ankle at sole angle α [m]."""
    local = foot_outline(m)
    c, s = math.cos(alpha), math.sin(alpha)
    x = local[:, 0] * c + local[:, 1] * s
    z = -local[:, 0] * s + local[:, 1] * c
    return float(x.min()), float(x.max()), float(z.min())


def sole_points(m: SagittalModel, leg: Leg) -> tuple[Point, Point]:
    """World (heel, toe) points of the sole bottom."""
    a = leg.foot_angle
    heel = _rotate(a, -m.foot_back, -m.ankle_to_sole)
    toe = _rotate(a, m.foot_front, -m.ankle_to_sole)
    return ((leg.ankle[0] + heel[0], leg.ankle[1] + heel[1]),
            (leg.ankle[0] + toe[0], leg.ankle[1] + toe[1]))


def com(m: SagittalModel, legs: tuple[Leg, Leg], lean: float = 0.0) -> Point:
    """Quasi-static whole-body CoM (x, z) [m] for two legs sharing the hip point, the upper
    body at ``lean`` (see LEAN_BACK)."""
    hip = legs[0].hip
    u = m.upper_body
    ux, uz = upper_body_at(m, lean)[0] if lean else (u.x, u.z)
    mx, mz = u.mass * (hip[0] + ux), u.mass * (hip[1] + uz)
    for leg in legs:
        parts = (('hip', leg.hip, 0.0), ('thigh', leg.hip, leg.hip_pitch),
                 ('shank', leg.knee_point, leg.hip_pitch + leg.knee),
                 ('foot', leg.ankle, leg.foot_angle))
        for name, origin, angle in parts:
            pm = m.leg_masses[name]
            px, pz = _rotate(angle, pm.x, pm.z)
            mx += pm.mass * (origin[0] + px)
            mz += pm.mass * (origin[1] + pz)
    return (mx / m.total_mass, mz / m.total_mass)


# -- vectorised forms (many postures at once; the planner checks whole trajectories) --------
@dataclasses.dataclass(frozen=True)
class Legs:
    """N leg postures as arrays: points (N, 2) [m], angles (N,) [rad], reachable (N,)."""

    hip: np.ndarray
    knee_point: np.ndarray
    ankle: np.ndarray
    hip_pitch: np.ndarray
    knee: np.ndarray
    ankle_pitch: np.ndarray
    reachable: np.ndarray

    @property
    def foot_angle(self) -> np.ndarray:
        """Sole pitch in the world [rad]."""
        return self.hip_pitch + self.knee + self.ankle_pitch


def _rotate_v(angle: np.ndarray, x, z) -> tuple[np.ndarray, np.ndarray]:
    c, s = np.cos(angle), np.sin(angle)
    return x * c + z * s, -x * s + z * c


def legs_ik(m: SagittalModel, hip: np.ndarray, ankle: np.ndarray, foot_angle: np.ndarray
            ) -> Legs:
    """:func:`leg_ik` for N postures; unreachable ones are marked (their knee is clipped)."""
    hip, ankle = np.asarray(hip, float), np.asarray(ankle, float)
    d = ankle - hip
    cos_knee = (np.sum(d * d, axis=1) - m.thigh ** 2 - m.shank ** 2) / (2.0 * m.thigh * m.shank)
    reachable = (cos_knee >= -1.0) & (cos_knee <= 1.0)
    knee = np.arccos(np.clip(cos_knee, -1.0, 1.0))
    phi = np.arctan2(-d[:, 0], -d[:, 1])
    hip_pitch = phi - np.arctan2(m.shank * np.sin(knee), m.thigh + m.shank * np.cos(knee))
    kx, kz = _rotate_v(hip_pitch, 0.0, -m.thigh)
    knee_point = hip + np.column_stack([kx, kz])
    ax, az = _rotate_v(hip_pitch + knee, 0.0, -m.shank)
    return Legs(hip, knee_point, knee_point + np.column_stack([ax, az]), hip_pitch, knee,
                np.asarray(foot_angle, float) - (hip_pitch + knee), reachable)


def legs_within_limits(m: SagittalModel, legs: Legs) -> np.ndarray:
    """(N,) bool: every pitch joint inside its limits."""
    return ((legs.hip_pitch >= m.hip_limits[0]) & (legs.hip_pitch <= m.hip_limits[1])
            & (legs.knee >= m.knee_limits[0]) & (legs.knee <= m.knee_limits[1])
            & (legs.ankle_pitch >= m.ankle_limits[0]) & (legs.ankle_pitch <= m.ankle_limits[1]))


def legs_com(m: SagittalModel, a: Legs, b: Legs, lean=0.0,
             upper: np.ndarray | None = None) -> np.ndarray:
    """:func:`com` for N pairs of legs sharing their hip points, (N, 2); ``lean`` one
    value or (N,), or ``upper`` its :func:`upper_body_at` already (a search that moves
    only the legs computes it once). (The planner calls it for every sample of every
    candidate: the six rotated link masses are one array operation.)"""
    u = m.upper_body
    if upper is None:
        upper = upper_body_at(m, np.broadcast_to(lean, (len(a.hip),)))
    hip = m.leg_masses['hip']
    parts = [m.leg_masses[name] for name in ('thigh', 'shank', 'foot')]
    mass = np.array([p.mass for p in parts])[:, None]
    px, pz = (np.array([p.x for p in parts])[:, None], np.array([p.z for p in parts])[:, None])
    mx = u.mass * (a.hip[:, 0] + upper[:, 0])
    mz = u.mass * (a.hip[:, 1] + upper[:, 1])
    for leg in (a, b):
        mx = mx + hip.mass * (leg.hip[:, 0] + hip.x)
        mz = mz + hip.mass * (leg.hip[:, 1] + hip.z)
        angle = np.stack([leg.hip_pitch, leg.hip_pitch + leg.knee, leg.foot_angle])  # (3, N)
        origin = np.stack([leg.hip, leg.knee_point, leg.ankle])                   # (3, N, 2)
        c, s = np.cos(angle), np.sin(angle)
        mx = mx + (mass * (origin[:, :, 0] + px * c + pz * s)).sum(axis=0)
        mz = mz + (mass * (origin[:, :, 1] - px * s + pz * c)).sum(axis=0)
    return np.column_stack([mx, mz]) / m.total_mass


def legs_polygons(m: SagittalModel, legs: Legs, links: Sequence[str]) -> np.ndarray:
    """(N, len(links), 4, 2) world outlines of the named link boxes (CCW)."""
    frames = {'thigh': (legs.hip, legs.hip_pitch),
              'shank': (legs.knee_point, legs.hip_pitch + legs.knee),
              'foot': (legs.ankle, legs.foot_angle)}
    corners = np.array([(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)])
    out = []
    for name in links:
        b = m.boxes[name]
        origin, angle = frames[b.frame]
        cb, sb = math.cos(b.angle), math.sin(b.angle)
        xy = corners * np.array([b.half_x, b.half_z])
        local = np.array([b.cx, b.cz]) + np.column_stack([xy[:, 0] * cb + xy[:, 1] * sb,
                                                          -xy[:, 0] * sb + xy[:, 1] * cb])
        c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
        x = local[None, :, 0] * c + local[None, :, 1] * s
        z = -local[None, :, 0] * s + local[None, :, 1] * c
        out.append(np.stack([origin[:, None, 0] + x, origin[:, None, 1] + z], axis=-1))
    # a rotation keeps the counter-clockwise order of the corners
    return np.stack(out, axis=1)
