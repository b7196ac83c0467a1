"""The volumes of the objects on the table, as the clearance of a sensing goal's motions
keeps the gripper from them (pure numpy and shapely; no rclpy).

A neighbour's volume (``Solid``) is the convex hull of its hypothesis's vertices in height
bands (``Solid.tiers``: each band's part of it seen from above within the outline of what
stands above the band's bottom, grown by three standard deviations of its position and of
its angles times its radius); an object the vision alone sees is the prism of its
footprint (``footprint_solid``). ``slab_outline`` cuts convex hulls to a height band
exactly: april_recognition.clearance cuts the gripper's sweeps with it too.

Frames and units: world frame (REP 103: z up), m.
"""

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import shapely

import april_spmodel as sp

#: A neighbour hypothesis's outline is grown by this many of its position standard
#: deviations (along world x and y) and of its angles' (times its radius), at most
#: MAX_GROWTH (m).
SIGMAS = 3.0
MAX_GROWTH = 0.03


#: A neighbour's hypothesis is compatible with a goal's own when their outlines (not
#: grown) overlap by at most this share of the smaller one's area: two objects cannot
#: stand in one place, so a goal is planned against the neighbours that may stand beside
#: the object it is for (both ends of a blob are any of several ways, some overlapping).
OVERLAP = 0.2


#: A neighbour's sloping faces (a ramp's, a wedge's, a chamfer) are followed in height
#: bands at most this thick (m): what of it stands above each band's bottom, seen from
#: above, is kept from the gripper's motions in that band.
BAND = 0.01


@dataclass(frozen=True)
class Tier:
    """The part of a neighbour between world heights ``low`` and ``high`` (m) lies, seen
    from above, within ``outline`` (grown by its uncertainty) and ``core`` (not)."""

    low: float
    high: float
    outline: object
    core: object


@dataclass(frozen=True)
class Solid:
    """A neighbour's volume: ``outline`` (a shapely polygon, world x, y) from the table up
    to ``top`` (world z, m), ``core`` the outline before it was grown by its uncertainty;
    within it, what stands in each height band (``tiers``), from its ``vertices`` (world,
    (n, 3), m) when given, their outlines grown by ``growth`` (m)."""

    outline: object
    top: float
    core: object = None
    vertices: np.ndarray | None = field(default=None, repr=False, compare=False)
    growth: float = 0.0

    @cached_property
    def tiers(self) -> tuple:
        """The Tiers: without vertices, the whole prism as one, from the table to the top;
        with, the convex hull of the vertices in height bands (at each vertex's height,
        and BAND apart between, where it slopes), each band the hull's part above its
        bottom seen from above, grown by ``growth``."""
        core = self.outline if self.core is None else self.core
        if self.vertices is None:
            return (Tier(-np.inf, self.top, self.outline, core),)
        world = self.vertices
        heights = np.unique(np.round(world[:, 2], 4))
        levels = [heights[0]]
        for lo, hi in zip(heights[:-1], heights[1:], strict=True):
            steps = int(np.ceil((hi - lo) / BAND - 1e-9))
            levels += list(np.linspace(lo, hi, steps + 1)[1:])
        bands = []                          # (low, high, what stands above low)
        for lo, hi in zip(levels[:-1], levels[1:], strict=True):
            above = slab_outline(world[None], lo, np.inf)[0]
            if bands and above.symmetric_difference(bands[-1][2]).area < 1e-10:
                bands[-1][1] = hi                            # no slope here: one band
            else:
                bands.append([lo, hi, above])
        return tuple(Tier(-np.inf if k == 0 else float(lo), float(hi),
                          _grown(above, self.growth), above)
                     for k, (lo, hi, above) in enumerate(bands))

    def compatible(self, other: "Solid") -> bool:
        """Whether the two may stand together: their cores overlap by at most OVERLAP of
        the smaller's area."""
        a, b = self.core or self.outline, other.core or other.outline
        least = min(a.area, b.area)
        return not least > 0.0 or a.intersection(b).area <= OVERLAP * least

    @classmethod
    def of(cls, model, hyp) -> "Solid":
        """The volume containing hypothesis ``hyp``'s object (its april_description Model
        ``model``): the convex hull of its vertices, in height bands (``tiers``), grown by
        SIGMAS of its position standard deviations and of its angles' times its farthest
        vertex from the model frame's origin (at most MAX_GROWTH)."""
        t = sp.location_to_matrix(hyp.x)
        world = model.vertices @ t[:3, :3].T + t[:3, 3]
        # The position's covariance in world (Cov(e) is in the model frame).
        cov = np.asarray(hyp.cov)
        position = t[:3, :3] @ cov[:3, :3] @ t[:3, :3].T
        turn = float(np.sqrt(max(np.diag(cov)[3:].max(), 0.0)))
        radius = float(np.linalg.norm(model.vertices[:, :2], axis=1).max())
        growth = min(SIGMAS * (float(np.sqrt(max(position[0, 0], position[1, 1], 0.0)))
                               + turn * radius), MAX_GROWTH)
        hull = shapely.convex_hull(shapely.multipoints(world[:, :2]))
        return cls(_grown(hull, growth), float(world[:, 2].max()),
                   hull, world, growth)


