"""Maths of the controller: Jacobians and the momentum matrix against finite differences,
the polynomial-free pieces (impedance, balancing point, polygons), plan validation."""

import copy

import numpy as np
import pinocchio as pin
import pytest

from hrp2_tasks.balance import (
    com_for_balancing_point, convex_hull, polygon_centre, polygon_margin,
    static_balancing_point)
from rmc_controller.impedance import HandImpedance
from hrp2_tasks.plan import PlanError, plan_from_msg, plan_to_msg
from hrp2_tasks.plan_builder import weight_shift_and_lift
from rmc_controller.wbc import CONTACT_FRAMES, PersistentQp, Targets, WholeBodyController

EPS = 1e-6


@pytest.fixture(scope='module')
def wbc():
    return WholeBodyController()


def _random_q(model, rng):
    q = pin.randomConfiguration(model)
    q[:3] = rng.normal(size=3) * 0.1
    return q


def test_frame_jacobians_match_finite_differences(wbc):
    rng = np.random.default_rng(0)
    model = wbc.model
    for _ in range(5):
        q = _random_q(model, rng)
        wbc.q = q
        wbc.update_kinematics()
        for name in CONTACT_FRAMES + ('base_link',):
            J = wbc.frame_jacobian(name)
            pose0 = wbc.frame_pose(name)
            J_fd = np.zeros_like(J)
            for i in range(model.nv):
                dv = np.zeros(model.nv)
                dv[i] = EPS
                wbc.q = pin.integrate(model, q, dv)
                wbc.update_kinematics()
                pose1 = wbc.frame_pose(name)
                J_fd[:3, i] = (pose1.translation - pose0.translation) / EPS
                J_fd[3:, i] = pose0.rotation @ pin.log3(pose0.rotation.T @ pose1.rotation) / EPS
            wbc.q = q
            wbc.update_kinematics()
            assert np.allclose(J, J_fd, atol=1e-4), name


def test_momentum_matrix_matches_finite_differences(wbc):
    """Linear momentum = m d(CoM)/dt: rows of Ag against the CoM finite difference; angular
    rows against the sum of link momenta about the CoM."""
    rng = np.random.default_rng(1)
    model = wbc.model
    data = model.createData()
    for _ in range(5):
        q = _random_q(model, rng)
        v = rng.normal(size=model.nv)
        wbc.q = q
        wbc.update_kinematics()
        Ag = wbc.data.Ag.copy()
        c0 = pin.centerOfMass(model, data, q)
        c1 = pin.centerOfMass(model, data, pin.integrate(model, q, v * EPS))
        assert np.allclose(Ag[:3] @ v, wbc.mass * (c1 - c0) / EPS, atol=1e-3)
        pin.forwardKinematics(model, data, q, v)
        com = pin.centerOfMass(model, data, q)
        h = np.zeros(3)
        for j in range(1, model.njoints):
            inertia = model.inertias[j]
            oMi = data.oMi[j]
            vel = data.v[j]  # local frame
            momentum_local = inertia * vel
            world = oMi.act(momentum_local)  # force-like transform to world
            h += world.angular - np.cross(com, world.linear)
        assert np.allclose(Ag[3:] @ v, h, atol=1e-6)


def test_qp_holds_feet_and_moves_the_com(wbc):
    w = WholeBodyController()
    w.update_kinematics()
    feet = {n: w.frame_pose(n) for n in ('l_sole', 'r_sole')}
    target = w.com + np.array([0.0, 0.03, 0.0])
    for _ in range(400):
        result = w.step(Targets(com=target, com_velocity=np.zeros(3), frames=dict(feet),
                                constrained=('l_sole', 'r_sole'), tracked=()))
        assert result.ok
    w.update_kinematics()
    assert np.allclose(w.com, target, atol=1e-3)
    for name, pose in feet.items():
        assert np.allclose(w.frame_pose(name).translation, pose.translation, atol=1e-5)
    q = w.joint_positions()
    assert np.all(q >= w.q_lower - 1e-6) and np.all(q <= w.q_upper + 1e-6)


def test_the_persistent_qp_makes_the_wrappers_calls_and_solves_like_it():
    """PersistentQp skips osqp.OSQP's bookkeeping, not its work: on a sequence of QPs of one
    pattern (dense P, dense and identity rows in A, infinite and finite bounds, updated
    between warm-started solves) its iterates are the public interface's, bit for bit, and
    the solutions are the optimum (equality rows met)."""
    import osqp
    from scipy import sparse
    rng = np.random.default_rng(7)
    n, m_eq = 8, 3
    P = sparse.triu(np.ones((n, n)), format='csc')
    A = sparse.csc_matrix(np.vstack((np.ones((m_eq, n)), np.eye(n))))
    settings = dict(verbose=False, warm_starting=True, polishing=False, eps_abs=1e-9,
                    eps_rel=1e-9, max_iter=20000, check_termination=5, scaling=0)
    ours = PersistentQp(P, A, **settings)
    public = osqp.OSQP()
    public.setup(P=P, q=np.zeros(n), A=A, l=np.full(m_eq + n, -np.inf),
                 u=np.full(m_eq + n, np.inf), **settings)
    rows, cols = np.triu_indices(n)
    order = np.lexsort((rows, cols))
    for k in range(20):
        M = rng.normal(size=(n, n))
        H = M.T @ M + 0.1 * np.eye(n)
        J = rng.normal(size=(m_eq, n))
        bound = np.inf if k % 2 else 0.3        # odd: joint rows free, even: bounded
        data = dict(Px=H[rows[order], cols[order]], q=rng.normal(size=n),
                    Ax=np.vstack((J, np.eye(n)))[A.indices,
                                                 np.repeat(np.arange(n), np.diff(A.indptr))],
                    l=np.concatenate((np.zeros(m_eq), np.full(n, -bound))),
                    u=np.concatenate((np.zeros(m_eq), np.full(n, bound))))
        ours.update(**data)
        public.update(**data)
        status, iterations, x = ours.solve()
        reference = public.solve(raise_error=False)
        assert status == reference.info.status == 'solved'
        assert iterations == reference.info.iter
        assert np.array_equal(x, reference.x)
        assert np.allclose(J @ x, 0.0, atol=1e-6)
        assert np.all(np.abs(x) <= bound + 1e-6)


