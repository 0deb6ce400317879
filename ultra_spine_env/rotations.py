"""Small rotation helpers (batched where it matters), kept free of scipy for speed."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .arrays import NUMPY


def skew(v: np.ndarray) -> np.ndarray:
    """The cross-product matrix [v]x of a 3-vector."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (..., 3) arrays (np.cross is slow for small arrays)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def rot_x(angle: float) -> np.ndarray:
    """Rotation about +x by `angle` [rad]."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> np.ndarray:
    """Rotation about +y by `angle` [rad]."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> np.ndarray:
    """Rotation about +z by `angle` [rad]."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def exp_map(r: np.ndarray) -> np.ndarray:
    """Rotation matrices from rotation vectors, shape (..., 3) -> (..., 3, 3)."""
    r = np.asarray(r, dtype=float)
    theta = np.linalg.norm(r, axis=-1)[..., None, None]
    k = np.zeros(r.shape[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -r[..., 2], r[..., 1], -r[..., 0]
    k[..., 1, 0], k[..., 2, 0], k[..., 2, 1] = r[..., 2], -r[..., 1], r[..., 0]
    small = theta < 1e-8
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    return np.eye(3) + a * k + b * (k @ k)


def log_map(R: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix (3, 3) -> (3,) [rad]."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
    cos = min(1.0, max(-1.0, (r00 + r11 + r22 - 1.0) / 2.0))
    angle = math.acos(cos)
    w = np.array([r21 - r12, r02 - r20, r10 - r01])
    if angle < 1e-7:
        return 0.5 * w
    if np.pi - angle < 1e-6:
        # Near pi: axis from the largest diagonal entry of (R + I) / 2.
        M = (R + np.eye(3)) / 2.0
        i = int(np.argmax(np.diag(M)))
        axis = M[:, i] / np.sqrt(M[i, i])
        return axis * angle
    return w * (angle / (2.0 * math.sin(angle)))


#: (trace, skew part w) of a 3x3 matrix E as one product: flat(E) @ TRACE_SKEW = (tr E, E21 - E12, E02 - E20,
#: E10 - E01), E flattened row-major.
TRACE_SKEW = np.zeros((9, 4))
TRACE_SKEW[[0, 4, 8], 0] = 1.0
TRACE_SKEW[[7, 2, 3], [1, 2, 3]] = 1.0
TRACE_SKEW[[5, 6, 1], [1, 2, 3]] = -1.0
_TRACE_SKEW_ON: dict[Any, Any] = {}  # TRACE_SKEW in each namespace's device memory, made once


def log_map_batch(E, xp: Any = NUMPY) -> tuple[Any, Any]:
    """Rotation vectors (..., 3) [rad] and their angles (...) of rotation matrices (..., 3, 3): `log_map`
    over a batch in the array namespace `xp` (numpy, or torch on a device: `ultra_spine_env.arrays`; the rare
    angles within 1e-6 of pi go through `log_map` one by one)."""
    M = _TRACE_SKEW_ON.get(id(xp))
    if M is None:
        M = _TRACE_SKEW_ON[id(xp)] = TRACE_SKEW if xp.is_numpy else xp.asarray(TRACE_SKEW)
    y = xp.reshape(E, (*E.shape[:-2], 9)) @ M  # (..., 4): trace, w
    angle = xp.arccos(xp.minimum(xp.maximum((y[..., 0] - 1.0) * 0.5, -1.0), 1.0))
    small = angle < 1e-7
    scale = xp.where(small, 0.5, angle / (2.0 * xp.sin(xp.where(small, 1.0, angle))))
    rotvec = y[..., 1:] * scale[..., None]
    near_pi = angle > np.pi - 1e-6
    if xp.any(near_pi):
        for idx in zip(*xp.nonzero(near_pi)):
            rotvec[idx] = xp.asarray(log_map(xp.to_numpy(E[idx])))
    return rotvec, angle


def mat_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix, with w >= 0."""
    m = R
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = np.sqrt(tr + 1.0) * 2
        q = np.array([0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s])
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        q = np.array([(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s])
    elif m[1, 1] > m[2, 2]:
        s = np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        q = np.array([(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s])
    else:
        s = np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        q = np.array([(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s])
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """Rotation matrices from quaternions (w, x, y, z), shape (..., 4) -> (..., 3, 3)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def mat_to_quat_batch(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (w, x, y, z) with w >= 0 of rotation matrices (..., 3, 3) -> (..., 4) (`mat_to_quat`
    over a batch)."""
    R = np.asarray(R, dtype=float)
    flat = R.reshape(-1, 3, 3)
    return np.array([mat_to_quat(m) for m in flat]).reshape(*R.shape[:-2], 4)


def quat_error_matrix(q_ref: np.ndarray) -> np.ndarray:
    """The matrices (..., 4, 4) that take a quaternion q (w, x, y, z) to q_ref * conj(q), the rotation from q to
    q_ref (in the frame both are taken in), for references q_ref (..., 4): a matrix product per step instead of a
    quaternion product (Hamilton's convention, MuJoCo's)."""
    w, x, y, z = (np.asarray(q_ref, dtype=float)[..., k] for k in range(4))
    left = np.stack(  # q_ref * p = left @ p
        [
            np.stack([w, -x, -y, -z], -1),
            np.stack([x, w, -z, y], -1),
            np.stack([y, z, w, -x], -1),
            np.stack([z, -y, x, w], -1),
        ],
        -2,
    )
    return left * np.array([1.0, -1.0, -1.0, -1.0])  # conj(q) = q * (1, -1, -1, -1)


def quat_log_batch(e: Any, xp: Any = NUMPY) -> tuple[Any, Any]:
    """Rotation vectors (..., 3) [rad] and angles (...) [rad] of unit quaternions e (..., 4) (w, x, y, z; either
    sign): the axis times the angle 2 atan2(|v|, |w|) in [0, pi], exactly 0 for the identity."""
    two, tiny = _CONSTANTS.get(id(xp)) or _CONSTANTS.setdefault(id(xp), (xp.asarray(2.0), xp.asarray(1e-300)))
    v = e[..., 1:]
    norm = xp.sqrt(xp.sum(v * v, -1))
    w = e[..., 0]
    angle = xp.arctan2(norm, xp.abs(w)) * two
    return v * (xp.copysign(angle, w) / xp.maximum(norm, tiny))[..., None], angle


_CONSTANTS: dict[Any, tuple] = {}  # quat_log_batch's numbers as 0-d arrays of each namespace (quicker than floats)
