"""Feasibility optimisation and database: reduced analytic case, paper figure, re-checks."""

import math

import numpy as np
import pinocchio as pin
import pytest

from feasibility_service.database import FeasibilityDatabase, DatabaseModelMismatch, QueryError
from feasibility_service.optimisation import (
    SolverSettings, moment_lean, postures_from, solve_multistart)
from feasibility_service.sagittal_model import (
    LEAN_BACK, LEAN_FORWARD, LEAN_JOINTS, build_sagittal_model, com, lean_angles, leg_ik_flat,
    leg_polygons, support_leg)
from feasibility_service.signed_area import polygon_separation, rectangle
from hrp2_description.robot_model import (
    configuration, half_sitting_joint_positions, half_sitting_q, load_pinocchio_model)
from hrp2_description.joint_names import JOINT_NAMES

PAPER_H_MAX_50MM = 0.2421


@pytest.fixture(scope='module')
def db():
    return FeasibilityDatabase.load()


def test_reduced_case_with_known_optimum():
    """Tallest box of depth 0.2 under the line z = 0.5 - 0.5 x: h* = 0.4 at x0 = 0."""
    line = [(0.0, 0.5), (1.0, 0.0), (1.0, -0.001), (0.0, 0.499)]  # thin CCW sliver
    line = line[::-1] if (line[1][0] - line[0][0]) * (line[2][1] - line[0][1]) < 0 else line
    w = 0.2

    def constraints(x):
        box = rectangle((x[1] + w / 2, x[0] / 2), w / 2, max(x[0], 1e-6) / 2)
        return np.array([polygon_separation(box, line)])
    best, converged = solve_multistart(
        lambda x: -x[0], constraints, [(0.0, 1.0), (0.0, 0.8)],
        np.array([[0.1, 0.3], [0.05, 0.1], [0.2, 0.5]]), SolverSettings())
    assert converged >= 1
    assert best[0] == pytest.approx(0.4, abs=2e-3)
    assert best[1] == pytest.approx(0.0, abs=5e-3)


def test_sagittal_model_matches_pinocchio():
    m = build_sagittal_model()
    model = load_pinocchio_model()
    data = model.createData()
    q = half_sitting_q(model)
    pin.framesForwardKinematics(model, data, q)
    leg = support_leg(m, 0.0, math.radians(-26), math.radians(50))
    # CoM of the 2-D mass model at half-sitting vs the full 3-D model, relative to the ankle
    ankle = data.oMf[model.getFrameId('l_ankle')].translation
    c3 = pin.centerOfMass(model, data, q)
    c2 = com(m, (leg, leg))
    assert c2[0] == pytest.approx(c3[0] - ankle[0], abs=1e-6)
    assert c2[1] == pytest.approx(c3[2], abs=1e-6)
    assert leg.hip[1] == pytest.approx(q[2], abs=1e-9)
    ik = leg_ik_flat(m, leg.hip, leg.ankle)
    assert (ik.hip_pitch, ik.knee) == pytest.approx((math.radians(-26), math.radians(50)))


@pytest.mark.parametrize('lean', [-1.0, -0.4, 0.5, 1.0])
def test_the_upper_body_lean_moves_the_com_as_pinocchio_says(lean):
    """The sagittal model's CoM with the upper body leaning equals the full 3-D model's with
    those joint angles (waist and legs fixed at half-sitting); the full leans are the
    named postures, and they move the CoM back (-1) and forward (+1) by at least 30 mm."""
    m = build_sagittal_model()
    model = load_pinocchio_model()
    data = model.createData()
    names = {n: i for i, n in enumerate(JOINT_NAMES)}
    joints = half_sitting_joint_positions()
    angles = lean_angles(lean)[0]
    if abs(lean) == 1.0:
        named = LEAN_BACK if lean < 0 else LEAN_FORWARD
        assert dict(zip(LEAN_JOINTS, angles)) == pytest.approx(named)
    for joint, value in zip(LEAN_JOINTS, angles):
        joints[names[joint]] = value
    q0 = half_sitting_q(model)
    shift3 = (pin.centerOfMass(model, data, configuration(model, joints, q0[:3]))
              - pin.centerOfMass(model, data, q0).copy())
    leg = support_leg(m, 0.0, math.radians(-26), math.radians(50))
    shift2 = np.subtract(com(m, (leg, leg), lean), com(m, (leg, leg)))
    assert shift2[0] == pytest.approx(shift3[0], abs=2e-4)
    assert shift2[1] == pytest.approx(shift3[2], abs=2e-4)
    if abs(lean) == 1.0:
        assert shift3[0] * lean > 0.03