def test_impedance_converges_to_the_desired_force():
    """Against a spring of 2000 N/m, eq. (4) with the paper's m, c, f_xd settles at 25 N."""
    imp = HandImpedance()
    stiffness = 2000.0
    force = 0.0
    for _ in range(2000):
        x = imp.update(force)
        force = max(0.0, stiffness * x)
    assert force == pytest.approx(25.0, abs=0.5)
    assert imp.filtered_force == pytest.approx(25.0, abs=0.5)


def test_impedance_with_a_spring_yields_in_proportion():
    """The sideways mode (f_xd = 0, k = 2000 N/m): a steady 10 N difference holds the palms
    10 / 2000 = 5 mm off the plan instead of integrating it into a drift; a short push of
    0.2 s moves them less than the steady offset and they come back once it ends."""
    imp = HandImpedance(desired_force=0.0, stiffness=2000.0)
    for _ in range(40):
        short = imp.update(10.0)
    assert -0.005 < short < -0.001
    for _ in range(600):
        imp.update(0.0)
    assert abs(imp.offset) < 1e-4
    for _ in range(600):
        steady = imp.update(10.0)
    assert steady == pytest.approx(-0.005, abs=1e-4)


def test_static_balancing_point_and_its_inverse():
    com = np.array([0.02, 0.01, 0.8])
    points = np.array([[0.36, 0.175, 0.62], [0.36, -0.175, 0.62]])
    forces = np.array([[-5.0, 25.0, 3.0], [-5.0, -25.0, 3.0]])
    s = static_balancing_point(58.0, com, points, forces)
    weight = 58.0 * 9.81
    expected_x = (weight * 0.02 + 2 * (0.62 * -5.0 - 0.36 * 3.0)) / (weight - 6.0)
    assert s[0] == pytest.approx(expected_x)
    assert np.allclose(static_balancing_point(58.0, com, np.zeros((0, 3)), np.zeros((0, 3))),
                       com[:2])
    c = com_for_balancing_point(58.0, [0.0, 0.0], points, forces)
    assert np.allclose(static_balancing_point(58.0, [*c, 0.8], points, forces), 0.0, atol=1e-12)


def test_polygon_helpers():
    square = convex_hull(np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]]))
    assert len(square) == 4
    assert polygon_margin([0.5, 0.5], square) == pytest.approx(0.5)
    assert polygon_margin([1.5, 0.5], square) == pytest.approx(-0.5)
    assert polygon_margin([2.0, 2.0], square) == pytest.approx(-np.sqrt(2))
    assert np.allclose(polygon_centre(square), [0.5, 0.5])


def test_plan_round_trip_and_validation():
    pose = np.array([0, 0, 0, 0, 0, 0, 1.0])
    plan = weight_shift_and_lift(np.array([0.02, 0.0, 0.8]), pose, pose, pose)
    back = plan_from_msg(plan_to_msg(plan))
    assert np.allclose(back.com, plan.com) and np.array_equal(back.support, plan.support)
    msg = plan_to_msg(plan)
    msg.dt = 0.0
    with pytest.raises(PlanError, match='dt'):
        plan_from_msg(msg)
    msg = plan_to_msg(plan)
    msg.waist = msg.waist[:5 * 7]
    with pytest.raises(PlanError, match='waist has 5 samples'):
        plan_from_msg(msg)
    msg = plan_to_msg(plan)
    msg.waist = msg.waist[:-2]                     # not a whole number of poses
    with pytest.raises(PlanError, match='waist has .* values; it must hold 7 per sample'):
        plan_from_msg(msg)
    msg = plan_to_msg(plan)
    msg.left_foot[3 * 7 + 6] = 2.0                 # sample 3's quaternion w
    with pytest.raises(PlanError, match='unit length'):
        plan_from_msg(msg)
    # hand and impedance arrays come together or not at all
    n = plan.n
    plan.left_hand, plan.right_hand = np.tile(pose, (n, 1)), np.tile(pose, (n, 1))
    plan.hands_active = np.ones(n, bool)
    plan_from_msg(plan_to_msg(plan))
    for field, words in (('hands_active', 'hands_active empty'),
                         ('right_hand', 'right_hand empty')):
        msg = plan_to_msg(plan)
        setattr(msg, field, [])
        with pytest.raises(PlanError, match=words):
            plan_from_msg(msg)
    plan.impedance_enabled = np.ones(n, bool)
    plan.impedance_force, plan.impedance_mass = np.full(n, 25.0), np.full(n, 10.0)
    plan.impedance_damping = np.full(n, 300.0)
    plan_from_msg(plan_to_msg(plan))
    msg = plan_to_msg(plan)
    msg.impedance_mass = []
    with pytest.raises(PlanError, match='impedance_mass empty'):
        plan_from_msg(msg)
    msg = plan_to_msg(plan)
    msg.left_hand, msg.right_hand, msg.hands_active = [], [], []
    with pytest.raises(PlanError, match='impedance needs hand references'):
        plan_from_msg(msg)


