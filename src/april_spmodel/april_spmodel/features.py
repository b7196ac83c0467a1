"""Features from sensed points: edges (eqs. 8-11), pair frames and planes (Fig. 3,
eqs. 12-14), vertices.

Each feature is a frame with a covariance (SPmodel): a vertex's origin is the vertex; an
edge's frame has x along the edge; a plane's has z along its outward normal. Which
components of the differential location a kind determines is its binding
(``BOUND_COMPONENTS``, april_spmodel.fusion.binding_matrix); the others are its degrees of
freedom, whose variances are not meaningful.
"""

import numpy as np

from april_spmodel.locations import (
    HALF_TURN_X,
    QUARTER_TURN_Z,
    differential_jacobian,
    j2_oplus,
    move_frame,
    ominus,
    oplus,
    point_position_jacobian,
)
from april_spmodel.rotations import angles_to_rotation, rotation_to_angles, skew
from april_spmodel.validation import check_array, check_covariance, check_location

#: The kinds of feature (april_interfaces/msg/Feature numbers them the same; a test checks).
VERTEX, EDGE, PLANE = 0, 1, 2
KIND_NAMES = {VERTEX: "vertex", EDGE: "edge", PLANE: "plane"}

#: Indices of e each kind of feature binds (rows of its binding matrix).
BOUND_COMPONENTS = {
    VERTEX: (0, 1, 2),
    EDGE: (1, 2, 4, 5),
    PLANE: (2, 3, 4),
}


def edge_jacobians(p1, p2):
    """The paper's ``F1*`` and ``F2*``: derivatives of eq. (8) by the two location vectors.

    Parameters
    ----------
    p1, p2 : array_like, shape (3,)
        Positions of the two sensed points in W (m).

    Returns
    -------
    f1_star, f2_star : ndarray, shape (6, 6)
        Rows: the edge location (px, py, pz, psi, alpha, beta); columns: the point location.
        Rows 5 and 6 hold ``f51 f52 f53`` and ``f61 f62 0`` (negated in ``f2_star``).
    """
    (x1, y1, z1), (x2, y2, z2) = np.asarray(p1, float), np.asarray(p2, float)
    d1 = (x2 - x1) ** 2 + (y2 - y1) ** 2
    d2 = d1 + (z2 - z1) ** 2
    if d2 < 1e-18:
        raise ValueError("the two points of the edge coincide")
    if d1 < 1e-12 * d2:
        raise ValueError("the edge is vertical: its pitch is +-90 deg, where the angles "
                         "of eq. (8) are singular")
    sd1 = np.sqrt(d1)
    f51 = (x1 - x2) * (z2 - z1) / (sd1 * d2)
    f52 = (y2 - y1) * (z1 - z2) / (sd1 * d2)
    f53 = sd1 / d2
    f61 = (y2 - y1) / d1
    f62 = (x1 - x2) / d1
    f1 = np.zeros((6, 6))
    f1[:3, :3] = np.eye(3)
    f1[4, :3] = (f51, f52, f53)
    f1[5, :3] = (f61, f62, 0.0)
    f2 = np.zeros((6, 6))
    f2[4, :3] = (-f51, -f52, -f53)
    f2[5, :3] = (-f61, -f62, 0.0)
    return f1, f2


