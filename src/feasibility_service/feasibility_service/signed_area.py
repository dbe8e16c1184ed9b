"""2-D collision geometry from signed areas of triangles (Guan et al. 2005, §III-A).

The signed area of the triangle (a, b, c) is positive when c lies to the left of the
directed segment a→b, negative to the right, zero when the three points are collinear.
Everything else here is built on it: which side of a segment a point is on, whether two
segments cross, whether a point is inside a convex polygon, and the signed separation
distance of two convex polygons (positive: apart by that much; negative: overlapping).

Points are ``(x, z)`` tuples in the sagittal plane [m]. Polygons are lists of points in
counter-clockwise order. Pure Python floats on purpose: these run millions of times inside
the optimiser, where numpy's per-call overhead dominates.
"""

from __future__ import annotations

import math
from typing import Sequence

Point = tuple[float, float]
EPS = 1e-12


def signed_area(a: Point, b: Point, c: Point) -> float:
    """Signed area of triangle (a, b, c) [m^2]; > 0 when c is left of a→b."""
    return 0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))


def side_of(p: Point, a: Point, b: Point) -> int:
    """+1 if p is left of the directed segment a→b, -1 if right, 0 if on its line."""
    s = signed_area(a, b, p)
    return 1 if s > EPS else (-1 if s < -EPS else 0)


def _on_segment(p: Point, a: Point, b: Point) -> bool:
    """p collinear with a, b: is it within their bounding box?"""
    return (min(a[0], b[0]) - EPS <= p[0] <= max(a[0], b[0]) + EPS
            and min(a[1], b[1]) - EPS <= p[1] <= max(a[1], b[1]) + EPS)


def segments_intersect(a: Point, b: Point, c: Point, d: Point) -> bool:
    """Do the closed segments ab and cd share a point (touching and collinear included)?"""
    d1, d2 = side_of(c, a, b), side_of(d, a, b)
    d3, d4 = side_of(a, c, d), side_of(b, c, d)
    if d1 * d2 < 0 and d3 * d4 < 0:
        return True
    return ((d1 == 0 and _on_segment(c, a, b)) or (d2 == 0 and _on_segment(d, a, b))
            or (d3 == 0 and _on_segment(a, c, d)) or (d4 == 0 and _on_segment(b, c, d)))


def point_segment_distance(p: Point, a: Point, b: Point) -> float:
    """Euclidean distance from p to the closed segment ab [m] (ab may be a point)."""
    ux, uz = b[0] - a[0], b[1] - a[1]
    length2 = ux * ux + uz * uz
    if length2 < EPS:
        return math.hypot(p[0] - a[0], p[1] - a[1])
    t = max(0.0, min(1.0, ((p[0] - a[0]) * ux + (p[1] - a[1]) * uz) / length2))
    return math.hypot(p[0] - a[0] - t * ux, p[1] - a[1] - t * uz)


def segment_distance(a: Point, b: Point, c: Point, d: Point) -> float:
    """Distance between the segments ab and cd [m]; 0 when they intersect."""
    if segments_intersect(a, b, c, d):
        return 0.0
    return min(point_segment_distance(a, c, d), point_segment_distance(b, c, d),
               point_segment_distance(c, a, b), point_segment_distance(d, a, b))


def point_in_convex_polygon(p: Point, polygon: Sequence[Point]) -> bool:
    """Is p inside or on a counter-clockwise convex polygon?"""
    n = len(polygon)
    return all(signed_area(polygon[i], polygon[(i + 1) % n], p) >= -EPS for i in range(n))


def _edges(polygon: Sequence[Point]):
    n = len(polygon)
    return [(polygon[i], polygon[(i + 1) % n]) for i in range(n)]


def _penetration(p: Sequence[Point], q: Sequence[Point]) -> float:
    """Smallest separating translation of p and q over both polygons' edge normals."""
    best = math.inf
    for poly in (p, q):
        for a, b in _edges(poly):
            nx, nz = b[1] - a[1], -(b[0] - a[0])
            norm = math.hypot(nx, nz)
            if norm < EPS:
                continue
            nx, nz = nx / norm, nz / norm
            pp = [v[0] * nx + v[1] * nz for v in p]
            qq = [v[0] * nx + v[1] * nz for v in q]
            # translation along this axis that separates them (containment included)
            best = min(best, min(max(pp) - min(qq), max(qq) - min(pp)))
    return best


