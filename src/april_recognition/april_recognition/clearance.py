"""Whether a sensing goal's motions keep the gripper clear of the neighbouring objects
(pure numpy and shapely; no rclpy).

A sensing goal (april_sensing.strategies) transfers above its feature at a safe height,
comes down to where its guarded approach starts, approaches along the face's normal to
the standoff, turns the frontal pair a quarter turn there (a plane) or follows the face
to the edge's crossings (an edge), and its beams look down to the face and past it. On a
scene of several objects every one of those motions must keep the gripper, with a
clearance, out of every neighbour's volume, and the beams off it (a beam on a neighbour
senses the neighbour). ``blocked`` says which goals do not: each motion's swept volume
is the convex hull of each section of the gripper's envelope at its two ends (exact for a
convex section moved along a straight line without turning), and a neighbour's volume
the convex hull of its hypothesis's vertices in height bands (april_recognition.solids:
``Solid.tiers``, each band's part of it seen from above within the outline of what
stands above the band's bottom, grown by three standard deviations of its position and
of its angles times its radius), each sweep cut to each band exactly
(``solids.slab_outline``): a neighbour's solid is
within it. The beams' volume (the octagonal prism round the circle they sweep, from the
standoff down to the face and ``reach`` past it) is kept off the outlines themselves,
not grown: a beam that lands on a neighbour only where its uncertainty puts it senses a
feature that goes to the neighbour (april_recognition.scene). A goal clear of every
plausible hypothesis of every neighbour is clear of the neighbour, whichever is true.

The envelope (``Envelope``) is the gripper in two sections about the tool's z axis, its
fingers from the tips to the palm and its palm back to the flange, each the octagonal
prism round the circle the section sweeps whatever the tool's turn about its z (the
sensing server chooses the turn by the joints' reach, and turns it a quarter), grown by
the clearance all round. The fingers' section is at each goal's own opening (the
target's, or the one the sensing server chooses for its span: the fingers go there
before the goal moves the arm), so that a goal with the fingers closed passes nearer a
neighbour; the fingers' change of opening where the tool stands (the last goal's
standoff point) is checked as well, with the tool's z down. The across move of a
transfer is checked with the envelope at the goal's approach axis at both ends (the
tool turns on the way, from the previous goal's axis: both point down at the upper
faces all goals are on, april_recognition.sensable's STEEPEST_NORMAL_Z).

Frames and units: world frame (REP 103: z up), m.
"""

from dataclasses import dataclass

import numpy as np
import shapely

import april_spmodel as sp
from april_recognition.solids import slab_outline
from april_recognition.straddle import beam_spots
from april_sensing.planning import PARAMETERS as SENSING_PARAMETERS

#: Default clearance kept between the gripper and a neighbour's volume (m).
CLEARANCE = 0.01

#: The envelope's sections are regular polygons of this many sides about the tool's z
#: axis, each circumscribing the circle the gripper's section sweeps as it turns.
SIDES = 8


@dataclass(frozen=True)
class Section:
    """One part of the gripper about the tool's z axis: within ``radius`` of it (at any
    turn; the clearance included), from ``near`` to ``far`` behind the finger tips
    along -z of the tool (m)."""

    radius: float
    near: float
    far: float


