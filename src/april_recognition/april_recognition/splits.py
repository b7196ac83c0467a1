"""Two objects the fixed vision saw as one blob: the ways two models explain it (pure
numpy; no rclpy).

Objects closer than the vision's resolution are one footprint (april_sim.vision's
merged footprints): the union's centroid, principal axis, extents along and across it,
and area. Two objects side by side along that axis explain it when their extents along
it add up to its length (with a gap up to the resolution), the wider of them is as wide as
it, their areas add up to its area, and, when the vision measures it, the middle of the
blob's length lies where the pair's would from the pair's centroid (nearer the larger
object: which of the two stands at which end), each within three standard deviations of the
vision's size noise (``splits``). Each way (``Split``) is a pair of footprints, one per
object, where that pair would stand: each object's model frame along the axis or across
it, the first at the blob's lower end along the axis and the second at the other, placed
so that the pair's area centroid is the blob's; a narrower object's place across the
axis is unknown within the blob's width (its standard deviation then, of a uniform), and
an object's centroid is off the middle of its extents by its class's offset (an L's, a
T's), which its position's variance takes.

The footprint classes are the library's models' (base extents and area), so that one
split stands for every pair of models with those footprints: which models they are is
the recognition's of each footprint (april_recognition.scene).

Frames and units: world frame, m, rad.
"""

from dataclasses import dataclass

import numpy as np

from april_description.models import footprint_area_std
from april_recognition.sensed import Footprint

#: Standard deviations of the vision's size noise within which a split explains a blob.
SIGMAS = 3.0
#: How much two objects seen as one blob may be turned from each other (rad, standard
#: deviation): parts pushed together stand about square to each other.
RELATIVE_YAW_STD = np.radians(3.0)


@dataclass(frozen=True)
class Split:
    """One way two objects explain a blob: their ``footprints`` (two
    april_recognition.sensed.Footprint) and its ``fit``: the squared Mahalanobis distance
    of the blob's length, width and area from the pair's (lower is better)."""

    footprints: tuple
    fit: float


def footprint_classes(models) -> list:
    """The distinct footprints among ``models`` (april_description Model), as
    ``(size (2,), area, offset)``: the base's extents along the model frame's x and y
    (m), its area (m^2), to the tenth of a millimetre, and the largest distance (m)
    between its centroid and the middle of its extents among the class's models (an L's
    or a T's centroid is off the middle, and an L's mirror's the other way)."""
    out = []
    for m in models:
        size, area = np.round(m.footprint_size, 4), round(m.footprint_area, 8)
        base = m.vertices[list(m.base_face.vertices)][:, :2]
        middle = (base.max(axis=0) + base.min(axis=0)) / 2
        centroid = m.base_face.centroid[:2]
        offset = float(np.hypot(*(centroid - middle)))
        for k, (s, a, o) in enumerate(out):
            if np.array_equal(size, s) and area == a:
                out[k] = (s, a, max(o, offset))
                break
        else:
            out.append((size, area, offset))
    return out


def splits(blob: Footprint, classes, resolution: float) -> list:
    """The ways two objects of the footprint ``classes`` (``footprint_classes``) side by
    side along the blob's principal axis explain the blob (module docstring), best fit
    first.

    Parameters
    ----------
    blob : april_recognition.sensed.Footprint
        With its size and area measured (none is returned without).
    classes : sequence of (numpy.ndarray (2,), float)
    resolution : float
        The vision's (m): the largest gap between two objects it sees as one.

    Returns
    -------
    list of Split
    """
    if blob.size is None or not blob.size_std > 0.0:
        return []
    length, width = (float(v) for v in blob.size)
    std = float(blob.size_std)
    u = np.array([np.cos(blob.yaw), np.sin(blob.yaw)])
    v = np.array([-u[1], u[0]])
    out = []
    for size_a, area_a, offset_a in classes:
        for size_b, area_b, offset_b in classes:
            for turn_a in (False, True):
                for turn_b in (False, True):
                    along = (size_a[int(turn_a)], size_b[int(turn_b)])
                    across = (size_a[1 - int(turn_a)], size_b[1 - int(turn_b)])
                    fit = _fit(length, width, blob.area, std, along, across,
                               (area_a, area_b), (size_a, size_b), resolution,
                               blob.middle, (offset_a, offset_b))
                    if fit is None:
                        continue
                    out.append(Split(_pair(blob, u, v, length, width, along, across,
                                           (area_a, area_b), (turn_a, turn_b),
                                           (size_a, size_b), (offset_a, offset_b), std,
                                           resolution), fit))
    out.sort(key=lambda s: s.fit)
    return _distinct(out)


