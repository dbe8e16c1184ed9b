"""The step-over planner core: the paper's case, refusals with numbers, swept clearance."""

import math

import numpy as np
import pytest

from feasibility_service.database import FeasibilityDatabase
from feasibility_service.sagittal_model import leg_ik, leg_polygons
from feasibility_service.signed_area import polygon_separation
from hrp2_description.robot_model import half_sitting_q, load_pinocchio_model
from hrp2_tasks.plan import SUPPORT_DOUBLE, SUPPORT_LEFT, SUPPORT_RIGHT
from hrp2_tasks.start_state import start_state_from_configuration
from stepover_planner.planner import Obstacle, PlanningError, StepOverPlanner


@pytest.fixture(scope='module')
def planner():
    return StepOverPlanner()


@pytest.fixture(scope='module')
def start():
    return start_state_from_configuration(half_sitting_q(load_pinocchio_model()))


def feasibility(depth, height):
    return FeasibilityDatabase.load().query(depth, height)


@pytest.fixture(scope='module')
def paper_plan(planner, start):
    return planner.plan(Obstacle(0.05, 0.15, 0.6, 0.40), feasibility(0.05, 0.15), start)


def test_paper_case_plan_is_consistent(paper_plan, planner):
    r = paper_plan
    plan = r.plan
    plan.validate()
    assert r.min_clearance >= planner.config.safety_margin_m
    # both feet end beyond the obstacle, side by side
    for foot in (plan.left_foot, plan.right_foot):
        assert foot[-1, 0] - planner.m.foot_back > r.obstacle.far_x
    assert abs(plan.left_foot[-1, 0] - plan.right_foot[-1, 0]) < 1e-6
    # |f1 f4| = s_l for both crossings; eq. (1) distance from the rear ankle
    for swing in r.swings:
        assert swing.points[3, 0] - swing.points[0, 0] == pytest.approx(r.step_length)
    assert r.obstacle.near_x - r.swings[0].points[0, 0] == pytest.approx(r.obstacle_distance)
    # the phases in order, single support on the right foot then on the left
    names = [p[0] for p in r.phases]
    assert names[-5:] == ['prepare', 'phase1_front_foot', 'phase2_transfer',
                          'phase3_rear_foot', 'closing']
    phase = np.array(plan.phase)
    assert set(plan.support[phase == 'phase1_front_foot']) == {SUPPORT_RIGHT}
    assert set(plan.support[phase == 'phase3_rear_foot']) == {SUPPORT_LEFT}
    assert set(plan.support[phase == 'phase2_transfer']) == {SUPPORT_DOUBLE}
    # CoM references of single support sit inside the stance sole
    for name, foot in (('phase1_front_foot', plan.right_foot),
                       ('phase3_rear_foot', plan.left_foot)):
        k = phase == name
        dx = plan.com[k, 0] - foot[k, 0]
        assert np.all(dx < planner.m.foot_front - 0.04) and np.all(dx > -planner.m.foot_back + 0.04)
        assert np.all(np.abs(plan.com[k, 1] - foot[k, 1]) < 0.03)
    # starts where the robot is
    assert np.allclose(plan.com[0], paper_plan.plan.com[0])


def _leg_at(plan, foot, k, m):
    """The sagittal leg of one sole array of the plan at sample k, rebuilt from the plan's
    waist and sole poses (leg IK); None when out of reach."""
    alpha = 2.0 * math.atan2(foot[k, 4], foot[k, 6])
    ankle = (foot[k, 0] + math.sin(alpha) * m.ankle_to_sole,
             foot[k, 2] + math.cos(alpha) * m.ankle_to_sole)
    return leg_ik(m, (plan.waist[k, 0], plan.waist[k, 2]), ankle, alpha)


def _recomputed_clearance(result, m) -> float:
    """The least clearance of both legs to the obstacle, rebuilt at every 10th sample of the
    crossing phases from the plan's waist and sole poses (leg IK, the URDF's leg boxes)."""
    plan = result.plan
    outline = result.obstacle.outline()
    worst = math.inf
    for k in range(0, plan.n, 10):
        if not plan.phase[k].startswith('phase'):
            continue
        for foot in (plan.left_foot, plan.right_foot):
            leg = _leg_at(plan, foot, k, m)
            assert leg is not None, f'sample {k}: unreachable'
            for poly in leg_polygons(m, leg).values():
                worst = min(worst, polygon_separation(poly, outline))
    return worst


def test_swept_clearance_recomputed_independently(paper_plan, planner):
    """Nothing of the rebuilt legs comes closer than the reported minimum."""
    worst = _recomputed_clearance(paper_plan, planner.m)
    # the planner checks at 40 ms and a waist solve, so allow a few mm of sampling difference
    assert worst > paper_plan.min_clearance - 0.005
    assert worst > 0.0


