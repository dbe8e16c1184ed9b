"""Support polygon, CoM margin and the static balancing point (Harada et al., ICRA 2005).

All in the world frame [m]; the floor is z = 0 unless ``floor_z`` says otherwise.
"""

from __future__ import annotations

import math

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
    """Signed distance of a point inside a CCW convex polygon [m]: > 0 inside, < 0 outside.

    Plain floats: for the 4-8 corners of a support polygon, numpy's per-call overhead made
    this 26-35 us of the controller's tick; this takes 5-7 us."""
    px, py = float(point_xy[0]), float(point_xy[1])
    corners = np.asarray(polygon, float).tolist()
    edges = [(ax, ay, bx - ax, by - ay)
             for (ax, ay), (bx, by) in zip(corners, corners[1:] + corners[:1])]
    inside = min((ex * (py - ay) - ey * (px - ax)) / math.hypot(ex, ey)   # inward normal
                 for ax, ay, ex, ey in edges)
    if inside >= 0.0:
        return inside
    outside = math.inf
    for ax, ay, ex, ey in edges:
        t = min(max(((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey), 0.0), 1.0)
        outside = min(outside, math.hypot(px - (ax + t * ex), py - (ay + t * ey)))
    return -outside


def polygon_centre(polygon: np.ndarray) -> np.ndarray:
    """Area centroid of a convex polygon."""
    x, y = polygon[:, 0], polygon[:, 1]
    xs, ys = np.concatenate((x[1:], x[:1])), np.concatenate((y[1:], y[:1]))
    cross = x * ys - xs * y
    area = cross.sum() / 2.0
    if abs(area) < 1e-12:
        return polygon.mean(axis=0)
    return np.array([((x + xs) * cross).sum(), ((y + ys) * cross).sum()]) / (6.0 * area)


def _hand_terms(hand_points, hand_forces, floor_z: float) -> tuple[float, float, float]:
    """Σ_j F_zj and the moments Σ_j ((z_j − z_0) F_xj − x_j F_zj), y alike, in plain floats
    (numpy's per-call overhead made the two functions below 35 us of a controller tick)."""
    pts = np.asarray(hand_points, float).reshape(-1, 3).tolist()
    forces = np.asarray(hand_forces, float).reshape(-1, 3).tolist()
    fz = mx = my = 0.0
    for (x, y, z), (f_x, f_y, f_z) in zip(pts, forces):
        fz += f_z
        mx += (z - floor_z) * f_x - x * f_z
        my += (z - floor_z) * f_y - y * f_z
    return fz, mx, my


def static_balancing_point(mass: float, com, hand_points, hand_forces,
                           floor_z: float = 0.0) -> np.ndarray:
    """Point (x, y) where gravity and the hand reaction forces balance (Harada).

    x_s = [M g x_G + Σ_j ((z_j − z_0) F_xj − x_j F_zj)] / (M g − Σ_j F_zj), y alike.

    Args:
        mass: robot mass [kg]; com: CoM [m].
        hand_points: (k, 3) application points of the hand forces [m].
        hand_forces: (k, 3) forces exerted on the robot at those points [N].
    """
    fz, mx, my = _hand_terms(hand_points, hand_forces, floor_z)
    weight = mass * GRAVITY
    denominator = weight - fz
    return np.array([(weight * float(com[0]) + mx) / denominator,
                     (weight * float(com[1]) + my) / denominator])


def com_for_balancing_point(mass: float, target_xy, hand_points, hand_forces,
                            floor_z: float = 0.0) -> np.ndarray:
    """CoM (x, y) that puts the static balancing point at ``target_xy`` (inverse of above)."""
    fz, mx, my = _hand_terms(hand_points, hand_forces, floor_z)
    weight = mass * GRAVITY
    denominator = weight - fz
    return np.array([(float(target_xy[0]) * denominator - mx) / weight,
                     (float(target_xy[1]) * denominator - my) / weight])
