"""Hand impedance along the grasp normal, paper eq. (4): m ẍ_H + c ẋ_H = f_xd − f_x.

x_H [m] is the offset of the hand along its inward grasp normal that is added to the
position command of the manipulation; f_x [N] is the measured pressing force, the mean of
the last ``window`` samples (paper: 20 samples every 5 ms). An optional spring
(``stiffness`` k: m ẍ_H + c ẋ_H + k x_H = f_xd − f_x) pulls x_H back to the plan; the paper's
law has none (k = 0).
"""

from __future__ import annotations

import collections
import dataclasses

import numpy as np

from hrp2_description.world_constants import CONTROL_PERIOD_S

PAPER_MASS = 10.0        # m [kg]
PAPER_DAMPING = 300.0    # c [N*s/m]
PAPER_FORCE = 25.0       # f_xd [N]
PAPER_WINDOW = 20        # samples averaged


class ForceWindow:
    """The mean of the last ``window`` samples of an array (both hands' forces, 2 x 3),
    the same bits as ``np.mean`` of the stacked samples (one sum over the window, oldest
    first, then one division) without stacking them each tick.
    """

    def __init__(self, window: int = PAPER_WINDOW, shape: tuple[int, ...] = (2, 3)) -> None:
        self._samples = np.zeros((window, *shape))
        self._count = 0

    def mean_with(self, sample: np.ndarray) -> np.ndarray:
        """Add ``sample`` (dropping the oldest of a full window) and return the mean."""
        samples = self._samples
        samples[:-1] = samples[1:]
        samples[-1] = sample
        self._count = min(self._count + 1, len(samples))
        return np.add.reduce(samples[-self._count:], axis=0) / self._count


@dataclasses.dataclass
class HandImpedance:
    """One hand's impedance state (semi-implicit Euler at ``dt``)."""

    mass: float = PAPER_MASS
    damping: float = PAPER_DAMPING
    desired_force: float = PAPER_FORCE
    dt: float = CONTROL_PERIOD_S
    window: int = PAPER_WINDOW
    max_offset: float = 0.08   # [m] the hand never moves further than this from the plan
    stiffness: float = 0.0     # k [N/m], 0 in the paper's eq. (4)

    def __post_init__(self) -> None:
        self.offset = 0.0      # x_H [m]
        self.velocity = 0.0    # ẋ_H [m/s]
        self._samples: collections.deque[float] = collections.deque(maxlen=self.window)

    def reset(self) -> None:
        """Back to the planned hand position, forget the force history."""
        self.offset = self.velocity = 0.0
        self._samples.clear()

    @property
    def filtered_force(self) -> float:
        """Mean of the last samples [N] (0 before the first)."""
        return sum(self._samples) / len(self._samples) if self._samples else 0.0

    def limit_to(self, achieved: float, slack: float = 0.005) -> None:
        """Anti-windup: x_H may lead the hand's achieved offset by at most ``slack`` [m]."""
        if self.offset > achieved + slack:
            self.offset = achieved + slack
            self.velocity = min(self.velocity, 0.0)
        elif self.offset < achieved - slack:
            self.offset = achieved - slack
            self.velocity = max(self.velocity, 0.0)

    def update(self, measured_force: float) -> float:
        """Add a force sample [N], integrate eq. (4) one step, return x_H [m]."""
        self._samples.append(measured_force)
        accel = (self.desired_force - self.filtered_force - self.damping * self.velocity
                 - self.stiffness * self.offset) / self.mass
        self.velocity += accel * self.dt
        self.offset += self.velocity * self.dt
        if abs(self.offset) > self.max_offset:
            self.offset = max(-self.max_offset, min(self.max_offset, self.offset))
            self.velocity = 0.0
        return self.offset
