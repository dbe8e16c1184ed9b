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


class GraspIK:
    """Arm joints and chest pitch that put both palms on the side faces of a box in front of
    the robot (see :func:`grasp_poses`): the residual and its analytic Jacobian.

    The residual (23,): each palm centre minus its target [m], 0.3 x the world x and z
    components of each gripper's y axis (the palm normal along world y), 0.05 x the chest
    pitch (an upright chest preferred) and 0.003 x each arm joint's angle from half-sitting.
    That last term makes the optimum unique: without it the shoulder and wrist yaws of a
    nearly straight arm turn the palm about almost the same axis, and the solver crept along
    that flat valley to its evaluation limit (1300 evaluations, 0.6 s, with this analytic
    Jacobian; 1.2 s with finite differences) and ended with both yaws at 85 deg. With it:
    20-50 evaluations, 0.01-0.03 s, and the palm poses turn by 0.3 deg (a centred box) and
    lie 0.2 mm farther from their targets; the plan puts the palm centres on the faces
    anyway and keeps only the orientations. Variables: :attr:`JOINTS`, from half-sitting.
    """

    JOINTS = tuple(f'{s}_{j}' for s in 'lr' for j in (
        'shoulder_pitch', 'shoulder_roll', 'shoulder_yaw', 'elbow', 'wrist_yaw',
        'wrist_pitch')) + ('chest_pitch',)
    NORMAL_WEIGHT = 0.3
    CHEST_WEIGHT = 0.05
    ARM_WEIGHT = 0.003

    def __init__(self, box_centre_x: float, box_width: float, height: float,
                 box_centre_y: float = 0.0) -> None:
        from hrp2_description.robot_model import frame_id, half_sitting_q, load_pinocchio_model
        self.model = load_pinocchio_model()
        self.data = self.model.createData()
        self.q0 = half_sitting_q(self.model)
        joints = [self.model.getJointId(n) for n in self.JOINTS]
        self.idx = [self.model.idx_qs[j] for j in joints]
        self.vdx = [self.model.idx_vs[j] for j in joints]
        self.lower = self.model.lowerPositionLimit[self.idx] + 0.05
        self.upper = self.model.upperPositionLimit[self.idx] - 0.05
        self.targets = {
            frame_id(self.model, 'l_gripper'): np.array(
                [box_centre_x, box_centre_y + box_width / 2, height]),
            frame_id(self.model, 'r_gripper'): np.array(
                [box_centre_x, box_centre_y - box_width / 2, height])}

    def configuration(self, x: np.ndarray) -> np.ndarray:
        """The whole configuration: half-sitting with the variables ``x``."""
        q = self.q0.copy()
        q[self.idx] = x
        return q

    def residual(self, x: np.ndarray) -> np.ndarray:
        """The residual (23,) at the variables ``x`` (see the class docstring)."""
        import pinocchio as pin
        pin.framesForwardKinematics(self.model, self.data, self.configuration(x))
        out = []
        for fid, target in self.targets.items():
            pose = self.data.oMf[fid]
            out += list(pose.translation - target)
            out += [self.NORMAL_WEIGHT * pose.rotation[0, 1],
                    self.NORMAL_WEIGHT * pose.rotation[2, 1]]
        out.append(self.CHEST_WEIGHT * x[-1])
        out += list(self.ARM_WEIGHT * (x[:-1] - self.q0[self.idx[:-1]]))
        return np.array(out)

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """d residual / d x (23, 13): the frames' Jacobians (world-aligned); a rotation
        about w_k turns the gripper's y axis by w_k x y."""
        import pinocchio as pin
        pin.computeJointJacobians(self.model, self.data, self.configuration(x))
        pin.updateFramePlacements(self.model, self.data)
        rows = []
        for fid in self.targets:
            jac = pin.getFrameJacobian(self.model, self.data, fid,
                                       pin.LOCAL_WORLD_ALIGNED)[:, self.vdx]
            y_axis = self.data.oMf[fid].rotation[:, 1]
            rows.append(jac[:3])
            rows.append(self.NORMAL_WEIGHT * np.cross(jac[3:].T, y_axis).T[[0, 2]])
        chest = np.zeros((1, len(self.idx)))
        chest[0, -1] = self.CHEST_WEIGHT
        arms = self.ARM_WEIGHT * np.eye(len(self.idx))[:-1]
        return np.vstack(rows + [chest, arms])

    def solve(self) -> np.ndarray:
        """The variables at the least-squares optimum within the joint limits."""
        from scipy.optimize import least_squares
        start = np.clip(self.q0[self.idx], self.lower, self.upper)
        return least_squares(self.residual, start, jac=self.jacobian,
                             bounds=(self.lower, self.upper)).x


def grasp_poses(box_centre_x: float, box_width: float, height: float, box_centre_y: float = 0.0
                ) -> tuple[np.ndarray, np.ndarray]:
    """Reachable gripper poses (7,) on the two side faces of a box in front of the robot.

    Solved by least squares over the arm joints and the chest pitch from half-sitting
    (:class:`GraspIK`): palm centre on the face at ``height``, palm normal along ±y (the
    gripper y axis parallel to world y), within the joint limits.
    """
    import pinocchio as pin
    ik = GraspIK(box_centre_x, box_width, height, box_centre_y)
    pin.framesForwardKinematics(ik.model, ik.data, ik.configuration(ik.solve()))
    return tuple(pin.SE3ToXYZQUAT(ik.data.oMf[fid]) for fid in ik.targets)