def test_paper_figure(db):
    """The database models the motion the planner executes (quasi-static landing and
    take-off, the control points' gaps, the thigh at most horizontal): it allows less than
    the paper's 242.1 mm at 50 mm depth (the README explains the difference), and the
    paper's executed box, 50 x 150 mm, is feasible."""
    h = db.max_height(0.05)
    assert 0.14 < h < PAPER_H_MAX_50MM
    assert h == pytest.approx(db.db['depths'][5]['h_max'])
    assert db.query(0.05, 0.15).feasible


def test_h_max_does_not_rise_with_depth(db):
    """A deeper box is never easier: h_max is non-increasing in depth (within 1 mm)."""
    h = [r['h_max'] for r in db.db['depths']]
    assert all(b <= a + 1e-3 for a, b in zip(h, h[1:])), h


def _independent_check(row, settings):
    """Re-check an optimum without the optimiser's own constraint code.

    Clearance: dense samples of every link outline vs the obstacle rectangle (numpy).
    CoM: the full 3-D Pinocchio model in each posture (waist upright, legs set by name, the
    upper body's joints at the phase's lean), where the planner holds it: com_bias ahead of
    the rear sole centre while the rear foot supports, behind the front one's while the front
    foot does, midway in double support.
    Limits: the URDF limits of the Pinocchio model; the thigh at most horizontal.
    """
    m = build_sagittal_model()
    model = load_pinocchio_model()
    data = model.createData()
    depth, h, x_o, s = row['depth'], row['h_max'], row['obstacle_distance'], row['step_length']
    lo_x, hi_x = x_o, x_o + depth
    postures = postures_from(row['variables'], depth, m, SolverSettings(**settings))
    assert set(postures) == {'F2', 'A', 'F3', 'L', 'D', 'T', 'G2', 'B', 'G3'}
    worst_clearance = np.inf
    for posture in postures.values():
        for leg in (posture.support, posture.swing):
            for poly in leg_polygons(m, leg).values():
                pts = []
                for i in range(4):
                    a, b = np.array(poly[i]), np.array(poly[(i + 1) % 4])
                    pts += [a + t * (b - a) for t in np.linspace(0, 1, 60)]
                pts = np.array(pts)
                dx = np.maximum(np.maximum(lo_x - pts[:, 0], pts[:, 0] - hi_x), 0)
                dz = np.maximum(pts[:, 1] - h, 0) + np.maximum(-pts[:, 1], 0)
                inside = (pts[:, 0] > lo_x) & (pts[:, 0] < hi_x) & (pts[:, 1] < h)
                dist = np.where(inside, -1.0, np.hypot(dx, dz))
                worst_clearance = min(worst_clearance, dist.min())
    assert worst_clearance >= settings['clearance_margin'] - 2e-3, row['depth']
    names = {n: i for i, n in enumerate(JOINT_NAMES)}
    centre = (m.foot_front - m.foot_back) / 2.0
    rear, front = centre + settings['com_bias'], s + centre - settings['com_bias']
    target = {'F2': rear, 'A': rear, 'F3': rear, 'L': rear, 'D': 0.5 * (rear + front),
              'T': front, 'G2': front, 'B': front, 'G3': front}
    full = SolverSettings(**settings)
    for name, posture in postures.items():
        joints = half_sitting_joint_positions()
        for joint, value in zip(LEAN_JOINTS, lean_angles(moment_lean(name, full))[0]):
            joints[names[joint]] = value
        for side, leg in (('l', posture.support), ('r', posture.swing)):
            assert leg.hip_pitch >= -math.pi / 2 - 1e-6, (row['depth'], name)  # thigh
            for joint, value in (('hip_pitch', leg.hip_pitch), ('knee', leg.knee),
                                 ('ankle_pitch', leg.ankle_pitch)):
                joints[names[f'{side}_{joint}']] = value
                jid = model.getJointId(f'{side}_{joint}')
                q_index = model.idx_qs[jid]
                assert model.lowerPositionLimit[q_index] - 1e-6 <= value
                assert value <= model.upperPositionLimit[q_index] + 1e-6
        hip = posture.support.hip
        q = configuration(model, joints, (hip[0], 0.0, hip[1]))
        c = pin.centerOfMass(model, data, q)
        assert c[0] == pytest.approx(target[name], abs=settings['com_tolerance'] + 1e-4), (
            row['depth'], name)


def test_every_optimum_in_the_database_rechecks(db):
    settings = db.db['metadata']['solver_settings']
    checked = 0
    for row in db.db['depths']:
        if row['variables'] is None:
            continue
        _independent_check(row, settings)
        checked += 1
    assert checked >= 15


