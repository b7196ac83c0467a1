"""Whether a sensing goal's beams would straddle a boundary of a hypothesis's model,
where a sensed plane is biased (pure numpy and shapely; no rclpy): ``straddling``, every
candidate of a decision at once, by ray casting ``first_hits`` from the beams' spots
(``beam_spots``, an edge goal's at its ends, ``edge_ends``) and the circle round them
(``circle_hits``), and which of the reasons make a goal ``unsafe``.
"""

from dataclasses import replace

import numpy as np
import shapely

import april_spmodel as sp

#: Beams round the circle the frontal pair sweeps, for the straddle test.
RING = 12
#: The straddle test's rays start this far above a goal's spot, along its normal (m):
#: above any object of the cell, so that a surface higher than the spot is met, not
#: started inside of.
RAY_START = 1.0


def first_hits(model, hyp, origins: np.ndarray, directions: np.ndarray) -> tuple:
    """Where rays from ``origins`` (n, 3) along ``directions`` ((n, 3) or (3,), unit)
    (world, m) first meet hypothesis ``hyp``'s object: per ray the face's index in
    ``model.model.faces`` (-1: none) and the distance along the ray (m; inf for none),
    ``(faces (n,), t (n,))``. A face is met from outside only (seen from behind or edge-on
    it is not), its boundary included."""
    t_wm = sp.location_to_matrix(hyp.x)
    r, p = t_wm[:3, :3], t_wm[:3, 3]
    local_o = (np.asarray(origins, dtype=float) - p) @ r          # model frame
    local_d = np.broadcast_to(np.asarray(directions, dtype=float) @ r, local_o.shape)
    faces = np.full(len(local_o), -1)
    best = np.full(len(local_o), np.inf)
    for i, f in enumerate(model.model.faces):
        facing = local_d @ f.normal
        front = facing < -1e-9
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(front, ((f.centroid - local_o) @ f.normal) / facing, np.inf)
        k = np.flatnonzero((t > 0.0) & (t < best))
        if not len(k):
            continue
        xy = f.local_xy(local_o[k] + t[k, None] * local_d[k])
        met = k[shapely.intersects_xy(f.outline, xy[:, 0], xy[:, 1])]
        faces[met], best[met] = i, t[met]
    return faces, best


def beam_spots(targets_, goals: np.ndarray) -> np.ndarray:
    """Where the frontal pair comes down for each goal (world, m), shape (n, 3): a plane
    goal's origin; an edge goal's face point, half its length along it and its target's
    ``inset`` into the face. ``goals`` (n, 6) in world (m, rad), one per target."""
    goals = np.asarray(goals, dtype=float).reshape(-1, 6)
    out = goals[:, :3].copy()
    edges = [i for i, t in enumerate(targets_) if t.kind == sp.EDGE]
    if edges:
        offsets = np.zeros((len(edges), 6))
        offsets[:, 0] = [targets_[i].length / 2 for i in edges]
        offsets[:, 1] = [targets_[i].inset for i in edges]
        out[edges] = sp.oplus(goals[edges], offsets)[:, :3]
    return out


def edge_ends(targets_, goals: np.ndarray, limits) -> tuple:
    """Where the edge goals among ``targets_`` (their frames ``goals`` (n, 6), world) move
    along their face to cross the edge: at the face's inset, ``limits.end_margin`` in from
    each end, as plane goals of the edge goal's span there (for the straddle test: the
    compliant motion along the face keeps the beams at the standoff, and a beam that
    leaves the face there pulls the tool down): ``(frames (m, 6), targets (m,), index
    (m,))``, ``index`` each one's edge goal in ``targets_``."""
    goals = np.asarray(goals, dtype=float).reshape(-1, 6)
    rows = [i for i, t in enumerate(targets_) if t.kind == sp.EDGE]
    if not rows:
        return np.zeros((0, 6)), [], np.zeros(0, dtype=int)
    offsets, index, out = [], [], []
    for i in rows:
        t = targets_[i]
        margin = min(limits.end_margin, t.length / 2)
        for along in (margin, t.length - margin):
            offsets.append([along, t.inset, 0.0, 0.0, 0.0, 0.0])
            index.append(i)
            out.append(replace(t, kind=sp.PLANE))
    frames = sp.oplus(goals[index], np.array(offsets))
    return frames, out, np.array(index, dtype=int)


def straddles(model, hyp, target, goal_x: np.ndarray, limits) -> bool:
    """Whether, on hypothesis ``hyp``'s object, the frontal pair would come down across a
    face's boundary at the goal's spot: ``straddling`` for one goal."""
    return bool(straddling(model, hyp, [target], np.asarray(goal_x)[None], limits)[0])


def straddling(model, hyp, targets_, goals: np.ndarray, limits) -> np.ndarray:
    """Which goals' frontal pair, on hypothesis ``hyp``'s object, would come down across a
    face's boundary at the goal's spot (a plane's, or an edge's face point:
    ``beam_spots``): of the circle the fingers sweep in the pair's quarter turn (the
    pair's, and a margin), some points meet a surface within reach of the spot and others
    nothing, or neighbouring ones meet surfaces more than ``step`` apart (a finger beside
    a beam that sees the lower one could come down on the higher); or the circle the beams
    sweep meets two faces (the plane sensed there would be biased, however smoothly the
    depth changes). Such a goal is not sent for this hypothesis (for another, ``unsafe``
    says which of these reasons bar it).

    Parameters
    ----------
    model : april_recognition.models.RecognitionModel
        Hypothesis ``hyp``'s model.
    hyp : april_recognition.recognizer.Hypothesis
    targets_ : sequence of Target, length n
        The goals' targets (their kind, length, span and inset).
    goals : numpy.ndarray, shape (n, 6)
        The goals' frames in world (m, rad); their z is the approach's normal.
    limits : SensingLimits

    Returns
    -------
    numpy.ndarray, shape (n,), bool
    """
    partial, step, mixed, _ = straddle_reasons(model, hyp, targets_, goals, limits)
    return partial | step | mixed


