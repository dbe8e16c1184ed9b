"""Whole-body plans as numpy arrays, and their WholeBodyPlan message form.

A :class:`Plan` is what planners build and the controller executes; :func:`plan_from_msg`
validates a received message (lengths, finiteness, dt) and raises :class:`PlanError` with a
message that says what is wrong.
"""

from __future__ import annotations

import array

import dataclasses

import numpy as np

SUPPORT_DOUBLE, SUPPORT_LEFT, SUPPORT_RIGHT = 0, 1, 2
POSE_FIELDS = ('waist', 'left_foot', 'right_foot', 'left_hand', 'right_hand')
# fastest reference motion a plan may ask for (3-4x the fastest planned here: CoM 0.28 m/s,
# a swing foot 0.45 m/s, a palm 0.34 m/s, a sole turning 0.8 rad/s); faster is a jump the
# position-controlled robot cannot follow. The waist's position is not a reference of the
# controller (only its orientation is), so it is not limited.
MAX_COM_SPEED = 1.0              # [m/s]
MAX_LINK_SPEED = 1.5             # [m/s] feet and hands
MAX_ANGULAR_SPEED = 4.0          # [rad/s] waist, feet and hands
MAX_POSTURE_SPEED = 3.0          # [rad/s] posture joints (the controller's joint speed limit)
# Reserved task id: an empty plan with it is a connection probe, answered (refused) at once
# without a log line (hrp2_tasks.side_client sends one before its first real /wbc/execute)
PROBE_TASK_ID = 'connection-probe'


class PlanError(ValueError):
    """A plan that cannot be executed as given."""


