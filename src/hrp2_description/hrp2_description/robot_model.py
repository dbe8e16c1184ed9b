"""The robot model: URDF location, Pinocchio loader, half-sitting, geometry read from the URDF.

Conventions (pinocchio/tsid): ``model`` is constant, ``data`` is scratch; ``q`` has nq = 37
(free-flyer position, quaternion x y z w, then the 30 joints in Pinocchio's order), ``v`` has
nv = 36. Use :func:`joint_q_indices` to map :data:`JOINT_NAMES` order to ``q``.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from hrp2_description.joint_names import FRAME_NAMES, JOINT_NAMES, UnknownName
from hrp2_description.urdf_generator import half_sitting_deg

PACKAGE = 'hrp2_description'


def urdf_path() -> Path:
    """Path of ``hrp2.urdf``: the installed share directory, else the source tree."""
    try:
        from ament_index_python.packages import get_package_share_directory
        path = Path(get_package_share_directory(PACKAGE)) / 'urdf' / 'hrp2.urdf'
        if path.is_file():
            return path
    except (ImportError, LookupError, ValueError):
        pass
    path = Path(__file__).resolve().parents[1] / 'urdf' / 'hrp2.urdf'
    if not path.is_file():
        raise FileNotFoundError(f'hrp2.urdf not found (looked in the {PACKAGE} share '
                                f'directory and at {path}); build the workspace')
    return path


@functools.lru_cache(maxsize=1)
def urdf_text() -> str:
    """Contents of the URDF."""
    return urdf_path().read_text()


def urdf_hash() -> str:
    """SHA-256 of the URDF text: identifies the model databases were computed for."""
    return hashlib.sha256(urdf_text().encode()).hexdigest()


def load_pinocchio_model():
    """Pinocchio model of the robot with a free-flyer root joint at ``base_link``."""
    import pinocchio as pin
    return pin.buildModelFromXML(urdf_text(), pin.JointModelFreeFlyer())


def half_sitting_joint_positions() -> np.ndarray:
    """The 30 half-sitting joint angles [rad] in :data:`JOINT_NAMES` order."""
    values = []
    for name in JOINT_NAMES:
        side, joint = (name[0], name[2:]) if name[:2] in ('l_', 'r_') else ('', name)
        values.append(math.radians(half_sitting_deg(side, joint)))
    return np.array(values)


def joint_q_indices(model) -> np.ndarray:
    """Index in Pinocchio's ``q`` of each joint of :data:`JOINT_NAMES` (fails early)."""
    indices = []
    for name in JOINT_NAMES:
        if not model.existJointName(name):
            raise UnknownName('joint', name, list(model.names)[1:])
        indices.append(model.idx_qs[model.getJointId(name)])
    return np.array(indices)


def joint_v_indices(model) -> np.ndarray:
    """Index in Pinocchio's ``v`` of each joint of :data:`JOINT_NAMES`."""
    return np.array([model.idx_vs[model.getJointId(name)] for name in JOINT_NAMES])


def frame_id(model, name: str) -> int:
    """Frame id by name, failing with the list of valid names."""
    if not model.existFrame(name):
        raise UnknownName('frame', name, FRAME_NAMES)
    return model.getFrameId(name)


def configuration(model, joint_positions, base_position=(0.0, 0.0, 0.0),
                  base_quat_xyzw=(0.0, 0.0, 0.0, 1.0)) -> np.ndarray:
    """Pinocchio ``q`` from base pose and joint angles in :data:`JOINT_NAMES` order."""
    neutral, q_index = _configuration_layout(model)
    q = neutral.copy()
    q[0:3] = base_position
    q[3:7] = base_quat_xyzw
    q[q_index] = joint_positions
    return q


# id(model) -> (model, neutral q, joint_q_indices); the model is kept so that its id is not
# reused while cached. The controller calls configuration() every tick: the lookups by name
# cost 36 µs of its 0.8 ms.
_LAYOUTS: dict[int, tuple[object, np.ndarray, np.ndarray]] = {}


def _configuration_layout(model) -> tuple[np.ndarray, np.ndarray]:
    hit = _LAYOUTS.get(id(model))
    if hit is None:
        import pinocchio as pin
        hit = _LAYOUTS[id(model)] = (model, pin.neutral(model), joint_q_indices(model))
    return hit[1], hit[2]