def edge_from_points(x1, cov1, x2, cov2):
    """The edge frame through two sensed points and its covariance, eqs. (8)-(11).

    The frame is ``(p1, 0, alpha, beta)``: origin at the first point, x axis towards the
    second, no roll. ``Cov(^E e) = F1 Cov(^P1 e) F1^T + F2 Cov(^P2 e) F2^T`` with
    ``Fi = J2(+){x_E, 0}^-1 Fi* J2(+){x_Pi, 0}``; only the points' positions enter.

    Parameters
    ----------
    x1, x2 : array_like, shape (6,)
        The point frames in W (m, rad), e.g. from ``sensor_point``.
    cov1, cov2 : array_like, shape (6, 6)
        Their Cov(e), each in its own frame.

    Returns
    -------
    x_edge : ndarray, shape (6,)
    cov_edge : ndarray, shape (6, 6)
        Cov of the edge's differential location in the edge frame. Roll is the edge's
        degree of freedom (0 by eq. 8); the dpsi variance it carries comes from keeping
        roll 0 while alpha and beta move, and is not information about the edge.

    Raises
    ------
    ValueError
        For coincident points or a vertical edge (pitch +-90 deg).
    """
    x1, x2 = check_location(x1, "x1"), check_location(x2, "x2")
    cov1, cov2 = check_covariance(cov1, "cov1"), check_covariance(cov2, "cov2")
    p1, p2 = x1[:3], x2[:3]
    f1_star, f2_star = edge_jacobians(p1, p2)
    d = p2 - p1
    alpha = np.arctan2(p1[2] - p2[2], np.hypot(d[0], d[1]))
    beta = np.arctan2(d[1], d[0])
    x_edge = np.array([p1[0], p1[1], p1[2], 0.0, alpha, beta])
    j_edge_inv = np.linalg.inv(j2_oplus(x_edge, np.zeros(6)))
    # J2(+){x_P, 0}: only its position rows meet the non-zero columns of Fi*, and those are
    # (R 0) for any orientation, so point frames at pitch +-90 deg are fine here.
    g1 = j_edge_inv @ f1_star[:, :3] @ point_position_jacobian(x1)
    g2 = j_edge_inv @ f2_star[:, :3] @ point_position_jacobian(x2)
    cov = g1 @ cov1 @ g1.T + g2 @ cov2 @ g2.T
    return x_edge, 0.5 * (cov + cov.T)


# --------------------------------------------------------------------------------------------
# Planes (Fig. 3, eqs. 12-14)
# --------------------------------------------------------------------------------------------

def frame_from_point_pair(x_a, cov_a, x_b, cov_b, x_axis_hint=None):
    """The frame F of Fig. 3b from the two points the frontal sensors measure at once.

    Origin in the middle of the points, z axis from ``a`` to ``b``, x axis as near the
    hint as orthogonality allows. Only the points' positions carry uncertainty; the hint
    is taken as exact. The two errors are taken as independent: for two readings at one
    robot pose, build the pair in the robot frame (``sensor_point`` with the identity
    and a zero covariance for the robot) and bring it to W with ``sensed_frame``.

    Parameters
    ----------
    x_a, x_b : array_like, shape (6,)
        Point frames in W (m, rad), e.g. from ``sensor_point``.
    cov_a, cov_b : array_like, shape (6, 6)
        Their Cov(e).
    x_axis_hint : array_like, shape (3,), optional
        A direction in W; by default the mean of the two point frames' x axes (the beams).

    Returns
    -------
    x_frame : ndarray, shape (6,)
    cov_frame : ndarray, shape (6, 6)
    """
    x_a, x_b = check_location(x_a, "x_a"), check_location(x_b, "x_b")
    cov_a, cov_b = check_covariance(cov_a, "cov_a"), check_covariance(cov_b, "cov_b")
    pa, pb = x_a[:3], x_b[:3]
    length = float(np.linalg.norm(pb - pa))
    if length < 1e-9:
        raise ValueError("the two points of the pair coincide")
    z = (pb - pa) / length
    if x_axis_hint is None:
        hint = angles_to_rotation(x_a[3:])[:, 0] + angles_to_rotation(x_b[3:])[:, 0]
    else:
        hint = check_array(x_axis_hint, (3,), "x_axis_hint")
    h_perp = hint - (hint @ z) * z
    h_norm = float(np.linalg.norm(h_perp))
    if h_norm < 1e-6 * max(1.0, float(np.linalg.norm(hint))):
        raise ValueError("the x axis hint is parallel to the line between the points")
    x_axis = h_perp / h_norm
    y_axis = np.cross(z, x_axis)
    r = np.column_stack([x_axis, y_axis, z])
    origin = 0.5 * (pa + pb)
    # First-order change of the frame, in its own axes, with the points' world positions.
    dz = (np.eye(3) - np.outer(z, z)) / length                  # dz / d(pb - pa)
    rot = np.vstack([-y_axis @ dz, x_axis @ dz, -(hint @ z) / h_norm * (y_axis @ dz)])
    g_b = np.zeros((6, 3))
    g_b[:3] = 0.5 * r.T
    g_b[3:] = rot
    g_a = g_b.copy()
    g_a[3:] = -rot
    ja = g_a @ point_position_jacobian(x_a)
    jb = g_b @ point_position_jacobian(x_b)
    cov = ja @ cov_a @ ja.T + jb @ cov_b @ jb.T
    return np.concatenate([origin, rotation_to_angles(r)]), 0.5 * (cov + cov.T)


