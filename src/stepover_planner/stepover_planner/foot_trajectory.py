"""The 4th–3rd–4th order path of the paper's eq. (2), solved exactly.

Each component F (x, z or the sole angle α) passes through four control points f1..f4 at
times t1 < t2 < t3 < t4:

    F1(t) quartic on [t1, t2],  F2(t) cubic on [t2, t3],  F3(t) quartic on [t3, t4]

with the boundary conditions of §III-B: (a) continuous at f2 and f3, (b) equal first and
(c) second derivatives there, (d) zero velocity and (e) zero acceleration at f1 and f4. That
is 14 linear equations for the 14 coefficients; :func:`solve_434` solves them as one system.
Times inside each segment are local (t − t_start) for conditioning.
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class Polynomial434:
    """Coefficients (lowest order first) of the three segments and their time intervals [s]."""

    times: tuple[float, float, float, float]
    segments: tuple[np.ndarray, np.ndarray, np.ndarray]

    def evaluate(self, t: float | np.ndarray, derivative: int = 0) -> np.ndarray:
        """Value (or derivative 1, 2) at ``t``, clamped to [t1, t4]."""
        t = np.clip(np.asarray(t, float), self.times[0], self.times[3])
        out = np.zeros_like(t)
        for i, coeffs in enumerate(self.segments):
            lo, hi = self.times[i], self.times[i + 1]
            mask = (t >= lo) & ((t < hi) if i < 2 else (t <= hi))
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


def solve_434(times, values) -> Polynomial434:
    """Coefficients of the 4-3-4 path through ``values`` (f1..f4) at ``times`` (t1..t4).

    Raises:
        ValueError: times not strictly increasing or values not finite.
    """
    t = np.asarray(times, float)
    f = np.asarray(values, float)
    if t.shape != (4,) or f.shape != (4,):
        raise ValueError('need four times and four values')
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(f))):
        raise ValueError('times and values must be finite')
    if np.any(np.diff(t) <= 0):
        raise ValueError(f'times must increase strictly, got {t.tolist()}')
    d1, d2, d3 = np.diff(t)
    # unknowns: a1..e1 (5), a2..d2 (4), a3..e3 (5)
    slices = (slice(0, 5), slice(5, 9), slice(9, 14))
    orders = (4, 3, 4)
    rows, rhs = [], []

    def eq(segment: int, tau: float, derivative: int, value: float,
           minus: tuple[int, float] | None = None) -> None:
        row = np.zeros(14)
        row[slices[segment]] = _row(orders[segment], tau, derivative, orders[segment] + 1)
        if minus is not None:
            seg2, tau2 = minus
            row[slices[seg2]] -= _row(orders[seg2], tau2, derivative, orders[seg2] + 1)
        rows.append(row)
        rhs.append(value)
    eq(0, 0.0, 0, f[0])          # F1(t1) = f1
    eq(0, 0.0, 1, 0.0)           # (d) F1'(t1) = 0
    eq(0, 0.0, 2, 0.0)           # (e) F1''(t1) = 0
    eq(0, d1, 0, f[1])           # (a) F1(t2) = f2
    eq(1, 0.0, 0, f[1])          # (a) F2(t2) = f2
    eq(0, d1, 1, 0.0, (1, 0.0))  # (b) F1'(t2) = F2'(t2)
    eq(0, d1, 2, 0.0, (1, 0.0))  # (c) F1''(t2) = F2''(t2)
    eq(1, d2, 0, f[2])           # (a) F2(t3) = f3
    eq(2, 0.0, 0, f[2])          # (a) F3(t3) = f3
    eq(1, d2, 1, 0.0, (2, 0.0))  # (b)
    eq(1, d2, 2, 0.0, (2, 0.0))  # (c)
    eq(2, d3, 0, f[3])           # F3(t4) = f4
    eq(2, d3, 1, 0.0)            # (d)
    eq(2, d3, 2, 0.0)            # (e)
    coeffs = np.linalg.solve(np.array(rows), np.array(rhs))
    return Polynomial434(tuple(float(v) for v in t),
                         tuple(coeffs[s].copy() for s in slices))
