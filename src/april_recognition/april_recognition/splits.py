"""Two objects the fixed vision saw as one blob: the ways two models explain it (pure
numpy; no rclpy).

Objects closer than the vision's resolution are one footprint (april_sim.vision's
merged footprints): the union's centroid, principal axis, extents along and across it,
area, and where the middle of its length lies from its centroid. Two objects pushed
together stand square to each other, side by side along one of the first's sides and
anywhere along it: a way (``Split``) is such an arrangement of two base outlines of the
library (``footprint_classes``: the models' bases, one class per outline), the second
at a quarter turn k of the first (k = 0..3), beside one of the first's four sides with
the gap half the resolution, slid along that side (``SLIDE_STEP`` apart, then to the
millimetre about the best). The union of the two outlines gives the arrangement's
centroid, principal axis, extents, area and middle (their second moments of area add:
the outlines do not overlap); turned so that its axis lies along the blob's (either way
round), with its centroid on the blob's, its fit is the squared Mahalanobis distance of
the blob's length, width, area and middle from the arrangement's, in the vision's size
noise (the gap's uniform spread over the resolution in the length and the middle). An
arrangement explains the blob when each of those lies within SIGMAS standard deviations
(``splits``: the best of each arrangement, best fit first, one of each pair of
footprints). Pairs placed off each other's middle (an L beside a box's end) turn the
blob's principal axis from theirs; the arrangement says how much.

Each way's two footprints are where the arrangement puts the two bases' centroids, at
their model frames' yaws (modulo a half turn, as the vision's), with the blob's position
variance and the size noise's, and the blob's yaw variance and RELATIVE_YAW_STD's; the
first of the two is the one lower along the blob's axis. A class stands for every model
of its outline (a box, a tall box and a ramp on one base): which models they are is the
recognition's of each footprint (april_recognition.scene).

Frames and units: world frame, m, rad.
"""

from dataclasses import dataclass

import numpy as np

from april_description.footprints import area_moments, footprint_area_std
from april_recognition.sensed import Footprint

#: Standard deviations of the vision's size noise within which a split explains a blob.
SIGMAS = 3.0
#: How much two objects seen as one blob may be turned from each other (rad, standard
#: deviation): parts pushed together stand about square to each other.
RELATIVE_YAW_STD = np.radians(3.0)
#: The first grid of an arrangement's slide along its side (m); the best is then refined
#: to the millimetre about it.
SLIDE_STEP = 0.005


@dataclass(frozen=True)
class Split:
    """One way two objects explain a blob: their ``footprints`` (two
    april_recognition.sensed.Footprint) and its ``fit``: the squared Mahalanobis distance
    of the blob's length, width, area and middle from the pair's (lower is better)."""

    footprints: tuple
    fit: float


@dataclass(frozen=True)
class Outline:
    """One base outline of the library's models (model frame, m): its ``vertices`` (n, 2)
    in order round it, ``size`` (2,) its extents along x and y, ``area`` (m^2),
    ``centroid`` (2,) and ``second`` (2, 2) its second moments of area about the
    centroid (m^4)."""

    vertices: np.ndarray
    size: np.ndarray
    area: float
    centroid: np.ndarray
    second: np.ndarray


def footprint_classes(models) -> list:
    """The distinct base outlines among ``models`` (april_description Model), as
    ``Outline``: models whose bases have the same vertices (to the tenth of a
    millimetre) share one."""
    out, seen = [], []
    for m in models:
        base = m.base_outline
        key = np.round(base, 4)
        if any(k.shape == key.shape and np.array_equal(k, key) for k in seen):
            continue
        seen.append(key)
        area, centroid, second = area_moments(base)
        out.append(Outline(base, base.max(axis=0) - base.min(axis=0), float(area), centroid,
                           second))
    return out


def splits(blob: Footprint, classes, resolution: float) -> list:
    """The ways two objects of the base outlines ``classes`` (``footprint_classes``)
    pushed together explain the blob (module docstring), best fit first.

    Parameters
    ----------
    blob : april_recognition.sensed.Footprint
        With its size and area measured (none is returned without); its middle weighs
        when measured.
    classes : sequence of Outline
    resolution : float
        The vision's (m): the largest gap between two objects it sees as one.

    Returns
    -------
    list of Split
    """
    if blob.size is None or not blob.size_std > 0.0:
        return []
    found = []
    for a in classes:
        for b in classes:
            for turn in range(4):
                for side in range(4):
                    found += _arrangements(blob, a, b, turn, side, resolution)
    found.sort(key=lambda s: s.fit)
    return _distinct(found)


