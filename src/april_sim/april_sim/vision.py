"""The cell's fixed 2D vision, as a stand-in: noisy footprints of the objects (pure numpy).

For each object it reports where its footprint stands on the table and how it is turned,
without height or identity (recognition starts from it):

- ``x, y``: the world position of the footprint's centroid (the model's base face
  centroid, ``Model.footprint_origin``), with Gaussian noise;
- ``yaw``: the direction of the footprint's principal axis, the model frame's yaw with
  Gaussian noise, folded into (-pi/2, pi/2]: a camera from above cannot tell a direction
  from its opposite, so a model frame at ``yaw`` or ``yaw + pi`` gives the same footprint;
- ``length, width``: the footprint's extent along its principal axis and across it (the
  base's, ``Model.footprint_size``), with Gaussian noise of ``size_std``, and its
  ``area`` (``Model.footprint_area``) with the noise that gives it
  (``footprint_area_std``), and its ``middle``: where the middle of its length lies from
  its centroid along the axis (the ends' errors' mean, of standard deviation
  ``size_std / 2``). Models
  of one base outline (a box, a taller box, a ramp on the same base) give the same
  footprint.

Objects whose base outlines come closer than the vision's ``resolution`` are one blob
(``blobs``: a camera cannot see a gap narrower than that): one footprint for the blob,
of the union of their outlines (``merged_footprint``): its centroid, the principal axis
of its area, its extent along and across that axis and its area, with the same noise.
A lone object's footprint is its model's (the model frame's yaw, the base's size along
and across the model's x), which for a base that is not a rectangle along its model
axes (an L) is not the principal axis and extent ``union_shape`` would give its outline;
a merged blob has no model to take them from.
"""

from dataclasses import dataclass

import numpy as np
import shapely

from april_description.footprints import area_moments, footprint_area_std


@dataclass
class Footprint:
    """One footprint: blob id in the image, x and y (m, world), yaw (rad) and the (3, 3)
    covariance of (x, y, yaw) (m^2, m rad, rad^2)."""

    id: int
    x: float
    y: float
    yaw: float
    covariance: np.ndarray
    length: float = 0.0
    width: float = 0.0
    area: float = 0.0
    size_std: float = 0.0
    middle: float = 0.0


def fold_half_turn(angle: float) -> float:
    """An angle folded into (-pi/2, pi/2] (rad): the same axis, either direction."""
    folded = (angle + np.pi / 2) % np.pi - np.pi / 2
    return float(np.pi / 2 if folded == -np.pi / 2 else folded)


def footprint_of(blob: int, obj, library, vision, rng, middle_rng=None) -> Footprint:
    """The footprint the vision reports for one scene object.

    Parameters
    ----------
    blob : int
        Index of the blob in this image.
    obj : april_sim.scene.SceneObject
    library : april_description.models.ModelLibrary
    vision : april_sim.scene.Vision
        Noise levels.
    rng : numpy.random.Generator
    middle_rng : numpy.random.Generator, optional
        The middle's noise (default: a generator spawned from ``rng``, which leaves its
        draws as they were before the vision reported the middle).
    """
    model = library[obj.model]
    centre = obj.pose[:2, :2] @ model.footprint_origin + obj.pose[:2, 3]
    base = model.base_outline
    middle = obj.pose[:2, :2] @ ((base.max(axis=0) + base.min(axis=0)) / 2) + obj.pose[:2, 3]
    return _seen(blob, centre, obj.yaw, model.footprint_size, model.footprint_area,
                 middle - centre, vision, rng, middle_rng)


def _seen(blob: int, centre, yaw: float, size, area: float, middle, vision, rng,
          middle_rng=None) -> Footprint:
    """A footprint as the vision reports it: the true ``centre`` (2,), ``yaw``, ``size``
    (length, width), ``area`` and ``middle`` (2,: from the centre to the middle of the
    extents, world, m; reported along the axis of the yaw reported) with its noise,
    drawn from ``rng`` in that order (position and yaw, size, area), the middle's from
    ``middle_rng`` (default: a generator spawned from ``rng``, its draws left as they
    were)."""
    noise = rng.normal(0.0, 1.0, 3) * [vision.position_std, vision.position_std,
                                       vision.yaw_std]
    cov = np.diag([vision.position_std**2, vision.position_std**2, vision.yaw_std**2])
    size = np.asarray(size, dtype=float)
    seen = size + rng.normal(0.0, vision.size_std, 2)
    area = area + rng.normal(0.0, footprint_area_std(size, vision.size_std))
    axis = fold_half_turn(yaw + noise[2])
    along = float(np.asarray(middle) @ [np.cos(axis), np.sin(axis)])
    if middle_rng is None:
        middle_rng = rng.spawn(1)[0]
    along += middle_rng.normal(0.0, vision.size_std / 2)
    return Footprint(blob, float(centre[0] + noise[0]), float(centre[1] + noise[1]), axis,
                     cov, float(seen[0]), float(seen[1]), float(area),
                     float(vision.size_std), along)



