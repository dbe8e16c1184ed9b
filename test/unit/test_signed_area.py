"""Signed-area geometry primitives, degenerate cases included."""

import math

import numpy as np
import pytest

from feasibility_service.signed_area import (
    point_in_convex_polygon, point_segment_distance, polygon_separation, rectangle,
    segment_distance, segments_intersect, side_of, signed_area)


def test_signed_area_orientation_and_magnitude():
    assert signed_area((0, 0), (1, 0), (0, 1)) == pytest.approx(0.5)
    assert signed_area((0, 0), (0, 1), (1, 0)) == pytest.approx(-0.5)
    assert signed_area((0, 0), (1, 1), (2, 2)) == 0.0
    assert signed_area((0, 0), (0, 0), (3, 4)) == 0.0  # degenerate segment


def test_side_of_directed_segment():
    a, b = (0.0, 0.0), (1.0, 0.0)
    assert side_of((0.5, 0.1), a, b) == 1
    assert side_of((0.5, -0.1), a, b) == -1
    assert side_of((2.0, 0.0), a, b) == 0
    assert side_of((0.5, 0.1), b, a) == -1  # direction matters


@pytest.mark.parametrize('a,b,c,d,expected', [
    ((0, 0), (1, 1), (0, 1), (1, 0), True),       # proper crossing
    ((0, 0), (1, 0), (2, 0), (3, 0), False),      # collinear, disjoint
    ((0, 0), (2, 0), (1, 0), (3, 0), True),       # collinear, overlapping
    ((0, 0), (1, 0), (1, 0), (1, 1), True),       # touching at an end point
    ((0, 0), (1, 0), (0.5, 0.0), (0.5, 0.0), True),  # point segment on the other
    ((0, 0), (1, 0), (0.5, 0.1), (0.5, 0.1), False),
    ((0, 0), (1, 0), (0, 1), (1, 1), False),      # parallel
    ((0, 0), (1, 0), (0.5, -1), (0.5, -0.01), False),  # T short of touching
])
def test_segment_intersection(a, b, c, d, expected):
    assert segments_intersect(a, b, c, d) is expected
    assert segments_intersect(c, d, a, b) is expected
    assert segments_intersect(b, a, d, c) is expected


def test_point_segment_distance_cases():
    assert point_segment_distance((0.5, 1.0), (0, 0), (1, 0)) == pytest.approx(1.0)
    assert point_segment_distance((2.0, 0.0), (0, 0), (1, 0)) == pytest.approx(1.0)
    assert point_segment_distance((3.0, 4.0), (0, 0), (0, 0)) == pytest.approx(5.0)
    assert segment_distance((0, 0), (1, 0), (0, 1), (1, 1)) == pytest.approx(1.0)
    assert segment_distance((0, 0), (1, 1), (0, 1), (1, 0)) == 0.0


def test_point_in_polygon_and_rectangle_orientation():
    square = rectangle((0.0, 0.0), 1.0, 1.0)
    assert signed_area(square[0], square[1], square[2]) > 0
    assert point_in_convex_polygon((0.0, 0.0), square)
    assert point_in_convex_polygon((1.0, 0.5), square)  # on an edge
    assert not point_in_convex_polygon((1.01, 0.0), square)
    tilted = rectangle((0.0, 0.0), 1.0, 0.1, math.radians(30))
    assert signed_area(tilted[0], tilted[1], tilted[2]) > 0
    assert point_in_convex_polygon((0.5 * math.cos(math.radians(30)),
                                    -0.5 * math.sin(math.radians(30))), tilted)


def test_polygon_separation_signs_and_values():
    a = rectangle((0.0, 0.0), 0.5, 0.5)
    assert polygon_separation(a, rectangle((2.0, 0.0), 0.5, 0.5)) == pytest.approx(1.0)
    assert polygon_separation(a, rectangle((2.0, 2.0), 0.5, 0.5)) == pytest.approx(math.sqrt(2))
    assert polygon_separation(a, rectangle((1.0, 0.0), 0.5, 0.5)) == pytest.approx(0.0)
    assert polygon_separation(a, rectangle((0.8, 0.0), 0.5, 0.5)) == pytest.approx(-0.2)
    # one inside the other: no edges cross, still overlapping
    assert polygon_separation(a, rectangle((0.0, 0.0), 0.1, 0.1)) == pytest.approx(-0.6)


def test_polygon_separation_matches_sampled_distance():
    rng = np.random.default_rng(1)
    for _ in range(200):
        p = rectangle(tuple(rng.uniform(-1, 1, 2)), *rng.uniform(0.05, 0.4, 2),
                      rng.uniform(-math.pi, math.pi))
        q = rectangle(tuple(rng.uniform(-1, 1, 2)), *rng.uniform(0.05, 0.4, 2),
                      rng.uniform(-math.pi, math.pi))
        sep = polygon_separation(p, q)
        # independent check: dense boundary samples
        def samples(poly):
            pts = []
            for i in range(4):
                a, b = np.array(poly[i]), np.array(poly[(i + 1) % 4])
                pts += [a + t * (b - a) for t in np.linspace(0, 1, 80)]
            return np.array(pts)
        sp, sq = samples(p), samples(q)
        d = np.min(np.linalg.norm(sp[:, None, :] - sq[None, :, :], axis=2))
        inside = any(point_in_convex_polygon(tuple(v), q) for v in sp[::20]) or any(
            point_in_convex_polygon(tuple(v), p) for v in sq[::20])
        if sep > 1e-9:
            assert not inside
            assert sep == pytest.approx(d, abs=0.01)
        else:
            assert inside or d < 0.01


def test_batch_separation_matches_the_scalar_one():
    import numpy as np
    from feasibility_service.signed_area import polygon_separation_batch
    rng = np.random.default_rng(7)
    other = rectangle((0.0, 0.1), 0.05, 0.1)
    polys = [rectangle((rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.4)), rng.uniform(0.01, 0.1),
                       rng.uniform(0.01, 0.15), rng.uniform(-1.5, 1.5)) for _ in range(300)]
    batch = polygon_separation_batch(np.array(polys), np.array(other))
    scalar = np.array([polygon_separation(p, other) for p in polys])
    assert np.allclose(batch, scalar, atol=1e-9)
    assert (scalar < 0).sum() > 20 and (scalar > 0).sum() > 20  # both cases exercised


def test_min_separation_is_the_batch_minimum():
    import numpy as np
    from feasibility_service.signed_area import polygon_min_separation, polygon_separation_batch
    rng = np.random.default_rng(11)
    other = np.array(rectangle((0.0, 0.1), 0.05, 0.1))
    for trial in range(30):
        polys = np.array([rectangle((rng.uniform(-0.6, 0.6), rng.uniform(-0.2, 0.8)),
                                    rng.uniform(0.01, 0.1), rng.uniform(0.01, 0.15),
                                    rng.uniform(-1.5, 1.5)) for _ in range(100)])
        d = polygon_separation_batch(polys, other)
        best, i = polygon_min_separation(polys, other)
        assert best == pytest.approx(d.min(), abs=1e-12) and d[i] == pytest.approx(best)