def _rotation(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def _arrangements(blob, a: Outline, b: Outline, turn: int, side: int,
                  resolution: float) -> list:
    """The best Split of ``b`` turned ``turn`` quarter turns and pushed against ``a``'s
    side ``side`` (0: +x, 1: +y, 2: -x, 3: -y of ``a``'s model frame) until the gap
    between them is half the resolution (``_contact``: an L's notch lets it in further),
    slid along that side, as a list: empty where no slide explains the blob. (A mirror
    image of it, with the same moments, comes from another side or the two the other
    way round: keeping the best slide on each half of a side as well found the same
    places, `test_a_block_slid_either_way_along_a_boxs_end_is_placed_at_its_yaw`.)"""
    r = _rotation(turn * np.pi / 2)
    vb = b.vertices @ r.T
    normal = _rotation(side * np.pi / 2) @ [1.0, 0.0]
    along = np.array([-normal[1], normal[0]])
    lo = (a.vertices @ along).min() - (vb @ along).max()
    hi = (a.vertices @ along).max() - (vb @ along).min()
    slides = np.arange(lo + SLIDE_STEP / 2, hi, SLIDE_STEP)
    if not len(slides):
        return []
    gap = resolution / 2
    fits = _fits(blob, a, b, r, vb, normal, along, slides, gap, resolution)[0].min(axis=1)
    if not np.isfinite(fits).any():
        return []
    best = slides[int(np.argmin(fits))]
    fine = np.clip(best + np.arange(-SLIDE_STEP, SLIDE_STEP + 1e-9, 0.001), lo, hi)
    fitted, pushes = _fits(blob, a, b, r, vb, normal, along, fine, gap, resolution)
    k, way = np.unravel_index(int(np.argmin(fitted)), fitted.shape)
    if not np.isfinite(fitted[k, way]):
        return []
    return [Split(_placed(blob, a, b, turn, r, normal * pushes[k] + along * fine[k], int(way),
                          resolution), float(fitted[k, way]))]


def _contact(a: Outline, vb, normal, along, slides) -> np.ndarray:
    """How far (m) along ``normal`` from ``a``'s frame origin ``b`` (its vertices ``vb``,
    turned) slid by each of ``slides`` (S,) along ``along`` first touches ``a``, coming
    in from far along ``normal``: (S,), NaN where it passes beside ``a`` without touching.
    The largest push at which a vertex of either lies on an edge of the other (the two
    outlines in coordinates along the side and along its normal)."""
    def frame(points):
        return np.stack([points @ along, points @ normal], axis=-1)

    pa, pb = frame(a.vertices), frame(vb)
    out = np.full(len(slides), -np.inf)
    # b's vertices against a's edges, and a's against b's (b slid, not pushed).
    for verts, ring, sign in ((pb, pa, 1.0), (pa, pb, -1.0)):
        e0, e1 = ring, np.roll(ring, -1, axis=0)
        span = e1[:, 0] - e0[:, 0]
        slide = sign * slides[:, None, None]          # the vertices' shift along the side
        x = verts[None, :, None, 0] + slide - e0[None, None, :, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = x / span[None, None, :]
        hit = (lam >= 0.0) & (lam <= 1.0) & (np.abs(span) > 1e-12)[None, None, :]
        edge_n = e0[None, None, :, 1] + lam * (e1 - e0)[None, None, :, 1]
        t = sign * (edge_n - verts[None, :, None, 1])
        out = np.maximum(out, np.where(hit, t, -np.inf).max(axis=(1, 2)))
    return np.where(np.isfinite(out), out, np.nan)


def _union(a: Outline, b: Outline, r, vb, offsets) -> tuple:
    """The union of ``a`` and ``b`` turned by ``r`` (its vertices ``vb``) and moved by each
    of ``offsets`` (S, 2), in ``a``'s frame: ``(centroid (S, 2), axis angle (S,), length,
    width, middle along the axis (S,))``."""
    total = a.area + b.area
    cb = offsets + r @ b.centroid
    centroid = (a.area * a.centroid + b.area * cb) / total
    second_b = r @ b.second @ r.T
    da, db = a.centroid - centroid, cb - centroid
    second = (a.second + second_b + a.area * np.einsum("si,sj->sij", da, da)
              + b.area * np.einsum("si,sj->sij", db, db))
    axis = 0.5 * np.arctan2(2 * second[:, 0, 1], second[:, 0, 0] - second[:, 1, 1])
    u = np.stack([np.cos(axis), np.sin(axis)], axis=1)
    v = np.stack([-u[:, 1], u[:, 0]], axis=1)
    points = np.concatenate([np.broadcast_to(a.vertices, (len(offsets), *a.vertices.shape)),
                             vb[None] + offsets[:, None]], axis=1) - centroid[:, None]
    on_u, on_v = np.einsum("spi,si->sp", points, u), np.einsum("spi,si->sp", points, v)
    length, width = np.ptp(on_u, axis=1), np.ptp(on_v, axis=1)
    middle = (on_u.max(axis=1) + on_u.min(axis=1)) / 2
    return centroid, axis, length, width, middle


def _fits(blob, a, b, r, vb, normal, along, slides, gap, resolution) -> tuple:
    """The fit (S, 2) of each slide, ``b`` pushed to ``gap`` from ``a`` (``_contact``), its
    axis along the blob's (0) or against it (1): inf past SIGMAS in any measure, and where
    ``b`` does not touch ``a`` there; and each slide's push (S,) (m, along ``normal``)."""
    push = _contact(a, vb, normal, along, slides) + gap
    offsets = normal * np.nan_to_num(push)[:, None] + along[None] * slides[:, None]
    _, axis, length, width, middle = _union(a, b, r, vb, offsets)
    std = float(blob.size_std)
    # The gap's spread (uniform over the resolution) along the push, in the blob's axes.
    gap_var = resolution ** 2 / 12
    on_axis = np.abs(np.cos(axis) * normal[0] + np.sin(axis) * normal[1])
    sizes = (a.size, b.size)
    area_std = float(np.hypot(*(footprint_area_std(s, std) for s in sizes)))
    d = [(blob.size[0] - length) / np.sqrt(std ** 2 + gap_var * on_axis ** 2),
         (blob.size[1] - width) / np.sqrt(std ** 2 + gap_var * (1.0 - on_axis ** 2))]
    d_area = 0.0 if not blob.area > 0.0 else (blob.area - a.area - b.area) / area_std
    d = np.stack([*d, np.full(len(slides), d_area)], axis=1)
    out = np.empty((len(slides), 2))
    for way, sign in enumerate((1.0, -1.0)):
        dd = d
        if blob.middle is not None:
            d_middle = (blob.middle - sign * middle) / np.sqrt(
                (std / 2) ** 2 + gap_var * on_axis ** 2 / 4)
            dd = np.column_stack([d, d_middle])
        fit = np.sum(dd ** 2, axis=1)
        out[:, way] = np.where(np.all(np.abs(dd) <= SIGMAS, axis=1) & np.isfinite(push),
                               fit, np.inf)
    return out, push


def _placed(blob, a, b, turn, r, offset, way: int, resolution) -> tuple:
    """The two footprints of an arrangement (module docstring): ``b`` at ``offset`` (2,)
    turned by ``r`` beside ``a``; the union's axis along the blob's (``way`` 0) or against
    it (1)."""
    centroid, axis, *_ = _union(a, b, r, b.vertices @ r.T, offset[None])
    theta = blob.yaw - axis[0] + (np.pi if way else 0.0)     # a's model frame yaw, world
    to_world = _rotation(theta)
    std = float(blob.size_std)
    cov = np.asarray(blob.cov)
    position_var = max(cov[0, 0], cov[1, 1]) + std ** 2 + (resolution / 2) ** 2
    part_cov = np.diag([position_var, position_var, cov[2, 2] + RELATIVE_YAW_STD ** 2])
    u = np.array([np.cos(blob.yaw), np.sin(blob.yaw)])
    parts = []
    for outline, centre, yaw in ((a, a.centroid, theta),
                                 (b, offset + r @ b.centroid, theta + turn * np.pi / 2)):
        xy = np.array([blob.x, blob.y]) + to_world @ (centre - centroid[0])
        folded = (yaw + np.pi / 2) % np.pi - np.pi / 2
        parts.append(Footprint(float(xy[0]), float(xy[1]), float(folded), part_cov,
                               np.array(outline.size, dtype=float), std, outline.area))
    parts.sort(key=lambda f: float(np.array([f.x, f.y]) @ u))
    return tuple(parts)


def _distinct(ordered: list) -> list:
    """The splits with no earlier one of the same two footprints (in either order): the
    same outline's size and area, within 3 mm and 3 degrees."""
    out = []
    for s in ordered:
        if not any(_same(s.footprints, t.footprints) or _same(s.footprints,
                                                              t.footprints[::-1])
                   for t in out):
            out.append(s)
    return out


def _same(a, b) -> bool:
    return all(np.hypot(p.x - q.x, p.y - q.y) < 0.003
               and abs((p.yaw - q.yaw + np.pi / 2) % np.pi - np.pi / 2) < np.radians(3.0)
               and np.allclose(p.size, q.size) and abs(p.area - q.area) < 1e-9
               for p, q in zip(a, b, strict=True))
