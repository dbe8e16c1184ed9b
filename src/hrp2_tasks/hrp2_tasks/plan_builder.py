"""Small plan builders: holding still, weight shifts and foot lifts (tests, demos, planners).

Trajectories use the smoothstep s(τ) = 3τ² − 2τ³ (zero velocity at both ends).
"""

from __future__ import annotations

import numpy as np

from hrp2_description.world_constants import CONTROL_PERIOD_S
from hrp2_tasks.plan import SUPPORT_DOUBLE, SUPPORT_LEFT, SUPPORT_RIGHT, Plan


def smoothstep(tau: np.ndarray) -> np.ndarray:
    """3τ² − 2τ³ clipped to [0, 1]."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau * tau * (3.0 - 2.0 * tau)


def _pose(position, quat=(0.0, 0.0, 0.0, 1.0)) -> np.ndarray:
    return np.concatenate([np.asarray(position, float), np.asarray(quat, float)])


def weight_shift_and_lift(start_com, left_sole, right_sole, waist, stance: str = 'left',
                          lift: float = 0.05, shift_s: float = 2.0, lift_s: float = 1.0,
                          hold_s: float = 2.0, dt: float = CONTROL_PERIOD_S, task_id: str = 'lift',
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


def _interpolate_pose(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    import pinocchio as pin
    pa, pb = pin.XYZQUATToSE3(a), pin.XYZQUATToSE3(b)
    return pin.SE3ToXYZQUAT(pin.SE3.Interpolate(pa, pb, s))


def reach_and_squeeze(com, left_sole, right_sole, waist, left_hand, right_hand,
                      left_contact, right_contact, standoff: float = 0.03,
                      reach_s: float = 2.0, approach_s: float = 1.0, squeeze_s: float = 3.0,
                      force: float = 25.0, mass: float = 10.0, damping: float = 300.0,
                      dt: float = CONTROL_PERIOD_S, task_id: str = 'squeeze') -> Plan:
    """Hands from where they are to ``standoff`` outside the contact poses, onto them, then
    hold there with impedance control of the grip force (eq. 4) for ``squeeze_s``.

    Contact poses are gripper poses (7,) on the object's faces; the standoff is taken along
    each hand's outward normal (+y of the left gripper, -y of the right one).
    """
    import pinocchio as pin

    def off(pose, sign):
        p = pin.XYZQUATToSE3(pose)
        return pin.SE3ToXYZQUAT(pin.SE3(p.rotation, p.translation
                                        + p.rotation @ np.array([0.0, sign * standoff, 0.0])))
    pre_l, pre_r = off(left_contact, 1.0), off(right_contact, -1.0)
    rows = []
    for name, seconds, a_l, b_l, a_r, b_r, imp in (
            ('reach', reach_s, left_hand, pre_l, right_hand, pre_r, False),
            ('approach', approach_s, pre_l, left_contact, pre_r, right_contact, False),
            ('squeeze', squeeze_s, left_contact, left_contact, right_contact, right_contact,
             True)):
        n = int(round(seconds / dt))
        for i in range(n):
            s = float(smoothstep(np.array((i + 1) / n)))
            rows.append((name, _interpolate_pose(a_l, b_l, s), _interpolate_pose(a_r, b_r, s),
                         imp))
    n = len(rows) + 1
    lh = np.array([left_hand] + [r[1] for r in rows])
    rh = np.array([right_hand] + [r[2] for r in rows])
    imp = np.array([False] + [r[3] for r in rows])
    return Plan(task_id=task_id, dt=dt, com=np.tile(com, (n, 1)), waist=np.tile(waist, (n, 1)),
                left_foot=np.tile(left_sole, (n, 1)), right_foot=np.tile(right_sole, (n, 1)),
                support=np.zeros(n, int), left_hand=lh, right_hand=rh,
                hands_active=np.ones(n, bool), impedance_enabled=imp,
                impedance_force=np.full(n, force), impedance_mass=np.full(n, mass),
                impedance_damping=np.full(n, damping),
                phase=['reach'] + [r[0] for r in rows])


def grasp_poses(box_centre_x: float, box_width: float, height: float, box_centre_y: float = 0.0
                ) -> tuple[np.ndarray, np.ndarray]:
    """Reachable gripper poses (7,) on the two side faces of a box in front of the robot.

    Solved by least squares over the arm joints and the chest pitch from half-sitting: palm
    centre on the face at ``height``, palm normal along ±y (the gripper y axis parallel to
    world y), within the joint limits.
    """
    import pinocchio as pin
    from scipy.optimize import least_squares

    from hrp2_description.robot_model import frame_id, half_sitting_q, load_pinocchio_model
    model = load_pinocchio_model()
    data = model.createData()
    q0 = half_sitting_q(model)
    names = [f'{s}_{j}' for s in 'lr' for j in ('shoulder_pitch', 'shoulder_roll',
                                                 'shoulder_yaw', 'elbow', 'wrist_yaw',
                                                 'wrist_pitch')] + ['chest_pitch']
    idx = [model.idx_qs[model.getJointId(n)] for n in names]
    lo, hi = model.lowerPositionLimit[idx] + 0.05, model.upperPositionLimit[idx] - 0.05
    targets = {'l_gripper': np.array([box_centre_x, box_centre_y + box_width / 2, height]),
               'r_gripper': np.array([box_centre_x, box_centre_y - box_width / 2, height])}

    def residual(x):
        q = q0.copy()
        q[idx] = x
        pin.framesForwardKinematics(model, data, q)
        out = []
        for name, target in targets.items():
            pose = data.oMf[frame_id(model, name)]
            out += list(pose.translation - target)
            out += [0.3 * pose.rotation[0, 1], 0.3 * pose.rotation[2, 1]]
        out.append(0.05 * x[-1])  # prefer an upright chest
        return np.array(out)
    sol = least_squares(residual, np.clip(q0[idx], lo, hi), bounds=(lo, hi))
    q = q0.copy()
    q[idx] = sol.x
    pin.framesForwardKinematics(model, data, q)
    return tuple(pin.SE3ToXYZQUAT(data.oMf[frame_id(model, n)]) for n in targets)