def half_sitting_q(model) -> np.ndarray:
    """Half-sitting with the base above the world origin and both soles on the floor z = 0."""
    import pinocchio as pin
    q = configuration(model, half_sitting_joint_positions())
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    q[2] = -data.oMf[frame_id(model, 'l_sole')].translation[2]
    return q


@dataclasses.dataclass(frozen=True)
class RobotGeometry:
    """Leg and foot dimensions read from the URDF [m]."""

    hip_offset_y: float      # hip joints from the waist frame, lateral
    thigh_length: float      # hip to knee
    shank_length: float      # knee to ankle
    ankle_to_sole: float     # ankle joint to sole
    foot_front: float        # sole ahead of the ankle (d1 of eq. 1)
    foot_back: float         # sole behind the ankle (d2)
    foot_inner: float        # sole towards the other foot
    foot_outer: float        # sole away from it
    sole_thickness: float    # height of the sole contact box
    total_mass: float        # [kg]
    chest_joint: tuple[float, float, float]   # chest yaw joint from the waist frame
    chest_to_shoulder: float  # chest joint to either shoulder joint (distance)
    arm_reach: float         # shoulder to palm centre, arm stretched (upper arm, forearm,
                             # wrist to gripper)


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.split()]


def robot_geometry() -> RobotGeometry:
    """Read the leg and foot geometry from the URDF (no copied constants)."""
    root = ET.fromstring(urdf_text())
    joints = {j.get('name'): j for j in root.findall('joint')}
    links = {link.get('name'): link for link in root.findall('link')}

    def origin(joint: str) -> list[float]:
        return _floats(joints[joint].find('origin').get('xyz'))

    sole = links['l_sole'].find('collision')
    size = _floats(sole.find('geometry/box').get('size'))
    centre = _floats(sole.find('origin').get('xyz'))
    mass = sum(float(m.get('value')) for m in root.iter('mass'))
    return RobotGeometry(
        hip_offset_y=abs(origin('l_hip_yaw')[1]),
        thigh_length=abs(origin('l_knee')[2]),
        shank_length=abs(origin('l_ankle_pitch')[2]),
        ankle_to_sole=abs(origin('l_sole_fixed')[2]),
        foot_front=centre[0] + size[0] / 2.0,
        foot_back=size[0] / 2.0 - centre[0],
        foot_inner=size[1] / 2.0 - centre[1],
        foot_outer=centre[1] + size[1] / 2.0,
        sole_thickness=size[2],
        total_mass=mass,
        chest_joint=tuple(origin('chest_yaw')),
        chest_to_shoulder=float(np.linalg.norm(origin('l_shoulder_pitch'))),
        arm_reach=float(abs(origin('l_elbow')[2]) + abs(origin('l_wrist_yaw')[2])
                        + np.linalg.norm(origin('l_gripper_fixed'))),
    )


def link_collision_boxes(link: str) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Every collision box of a link in the URDF: (full size, centre in the link frame [m],
    pitch about the link's y axis [rad]), the link's own box first, then the boxes that
    cover its joint (see ``urdf_generator.joint_cover``).

    Raises:
        UnknownName: the link has no collision box; lists the links that do.
    """
    root = ET.fromstring(urdf_text())
    boxes = {}
    for node in root.findall('link'):
        found = [(np.array(_floats(c.find('geometry/box').get('size'))),
                  np.array(_floats(c.find('origin').get('xyz'))),
                  _floats(c.find('origin').get('rpy', '0 0 0'))[1])
                 for c in node.findall('collision') if c.find('geometry/box') is not None]
        if found:
            boxes[node.get('name')] = found
    if link not in boxes:
        raise UnknownName('link with a collision box', link, sorted(boxes))
    return boxes[link]


def link_collision_box(link: str) -> tuple[np.ndarray, np.ndarray]:
    """(full size, centre in the link frame) of a link's own collision box [m].

    Raises:
        UnknownName: the link has no collision box; lists the links that do.
    """
    size, centre, _ = link_collision_boxes(link)[0]
    return size, centre


@functools.lru_cache(maxsize=None)
def joint_limits(name: str) -> tuple[float, float]:
    """(lower, upper) limit of a joint from the URDF [rad]."""
    root = ET.fromstring(urdf_text())
    for joint in root.findall('joint'):
        if joint.get('name') == name and joint.find('limit') is not None:
            limit = joint.find('limit')
            return float(limit.get('lower')), float(limit.get('upper'))
    raise UnknownName('joint', name, JOINT_NAMES)