@dataclasses.dataclass
class Plan:
    """Per-sample references, frame world; N samples every ``dt`` seconds.

    Poses are (N, 7) arrays: position [m] then quaternion (x, y, z, w). Hand arrays may be
    empty (N = 0 rows) when the hands are not used.
    """

    task_id: str
    dt: float
    com: np.ndarray                 # (N, 3)
    waist: np.ndarray               # (N, 7)
    left_foot: np.ndarray           # (N, 7)
    right_foot: np.ndarray          # (N, 7)
    support: np.ndarray             # (N,) SUPPORT_*
    left_hand: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 7)))
    right_hand: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 7)))
    hands_active: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, bool))
    impedance_enabled: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, bool))
    impedance_force: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    impedance_mass: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    impedance_damping: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    phase: list[str] = dataclasses.field(default_factory=list)
    # posture references of some upper-body joints (chest, head, arms) per sample, (N, k);
    # the joints not named keep the controller's half-sitting posture. Empty: all of them.
    posture_joints: tuple[str, ...] = ()
    posture: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 0)))

    @property
    def n(self) -> int:
        """Number of samples."""
        return len(self.com)

    @property
    def duration(self) -> float:
        """Length of the plan [s]."""
        return max(0, self.n - 1) * self.dt

    @property
    def uses_hands(self) -> bool:
        """Whether the plan gives hand references."""
        return len(self.left_hand) == self.n and self.n > 0

    def validate(self) -> None:
        """Check lengths, finiteness and dt.

        Raises:
            PlanError: naming the first problem found.
        """
        if not (np.isfinite(self.dt) and self.dt > 0.0):
            raise PlanError(f'dt = {self.dt}; it must be a positive number of seconds')
        n = self.n
        if n < 2:
            raise PlanError(f'the plan has {n} samples; at least 2 are needed')
        for name, width in (('com', 3), ('waist', 7), ('left_foot', 7), ('right_foot', 7)):
            arr = getattr(self, name)
            if arr.shape != (n, width):
                raise PlanError(f'{name} has {arr.shape[0]} samples, com has {n}')
        if self.support.shape != (n,):
            raise PlanError(f'support has {self.support.shape[0]} samples, com has {n}')
        if not np.isin(self.support, (SUPPORT_DOUBLE, SUPPORT_LEFT, SUPPORT_RIGHT)).all():
            raise PlanError('support values must be 0 (DOUBLE), 1 (LEFT) or 2 (RIGHT)')
        optional = ('left_hand', 'right_hand', 'hands_active', 'impedance_enabled',
                    'impedance_force', 'impedance_mass', 'impedance_damping')
        for name in optional:
            length = len(getattr(self, name))
            if length not in (0, n):
                raise PlanError(f'{name} has {length} samples; it must have 0 or {n}')
        groups = (('hand', ('left_hand', 'right_hand', 'hands_active')),
                  ('impedance', ('impedance_enabled', 'impedance_force', 'impedance_mass',
                                 'impedance_damping')))
        for label, names in groups:
            given = [name for name in names if len(getattr(self, name))]
            if given and len(given) < len(names):
                empty = [name for name in names if name not in given]
                raise PlanError(f'{label} references need all of {", ".join(names)}: '
                                f'{", ".join(empty)} empty')
        if len(self.impedance_enabled) and not len(self.left_hand):
            raise PlanError('impedance needs hand references (left_hand, right_hand, '
                            'hands_active)')
        if len(self.phase) not in (0, n):
            raise PlanError(f'phase has {len(self.phase)} samples; it must have 0 or {n}')
        for name in ('com', *POSE_FIELDS, 'impedance_force', 'impedance_mass',
                     'impedance_damping'):
            arr = np.asarray(getattr(self, name), float)
            if arr.size and not np.all(np.isfinite(arr)):
                raise PlanError(f'{name} contains NaN or infinite values')
        for name in POSE_FIELDS:
            arr = getattr(self, name)
            if len(arr) and np.any(np.abs(np.linalg.norm(arr[:, 3:], axis=1) - 1.0) > 1e-3):
                raise PlanError(f'{name} has quaternions that are not unit length')
        self._check_posture()
        self._check_speeds()
        if len(self.impedance_enabled) and np.any(self.impedance_enabled):
            on = np.asarray(self.impedance_enabled, bool)
            if np.any(np.asarray(self.impedance_mass)[on] <= 0) or np.any(
                    np.asarray(self.impedance_damping)[on] <= 0):
                raise PlanError('impedance mass and damping must be > 0 where enabled')

    def _check_posture(self) -> None:
        """Posture joints: known upper-body joints, once each, (N, k) finite angles within
        the URDF limits that do not jump."""
        from hrp2_description.joint_names import JOINT_NAMES
        joints = tuple(self.posture_joints)
        posture = np.asarray(self.posture, float)
        if not joints:
            if posture.size:
                raise PlanError(f'posture has {posture.size} values but no posture_joints')
            return
        not_upper = [j for j in joints if j not in JOINT_NAMES or
                any(k in j for k in ('hip', 'knee', 'ankle'))]
        if not_upper:
            raise PlanError(f'posture_joints {not_upper} are not upper-body joints (valid: the '
                            f'chest, head, arm and hand joints of the robot)')
        if len(set(joints)) != len(joints):
            raise PlanError(f'posture_joints names a joint twice: {list(joints)}')
        if posture.shape != (self.n, len(joints)):
            raise PlanError(f'posture has {posture.size} values; it must hold '
                            f'{len(joints)} per sample for {self.n} samples')
        if not np.all(np.isfinite(posture)):
            raise PlanError('posture contains NaN or infinite values')
        from hrp2_description.robot_model import joint_limits
        for i, name in enumerate(joints):
            lo, hi = joint_limits(name)
            outside = (posture[:, i] < lo) | (posture[:, i] > hi)
            if outside.any():
                k = int(np.argmax(outside))
                raise PlanError(f'posture of {name} is {posture[k, i]:.3f} rad at sample {k}; '
                                f'its limits are {lo:.3f}..{hi:.3f} rad')
        speed = np.abs(np.diff(posture, axis=0)) / self.dt
        if speed.size and np.any(speed > MAX_POSTURE_SPEED):
            k, i = np.unravel_index(int(np.argmax(speed)), speed.shape)
            raise PlanError(f'posture of {joints[i]} moves {speed[k, i]:.1f} rad/s between '
                            f'samples {k} and {k + 1}; at most {MAX_POSTURE_SPEED:.1f} rad/s')

    def _check_speeds(self) -> None:
        """Refuse references that jump between samples (see MAX_*_SPEED)."""
        limits = [('com', self.com, MAX_COM_SPEED)] + [
            (name, getattr(self, name)[:, :3], MAX_LINK_SPEED)
            for name in POSE_FIELDS[1:] if len(getattr(self, name))]
        for name, positions, limit in limits:
            speed = np.linalg.norm(np.diff(positions, axis=0), axis=1) / self.dt
            if np.any(speed > limit):
                k = int(np.argmax(speed > limit))
                raise PlanError(f'{name} moves {speed[k]:.2f} m/s between samples {k} and '
                                f'{k + 1} ({k * self.dt:.2f} s); at most {limit:.1f} m/s '
                                f'(a jump the robot cannot follow)')
        for name in POSE_FIELDS:
            q = getattr(self, name)[:, 3:]
            if not len(q):
                continue
            dot = np.clip(np.abs(np.sum(q[1:] * q[:-1], axis=1)), 0.0, 1.0)
            speed = 2.0 * np.arccos(dot) / self.dt
            if np.any(speed > MAX_ANGULAR_SPEED):
                k = int(np.argmax(speed > MAX_ANGULAR_SPEED))
                raise PlanError(f'{name} turns {speed[k]:.1f} rad/s between samples {k} and '
                                f'{k + 1} ({k * self.dt:.2f} s); at most '
                                f'{MAX_ANGULAR_SPEED:.1f} rad/s')

    def sample(self, t: float) -> int:
        """Index of the sample at time ``t`` from the start (clamped)."""
        return int(min(self.n - 1, max(0, round(t / self.dt))))


