"""The MuJoCo scene, built from the same URDF (``mujoco.MjSpec``) plus world elements.

Added to the URDF robot: a free joint at ``base_link``, the floor, a position servo per
joint (named like its joint), 6-axis F/T sensors at both ankles and wrists, an IMU in the
waist, and per scenario a rigid box obstacle or a free box object. Robot geoms collide with
the world; among themselves only the left leg with the right one (contype/conaffinity).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hrp2_description.joint_names import JOINT_NAMES
from hrp2_description.robot_model import robot_geometry, urdf_text

SCENARIOS = ('stand', 'stepover', 'pivot')
PHYSICS_DT = 0.001          # [s] physics step (DESIGN §6)
SERVO_KP = 3000.0           # [N*m/rad] position servo stiffness, seen to hold the robot (DESIGN §6)
SERVO_KV = 60.0             # [N*m*s/rad] servo damping (DESIGN §6)
TORQUE_LIMIT = 300.0        # [N*m] servo torque limit (DESIGN §6)
ARMATURE = 0.1              # [kg*m^2] reflected rotor inertia; keeps the light links of a
                            # 3000 N*m/rad servo stable at 1 ms (HRP-2's are not published)
FLOOR_FRICTION = 1.0
HAND_FRICTION = 1.0         # palm-box: 2 x 25 N x 1.0 holds the 3 kg box (29.4 N) with margin
OBJECT_FLOOR_FRICTION = 0.8
# Stiffer contacts for hands and the object than MuJoCo's default solref (0.02 s, 1): with the
# default a 25 N squeeze sank the palm ~7 cm into the box (effective stiffness ~300 N/m).
GRASP_SOLREF = (0.004, 1.0)   # (time constant [s], damping ratio); >= 2 physics steps
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 2, 1   # robot geoms touch the world, not each other
WORLD_CONTYPE, WORLD_CONAFFINITY = 1, 3
LEG_BIT = 4     # ... except the two legs: left legs have it in contype, right in conaffinity
LEG_BODIES = ('thigh_link', 'shank_link', 'foot_link', 'sole')

FT_SITES = {'l_ankle': 'l_sole', 'r_ankle': 'r_sole',
            'l_wrist': 'l_hand_link', 'r_wrist': 'r_hand_link'}
SOLE_GEOMS = ('l_sole_collision', 'r_sole_collision')
IMU_SITE = 'imu'
# Valid (low, high) of each scene value [m, kg, rad]: the sim's parameters and /sim/reset
# both check these (a box 1e300 m deep or a 1e6 kg object is a request, not a world)
OBSTACLE_RANGES = {'depth': (0.005, 1.0), 'height': (0.005, 1.0), 'width': (0.01, 3.0),
                   'x': (0.15, 5.0), 'y': (-2.0, 2.0), 'yaw': (-np.pi, np.pi)}
OBJECT_RANGES = {'width': (0.05, 1.0), 'depth': (0.05, 1.0), 'height': (0.1, 2.0),
                 'mass': (0.1, 50.0), 'x': (0.15, 5.0), 'y': (-2.0, 2.0),
                 'yaw': (-np.pi, np.pi)}
# Every box's footprint must lie ahead of this x [m]: the soles end at 0.139 m in half-sitting
# (ankle x 0.009 + 0.130 sole front); a box placed over the feet would throw the robot
CLEAR_OF_TOES_X = 0.16


@dataclasses.dataclass(frozen=True)
class ObstacleSpec:
    """A rigid box on the floor; the pose is the centre of its bottom face [m, rad]."""

    depth: float = 0.05     # along x
    height: float = 0.15
    width: float = 0.60     # along y
    x: float = 0.40
    y: float = 0.0
    yaw: float = 0.0


@dataclasses.dataclass(frozen=True)
class ObjectSpec:
    """A free box for pivoting; pose = centre of its bottom face [m, rad], mass [kg]."""

    width: float = 0.35     # along y (between the hands)
    depth: float = 0.20     # along x
    height: float = 1.20
    mass: float = 3.0
    x: float = 0.32
    y: float = 0.0
    yaw: float = 0.0
    fixed: bool = False     # welded to the world (controller tests)


@dataclasses.dataclass(frozen=True)
class SceneSpec:
    """What to put in the world."""

    scenario: str = 'stand'
    obstacle: ObstacleSpec | None = None
    object: ObjectSpec | None = None


class SceneError(ValueError):
    """Invalid scene request (unknown scenario, bad sizes)."""


def default_scene(scenario: str) -> SceneSpec:
    """The scene of a scenario with the default obstacle/object.

    Raises:
        SceneError: for an unknown scenario, listing the valid ones.
    """
    if scenario == 'stand':
        return SceneSpec('stand')
    if scenario == 'stepover':
        return SceneSpec('stepover', obstacle=ObstacleSpec())
    if scenario == 'pivot':
        return SceneSpec('pivot', object=ObjectSpec())
    raise SceneError(f'unknown scenario {scenario!r}; valid: {", ".join(SCENARIOS)}')


def validate_scene(spec: SceneSpec) -> None:
    """Reject NaN, values outside ``OBSTACLE_RANGES``/``OBJECT_RANGES``, a box over the feet,
    a missing obstacle/object.

    Raises:
        SceneError: saying which value is wrong and its valid range.
    """
    if spec.scenario not in SCENARIOS:
        raise SceneError(f'unknown scenario {spec.scenario!r}; valid: {", ".join(SCENARIOS)}')
    for label, item, ranges in (('obstacle', spec.obstacle, OBSTACLE_RANGES),
                                ('object', spec.object, OBJECT_RANGES)):
        if item is None:
            continue
        for field in dataclasses.fields(item):
            value = getattr(item, field.name)
            if isinstance(value, float) and not np.isfinite(value):
                raise SceneError(f'{label}.{field.name} is {value}; it must be finite')
            low, high = ranges.get(field.name, (-np.inf, np.inf))
            if not low <= value <= high:
                raise SceneError(f'{label}.{field.name} = {value:g}; valid: {low:g} to '
                                 f'{high:g}')
        near = item.x - footprint_half_extent_x(item.depth, item.width, item.yaw)
        if near < CLEAR_OF_TOES_X:
            raise SceneError(f'the {label} reaches back to x = {near:.3f} m, over the feet; '
                             f'its footprint must start at x >= {CLEAR_OF_TOES_X} m')
    if spec.scenario == 'stepover' and spec.obstacle is None:
        raise SceneError('scenario stepover needs an obstacle')
    if spec.scenario == 'pivot' and spec.object is None:
        raise SceneError('scenario pivot needs an object')


def footprint_half_extent_x(depth: float, width: float, yaw: float) -> float:
    """How far a box's footprint (``depth`` along its x, ``width`` along its y, turned by
    ``yaw``) reaches along world x from its centre [m]."""
    return 0.5 * (depth * abs(np.cos(yaw)) + width * abs(np.sin(yaw)))


def _yaw_wxyz(yaw: float) -> list[float]:
    return [float(np.cos(yaw / 2.0)), 0.0, 0.0, float(np.sin(yaw / 2.0))]


def build_mujoco_spec(spec: SceneSpec):
    """The ``mujoco.MjSpec`` of a scene (not compiled)."""
    import mujoco
    validate_scene(spec)
    urdf = urdf_text().replace(
        '<robot name="hrp2">',
        '<robot name="hrp2"><mujoco><compiler fusestatic="false" discardvisual="true" '
        'angle="radian"/></mujoco>', 1)
    ms = mujoco.MjSpec.from_string(urdf)
    ms.option.timestep = PHYSICS_DT
    ms.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    geometry = robot_geometry()

    count: dict[str, int] = {}
    for geom in ms.geoms:
        body = geom.parent.name
        n = count[body] = count.get(body, -1) + 1      # a link's joint covers: _1, _2
        geom.name = f'{body}_collision' + (f'_{n}' if n else '')
        geom.contype, geom.conaffinity = ROBOT_CONTYPE, ROBOT_CONAFFINITY
        if body[2:] in LEG_BODIES:
            if body.startswith('l_'):
                geom.contype |= LEG_BIT
            else:
                geom.conaffinity |= LEG_BIT
        geom.friction = [HAND_FRICTION if 'hand' in body else FLOOR_FRICTION, 0.005, 0.0001]
        if 'hand' in body:
            geom.solref = list(GRASP_SOLREF)

    base = ms.body('base_link')
    base.add_freejoint(name='base_free')
    base.add_site(name=IMU_SITE, pos=[0.0, 0.0, 0.0])
    for name, body in FT_SITES.items():
        pos = [0.0, 0.0, geometry.ankle_to_sole] if 'ankle' in name else [0.0, 0.0, 0.0]
        ms.body(body).add_site(name=f'{name}_ft', pos=pos)
        ms.add_sensor(name=f'{name}_force', type=mujoco.mjtSensor.mjSENS_FORCE,
                      objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f'{name}_ft')
        ms.add_sensor(name=f'{name}_torque', type=mujoco.mjtSensor.mjSENS_TORQUE,
                      objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f'{name}_ft')
    for kind, stype in (('gyro', mujoco.mjtSensor.mjSENS_GYRO),
                        ('accelerometer', mujoco.mjtSensor.mjSENS_ACCELEROMETER),
                        ('orientation', mujoco.mjtSensor.mjSENS_FRAMEQUAT)):
        ms.add_sensor(name=f'imu_{kind}', type=stype, objtype=mujoco.mjtObj.mjOBJ_SITE,
                      objname=IMU_SITE)

    for name in JOINT_NAMES:
        joint = ms.joint(name)
        joint.armature = ARMATURE
        act = ms.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=SERVO_KP, kv=SERVO_KV)
        act.forcelimited = True
        act.forcerange = [-TORQUE_LIMIT, TORQUE_LIMIT]
        act.ctrllimited = True
        act.ctrlrange = joint.range

    world = ms.worldbody
    world.add_geom(name='floor', type=mujoco.mjtGeom.mjGEOM_PLANE, size=[10.0, 10.0, 0.1],
                   contype=WORLD_CONTYPE, conaffinity=WORLD_CONAFFINITY,
                   friction=[FLOOR_FRICTION, 0.005, 0.0001])
    world.add_light(name='sun', pos=[0.0, 0.0, 4.0], dir=[0.0, 0.0, -1.0])
    if spec.obstacle is not None:
        o = spec.obstacle
        body = world.add_body(name='obstacle', pos=[o.x, o.y, o.height / 2.0],
                              quat=_yaw_wxyz(o.yaw))
        body.add_geom(name='obstacle', type=mujoco.mjtGeom.mjGEOM_BOX,
                      size=[o.depth / 2.0, o.width / 2.0, o.height / 2.0],
                      contype=WORLD_CONTYPE, conaffinity=WORLD_CONAFFINITY, rgba=[0.8, 0.2, 0.2, 1])
    if spec.object is not None:
        b = spec.object
        body = world.add_body(name='object', pos=[b.x, b.y, b.height / 2.0],
                              quat=_yaw_wxyz(b.yaw))
        if not b.fixed:
            body.add_freejoint(name='object_free')
        body.add_geom(name='object', type=mujoco.mjtGeom.mjGEOM_BOX,
                      size=[b.depth / 2.0, b.width / 2.0, b.height / 2.0], mass=b.mass,
                      contype=WORLD_CONTYPE, conaffinity=WORLD_CONAFFINITY,
                      friction=[OBJECT_FLOOR_FRICTION, 0.005, 0.0001], rgba=[0.6, 0.5, 0.3, 1],
                      solref=list(GRASP_SOLREF))
    return ms


def build_mujoco_scene(spec: SceneSpec | None = None):
    """Compile the MuJoCo model of a scene (default: ``stand``).

    Returns:
        ``mujoco.MjModel``.
    """
    return build_mujoco_spec(spec or default_scene('stand')).compile()