@dataclass(frozen=True)
class Envelope:
    """The gripper's envelope about the tool's z axis (m): its fingers, at the opening a
    goal senses with, and its palm back to the flange.

    Attributes
    ----------
    sections : tuple of Section
        The fingers (from ``clearance`` ahead of the tips to ``finger_length`` behind
        them, at the default opening) and the palm with the wrist (from ``clearance``
        ahead of the palm to the flange and ``clearance`` past it), each with the
        clearance all round.
    clearance : float
        Kept from a neighbour's volume all round.
    finger_width, finger_thickness : float
        The fingers' (m), for their section at another opening (``finger_radii``); 0:
        the fingers' section at its radius always.
    """

    sections: tuple
    clearance: float = CLEARANCE
    finger_width: float = 0.0
    finger_thickness: float = 0.0

    @property
    def radius(self) -> float:
        """The largest section's radius (m)."""
        return max(s.radius for s in self.sections)

    @property
    def length(self) -> float:
        """From the finger tips back to the flange, the clearance included (m)."""
        return max(s.far for s in self.sections)

    @classmethod
    def of(cls, gripper, clearance: float = CLEARANCE) -> "Envelope":
        """The envelope of an april_description.cell.Gripper with ``clearance`` (m) all
        round: its fingers at its default opening, the widest a sensing goal opens them
        to (april_sensing.planning.fitting_opening chooses at most it, and the goals of
        april_recognition.sensable ask for no more), and its palm."""
        spread = gripper.opening + 2.0 * gripper.finger_thickness
        fingers = float(np.hypot(gripper.finger_width / 2.0, spread / 2.0))
        palm = float(np.hypot(gripper.palm[0] / 2.0, gripper.palm[1] / 2.0))
        return cls((Section(fingers + clearance, -clearance, float(gripper.finger_length)),
                    Section(max(palm, fingers) + clearance,
                            float(gripper.finger_length) - clearance,
                            float(gripper.flange_to_tool) + clearance)), clearance,
                   float(gripper.finger_width), float(gripper.finger_thickness))

    def finger_radii(self, openings) -> np.ndarray:
        """The fingers' section radius (m, the clearance in) at each of ``openings`` (n,)
        (m), at most its own (the default opening's, the widest a goal opens them to)."""
        own = self.sections[0].radius
        openings = np.asarray(openings, dtype=float)
        if not self.finger_width:
            return np.full(openings.shape, own)
        spread = openings + 2.0 * self.finger_thickness
        return np.minimum(np.hypot(self.finger_width / 2.0, spread / 2.0) + self.clearance,
                          own)

    def corners(self, points: np.ndarray, axes: np.ndarray, fingers=None) -> list:
        """Each section's corners with the tips at each of ``points`` (n, 3) and the
        tool's z along ``-axes`` (n, 3) (the approach: the face's outward normal, the
        gripper behind the tips along it), the fingers' section of radius ``fingers``
        (n,) (m; default its own): one (n, 2 SIDES, 3) per section (``_prism``)."""
        return [_prism(points, axes, fingers if k == 0 and fingers is not None else s.radius,
                       s.near, s.far) for k, s in enumerate(self.sections)]


def _prism(points: np.ndarray, axes: np.ndarray, radius, near, far) -> np.ndarray:
    """Corners (n, 2 SIDES, 3) of the regular prism of SIDES sides round the circle of
    ``radius`` (m; scalar or (n,)) about each of ``axes`` (n, 3, unit), from ``near`` to
    ``far`` (m; scalars or (n,)) along it from ``points`` (n, 3): its ring at ``near``,
    then its ring at ``far``, each corner SIDES-wise in turn."""
    u, v = _perpendiculars(axes)
    turn = (np.arange(SIDES) + 0.5) * 2.0 * np.pi / SIDES
    r = np.reshape(np.asarray(radius, dtype=float) / np.cos(np.pi / SIDES), (-1, 1, 1))
    ring = (np.cos(turn)[None, :, None] * u[:, None]
            + np.sin(turn)[None, :, None] * v[:, None]) * r               # (n, SIDES, 3)
    return np.concatenate([points[:, None] + np.reshape(at, (-1, 1, 1)) * axes[:, None] + ring
                           for at in (np.asarray(near, dtype=float),
                                      np.asarray(far, dtype=float))], axis=1)