def test_near_h_max_the_swing_slows_for_the_one_path_the_thigh_can_follow(planner, start):
    """50 x 205 mm is inside the database's promise (h_max 216.9 mm less 10 mm). Of eq. (2)'s
    interior times only one keeps the front leg within its joint limits over the box, and in
    the 4 s swing that path is faster than the 0.7 m/s limit: the planner slows that swing
    down (it refused the box before: hip 0.02 rad past the horizontal). Checked from the
    plan's own poses: the front leg's joints at every sample of the swing (leg IK from the
    waist and sole poses) and the sole's speed."""
    from feasibility_service.sagittal_model import within_limits
    m, dt = planner.m, planner.config.dt
    result = planner.plan(Obstacle(0.05, 0.205, 0.6, 0.40), feasibility(0.05, 0.205), start)
    plan = result.plan
    swing = np.array(plan.phase) == 'phase1_front_foot'
    assert swing.sum() * dt > planner.config.swing_s + 0.05           # slowed down
    for k in np.flatnonzero(swing):
        leg = _leg_at(plan, plan.left_foot, k, m)
        assert leg is not None and within_limits(m, leg), (k * dt, leg)
    speed = np.linalg.norm(np.diff(plan.left_foot[swing][:, [0, 2]], axis=0), axis=1) / dt
    # the limit is on the ankle; the sole turns about it, a few per cent more
    assert speed.max() <= 1.1 * planner.config.max_swing_speed_m_s


def test_the_planner_spans_every_landing_and_take_off_the_database_promises(planner):
    """One model: at each database optimum's landing (L) and take-off (T) waist height the
    planner's own reach table (CoM held exactly, both legs within reach and limits) spans the
    database's step plus the reserve, within 0.3 mm (the database holds the CoM within
    0.1 mm). Databases that checked the reserve from the unstretched posture's waist, the CoM
    within 3 or 0.5 mm, promised up to 6.7 mm more than this."""
    from feasibility_service.optimisation import INDEX
    db = FeasibilityDatabase.load()
    reserve = db.db['metadata']['solver_settings']['reach_reserve']
    bias = planner.config.com_bias_m
    checked = 0
    for row in db.db['depths']:
        if row['variables'] is None:
            continue
        x = row['variables']
        for name, takeoff in (('L', False), ('T', True)):
            span = planner.double_support_reach(x[INDEX[f'{name}_waist_z']], bias, takeoff)[0]
            assert span >= row['step_length'] + reserve - 3e-4, (row['depth'], name, span)
        checked += 1
    assert checked >= 15


def test_where_eq1_puts_a_straddle_too_close_the_rear_foot_moves(planner, start):
    """The x_o search: eq. (1) places x_o from h / h_max. The shipped database's x_o is free
    and its optimum puts the front heel at its bound, where eq. (1) clipped puts it too, so
    no grid box needs the search now. An answer claiming h_max 0.40 m for 50 x 200 mm puts
    the rear foot 7 mm nearer the box, where a straddle comes too close to it; the planner
    moves the rear foot along the step instead and its plan keeps the safety margin (legs
    rebuilt independently, less the 5 mm the sampling allows)."""
    import dataclasses
    obstacle = Obstacle(0.05, 0.20, 0.6, 0.40)
    f = dataclasses.replace(feasibility(0.05, 0.20), max_height_for_depth=0.40)
    r = planner.plan(obstacle, f, start)
    cfg, m = planner.config, planner.m
    eq1 = planner.eq1_obstacle_distance(obstacle, r.step_length, f.max_height_for_depth)
    assert abs(r.obstacle_distance - eq1) >= cfg.obstacle_distance_step_m - 1e-9
    (landing, takeoff), _ = zip(*(planner._straddle_waists(
        obstacle, r.step_length, np.array([eq1]), phase, cfg.max_waist_height_m)
        for phase in (False, True)))
    assert math.isnan(landing[0]) or math.isnan(takeoff[0])
    assert r.min_clearance >= cfg.safety_margin_m
    assert _recomputed_clearance(r, m) > cfg.safety_margin_m - 0.005