def test_a_plan_posture_round_trips_and_bad_ones_are_refused():
    """posture_joints and posture travel with the plan; unknown or leg joints, a wrong length,
    NaN, angles past the URDF limits and jumps are refused naming what is wrong."""
    pose = np.array([0, 0, 0, 0, 0, 0, 1.0])
    plan = weight_shift_and_lift(np.array([0.02, 0.0, 0.8]), pose, pose, pose)
    n = plan.n
    plan.posture_joints = ('chest_pitch', 'l_shoulder_pitch')
    plan.posture = np.column_stack([np.linspace(0.0, 0.3, n), np.linspace(0.26, -0.5, n)])
    back = plan_from_msg(plan_to_msg(plan))
    assert back.posture_joints == plan.posture_joints
    assert np.array_equal(back.posture, plan.posture)
    cases = (
        ({'posture_joints': ('l_knee', 'chest_pitch')}, r"\['l_knee'\] are not upper-body"),
        ({'posture_joints': ('chest_pitch', 'chest_pitch')}, 'names a joint twice'),
        ({'posture': plan.posture[:-1]}, f'it must hold 2 per sample for {n} samples'),
        ({'posture': np.where(np.arange(n)[:, None] == 7, np.nan, plan.posture)}, 'NaN'),
        ({'posture': plan.posture + [[1.0, 0.0]]}, r'chest_pitch is 1\.\d+ rad at sample \d+; '
                                                    r'its limits are -0\.087\.\.1\.047'),
        ({'posture': np.where(np.arange(n)[:, None] >= 50, [0.0, 0.8], [0.0, 0.0])},
         r'l_shoulder_pitch moves 160\.0 rad/s between samples 49 and 50'))
    for change, words in cases:
        bad = copy.deepcopy(plan)
        for field, value in change.items():
            setattr(bad, field, value)
        with pytest.raises(PlanError, match=words):
            bad.validate()
    msg = plan_to_msg(plan)
    msg.posture = msg.posture[:-1]
    with pytest.raises(PlanError, match='it must hold 2 per sample'):
        plan_from_msg(msg)
    msg = plan_to_msg(plan)
    msg.posture_joints = []
    with pytest.raises(PlanError, match='but no posture_joints'):
        plan_from_msg(msg)


def test_the_controller_follows_the_plan_posture():
    """A plan that raises both arms forward and pitches the chest: the reference joints
    follow it within 0.02 rad all along (its rate is fed forward: without, the shoulders lag
    0.19 rad mid-ramp) while the CoM stays on its reference (2 mm)."""
    from rmc_controller.controller import ControllerCore
    from hrp2_description.joint_names import JOINT_NAMES
    core = ControllerCore()
    core.wbc.update_kinematics()
    pose = {k: pin.SE3ToXYZQUAT(core.wbc.frame_pose(k)) for k in ('l_sole', 'r_sole',
                                                                   'base_link')}
    plan = weight_shift_and_lift(core.wbc.com, pose['l_sole'], pose['r_sole'],
                                 pose['base_link'], shift_s=0.5, lift_s=0.5, hold_s=0.5)
    n = plan.n
    plan.support[:] = 0
    plan.left_foot[:], plan.right_foot[:] = plan.left_foot[0], plan.right_foot[0]
    plan.com[:] = plan.com[0]
    ramp = np.clip(np.arange(n) / (0.6 * n), 0.0, 1.0)
    goal = {'chest_pitch': 0.3, 'l_shoulder_pitch': -0.9, 'r_shoulder_pitch': -0.9}
    rest = core.posture
    plan.posture_joints = tuple(goal)
    plan.posture = np.column_stack([rest[JOINT_NAMES.index(j)] + ramp * (v - rest[
        JOINT_NAMES.index(j)]) for j, v in goal.items()])
    core.start_plan(plan, 0.0)
    index = [JOINT_NAMES.index(j) for j in goal]
    worst = 0.0
    for k in range(n):
        out = core.tick(k * plan.dt, core.wbc.q.copy(), {})
        assert out.qp.ok
        worst = max(worst, float(np.abs(core.wbc.joint_positions()[index]
                                        - plan.posture[min(k + 1, n - 1)]).max()))
    assert worst < 0.02, worst
    joints = core.wbc.joint_positions()
    for j, v in goal.items():
        assert abs(joints[JOINT_NAMES.index(j)] - v) < 0.02, j
    assert np.linalg.norm(core.wbc.com[:2] - plan.com[-1, :2]) < 0.002


def test_plans_that_jump_are_refused_naming_the_sample():
    """A reference that moves faster than the robot can follow between two samples (a jump)
    is refused; the same motion spread over time is accepted."""
    poses = {n: np.array([0.0, 0.1 * s, 0.1, 0, 0, 0, 1.0]) for n, s in (('l', 1), ('r', -1))}
    plan = weight_shift_and_lift(np.array([0.0, 0.0, 0.75]), poses['l'], poses['r'],
                                 np.array([0.0, 0.0, 0.65, 0, 0, 0, 1.0]))
    plan.validate()
    jumped = copy.deepcopy(plan)
    jumped.com[100:, 0] += 0.03                      # 30 mm in 5 ms = 6 m/s
    with pytest.raises(PlanError, match=r'com moves 6\.0\d m/s between samples 99 and 100'):
        jumped.validate()
    jumped = copy.deepcopy(plan)
    jumped.right_foot[200:, 2] += 0.01               # 10 mm in 5 ms = 2 m/s
    with pytest.raises(PlanError,
                       match=r'right_foot moves 2\.0\d m/s between samples 199 and 200'):
        jumped.validate()
    jumped = copy.deepcopy(plan)
    half = np.sin(0.05)                              # a 0.1 rad turn in one sample: 20 rad/s
    jumped.left_foot[300:, 3:] = [0.0, 0.0, half, np.cos(0.05)]
    with pytest.raises(PlanError,
                       match=r'left_foot turns 20\.0 rad/s between samples 299 and 300'):
        jumped.validate()
    ramp = copy.deepcopy(plan)                       # the same 30 mm over 0.5 s: 0.06 m/s
    ramp.com[:, 0] += 0.03 * np.clip((np.arange(plan.n) - 100) / 100.0, 0.0, 1.0)
    ramp.validate()


