"""Where the robot is when a task starts: CoM, soles, waist and grippers in the world."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np


@dataclasses.dataclass(frozen=True)
class StartState:
    """CoM (3,) [m] and poses (7,: position [m], quaternion x y z w) in the world."""

    com: np.ndarray
    left_sole: np.ndarray
    right_sole: np.ndarray
    waist: np.ndarray
    left_hand: np.ndarray = dataclasses.field(
        default_factory=lambda: np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]))
    right_hand: np.ndarray = dataclasses.field(
        default_factory=lambda: np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]))


@functools.lru_cache(maxsize=1)
def _model():
    from hrp2_description.robot_model import load_pinocchio_model
    return load_pinocchio_model()


def start_state_from_configuration(q: np.ndarray) -> StartState:
    """The :class:`StartState` of a Pinocchio configuration (nq = 37) of the robot model."""
    import pinocchio as pin

    from hrp2_description.robot_model import frame_id
    model = _model()
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    com = pin.centerOfMass(model, data, q)

    def pose(name):
        return pin.SE3ToXYZQUAT(data.oMf[frame_id(model, name)])
    return StartState(com=np.array(com), left_sole=pose('l_sole'), right_sole=pose('r_sole'),
                      waist=pose('base_link'), left_hand=pose('l_gripper'),
                      right_hand=pose('r_gripper'))
