"""A sensing goal, checked, and what it ends with (pure Python: no rclpy, no pybullet).

``check_goal`` makes a ``Goal`` of a SenseFeature goal's fields, or refuses it naming the
field (BAD_GOAL), its opening chosen when it gives none: the largest (up to the cell's
default) whose frontal pair fits with ``pair_margin`` beyond each beam
(april_sensing.planning.fitting_opening): across a plane's region; for an edge or a
vertex, across the face at the inset its plane is sensed at (``face_inset``, or halfway
across a face narrower than twice it) and along the edge within ``end_margin`` of each
end. A strategy (april_sensing.strategies) senses the ``Feature``; the goal ends with an
``Outcome``. The hypothesis frames' conventions are april_sensing.strategies'.
"""

from dataclasses import dataclass, field

import numpy as np

import april_spmodel as sp
from april_description import puma560
from april_sensing.observations import BAD_GOAL, SensingError
from april_sensing.planning import Settings, fitting_opening, rotation

#: The region a plane is sensed in when the goal leaves ``length`` at 0 (m).
DEFAULT_PLANE_REGION = 0.10


@dataclass(frozen=True)
class Goal:
    """A checked SenseFeature goal (world frame; m, rad, s).

    ``hypothesis`` is the location vector of the hypothesized feature frame,
    ``hypothesis_cov`` its Cov(e) (zeros when the goal gave none), ``previous`` an earlier
    estimate ``(x, cov)`` to fuse with, or None. ``opening`` is the gripper's for the goal
    (m; the goal's, or the one check_goal chose), None for the settings' as they are;
    ``width`` an edge's face across it (m; 0: unknown).
    """

    kind: int
    hypothesis: np.ndarray
    hypothesis_cov: np.ndarray
    length: float
    standoff: float
    speed_limit: float = 0.0
    timeout: float = 0.0
    previous: tuple | None = None
    opening: float | None = None
    width: float = 0.0


def face_inset(settings: Settings, width: float) -> float:
    """How far in from an edge (and, for a vertex, from both its edges) its face's plane is
    sensed (m): ``face_inset``, or halfway across a face of ``width`` (m; 0: unknown)
    narrower than twice that."""
    if width > 0:
        return min(settings.face_inset, width / 2.0)
    return settings.face_inset


def edge_opening(settings: Settings, length: float, width: float) -> float:
    """The opening an edge or vertex goal chooses (m), for an edge of ``length`` and its
    face of ``width`` across it (0: unknown): the largest whose pair fits across the face
    at its inset (``fitting_opening`` of twice the inset: room to the edge on one side, as
    much or more on the other) and along the edge within ``end_margin`` of each end."""
    return min(fitting_opening(settings, 2.0 * face_inset(settings, width)),
               fitting_opening(settings, length, margin=settings.end_margin))


@dataclass(frozen=True)
class Feature:
    """A sensed feature: kind, location ``x`` (6,) in world, ``cov`` its Cov(e) (6, 6),
    and the world positions (m) of the sensed points it came from, shape (n, 3)."""

    kind: int
    x: np.ndarray
    cov: np.ndarray = field(repr=False)
    points: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class Outcome:
    """How a goal ended: the feature (fused, with a previous estimate), the features
    sensed on the way (e.g. the plane an edge lies on), the motions made, and a message.
    ``observed`` is the feature as sensed, before fusion."""

    feature: Feature
    by_products: tuple
    motions: tuple
    message: str
    observed: Feature | None = None


