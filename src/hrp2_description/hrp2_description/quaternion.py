"""Quaternion conventions, converted here and nowhere else (DESIGN §4).

MuJoCo stores (w, x, y, z); Pinocchio, ROS messages and scipy use (x, y, z, w).
"""

from __future__ import annotations

import math

import numpy as np


def wxyz_to_xyzw(q_wxyz) -> np.ndarray:
    """MuJoCo order to ROS/Pinocchio order."""
    q = np.asarray(q_wxyz, dtype=float)
    return np.array([q[1], q[2], q[3], q[0]])


def xyzw_to_wxyz(q_xyzw) -> np.ndarray:
    """ROS/Pinocchio order to MuJoCo order."""
    q = np.asarray(q_xyzw, dtype=float)
    return np.array([q[3], q[0], q[1], q[2]])


def quat_xyzw_to_matrix(q_xyzw) -> np.ndarray:
    """Rotation matrix of a unit quaternion (x, y, z, w); (N, 4) gives (N, 3, 3)."""
    q = np.asarray(q_xyzw, dtype=float)
    if q.ndim == 1:       # one quaternion: plain floats, 7x faster than the stacking below
        x, y, z, w = (q / math.sqrt(float(q @ q))).tolist()
        return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], axis=-2)


def matrix_to_quat_xyzw(rotation) -> np.ndarray:
    """Unit quaternion (x, y, z, w), w >= 0, of a rotation matrix."""
    r = np.asarray(rotation, dtype=float)
    trace = np.trace(r)
    if trace > 0.0:
        s = 2.0 * np.sqrt(1.0 + trace)
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, s / 4]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q = [0.0, 0.0, 0.0, (r[k, j] - r[j, k]) / s]
        q[i] = s / 4
        q[j] = (r[j, i] + r[i, j]) / s
        q[k] = (r[k, i] + r[i, k]) / s
    q = np.array(q)
    return q if q[3] >= 0 else -q


def yaw_quat_xyzw(yaw: float) -> np.ndarray:
    """Rotation about world z by ``yaw`` [rad] as (x, y, z, w)."""
    return np.array([0.0, 0.0, np.sin(yaw / 2.0), np.cos(yaw / 2.0)])


def quat_xyzw_yaw(q_xyzw) -> float:
    """Heading [rad] (rotation about world z) of a quaternion (x, y, z, w)."""
    x, y, z, w = (float(v) for v in q_xyzw)
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def quat_xyzw_pitch(q_xyzw) -> np.ndarray:
    """Pitch [rad] of quaternions (x, y, z, w) that only pitch (about y); (N, 4) -> (N,)."""
    q = np.asarray(q_xyzw, dtype=float)
    return 2.0 * np.arctan2(q[..., 1], q[..., 3])


def level_yaw(q_xyzw, tilt_tolerance: float = 1e-3) -> float:
    """Heading [rad] of the orientation of something that stands level on the floor (a box on
    its bottom face): a finite unit quaternion (x, y, z, w) that only turns about world z.

    Raises:
        ValueError: naming what is wrong (not finite, not of unit length, tilted by more than
            ``tilt_tolerance`` rad).
    """
    q = np.asarray(q_xyzw, dtype=float)
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        raise ValueError(f'orientation {q.tolist()} is not a finite quaternion (x, y, z, w)')
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > 1e-3:
        raise ValueError(f'orientation {q.tolist()} has length {norm:.3g}, not 1')
    tilt = float(np.arccos(np.clip(quat_xyzw_to_matrix(q / norm)[2, 2], -1.0, 1.0)))
    if tilt > tilt_tolerance:
        raise ValueError(f'orientation tilts by {np.degrees(tilt):.2f} deg; a box stands on '
                         'its bottom face (a rotation about z only)')
    return quat_xyzw_yaw(q / norm)


def rotation_vectors_between(q_from_xyzw, q_to_xyzw) -> np.ndarray:
    """Rotation vectors (world frame) taking each orientation of ``q_from_xyzw`` to the
    one in the same row of ``q_to_xyzw``: log(R_to R_fromᵀ), what R_from log3(R_fromᵀ R_to)
    gives, for (n, 4) arrays at once, (n, 3) [rad]. The shorter way round (|angle| ≤ π)."""
    a = np.asarray(q_from_xyzw, float).reshape(-1, 4)
    b = np.asarray(q_to_xyzw, float).reshape(-1, 4)
    # q = q_to ⊗ q_from⁻¹ (Hamilton product, x y z w)
    av, aw = -a[:, :3], a[:, 3:]
    bv, bw = b[:, :3], b[:, 3:]
    v = bw * av + aw * bv + np.cross(bv, av)
    w = (bw * aw - np.sum(bv * av, axis=1, keepdims=True))[:, 0]
    flip = w < 0.0
    v[flip], w[flip] = -v[flip], -w[flip]
    sin_half = np.sqrt(np.sum(v * v, axis=1))
    norm = np.sqrt(sin_half ** 2 + w ** 2)        # the samples' quaternions may be off unit
    angle = 2.0 * np.arctan2(sin_half, w)
    scale = np.where(sin_half > 1e-12, angle / np.maximum(sin_half, 1e-300), 2.0 / norm)
    return v * scale[:, None]