def _fit(length, width, area, std, along, across, areas, sizes, resolution, middle=None,
         offsets=(0.0, 0.0)):
    """The squared Mahalanobis distance of the blob's measures from the pair's, or None
    when one is past SIGMAS standard deviations (the gap between the two anywhere from
    0 to ``resolution``). With the blob's ``middle`` (m, from its centroid along its
    axis): the pair's, the first object at the lower end (``pair_middle``)."""
    gap = float(np.clip(length - sum(along), 0.0, resolution))
    d_length = (length - sum(along) - gap) / std
    d_width = (width - max(across)) / std
    area_std = float(np.hypot(*(footprint_area_std(s, std) for s in sizes)))
    d_area = 0.0 if not area > 0.0 else (area - sum(areas)) / area_std
    d = [d_length, d_width, d_area]
    if middle is not None:
        expected, var = pair_middle(along, areas, gap, std, resolution, offsets)
        d.append((middle - expected) / np.sqrt(var))
    d = np.array(d)
    if np.any(np.abs(d) > SIGMAS):
        return None
    return float(d @ d)


def pair_middle(along, areas, gap: float, std: float, resolution: float,
                offsets=(0.0, 0.0)) -> tuple:
    """Where the middle of a pair's length lies from the pair's area centroid, along the
    axis from the first object to the second (m), and its variance (m^2): the vision's
    measure of it (``std / 2``: the mean of the two ends' errors), the gap's (uniform
    over ``resolution``) and the objects' centroids off the middle of their extents
    (``offsets``, m, either way, each weighed by its object's share of the area).

    Parameters
    ----------
    along : tuple of float
        The two objects' extents along the axis (m), the first at the lower end.
    areas : tuple of float
        Their areas (m^2).
    gap : float
        Between them (m).
    """
    places = (along[0] / 2, along[0] + gap + along[1] / 2)
    total = sum(areas)
    centroid = (areas[0] * places[0] + areas[1] * places[1]) / total
    expected = (along[0] + gap + along[1]) / 2 - centroid
    var = ((std / 2) ** 2 + (0.5 - areas[1] / total) ** 2 * resolution ** 2 / 12
           + sum((a * o / total) ** 2 for a, o in zip(areas, offsets, strict=True)))
    return float(expected), float(var)


def _pair(blob, u, v, length, width, along, across, areas, turns, sizes, offsets, std,
          resolution):
    """The two footprints of one split (module docstring): each of its class's ``size``
    (the model frame's x and y extents), its model's x along the axis, or across it
    where ``turns``; its centroid where the middle of its extents is, the class's
    ``offsets`` from it (m, either way) in its position's variance."""
    gap = float(np.clip(length - sum(along), 0.0, resolution))
    # Along the axis from the blob's lower end: the first's centre, the second's.
    places = (along[0] / 2, along[0] + gap + along[1] / 2)
    centroid = (areas[0] * places[0] + areas[1] * places[1]) / (areas[0] + areas[1])
    cov = np.asarray(blob.cov)
    position_var = max(cov[0, 0], cov[1, 1])
    r = np.column_stack([u, v])
    out = []
    for place, side, turn, area, size, offset in zip(places, across, turns, areas, sizes,
                                                     offsets, strict=True):
        centre = np.array([blob.x, blob.y]) + (place - centroid) * u
        # Along the axis: the blob's position, its gap and its length's noise; across:
        # the blob's position and, a narrower one, its place within the blob's width.
        along_var = position_var + (resolution / 2) ** 2 + std ** 2 + offset ** 2
        across_var = position_var + max(width - side, 0.0) ** 2 / 12.0 + offset ** 2
        part_cov = np.zeros((3, 3))
        part_cov[:2, :2] = r @ np.diag([along_var, across_var]) @ r.T
        part_cov[2, 2] = cov[2, 2] + RELATIVE_YAW_STD ** 2
        yaw = (blob.yaw + (np.pi / 2 if turn else 0.0) + np.pi / 2) % np.pi - np.pi / 2
        out.append(Footprint(float(centre[0]), float(centre[1]), float(yaw), part_cov,
                             np.array(size, dtype=float), std, float(area)))
    return tuple(out)


def _distinct(ordered: list) -> list:
    """The splits with no earlier one of the same two footprints (in either order)."""
    out = []
    for s in ordered:
        if not any(_same(s.footprints, t.footprints) or _same(s.footprints,
                                                              t.footprints[::-1])
                   for t in out):
            out.append(s)
    return out


def _same(a, b) -> bool:
    return all(np.hypot(p.x - q.x, p.y - q.y) < 1e-6 and abs(p.yaw - q.yaw) < 1e-6
               and np.allclose(p.size, q.size) for p, q in zip(a, b, strict=True))
