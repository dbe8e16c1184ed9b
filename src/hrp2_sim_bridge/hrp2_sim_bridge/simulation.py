"""The ROS-free simulation core: MuJoCo scene, position servos, commands, state, health.

One :meth:`Simulation.step` advances one control period (5 physics steps of 1 ms). Joint
commands are validated (finite, known names, matching lengths) and clamped to the joint
limits; a rejected command leaves the last valid one in force. Divergence (MuJoCo warnings,
non-finite state) stops stepping until :meth:`Simulation.reset`.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import mujoco
import numpy as np

from hrp2_description.joint_names import JOINT_NAMES
from hrp2_description.mujoco_scene import (
    FT_SITES, PHYSICS_DT, SOLE_GEOMS, SceneSpec, build_mujoco_scene, default_scene)
from hrp2_description.quaternion import wxyz_to_xyzw
from hrp2_description.world_constants import CONTROL_PERIOD_S
from hrp2_description.robot_model import half_sitting_joint_positions, load_pinocchio_model, \
    half_sitting_q

CONTROL_PERIOD = CONTROL_PERIOD_S


class CommandError(ValueError):
    """A joint command that cannot be applied (NaN/inf, lengths, unknown names)."""


class SimulationDiverged(RuntimeError):
    """The physics produced warnings or non-finite values; reset to continue."""


@dataclasses.dataclass(frozen=True)
class Wrench:
    """Force [N] and torque [N*m] on the robot through a sensor, in the sensor frame."""

    force: np.ndarray
    torque: np.ndarray


@dataclasses.dataclass(frozen=True)
class ContactInfo:
    """One active contact involving the robot, the obstacle or the object."""

    geom1: str
    geom2: str
    body1: str
    body2: str
    kind: str            # robot_obstacle | robot_object | robot_floor | robot_self | sole_floor |
                         # object_floor
    position: np.ndarray  # world [m]
    distance: float      # [m], negative = penetration
    normal_force: float  # [N]


@dataclasses.dataclass(frozen=True)
class SimState:
    """Everything the bridge publishes for one instant."""

    time: float                       # simulated time [s]
    joint_positions: np.ndarray       # [rad], JOINT_NAMES order
    joint_velocities: np.ndarray      # [rad/s]
    joint_efforts: np.ndarray         # servo torques [N*m]
    base_position: np.ndarray         # world [m]
    base_quat_xyzw: np.ndarray
    base_linear_velocity: np.ndarray  # world frame [m/s]
    base_angular_velocity: np.ndarray  # base frame [rad/s]
    wrenches: dict[str, Wrench]       # 'l_ankle', 'r_ankle', 'l_wrist', 'r_wrist'
    wrench_array: np.ndarray          # the same, (4, 6): force then torque per row
    imu_gyro: np.ndarray              # base frame [rad/s]
    imu_accel: np.ndarray             # base frame [m/s^2], includes gravity reaction
    contacts: list[ContactInfo] | None   # None: not read (``state(with_contacts=False)``)
    object_pose: tuple[np.ndarray, np.ndarray] | None  # (position, quat xyzw) of box centre


@dataclasses.dataclass(frozen=True)
class CommandResult:
    """Outcome of :meth:`Simulation.set_command`."""

    clamped: int  # how many targets were outside the limits and clamped


_JOINT_INDEX = {name: i for i, name in enumerate(JOINT_NAMES)}


@functools.lru_cache(maxsize=256)
def _joint_indices(names: tuple[str, ...]) -> tuple[np.ndarray, list[str]]:
    """JOINT_NAMES index of each name, and the unknown names (cached: a controller sends
    the same names every tick; finding them cost 40 µs of each tick)."""
    unknown = [n for n in names if n not in _JOINT_INDEX]
    return np.array([_JOINT_INDEX.get(n, -1) for n in names]), unknown


class Simulation:
    """A MuJoCo world with the robot standing in half-sitting at the origin.

    Args:
        scene: what to put in the world (default: stand).
    """

    def __init__(self, scene: SceneSpec | None = None) -> None:
        self.steps_per_control = int(round(CONTROL_PERIOD / PHYSICS_DT))
        self._pin_model = load_pinocchio_model()
        self.reset(scene or default_scene('stand'))

    # -- set-up ---------------------------------------------------------------------------
    def reset(self, scene: SceneSpec) -> None:
        """Rebuild the world for ``scene`` and stand the robot in half-sitting.

        Raises:
            hrp2_description.mujoco_scene.SceneError: invalid scene; nothing changes.
        """
        model = build_mujoco_scene(scene)
        self.scene = scene
        self.model = model
        self.data = mujoco.MjData(model)
        self._joint_qpos = np.array([model.joint(n).qposadr[0] for n in JOINT_NAMES])
        self._joint_dof = np.array([model.joint(n).dofadr[0] for n in JOINT_NAMES])
        self._actuator = np.array([model.actuator(n).id for n in JOINT_NAMES])
        self.joint_lower = model.jnt_range[[model.joint(n).id for n in JOINT_NAMES], 0].copy()
        self.joint_upper = model.jnt_range[[model.joint(n).id for n in JOINT_NAMES], 1].copy()
        base = model.joint('base_free')
        self._base_qpos, self._base_dof = base.qposadr[0], base.dofadr[0]
        # every sensor's force then torque, FT_SITES order: one gather per state
        self._wrench_index = np.concatenate([
            np.arange(model.sensor(f'{name}_{part}').adr[0],
                      model.sensor(f'{name}_{part}').adr[0] + 3)
            for name in FT_SITES for part in ('force', 'torque')])
        self._gyro = model.sensor('imu_gyro').adr[0]
        self._accel = model.sensor('imu_accelerometer').adr[0]
        self._object_body = model.body('object').id if scene.object is not None else None
        self._geom_kind = self._classify_geoms()
        self._geom_names = [model.geom(g).name for g in range(model.ngeom)]
        self._box_geoms = np.flatnonzero(model.geom_type == mujoco.mjtGeom.mjGEOM_BOX)
        self._geom_body_names = [model.body(model.geom_bodyid[g]).name
                                 for g in range(model.ngeom)]
        self._pair_kind: dict[tuple[int, int], str | None] = {}
        self.home_joint_positions = half_sitting_joint_positions()
        q = half_sitting_q(self._pin_model)
        self.data.qpos[self._base_qpos:self._base_qpos + 3] = q[0:3]
        self.data.qpos[self._base_qpos + 3:self._base_qpos + 7] = [1.0, 0.0, 0.0, 0.0]
        self.data.qpos[self._joint_qpos] = self.home_joint_positions
        self.data.ctrl[self._actuator] = self.home_joint_positions
        mujoco.mj_forward(self.model, self.data)
        self.diverged = False
        self.divergence_message = ''
        self._warning_counts = np.zeros(len(self.data.warning), dtype=int)

    def _classify_geoms(self) -> list[str]:
        """'robot', 'floor', 'obstacle', 'object' or 'sole' for each geom id."""
        kinds = []
        for gid in range(self.model.ngeom):
            name = self.model.geom(gid).name
            if name in ('floor', 'obstacle', 'object'):
                kinds.append(name)
            elif name in SOLE_GEOMS:
                kinds.append('sole')
            else:
                kinds.append('robot')
        return kinds

    # -- commands ---------------------------------------------------------------------------
    @property
    def command(self) -> np.ndarray:
        """The joint targets in force [rad], JOINT_NAMES order."""
        return self.data.ctrl[self._actuator].copy()

    def set_command(self, names, positions) -> CommandResult:
        """Set joint position targets for the named joints (others keep theirs).

        Raises:
            CommandError: naming the problem; the previous command stays in force.
        """
        names = tuple(names)
        positions = np.asarray(positions, dtype=float)
        if len(names) != len(positions):
            raise CommandError(f'{len(names)} names but {len(positions)} positions')
        if not names:
            raise CommandError('empty command')
        idx, unknown = _joint_indices(names)
        if unknown:
            raise CommandError(f'unknown joint names {unknown}; valid: {", ".join(JOINT_NAMES)}')
        if not np.all(np.isfinite(positions)):
            bad = [n for n, p in zip(names, positions) if not np.isfinite(p)]
            raise CommandError(f'non-finite targets for {bad}')
        clipped = np.clip(positions, self.joint_lower[idx], self.joint_upper[idx])
        self.data.ctrl[self._actuator[idx]] = clipped
        return CommandResult(clamped=int(np.count_nonzero(clipped != positions)))

    # -- stepping -------------------------------------------------------------------------
    def step(self) -> None:
        """Advance one control period.

        Raises:
            SimulationDiverged: MuJoCo warned or the state is not finite (stays diverged).
        """
        if self.diverged:
            raise SimulationDiverged(self.divergence_message)
        mujoco.mj_step(self.model, self.data, nstep=self.steps_per_control)
        counts = self.data.warning.number
        # one sum per array: a NaN or inf anywhere makes it non-finite (cheaper than isfinite)
        if (counts > self._warning_counts).any() or not math.isfinite(
                float(self.data.qpos.sum()) + float(self.data.qvel.sum())):
            new = np.nonzero(counts > self._warning_counts)[0]
            self._warning_counts = counts.copy()
            names = [mujoco.mjtWarning(int(i)).name for i in new]
            self.diverged = True
            self.divergence_message = (
                f'simulation diverged at t = {self.data.time:.3f} s '
                f'({", ".join(names) or "non-finite state"}); call /sim/reset')
            raise SimulationDiverged(self.divergence_message)

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    # -- state ----------------------------------------------------------------------------
    def wrench_array(self) -> np.ndarray:
        """(len(FT_SITES), 6): each sensor's force [N] and torque [N*m] on the robot.

        MuJoCo reports what the parent exerts on the sensor's child body; negated, it is what
        the outer side (sole or hand, and what it touches) exerts on the robot.
        """
        return (-self.data.sensordata[self._wrench_index]).reshape(len(FT_SITES), 6)

    def _contact_kind(self, g1: int, g2: int) -> str | None:
        """What a contact between two geoms is (None: not reported), cached per pair."""
        key = (g1, g2)
        if key not in self._pair_kind:
            k1, k2 = self._geom_kind[g1], self._geom_kind[g2]
            kinds = {k1, k2}
            robotic = kinds & {'robot', 'sole'}
            if robotic and 'obstacle' in kinds:
                kind = 'robot_obstacle'
            elif robotic and 'object' in kinds:
                kind = 'robot_object'
            elif 'robot' in kinds and 'floor' in kinds:
                kind = 'robot_floor'
            elif kinds == {'sole', 'floor'}:
                kind = 'sole_floor'   # the real support: its points span the support polygon
            elif kinds == {'object', 'floor'}:
                kind = 'object_floor'
            elif k1 in ('robot', 'sole') and k2 in ('robot', 'sole'):
                kind = 'robot_self'   # one leg against the other
            else:
                kind = None
            self._pair_kind[key] = kind
        return self._pair_kind[key]

    def contacts(self) -> list[ContactInfo]:
        """Active contacts, classified."""
        result = []
        n = self.data.ncon
        if not n:
            return result
        force = np.zeros(6)
        contact = self.data.contact
        geoms = contact.geom[:n].tolist()
        positions, distances = contact.pos[:n].copy(), contact.dist[:n].tolist()
        for i, (g1, g2) in enumerate(geoms):
            kind = self._contact_kind(g1, g2)
            if kind is None:
                continue
            mujoco.mj_contactForce(self.model, self.data, i, force)
            result.append(ContactInfo(self._geom_names[g1], self._geom_names[g2],
                                      self._geom_body_names[g1], self._geom_body_names[g2],
                                      kind, positions[i], distances[i], float(force[0])))
        return result

    def state(self, with_contacts: bool = True) -> SimState:
        """A snapshot of the world (arrays are copies); without its contacts (None) when
        ``with_contacts`` is False (:meth:`contacts` reads them)."""
        d = self.data
        b = self._base_qpos
        wrench_array = self.wrench_array()
        obj = None
        if self._object_body is not None:
            obj = (d.xpos[self._object_body].copy(), wxyz_to_xyzw(d.xquat[self._object_body]))
        return SimState(
            time=float(d.time),
            joint_positions=d.qpos[self._joint_qpos].copy(),
            joint_velocities=d.qvel[self._joint_dof].copy(),
            joint_efforts=d.actuator_force[self._actuator].copy(),
            base_position=d.qpos[b:b + 3].copy(),
            base_quat_xyzw=wxyz_to_xyzw(d.qpos[b + 3:b + 7]),
            base_linear_velocity=d.qvel[self._base_dof:self._base_dof + 3].copy(),
            base_angular_velocity=d.qvel[self._base_dof + 3:self._base_dof + 6].copy(),
            wrenches={name: Wrench(force=w[:3], torque=w[3:])
                      for name, w in zip(FT_SITES, wrench_array)},
            wrench_array=wrench_array,
            imu_gyro=d.sensordata[self._gyro:self._gyro + 3].copy(),
            imu_accel=d.sensordata[self._accel:self._accel + 3].copy(),
            contacts=self.contacts() if with_contacts else None,
            object_pose=obj,
        )

    def robot_mass(self) -> float:
        """Total robot mass [kg]."""
        return float(self.model.body_subtreemass[self.model.body('base_link').id])

    def geom_boxes(self) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
        """(name, world position, world rotation matrix, full size) of every box geom."""
        return [(self._geom_names[gid], self.data.geom_xpos[gid].copy(),
                 self.data.geom_xmat[gid].reshape(3, 3).copy(), 2.0 * self.model.geom_size[gid])
                for gid in self._box_geoms]