def blobs(outlines, resolution: float) -> list:
    """The blobs a vision of ``resolution`` (m) sees: the indices of ``outlines`` (each
    shape (n, 2), world x, y in m) grouped where outlines come closer than
    ``resolution`` to each other, directly or through others; each group in index order,
    the groups in the order of their first index."""
    polygons = [shapely.Polygon(o) for o in outlines]
    parent = list(range(len(polygons)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(len(polygons)):
        for j in range(i + 1, len(polygons)):
            if shapely.distance(polygons[i], polygons[j]) < resolution:
                parent[root(j)] = root(i)
    groups: dict = {}
    for i in range(len(polygons)):
        groups.setdefault(root(i), []).append(i)
    return sorted(groups.values(), key=lambda group: group[0])


def union_shape(outlines) -> tuple:
    """The union of outlines (each (n, 2), m) as the vision sees it, without noise:
    ``(centre (2,), yaw, length, width, area, middle (2,))``: the union's centroid, the
    direction of the principal axis of its area folded into (-pi/2, pi/2] (rad), its
    extent along that axis and across it (m), its area (m^2), and where the middle of
    those extents lies from the centroid (world x, y, m). Outlines that do not touch count as one
    shape with the gap between them left out of the area, and so does a hole the union
    encloses."""
    union = shapely.union_all([shapely.Polygon(o) for o in outlines])
    parts = list(getattr(union, "geoms", [union]))
    # Each ring's moments, a hole's with the sign that takes it out: (weight, moments).
    rings = [(sign, area_moments(np.asarray(ring.coords)[:-1])) for p in parts
             for sign, ring in [(1.0, p.exterior)] + [(-1.0, r) for r in p.interiors]]
    area = sum(sign * m[0] for sign, m in rings)
    centre = sum(sign * m[0] * m[1] for sign, m in rings) / area
    second = sum(sign * (m[2] + m[0] * np.outer(m[1] - centre, m[1] - centre))
                 for sign, m in rings)
    values, vectors = np.linalg.eigh(second)
    axis = vectors[:, np.argmax(values)]
    yaw = fold_half_turn(float(np.arctan2(axis[1], axis[0])))
    points = np.concatenate([np.asarray(p.exterior.coords) for p in parts]) - centre
    u, v = np.array([np.cos(yaw), np.sin(yaw)]), np.array([-np.sin(yaw), np.cos(yaw)])
    along, across = points @ u, points @ v
    middle = (along.max() + along.min()) / 2 * u + (across.max() + across.min()) / 2 * v
    return (centre, yaw, float(np.ptp(along)), float(np.ptp(across)), float(area), middle)


def merged_footprint(blob: int, outlines, vision, rng, middle_rng=None) -> Footprint:
    """The footprint the vision reports for a blob of several objects' outlines (each
    (n, 2), world x, y in m): the union's shape (``union_shape``) with the noise of one
    object's footprint (the middle's from ``middle_rng``, as ``footprint_of``'s)."""
    centre, yaw, length, width, area, middle = union_shape(outlines)
    return _seen(blob, centre, yaw, (length, width), area, middle, vision, rng, middle_rng)


def footprints_of(objects, library, vision, rng) -> list:
    """The footprints the vision reports for the scene ``objects``: one per blob
    (``blobs`` at ``vision.resolution``), an object alone as ``footprint_of`` gives it,
    objects closer than the resolution merged (``merged_footprint``)."""
    outlines = [obj.footprint(library) for obj in objects]
    seen = []
    middles = rng.spawn(1)[0]          # the other draws as they were before the middles
    for blob, group in enumerate(blobs(outlines, vision.resolution)):
        if len(group) == 1:
            seen.append(footprint_of(blob, objects[group[0]], library, vision, rng, middles))
        else:
            seen.append(merged_footprint(blob, [outlines[i] for i in group], vision, rng,
                                         middles))
    return seen
