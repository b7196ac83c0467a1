"""Rotations: matrices, yaw-pitch-roll angles, quaternions and rotation vectors.

The one place in the workspace where a rotation changes form (the URDF's roll-pitch-yaw,
the tool pose's quaternion, the servo's rotation vector, the robot's small error all come
here). A rotation matrix has the frame's axes as its columns, in the reference frame.

Angles ``(psi, theta, phi)`` are the paper's yaw-pitch-roll: ``R = Rz(phi) Ry(theta)
Rx(psi)`` (rad), the same as URDF's ``rpy = (psi, theta, phi)``. Quaternions are
``(qx, qy, qz, qw)`` as in geometry_msgs. A rotation vector ``w`` (rad) is the axis times
the angle, the log map of SO(3); ``rotation_vector_to_matrix`` is its exp map.
"""

import math

import numpy as np


def skew(v) -> np.ndarray:
    """The cross-product matrix ``[v]x`` of v, shape (..., 3) -> (..., 3, 3)."""
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def angles_to_rotation(angles) -> np.ndarray:
    """``Rz(phi) Ry(theta) Rx(psi)`` of ``angles = (psi, theta, phi)``, (..., 3) -> (..., 3, 3)."""
    a = np.asarray(angles, dtype=float)
    if a.shape == (3,):             # one rotation: in floats, five times faster than arrays
        cx, sx = math.cos(a[0]), math.sin(a[0])
        cy, sy = math.cos(a[1]), math.sin(a[1])
        cz, sz = math.cos(a[2]), math.sin(a[2])
        return np.array([[cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx],
                         [sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx],
                         [-sy, cy * sx, cy * cx]])
    cx, sx = np.cos(a[..., 0]), np.sin(a[..., 0])
    cy, sy = np.cos(a[..., 1]), np.sin(a[..., 1])
    cz, sz = np.cos(a[..., 2]), np.sin(a[..., 2])
    r = np.empty(a.shape[:-1] + (3, 3))
    r[..., 0, 0] = cz * cy
    r[..., 0, 1] = cz * sy * sx - sz * cx
    r[..., 0, 2] = cz * sy * cx + sz * sx
    r[..., 1, 0] = sz * cy
    r[..., 1, 1] = sz * sy * sx + cz * cx
    r[..., 1, 2] = sz * sy * cx - cz * sx
    r[..., 2, 0] = -sy
    r[..., 2, 1] = cy * sx
    r[..., 2, 2] = cy * cx
    return r


def rotation_to_angles(r) -> np.ndarray:
    """The angles ``(psi, theta, phi)`` of a rotation matrix, (..., 3, 3) -> (..., 3).

    At pitch +-90 deg (gimbal lock) psi is set to 0 and phi carries the rotation.
    """
    r = np.asarray(r, dtype=float)
    if r.shape == (3, 3):           # one rotation: in floats
        (r00, r01, _), (r10, r11, _), (r20, r21, r22) = r.tolist()
        cy = math.hypot(r00, r10)
        if cy < 1e-12:
            return np.array([0.0, math.atan2(-r20, cy), math.atan2(-r01, r11)])
        return np.array([math.atan2(r21, r22), math.atan2(-r20, cy), math.atan2(r10, r00)])
    cy = np.hypot(r[..., 0, 0], r[..., 1, 0])
    theta = np.arctan2(-r[..., 2, 0], cy)
    locked = cy < 1e-12
    psi = np.where(locked, 0.0, np.arctan2(r[..., 2, 1], r[..., 2, 2]))
    phi = np.where(locked, np.arctan2(-r[..., 0, 1], r[..., 1, 1]),
                   np.arctan2(r[..., 1, 0], r[..., 0, 0]))
    return np.stack([psi, theta, phi], axis=-1)


def rotation_to_quaternion(r) -> np.ndarray:
    """Unit quaternion ``(qx, qy, qz, qw)`` of a rotation matrix (qw >= 0)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = np.asarray(r, dtype=float).tolist()
    trace = r00 + r11 + r22
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = [(r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s, s / 4]
    elif r00 > r11 and r00 > r22:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        q = [s / 4, (r01 + r10) / s, (r02 + r20) / s, (r21 - r12) / s]
    elif r11 > r22:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        q = [(r01 + r10) / s, s / 4, (r12 + r21) / s, (r02 - r20) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        q = [(r02 + r20) / s, (r12 + r21) / s, s / 4, (r10 - r01) / s]
    norm = math.sqrt(sum(v * v for v in q))
    return np.array([v / norm for v in q] if q[3] >= 0 else [-v / norm for v in q])


def quaternion_to_rotation(q) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``(qx, qy, qz, qw)``."""
    x, y, z, w = np.asarray(q, dtype=float).tolist()
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def rotation_vector(r) -> np.ndarray:
    """The rotation vector (axis times angle, rad) of a rotation matrix: the log map.

    Parameters
    ----------
    r : array_like, shape (3, 3)
        A rotation matrix.

    Returns
    -------
    ndarray, shape (3,)
        ``w`` with ``|w|`` in [0, pi] and ``rotation_vector_to_matrix(w) == r``; at a half
        turn (``|w| = pi``) either of the two opposite vectors.
    """
    r = np.asarray(r, dtype=float)
    axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    sin = 0.5 * float(np.linalg.norm(axis))
    angle = float(np.arctan2(sin, (np.trace(r) - 1.0) / 2.0))
    if angle < 1e-9:
        return 0.5 * axis
    if np.pi - angle < 1e-3:
        # Near a half turn the antisymmetric part vanishes: the axis comes from the
        # symmetric part, (R + R^T) / 2 = cos I + (1 - cos) u u^T, and its sign from the
        # antisymmetric part.
        cos = (np.trace(r) - 1.0) / 2.0
        outer = (0.5 * (r + r.T) - cos * np.eye(3)) / (1.0 - cos)
        k = int(np.argmax(np.diag(outer)))
        u = outer[:, k] / np.linalg.norm(outer[:, k])
        return angle * (u if u @ axis >= 0 else -u)
    return angle * axis / (2.0 * sin)


def rotation_vector_to_matrix(w) -> np.ndarray:
    """Rodrigues' formula, the exp map: the rotation of angle ``|w|`` about ``w`` (rad).

    Parameters
    ----------
    w : array_like, shape (3,)
        Rotation vector (rad).

    Returns
    -------
    ndarray, shape (3, 3)
    """
    x, y, z = np.asarray(w, dtype=float).tolist()
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-12:
        return np.eye(3)
    x, y, z = x / angle, y / angle, z / angle
    # I + sin K + (1 - cos) K^2 with K = [k]x and K^2 = k k^T - I, in floats.
    s, c = math.sin(angle), 1.0 - math.cos(angle)
    return np.array([[1.0 + c * (x * x - 1.0), c * x * y - s * z, c * x * z + s * y],
                     [c * x * y + s * z, 1.0 + c * (y * y - 1.0), c * y * z - s * x],
                     [c * x * z - s * y, c * y * z + s * x, 1.0 + c * (z * z - 1.0)]])