def _core_running_a_lift(**timing):
    """A ControllerCore that has just started a weight shift and foot lift, and the plan
    (``timing``: the segment durations of :func:`weight_shift_and_lift`)."""
    from rmc_controller.controller import ControllerCore
    core = ControllerCore()
    core.wbc.update_kinematics()
    pose = {n: pin.SE3ToXYZQUAT(core.wbc.frame_pose(n)) for n in ('l_sole', 'r_sole',
                                                                   'base_link')}
    plan = weight_shift_and_lift(core.wbc.com, pose['l_sole'], pose['r_sole'],
                                 pose['base_link'], **timing)
    core.start_plan(plan, 0.0)
    return core, plan


def test_controller_aborts_when_the_com_leaves_the_support_polygon():
    from hrp2_description.robot_model import half_sitting_joint_positions
    core, plan = _core_running_a_lift()
    wrenches = {n: np.zeros(3) for n in ('l_ankle', 'r_ankle', 'l_wrist', 'r_wrist')}
    # the measured robot has slid 0.3 m to the side of its feet
    q = core.measured_configuration(half_sitting_joint_positions(), (0.0, 0.3, 0.6487),
                                    (0.0, 0.0, 0.0, 1.0))
    out = core.tick(0.005, q, wrenches)
    assert core.mode == 'holding' and core.plan is None
    assert 'CoM left the support polygon' in out.event
    assert out.com_margin < -0.02


def test_a_running_plan_is_replaced_where_it_is():
    """replace + replace_from: the new plan is entered at the running plan's current time;
    a replacement that does not match there, or no replace flag, is refused."""
    import copy

    core, plan = _core_running_a_lift()
    with pytest.raises(PlanError, match='busy'):
        core.start_plan(plan, 3.0)
    # the rest of the plan from 2.5 s, handed over at 3.0 s (the request took 0.5 s)
    k = plan.sample(2.5)
    rest = copy.deepcopy(plan)
    for name in ('com', 'waist', 'left_foot', 'right_foot', 'support'):
        setattr(rest, name, getattr(plan, name)[k:])
    rest.phase, rest.task_id = plan.phase[k:], 'rest'
    message = core.start_plan(rest, 3.0, replace=True, replace_from=2.5)
    assert 'replacing' in message and core.plan.task_id == 'rest'
    assert core.plan_start == pytest.approx(2.5)   # so plan time 0.5 s is now
    # a replacement that starts elsewhere (the lifted foot 5 cm off) is refused
    wrong = copy.deepcopy(rest)
    wrong.right_foot = wrong.right_foot.copy()
    wrong.right_foot[:, 1] -= 0.05
    wrong.task_id = 'wrong'
    with pytest.raises(PlanError, match='r_sole'):
        core.start_plan(wrong, 3.5, replace=True, replace_from=3.5)
    assert core.plan.task_id == 'rest'


def _rest_of(plan, t: float, task_id: str):
    """The part of ``plan`` from time ``t`` on, as a plan of its own."""
    import copy
    import dataclasses
    k = plan.sample(t)
    rest = copy.deepcopy(plan)
    for field in dataclasses.fields(plan):
        value = getattr(plan, field.name)
        if isinstance(value, np.ndarray) and len(value) == plan.n:
            setattr(rest, field.name, value[k:])
    rest.phase, rest.task_id = plan.phase[k:], task_id
    return rest


def test_a_replacement_still_ahead_waits_for_its_time_in_the_running_plan():
    """replace_from still ahead of the running plan: the swap happens exactly then (the
    tick whose time reaches it), not when the request came; past the running plan's end it
    is refused, and so is a time that is not a finite number."""
    core, _, _, _, plan = _core_and_a_grasp_of_the_pivot_box()
    core.start_plan(plan, 0.0)
    q, wrenches = _standing_still(core)
    rest = _rest_of(plan, 2.5, 'rest')
    message = core.start_plan(rest, 1.0, replace=True, replace_from=2.5)
    assert message.startswith('scheduled') and core.plan is plan
    assert core.start_time_of(rest) == pytest.approx(2.5)
    with pytest.raises(PlanError, match='busy'):       # no replace: busy, also while scheduled
        core.start_plan(_rest_of(plan, 2.5, 'other'), 1.0)
    out = core.tick(2.495, q, wrenches)
    assert core.plan is plan and not out.event
    out = core.tick(2.5, q, wrenches)
    assert core.plan is rest and core.plan_start == pytest.approx(2.5)
    assert 'started as scheduled' in out.event and out.phase == rest.phase[0]
    beyond = rest.duration + core.config.end_hold_s + 1.0     # it ends holding the box
    for bad, match in ((beyond, 'beyond the end'), (float('nan'), 'finite')):
        with pytest.raises(PlanError, match=match):
            core.start_plan(_rest_of(rest, 0.0, 'late'), 3.0, replace=True, replace_from=bad)
    assert core.plan is rest and core.scheduled is None


def test_a_plan_with_a_start_time_ahead_waits_standing_until_then():
    """Without replace, a start_time still ahead schedules the start: the controller stands
    idle until the tick at that time; an abort drops a scheduled plan; a past start time
    starts at once."""
    from rmc_controller.controller import ControllerCore
    core, plan = _core_running_a_lift()
    idle = ControllerCore()
    q, wrenches = _standing_still(idle)
    assert idle.start_plan(plan, 0.0, start_time=1.0).startswith('scheduled')
    assert idle.mode == 'idle' and idle.start_time_of(plan) == pytest.approx(1.0)
    out = idle.tick(0.995, q, wrenches)
    assert idle.mode == 'idle' and out.phase == 'idle'
    out = idle.tick(1.0, q, wrenches)
    assert idle.mode == 'executing' and idle.plan is plan and idle.plan_start == 1.0
    idle.abort('test')
    assert idle.start_plan(plan, 2.0, start_time=5.0).startswith('scheduled')
    idle.abort('test')
    assert idle.scheduled is None and idle.mode == 'holding'
    fresh = ControllerCore()
    assert fresh.start_plan(plan, 2.0, start_time=1.0).startswith('executing')
    assert fresh.start_time_of(plan) == pytest.approx(2.0)
    with pytest.raises(PlanError, match='finite'):
        ControllerCore().start_plan(plan, 0.0, start_time=float('inf'))


