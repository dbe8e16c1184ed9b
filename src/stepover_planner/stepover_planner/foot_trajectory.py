"""The 4th–3rd–4th order path of the paper's eq. (2), solved exactly.

Each component F (x, z or the sole angle α) passes through four control points f1..f4 at
times t1 < t2 < t3 < t4:

    F1(t) quartic on [t1, t2],  F2(t) cubic on [t2, t3],  F3(t) quartic on [t3, t4]

with the boundary conditions of §III-B: (a) continuous at f2 and f3, (b) equal first and
(c) second derivatives there, (d) zero velocity and (e) zero acceleration at f1 and f4. That
is 14 linear equations for the 14 coefficients; :func:`solve_434` solves them as one system.
The same conditions give the waist's two quartics through a middle point (§III-B, "(4, 4)"),
so both come from :func:`solve_piecewise`. Times inside each segment are local
(t − t_start) for conditioning.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np


@dataclasses.dataclass(frozen=True)
class PiecewisePolynomial:
    """Coefficients (lowest order first) of each segment and the segment boundaries [s]."""

    times: tuple[float, ...]
    segments: tuple[np.ndarray, ...]

    def evaluate(self, t: float | np.ndarray, derivative: int = 0) -> np.ndarray:
        """Value (or derivative 1, 2) at ``t``, clamped to [t_first, t_last]."""
        t = np.clip(np.asarray(t, float), self.times[0], self.times[-1])
        out = np.zeros_like(t)
        last = len(self.segments) - 1
        for i, coeffs in enumerate(self.segments):
            lo, hi = self.times[i], self.times[i + 1]
            mask = (t >= lo) & ((t < hi) if i < last else (t <= hi))
            poly = np.polynomial.Polynomial(coeffs).deriv(derivative) if derivative else \
                np.polynomial.Polynomial(coeffs)
            out = np.where(mask, poly(t - lo), out)
        return out


def _row(order: int, tau: float, derivative: int, width: int) -> np.ndarray:
    """Coefficients' weights of d^k/dt^k sum_j c_j tau^j (padded to ``width``)."""
    row = np.zeros(width)
    for j in range(derivative, order + 1):
        factor = 1.0
        for m in range(derivative):
            factor *= j - m
        row[j] = factor * tau ** (j - derivative)
    return row


@functools.lru_cache(maxsize=256)
def _system(durations: tuple[float, ...], orders: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of the boundary-condition matrix and, per equation, which value it needs.

    The right-hand side is zero except for the pass-through rows, so the coefficients are
    ``inverse[:, value_rows_mask] @ values[value_rows]`` (cached: planners solve the same
    timing for x, z and α and for many candidate paths).
    """
    n_seg = len(orders)
    widths = [o + 1 for o in orders]
    offsets = np.concatenate([[0], np.cumsum(widths)])
    n = int(offsets[-1])
    rows, value_index = [], []

    def eq(terms, value_i):
        row = np.zeros(n)
        for segment, tau, derivative, sign in terms:
            row[offsets[segment]:offsets[segment + 1]] += sign * _row(
                orders[segment], tau, derivative, widths[segment])
        rows.append(row)
        value_index.append(value_i)
    last = n_seg - 1
    for derivative in (1, 2):                      # (d), (e) at both ends
        eq([(0, 0.0, derivative, 1.0)], -1)
        eq([(last, durations[last], derivative, 1.0)], -1)
    for i in range(n_seg):                         # (a) through the control points
        eq([(i, 0.0, 0, 1.0)], i)
        eq([(i, durations[i], 0, 1.0)], i + 1)
    for i in range(n_seg - 1):                     # (b), (c) at the interior points
        for derivative in (1, 2):
            eq([(i, durations[i], derivative, 1.0), (i + 1, 0.0, derivative, -1.0)], -1)
    inverse = np.linalg.inv(np.array(rows))
    value_index = np.array(value_index)
    used = value_index >= 0
    return inverse[:, used], value_index[used]


def solve_piecewise(times, values, orders) -> PiecewisePolynomial:
    """Piecewise polynomial through ``values`` at ``times`` with segment ``orders``.

    Conditions: every segment passes through its two end values; first and second
    derivatives are continuous at the interior points; velocity and acceleration are zero at
    both ends. The system is square when sum(order + 1) = 2 * segments + 2 * interior + 4,
    which holds for (4, 3, 4) (eq. 2) and (4, 4) (the waist's two quartics through a middle
    point).

    Raises:
        ValueError: times not strictly increasing, values not finite, or a non-square system.
    """
    t = np.asarray(times, float)
    f = np.asarray(values, float)
    orders = tuple(int(o) for o in orders)
    n_seg = len(orders)
    if t.shape != (n_seg + 1,) or f.shape != (n_seg + 1,):
        raise ValueError(f'need {n_seg + 1} times and values for {n_seg} segments')
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(f))):
        raise ValueError('times and values must be finite')
    if np.any(np.diff(t) <= 0):
        raise ValueError(f'times must increase strictly, got {t.tolist()}')
    widths = [o + 1 for o in orders]
    offsets = np.concatenate([[0], np.cumsum(widths)])
    n = int(offsets[-1])
    if n != 2 * n_seg + 2 * (n_seg - 1) + 4:
        raise ValueError(f'orders {orders} do not give a square system')
    durations = np.diff(t)
    matrix, value_rows = _system(tuple(float(d) for d in durations), orders)
    coeffs = matrix @ f[value_rows]
    return PiecewisePolynomial(tuple(float(v) for v in t),
                               tuple(coeffs[offsets[i]:offsets[i + 1]].copy()
                                     for i in range(n_seg)))


def solve_434(times, values) -> PiecewisePolynomial:
    """Coefficients of the 4-3-4 path of eq. (2) through ``values`` (f1..f4) at ``times``.

    Raises:
        ValueError: times not strictly increasing or values not finite.
    """
    if np.shape(times) != (4,) or np.shape(values) != (4,):
        raise ValueError('need four times and four values')
    return solve_piecewise(times, values, (4, 3, 4))