def plane_from_frames(x1, cov1, x2, cov2, outward=None, paper_covariance=False):
    """The plane frame S from the frames F1 and F2 of Fig. 3, eqs. (12)-(14).

    The orientation is the paper's: ``^W x_S = ^W x_F1 (+) R (+) ^F1 x_F2``, ``R`` a 90 deg
    turn about z, ``^F1 x_F2 = (-) ^W x_F1 (+) ^W x_F2``: F2 turned 90 deg about the z axis
    of F1. With the z axes of F1 and F2 along two crossing directions of the surface, the
    z axis of S is their cross product, the plane's normal. The origin is F1's, one of the
    sensed (middle) points, as the paper's text asks: the same as the paper's formula when
    F1 and F2 share their origin (the quarter turn is about the tool axis through it), and
    still on the plane when they do not.

    The covariance is the first-order propagation of both frames' errors:
    ``e_S = G1 e_F1 + G2 e_F2`` with, for rotations, ``delta_S = delta_2 + R12^T (Rz^T - I)
    delta_1`` (``R12`` the rotation of ``^F1 x_F2``) and, for the origin, ``d_S = R_S^T R_1
    d_1``. The paper writes ``Cov(^S e) = ^F2 J_F1 Cov(^F1 e) ^F2 J_F1^T + Cov(^F2 e)``,
    which leaves out the error of the leading ``^W x_F1``; ``paper_covariance=True``
    returns that form for comparison (docs/spmodel.md shows its Monte Carlo consistency).

    Parameters
    ----------
    x1, x2 : array_like, shape (6,)
        ``^W x_F1``, ``^W x_F2`` (m, rad).
    cov1, cov2 : array_like, shape (6, 6)
        Their Cov(e).
    outward : array_like, shape (3,), optional
        A direction in W out of the object's face. If the constructed normal points the
        other way the frame is turned 180 deg about its x axis (exactly, with its
        covariance), so that z is the outward normal.
    paper_covariance : bool, optional

    Returns
    -------
    x_plane : ndarray, shape (6,)
    cov_plane : ndarray, shape (6, 6)
    """
    x1, x2 = check_location(x1, "x1"), check_location(x2, "x2")
    cov1, cov2 = check_covariance(cov1, "cov1"), check_covariance(cov2, "cov2")
    r1 = angles_to_rotation(x1[3:])
    r2 = angles_to_rotation(x2[3:])
    if np.linalg.norm(np.cross(r1[:, 2], r2[:, 2])) < 1e-3:
        raise ValueError("the z axes of F1 and F2 are parallel: they do not span a plane")
    rz = angles_to_rotation(QUARTER_TURN_Z[3:])
    r12 = r1.T @ r2
    r_s = r1 @ rz @ r12
    x_plane = np.concatenate([x1[:3], rotation_to_angles(r_s)])
    if paper_covariance:
        x12 = oplus(ominus(x1), x2)
        g1, g2 = -differential_jacobian(x12), np.eye(6)
    else:
        g1, g2 = np.zeros((6, 6)), np.zeros((6, 6))
        g1[:3, :3] = r_s.T @ r1
        g1[3:, 3:] = r12.T @ (rz.T - np.eye(3))
        g2[3:, 3:] = np.eye(3)
    cov = g1 @ cov1 @ g1.T + g2 @ cov2 @ g2.T
    if outward is not None:
        out = check_array(outward, (3,), "outward")
        if r_s[:, 2] @ out < 0.0:
            x_plane, cov = move_frame(x_plane, cov, HALF_TURN_X)
    return x_plane, 0.5 * (cov + cov.T)