def test_the_plan_leans_the_upper_body_and_puts_the_waist_for_it(paper_plan, planner):
    """Phase 1 leans the upper body back, phase 3 forward (the database's leans); and at
    every 20th sample of the crossing phases the full 3-D model, rebuilt from the plan's
    waist, feet (leg IK) and posture, has its CoM on the plan's CoM reference (3 mm): the
    waist is where the lean needs it."""
    import pinocchio as pin
    from feasibility_service.sagittal_model import LEAN_BACK, LEAN_FORWARD, LEAN_JOINTS
    from hrp2_description.joint_names import JOINT_NAMES
    from hrp2_description.robot_model import configuration, half_sitting_joint_positions
    plan, m = paper_plan.plan, planner.m
    assert tuple(plan.posture_joints) == LEAN_JOINTS
    phase = np.array(plan.phase)
    for name, lean in (('phase1_front_foot', LEAN_BACK), ('phase3_rear_foot', LEAN_FORWARD)):
        assert np.allclose(plan.posture[phase == name], [lean[j] for j in LEAN_JOINTS])
    assert np.allclose(plan.posture[-1], plan.posture[0])   # back to half-sitting
    model = load_pinocchio_model()
    data = model.createData()
    names = {n: i for i, n in enumerate(JOINT_NAMES)}
    worst = 0.0
    for k in range(0, plan.n, 20):
        if not plan.phase[k].startswith('phase'):
            continue
        joints = half_sitting_joint_positions()
        hip = (plan.waist[k, 0], plan.waist[k, 2])
        for side, foot in (('l', plan.left_foot), ('r', plan.right_foot)):
            alpha = 2.0 * math.atan2(foot[k, 4], foot[k, 6])
            ankle = (foot[k, 0] + math.sin(alpha) * m.ankle_to_sole,
                     foot[k, 2] + math.cos(alpha) * m.ankle_to_sole)
            leg = leg_ik(m, hip, ankle, alpha)
            for joint in ('hip_pitch', 'knee', 'ankle_pitch'):
                joints[names[f'{side}_{joint}']] = getattr(leg, joint)
        for j, value in zip(plan.posture_joints, plan.posture[k]):
            joints[names[j]] = value
        q = configuration(model, joints, plan.waist[k, :3], plan.waist[k, 3:])
        c = pin.centerOfMass(model, data, q)
        worst = max(worst, abs(c[0] - plan.com[k, 0]))
    assert worst < 0.003, worst


def test_swing_paths_rise_above_the_obstacle(paper_plan):
    for swing in paper_plan.swings:
        t = np.linspace(swing.times[1], swing.times[2], 50)
        assert np.all(swing.z.evaluate(t) > paper_plan.obstacle.height)
        assert np.allclose(swing.x.evaluate(swing.times), swing.points[:, 0])


def test_infeasible_refused_with_numbers(planner, start):
    f = feasibility(0.05, 0.60)
    assert not f.feasible
    with pytest.raises(PlanningError, match=r'infeasible.*h_max for this depth is \d+'):
        planner.plan(Obstacle(0.05, 0.60, 0.6, 0.40), f, start)


@pytest.mark.parametrize('obstacle, match', [
    (Obstacle(-0.05, 0.15, 0.6, 0.4), 'positive'),
    (Obstacle(0.05, float('nan'), 0.6, 0.4), 'non-finite'),
    (Obstacle(0.05, 0.15, 0.6, 0.4, yaw=0.5), 'square'),
    (Obstacle(0.05, 0.15, 0.6, 0.4, y=2.0), 'walking path'),
    (Obstacle(0.05, 0.15, 0.6, 5.0), 'approach'),
    (Obstacle(0.05, 0.15, 0.6, -1.0), 'behind'),
])
def test_bad_obstacles_refused(planner, start, obstacle, match):
    with pytest.raises(PlanningError, match=match):
        planner.plan(obstacle, feasibility(0.05, 0.15), start)


def test_too_deep_for_a_quasi_static_step_is_refused(planner, start):
    """A box deeper than any step the legs span is infeasible in the database (it says so)
    and refused; a database step too short for the box and the gaps is refused by the
    planner with both lengths."""
    import dataclasses
    deep = feasibility(0.25, 0.05)
    assert not deep.feasible and 'can be stepped over' in deep.message
    with pytest.raises(PlanningError, match='infeasible'):
        planner.plan(Obstacle(0.25, 0.05, 0.6, 0.6), deep, start)
    short = dataclasses.replace(feasibility(0.05, 0.05), step_length_vo1=0.30,
                                step_length_vo2=0.30)
    with pytest.raises(PlanningError, match='needs a step of at least 325 mm.*step is 300 mm'):
        planner.plan(Obstacle(0.05, 0.05, 0.6, 0.4), short, start)


def _apart(start, front='left', ahead=0.37):
    """The start state with one foot ``ahead`` metres in front (a canceled step-over)."""
    import dataclasses
    sole = {'left': start.left_sole.copy(), 'right': start.right_sole.copy()}
    sole[front][0] += ahead
    com = start.com.copy()
    com[0] += ahead / 2
    waist = start.waist.copy()
    waist[0] += ahead / 2
    return dataclasses.replace(start, com=com, waist=waist, left_sole=sole['left'],
                               right_sole=sole['right'])