def _core_and_a_grasp_of_the_pivot_box():
    """A ControllerCore at half-sitting, its frames' poses, the palms' contact poses on the
    pivot's box and a reach-and-squeeze plan onto them."""
    from rmc_controller.controller import ControllerCore
    from hrp2_tasks.plan_builder import grasp_poses, reach_and_squeeze
    core = ControllerCore()
    core.wbc.update_kinematics()
    pose = {n: pin.SE3ToXYZQUAT(core.wbc.frame_pose(n)) for n in
            ('l_sole', 'r_sole', 'base_link', 'l_gripper', 'r_gripper')}
    left, right = grasp_poses(0.42, 0.35, 0.62)
    plan = reach_and_squeeze(core.wbc.com, pose['l_sole'], pose['r_sole'], pose['base_link'],
                             pose['l_gripper'], pose['r_gripper'], left, right)
    return core, pose, left, right, plan


def _standing_still(core):
    """The measured configuration of the robot in half-sitting on the spot, and wrist and
    ankle sensors that read nothing."""
    from hrp2_description.robot_model import half_sitting_joint_positions
    q = core.measured_configuration(half_sitting_joint_positions(), (0.0, 0.0, 0.6487),
                                    (0.0, 0.0, 0.0, 1.0))
    return q, {n: np.zeros(3) for n in ('l_ankle', 'r_ankle', 'l_wrist', 'r_wrist')}


def test_a_plan_that_ends_holding_an_object_keeps_holding_it_for_the_next():
    """A plan whose last sample has the hands on an object is not over at its end: its last
    sample stays the reference (hands tracked, impedance on) until a replacement comes,
    which then starts from its own beginning; after end_hold_s it does finish."""
    import copy
    import dataclasses

    core, _, _, _, plan = _core_and_a_grasp_of_the_pivot_box()
    assert plan.hands_active[-1]
    core.start_plan(plan, 0.0)
    q, wrenches = _standing_still(core)
    late = plan.duration + 5.0                       # the next plan is 5 s late
    out = core.tick(late, q, wrenches)
    assert core.mode == 'executing' and core.plan is plan and not out.event
    assert out.phase == plan.phase[-1] and 'l_gripper' in out.task_errors
    # the next plan: the last 2 s of this one, handed over from 1 s before its end
    k = plan.sample(plan.duration - 2.0)
    nxt = copy.deepcopy(plan)
    for field in dataclasses.fields(plan):
        value = getattr(plan, field.name)
        if isinstance(value, np.ndarray) and len(value) == plan.n:
            setattr(nxt, field.name, value[k:])
    nxt.phase, nxt.task_id = plan.phase[k:], 'next'
    assert 'replacing' in core.start_plan(nxt, late, replace=True,
                                          replace_from=plan.duration - 1.0)
    assert core.plan_start == pytest.approx(late)    # from its first sample, not 6 s in
    # held for end_hold_s at most, then over
    out = core.tick(late + nxt.duration + core.config.end_hold_s + 0.01, q, wrenches)
    assert core.mode == 'idle' and "plan 'next' finished" in out.event


def test_a_plan_that_ends_with_the_hands_off_the_object_finishes_at_its_end():
    """A release ends with the hands tracked but the grip impedance off: nothing to hold
    for a next plan, so it is over at its end (held 30 s, a pivot's end waited that long)."""
    core, _, _, _, plan = _core_and_a_grasp_of_the_pivot_box()
    plan.impedance_enabled = plan.impedance_enabled.copy()
    plan.impedance_enabled[-200:] = False          # the last second: let go, hands tracked
    assert plan.hands_active[-1]
    core.start_plan(plan, 0.0)
    q, wrenches = _standing_still(core)
    out = core.tick(plan.duration + 0.01, q, wrenches)
    assert core.mode == 'idle' and f"plan {plan.task_id!r} finished" in out.event


def test_hands_out_of_reach_are_refused():
    """Issue #12 item 1: a hand reference beyond the arm's reach of the chest joint (the
    shoulder's distance plus the stretched arm, read from the URDF) is refused naming the
    sample; the grasp of the pivot's box, at the side faces, is accepted."""
    from hrp2_tasks.plan_builder import reach_and_squeeze
    core, pose, left, right, plan = _core_and_a_grasp_of_the_pivot_box()
    core.check_plan(plan)
    g = core.geometry
    assert 0.9 < g.chest_to_shoulder + g.arm_reach < 0.95   # 0.309 + 0.25 + 0.25 + 0.121 m
    far = reach_and_squeeze(core.wbc.com, pose['l_sole'], pose['r_sole'], pose['base_link'],
                            pose['l_gripper'], pose['r_gripper'], left, right)
    ramp = np.clip((np.arange(far.n) - 200) / 400.0, 0.0, 1.0)     # 0.6 m over 2 s
    far.left_hand[:, 0] += 0.6 * ramp
    with pytest.raises(PlanError, match=r'sample \d+ .*left hand is 0\.9\d+ m from the chest '
                                        r"joint, beyond the arm's reach 0\.93\d m"):
        core.check_plan(far)