def polygon_separation(p: Sequence[Point], q: Sequence[Point]) -> float:
    """Signed separation of two convex CCW polygons [m].

    Positive: the distance between them. Negative: they overlap, by the smallest
    translation depth along an edge normal (separating-axis theorem). Zero: touching.
    """
    overlapping = (any(segments_intersect(a, b, c, d) for a, b in _edges(p)
                       for c, d in _edges(q))
                   or point_in_convex_polygon(p[0], q) or point_in_convex_polygon(q[0], p))
    if overlapping:
        return -max(0.0, _penetration(p, q))
    return min(min(point_segment_distance(v, a, b) for v in p for a, b in _edges(q)),
               min(point_segment_distance(v, a, b) for v in q for a, b in _edges(p)))


def rectangle(centre: Point, half_x: float, half_z: float, angle: float = 0.0) -> list[Point]:
    """CCW corners of a rectangle rotated by ``angle`` [rad] about +y (x→-z positive)."""
    c, s = math.cos(angle), math.sin(angle)
    corners = [(-half_x, -half_z), (half_x, -half_z), (half_x, half_z), (-half_x, half_z)]
    # rotation about +y in the x-z plane: x' = x cos + z sin, z' = -x sin + z cos
    pts = [(centre[0] + x * c + z * s, centre[1] - x * s + z * c) for x, z in corners]
    if signed_area(pts[0], pts[1], pts[2]) < 0:
        pts.reverse()
    return pts


def polygon_separation_batch(polygons, other) -> 'np.ndarray':
    """:func:`polygon_separation` of many convex CCW polygons against one, vectorised.

    Args:
        polygons: (N, K, 2) array, N polygons of K vertices (x, z).
        other: (M, 2) array, one polygon.

    Returns:
        (N,) signed separations [m]: positive apart, negative overlapping by the smallest
        separating translation along an edge normal (separating-axis theorem).
    """
    import numpy as np
    p = np.asarray(polygons, float)
    q = np.asarray(other, float)[None]          # (1, M, 2): broadcast against the N

    def normals(poly):
        edges = np.roll(poly, -1, axis=1) - poly
        n = np.stack([edges[..., 1], -edges[..., 0]], axis=-1)
        return n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), EPS)
    axes = np.concatenate([normals(p), normals(q).repeat(len(p), axis=0)], axis=1)  # (N, A, 2)

    def project(poly):                                              # (N, A, K)
        return (axes[..., 0, None] * poly[:, None, :, 0]) + (axes[..., 1, None]
                                                             * poly[:, None, :, 1])
    pp, qq = project(p), project(q)
    p_lo, p_hi, q_lo, q_hi = pp.min(-1), pp.max(-1), qq.min(-1), qq.max(-1)
    gap = np.maximum(q_lo - p_hi, p_lo - q_hi)                     # > 0: the axis separates
    overlapping = np.all(gap <= 0.0, axis=1)
    depth = np.minimum(p_hi - q_lo, q_hi - p_lo).min(axis=1)

    def vertex_edge(a, b):
        """Smallest distance of a's vertices to b's edges, (N,)."""
        start = b[:, None, :, :]
        edge = (np.roll(b, -1, axis=1) - b)[:, None, :, :]
        v = a[:, :, None, :] - start
        t = np.clip(np.sum(v * edge, -1) / np.maximum(np.sum(edge * edge, -1), EPS), 0.0, 1.0)
        w = v - t[..., None] * edge
        return np.sqrt(np.sum(w * w, -1).min(axis=(1, 2)))   # the root of the least square
    distance = np.minimum(vertex_edge(p, q), vertex_edge(q, p))
    return np.where(overlapping, -np.maximum(depth, 0.0), distance)


def polygon_min_separation(polygons, other) -> tuple[float, int]:
    """The smallest :func:`polygon_separation` of many polygons against one, and its index.

    Exact, but only the polygons whose bounding boxes could beat the best one found so far are
    measured (a bounding-box distance never exceeds the true distance).
    """
    import numpy as np
    p = np.asarray(polygons, float)
    q = np.asarray(other, float)
    lo, hi = p.min(axis=1), p.max(axis=1)
    gap = np.maximum(np.maximum(q.min(axis=0) - hi, lo - q.max(axis=0)), 0.0)
    bound = np.hypot(gap[:, 0], gap[:, 1])           # <= true separation (0 if boxes overlap)
    order = np.argsort(bound)
    first = order[:8]
    d = polygon_separation_batch(p[first], q)
    best = float(d.min())
    rest = order[8:][bound[order[8:]] <= max(best, 0.0)]
    if len(rest):
        d2 = polygon_separation_batch(p[rest], q)
        if d2.min() < best:
            return float(d2.min()), int(rest[int(np.argmin(d2))])
    return best, int(first[int(np.argmin(d))])
