"""Locations and their Jacobians: compounding (Smith, Self & Cheeseman), SPmodel frames.

A location vector ``x = (px, py, pz, psi, theta, phi)``, shape (6,), is the origin of a
frame F in a reference frame W (m) and the angles (rad) of ``R = Rz(phi) Ry(theta)
Rx(psi)``, whose columns are F's axes in W (april_spmodel.rotations). ``theta`` (pitch)
lies in [-pi/2, pi/2]; the angles are singular at ``theta = +-pi/2``.

``oplus(x1, x2)`` is the location of frame 3 in frame 1 when ``x1`` locates frame 2 in
frame 1 and ``x2`` frame 3 in frame 2 (``T1 @ T2`` of homogeneous matrices);
``ominus(x)`` the location of frame 1 in frame 2 (``inv(T)``). A differential location
``e = (dpx, dpy, dpz, dpsi, dtheta, dphi)`` is a small location of the true frame in the
estimated one, ``x = x_hat (+) e``, in the frame's own axes (m, rad).

``oplus``, ``ominus``, their Jacobians, ``location_to_matrix`` and ``matrix_to_location``
take stacks, shape (..., 6), and broadcast; the other functions take one location.
"""

import numpy as np

from april_spmodel.rotations import angles_to_rotation, rotation_to_angles, skew
from april_spmodel.validation import check_location, check_not_singular


def location_to_matrix(x) -> np.ndarray:
    """The 4x4 homogeneous transform of location ``x``, (..., 6) -> (..., 4, 4)."""
    x = check_location(x, "x", batch=True)
    t = np.zeros(x.shape[:-1] + (4, 4))
    t[..., :3, :3] = angles_to_rotation(x[..., 3:])
    t[..., :3, 3] = x[..., :3]
    t[..., 3, 3] = 1.0
    return t


def matrix_to_location(t) -> np.ndarray:
    """The location vector of a 4x4 homogeneous transform, (..., 4, 4) -> (..., 6)."""
    t = np.asarray(t, dtype=float)
    return np.concatenate([t[..., :3, 3], rotation_to_angles(t[..., :3, :3])], axis=-1)


def _angle_rates(angles: np.ndarray) -> np.ndarray:
    """E(a): the world-frame rotation vector of a small change of the angles, dw = E da."""
    theta, phi = angles[..., 1], angles[..., 2]       # E does not depend on psi
    e = np.zeros(angles.shape[:-1] + (3, 3))
    ct, st, cp, sp = np.cos(theta), np.sin(theta), np.cos(phi), np.sin(phi)
    e[..., 0, 0], e[..., 0, 1] = cp * ct, -sp
    e[..., 1, 0], e[..., 1, 1] = sp * ct, cp
    e[..., 2, 0], e[..., 2, 2] = -st, 1.0
    return e


def _angle_rates_inverse(angles: np.ndarray) -> np.ndarray:
    """E(a)^-1 in closed form (singular at pitch +-90 deg)."""
    theta, phi = angles[..., 1], angles[..., 2]
    ct, tt, cp, sp = np.cos(theta), np.tan(theta), np.cos(phi), np.sin(phi)
    e = np.zeros(angles.shape[:-1] + (3, 3))
    e[..., 0, 0], e[..., 0, 1] = cp / ct, sp / ct
    e[..., 1, 0], e[..., 1, 1] = -sp, cp
    e[..., 2, 0], e[..., 2, 1], e[..., 2, 2] = cp * tt, sp * tt, 1.0
    return e


def oplus(x1, x2) -> np.ndarray:
    """Compose two locations: ``x1 (+) x2``.

    Parameters
    ----------
    x1 : array_like, shape (..., 6)
        Location of frame B in frame A (m, rad).
    x2 : array_like, shape (..., 6)
        Location of frame C in frame B (m, rad).

    Returns
    -------
    ndarray, shape (..., 6)
        Location of frame C in frame A.
    """
    x1 = check_location(x1, "x1", batch=True)
    x2 = check_location(x2, "x2", batch=True)
    r1 = angles_to_rotation(x1[..., 3:])
    p = x1[..., :3] + np.einsum("...ij,...j->...i", r1, x2[..., :3])
    r = r1 @ angles_to_rotation(x2[..., 3:])
    return np.concatenate([p, rotation_to_angles(r)], axis=-1)