def test_queries_and_bad_input(db):
    ok = db.query(0.05, 0.15)
    assert ok.feasible and ok.max_height_for_depth == pytest.approx(db.max_height(0.05))
    assert ok.step_length_vo1 > 0.2 and ok.step_length_vo2 > 0.2
    too_high = db.query(0.05, db.max_height(0.05))
    assert not too_high.feasible and 'margin' in too_high.message
    for depth, height, words in [(float('nan'), 0.1, 'depth is nan'), (-0.1, 0.1, 'depth'),
                                 (0.05, -0.2, 'height'), (0.5, 0.1, 'outside the database')]:
        with pytest.raises(QueryError, match=words):
            db.query(depth, height)


def test_database_for_another_model_is_refused(db):
    with pytest.raises(DatabaseModelMismatch, match='rebuild'):
        FeasibilityDatabase(db.db, expected_model_hash='0' * 64)


def test_vectorised_legs_match_the_scalar_model():
    import numpy as np
    from feasibility_service.sagittal_model import (
        LEG_BOXES, build_sagittal_model, com, leg_ik, leg_polygons, legs_com, legs_ik,
        legs_polygons, legs_within_limits, within_limits)
    m = build_sagittal_model()
    rng = np.random.default_rng(3)
    n = 200
    hip = np.column_stack([rng.uniform(-0.2, 0.2, n), rng.uniform(0.45, 0.65, n)])
    a1 = np.column_stack([rng.uniform(-0.3, 0.3, n), rng.uniform(0.105, 0.35, n)])
    a2 = np.column_stack([rng.uniform(-0.3, 0.3, n), np.full(n, 0.105)])
    al = rng.uniform(-0.5, 0.9, n)
    v1, v2 = legs_ik(m, hip, a1, al), legs_ik(m, hip, a2, np.zeros(n))
    c = legs_com(m, v1, v2)
    polys = legs_polygons(m, v1, LEG_BOXES)
    limits = legs_within_limits(m, v1)
    checked = 0
    for i in range(n):
        s1 = leg_ik(m, tuple(hip[i]), tuple(a1[i]), al[i])
        s2 = leg_ik(m, tuple(hip[i]), tuple(a2[i]), 0.0)
        assert (s1 is not None) == bool(v1.reachable[i])
        if s1 is None or s2 is None:
            continue
        checked += 1
        assert np.allclose(com(m, (s1, s2)), c[i], atol=1e-12)
        assert within_limits(m, s1) == bool(limits[i])
        for j, name in enumerate(LEG_BOXES):
            assert np.allclose(sorted(map(tuple, np.round(polys[i, j], 12))),
                               sorted(map(tuple, np.round(leg_polygons(m, s1)[name], 12))))
    assert checked > 100


@pytest.mark.parametrize('change, violated', [
    ({'h': +0.03}, 'clearance'),                        # a taller box meets a leg
    ({'L_waist_x': +0.05}, 'L_com'),                    # landing: CoM off the rear foot
    ({'T_waist_x': -0.05}, 'T_com'),                    # take-off: CoM off the front foot
    ({'A_swing_hip': -0.40}, 'A_swing_hip_pitch_lower'),  # thigh above the horizontal
    ({'L_waist_z': -0.12}, 'L_waist_not_too_low'),      # squatting below 0.46 m
    ({'T_waist_z': +0.10}, 'T_waist_not_above_crossing'),
    ({'s': +0.05}, 'reach'),                            # a step longer than the legs span
    ({'x_o': -0.10}, 'rear_toe_gap'),                   # the rear toe closer than x' to the box
    ({'F3_waist_x': -0.08}, 'F3_'),                     # f3 out of reach / CoM off the sole
    ({'B_swing_knee': +0.30}, 'B_arch'),                # the rear foot below its path's arch
    ({'L_reserve_waist_x': +0.05}, 'L_reserve_com'),     # the stretched landing: CoM off
    ({'s': +0.02}, 'T_reserve_'),                       # the take-off 30 mm further
])
def test_each_kind_of_constraint_catches_its_violation(db, change, violated):
    """The optimum at 50 mm depth satisfies every constraint; moving one variable the way
    that breaks one rule of the executed motion is flagged by a constraint of that rule."""
    from feasibility_service.optimisation import INDEX, constraint_values
    m = build_sagittal_model()
    settings = SolverSettings(**db.db['metadata']['solver_settings'])
    row = db.db['depths'][5]
    x = np.array(row['variables'], float)
    assert min(constraint_values(x, row['depth'], m, settings).values()) >= -1e-6
    for name, delta in change.items():
        x[INDEX[name]] += delta
    broken = [k for k, v in constraint_values(x, row['depth'], m, settings).items()
              if v < -1e-4]
    assert any(violated in k for k in broken), broken