def plan_to_msg(plan: Plan):
    """The WholeBodyPlan message of a plan (per-sample arrays flat: 3 or 7 values each)."""
    from hrp2_interfaces.msg import WholeBodyPlan
    msg = WholeBodyPlan(task_id=plan.task_id, dt=float(plan.dt))
    msg.header.frame_id = 'world'
    msg.com = _flat(plan.com)
    for name in POSE_FIELDS:
        setattr(msg, name, _flat(getattr(plan, name)))
    msg.support = [int(s) for s in plan.support]
    msg.hands_active = [bool(v) for v in plan.hands_active]
    msg.impedance_enabled = [bool(v) for v in plan.impedance_enabled]
    msg.impedance_force = _flat(plan.impedance_force)
    msg.impedance_mass = _flat(plan.impedance_mass)
    msg.impedance_damping = _flat(plan.impedance_damping)
    msg.phase = list(plan.phase)
    msg.posture_joints = list(plan.posture_joints)
    msg.posture = _flat(plan.posture)
    return msg


def _flat(values) -> array.array:
    """float64[] of a message from an array of any shape (row after row)."""
    return array.array('d', np.ascontiguousarray(values, dtype=float).ravel().tobytes())


def _samples(values, width: int, name: str) -> np.ndarray:
    """(N, width) from a flat float64[] field; also from a Point[]/Pose[] sequence, as bags
    recorded before the arrays were flat hold them.

    Raises:
        PlanError: a flat array whose length is not a multiple of ``width``.
    """
    if len(values) and hasattr(values[0], 'x' if width == 3 else 'position'):
        if width == 3:
            return np.array([[c.x, c.y, c.z] for c in values], float).reshape(-1, 3)
        return np.array([[p.position.x, p.position.y, p.position.z, p.orientation.x,
                          p.orientation.y, p.orientation.z, p.orientation.w]
                         for p in values], float).reshape(-1, 7)
    flat = np.asarray(values, dtype=float)
    if flat.size % width:
        raise PlanError(f'{name} has {flat.size} values; it must hold {width} per sample')
    return flat.reshape(-1, width)


def _uint8s(values) -> np.ndarray:
    """uint8[] as ints (rclpy gives a list or array, bag readers may give bytes)."""
    if isinstance(values, (bytes, bytearray)):
        return np.frombuffer(values, dtype=np.uint8).astype(int)
    return np.array(values, dtype=int)


def plan_from_msg(msg) -> Plan:
    """A validated :class:`Plan` from a WholeBodyPlan message.

    Raises:
        PlanError: see :meth:`Plan.validate`.
    """
    poses = {name: _samples(getattr(msg, name), 7, name) for name in POSE_FIELDS}
    plan = Plan(
        task_id=msg.task_id, dt=msg.dt, com=_samples(msg.com, 3, 'com'),
        support=_uint8s(msg.support), **poses,
        hands_active=np.array(msg.hands_active, dtype=bool),
        impedance_enabled=np.array(msg.impedance_enabled, dtype=bool),
        impedance_force=np.array(msg.impedance_force, float),
        impedance_mass=np.array(msg.impedance_mass, float),
        impedance_damping=np.array(msg.impedance_damping, float), phase=list(msg.phase),
        **_posture_from(msg))
    plan.validate()
    return plan


def _posture_from(msg) -> dict:
    """posture_joints and the (N, k) posture of a message (bags recorded before the posture
    existed have neither).

    Raises:
        PlanError: a posture whose length is not a multiple of the number of joints.
    """
    joints = tuple(getattr(msg, 'posture_joints', ()) or ())
    flat = np.asarray(getattr(msg, 'posture', ()) or (), float)
    if not joints:
        if flat.size:
            raise PlanError(f'posture has {flat.size} values but no posture_joints')
        return {}
    if flat.size % len(joints):
        raise PlanError(f'posture has {flat.size} values; it must hold {len(joints)} per '
                        f'sample (posture_joints)')
    return {'posture_joints': joints, 'posture': flat.reshape(-1, len(joints))}


def concatenate(pieces: list[Plan]) -> Plan:
    """One plan from pieces that each start at the previous one's last sample."""
    first = pieces[0]
    fields = ('com', 'waist', 'left_foot', 'right_foot', 'support', 'left_hand', 'right_hand',
              'hands_active', 'impedance_enabled', 'impedance_force', 'impedance_mass',
              'impedance_damping')
    arrays = {f: np.concatenate([getattr(first, f)] + [getattr(p, f)[1:] for p in pieces[1:]])
              for f in fields}
    phase = list(first.phase) + sum((list(p.phase[1:]) for p in pieces[1:]), [])
    if any(tuple(p.posture_joints) != tuple(first.posture_joints) for p in pieces):
        raise PlanError('pieces with different posture_joints cannot be concatenated')
    if first.posture_joints:
        arrays['posture'] = np.concatenate([first.posture] + [p.posture[1:] for p in pieces[1:]])
    return Plan(task_id=first.task_id, dt=first.dt, phase=phase,
                posture_joints=tuple(first.posture_joints), **arrays)
