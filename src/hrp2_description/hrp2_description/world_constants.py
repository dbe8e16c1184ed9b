"""Constants every package shares, defined once."""

CONTROL_PERIOD_S = 0.005    # [s] control, state publishing and plan sample period (DESIGN §6)
GRAVITY = 9.81              # [m/s^2]
# History of the reliable state streams (sim, controller, a replay): 400 messages, 2 s of
# sim time. A reliable writer drops what a lagging reader (the recorder on a loaded
# machine) has not acknowledged once its history is full; at 100 the recorder lost 4
# commands of a step-over once (its bag then did not re-simulate) and a busy subscriber 7
# of 1526 republished /joint_states.
STATE_HISTORY_DEPTH = 400