def _grown(polygon, growth: float):
    """``polygon`` grown by ``growth`` (m) all round (itself for none)."""
    return polygon.buffer(growth) if growth > 0 else polygon


def footprint_solid(footprint, top: float, size: float = 0.2) -> Solid:
    """The prism of a footprint (april_recognition.sensed.Footprint) up to ``top``
    (world z, m): its rectangle (``size`` (m) square when it has none), grown by SIGMAS
    of its position standard deviations (at most MAX_GROWTH): the volume of an object
    nothing is known of but where the vision sees it."""
    length, width = (size, size) if footprint.size is None else footprint.size
    c, s = np.cos(footprint.yaw), np.sin(footprint.yaw)
    corners = np.array([[a * length / 2, b * width / 2] for a, b in
                        ((-1, -1), (1, -1), (1, 1), (-1, 1))]) @ np.array([[c, s], [-s, c]])
    cov = np.asarray(footprint.cov)
    growth = min(SIGMAS * float(np.sqrt(max(cov[0, 0], cov[1, 1], 0.0))), MAX_GROWTH)
    rectangle = shapely.Polygon(corners + [footprint.x, footprint.y])
    return Solid(_grown(rectangle, growth), float(top), rectangle)


def slab_outline(points: np.ndarray, low: float, high: float,
                  edges: np.ndarray | None = None) -> np.ndarray:
    """Each hull of ``points`` (m, K, 3) between world heights ``low`` and ``high``, seen
    from above: shapely polygons (m,), None where none of it is between. Its vertices are
    among the points between and where an edge of the hull (``edges`` (S, 2), indices of
    the points; None: every segment between two of them) crosses ``low`` or ``high``
    (exact: the slab of a convex hull is the hull of those)."""
    z = points[:, :, 2]
    _I, _J = (np.triu_indices(points.shape[1], 1) if edges is None
              else (edges[:, 0], edges[:, 1]))
    zi, zj = z[:, _I], z[:, _J]
    xy, keep = [points[:, :, :2]], [(z >= low) & (z <= high)]
    for level in (low, high):
        if not np.isfinite(level):
            continue
        crossing = (zi <= level) != (zj <= level)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(crossing, (level - zi) / (zj - zi), 0.0)
        xy.append(points[:, _I, :2] + t[..., None] * (points[:, _J, :2] - points[:, _I, :2]))
        keep.append(crossing)
    xy, keep = np.concatenate(xy, axis=1), np.concatenate(keep, axis=1)
    rows, cols = np.nonzero(keep)
    out = np.full(len(points), None, dtype=object)
    if not len(rows):
        return out
    present, dense = np.unique(rows, return_inverse=True)    # indices without gaps
    out[present] = shapely.convex_hull(shapely.multipoints(xy[rows, cols], indices=dense))
    return out
