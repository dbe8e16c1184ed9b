"""Resolved Momentum Control (Kajita et al., IROS 2003) as one persistent OSQP problem.

The unknown is the generalised velocity v = (ξ_B, θ̇) of the reference model (nv = 36).
Each tick (5 ms) solves

    min  Σ_k w_k |J_k v − v_k*|²  + w_reg |v|²
    s.t. J_c v = 0                         (constrained limbs: support feet, held hands)
         q_lo ≤ q + v dt ≤ q_hi,  |θ̇| ≤ θ̇_max    (joint position and velocity limits)

with the tasks
    * linear momentum     S_P A_P v = S_P m (k (r̃ − r) + ṙ̃)       (CoM control, paper §III-C)
    * angular momentum    S_L A_L v = L̃ (default 0)                  (A = centroidal map)
    * swing foot, waist orientation, free hands: J v = K (x̃ ⊖ x) + ẋ̃
    * posture: θ̇ = K_q (θ̃ − θ) + θ̃̇ for chest, head and arms
and integrates q ← q ⊕ v dt. Constraining a limb in the QP is the RMC elimination
θ̇_i = J_i⁻¹(ξ_i − T ξ_B) with ξ_i = 0, solved jointly. The OSQP matrices are dense
(fixed sparsity), so every tick is ``update(Px, q, Ax, l, u)`` and a warm-started solve.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import osqp
import pinocchio as pin
from scipy import sparse

from hrp2_description.joint_names import JOINT_NAMES
from hrp2_description.world_constants import CONTROL_PERIOD_S
from hrp2_description.robot_model import (
    frame_id, half_sitting_q, joint_q_indices, joint_v_indices, load_pinocchio_model)

CONTACT_FRAMES = ('l_sole', 'r_sole', 'l_gripper', 'r_gripper')  # frames with cached ids
CONSTRAINED_FRAMES = ('l_sole', 'r_sole')  # limbs that can be constrained (rows in A)
POSTURE_JOINTS = tuple(n for n in JOINT_NAMES if not any(
    k in n for k in ('hip', 'knee', 'ankle')))


def vector_norm(v: np.ndarray) -> float:
    """Euclidean norm of a 1-D vector, as np.linalg.norm computes it (sqrt of the dot
    product, the same bits) without its per-call overhead (12 calls a tick, 0.1 ms)."""
    return math.sqrt(float(v.dot(v)))


class PersistentQp:
    """One OSQP problem of fixed sparsity, updated and solved each tick through the solver
    object ``osqp.OSQP.setup`` builds (osqp 1.1, pinned).

    ``osqp.OSQP.update`` and ``solve`` wrap the same two C calls in bookkeeping for
    derivatives and a results namespace: two module look-ups of OSQP_INFTY, a copy of the
    matrices' values into scipy matrices, a dict of every info field; 60 us of a 0.7 ms
    controller tick here. This makes the same calls with the same arguments (the bounds
    clipped to OSQP's infinity as the wrapper clips them), so the iterates are the same bits
    (``test/unit/test_wbc.py``).
    """

    def __init__(self, P: sparse.csc_matrix, A: sparse.csc_matrix, **settings) -> None:
        n, m = P.shape[0], A.shape[0]
        self._wrapper = osqp.OSQP()
        self._wrapper.setup(P=P, q=np.zeros(n), A=A, l=np.full(m, -np.inf),
                            u=np.full(m, np.inf), **settings)
        self._solver = self._wrapper._solver      # the extension's OSQPSolver
        self._infinity = float(self._wrapper.constant('OSQP_INFTY'))

    def update(self, Px: np.ndarray, q: np.ndarray, Ax: np.ndarray, l: np.ndarray,
               u: np.ndarray) -> None:
        """New values of P's and A's entries (pattern order), q and the bounds."""
        self.update_vectors(q, l, u)
        self.update_matrices(Px, Ax)

    def update_vectors(self, q: np.ndarray, l: np.ndarray, u: np.ndarray) -> None:
        """New q and bounds."""
        self._solver.update_data_vec(q=q, l=np.maximum(l, -self._infinity),
                                     u=np.minimum(u, self._infinity))

    def update_matrices(self, Px: np.ndarray, Ax: np.ndarray) -> None:
        """New values of P's and A's entries (pattern order). Before or after the vectors
        of the same solve, the same factorisation results: OSQP refactors the KKT matrix
        of the latest P, A and constraint types at each of the two updates."""
        self._solver.update_data_mat(P_x=Px, P_i=None, A_x=Ax, A_i=None)

    def solve(self) -> tuple[str, int, np.ndarray]:
        """Solve from the last solution (warm start): status, iterations, x (the solver's
        own array: copy what you keep)."""
        self._solver.solve()
        info = self._solver.info
        return info.status, int(info.iter), self._solver.solution.x


@dataclasses.dataclass(frozen=True)
class WbcGains:
    """Gains and weights (units in the names)."""

    dt: float = CONTROL_PERIOD_S      # control period [s]
    com_gain: float = 8.0             # k of P = k m (r̃ − r) [1/s]
    frame_gain: float = 40.0          # pose tasks [1/s]
    posture_gain: float = 4.0         # [1/s]
    w_linear_momentum: float = 100.0
    w_angular_momentum: float = 0.05
    w_frame: float = 10.0
    w_hand: float = 30.0
    hand_rotation_scale: float = 0.2  # hand task rows of the rotation error scaled by this:
                                      # the 2-DoF wrists cannot follow a tilting box face
                                      # exactly; palm position matters more than its angle
    w_waist: float = 10.0
    w_posture: float = 0.5
    w_regularisation: float = 1e-4
    joint_velocity_limit: float = 3.0  # [rad/s] (below the URDF's 6 rad/s)
    max_correction_speed: float = 0.1  # [m/s, rad/s] pose-error correction of constrained
                                       # limbs is clipped to this, keeping the QP feasible
    limit_margin: float = 0.01         # [rad] keep this far from the URDF limits


@dataclasses.dataclass(frozen=True)
class QpResult:
    """Outcome of one tick's QP (results as data)."""

    status: str
    iterations: int
    solve_time_s: float
    ok: bool


@dataclasses.dataclass(frozen=True)
class QpMatrices:
    """What one step's QP has that no target moves (:meth:`WholeBodyController.prepare`)."""

    key: tuple                 # the task set (WholeBodyController._task_key)
    q: np.ndarray              # the configuration they are for (that very array)
    data: pin.Data             # its kinematics
    weighted: np.ndarray       # the stacked task rows times their weights
    Px: np.ndarray             # P's and A's entries in pattern order
    Ax: np.ndarray


@dataclasses.dataclass
class Targets:
    """References for one tick, all in the world frame [m, rad, m/s]."""

    com: np.ndarray
    com_velocity: np.ndarray
    frames: dict[str, pin.SE3]                 # desired poses of tracked/constrained frames
    constrained: tuple[str, ...]               # frames held still (support feet, held hands)
    tracked: tuple[str, ...]                   # frames tracked (swing foot, free hands)
    waist_rotation: np.ndarray = dataclasses.field(default_factory=lambda: np.eye(3))
    posture: np.ndarray | None = None          # 30 joint angles (JOINT_NAMES order)
    posture_velocity: np.ndarray | None = None  # its rate, fed forward (30,) [rad/s]
    angular_momentum: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    momentum_selection: tuple[bool, ...] = (True,) * 6  # S: P xyz, L xyz
    frame_velocities: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    # feed-forward twists (linear, angular; world) of tracked/constrained frames


class WholeBodyController:
    """RMC on a reference model integrated at ``gains.dt``.

    Args:
        gains: see :class:`WbcGains`.
        q: initial configuration (default half-sitting on the floor).
    """

    def __init__(self, gains: WbcGains = WbcGains(), q: np.ndarray | None = None) -> None:
        self.gains = gains
        self.model = load_pinocchio_model()
        self.data = self.model.createData()
        self.q = half_sitting_q(self.model) if q is None else q.copy()
        self.mass = float(sum(i.mass for i in self.model.inertias))
        self.frame_ids = {name: frame_id(self.model, name) for name in CONTACT_FRAMES}
        self.base_frame = frame_id(self.model, 'base_link')
        self.q_index = joint_q_indices(self.model)
        self.v_index = joint_v_indices(self.model)
        self.posture_v = np.array([self.v_index[JOINT_NAMES.index(n)] for n in POSTURE_JOINTS])
        self.posture_q = np.array([self.q_index[JOINT_NAMES.index(n)] for n in POSTURE_JOINTS])
        nv = self.model.nv
        self.n_constraint_rows = 6 * len(CONSTRAINED_FRAMES)
        n_rows = self.n_constraint_rows + 30
        margin = gains.limit_margin
        self.q_lower = self.model.lowerPositionLimit[self.q_index] + margin
        self.q_upper = self.model.upperPositionLimit[self.q_index] - margin
        # fixed sparsity: dense upper-triangular P and dense A, values updated each tick
        self._P_pattern = sparse.triu(np.ones((nv, nv)), format='csc')
        mask = np.zeros((n_rows, nv))
        mask[:self.n_constraint_rows] = 1.0                      # limb Jacobians: dense
        mask[self.n_constraint_rows + np.arange(30), self.v_index] = 1.0  # joint rows: identity
        self._A_pattern = sparse.csc_matrix(mask)
        cols = np.repeat(np.arange(nv), np.diff(self._A_pattern.indptr))
        # flat indices of the pattern's entries in CSC order (np.take: 4x faster than
        # indexing with row and column arrays)
        self._A_entries = self._A_pattern.indices * nv + cols
        # no Ruiz scaling: OSQP re-equilibrates the matrices at every update (half of the
        # update's time), and on these QPs (replayed, 3342 ticks of a weight shift and foot
        # lift) its unscaled iterates came 3e-5 rad/s from the exact optimum against 1.4e-2
        # with its default 10 scaling passes, in 17.3 iterations against 16.0
        self._qp = PersistentQp(self._P_pattern, self._A_pattern, verbose=False,
                                warm_starting=True, polishing=False, eps_abs=1e-5,
                                eps_rel=1e-5, max_iter=4000, check_termination=5, scaling=0)
        rows, cols = np.triu_indices(nv)
        order = np.lexsort((rows, cols))  # CSC stores the upper triangle column by column
        self._triu = rows[order] * nv + cols[order]
        self.last_errors: dict[str, float] = {}
        self.v = np.zeros(self.model.nv)
        self._posture_joint_index = np.array([JOINT_NAMES.index(n) for n in POSTURE_JOINTS])
        self._posture_weight_cache: dict[frozenset, np.ndarray] = {}
        self._selections: dict[tuple, tuple[np.ndarray, bool, bool]] = {}
        # per tick only the limbs' Jacobian rows and the bounds change: the regularisation,
        # the joint rows' identity and the free rows' infinite bounds are written once
        self._H0 = gains.w_regularisation * np.eye(nv)
        self._hand_row_scale = np.array([1.0, 1.0, 1.0] + [gains.hand_rotation_scale] * 3)
        self._A = np.zeros((n_rows, nv))
        self._A[self.n_constraint_rows + np.arange(30), self.v_index] = 1.0
        self._lo, self._hi = np.full(n_rows, -np.inf), np.full(n_rows, np.inf)
        self._spare_data = self.model.createData()   # where prepare() puts the kinematics
        self._prepared: QpMatrices | None = None
        self._last_key: tuple | None = None          # the last step's task set
        self.prepared_steps = 0                      # steps that used prepare()'s matrices

    # -- kinematics helpers --------------------------------------------------------------
    def update_kinematics(self, data: pin.Data | None = None) -> None:
        """Forward kinematics, Jacobians, centroidal map and CoM at ``self.q`` (into
        ``data``, by default ``self.data``)."""
        data = self.data if data is None else data
        pin.computeJointJacobians(self.model, data, self.q)
        pin.updateFramePlacements(self.model, data)
        pin.computeCentroidalMap(self.model, data, self.q)
        pin.centerOfMass(self.model, data, self.q, False)

    def _frame_id(self, name: str) -> int:
        return self.frame_ids[name] if name in self.frame_ids else frame_id(self.model, name)

    def frame_pose(self, name: str) -> pin.SE3:
        """World pose of a frame at the current reference configuration."""
        return self.data.oMf[self._frame_id(name)].copy()

    def frame_jacobian(self, name: str) -> np.ndarray:
        """6 x nv Jacobian (LOCAL_WORLD_ALIGNED: world-aligned linear, angular) of a frame."""
        return pin.getFrameJacobian(self.model, self.data, self._frame_id(name),
                                    pin.LOCAL_WORLD_ALIGNED)

    @property
    def com(self) -> np.ndarray:
        """CoM of the reference model [m]."""
        return self.data.com[0].copy()

    def joint_positions(self) -> np.ndarray:
        """The 30 joint angles of the reference (JOINT_NAMES order) [rad]."""
        return self.q[self.q_index].copy()

    def _frame_twist(self, name: str, t: Targets,
                     max_correction: float = np.inf) -> tuple[np.ndarray, float]:
        """Desired world twist of a frame: feed-forward + gain * pose error; error [m]."""
        pose = self.data.oMf[self.frame_ids[name]]     # read only: not copied
        err = pin.log6(pose.actInv(t.frames[name]))
        rotation = pose.rotation
        twist = self.gains.frame_gain * np.concatenate([rotation @ err.linear,
                                                        rotation @ err.angular])
        if max_correction < math.inf:
            for part in (slice(0, 3), slice(3, 6)):
                norm = vector_norm(twist[part])
                if norm > max_correction:
                    twist[part] *= max_correction / norm
        if name in t.frame_velocities:
            twist = twist + t.frame_velocities[name]
        return twist, vector_norm(err.linear)

    def _posture_weights(self, busy: frozenset) -> np.ndarray:
        """Per-joint posture weights given the sides ('l', 'r') whose hand has a task."""
        if busy not in self._posture_weight_cache:
            self._posture_weight_cache[busy] = np.array([
                0.05 if n[0] in busy and n[:2] in ('l_', 'r_') else
                (0.0 if n == 'chest_yaw' and busy else 1.0)
                for n in POSTURE_JOINTS])
        return self._posture_weight_cache[busy]

    def _selection(self, selection: tuple[bool, ...]) -> tuple[np.ndarray, bool, bool]:
        """The momentum selection S as a mask, and whether it selects any linear / angular
        row (one array per distinct tuple)."""
        key = tuple(selection)          # a list or an array of flags works too
        if key not in self._selections:
            mask = np.array(key, dtype=bool)
            self._selections[key] = (mask, bool(mask[:3].any()), bool(mask[3:].any()))
        return self._selections[key]

    # -- one tick ------------------------------------------------------------------------
    def _task_key(self, t: Targets) -> tuple:
        """What the QP's matrices depend on besides ``q``: the tracked frames, the momentum
        selection and the posture task's weights (None without a posture task)."""
        busy = None
        if t.posture is not None:
            busy = frozenset(n[0] for n in (*t.tracked, *t.constrained) if 'gripper' in n)
        return tuple(t.tracked), tuple(t.momentum_selection), busy

    def _matrices(self, key: tuple, data: pin.Data) -> QpMatrices:
        """Kinematics at ``self.q`` (into ``data``) and everything of the QP that no target
        moves: the tasks' weighted rows, the Hessian with the posture task, the limb rows
        of A and the joints' bounds (into ``self._A``, ``self._lo``, ``self._hi``)."""
        g = self.gains
        model, q = self.model, self.q
        self.update_kinematics(data)
        tracked, selection, busy = key
        rows: list[np.ndarray] = []              # the tasks' rows J, in step()'s order
        weights: list[float] = []
        counts: list[int] = []

        def add(J: np.ndarray, weight: float) -> None:
            rows.append(J)
            weights.append(weight)
            counts.append(len(J))

        sel, linear, angular = self._selection(selection)
        if linear:
            add(data.Ag[:3][sel[:3]], g.w_linear_momentum)
        if angular:
            add(data.Ag[3:][sel[3:]], g.w_angular_momentum)
        for name in tracked:
            J = pin.getFrameJacobian(model, data, self._frame_id(name), pin.LOCAL_WORLD_ALIGNED)
            if 'gripper' in name:
                add(self._hand_row_scale[:, None] * J, g.w_hand)
            else:
                add(J, g.w_frame)
        add(pin.getFrameJacobian(model, data, self.base_frame, pin.LOCAL_WORLD_ALIGNED)[3:],
            g.w_waist)
        # Σ_k w_k J_kᵀJ_k as one product of the stacked rows (−Σ_k w_k J_kᵀ v_k* in step())
        J_all, w_all = np.concatenate(rows), np.repeat(weights, counts)
        weighted = w_all[:, None] * J_all
        H = self._H0 + J_all.T @ weighted
        if busy is not None:
            # an arm whose hand has a task is (almost) free of the posture pull, the chest
            # too: the hand task decides; a diagonal task, added to H directly
            H[self.posture_v, self.posture_v] += g.w_posture * self._posture_weights(busy)
        A, lo, hi = self._A, self._lo, self._hi
        for i, name in enumerate(CONSTRAINED_FRAMES):
            A[6 * i:6 * i + 6] = pin.getFrameJacobian(model, data, self.frame_ids[name],
                                                      pin.LOCAL_WORLD_ALIGNED)
        joints = slice(self.n_constraint_rows, self.n_constraint_rows + 30)
        q_now = q[self.q_index]
        lo[joints] = np.maximum((self.q_lower - q_now) / g.dt, -g.joint_velocity_limit)
        hi[joints] = np.minimum((self.q_upper - q_now) / g.dt, g.joint_velocity_limit)
        lo[joints] = np.minimum(lo[joints], 0.0)  # outside the margin: may move back only
        hi[joints] = np.maximum(hi[joints], 0.0)
        return QpMatrices(key=key, q=q, data=data, weighted=weighted,
                          Px=H.take(self._triu), Ax=A.take(self._A_entries))

    def prepare(self) -> None:
        """Compute the next :meth:`step`'s matrices now (at ``self.q``, for the task set of
        the last step) and hand them to OSQP: called after a tick's command is out, this
        takes them off the path from the next state to its command. The next step uses them
        when its task set and ``q`` are still theirs, else computes its own; either way
        the solution is the same to the bit (the kinematics go to a spare ``pin.Data``,
        swapped in by that step, so that ``self.data`` stays as it was until then)."""
        if self._last_key is None:
            return
        self._prepared = self._matrices(self._last_key, self._spare_data)
        self._qp.update_matrices(self._prepared.Px, self._prepared.Ax)

    def step(self, t: Targets) -> QpResult:
        """Solve one tick and integrate ``self.q``; on QP failure ``q`` is unchanged."""
        g = self.gains
        key = self._task_key(t)
        m, self._prepared, self._last_key = self._prepared, None, key
        prepared = m is not None and m.key == key and m.q is self.q
        if prepared:
            self.data, self._spare_data = m.data, self.data
            self.prepared_steps += 1
        else:
            m = self._matrices(key, self.data)
        errors: dict[str, float] = {}
        targets: list[np.ndarray] = []     # the tasks' targets v*, in _matrices' row order

        # momentum (RMC): rows of the centroidal map, selected by S
        com_err = t.com - self.com
        p_target = self.mass * (g.com_gain * com_err + t.com_velocity)
        sel, linear, angular = self._selection(t.momentum_selection)
        if linear:
            targets.append(p_target[sel[:3]])
            errors['com'] = vector_norm(com_err)
        if angular:
            targets.append(t.angular_momentum[sel[3:]])
            errors['angular_momentum'] = 0.0
        # tracked frames
        for name in t.tracked:
            twist, errors[name] = self._frame_twist(name, t)
            targets.append(self._hand_row_scale * twist if 'gripper' in name else twist)
        # waist orientation
        R = self.data.oMf[self.base_frame].rotation
        rot_err = R @ pin.log3(R.T @ t.waist_rotation)
        targets.append(g.frame_gain * rot_err)
        errors['waist'] = vector_norm(rot_err)
        grad = -(m.weighted.T @ np.concatenate(targets))
        # posture of chest, head and arms (its weights are in the Hessian already)
        if t.posture is not None:
            weights = self._posture_weights(key[2])
            error = t.posture[self._posture_joint_index] - self.q[self.posture_q]
            wanted = g.posture_gain * error
            if t.posture_velocity is not None:
                wanted = wanted + t.posture_velocity[self._posture_joint_index]
            grad[self.posture_v] -= g.w_posture * weights * wanted
            errors['posture'] = vector_norm(weights * error)

        # constraints: constrained frames (rows of unused frames are left free)
        lo, hi = self._lo, self._hi
        lo[:self.n_constraint_rows], hi[:self.n_constraint_rows] = -np.inf, np.inf
        for i, name in enumerate(CONSTRAINED_FRAMES):
            rows = slice(6 * i, 6 * i + 6)
            if name in t.constrained:
                # the frame moves exactly as planned (zero for a support foot), with a
                # correction of the drift from its planned pose
                lo[rows], errors[name] = self._frame_twist(name, t, g.max_correction_speed)
                hi[rows] = lo[rows]
        if prepared:
            self._qp.update_vectors(q=grad, l=lo, u=hi)
        else:
            self._qp.update(Px=m.Px, q=grad, Ax=m.Ax, l=lo, u=hi)
        t0 = time.perf_counter()
        status, iterations, x = self._qp.solve()   # failures are data (QpResult)
        solve_time = time.perf_counter() - t0
        ok = status in ('solved', 'solved inaccurate') and x is not None \
            and math.isfinite(float(x.sum()))
        if ok:
            self.q = pin.integrate(self.model, self.q, x * g.dt)
            self.v = x.copy()
        self.last_errors = errors
        return QpResult(status=status, iterations=iterations, solve_time_s=solve_time,
                        ok=bool(ok))
