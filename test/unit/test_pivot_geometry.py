"""Pivot geometry (paper §IV) and the pivot plan: vertex fixed, flat at the end, closed-form
displacement, palms on the faces, refusals."""

import math

import numpy as np
import pinocchio as pin
import pytest

from hrp2_description.robot_model import half_sitting_q, load_pinocchio_model
from hrp2_tasks.start_state import start_state_from_configuration
from pivot_manager.pivot_geometry import Box, PivotSequence, displacement, sequences
from pivot_manager.pivot_plan import PivotError, PivotParameters, PivotPlanner, hold_start

DEG = math.pi / 180.0


def paper_box(x=0.32, yaw=0.0):
    return Box.flat(0.35, 0.20, 1.20, x, 0.0, yaw)


@pytest.mark.parametrize('side', ['right', 'left'])
@pytest.mark.parametrize('yaw', [0.0, 10 * DEG])
def test_vertex_stays_and_box_ends_flat(side, yaw):
    box = paper_box(yaw=yaw)
    phi = -15 * DEG if side == 'right' else 15 * DEG
    seq = PivotSequence(box, side, 5 * DEG, phi, 18.4 * DEG)
    v = seq.vertex
    lowest_other = []
    for stage in ('incline', 'rotate', 'lower'):
        for s in np.linspace(0, 1, 11):
            b = seq.box_at(stage, s)
            corners = b.bottom_corners()
            # the contact vertex does not move (1 µm), nothing goes below the floor
            k = int(np.argmin(np.linalg.norm(corners - v, axis=1)))
            assert np.linalg.norm(corners[k] - v) < 1e-6
            assert corners[:, 2].min() > -1e-9
            if stage != 'incline' or s > 0:
                lowest_other.append(np.delete(corners[:, 2], k).min())
    # inclined, everything but v is lifted (a supporting axis)
    assert min(lowest_other[1:-1]) > 1e-4
    end = seq.box_at('lower', 1.0)
    assert end.tilt() < 1e-9                                  # flat again
    closed = seq.end()
    assert np.allclose(end.centre, closed.centre, atol=1e-9)
    assert np.allclose(end.rotation, closed.rotation, atol=1e-9)


def test_inclination_lifts_by_theta():
    box = paper_box()
    seq = PivotSequence(box, 'right', 5 * DEG, -15 * DEG, 18.4 * DEG)
    assert seq.box_at('incline', 1.0).tilt() == pytest.approx(5 * DEG, abs=1e-9)
    # the axis is horizontal, at 18.4 deg to the side edge (box x)
    assert abs(seq.axis[2]) < 1e-12
    assert math.degrees(math.acos(abs(seq.axis @ box.rotation[:, 0]))) == \
        pytest.approx(18.4, abs=1e-9)


def test_displacement_of_two_paper_sequences_matches_hand_computation():
    """Rotation by -15 deg about the near-right corner, then +15 deg about the near-left one,
    worked out by hand for a 0.35 x 0.20 box: centre offsets from the corners."""
    box = paper_box()
    seqs = sequences(box, 2, 15 * DEG, 5 * DEG, 18.4 * DEG)
    c, s = math.cos(15 * DEG), math.sin(15 * DEG)
    # first: about (x-0.1, -0.175): centre offset (0.1, 0.175) rotated by -15 deg
    d1 = np.array([0.1 * c + 0.175 * s - 0.1, -0.1 * s + 0.175 * c - 0.175])
    # second: the near-left corner of the turned box; centre offset (0.1, -0.175) in the box
    # frame, which after +15 deg about it ends with the box square again
    corner = np.array([0.32, 0.0]) + d1 + np.array([-0.1 * c + 0.175 * s, 0.1 * s + 0.175 * c])
    d2_end = corner + np.array([0.1, -0.175])
    got = displacement(box, seqs[-1].end())
    assert got['x'] == pytest.approx(d2_end[0] - 0.32, abs=1e-9)
    assert got['y'] == pytest.approx(d2_end[1], abs=1e-9)
    assert got['yaw'] == pytest.approx(0.0, abs=1e-12)
    assert got['x'] == pytest.approx(0.0906, abs=5e-4)   # 90.6 mm forward


@pytest.fixture(scope='module')
def start():
    return start_state_from_configuration(half_sitting_q(load_pinocchio_model()))


