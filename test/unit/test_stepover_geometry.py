"""Eq. (2) 4-3-4 polynomials and eq. (1) of the step-over planner."""

import numpy as np
import pytest

from stepover_planner.foot_trajectory import solve_434
from stepover_planner.step_geometry import obstacle_distance, phase1_waist, step_length


@pytest.mark.parametrize('seed', range(20))
def test_434_boundary_conditions(seed):
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.2, 1.0, 4))
    values = rng.uniform(-0.3, 0.3, 4)
    p = solve_434(times, values)
    assert np.allclose(p.evaluate(times), values, atol=1e-9)   # through the control points
    for k in (1, 2):                                           # rest at both ends
        assert np.allclose(p.evaluate(times[[0, 3]], k), 0.0, atol=1e-8)
    eps = 1e-7
    for t in times[1:3]:                                       # C0, C1, C2 at f2, f3
        for k in (0, 1, 2):
            left = p.evaluate(t - eps, k)
            right = p.evaluate(t + eps, k)
            assert left == pytest.approx(right, abs=1e-4 * max(1.0, abs(left)))
    # the middle segment is a cubic, the outer ones quartics
    assert len(p.segments[1]) == 4 and len(p.segments[0]) == 5 == len(p.segments[2])


def test_434_derivatives_match_finite_differences():
    p = solve_434([0.0, 0.4, 0.9, 1.5], [0.0, 0.2, 0.35, 0.3])
    t = np.linspace(0.01, 1.49, 50)
    h = 1e-6
    fd = (p.evaluate(t + h) - p.evaluate(t - h)) / (2 * h)
    assert np.allclose(p.evaluate(t, 1), fd, atol=1e-5)


def test_434_rejects_bad_times():
    with pytest.raises(ValueError, match='increase'):
        solve_434([0.0, 0.5, 0.5, 1.0], [0, 1, 2, 3])
    with pytest.raises(ValueError, match='finite'):
        solve_434([0.0, 0.5, 0.7, 1.0], [0, np.nan, 2, 3])


def test_equation_one_and_three():
    d1, d2 = 0.130, 0.100
    s = step_length(0.40, 0.81)
    assert s == pytest.approx(0.605)
    # h = 0: the free space is split in half; h = h_max: all of it is in front of the rear toe
    assert obstacle_distance(d1, d2, s, 0.05, 0.0, 0.45) == pytest.approx(
        d1 + (s - 0.05 - d1 - d2) / 2)
    assert obstacle_distance(d1, d2, s, 0.05, 0.45, 0.45) == pytest.approx(s - 0.05 - d2)
    with pytest.raises(ValueError, match='shorter'):
        obstacle_distance(d1, d2, 0.2, 0.05, 0.1, 0.45)
    assert phase1_waist(0.1, 0.2, 0.6, 0.7) == pytest.approx((0.15, 0.65))


@pytest.mark.parametrize('seed', range(10))
def test_two_quartics_through_a_middle_point(seed):
    from stepover_planner.foot_trajectory import solve_piecewise
    rng = np.random.default_rng(100 + seed)
    times = np.cumsum(rng.uniform(0.3, 1.0, 3))
    values = rng.uniform(-0.2, 0.2, 3)
    p = solve_piecewise(times, values, (4, 4))
    assert np.allclose(p.evaluate(times), values, atol=1e-9)
    for k in (1, 2):
        assert np.allclose(p.evaluate(times[[0, 2]], k), 0.0, atol=1e-8)
        left, right = p.evaluate(times[1] - 1e-7, k), p.evaluate(times[1] + 1e-7, k)
        assert left == pytest.approx(right, abs=1e-4 * max(1.0, abs(left)))


def test_piecewise_refuses_bad_input():
    from stepover_planner.foot_trajectory import solve_piecewise
    with pytest.raises(ValueError, match='increase'):
        solve_434([0.0, 1.0, 1.0, 2.0], [0, 1, 2, 3])
    with pytest.raises(ValueError, match='finite'):
        solve_434([0.0, 1.0, 2.0, 3.0], [0, np.nan, 2, 3])
    with pytest.raises(ValueError, match='square'):
        solve_piecewise([0.0, 1.0, 2.0], [0, 1, 2], (3, 3))
