"""Rotations: matrices, yaw-pitch-roll angles, quaternions and rotation vectors.

The one place in the workspace where a rotation changes form (the URDF's roll-pitch-yaw,
the tool pose's quaternion, the servo's rotation vector, the robot's small error all come
here). A rotation matrix has the frame's axes as its columns, in the reference frame.

Angles ``(psi, theta, phi)`` are the paper's yaw-pitch-roll: ``R = Rz(phi) Ry(theta)
Rx(psi)`` (rad), the same as URDF's ``rpy = (psi, theta, phi)``. Quaternions are
``(qx, qy, qz, qw)`` as in geometry_msgs. A rotation vector ``w`` (rad) is the axis times
the angle, the log map of SO(3); ``rotation_vector_to_matrix`` is its exp map.
"""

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
    cy = np.hypot(r[..., 0, 0], r[..., 1, 0])
    theta = np.arctan2(-r[..., 2, 0], cy)
    locked = cy < 1e-12
    psi = np.where(locked, 0.0, np.arctan2(r[..., 2, 1], r[..., 2, 2]))
    phi = np.where(locked, np.arctan2(-r[..., 0, 1], r[..., 1, 1]),
                   np.arctan2(r[..., 1, 0], r[..., 0, 0]))
    return np.stack([psi, theta, phi], axis=-1)


def rotation_to_quaternion(r) -> np.ndarray:
    """Unit quaternion ``(qx, qy, qz, qw)`` of a rotation matrix (qw >= 0)."""
    r = np.asarray(r, dtype=float)
    trace = np.trace(r)
    if trace > 0.0:
        s = 2.0 * np.sqrt(1.0 + trace)
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, s / 4]
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [s / 4, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s]
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = [(r[0, 1] + r[1, 0]) / s, s / 4, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = [(r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, s / 4, (r[1, 0] - r[0, 1]) / s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def quaternion_to_rotation(q) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``(qx, qy, qz, qw)``."""
    x, y, z, w = np.asarray(q, dtype=float)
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
    w = np.asarray(w, dtype=float)
    angle = float(np.linalg.norm(w))
    if angle < 1e-12:
        return np.eye(3)
    k = skew(w / angle)
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)