# --------------------------------------------------------------------------------------------
# Vertices
# --------------------------------------------------------------------------------------------

def vertex_from_features(features):
    """The vertex where sensed edges (and planes) meet, with its covariance.

    The point nearest, in least squares, to every edge line and plane given:
    ``v = A^-1 b`` with ``A = sum Q_i``, ``b = sum Q_i o_i``, ``Q = I - u u^T`` for an edge
    (origin o, direction u = x axis) and ``Q = n n^T`` for a plane (normal n = z axis).
    Its first-order covariance comes from the features' Cov(e) through the analytic
    derivative of v by each feature's origin and axis.

    Parameters
    ----------
    features : sequence of (kind, x, cov)
        ``kind`` EDGE or PLANE, ``x`` shape (6,) in W, ``cov`` shape (6, 6). At least two
        edges, or edges and planes whose directions fix a point.

    Returns
    -------
    x_vertex : ndarray, shape (6,)
        Origin at the vertex, axes along W's (orientation is a vertex's degree of freedom).
    cov_vertex : ndarray, shape (6, 6)
        Position block: the vertex's covariance in W; the orientation blocks are zero.
    """
    items = list(features)
    if len(items) < 2:
        raise ValueError(f"a vertex needs at least two features, got {len(items)}")
    parsed = []
    for i, item in enumerate(items):
        if len(item) != 3:
            raise ValueError(f"feature {i} must be (kind, x, cov)")
        kind, x, cov = item
        if kind not in (EDGE, PLANE):
            raise ValueError(f"feature {i}: a vertex is computed from edges and planes, "
                             f"not a {KIND_NAMES.get(kind, repr(kind))}")
        x = check_location(x, f"feature {i} location")
        cov = check_covariance(cov, f"feature {i} covariance")
        r = angles_to_rotation(x[3:])
        axis = r[:, 0] if kind == EDGE else r[:, 2]
        q = np.eye(3) - np.outer(axis, axis) if kind == EDGE else np.outer(axis, axis)
        parsed.append((kind, x[:3], r, axis, q, cov))
    a = sum(item[4] for item in parsed)
    if np.linalg.cond(a) > 1e8:
        raise ValueError("the features do not meet in a single point (they are parallel)")
    a_inv = np.linalg.inv(a)
    v = a_inv @ sum(q @ o for _, o, _, _, q, _ in parsed)
    cov_v = np.zeros((3, 3))
    for kind, o, r, axis, q, cov in parsed:
        w = o - v
        # dv = A^-1 (Q do + dQ (o - v)), do = R d, d(axis) = R (delta x e_axis)
        g = np.zeros((3, 6))
        g[:, :3] = a_inv @ q @ r
        local_axis = np.eye(3)[0 if kind == EDGE else 2]
        d_axis = -r @ skew(local_axis)                      # d(axis) / d(delta)
        sign = -1.0 if kind == EDGE else 1.0
        d_q_w = sign * (np.outer(axis, w) @ d_axis + (axis @ w) * d_axis)
        g[:, 3:] = a_inv @ d_q_w
        cov_v += g @ cov @ g.T
    cov_out = np.zeros((6, 6))
    cov_out[:3, :3] = 0.5 * (cov_v + cov_v.T)
    return np.concatenate([v, np.zeros(3)]), cov_out