def test_palms_stay_on_the_faces_while_the_box_moves(start):
    planner = PivotPlanner()
    whole = planner.plan(paper_box(), start, PivotParameters(sequences=2), 'p')
    plan = whole.plan
    moving = [k for k, ph in enumerate(plan.phase) if ph in ('incline', 'rotate', 'lower')]
    assert moving
    for k in moving[::25]:
        centre, rot = whole.box_path[k, :3], whole.box_path[k, 3:].reshape(3, 3)
        for arr, sign in ((plan.left_hand, 1.0), (plan.right_hand, -1.0)):
            local = rot.T @ (arr[k, :3] - centre)
            assert local[1] == pytest.approx(sign * 0.175, abs=1e-6)   # on the side face
            assert abs(local[0]) < 0.1 and abs(local[2]) < 0.6          # inside it
    # impedance on wherever the box moves, with the paper's m, c and f_xd
    assert plan.impedance_enabled[moving].all()
    assert np.allclose(plan.impedance_force[moving], 25.0)
    assert np.allclose(plan.impedance_mass[moving], 10.0)
    assert np.allclose(plan.impedance_damping[moving], 300.0)
    # two sequences and nothing after them to step for: the feet stay where the stance put
    # them
    assert whole.steps == []
    assert np.allclose(plan.left_foot[-1], plan.left_foot[plan.phase.index('approach')])


def test_robot_motion_phase_between_sequences_only(start):
    """Four sequences: the box is > D ahead after the second, the robot steps there with
    both feet (by the rigid prediction of two sequences) and not after the fourth."""
    whole = PivotPlanner().plan(paper_box(), start, PivotParameters(sequences=4), 'p')
    plan = whole.plan
    two = whole.boxes[2]
    forward = displacement(whole.boxes[0], two)['x']
    assert forward > PivotParameters().step_trigger
    assert whole.steps == [pytest.approx(forward)]
    for foot in (plan.left_foot, plan.right_foot):
        assert foot[-1, 0] - foot[0, 0] == pytest.approx(forward, abs=1e-9)
    steps = [k for k, ph in enumerate(plan.phase) if ph == 'step']
    lowers = [k for k, ph in enumerate(plan.phase) if ph == 'lower']
    assert lowers[0] < steps[0] and steps[-1] < lowers[-1]    # between the sequences


def test_pieces_continue_where_the_previous_one_holds(start):
    planner = PivotPlanner()
    first, state = planner.begin(paper_box(), start, PivotParameters(), 'p0')
    k = int(round(hold_start(first) / first.dt))
    assert first.phase[k] == 'hold' and first.phase[k - 1] == 'squeeze'
    nxt = planner.sequence(state, paper_box(), 'p1')
    for name in ('com', 'left_foot', 'right_foot', 'left_hand', 'right_hand'):
        assert np.allclose(getattr(nxt, name)[0], getattr(first, name)[-1], atol=1e-12), name


@pytest.mark.parametrize('field,value,words', [
    ('rotation', 50 * DEG, 'rotation angle 50.0 deg; valid'),
    ('rotation', -10 * DEG, 'rotation angle -10.0 deg; valid'),
    ('inclination', 40 * DEG, 'inclination 40.0 deg; valid'),
    ('inclination', float('nan'), 'must be a finite number'),
    ('grasp_height', 1.5, 'grasp height 1.500 m; valid'),
    ('grasp_force', 500.0, 'grasp force 500.0 N; valid'),
    ('sequences', 0, 'sequences = 0; valid'),
    ('axis_angle', 95 * DEG, 'axis angle 95.0 deg; valid'),
])
def test_bad_parameters_are_refused_with_the_range(start, field, value, words):
    import dataclasses
    params = dataclasses.replace(PivotParameters(), **{field: value})
    with pytest.raises(PivotError, match=words.replace('(', r'\(')):
        PivotPlanner().plan(paper_box(), start, params)


@pytest.mark.parametrize('box,words', [
    (Box.flat(0.35, 0.2, 1.2, 1.5, 0.0, 0.0), 'ahead'),
    (Box.flat(0.35, 0.2, 1.2, 0.32, 0.4, 0.0), 'to the side'),
    (Box(0.35, 0.2, 1.2, pin.utils.rpyToMatrix(0.3, 0.0, 0.0), np.array([0.32, 0.0, 0.6])),
     'tilted'),
    (Box.flat(0.9, 0.2, 1.2, 0.32, 0.0, 0.0), 'width'),
])
def test_a_box_out_of_reach_is_refused(start, box, words):
    with pytest.raises(PivotError, match=words):
        PivotPlanner().plan(box, start, PivotParameters())
