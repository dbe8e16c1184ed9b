"""Constants every package shares, defined once."""

CONTROL_PERIOD_S = 0.005    # [s] control, state publishing and plan sample period (DESIGN §6)
GRAVITY = 9.81              # [m/s^2]
