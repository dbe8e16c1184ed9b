"""Pivot geometry of the paper's §IV for a box standing on the floor (ROS-free).

One sequence (paper Fig. 4) about a near bottom vertex v of the box:

1. incline by θ about a horizontal axis a through v (a *supporting* line of the bottom face:
   it touches the face only at v, so inclining lifts everything but v);
2. rotate by φ about the vertical through v;
3. rotate back by θ about the rotated axis a' = R_z(φ) a until the bottom face is flat.

Steps 1–3 compose to a pure rotation by φ about the vertical through v, which gives the
rigid-body prediction of the displacement in closed form (:meth:`PivotSequence.end`).
Sequences alternate the near-right and near-left vertices with φ = −|φ| then +|φ| (the
paper's −15° then +15°), so the box walks forward.

Frames: world z up, the robot faces +x. Box frame: origin at the box centre, x along its
depth, y along its width (between the hands), z up; ``near`` is its −x face.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

SIDES = ('right', 'left')


def rotation_about(axis, angle: float) -> np.ndarray:
    """Rotation matrix of ``angle`` [rad] about the unit ``axis`` (Rodrigues)."""
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def yaw_of(rotation: np.ndarray) -> float:
    """Heading [rad] of a rotation matrix (angle of its x axis in the floor plane)."""
    return math.atan2(rotation[1, 0], rotation[0, 0])


@dataclasses.dataclass(frozen=True)
class Box:
    """A rigid box: extents [m] and the pose of its centre in the world."""

    width: float            # along the box y (between the hands)
    depth: float            # along the box x
    height: float           # along the box z
    rotation: np.ndarray    # (3, 3) world_R_box
    centre: np.ndarray      # (3,) world position of the box centre [m]

    @classmethod
    def flat(cls, width: float, depth: float, height: float, x: float, y: float,
             yaw: float, floor_z: float = 0.0) -> 'Box':
        """A box standing flat on the floor with its bottom-face centre at (x, y)."""
        return cls(width, depth, height, rotation_about((0.0, 0.0, 1.0), yaw),
                   np.array([x, y, floor_z + height / 2.0]))

    @property
    def half_extents(self) -> np.ndarray:
        """(depth, width, height) / 2 in the box frame [m]."""
        return np.array([self.depth, self.width, self.height]) / 2.0

    @property
    def yaw(self) -> float:
        """Heading of the box x axis [rad]."""
        return yaw_of(self.rotation)

    def point(self, local) -> np.ndarray:
        """World position of a point given in the box frame [m]."""
        return self.centre + self.rotation @ np.asarray(local, float)

    def bottom_corners(self) -> np.ndarray:
        """(4, 3) world corners of the bottom face: near-right, far-right, far-left, near-left."""
        hx, hy, hz = self.half_extents
        return np.array([self.point((sx * hx, sy * hy, -hz))
                         for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])

    def moved(self, motion: np.ndarray, about: np.ndarray) -> 'Box':
        """This box rotated by ``motion`` (3, 3) about the world point ``about``."""
        return dataclasses.replace(self, rotation=motion @ self.rotation,
                                   centre=about + motion @ (self.centre - about))

    def tilt(self) -> float:
        """Angle between the box z axis and the vertical [rad] (0 when flat)."""
        return math.acos(float(np.clip(self.rotation[2, 2], -1.0, 1.0)))


def tip_over_angle(box: Box, side: str, axis_angle: float) -> float:
    """Inclination [rad] about the pivot axis at which the box CoM passes over the axis.

    Beyond it the box would fall over the vertex by itself.
    """
    vertex = _vertex_local(box, side)
    axis = _axis_local(side, axis_angle)
    inward = np.array([-axis[1], axis[0], 0.0])  # horizontal normal of a towards the box
    if inward @ (-vertex) < 0:
        inward = -inward
    lever = float(inward @ (np.zeros(3) - vertex))   # horizontal CoM distance from a [m]
    return math.atan2(lever, box.height / 2.0)


def _vertex_local(box: Box, side: str) -> np.ndarray:
    hx, hy, hz = box.half_extents
    return np.array([-hx, -hy if side == 'right' else hy, -hz])


def _axis_local(side: str, axis_angle: float) -> np.ndarray:
    """Direction of a in the box frame: at ``axis_angle`` to the side edge, turned outward.

    The side edge from a near vertex runs along +x; turning it outward (away from the box,
    −y for the right vertex, +y for the left) by an angle in (0, 90°) gives a line through
    the vertex with the whole bottom face on one side.
    """
    out = -1.0 if side == 'right' else 1.0
    return np.array([math.cos(axis_angle), out * math.sin(axis_angle), 0.0])


def _read_only(v: np.ndarray) -> np.ndarray:
    v.setflags(write=False)
    return v


@dataclasses.dataclass(frozen=True)
class PivotSequence:
    """One incline–rotate–lower sequence of a box about a near bottom vertex.

    Attributes:
        start: the box before the sequence (flat on the floor).
        side: 'right' or 'left' near vertex.
        inclination: θ [rad], > 0.
        rotation: φ [rad], signed (about world +z).
        axis_angle: angle between a and the side edge [rad].
    """

    start: Box
    side: str
    inclination: float
    rotation: float
    axis_angle: float

    @functools.cached_property
    def vertex(self) -> np.ndarray:
        """World position of the contact vertex v [m] (it stays put; read-only, computed
        once: a sequence's plan asks for it at each of its 4400 samples)."""
        return _read_only(self.start.point(_vertex_local(self.start, self.side)))

    @functools.cached_property
    def axis(self) -> np.ndarray:
        """Unit direction of the inclination axis a, oriented so that +θ lifts the box
        (read-only, computed once)."""
        a = self.start.rotation @ _axis_local(self.side, self.axis_angle)
        centre_side = self.start.centre - self.vertex
        # +θ about a must raise the box centre: (a × r)_z > 0 for the centre offset r
        return _read_only(a if np.cross(a, centre_side)[2] > 0.0 else -a)

    def motion(self, stage: str, s: float) -> np.ndarray:
        """Rotation (3, 3) about v of the box from ``start`` at fraction ``s`` of a stage.

        Stages: 'incline' (θ s about a), 'rotate' (φ s about z, inclined), 'lower' (back by
        θ s about a' = R_z(φ) a).
        """
        a, z = self.axis, np.array([0.0, 0.0, 1.0])
        incline = rotation_about(a, self.inclination * (s if stage == 'incline' else 1.0))
        if stage == 'incline':
            return incline
        turn = rotation_about(z, self.rotation * (s if stage == 'rotate' else 1.0))
        if stage == 'rotate':
            return turn @ incline
        if stage == 'lower':
            a_rotated = rotation_about(z, self.rotation) @ a
            return rotation_about(a_rotated, -self.inclination * s) @ turn @ incline
        raise ValueError(f'unknown stage {stage!r}; valid: incline, rotate, lower')

    def box_at(self, stage: str, s: float) -> Box:
        """The box at fraction ``s`` of ``stage``."""
        return self.start.moved(self.motion(stage, s), self.vertex)

    def end(self) -> Box:
        """The box after the sequence, closed form: rotated by φ about the vertical at v."""
        return self.start.moved(rotation_about((0.0, 0.0, 1.0), self.rotation), self.vertex)


def sequences(box: Box, count: int, rotation: float, inclination: float,
              axis_angle: float, first_side: str = 'right') -> list[PivotSequence]:
    """``count`` sequences alternating the near vertex, φ = −|φ| at the right vertex and
    +|φ| at the left one (forward walking of the box)."""
    out = []
    side = first_side
    for _ in range(count):
        phi = -abs(rotation) if side == 'right' else abs(rotation)
        seq = PivotSequence(box, side, inclination, phi, axis_angle)
        out.append(seq)
        box = seq.end()
        side = 'left' if side == 'right' else 'right'
    return out


def displacement(start: Box, end: Box) -> dict:
    """Displacement of the box's bottom-face centre (x, y [m]) and its yaw change [rad]."""
    d = end.centre - start.centre
    dyaw = (end.yaw - start.yaw + math.pi) % (2.0 * math.pi) - math.pi
    return {'x': float(d[0]), 'y': float(d[1]), 'yaw': float(dyaw)}
