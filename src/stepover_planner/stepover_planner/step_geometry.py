"""Step length, robot-to-obstacle distance and phase-1 waist of the paper (§III-B).

Eq. (1) is written here without the trailing Δ of the text (an extraction artefact, DESIGN §7).
"""

from __future__ import annotations

import math


def step_length(s_vo1: float, s_vo2: float) -> float:
    """s_l = (s_vo1 + s_vo2) / 2 [m]: the mean of the two virtual obstacles' step lengths."""
    return 0.5 * (s_vo1 + s_vo2)


def obstacle_distance(d1: float, d2: float, s_l: float, w: float, h: float,
                      h_max: float) -> float:
    """x_o of eq. (1): rear ankle to the obstacle's near face [m].

    x_o = d1 + (s_l − w − d1 − d2)(1 + h/h_max)/2: the free space of the step, s_l − w − d1 − d2,
    is split so that a higher obstacle (h → h_max) puts the rear foot further back from it.

    Raises:
        ValueError: non-finite input, h_max <= 0, or a step too short for foot and obstacle.
    """
    values = (d1, d2, s_l, w, h, h_max)
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f'non-finite input {values}')
    if h_max <= 0.0:
        raise ValueError(f'h_max = {h_max}; it must be > 0')
    free = s_l - w - d1 - d2
    if free < 0.0:
        raise ValueError(f'step length {s_l:.3f} m is shorter than obstacle {w:.3f} m plus the '
                         f'foot {d1 + d2:.3f} m')
    return d1 + free * (1.0 + h / h_max) / 2.0


def phase1_waist(x_vo1: float, x_vo2: float, z_vo1: float, z_vo2: float) -> tuple[float, float]:
    """Eq. (3): the waist x displacement and height in phase 1, means of VO1 and VO2 [m]."""
    return 0.5 * (x_vo1 + x_vo2), 0.5 * (z_vo1 + z_vo2)
