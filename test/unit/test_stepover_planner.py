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


def test_swept_clearance_recomputed_independently(paper_plan, planner):
    """Rebuild both legs at every 10th sample of the crossing phases from the plan's waist and
    sole poses and measure them against the obstacle: nothing below the reported minimum."""
    m = planner.m
    plan = paper_plan.plan
    outline = paper_plan.obstacle.outline()
    worst = math.inf
    for k in range(0, plan.n, 10):
        if not plan.phase[k].startswith('phase'):
            continue
        hip = (plan.waist[k, 0], plan.waist[k, 2])
        for foot in (plan.left_foot, plan.right_foot):
            alpha = 2.0 * math.atan2(foot[k, 4], foot[k, 6])
            ankle = (foot[k, 0] + math.sin(alpha) * m.ankle_to_sole,
                     foot[k, 2] + math.cos(alpha) * m.ankle_to_sole)
            leg = leg_ik(m, hip, ankle, alpha)
            assert leg is not None, f'sample {k}: unreachable'
            for poly in leg_polygons(m, leg).values():
                worst = min(worst, polygon_separation(poly, outline))
    # the planner checks at 40 ms and a waist solve, so allow a few mm of sampling difference
    assert worst > paper_plan.min_clearance - 0.005
    assert worst > 0.0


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
    with pytest.raises(PlanningError, match='needs a step of at least'):
        planner.plan(Obstacle(0.25, 0.05, 0.6, 0.6), feasibility(0.25, 0.05), start)
