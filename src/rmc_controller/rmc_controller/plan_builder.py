"""Small plan builders: holding still, weight shifts and foot lifts (tests, demos, planners).

Trajectories use the smoothstep s(τ) = 3τ² − 2τ³ (zero velocity at both ends).
"""

from __future__ import annotations

import numpy as np

from rmc_controller.plan import SUPPORT_DOUBLE, SUPPORT_LEFT, SUPPORT_RIGHT, Plan


def smoothstep(tau: np.ndarray) -> np.ndarray:
    """3τ² − 2τ³ clipped to [0, 1]."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau * tau * (3.0 - 2.0 * tau)


def _pose(position, quat=(0.0, 0.0, 0.0, 1.0)) -> np.ndarray:
    return np.concatenate([np.asarray(position, float), np.asarray(quat, float)])


def weight_shift_and_lift(start_com, left_sole, right_sole, waist, stance: str = 'left',
                          lift: float = 0.05, shift_s: float = 2.0, lift_s: float = 1.0,
                          hold_s: float = 2.0, dt: float = 0.005, task_id: str = 'lift',
                          com_offset=(0.015, 0.0)) -> Plan:
    """CoM over one foot, lift the other ``lift`` metres, hold, put it down, CoM back.

    Args:
        start_com: current CoM reference (3,) [m].
        left_sole, right_sole, waist: current poses (7,) position + quaternion xyzw.
        stance: 'left' or 'right' (the foot that carries the weight).
        com_offset: CoM target relative to the stance sole frame (x, y) [m] (the sole
            centre is 15 mm ahead of the ankle).
    """
    stance_pose = left_sole if stance == 'left' else right_sole
    sign = 1.0 if stance == 'left' else -1.0
    over = np.array([stance_pose[0] + com_offset[0],
                     stance_pose[1] + sign * com_offset[1] + sign * 0.0095, start_com[2]])
    segments = [('shift', shift_s), ('lift', lift_s), ('hold', hold_s), ('lower', lift_s),
                ('return', shift_s)]
    com, lf, rf, support, phase = [], [], [], [], []
    for name, seconds in segments:
        n = int(round(seconds / dt))
        for i in range(n):
            s = float(smoothstep(np.array((i + 1) / n)))
            c = {'shift': start_com + s * (over - start_com), 'return': over + s * (
                start_com - over)}.get(name, over)
            h = {'lift': s * lift, 'hold': lift, 'lower': (1 - s) * lift}.get(name, 0.0)
            moving = right_sole if stance == 'left' else left_sole
            swing = moving.copy()
            swing[2] += h
            lf.append(left_sole if stance == 'left' else swing)
            rf.append(swing if stance == 'left' else right_sole)
            com.append(c)
            single = name in ('lift', 'hold', 'lower')
            support.append((SUPPORT_LEFT if stance == 'left' else SUPPORT_RIGHT) if single
                           else SUPPORT_DOUBLE)
            phase.append(name)
    n = len(com)
    com = [np.asarray(start_com, float)] + com
    lf, rf = [left_sole] + lf, [right_sole] + rf
    support, phase = [SUPPORT_DOUBLE] + support, ['shift'] + phase
    return Plan(task_id=task_id, dt=dt, com=np.array(com), waist=np.tile(waist, (n + 1, 1)),
                left_foot=np.array(lf), right_foot=np.array(rf), support=np.array(support),
                phase=phase)