def _balance_shifts_for_a_constant_push(push: np.ndarray, ticks: int):
    """(the CoM shift the push asks for, computed here from the palms' poses and Harada's
    formula; the controller's balance shift after each of ``ticks`` ticks) for the box
    pushing each hand by ``push`` (world [N]) while a pivot grasp holds still."""
    from hrp2_tasks.balance import GRAVITY, com_for_balancing_point
    core, _, _, _, plan = _core_and_a_grasp_of_the_pivot_box()
    core.start_plan(plan, 0.0)
    q, wrenches = _standing_still(core)
    data = core.model.createData()
    pin.framesForwardKinematics(core.model, data, q)
    points = []
    for side in 'lr':
        hand = data.oMf[core.model.getFrameId(f'{side}_hand_link')]
        weight = np.array([0.0, 0.0, core.hand_mass[side] * GRAVITY])
        wrenches[f'{side}_wrist'] = hand.rotation.T @ (push - weight)   # the sensor's reading
        points.append(data.oMf[core.model.getFrameId(f'{side}_gripper')].translation)
    t0 = plan.duration                          # its last sample holds the box
    reference = plan.com[-1, :2]
    wanted = com_for_balancing_point(core.wbc.mass, reference, np.array(points),
                                     np.array([push, push])) - reference
    shifts = np.array([core.tick(t0 + k * core.config.gains.dt, q, wrenches).balance_shift
                       for k in range(1, ticks + 1)])
    return wanted, shifts


SLOW = np.array([0.01, 0.03])     # per tick, forward and sideways, on both feet
FAST = np.array([0.015, 0.08])    # the catch-up's factors, at gaps of 8 mm and more


def test_the_balance_shift_follows_sideways_hand_forces_three_times_faster_than_forward():
    """The CoM shift that puts the static balancing point back on its reference is a
    first-order lag of what the hand forces ask for: 0.03 per tick sideways on both feet (a
    landing box swings the wrist forces within 0.45 s) and 0.01 forward (leaning into a
    held object pushes it), while it is within 4 mm of it. Checked against the closed-form
    response to a constant push."""
    wanted, shifts = _balance_shifts_for_a_constant_push(np.array([-1.6, 1.4, -0.8]), 60)
    assert np.all((np.abs(wanted) > 0.002) & (np.abs(wanted) < 0.004))   # on both axes
    for k in (10, 30, 60):
        response = wanted * (1.0 - (1.0 - SLOW) ** k)
        assert np.allclose(shifts[k - 1], response, rtol=0.02, atol=2e-5), (k, shifts[k - 1],
                                                                             response)


def test_a_balance_shift_far_from_what_the_forces_ask_for_catches_up():
    """A push that asks for more than 8 mm of shift: the gap closes at the fast factors
    (0.015 forward, 0.08 sideways) while it is 8 mm or more, faster than the slow first-order
    lag and never past what the forces ask for, and at the slow factors once within 4 mm."""
    wanted, shifts = _balance_shifts_for_a_constant_push(np.array([-12.0, 10.0, -6.0]), 400)
    assert np.all(np.abs(wanted) > 0.012)
    gaps = np.abs(wanted - np.vstack([np.zeros(2), shifts]))
    ratio = gaps[1:] / gaps[:-1]              # the gap's factor per tick, each axis
    for axis in (0, 1):
        far, near = gaps[:-1, axis] >= 0.008, gaps[:-1, axis] <= 0.004
        assert far[0] and near[-1]
        assert np.allclose(ratio[far, axis], 1.0 - FAST[axis], atol=1e-3)
        assert np.allclose(ratio[near, axis], 1.0 - SLOW[axis], atol=1e-3)
        between = ~far & ~near                # in between: between the two
        assert np.all((ratio[between, axis] > 1.0 - FAST[axis] - 1e-3)
                      & (ratio[between, axis] < 1.0 - SLOW[axis] + 1e-3))
    assert np.all(np.sign(wanted - shifts) == np.sign(wanted))   # never past it


def test_a_landed_foot_keeps_its_correction_until_it_carries_weight():
    """The swing foot's servo correction (the measured foot lags 3 mm behind its target) is
    not dropped at the touch-down, where it would pull the unloaded foot back along the
    floor: the reference model keeps the landed foot where it put it (horizontally) until
    the ankle sensor reads weight, then lets it back to the planned pose."""
    from hrp2_tasks.balance import GRAVITY
    core, plan = _core_running_a_lift(shift_s=1.5, lift_s=0.5, hold_s=0.5)
    unloaded = {n: np.zeros(3) for n in ('l_ankle', 'r_ankle', 'l_wrist', 'r_wrist')}
    lag = np.array([0.003, 0.0, 0.0])
    planned = plan.right_foot[0, :3]

    def tick(k, wrenches):
        q = core.wbc.q.copy()
        if plan.support[min(k, plan.n - 1)] != 0:    # the measured swing foot lags 3 mm
            q[:3] -= lag
        core.tick(k * plan.dt, q, wrenches)
        return core.wbc.frame_pose('r_sole').translation - planned

    down = next(k for k in range(plan.n) if k > 0 and plan.support[k] == 0
                and plan.support[k - 1] != 0)
    for k in range(down):
        tick(k, unloaded)
    landed = tick(down, unloaded)
    assert landed[0] > 0.0025, landed            # it landed with the correction ...
    for k in range(down + 1, down + 40):         # ... and keeps it while it carries nothing
        offset = tick(k, unloaded)
    assert abs(offset[0] - landed[0]) < 0.0003, (offset, landed)
    assert abs(offset[2]) < 0.0005, offset      # not pushed into the floor
    loaded = dict(unloaded, r_ankle=np.array([0.0, 0.0, core.wbc.mass * GRAVITY]))
    for k in range(down + 40, down + 240):       # 1 s with the weight on it
        offset = tick(k, loaded)
    assert abs(offset[0]) < 0.0005, offset


