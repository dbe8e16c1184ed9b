"""The one place that owns the joint order and the frame names (DESIGN §4).

Every message carrying joint values (``/joint_states``, ``/joint_commands``) uses
:data:`JOINT_NAMES` in this order; code resolves indices by name once, at start-up.
"""

from __future__ import annotations

LEG_JOINTS = ('hip_yaw', 'hip_roll', 'hip_pitch', 'knee', 'ankle_pitch', 'ankle_roll')
ARM_JOINTS = ('shoulder_pitch', 'shoulder_roll', 'shoulder_yaw', 'elbow', 'wrist_yaw',
              'wrist_pitch', 'hand')

JOINT_NAMES: tuple[str, ...] = (
    *(f'l_{j}' for j in LEG_JOINTS), *(f'r_{j}' for j in LEG_JOINTS),
    'chest_yaw', 'chest_pitch', 'head_yaw', 'head_pitch',
    *(f'l_{j}' for j in ARM_JOINTS), *(f'r_{j}' for j in ARM_JOINTS),
)
assert len(JOINT_NAMES) == 30

FRAME_NAMES: tuple[str, ...] = (
    'base_link', 'l_sole', 'r_sole', 'l_ankle', 'r_ankle', 'l_wrist', 'r_wrist',
    'l_gripper', 'r_gripper', 'chest', 'head',
)
WORLD_FRAME = 'world'


class UnknownName(KeyError):
    """A joint or frame name that the model does not have; lists the valid ones."""

    def __init__(self, kind: str, name: str, valid: tuple[str, ...] | list[str]) -> None:
        super().__init__(f'unknown {kind} {name!r}; valid: {", ".join(valid)}')


def joint_index(name: str) -> int:
    """Position of a joint in :data:`JOINT_NAMES`.

    Raises:
        UnknownName: listing the valid joint names.
    """
    try:
        return JOINT_NAMES.index(name)
    except ValueError:
        raise UnknownName('joint', name, JOINT_NAMES) from None