def ominus(x) -> np.ndarray:
    """Invert a location: ``(-) x``, the location of frame A in frame B when x is B in A.

    Parameters
    ----------
    x : array_like, shape (..., 6)

    Returns
    -------
    ndarray, shape (..., 6)
    """
    x = check_location(x, "x", batch=True)
    rt = np.swapaxes(angles_to_rotation(x[..., 3:]), -1, -2)
    p = -np.einsum("...ij,...j->...i", rt, x[..., :3])
    return np.concatenate([p, rotation_to_angles(rt)], axis=-1)


def _composition_parts(x1, x2, differentiated: str):
    """Checked inputs, their composition, R1 and a zero Jacobian of the broadcast shape;
    refuses a singular pitch of the differentiated input or of the composition."""
    x1 = check_location(x1, "x1", batch=True)
    x2 = check_location(x2, "x2", batch=True)
    x3 = oplus(x1, x2)
    check_not_singular(x1 if differentiated == "x1" else x2, differentiated)
    check_not_singular(x3, "x1 (+) x2")
    shape = np.broadcast_shapes(x1.shape, x2.shape)[:-1]
    return x1, x2, x3, angles_to_rotation(x1[..., 3:]), np.zeros(shape + (6, 6))


def j1_oplus(x1, x2) -> np.ndarray:
    """Jacobian of ``x1 (+) x2`` with respect to ``x1``, shape (..., 6, 6).

    Raises
    ------
    ValueError
        If ``x1`` or the composition has a pitch of +-90 deg.
    """
    x1, x2, x3, r1, j = _composition_parts(x1, x2, "x1")
    e1 = _angle_rates(x1[..., 3:])
    j[..., :3, :3] = np.eye(3)
    j[..., :3, 3:] = -skew(np.einsum("...ij,...j->...i", r1, x2[..., :3])) @ e1
    j[..., 3:, 3:] = _angle_rates_inverse(x3[..., 3:]) @ e1
    return j


def j2_oplus(x1, x2) -> np.ndarray:
    """Jacobian of ``x1 (+) x2`` with respect to ``x2``, shape (..., 6, 6).

    Raises
    ------
    ValueError
        If ``x2`` or the composition has a pitch of +-90 deg.
    """
    x1, x2, x3, r1, j = _composition_parts(x1, x2, "x2")
    j[..., :3, :3] = r1
    j[..., 3:, 3:] = _angle_rates_inverse(x3[..., 3:]) @ r1 @ _angle_rates(x2[..., 3:])
    return j


def j_ominus(x) -> np.ndarray:
    """Jacobian of ``(-) x`` with respect to ``x``, shape (..., 6, 6).

    Raises
    ------
    ValueError
        If ``x`` or its inverse has a pitch of +-90 deg.
    """
    x = check_location(x, "x", batch=True)
    xi = ominus(x)
    check_not_singular(x, "x")
    check_not_singular(xi, "(-) x")
    rt = np.swapaxes(angles_to_rotation(x[..., 3:]), -1, -2)
    e = _angle_rates(x[..., 3:])
    j = np.zeros(x.shape[:-1] + (6, 6))
    j[..., :3, :3] = -rt
    j[..., :3, 3:] = -rt @ skew(x[..., :3]) @ e
    j[..., 3:, 3:] = -_angle_rates_inverse(xi[..., 3:]) @ rt @ e
    return j