def unsafe(reasons: tuple, own, two_faces: bool = True) -> np.ndarray:
    """Which goals a hypothesis's straddle ``reasons`` (``straddle_reasons``) bar: a step
    under the fingers; on the goal's ``own`` hypothesis (bool, or (n,) bool) the beams on
    two faces (unless ``two_faces`` is False: where only a crossing's bias, not a
    plane's, would follow) or the fingers' circle partly past the object; on another,
    the fingers' circle partly past it with a beam past it too or on two faces (the
    approach would go on down beside a face under a finger), or the beams on two faces
    with one of them past it. The beams on two faces of another hypothesis's object, every
    one on its surfaces within reach, are no hazard (every beam guards the approach): the
    goal finds no plane there, or one that its gates refuse, which is what tells that
    hypothesis from the goal's."""
    partial, step, mixed, beams_on = reasons
    return (step | (mixed & two_faces & (own | ~beams_on))
            | (partial & (own | ~beams_on | mixed)))


def circle_hits(model, hyp, spots: np.ndarray, rotations: np.ndarray, radii) -> tuple:
    """Rays cast on hypothesis ``hyp``'s object along each rotation's -z from RAY_START
    above each of ``spots`` (n, 3) (world, m): the spot's own, then RING round it in the
    rotation's x-y plane for each of ``radii`` (each m, scalar or (n,)), in that order.
    ``rotations`` (n, 3, 3) (or (3, 3) for all). ``first_hits`` of them, ``(faces, t)``,
    each (n, 1 + RING * len(radii))."""
    spots = np.asarray(spots, dtype=float).reshape(-1, 3)
    n = len(spots)
    rotations = np.broadcast_to(rotations, (n, 3, 3))
    normals = rotations[:, :, 2]
    angles = np.linspace(0.0, 2 * np.pi, RING, endpoint=False)
    ring = (np.cos(angles)[None, :, None] * rotations[:, None, :, 0]
            + np.sin(angles)[None, :, None] * rotations[:, None, :, 1])        # (n, RING, 3)
    above = (spots + RAY_START * normals)[:, None]                              # (n, 1, 3)
    origins = np.concatenate(
        [above] + [above + np.broadcast_to(radius, n)[:, None, None] * ring
                   for radius in radii], axis=1)
    directions = np.repeat(-normals[:, None], origins.shape[1], axis=1)
    faces, t = first_hits(model, hyp, origins.reshape(-1, 3), directions.reshape(-1, 3))
    return faces.reshape(n, -1), t.reshape(n, -1)


def straddle_reasons(model, hyp, targets_, goals: np.ndarray, limits) -> tuple:
    """Why each goal straddles on hypothesis ``hyp``'s object (``straddling``): (n,) bool
    arrays ``(partial, step, mixed, beams_on)``: some of the fingers' circle on a surface
    within reach and some past it; neighbouring points of that circle on surfaces more
    than ``step`` apart, or any above the reach; the beams' circle on two faces; and the
    beams' circle (its centre too) all on the object's surfaces within reach, on one face
    or more (a partial straddle with the beams on one face is only the fingers past a
    boundary: the approach stops on the face; with a beam past it, the approach goes on
    down past a face under the fingers)."""
    goals = np.asarray(goals, dtype=float).reshape(-1, 6)
    n = len(goals)
    if not n:
        return (np.zeros(0, dtype=bool),) * 4
    spans = np.array([t.span for t in targets_])
    faces, t = circle_hits(model, hyp, beam_spots(targets_, goals),
                           sp.angles_to_rotation(goals[:, 3:]),
                           (spans / 2 + limits.margin, spans / 2))     # fingers, beams
    near = np.abs(t - RAY_START) <= limits.reach              # within reach of the spot
    higher = t < RAY_START - limits.reach                     # above the reach
    finger_ring = t[:, 1:RING + 1]
    neighbour = np.roll(finger_ring, 1, axis=1)
    both = np.isfinite(finger_ring) & np.isfinite(neighbour)
    with np.errstate(invalid="ignore"):
        step = np.where(both, np.abs(finger_ring - neighbour), 0.0).max(axis=1)
    beam_points = np.r_[0, RING + 1:2 * RING + 1]
    seen, on = faces[:, beam_points], near[:, beam_points]     # two faces among those met
    mixed = (np.where(on, seen, -1).max(axis=1)
             > np.where(on, seen, len(model.model.faces)).min(axis=1))
    beams_on = on.all(axis=1)
    near, higher = near[:, :RING + 1], higher[:, :RING + 1]
    # Nothing there is a clean miss; some of the fingers' circle on the surface and some
    # past it (lower, or nothing), a step between neighbouring points of it or a surface
    # above the reach under it, or the beams on two faces.
    # A surface above the reach under the fingers is a step whatever is at the spot.
    there = near.any(axis=1)
    return (there & ~(near | higher).all(axis=1),
            (there & (step > limits.step)) | higher.any(axis=1), there & mixed, beams_on)