def _perpendiculars(axes: np.ndarray) -> tuple:
    """Two unit vectors (n, 3) each perpendicular to ``axes`` (n, 3, unit) and to each
    other."""
    helper = np.where(np.abs(axes[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    u = np.cross(axes, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return u, np.cross(axes, u)


def _beams(points: np.ndarray, axes: np.ndarray, radius: np.ndarray, depth: np.ndarray):
    """Corners (n, 2 SIDES, 3) of the prism about each axis at ``points`` that holds the
    circle of ``radius`` (n,) the beams sweep, from them to ``depth`` (n,) along ``-axes``:
    where the beams look (``_prism``)."""
    return _prism(points, axes, radius, 0.0, -np.asarray(depth, dtype=float))


def standoff_point(candidate, standoff: float, end_margin: float) -> np.ndarray:
    """Where the tool stands when a goal for ``candidate`` ends (world, m): ``standoff``
    out from its spot along its normal (a plane), or from its last crossing, at the
    far end (``end_margin`` in) on its face (an edge): (3,)."""
    x = np.asarray(candidate.x, dtype=float)
    if candidate.kind == sp.EDGE:
        along = max(candidate.length - min(end_margin, candidate.length / 2), 0.0)
        return sp.oplus(x, [along, candidate.inset, standoff, 0.0, 0.0, 0.0])[:3]
    return x[:3] + standoff * sp.angles_to_rotation(x[3:])[:, 2]


def goal_motions(targets_, goals: np.ndarray, standoff: float, envelope: Envelope,
                 limits, previous=None) -> tuple:
    """The volumes each goal's motions sweep, as the points whose convex hull each is.

    Parameters
    ----------
    targets_ : sequence of april_recognition.sensable.Target, length n
    goals : numpy.ndarray, shape (n, 6)
        The goals' frames in world (m, rad), z the face's outward normal.
    standoff : float
        The goals' standoff (m).
    envelope : Envelope
    limits : april_recognition.sensable.SensingLimits
        Its ``settings`` (april_sensing.planning.Settings) give the approach's clearance
        and the transfer's height; without, the defaults of those.
    previous : numpy.ndarray, shape (3,), optional
        Where the tool is (world, m): the last goal's standoff point. The across move of
        the transfer starts above it (at its height, if higher than the transfer's).

    Returns
    -------
    list of tuple
        ``(points (m, K, 3), goal (m,), beams (m,) bool)``, one per number of points K:
        each motion's hull points, the goal it is of, and whether it is where the beams
        look (kept off a neighbour, without the clearance) rather than where the gripper
        goes.
    """
    goals = np.asarray(goals, dtype=float).reshape(-1, 6)
    n = len(goals)
    settings = limits.settings
    approach = (SENSING_PARAMETERS["clearance"].default if settings is None
                else settings.clearance)
    transfer = (SENSING_PARAMETERS["transfer_height"].default if settings is None
                else settings.transfer_height)
    axes = sp.angles_to_rotation(goals[:, 3:])[:, :, 2]
    spots = beam_spots(targets_, goals)
    at = spots + standoff * axes                                  # the standoff point
    start = spots + (standoff + approach + limits.reach) * axes   # the approach's start
    height = np.maximum(start[:, 2], spots[:, 2] + transfer)
    if previous is not None:
        height = np.maximum(height, float(previous[2]))
    above = start.copy()
    above[:, 2] = height
    pieces, owner, beams = [], [], []
    fingers = envelope.finger_radii(goal_openings(targets_, limits))

    def swept(a, b, axis, rows):
        for at_a, at_b in zip(envelope.corners(a, axis, fingers[rows]),
                              envelope.corners(b, axis, fingers[rows]), strict=True):
            pieces.append(np.concatenate([at_a, at_b], axis=1))
            owner.append(rows)
            beams.append(np.zeros(len(rows), dtype=bool))

    rows = np.arange(n)
    swept(at, start, axes, rows)                                  # the guarded approach
    swept(start, above, axes, rows)                               # the descent
    if previous is not None:                                      # the across move
        over = np.broadcast_to(np.array([previous[0], previous[1], 0.0]), (n, 3)).copy()
        over[:, 2] = height
        swept(above, over, axes, rows)
        # The fingers to the goal's opening where the tool stands, its z down (the palm
        # stays as it is).
        here = np.broadcast_to(np.asarray(previous, dtype=float), (n, 3)).copy()
        down = np.broadcast_to([0.0, 0.0, 1.0], (n, 3)).copy()
        tips = envelope.sections[0]
        pieces.append(_prism(here, down, fingers, tips.near, tips.far))
        owner.append(rows)
        beams.append(np.zeros(n, dtype=bool))
    half = np.array([t.span / 2 for t in targets_])
    depth = np.full(n, standoff + limits.reach)
    look = _beams(at, axes, half, depth)
    edges = np.array([i for i, t in enumerate(targets_) if t.kind == sp.EDGE], dtype=int)
    if len(edges):              # along an edge's face, and across the edge at each end
        corners = []
        for i in edges:
            t = targets_[i]
            margin = min(limits.end_margin, t.length / 2)
            for along, across in ((margin, t.inset), (t.length - margin, t.inset),
                                  (margin, -limits.reach), (t.length - margin, -limits.reach)):
                corners.append([along, across, standoff, 0.0, 0.0, 0.0])
        frames = sp.oplus(np.repeat(goals[edges], 4, axis=0), np.array(corners))
        points = frames[:, :3].reshape(-1, 4, 3)
        edge_axes = axes[edges]
        for a, b in ((0, 1), (0, 2), (1, 3)):         # along the face; each crossing
            swept(points[:, a], points[:, b], edge_axes, edges)
            pieces.append(np.concatenate([_beams(points[:, k], edge_axes, half[edges],
                                                 depth[edges]) for k in (a, b)], axis=1))
            owner.append(edges)
            beams.append(np.ones(len(edges), dtype=bool))
    pieces.append(look)
    owner.append(rows)
    beams.append(np.ones(n, dtype=bool))
    groups = {}
    for p, o, b in zip(pieces, owner, beams, strict=True):
        groups.setdefault(p.shape[1], []).append((p, o, b))
    return [(np.concatenate([p for p, _, _ in g]), np.concatenate([o for _, o, _ in g]),
             np.concatenate([b for _, _, b in g])) for g in groups.values()]


def goal_openings(targets_, limits) -> np.ndarray:
    """The fingers' opening (m) each goal is sensed with, (n,): its target's, or the one
    that puts the frontal pair at its span (the sensing server's choice,
    april_recognition.sensable.SensingLimits.opening_for); the default opening's for
    all without the sensing's settings."""
    if limits.settings is None:
        return np.full(len(targets_), np.inf)
    return np.array([t.opening if t.opening > 0 else limits.opening_for(t.span)
                     for t in targets_], dtype=float)


def _prism_edges(rings: int) -> np.ndarray:
    """The edges (S, 2) of the hull of ``rings`` rings laid out as ``_prism``'s corners:
    2, one prism (its rings' sides and the edges between them); 4, a prism and its
    translate (a motion's sweep: those of each, and each corner to its translate), whose
    hull has no other edges."""
    k = np.arange(SIDES)
    links = {2: [(0, 1)], 4: [(0, 1), (2, 3), (0, 2), (1, 3)]}[rings]
    return np.concatenate([np.stack([r * SIDES + k, r * SIDES + (k + 1) % SIDES], axis=1)
                           for r in range(rings)]
                          + [np.stack([i * SIDES + k, j * SIDES + k], axis=1)
                             for i, j in links])


def blocked(motions, solids, n: int):
    """Which of ``n`` goals have a motion (``goal_motions``) that meets one of ``solids``
    (``Solid``): (n,) bool. A motion of the gripper meets it when its hull (the
    clearance in it) and the prism overlap; the beams' volume, when it overlaps the
    prism of its core, the outline not grown by its uncertainty (no clearance: a beam
    beside a neighbour is no hazard, and one on it where it may be only senses it)."""
    out = np.zeros(n, dtype=bool)
    for points, owner, beams in motions:
        _blocked(points, owner, beams, solids, out)
    return out


def _blocked(points, owner, beams, solids, out) -> None:
    """``blocked`` for one group of motions, into ``out``."""
    if not len(points):
        return
    edges = _prism_edges(points.shape[1] // SIDES)
    lo, hi = points[:, :, :2].min(axis=1), points[:, :, :2].max(axis=1)
    low, high = points[:, :, 2].min(axis=1), points[:, :, 2].max(axis=1)
    for solid in solids:
        for tier in solid.tiers:
            x0, y0, x1, y1 = tier.outline.bounds
            near = ((lo[:, 0] <= x1) & (hi[:, 0] >= x0) & (lo[:, 1] <= y1)
                    & (hi[:, 1] >= y0) & (low <= tier.high) & (high >= tier.low)
                    & ~out[owner])
            rows = np.flatnonzero(near)
            if not len(rows):
                continue
            hulls = slab_outline(points[rows], tier.low, tier.high, edges)
            present = np.array([h is not None for h in hulls])
            if not present.any():
                continue
            rows, hulls = rows[present], np.array(list(hulls[present]), dtype=object)
            looking = beams[rows]
            meets = np.zeros(len(rows), dtype=bool)
            meets[~looking] = shapely.intersects(hulls[~looking], tier.outline)
            # The beams' volume where it overlaps the neighbour's outline as its
            # hypothesis has it (touching it is no beam on it): a beam that lands on the
            # neighbour where its uncertainty alone puts it senses a feature that goes to
            # it.
            meets[looking] = shapely.area(shapely.intersection(hulls[looking],
                                                               tier.core)) > 0.0
            out[owner[rows[meets]]] = True


def clear_goals(targets_, goals: np.ndarray, standoff: float, envelope: Envelope, limits,
                solids, previous=None) -> np.ndarray:
    """Which goals (``targets_``, their frames ``goals`` (n, 6) in world) keep every
    motion of the gripper, with its clearance, out of every one of ``solids`` and their
    beams off them: (n,) bool (``goal_motions``, ``blocked``)."""
    n = len(targets_)
    if not n or not solids:
        return np.ones(n, dtype=bool)
    return ~blocked(goal_motions(targets_, goals, standoff, envelope, limits, previous),
                    solids, n)