def check_goal(kind, position, quaternion, ros_covariance, length, standoff, speed_limit,
               timeout, settings: Settings, previous=None, opening=0.0, width=0.0) -> Goal:
    """Check a SenseFeature goal's fields and make a ``Goal``, its opening chosen when it
    gives none (the module's docstring says how).

    Parameters
    ----------
    kind : int
    position : sequence of 3 float
        Hypothesis origin in world (m).
    quaternion : sequence of 4 float
        (x, y, z, w), of unit norm (within 1e-3; normalised).
    ros_covariance : sequence of 36 float
        The hypothesis's ROS pose covariance (world axes); all zeros for none.
    length, standoff, speed_limit, timeout : float
        m, m, m/s, s.
    settings : Settings
    previous : tuple, optional
        ``(kind, position, quaternion, spmodel_covariance)`` of an earlier estimate.
    opening : float
        The gripper's opening for the goal (m), within the cell's travel; 0: chosen.
    width : float
        An edge's (a vertex's) face across the edge (m); 0: unknown.

    Raises
    ------
    SensingError
        BAD_GOAL, naming the field.
    """
    def bad(message):
        return SensingError(BAD_GOAL, message)

    if kind not in sp.KIND_NAMES:
        raise bad(f"kind {kind}: unknown (VERTEX=0, EDGE=1, PLANE=2)")
    values = {"hypothesis.pose.position": position, "hypothesis.pose.orientation": quaternion,
              "hypothesis.covariance": ros_covariance,
              "length": [length], "standoff": [standoff], "speed_limit": [speed_limit],
              "timeout": [timeout], "opening": [opening], "width": [width]}
    for name, value in values.items():
        array = np.asarray(value, dtype=float)
        if not np.all(np.isfinite(array)):
            raise bad(f"{name} is not finite: {array.tolist()}")
    for name in ("length", "speed_limit", "timeout", "opening", "width"):
        if values[name][0] < 0:
            raise bad(f"{name} is {values[name][0]}: must be >= 0")
    if opening > 0:
        lo, hi = settings.travel
        if not lo - 1e-12 <= opening <= hi + 1e-12:
            raise bad(f"opening {opening:g} m is outside the gripper's travel [{lo:g}, "
                      f"{hi:g}] m")
    q = np.asarray(quaternion, dtype=float)
    if abs(np.linalg.norm(q) - 1.0) > 1e-3:
        raise bad(f"hypothesis.pose.orientation has norm {np.linalg.norm(q):.6f}, not a unit "
                  "quaternion")
    try:
        x, cov = sp.from_pose_with_covariance(position, q / np.linalg.norm(q),
                                              np.reshape(ros_covariance, (6, 6)))
    except ValueError as error:
        raise bad(f"hypothesis.covariance: {error}") from None
    lo = max(settings.ranges[n][0] for n in settings.pair)
    hi = min(settings.ranges[n][1] for n in settings.pair)
    far = float(np.linalg.norm(np.asarray(position, dtype=float) - puma560.SHOULDER))
    tool = 0.0 if settings.cell is None else settings.cell.gripper.flange_to_tool
    limit = puma560.outer_reach(tool) + hi
    if far > limit:
        raise bad(f"hypothesis.pose.position {np.round(position, 3).tolist()} m is {far:.2f} "
                  f"m from the robot's shoulder, beyond any reach of the sensors "
                  f"({limit:.2f} m)")
    if not lo < standoff < hi:
        raise bad(f"standoff {standoff} m is outside the frontal sensors' range ({lo:g}, "
                  f"{hi:g}) m")
    if standoff <= settings.guard_distance:
        raise bad(f"standoff {standoff} m is within the guard distance "
                  f"{settings.guard_distance:g} m")
    chosen = "" if opening > 0 else " (the opening the server chose)"
    if kind == sp.PLANE:
        length = length or DEFAULT_PLANE_REGION
        opening = float(opening or fitting_opening(settings, length))
        span = settings.span_at(opening)
        if length < span:
            raise bad(f"length {length} m: the region must hold the frontal pair, "
                      f"{span:.3f} m apart at an opening of {opening:g} m{chosen}")
    else:
        opening = float(opening or edge_opening(settings, length, width))
        span = settings.span_at(opening)
        need = span + 2 * settings.end_margin
        if length < need:
            raise bad(f"length {length} m: an {sp.KIND_NAMES[kind]} needs the edge length, at "
                      f"least {need:.3f} m (the frontal pair, {span:.3f} m apart at an "
                      f"opening of {opening:g} m{chosen}, within {settings.end_margin:g} m of "
                      "each end)")
    if rotation(x)[2, 2] < -0.2:
        raise bad("hypothesis: the face normal (frame z) points down; the gripper cannot "
                  "look up at a face")
    fused = None
    if previous is not None:
        p_kind, p_position, p_quaternion, p_cov = previous
        if p_kind != kind:
            raise bad(f"previous.kind {p_kind} differs from kind {kind}")
        try:
            p_x, _ = sp.from_pose_with_covariance(p_position, p_quaternion, np.zeros((6, 6)))
            p_cov = sp.check_covariance(np.reshape(np.asarray(p_cov, dtype=float), (6, 6)),
                                        "previous.spmodel_covariance")
        except ValueError as error:
            raise bad(f"previous: {error}") from None
        b = sp.binding_matrix(kind)
        if np.linalg.matrix_rank(b @ p_cov @ b.T) < len(b):
            raise bad("previous.spmodel_covariance: singular in the components the "
                      f"{sp.KIND_NAMES[kind]} binds, so it cannot be fused")
        fused = (p_x, p_cov)
    return Goal(kind, x, cov, float(length), float(standoff), float(speed_limit),
                float(timeout), fused, opening, float(width))