def differential_jacobian(x) -> np.ndarray:
    """The Jacobian ``^F J_W`` that carries a differential location from W to F.

    For ``x = ^W x_F``, a small location ``^W e`` applied in W (``^W e (+) x``) equals
    ``x (+) ^F e`` with ``^F e = ^F J_W ^W e`` (Paul 1981; the paper's ``^F J_W``). It is
    the adjoint of ``(-) x``: ``[[R^T, -R^T [p]x], [0, R^T]]``; it has no singularity.

    Parameters
    ----------
    x : array_like, shape (6,)
        Location of F in W (m, rad).

    Returns
    -------
    ndarray, shape (6, 6)
    """
    x = check_location(x, "x")
    rt = angles_to_rotation(x[3:]).T
    j = np.zeros((6, 6))
    j[:3, :3] = rt
    j[:3, 3:] = -rt @ skew(x[:3])
    j[3:, 3:] = rt
    return j


def differential_jacobians(xs) -> np.ndarray:
    """``differential_jacobian`` of many locations at once.

    Parameters
    ----------
    xs : array_like, shape (n, 6)
        Locations of frames F_i in W (m, rad).

    Returns
    -------
    ndarray, shape (n, 6, 6)
    """
    xs = check_location(xs, "xs", batch=True).reshape(-1, 6)
    rt = np.swapaxes(angles_to_rotation(xs[:, 3:]), 1, 2)
    p = xs[:, :3]
    skew_p = np.zeros((len(p), 3, 3))
    skew_p[:, 0, 1], skew_p[:, 0, 2], skew_p[:, 1, 2] = -p[:, 2], p[:, 1], -p[:, 0]
    skew_p -= np.swapaxes(skew_p, 1, 2)
    j = np.zeros((len(p), 6, 6))
    j[:, :3, :3] = j[:, 3:, 3:] = rt
    j[:, :3, 3:] = -rt @ skew_p
    return j


#: The 90 deg rotation about z of the paper's plane construction.
QUARTER_TURN_Z = np.array([0.0, 0.0, 0.0, 0.0, 0.0, np.pi / 2])
#: Half turns about a frame's own x and z axes (a plane's flip, an edge's symmetry).
HALF_TURN_X = np.array([0.0, 0.0, 0.0, np.pi, 0.0, 0.0])
HALF_TURN_Z = np.array([0.0, 0.0, 0.0, 0.0, 0.0, np.pi])


def move_frame(x, cov, motion):
    """The same uncertain frame moved by an exact location in its own axes.

    ``x (+) motion``, with ``Cov(e)`` carried to the moved frame by
    ``differential_jacobian(motion)``: exact, as the motion has no error.

    Parameters
    ----------
    x : array_like, shape (6,)
    cov : array_like, shape (6, 6)
        Cov(e) of x, in x's frame.
    motion : array_like, shape (6,)
        The moved frame in x's frame (m, rad).

    Returns
    -------
    x_moved : ndarray, shape (6,)
    cov_moved : ndarray, shape (6, 6)
    """
    j = differential_jacobian(motion)
    return oplus(x, motion), j @ np.asarray(cov, dtype=float) @ j.T


def move_frames(x, cov, motions):
    """``move_frame`` of one uncertain frame by many exact motions at once.

    Parameters
    ----------
    x : array_like, shape (6,)
    cov : array_like, shape (6, 6)
        Cov(e) of x, in x's frame.
    motions : array_like, shape (n, 6)
        The moved frames in x's frame (m, rad).

    Returns
    -------
    x_moved : ndarray, shape (n, 6)
    cov_moved : ndarray, shape (n, 6, 6)
    """
    motions = check_location(motions, "motions", batch=True).reshape(-1, 6)
    j = differential_jacobians(motions)
    moved = oplus(np.broadcast_to(np.asarray(x, dtype=float), motions.shape), motions)
    return moved, j @ np.asarray(cov, dtype=float) @ np.swapaxes(j, 1, 2)


def point_position_jacobian(x) -> np.ndarray:
    """d(world position of F's origin) / d(^F e) at ``x``: ``(R 0)``, shape (3, 6)."""
    j = np.zeros((3, 6))
    j[:, :3] = angles_to_rotation(np.asarray(x, dtype=float)[3:])
    return j
