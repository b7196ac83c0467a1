"""Geometric constraints between sensed features (Montano 1991b), with their variance.

Each constraint is a scalar (a length, an angle, a distance) computed from two uncertain
features and its first-order variance from both features' covariances (Cov(e), each in its
own frame), for the statistical tests of recognition.
"""

from dataclasses import dataclass

import numpy as np

from april_spmodel.locations import point_position_jacobian
from april_spmodel.rotations import angles_to_rotation, skew
from april_spmodel.validation import check_covariance, check_location


@dataclass(frozen=True)
class Constraint:
    """A geometric relation between sensed features, with its first-order variance.

    Attributes
    ----------
    value : float
        m for lengths and distances, rad for angles.
    variance : float
        m^2 or rad^2.
    lower_bound : bool
        True when ``value`` bounds the true value from below (an edge sensed only in part).
    """

    value: float
    variance: float
    lower_bound: bool = False

    @property
    def std(self) -> float:
        return float(np.sqrt(self.variance))


def _checked(x1, cov1, x2, cov2, first: str = "x1", second: str = "x2") -> tuple:
    """Two features' locations and covariances, validated (the locations first), each
    named in a refusal as its argument is (``x1`` and ``cov1``, ``x_edge`` and
    ``cov_edge``): ``(x1, cov1, x2, cov2)``."""
    x1, x2 = check_location(x1, first), check_location(x2, second)
    return (x1, check_covariance(cov1, "cov" + first[1:]), x2,
            check_covariance(cov2, "cov" + second[1:]))


def _world_position_cov(x: np.ndarray, cov: np.ndarray) -> np.ndarray:
    j = point_position_jacobian(x)
    return j @ cov @ j.T


def edge_length(x1, cov1, x2, cov2, whole_edge: bool = True) -> Constraint:
    """The length between two sensed points of an edge.

    Parameters
    ----------
    x1, x2 : array_like, shape (6,)
        Point frames in W (m, rad); only the positions count.
    cov1, cov2 : array_like, shape (6, 6)
    whole_edge : bool
        False when the points were not at the edge's ends: the length is then a lower
        bound of the edge's.
    """
    x1, cov1, x2, cov2 = _checked(x1, cov1, x2, cov2)
    d = x2[:3] - x1[:3]
    length = float(np.linalg.norm(d))
    if length < 1e-9:
        raise ValueError("the two points of the edge coincide")
    u = d / length
    var = u @ (_world_position_cov(x1, cov1) + _world_position_cov(x2, cov2)) @ u
    return Constraint(length, float(var), lower_bound=not whole_edge)


def _axis_and_jacobian(x: np.ndarray, index: int):
    """A frame axis in W and its derivative by the frame's differential location (3, 6)."""
    r = angles_to_rotation(x[3:])
    j = np.zeros((3, 6))
    j[:, 3:] = -r @ skew(np.eye(3)[index])
    return r[:, index], j


def _angle_between(u1, j1, cov1, u2, j2, cov2, lines: bool) -> Constraint:
    c = float(u1 @ u2)
    sign = 1.0
    if lines and c < 0.0:
        c, sign = -c, -1.0
    cross = np.cross(u1, u2)
    s = float(np.linalg.norm(cross))
    angle = float(np.arctan2(s, c))
    if s > 1e-6:
        # d(angle) = -(u2 du1 + u1 du2) / sin(angle), with the sign of a line flip
        g1 = -sign * (u2 @ j1) / s
        g2 = -sign * (u1 @ j2) / s
        var = g1 @ cov1 @ g1 + g2 @ cov2 @ g2
    else:
        # Parallel: the angle is the norm of the small rotation between the axes; its
        # first-order variance is the mean square of that 2-D vector.
        cov_du = j1 @ cov1 @ j1.T + j2 @ cov2 @ j2.T
        var = float(np.trace((np.eye(3) - np.outer(u1, u1)) @ cov_du))
    return Constraint(angle, float(var))


def _perpendicular_mahalanobis2(v: np.ndarray, cov: np.ndarray, axis: np.ndarray) -> float:
    """The squared Mahalanobis distance of a 3-vector from 0 in the plane normal to
    ``axis`` (2 degrees of freedom): ``v`` and its covariance ``cov`` taken there."""
    other = np.eye(3)[int(np.argmin(np.abs(axis)))]
    b1 = np.cross(axis, other)
    b1 /= np.linalg.norm(b1)
    basis = np.stack([b1, np.cross(axis, b1)])                      # (2, 3)
    v2, c2 = basis @ v, basis @ cov @ basis.T
    return float(v2 @ np.linalg.pinv(c2, hermitian=True) @ v2)


def _misalignment(u1, j1, cov1, u2, j2, cov2, lines: bool) -> float:
    # The small rotation from u1 to u2 is u1 x u2 (its norm the sine of the angle), normal
    # to u1: d(u1 x u2) = -[u2]x du1 + [u1]x du2.
    if lines and u1 @ u2 < 0.0:
        u2, j2 = -u2, -j2
    g1, g2 = -skew(u2) @ j1, skew(u1) @ j2
    cov = g1 @ cov1 @ g1.T + g2 @ cov2 @ g2.T
    return _perpendicular_mahalanobis2(np.cross(u1, u2), cov, u1)