def _holding_plan_with_a_step(core, lift: bool):
    """The grasp plan's last sample (hands on the box, grip impedance on) held 7 s; with
    ``lift`` the right foot rises 10 mm and comes down again from 2 to 3 s (left support)."""
    import dataclasses
    from hrp2_tasks.plan import SUPPORT_LEFT
    _, _, _, _, grasp = _core_and_a_grasp_of_the_pivot_box()
    n = 1400
    plan = copy.deepcopy(grasp)
    for field in dataclasses.fields(grasp):
        value = getattr(grasp, field.name)
        if isinstance(value, np.ndarray) and len(value) == grasp.n:
            setattr(plan, field.name, np.repeat(value[-1:], n, axis=0))
    plan.phase, plan.task_id = [grasp.phase[-1]] * n, 'step'
    assert plan.impedance_enabled.all() and plan.hands_active.all()
    if lift:   # the CoM onto the left sole, 30 mm inside its centre (the pivot's steps keep
        # it near the inner edge), from 0.5 to 2 s, back between the feet by 4.5 s
        k = np.arange(n)
        over = np.clip((k - 100) / 300, 0, 1) - np.clip((k - 600) / 300, 0, 1)
        plan.com[:, 1] += (plan.left_foot[0, 1] - 0.03 - plan.com[0, 1]) * np.sin(
            0.5 * np.pi * over) ** 2
        plan.support[400:600] = SUPPORT_LEFT
        plan.right_foot[400:600, 2] += 0.01 * np.sin(np.pi * np.arange(200) / 200) ** 2
    plan.validate()
    core.start_plan(plan, 0.0)
    return plan


def test_in_a_step_with_the_hands_on_an_object_the_landed_foot_is_loaded_gradually():
    """Stepping with the hands on the box: at the touch-down the gravity feed-forward gives
    the landed foot its share of the weight at most 100 % per landing_share_ramp_s, not at
    once (the position-controlled leg pushed the body 17 mm sideways); the feet's vertical targets
    follow the measured load difference (the left ankle reads all the weight: the left
    target rises, the right one sinks, by at most 5 mm in all). Not outside a step: the
    same hold without the lift leaves the feet on their plan whatever the ankles read."""
    from hrp2_tasks.balance import GRAVITY
    from rmc_controller.controller import ControllerCore
    feet = ['l_sole', 'r_sole']
    lopsided = {'l_ankle': np.array([0.0, 0.0, 0.0]), 'r_ankle': np.zeros(3),
                'l_wrist': np.zeros(3), 'r_wrist': np.zeros(3)}
    for lift in (True, False):
        core = ControllerCore()
        core.wbc.update_kinematics()
        plan = _holding_plan_with_a_step(core, lift)
        lopsided['l_ankle'] = np.array([0.0, 0.0, core.wbc.mass * GRAVITY])
        shares = {}
        for k in range(1200):
            t = k * plan.dt
            core.tick(t, core.wbc.q.copy(), lopsided if k >= 600 else {
                n: np.zeros(3) for n in lopsided})
            if k in (600, 610, 720):                   # landed at 600: 0, 0.05, 0.6 s after
                shares[k] = (core._load_shares(feet, t)[1], core._load_shares(feet)[1])
        planned = {f: arr[-1, 2] for f, arr in (('l_sole', plan.left_foot),
                                                 ('r_sole', plan.right_foot))}
        rise = {f: core.wbc.frame_pose(f).translation[2] - planned[f] for f in feet}
        if not lift:
            assert core.foot_height_difference == 0.0
            assert max(abs(v) for v in rise.values()) < 2e-4, rise
            continue
        ramped, own = zip(*(shares[k] for k in (600, 610, 720)))
        assert own[0] > 0.1                               # what the CoM alone would give
        # at most 100 % of the weight per landing_share_ramp_s (0.5 s), from 5 %
        assert ramped[0] < 0.06 and ramped[1] < 0.12 < own[1]
        assert ramped[2] == pytest.approx(own[2], abs=1e-12)
        limit = core.config.max_foot_height_difference_m
        assert core.foot_height_difference == pytest.approx(limit)
        assert rise['l_sole'] == pytest.approx(limit / 2, abs=3e-4), rise
        assert rise['r_sole'] == pytest.approx(-limit / 2, abs=3e-4), rise


def _palm_wrenches(core, world_push):
    """Wrist sensor readings (hand-link frames) for an object force ``world_push`` [N] on
    each palm (world), the hands' own weight added as the sensors carry it."""
    from hrp2_tasks.balance import GRAVITY
    out = {'l_ankle': np.zeros(3), 'r_ankle': np.zeros(3)}
    for s in 'lr':
        rotation = core.wbc.frame_pose(f'{s}_hand_link').rotation
        out[f'{s}_wrist'] = rotation.T @ (np.asarray(world_push, float)
                                          - np.array([0.0, 0.0, core.hand_mass[s] * GRAVITY]))
    return out


def test_in_a_step_with_the_hands_on_an_object_the_palms_yield_along_its_faces():
    """Stepping with the hands on the box, the box pushes both palms forward (2 N each) and
    up (2.5 N each) more than when the step began: both palms go with it along the faces
    by the sum over the spring (4 N and 5 N at 2000 N/m: 2.0 and 2.5 mm), and no further
    than 3 mm for a push beyond that; the reference palms are that much further along the
    push than without it (less the whole-body QP's compromise); once the step is over the
    spring takes them back. Not outside a step: no yield."""
    from rmc_controller.controller import ControllerCore

    def run(lift, push):
        core = ControllerCore()
        core.wbc.update_kinematics()
        plan = _holding_plan_with_a_step(core, lift)
        at = {}
        for k in range(1400):
            core.tick(k * plan.dt, core.wbc.q.copy(),
                      _palm_wrenches(core, push if k >= 100 else np.zeros(3)))
            if k in (1150, 1399):     # in the step (its window ends at 1200) and 1 s after
                axes = core._face_axes(core.wbc.frame_pose('l_gripper'))
                palms = [[a @ core.wbc.frame_pose(f'{s}_gripper').translation for a in axes]
                         for s in 'lr']
                at[k] = (np.array([i.offset for i in core.along_faces]), np.array(palms))
        return at

    base = run(True, (0.0, 0.0, 0.0))
    assert base[1150][0] == pytest.approx((0.0, 0.0), abs=1e-6)     # no push, no yield
    for lift, push, expected in ((True, (2.0, 0.0, 2.5), (2.0e-3, 2.5e-3)),
                                 (True, (0.0, 0.0, 30.0), (0.0, 3.0e-3)),
                                 (False, (2.0, 0.0, 2.5), (0.0, 0.0))):
        pushed = run(lift, push)
        offsets, palms = pushed[1150]
        assert offsets == pytest.approx(expected, abs=1e-4)
        if not lift:
            continue
        moved = palms - base[1150][1]   # (the push also moves the balancing point: ~1 mm)
        for axis in (0, 1):
            if expected[axis]:
                assert (moved[:, axis] > 0.5 * expected[axis]).all(), moved
        # the spring back: 1 s after the step, at most a third is left
        assert (abs(pushed[1399][0]) < np.array(expected) / 3 + 1e-6).all(), pushed[1399]


