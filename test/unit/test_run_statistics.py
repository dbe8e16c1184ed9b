"""The CoM margin measured from a bag: the recorded pose and the sim's sole-floor contacts."""

import numpy as np
import pinocchio as pin
import pytest
from hrp2_interfaces.msg import Contact, ContactArray
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from hrp2_description.joint_names import JOINT_NAMES
from hrp2_description.robot_model import half_sitting_q, joint_q_indices, load_pinocchio_model, \
    robot_geometry
from hrp2_tasks.run_statistics import CORNER_TOLERANCE_M, measured_com_margin


def _bag(inner_lift: float, contacts_at: list) -> dict:
    """One recorded instant: half-sitting on the floor with the left ankle rolled so that
    the left sole's inner edge is ``inner_lift`` [m] above its outer one; ``contacts_at``:
    the sole-floor points (x, y) the sim reported on the left sole."""
    model = load_pinocchio_model()
    q = half_sitting_q(model)
    g = robot_geometry()
    roll = np.arcsin(inner_lift / (g.foot_inner + g.foot_outer))
    joints = q[joint_q_indices(model)].copy()
    joints[JOINT_NAMES.index('l_ankle_roll')] -= roll
    js = JointState(name=list(JOINT_NAMES), position=[float(v) for v in joints])
    od = Odometry()
    p, o = od.pose.pose.position, od.pose.pose.orientation
    p.x, p.y, p.z = map(float, q[:3])
    o.x, o.y, o.z, o.w = map(float, q[3:7])
    contacts = ContactArray(contacts=[Contact(geom1='floor', geom2='l_sole_collision',
                                              kind='sole_floor') for _ in contacts_at])
    for c, (x, y) in zip(contacts.contacts, contacts_at):
        c.position.x, c.position.y = x, y
    return {'/joint_states': [js], '/odom': [od], '/sim/contacts': [contacts]}


def _outer_edge():
    g = robot_geometry()
    model = load_pinocchio_model()
    data = model.createData()
    pin.framesForwardKinematics(model, data, half_sitting_q(model))
    p = data.oMf[model.getFrameId('l_sole')].translation
    return [(p[0] + g.foot_front, p[1] + g.foot_outer), (p[0] - g.foot_back, p[1] + g.foot_outer)]


def _margin(inner_lift: float) -> float:
    return measured_com_margin(_bag(inner_lift, _outer_edge()), every=1)['min_com_margin_m']


def _width() -> float:
    g = robot_geometry()
    return g.foot_inner + g.foot_outer


def test_a_sole_barely_rolled_onto_its_edge_still_supports_with_its_corners():
    """MuJoCo reports only the sunk outer edge; inner corners 0.4 mm up still count: the
    margin is the flat sole's (the CoM of half-sitting lies inward of the left sole)."""
    barely = _margin(0.4 * CORNER_TOLERANCE_M)
    assert barely == pytest.approx(_margin(0.0), abs=0.001)


def test_a_sole_really_rolled_onto_its_edge_supports_on_the_edge_only():
    """Inner corners 5 mm up: the support is the outer edge, a sole width further away (less
    the 4 mm the rolled ankle swings the outer edge inward)."""
    rolled = _margin(5.0 * CORNER_TOLERANCE_M)
    assert rolled == pytest.approx(_margin(0.0) - _width(), abs=0.005)


def test_no_contact_no_support():
    assert measured_com_margin(_bag(0.0, []), every=1)['min_com_margin_m'] is None