def misalignment_between_planes(x1, cov1, x2, cov2, antiparallel: bool = False) -> float:
    """How far two planes are from parallel (their outward normals the same), or from
    antiparallel (opposite), as the squared Mahalanobis distance of the small rotation
    between the normals, with 2 degrees of freedom.

    The test of an angle of 0 or pi: there the sensed angle is the norm of a 2-D error
    (Rayleigh, not Gaussian), and ``angle**2 / variance`` is not chi-square of 1 dof.
    """
    x1, cov1, x2, cov2 = _checked(x1, cov1, x2, cov2)
    n1, j1 = _axis_and_jacobian(x1, 2)
    n2, j2 = _axis_and_jacobian(x2, 2)
    if antiparallel:
        n2, j2 = -n2, -j2
    return _misalignment(n1, j1, cov1, n2, j2, cov2, lines=False)


def misalignment_between_edges(x1, cov1, x2, cov2) -> float:
    """How far two edge lines are from parallel: the squared Mahalanobis distance (2 dof)
    of the small rotation between them (see misalignment_between_planes)."""
    x1, cov1, x2, cov2 = _checked(x1, cov1, x2, cov2)
    u1, j1 = _axis_and_jacobian(x1, 0)
    u2, j2 = _axis_and_jacobian(x2, 0)
    return _misalignment(u1, j1, cov1, u2, j2, cov2, lines=True)


def misalignment_between_edge_and_normal(x_edge, cov_edge, x_plane, cov_plane) -> float:
    """How far an edge line is from a plane's normal (the edge square to the plane): the
    squared Mahalanobis distance (2 dof) of the small rotation between them."""
    x_edge, cov_edge, x_plane, cov_plane = _checked(
        x_edge, cov_edge, x_plane, cov_plane, "x_edge", "x_plane")
    u, ju = _axis_and_jacobian(x_edge, 0)
    n, jn = _axis_and_jacobian(x_plane, 2)
    return _misalignment(u, ju, cov_edge, n, jn, cov_plane, lines=True)


def angle_between_planes(x1, cov1, x2, cov2) -> Constraint:
    """The angle between two planes' outward normals (rad, in [0, pi])."""
    x1, cov1, x2, cov2 = _checked(x1, cov1, x2, cov2)
    n1, j1 = _axis_and_jacobian(x1, 2)
    n2, j2 = _axis_and_jacobian(x2, 2)
    return _angle_between(n1, j1, cov1, n2, j2, cov2, lines=False)


def angle_between_edges(x1, cov1, x2, cov2) -> Constraint:
    """The angle between two edge lines (rad, in [0, pi/2]: an edge has no direction)."""
    x1, cov1, x2, cov2 = _checked(x1, cov1, x2, cov2)
    u1, j1 = _axis_and_jacobian(x1, 0)
    u2, j2 = _axis_and_jacobian(x2, 0)
    return _angle_between(u1, j1, cov1, u2, j2, cov2, lines=True)


#: Largest angle (rad) between features still taken as parallel for a distance.
PARALLEL_TOLERANCE = np.deg2rad(5.0)


def _require_parallel(u1, u2, what: str, tolerance: float) -> None:
    angle = float(np.arccos(np.clip(abs(u1 @ u2), -1.0, 1.0)))
    if angle > tolerance:
        raise ValueError(f"the {what} are not parallel ({np.rad2deg(angle):.2f} deg apart, "
                         f"tolerance {np.rad2deg(tolerance):.2f} deg)")


def distance_between_parallel_planes(x1, cov1, x2, cov2,
                                     tolerance: float = PARALLEL_TOLERANCE) -> Constraint:
    """The distance from plane 1 to the origin of plane 2 along plane 1's normal (m, >= 0).

    Raises
    ------
    ValueError
        If the normals are more than ``tolerance`` rad from parallel.
    """
    x1, cov1, x2, cov2 = _checked(x1, cov1, x2, cov2)
    n1, jn1 = _axis_and_jacobian(x1, 2)
    n2, _ = _axis_and_jacobian(x2, 2)
    _require_parallel(n1, n2, "planes", tolerance)
    w = x2[:3] - x1[:3]
    signed = float(n1 @ w)
    g1 = w @ jn1 - n1 @ point_position_jacobian(x1)
    g2 = n1 @ point_position_jacobian(x2)
    var = g1 @ cov1 @ g1 + g2 @ cov2 @ g2
    return Constraint(abs(signed), float(var))


def distance_between_parallel_edges(x1, cov1, x2, cov2,
                                    tolerance: float = PARALLEL_TOLERANCE) -> Constraint:
    """The distance from edge line 1 to the origin of edge 2 (m, > 0).

    Raises
    ------
    ValueError
        If the edges are more than ``tolerance`` rad from parallel, or the distance is 0.
    """
    x1, cov1, x2, cov2 = _checked(x1, cov1, x2, cov2)
    u1, ju1 = _axis_and_jacobian(x1, 0)
    u2, _ = _axis_and_jacobian(x2, 0)
    _require_parallel(u1, u2, "edges", tolerance)
    return _line_to_point(x1, cov1, u1, ju1, x2, cov2,
                          "the edges lie on one line: their distance is 0")