@pytest.mark.parametrize('front', ['left', 'right'])
def test_stance_brings_the_front_foot_back_beside_the_rear_one(planner, start, front):
    begin = _apart(start, front)
    plan = planner.stance_plan(begin, Obstacle(0.05, 0.15, 0.6, 0.60), 'stance-1')
    rear = 'right' if front == 'left' else 'left'
    feet = {'left': plan.left_foot, 'right': plan.right_foot}
    # starts where the robot stands, ends side by side in the front foot's own lane
    assert np.allclose(feet[front][0], getattr(begin, f'{front}_sole'))
    assert feet[front][-1][0] == pytest.approx(feet[rear][-1][0], abs=1e-9)
    assert feet[front][-1][1] == pytest.approx(getattr(begin, f'{front}_sole')[1])
    assert np.allclose(feet[rear], getattr(begin, f'{rear}_sole'))     # the rear foot stays
    # single support on the rear foot exactly while the front foot is off the floor
    lifted = feet[front][:, 2] > getattr(begin, f'{front}_sole')[2] + 1e-6
    single = plan.support == (SUPPORT_LEFT if rear == 'left' else SUPPORT_RIGHT)
    assert lifted.any() and np.all(single[lifted])
    assert set(plan.support[~single]) == {SUPPORT_DOUBLE}
    # the CoM is over the rear sole (within 2 cm of its centre) while the other foot swings
    rear_sole = getattr(begin, f'{rear}_sole')
    assert np.all(np.abs(plan.com[single, 0] - (rear_sole[0] + planner.sole_centre_x)) < 0.02)
    # and ends between the soles; the references move without jumps
    assert abs(plan.com[-1, 1] - 0.5 * (plan.left_foot[-1, 1] + plan.right_foot[-1, 1])) < 0.02
    for arr in (plan.com, plan.left_foot[:, :3], plan.right_foot[:, :3]):
        assert np.max(np.linalg.norm(np.diff(arr, axis=0), axis=1)) < 0.002   # 0.4 m/s


def test_stance_is_refused_when_the_obstacle_lies_between_the_feet(planner, start):
    begin = _apart(start, 'left', 0.45)
    with pytest.raises(PlanningError, match='lies between'):
        planner.stance_plan(begin, Obstacle(0.05, 0.15, 0.6, 0.25), 'stance-1')
    with pytest.raises(PlanningError, match='already side by side'):
        planner.stance_plan(start, None, 'stance-1')
    planner.stance_plan(begin, None, 'stance-1')     # no obstacle: nothing in the way


def _first(plan, phase):
    return plan.phase.index(phase)


def test_cancel_in_a_straddle_plays_the_plan_back_until_the_feet_are_side_by_side(paper_plan,
                                                                                   planner):
    plan = paper_plan.plan
    k_now = _first(plan, 'phase1_front_foot') + 200     # front foot in the air, 1 s in
    out = planner.cancel_plan(plan, k_now, 'c')
    out.validate()
    assert 'cancel_back' in out.phase
    # the front foot first lands where the plan put it (beyond the obstacle) ...
    landed = out.phase.index('cancel_back') - 1
    assert out.left_foot[landed, 0] - out.right_foot[landed, 0] > 0.3 or \
        out.right_foot[landed, 0] - out.left_foot[landed, 0] > 0.3
    # ... then comes back the same way: the plan's own samples, in reverse order
    back = [k for k, p in enumerate(out.phase) if p == 'cancel_back']
    k_d = k_now + landed                                  # the landing, in the plan
    reverse = np.arange(k_d - 1, k_d - 1 - len(back), -1)
    for name in ('com', 'waist', 'left_foot', 'right_foot'):
        assert np.array_equal(getattr(out, name)[back], getattr(plan, name)[reverse])
    # and the robot ends with both feet side by side, where they were before phase 1,
    # balanced between them, with no jump in any reference position
    assert abs(out.left_foot[-1, 0] - out.right_foot[-1, 0]) <= 0.02
    start1 = _first(plan, 'phase1_front_foot')
    for name in ('left_foot', 'right_foot'):
        assert np.allclose(getattr(out, name)[-1], getattr(plan, name)[start1 - 1], atol=1e-3)
    for arr in (out.com, out.left_foot[:, :3], out.right_foot[:, :3], out.waist[:, :3]):
        assert np.max(np.linalg.norm(np.diff(arr, axis=0), axis=1)) < 0.003
    assert np.all(out.support[-10:] == SUPPORT_DOUBLE)


def test_cancel_with_the_feet_together_does_not_play_back(paper_plan, planner):
    plan = paper_plan.plan
    out = planner.cancel_plan(plan, _first(plan, 'phase1_front_foot') - 50, 'c')
    assert 'cancel_back' not in out.phase
    assert abs(out.left_foot[-1, 0] - out.right_foot[-1, 0]) <= 0.02
    with pytest.raises(PlanningError, match='outside the plan'):
        planner.cancel_plan(plan, plan.n, 'c')
