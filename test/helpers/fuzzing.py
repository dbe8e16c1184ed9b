"""Shared hypothesis settings and strategies of the fuzzing tests (issue #12 item 2).

Hypothesis runs derandomized: its seed comes from the test's code (and, as seen here, from
where the checkout lies), so a failure reproduces in the same checkout. Counts that a test
needs (an accepted request among the random ones) come from explicit ``@example``s, not from
the draw.
"""

import math

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

EXAMPLES = 200
FUZZ = settings(max_examples=EXAMPLES, deadline=None, database=None, derandomize=True,
                suppress_health_check=list(HealthCheck))
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, width=64)
# a value no range accepts: not finite, or negative
BAD_FLOAT = st.one_of(st.sampled_from([math.nan, math.inf, -math.inf]),
                      st.floats(max_value=-1e-9, allow_infinity=True))
# frames: mostly the valid ones, so that most requests get past the frame check
FRAMES = st.one_of(st.sampled_from(['world', '']), st.sampled_from(['world', '']),
                   st.sampled_from(['map', 'base_link', 'odom', 'World', 'w\u00f6rld']))


@st.composite
def quaternions(draw):
    """Orientations (x, y, z, w): level unit ones (a turn about z), tilted unit ones, and
    anything at all (zero, NaN, not of unit length)."""
    kind = draw(st.integers(0, 2))
    if kind == 0:
        yaw = draw(st.floats(-math.pi, math.pi))
        return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))
    if kind == 1:
        v = draw(st.tuples(*[st.floats(-1.0, 1.0)] * 4).filter(
            lambda q: sum(c * c for c in q) > 1e-3))
        n = math.sqrt(sum(c * c for c in v))
        return tuple(c / n for c in v)
    return draw(st.tuples(ANY_FLOAT, ANY_FLOAT, ANY_FLOAT, ANY_FLOAT))


def internal_error(message: str) -> bool:
    """Whether an answer is ``service_guard``'s: an exception inside the callback, i.e. an
    input that no check of the node's own caught (the fuzzing's finding)."""
    return 'could not handle the request' in message