def _line_to_point(x_line, cov_line, u, ju, x_point, cov_point, on_line: str) -> Constraint:
    """The distance from the line through ``x_line``'s origin along ``u`` (its x axis,
    with the Jacobian ``ju``) to ``x_point``'s origin, with its variance; ValueError
    ``on_line`` when the point is on the line."""
    w = x_point[:3] - x_line[:3]
    p = np.eye(3) - np.outer(u, u)
    perp = p @ w
    dist = float(np.linalg.norm(perp))
    if dist < 1e-9:
        raise ValueError(on_line)
    k = perp / dist
    # k . d(perp) = k P dw - (u . w)(k . du), as k is normal to u
    g_line = -k @ p @ point_position_jacobian(x_line) - (u @ w) * (k @ ju)
    g_point = k @ p @ point_position_jacobian(x_point)
    var = g_line @ cov_line @ g_line + g_point @ cov_point @ g_point
    return Constraint(dist, float(var))


def angle_between_edge_and_plane(x_edge, cov_edge, x_plane, cov_plane) -> Constraint:
    """The angle between an edge line and a plane's outward normal (rad, in [0, pi/2]:
    an edge has no direction); pi/2 when the edge is parallel to the plane."""
    x_edge, cov_edge, x_plane, cov_plane = _checked(
        x_edge, cov_edge, x_plane, cov_plane, "x_edge", "x_plane")
    u, ju = _axis_and_jacobian(x_edge, 0)
    n, jn = _axis_and_jacobian(x_plane, 2)
    return _angle_between(u, ju, cov_edge, n, jn, cov_plane, lines=True)


def distance_from_plane(x_plane, cov_plane, x_point, cov_point) -> Constraint:
    """The signed distance of a frame's origin (a vertex, a point of an edge) from a plane,
    along the plane's outward normal (m; positive outside the solid the face bounds).

    For an edge parallel to the plane it is the edge's distance from the plane: every
    point of the edge gives it.
    """
    x_plane, cov_plane, x_point, cov_point = _checked(
        x_plane, cov_plane, x_point, cov_point, "x_plane", "x_point")
    n, jn = _axis_and_jacobian(x_plane, 2)
    w = x_point[:3] - x_plane[:3]
    g_plane = w @ jn - n @ point_position_jacobian(x_plane)
    g_point = n @ point_position_jacobian(x_point)
    var = g_plane @ cov_plane @ g_plane + g_point @ cov_point @ g_point
    return Constraint(float(n @ w), float(var))


def distance_between_points(x1, cov1, x2, cov2) -> Constraint:
    """The distance between two frames' origins (two vertices; m, > 0)."""
    x1, cov1, x2, cov2 = _checked(x1, cov1, x2, cov2)
    d = x2[:3] - x1[:3]
    length = float(np.linalg.norm(d))
    if length < 1e-9:
        raise ValueError("the two points coincide: their distance has no direction")
    u = d / length
    g1, g2 = -u @ point_position_jacobian(x1), u @ point_position_jacobian(x2)
    return Constraint(length, float(g1 @ cov1 @ g1 + g2 @ cov2 @ g2))


def distance_from_line(x_edge, cov_edge, x_point, cov_point) -> Constraint:
    """The distance of a frame's origin (a vertex) from an edge line (m, > 0)."""
    x_edge, cov_edge, x_point, cov_point = _checked(
        x_edge, cov_edge, x_point, cov_point, "x_edge", "x_point")
    u, ju = _axis_and_jacobian(x_edge, 0)
    return _line_to_point(x_edge, cov_edge, u, ju, x_point, cov_point,
                          "the point lies on the line: its distance has no direction")


def offset_from_line(x_edge, cov_edge, x_point, cov_point) -> float:
    """How far a frame's origin (a vertex) is from lying on an edge line: the squared
    Mahalanobis distance (2 dof) of its offset across the line.

    The test of a distance of 0, where distance_from_line's value is the norm of a 2-D
    error (Rayleigh) and has no direction to take a variance along.
    """
    x_edge, cov_edge, x_point, cov_point = _checked(
        x_edge, cov_edge, x_point, cov_point, "x_edge", "x_point")
    u, ju = _axis_and_jacobian(x_edge, 0)
    w = x_point[:3] - x_edge[:3]
    p = np.eye(3) - np.outer(u, u)
    # d(P w) = P dw - (u . w) du - u (du . w); the last term is along u and drops out.
    g_edge = -p @ point_position_jacobian(x_edge) - (u @ w) * ju
    g_point = p @ point_position_jacobian(x_point)
    cov = g_edge @ cov_edge @ g_edge.T + g_point @ cov_point @ g_point.T
    return _perpendicular_mahalanobis2(p @ w, cov, u)