def test_in_a_step_with_the_hands_on_an_object_a_foot_that_lands_early_stops_descending():
    """Stepping with the hands on the box, the swing foot's ankle reads 100 N 0.2 s before
    the plan puts it down (planned then 3.5 mm up): its target stays at that height, not
    pushed on into the floor by the rest of the plan's descent. Without the reading the
    foot comes down to the floor; in double support the held height is let go."""
    from rmc_controller.controller import ControllerCore
    heights = {}
    for early in (True, False):
        core = ControllerCore()
        core.wbc.update_kinematics()
        plan = _holding_plan_with_a_step(core, lift=True)
        quiet = {n: np.zeros(3) for n in ('l_ankle', 'r_ankle', 'l_wrist', 'r_wrist')}
        landed = dict(quiet, r_ankle=np.array([0.0, 0.0, 100.0 if early else 0.0]))
        floor = plan.right_foot[0, 2]
        for k in range(700):
            core.tick(k * plan.dt, core.wbc.q.copy(), landed if k >= 560 else quiet)
            if k in (559, 598, 699):
                heights[early, k] = core.wbc.frame_pose('r_sole').translation[2] - floor
    assert heights[True, 559] == pytest.approx(0.00345, abs=5e-4), heights
    # held up (the QP's compromise with the held hands lets it sag 0.5 mm), not let down
    assert heights[True, 598] > heights[True, 559] - 1e-3, heights
    assert heights[False, 598] < 3e-4, heights
    # in double support the foot force control has the feet (the right ankle reads all the
    # load: +2.5 mm, half its 5 mm limit), not the held height
    assert heights[True, 699] == pytest.approx(
        0.5 * core.config.max_foot_height_difference_m, abs=2e-4), heights


def test_in_a_step_with_the_hands_on_an_object_the_measured_com_error_feeds_back():
    """Stepping with the hands on the box, the measured base (and so the measured CoM) sits
    5 mm to the left of the reference model's: 60 % of the measured CoM error is added to
    the CoM reference, which moves the model and with it the measured CoM, so the offset
    settles where f = 0.6 (-5 mm - f), at -1.875 mm; after the step it fades out. Not
    outside a step: the same offset leaves the reference alone."""
    from rmc_controller.controller import ControllerCore
    quiet = {n: np.zeros(3) for n in ('l_ankle', 'r_ankle', 'l_wrist', 'r_wrist')}
    for lift in (True, False):
        core = ControllerCore()
        core.wbc.update_kinematics()
        plan = _holding_plan_with_a_step(core, lift)
        for k in range(1400):
            measured = core.wbc.q.copy()
            measured[1] += 0.005                      # free-flyer y
            core.tick(k * plan.dt, measured, quiet)
            if k == 1150:                             # in the step (its window ends at 1200)
                in_step = core.com_feedback.copy()
        if not lift:
            assert np.all(in_step == 0.0) and np.all(core.com_feedback == 0.0)
            continue
        assert in_step == pytest.approx((0.0, -0.001875), abs=3e-4), in_step
        assert np.all(abs(core.com_feedback) < 0.2 * abs(in_step) + 1e-6), core.com_feedback


def test_the_force_window_mean_is_numpy_s_mean_of_the_last_samples_to_the_bit():
    """Filling, full and sliding: each mean is np.mean of the stacked last samples."""
    import collections
    from rmc_controller.impedance import ForceWindow
    rng = np.random.default_rng(3)
    window, kept = ForceWindow(20), collections.deque(maxlen=20)
    for _ in range(45):
        sample = rng.normal(scale=30.0, size=(2, 3))
        kept.append(sample)
        assert np.array_equal(window.mean_with(sample), np.mean(np.array(kept), axis=0))


def test_a_prepared_tick_commands_the_same_to_the_bit():
    """prepare_next (the next QP's matrices and kinematics, computed once a tick's command is
    out) changes no command: the held box with a step (the task set changes at lift-off
    and landing, the ankles read lopsided loads from the landing on, the palms squeeze),
    ticked with and without it; with it, every tick but those where the task set changed
    used the prepared matrices."""
    from hrp2_tasks.balance import GRAVITY
    from rmc_controller.controller import ControllerCore
    commands, cores = [], []
    for prepare in (True, False):
        core = ControllerCore()
        core.wbc.update_kinematics()
        plan = _holding_plan_with_a_step(core, lift=True)
        squeeze = {'l_wrist': np.array([0.0, 24.0, 0.0]), 'r_wrist': np.array([0.0, -26.0, 0.0])}
        sent = []
        for k in range(1200):
            loaded = core.wbc.mass * GRAVITY if k >= 600 else 0.0
            sensors = {'l_ankle': np.array([0.0, 0.0, loaded]), 'r_ankle': np.zeros(3),
                       **squeeze}
            sent.append(core.tick(k * plan.dt, core.wbc.q.copy(), sensors).command)
            if prepare:
                core.prepare_next()
        commands.append(np.array(sent))
        cores.append(core)
    assert np.array_equal(commands[0], commands[1])
    assert cores[1].wbc.prepared_steps == 0
    assert 1190 <= cores[0].wbc.prepared_steps < 1200   # the misses: lift-off, landing
