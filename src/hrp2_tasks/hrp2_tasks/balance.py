"""Support polygon, CoM margin and the static balancing point (Harada et al., ICRA 2005).

All in the world frame [m]; the floor is z = 0 unless ``floor_z`` says otherwise.
"""

from __future__ import annotations

import numpy as np

from hrp2_description.world_constants import GRAVITY


def sole_corner_offsets(front: float, back: float, inner: float, outer: float,
                        left: bool) -> np.ndarray:
    """The 4 corners of a sole rectangle in its sole frame, (4, 3) [m]."""
    lateral_out = outer if left else -outer
    lateral_in = -inner if left else inner
    return np.array([[front, lateral_out, 0.0], [front, lateral_in, 0.0],
                     [-back, lateral_in, 0.0], [-back, lateral_out, 0.0]])


def sole_corners(position, rotation, front: float, back: float, inner: float, outer: float,
                 left: bool) -> np.ndarray:
    """The 4 floor corners (x, y) of a sole rectangle at a sole frame pose."""
    local = sole_corner_offsets(front, back, inner, outer, left)
    return (np.asarray(position) + local @ np.asarray(rotation).T)[:, :2]


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull of 2-D points (monotone chain)."""
    pts = sorted(map(tuple, np.asarray(points, float)))
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def polygon_margin(point_xy, polygon: np.ndarray) -> float:
    """Signed distance of a point inside a CCW convex polygon [m]: > 0 inside, < 0 outside."""
    p = np.asarray(point_xy, float)
    a = polygon
    edges = np.concatenate((polygon[1:], polygon[:1])) - a
    lengths = np.linalg.norm(edges, axis=1)
    normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1) / lengths[:, None]  # inward
    d = np.einsum('ij,ij->i', normals, p - a)
    if d.min() >= 0.0:
        return float(d.min())
    t = np.clip(np.einsum('ij,ij->i', p - a, edges) / lengths ** 2, 0.0, 1.0)
    closest = a + t[:, None] * edges
    return -float(np.min(np.linalg.norm(p - closest, axis=1)))


def polygon_centre(polygon: np.ndarray) -> np.ndarray:
    """Area centroid of a convex polygon."""
    x, y = polygon[:, 0], polygon[:, 1]
    xs, ys = np.concatenate((x[1:], x[:1])), np.concatenate((y[1:], y[:1]))
    cross = x * ys - xs * y
    area = cross.sum() / 2.0
    if abs(area) < 1e-12:
        return polygon.mean(axis=0)
    return np.array([((x + xs) * cross).sum(), ((y + ys) * cross).sum()]) / (6.0 * area)


def static_balancing_point(mass: float, com, hand_points, hand_forces,
                           floor_z: float = 0.0) -> np.ndarray:
    """Point (x, y) where gravity and the hand reaction forces balance (Harada).

    x_s = [M g x_G + Σ_j ((z_j − z_0) F_xj − x_j F_zj)] / (M g − Σ_j F_zj), y alike.

    Args:
        mass: robot mass [kg]; com: CoM [m].
        hand_points: (k, 3) application points of the hand forces [m].
        hand_forces: (k, 3) forces exerted on the robot at those points [N].
    """
    com = np.asarray(com, float)
    pts = np.asarray(hand_points, float).reshape(-1, 3)
    f = np.asarray(hand_forces, float).reshape(-1, 3)
    weight = mass * GRAVITY
    denominator = weight - f[:, 2].sum()
    sx = weight * com[0] + ((pts[:, 2] - floor_z) * f[:, 0] - pts[:, 0] * f[:, 2]).sum()
    sy = weight * com[1] + ((pts[:, 2] - floor_z) * f[:, 1] - pts[:, 1] * f[:, 2]).sum()
    return np.array([sx, sy]) / denominator


def com_for_balancing_point(mass: float, target_xy, hand_points, hand_forces,
                            floor_z: float = 0.0) -> np.ndarray:
    """CoM (x, y) that puts the static balancing point at ``target_xy`` (inverse of above)."""
    pts = np.asarray(hand_points, float).reshape(-1, 3)
    f = np.asarray(hand_forces, float).reshape(-1, 3)
    weight = mass * GRAVITY
    denominator = weight - f[:, 2].sum()
    t = np.asarray(target_xy, float)
    mx = ((pts[:, 2] - floor_z) * f[:, 0] - pts[:, 0] * f[:, 2]).sum()
    my = ((pts[:, 2] - floor_z) * f[:, 1] - pts[:, 1] * f[:, 2]).sum()
    return np.array([(t[0] * denominator - mx) / weight, (t[1] * denominator - my) / weight])
