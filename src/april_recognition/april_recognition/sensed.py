"""What recognition takes in: sensed features and the fixed vision's footprint (pure numpy).

Features are SPmodel frames in the world (m, rad; april_spmodel) with the covariance of
their differential location in their own frame, as april_interfaces/msg/Feature carries
them. Everything is checked once, here: a NaN, a covariance that is not symmetric
positive semi-definite, an unknown kind, a negative length are refused with a message
that names the feature (its id or its index) and what is wrong.
"""

from dataclasses import dataclass, field

import numpy as np

import april_spmodel as sp

KIND_BY_NAME = {name: kind for kind, name in sp.KIND_NAMES.items()}


class InputError(ValueError):
    """Bad input to recognition; the message names the feature or field."""


@dataclass(frozen=True)
class SensedFeature:
    """One sensed feature in the world frame.

    Attributes
    ----------
    kind : int
        april_spmodel.PLANE, EDGE or VERTEX.
    x : numpy.ndarray, shape (6,)
        Its frame in world (m, rad): a plane's z the outward normal, an edge's x along it.
    cov : numpy.ndarray, shape (6, 6)
        Cov(e) in its own frame; only the components its kind binds are used.
    length : float
        An edge's sensed length (m): a lower bound of the edge's; 0 when not known.
    support_points : numpy.ndarray, shape (n, 3)
        The sensed points it came from, world (m); may be empty.
    id : str
        How messages name it: the Feature message's id, or ``#<index>``.
    """

    kind: int
    x: np.ndarray = field(repr=False)
    cov: np.ndarray = field(repr=False)
    length: float = 0.0
    support_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)), repr=False)
    id: str = ""


def sensed_feature(kind, x, cov, length=0.0, support_points=(), name: str = "") -> SensedFeature:
    """A checked SensedFeature.

    Parameters
    ----------
    kind : int or str
        april_spmodel.PLANE, EDGE or VERTEX, or ``"plane"``, ``"edge"``, ``"vertex"``.
    x : array_like, shape (6,)
    cov : array_like, shape (6, 6) or (36,)
    length : float, optional
    support_points : array_like, shape (n, 3), optional
    name : str
        How to name the feature in messages (``"feature 3"``).

    Raises
    ------
    InputError
        Naming ``name`` and the problem.
    """
    def fail(problem):
        raise InputError(f"{name}: {problem}")

    if isinstance(kind, str):
        if kind not in KIND_BY_NAME:
            fail(f"unknown kind {kind!r} (known: plane, edge, vertex)")
        kind = KIND_BY_NAME[kind]
    if isinstance(kind, bool) or kind not in sp.KIND_NAMES:
        fail(f"unknown kind {kind!r} (VERTEX=0, EDGE=1, PLANE=2)")
    try:
        x = sp.check_location(x, "location")
        c = np.asarray(cov, dtype=float)
        c = sp.check_covariance(c.reshape(6, 6) if c.size == 36 else c, "covariance")
        points = np.asarray(support_points, dtype=float)
        if points.size % 3:
            raise ValueError(f"support_points must be points of 3 coordinates, got "
                             f"{points.size} numbers")
        points = sp.check_array(points.reshape(-1, 3), (points.size // 3, 3),
                                "support_points")
    except ValueError as error:
        fail(str(error))
    b = sp.binding_matrix(kind)
    if np.linalg.eigvalsh(b @ c @ b.T).min() <= 0.0:
        fail(f"covariance is singular in the components a {sp.KIND_NAMES[kind]} binds: an "
             "exact feature cannot be gated")
    length = float(length)
    if not np.isfinite(length) or length < 0:
        fail(f"length must be a finite number >= 0 m, got {length}")
    if kind != sp.EDGE and length:
        fail(f"a {sp.KIND_NAMES[kind]} has no length")
    return SensedFeature(kind, x, c, length, points, name)


@dataclass(frozen=True)
class Footprint:
    """The fixed vision's footprint of an object (world frame).

    ``x, y`` (m): the footprint's centroid (the model's base face centroid); ``yaw``
    (rad): the model frame's yaw, modulo pi; ``cov`` (3, 3): of (x, y, yaw). ``size``
    (2,), when the vision measures it: the footprint's length along its principal axis
    and width across it (m; the base's extents along the model's x and y), each with the
    standard deviation ``size_std`` (m), and ``area`` its area (m^2; 0 when not measured);
    ``middle`` (m), with the size or None: where the middle of its length lies from its
    centroid, along the axis in the direction of ``yaw`` (of standard deviation
    ``size_std / 2``). The splits of a blob weigh it (april_recognition.splits); a lone
    object's recognition does not.
    """

    x: float
    y: float
    yaw: float
    cov: np.ndarray = field(repr=False)
    size: np.ndarray | None = field(default=None, repr=False)
    size_std: float = 0.0
    area: float = 0.0
    middle: float | None = None


def footprint(x, y, yaw, cov, name: str = "prior", size=None, size_std=0.0,
              area=0.0, middle=None) -> Footprint:
    """A checked Footprint; InputError naming ``name`` and the field for a NaN or an
    infinity, a bad covariance, a size that is not two positive lengths (``length`` and
    ``width``), a ``size_std`` below 0, an area below 0. ``size`` None or a ``size_std``
    of 0 leaves the size (and the middle) unknown; ``middle`` None, the middle."""
    for field_name, value in (("x", x), ("y", y), ("yaw", yaw), ("size_std", size_std),
                              ("area", area), ("middle", 0.0 if middle is None else middle)):
        if not np.isfinite(float(value)):
            raise InputError(f"{name}: {field_name} is not finite: {float(value)}")
    try:
        c = np.asarray(cov, dtype=float)
        c = sp.check_covariance(c.reshape(3, 3) if c.size == 9 else c, "covariance", 3)
    except ValueError as error:
        raise InputError(f"{name}: {error}") from None
    if np.linalg.eigvalsh(c).min() <= 0.0:
        raise InputError(f"{name}: covariance must be positive definite")
    if size_std < 0.0:
        raise InputError(f"{name}: size_std must be >= 0 m (0: the size not measured), got "
                         f"{size_std}")
    if size is None or size_std == 0.0:
        return Footprint(float(x), float(y), float(yaw), c)
    size = np.asarray(size, dtype=float)
    if size.shape != (2,) or not np.all(np.isfinite(size)) or np.any(size <= 0.0):
        raise InputError(f"{name}: length and width must be positive (m), got "
                         f"{np.ravel(size).tolist()}")
    if area < 0.0:
        raise InputError(f"{name}: area must be >= 0 m^2 (0: not measured), got {area}")
    return Footprint(float(x), float(y), float(yaw), c, size, float(size_std), float(area),
                     None if middle is None else float(middle))


@dataclass(frozen=True)
class Support:
    """The horizontal surface objects rest on: world z of its top (m) and the standard
    deviations of the model frame's height (m) and tilt (rad) on it."""

    height: float
    height_std: float = 0.001
    tilt_std: float = 0.005


def from_sensing(kind, x, cov, points=(), name: str = "") -> SensedFeature:
    """A checked SensedFeature of what the sensing server gives (its Feature: kind, frame,
    Cov(e), the sensed points, world, m): a plane's points are its support points; an
    edge's length is the distance between its first and last points (the sensed part of
    it, a lower bound of the edge's length)."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    length = 0.0
    if kind == sp.EDGE and len(points) >= 2:
        length = float(np.linalg.norm(points[-1] - points[0]))
    return sensed_feature(kind, x, cov, length, points if kind == sp.PLANE else (), name)
