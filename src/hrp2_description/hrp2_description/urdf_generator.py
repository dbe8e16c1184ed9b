"""Write ``urdf/hrp2.urdf``: an HRP-2-like humanoid from published figures.

No public HRP-2 model exists. The numbers below are the published ones where a source is
given; the rest (link shapes, the mass split between links, velocity limits) are our
choices, made so that the published whole-body figures come out right. Every link's inertia
is that of its first box with the link's mass (solid box, uniform density); the thigh and
the shank also carry boxes without mass around the knee and the ankle (``joint_cover``).

Sources:
  [K04] K. Kaneko et al., "The Humanoid Robot HRP-2", ICRA 2004: 30 DoF, height 1.54 m,
        mass 58 kg, joint ranges.
  [D]   ../shared/DESIGN.md §4 (figures collected for this project from HRP-2 publications):
        hip offsets, thigh/shank/ankle lengths, sole size, chest/head offsets, arm lengths,
        joint limits, half-sitting posture and CoM height.

Run ``python3 -m hrp2_description.urdf_generator [PATH]`` to rewrite the file; a unit test
checks that the shipped URDF equals the generator's output.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path
from xml.sax.saxutils import escape

DEG = math.pi / 180.0

# --- kinematics [D] ----------------------------------------------------------------------
HIP_Y = 0.095            # hip joints at the waist frame, y = +-0.095 m
THIGH = 0.300            # hip to knee [m]
SHANK = 0.300            # knee to ankle [m]
ANKLE_TO_SOLE = 0.105    # ankle joint to sole [m]
SOLE_FRONT = 0.130       # sole extent ahead of the ankle (d1 of eq. 1) [m]
SOLE_BACK = 0.100        # behind the ankle (d2) [m]
SOLE_INNER = 0.056       # towards the other foot [m]
SOLE_OUTER = 0.075       # away from it [m]
SOLE_THICKNESS = 0.030   # our choice: sole plate box height [m]
CHEST_JOINT = (0.032, 0.0, 0.3507)   # chest yaw joint from the waist [m]
HEAD_JOINT = (-0.007, 0.0, 0.2973)   # head yaw joint from the chest [m]
# Shoulder from the chest: y chosen for an overall width of about 0.62 m [D] (0.25 + the
# 0.06 m upper-arm box on each side), x/z so that the hands reach a 0.35 m box side at 0.62 m.
SHOULDER = (0.008, 0.250, 0.181)
UPPER_ARM = 0.250        # shoulder to elbow [m] [D]
FOREARM = 0.250          # elbow to wrist [m] [D]
WRIST_TO_GRIPPER = 0.110  # wrist to palm centre (our choice) [m]
# Hand box centre inside the forearm axis (our choice) [m]: its palm face 50 mm in, 22.5 mm
# beyond the forearm box's face, so that a palm on a box face keeps the forearm off it (at
# 20 mm the recess was 7.5 mm and the forearms touched the pivot box, unmeasured by the wrist
# sensors).
PALM_INSET = 0.035
# The thigh and shank boxes end 30 mm short of the knee and the ankle (their inertia stays
# that of these boxes); octagons of these half sizes close the joints (our choice: about
# the half width of the links they join) [m].
KNEE_COVER = 0.045
ANKLE_COVER = 0.04

# --- joint limits, degrees, right side; the left side mirrors roll/yaw [D] -------------
LIMITS_RIGHT_DEG = {
    'hip_yaw': (-45, 30), 'hip_roll': (-35, 20), 'hip_pitch': (-125, 42), 'knee': (-2, 150),
    'ankle_pitch': (-75, 42), 'ankle_roll': (-20, 35),
    'shoulder_pitch': (-180, 60), 'shoulder_roll': (-95, 10), 'shoulder_yaw': (-92, 92),
    'elbow': (-137, 2), 'wrist_yaw': (-92, 92), 'wrist_pitch': (-92, 92), 'hand': (-57, 57),
}
LIMITS_CENTRE_DEG = {'chest_yaw': (-45, 45), 'chest_pitch': (-5, 60),
                     'head_yaw': (-45, 45), 'head_pitch': (-30, 45)}
MIRRORED = ('hip_yaw', 'hip_roll', 'ankle_roll', 'shoulder_roll', 'shoulder_yaw', 'wrist_yaw')
EFFORT = 300.0     # N*m, the servo torque limit used in the sim (DESIGN §6)
VELOCITY = 6.0     # rad/s, our choice (HRP-2's are not published)

# --- masses [kg]: total 58 kg [K04]; split chosen to put the half-sitting CoM at 0.8077 m
MASS = {
    'base_link': 10.0, 'hip_yaw': 1.0, 'hip_roll': 1.0, 'thigh': 3.5, 'shank': 2.2,
    'ankle_pitch': 0.4, 'foot': 0.8, 'sole': 0.4,
    'chest_yaw': 1.0, 'chest': 15.9, 'head_yaw': 0.3, 'head': 1.2,
    'shoulder_pitch': 1.0, 'shoulder_roll': 0.8, 'upper_arm': 1.6, 'forearm': 1.0,
    'wrist_yaw': 0.4, 'hand': 0.5, 'finger': 0.2,
}
# Chest box centre above the chest joint [m]: the free parameter that sets the CoM height.
CHEST_BOX_Z = 0.190

HALF_SITTING_DEG = {
    'hip_yaw': 0.0, 'hip_roll': 0.0, 'hip_pitch': -26.0, 'knee': 50.0, 'ankle_pitch': -24.0,
    'ankle_roll': 0.0, 'chest_yaw': 0.0, 'chest_pitch': 0.0, 'head_yaw': 0.0,
    'head_pitch': 0.0, 'shoulder_pitch': 15.0, 'shoulder_roll': -10.0, 'shoulder_yaw': 0.0,
    'elbow': -30.0, 'wrist_yaw': 0.0, 'wrist_pitch': 0.0, 'hand': 0.0,
}  # legs [D]; arms: HRP-2's usual half-sitting arm posture (right side; left mirrored)


@dataclasses.dataclass(frozen=True)
class Cover:
    """An extra collision box of a link (no mass): size, centre, pitch about y [rad]."""

    size: tuple[float, float, float]
    centre: tuple[float, float, float]
    pitch: float = 0.0


@dataclasses.dataclass
class Link:
    """A link with one box for collision, visual and inertia, and extra collision boxes
    (``covers``) that close the gaps the boxes leave at the joints."""

    name: str
    mass: float
    size: tuple[float, float, float]
    centre: tuple[float, float, float]
    collide: bool = True
    covers: tuple[Cover, ...] = ()


def joint_cover(half: float, width: float, z: float) -> tuple[Cover, Cover]:
    """Two boxes, square in the sagittal plane (side 2 ``half``), one turned by 45 deg: an
    octagon around a pitch joint ``z`` below the link frame (circumradius 1.08 ``half``), so
    that the knee and ankle are solid at every bend, as the real joints are."""
    size = (2.0 * half, width, 2.0 * half)
    return (Cover(size, (0.0, 0.0, z)), Cover(size, (0.0, 0.0, z), math.pi / 4.0))


@dataclasses.dataclass
class Joint:
    """A revolute or fixed joint."""

    name: str
    parent: str
    child: str
    origin: tuple[float, float, float]
    axis: tuple[float, float, float] | None = None   # None: fixed
    limit_deg: tuple[float, float] | None = None


def _fmt(values) -> str:
    return ' '.join(f'{v:.6g}' for v in values)


def _box_inertia(mass: float, size: tuple[float, float, float]) -> tuple[float, float, float]:
    x, y, z = size
    return (mass * (y * y + z * z) / 12.0, mass * (x * x + z * z) / 12.0,
            mass * (x * x + y * y) / 12.0)


def _limits(side: str, joint: str) -> tuple[float, float]:
    lo, hi = LIMITS_RIGHT_DEG[joint]
    if side == 'l' and joint in MIRRORED:
        lo, hi = -hi, -lo
    return lo, hi


def half_sitting_deg(side: str, joint: str) -> float:
    """Half-sitting angle of a joint [deg]; the left side mirrors roll/yaw."""
    value = HALF_SITTING_DEG[joint]
    return -value if side == 'l' and joint in MIRRORED else value


def build() -> tuple[list[Link], list[Joint]]:
    """All links and joints of the robot."""
    links = [Link('base_link', MASS['base_link'], (0.20, 0.26, 0.16), (0.0, 0.0, 0.03))]
    joints: list[Joint] = []
    for side, sign in (('l', 1.0), ('r', -1.0)):
        sole_y = sign * (SOLE_OUTER - SOLE_INNER) / 2.0
        sole_x = (SOLE_FRONT - SOLE_BACK) / 2.0
        leg = [
            ('hip_yaw', 'hip_yaw_link', (0.0, sign * HIP_Y, 0.0), (0, 0, 1),
             MASS['hip_yaw'], (0.07, 0.07, 0.05), (0.0, 0.0, 0.0), False),
            ('hip_roll', 'hip_roll_link', (0.0, 0.0, 0.0), (1, 0, 0),
             MASS['hip_roll'], (0.08, 0.08, 0.06), (0.0, 0.0, -0.02), False),
            ('hip_pitch', 'thigh_link', (0.0, 0.0, 0.0), (0, 1, 0),
             MASS['thigh'], (0.10, 0.10, 0.24), (0.0, 0.0, -THIGH / 2.0), True),
            ('knee', 'shank_link', (0.0, 0.0, -THIGH), (0, 1, 0),
             MASS['shank'], (0.09, 0.09, 0.24), (0.0, 0.0, -SHANK / 2.0), True),
            ('ankle_pitch', 'ankle_pitch_link', (0.0, 0.0, -SHANK), (0, 1, 0),
             MASS['ankle_pitch'], (0.05, 0.05, 0.05), (0.0, 0.0, 0.0), False),
            ('ankle_roll', 'foot_link', (0.0, 0.0, 0.0), (1, 0, 0),
             MASS['foot'], (0.12, 0.09, 0.06),
             (0.0, 0.0, -ANKLE_TO_SOLE + SOLE_THICKNESS + 0.03), True),
        ]
        covers = {'thigh_link': joint_cover(KNEE_COVER, 0.10, -THIGH),
                  'shank_link': joint_cover(ANKLE_COVER, 0.09, -SHANK)}
        parent = 'base_link'
        for jname, lname, origin, axis, mass, size, centre, collide in leg:
            links.append(Link(f'{side}_{lname}', mass, size, centre, collide,
                              covers.get(lname, ())))
            joints.append(Joint(f'{side}_{jname}', parent, f'{side}_{lname}', origin, axis,
                                _limits(side, jname)))
            parent = f'{side}_{lname}'
        # sole plate: a fixed child at the sole, carrying the contact box (feet are sole boxes)
        links.append(Link(f'{side}_sole', MASS['sole'],
                          (SOLE_FRONT + SOLE_BACK, SOLE_INNER + SOLE_OUTER, SOLE_THICKNESS),
                          (sole_x, sole_y, SOLE_THICKNESS / 2.0)))
        joints.append(Joint(f'{side}_sole_fixed', parent, f'{side}_sole',
                            (0.0, 0.0, -ANKLE_TO_SOLE)))
        links.append(Link(f'{side}_ankle', 0.0, (0, 0, 0), (0, 0, 0), False))
        joints.append(Joint(f'{side}_ankle_fixed', parent, f'{side}_ankle', (0.0, 0.0, 0.0)))

    links += [
        Link('chest_yaw_link', MASS['chest_yaw'], (0.08, 0.08, 0.06), (0.0, 0.0, 0.0), False),
        Link('chest_link', MASS['chest'], (0.24, 0.34, 0.32), (-0.02, 0.0, CHEST_BOX_Z)),
        Link('head_yaw_link', MASS['head_yaw'], (0.06, 0.06, 0.05), (0.0, 0.0, 0.0), False),
        # head box top 0.187 m above the head joint: 1.54 m standing height with straight legs
        Link('head_link', MASS['head'], (0.17, 0.15, 0.20), (0.01, 0.0, 0.087)),
        Link('chest', 0.0, (0, 0, 0), (0, 0, 0), False),
        Link('head', 0.0, (0, 0, 0), (0, 0, 0), False),
    ]
    joints += [
        Joint('chest_yaw', 'base_link', 'chest_yaw_link', CHEST_JOINT, (0, 0, 1),
              LIMITS_CENTRE_DEG['chest_yaw']),
        Joint('chest_pitch', 'chest_yaw_link', 'chest_link', (0.0, 0.0, 0.0), (0, 1, 0),
              LIMITS_CENTRE_DEG['chest_pitch']),
        Joint('head_yaw', 'chest_link', 'head_yaw_link', HEAD_JOINT, (0, 0, 1),
              LIMITS_CENTRE_DEG['head_yaw']),
        Joint('head_pitch', 'head_yaw_link', 'head_link', (0.0, 0.0, 0.0), (0, 1, 0),
              LIMITS_CENTRE_DEG['head_pitch']),
        Joint('chest_fixed', 'chest_link', 'chest', (0.0, 0.0, 0.0)),
        Joint('head_fixed', 'head_link', 'head', (0.0, 0.0, 0.0)),
    ]
    for side, sign in (('l', 1.0), ('r', -1.0)):
        arm = [
            ('shoulder_pitch', 'shoulder_pitch_link',
             (SHOULDER[0], sign * SHOULDER[1], SHOULDER[2]), (0, 1, 0),
             MASS['shoulder_pitch'], (0.08, 0.08, 0.08), (0.0, 0.0, 0.0), False),
            ('shoulder_roll', 'shoulder_roll_link', (0.0, 0.0, 0.0), (1, 0, 0),
             MASS['shoulder_roll'], (0.07, 0.07, 0.07), (0.0, 0.0, -0.03), False),
            ('shoulder_yaw', 'upper_arm_link', (0.0, 0.0, 0.0), (0, 0, 1),
             MASS['upper_arm'], (0.06, 0.06, 0.17), (0.0, 0.0, -UPPER_ARM / 2.0), True),
            ('elbow', 'forearm_link', (0.0, 0.0, -UPPER_ARM), (0, 1, 0),
             MASS['forearm'], (0.055, 0.055, 0.17), (0.0, 0.0, -FOREARM / 2.0), True),
            ('wrist_yaw', 'wrist_yaw_link', (0.0, 0.0, -FOREARM), (0, 0, 1),
             MASS['wrist_yaw'], (0.05, 0.05, 0.04), (0.0, 0.0, 0.0), False),
            ('wrist_pitch', 'hand_link', (0.0, 0.0, 0.0), (0, 1, 0),
             MASS['hand'], (0.06, 0.03, 0.10), (0.0, -sign * PALM_INSET, -WRIST_TO_GRIPPER),
             True),
            ('hand', 'finger_link', (0.0, sign * 0.02, -0.06), (1, 0, 0),
             MASS['finger'], (0.03, 0.02, 0.06), (0.0, 0.0, -0.04), False),
        ]
        parent = 'chest_link'
        for jname, lname, origin, axis, mass, size, centre, collide in arm:
            links.append(Link(f'{side}_{lname}', mass, size, centre, collide))
            joints.append(Joint(f'{side}_{jname}', parent, f'{side}_{lname}', origin, axis,
                                _limits(side, jname)))
            parent = f'{side}_{lname}'
        links.append(Link(f'{side}_wrist', 0.0, (0, 0, 0), (0, 0, 0), False))
        joints.append(Joint(f'{side}_wrist_fixed', f'{side}_wrist_yaw_link', f'{side}_wrist',
                            (0.0, 0.0, 0.0)))
        # gripper frame: palm centre on the inner face of the hand box (grasp normal = -y
        # for the left hand, +y for the right: the hands press towards each other)
        links.append(Link(f'{side}_gripper', 0.0, (0, 0, 0), (0, 0, 0), False))
        joints.append(Joint(f'{side}_gripper_fixed', f'{side}_hand_link', f'{side}_gripper',
                            (0.0, -sign * (PALM_INSET + 0.015), -WRIST_TO_GRIPPER)))
    return links, joints


def to_urdf(links: list[Link], joints: list[Joint]) -> str:
    """Serialise the robot as URDF text."""
    out = ['<?xml version="1.0"?>',
           '<!-- Generated by hrp2_description/urdf_generator.py; do not edit by hand. -->',
           '<!-- HRP-2-like humanoid from published figures (Kaneko et al., ICRA 2004; '
           'DESIGN.md section 4). -->',
           '<robot name="hrp2">']
    for link in links:
        out.append(f'  <link name="{escape(link.name)}">')
        if link.mass > 0.0:
            ixx, iyy, izz = _box_inertia(link.mass, link.size)
            out += ['    <inertial>',
                    f'      <origin xyz="{_fmt(link.centre)}" rpy="0 0 0"/>',
                    f'      <mass value="{link.mass:.6g}"/>',
                    f'      <inertia ixx="{ixx:.6g}" ixy="0" ixz="0" iyy="{iyy:.6g}" iyz="0" '
                    f'izz="{izz:.6g}"/>',
                    '    </inertial>']
            geometry = (f'      <origin xyz="{_fmt(link.centre)}" rpy="0 0 0"/>\n'
                        f'      <geometry><box size="{_fmt(link.size)}"/></geometry>')
            covers = [f'      <origin xyz="{_fmt(c.centre)}" rpy="0 {c.pitch:.6f} 0"/>\n'
                      f'      <geometry><box size="{_fmt(c.size)}"/></geometry>'
                      for c in link.covers]
            for g in [geometry] + covers:
                out += ['    <visual>', g, '    </visual>']
            if link.collide:
                for g in [geometry] + covers:
                    out += ['    <collision>', g, '    </collision>']
        out.append('  </link>')
    for joint in joints:
        kind = 'fixed' if joint.axis is None else 'revolute'
        out += [f'  <joint name="{joint.name}" type="{kind}">',
                f'    <parent link="{joint.parent}"/>',
                f'    <child link="{joint.child}"/>',
                f'    <origin xyz="{_fmt(joint.origin)}" rpy="0 0 0"/>']
        if joint.axis is not None:
            lo, hi = joint.limit_deg
            out += [f'    <axis xyz="{_fmt(joint.axis)}"/>',
                    f'    <limit lower="{lo * DEG:.6f}" upper="{hi * DEG:.6f}" '
                    f'effort="{EFFORT:g}" velocity="{VELOCITY:g}"/>']
        out.append('  </joint>')
    out.append('</robot>')
    return '\n'.join(out) + '\n'


def generate() -> str:
    """The URDF text of the robot."""
    return to_urdf(*build())


def main() -> None:
    """Write the URDF to the path given (default: the package's urdf/hrp2.urdf in src)."""
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else (
        Path(__file__).resolve().parents[1] / 'urdf' / 'hrp2.urdf')
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(generate())
    print(f'wrote {path}')


if __name__ == '__main__':
    main()
