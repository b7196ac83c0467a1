"""What a sensing goal would find on a hypothesis (pure numpy; no rclpy).

For a goal (april_recognition.sensable: a target at the place a hypothesis predicts it),
what another hypothesis (a model at a location) predicts the goal finds, as an
observation with its covariance (``predicted``, ``found_by``, ``found_by_many``, the
sensing ``noise``), and whether the goal's beams would straddle a boundary of that
hypothesis's model, where a sensed plane is biased (``straddling``, every candidate of a
decision at once, by ray casting ``first_hits``). A model's faces and findable edges are
read as arrays (``outline``), made once per model.
"""

from dataclasses import dataclass, field, replace
from functools import cache

import numpy as np
import shapely
from scipy.special import chndtr, ndtr
from scipy.stats import chi2

import april_spmodel as sp
from april_recognition.models import findable, upper_face
from april_sensing.planning import FUSION_GATE

#: The standard deviations of a sensed feature's differential location (m, rad) the
#: chooser expects: plane, edge, vertex (close to what the sensing server reports,
#: docs/sensing.md; april_recognition.synthetic draws from them).
SENSING_STD = {
    sp.PLANE: np.array([0.002, 0.002, 0.001, 0.005, 0.005, 0.005]),
    sp.EDGE: np.array([0.002, 0.001, 0.001, 0.002, 0.014, 0.015]),
    sp.VERTEX: np.array([0.0015, 0.0015, 0.0015, 0.0, 0.0, 0.0]),
}
#: A plane goal meets the face whose normal is within this of the goal's (rad); an edge
#: goal, the edge whose line is.
MATCH_ANGLE = np.radians(20.0)
#: A feature met elsewhere than hypothesized is taken (april_recognition.evidence.usable)
#: when its direction is within this of the goal's (rad): met at a larger slant, the goal
#: ends as a miss, and is predicted so.
USABLE_ANGLE = np.radians(5.0)
#: A plane goal less likely than this to have its beams on the face finds nothing.
CHANCE_FLOOR = 1e-3
#: Beams round the circle the frontal pair sweeps, for the straddle test.
RING = 12
#: The straddle test's rays start this far above a goal's spot, along its normal (m):
#: above any object of the cell, so that a surface higher than the spot is met, not
#: started inside of.
RAY_START = 1.0


def predicted(x_model, cov_model, frame) -> tuple:
    """A frame given in the model frame (``frame`` (6,)) at the model's location
    ``x_model`` (6,) with Cov(e) ``cov_model`` (6, 6), model frame: its location in the
    world and its Cov(e) in its own frame, ``(x (6,), cov (6, 6))``."""
    return sp.move_frame(x_model, cov_model, frame)


def noise(kind: int) -> np.ndarray:
    """The sensing noise the chooser expects in the components ``kind`` binds:
    ``B diag(SENSING_STD**2) B^T``, shape (k, k) (m^2, rad^2)."""
    b = sp.binding_matrix(kind)
    return b @ np.diag(SENSING_STD[kind] ** 2) @ b.T


@dataclass(frozen=True)
class Outline:
    """A model's faces and findable edges as arrays, in the model frame (m): what the
    predictions of many goals at once read (``found_by_many``).

    Attributes
    ----------
    normals, centroids : numpy.ndarray, shape (F, 3)
        Each face's outward normal and centroid.
    edges : numpy.ndarray, shape (E,)
        The indices, in ``model.model.edges``, of the edges a crossing finds.
    crossed : numpy.ndarray, shape (E, 6)
        Each such edge's frame where a crossing finds it (the recognition model's).
    points, directions : numpy.ndarray, shape (E, 3)
        Its origin there and its direction.
    lengths : numpy.ndarray, shape (E,)
    followed : numpy.ndarray, shape (E, 3)
        The outward normal of the face the sensors follow to cross it (the upper one).
    followed_faces : numpy.ndarray, shape (E,)
        That face's index in ``model.model.faces``.
    face_frames : numpy.ndarray, shape (F, 6)
        Each face's frame (its centroid, z the outward normal).
    """

    normals: np.ndarray = field(repr=False)
    centroids: np.ndarray = field(repr=False)
    edges: np.ndarray = field(repr=False)
    crossed: np.ndarray = field(repr=False)
    points: np.ndarray = field(repr=False)
    directions: np.ndarray = field(repr=False)
    lengths: np.ndarray = field(repr=False)
    followed: np.ndarray = field(repr=False)
    followed_faces: np.ndarray = field(repr=False)
    face_frames: np.ndarray = field(repr=False)


@cache
def outline(model) -> Outline:
    """The Outline of a RecognitionModel, made once per model."""
    m = model.model
    edges = [i for i, e in enumerate(m.edges) if findable(e)]
    crossed = np.array([model.features[model.index[m.edges[i].name]].x
                        for i in edges]).reshape(-1, 6)
    return Outline(np.array([f.normal for f in m.faces]),
                   np.array([f.centroid for f in m.faces]), np.array(edges, dtype=int),
                   crossed, crossed[:, :3].copy(),
                   np.array([m.edges[i].direction for i in edges]).reshape(-1, 3),
                   np.array([m.edges[i].length for i in edges]),
                   np.array([upper_face(m, m.edges[i]).normal for i in edges]).reshape(-1, 3),
                   np.array([m.faces.index(upper_face(m, m.edges[i])) for i in edges],
                            dtype=int),
                   np.array([sp.matrix_to_location(f.frame) for f in m.faces]))


def found_by(model, hyp, kind: int, goal_x: np.ndarray, length: float, limits,
             span: float | None = None, inset: float | None = None,
             goal_cov: np.ndarray | None = None):
    """What a goal at ``goal_x`` (world; with its Cov(e) ``goal_cov`` (6, 6) in its own
    frame, optional) finds on hypothesis ``hyp``'s object: the predicted feature
    ``(x (6,), cov (6, 6))`` in world, or None (``found_by_many`` for one goal)."""
    return found_by_many(model, hyp, kind, np.asarray(goal_x, dtype=float)[None], [length],
                         limits, None if span is None else [span],
                         None if inset is None else [inset],
                         goal_covs=None if goal_cov is None else [goal_cov])[0]


def found_chance(model, hyp, kind: int, goal_x: np.ndarray, length: float, limits,
                 span: float | None = None, inset: float | None = None,
                 goal_cov: np.ndarray | None = None) -> float:
    """The probability that a goal at ``goal_x`` (world; with its Cov(e) ``goal_cov``
    (6, 6) in its own frame, optional) has hypothesis ``hyp``'s object where it finds a
    feature (``found_by_many``'s chances, for one goal; 0: nothing there)."""
    return float(found_by_many(model, hyp, kind, np.asarray(goal_x, dtype=float)[None],
                               [length], limits, None if span is None else [span],
                               None if inset is None else [inset], chances=True,
                               goal_covs=None if goal_cov is None else [goal_cov])[1][0])


def found_by_many(model, hyp, kind: int, goals: np.ndarray, lengths, limits,
                  spans=None, insets=None, chances: bool = False, goal_covs=None):
    """What goals of one kind find on hypothesis ``hyp``'s object, each the predicted
    feature ``(x (6,), cov (6, 6))`` in world, or None.

    A plane goal meets the face of about its normal (within MATCH_ANGLE) that its spot
    projects into (within ``limits.margin``), within ``limits.reach`` along the normal:
    the one nearest the sensors; it finds that face if it is within ``limits.tilt`` (of
    the goal's span) and USABLE_ANGLE of the goal's normal (tilted more, the goal fails or
    its plane is not taken: nothing found), and if the circle the beams sweep (half the
    span round the spot) lies on it (partly past its boundary, a beam reads past the
    standoff and the sensing ends: nothing found). Where the object is, is known to its
    location's covariance: the chance that the circle lies on the face is that of the
    spot's room on it (its distance in from the boundary) being at least half the span,
    the spot's place on the face normal with the predicted feature's in-plane standard
    deviation (its larger axis); below CHANCE_FLOOR, nothing is found.

    An edge goal finds the findable edge of about its direction (MATCH_ANGLE), where a
    crossing finds it, that the goal's middle is within ``limits.reach`` of and along,
    the nearest, if its line is within USABLE_ANGLE of the goal's and the face its
    crossing follows within that tilt of the goal's normal; with ``insets``, its chance
    is that of the beams' circle lying on that face at the goal's face point (half its
    length along the goal, its inset into the face), as a plane's.

    With ``goal_covs``, the chance is that of finding the feature as the goal
    hypothesized it: only if it passes the sensing's gate against the goal
    (april_sensing.runner: the sensed feature's bound components within FUSION_GATE of
    the goal's, given the goal's Cov(e) and the sensing noise; else the goal ends
    NOT_FOUND with the feature returned, which the evidence takes as sensed elsewhere).
    Its chance of passing (``gate_chances``, a noncentral chi-square's, 1 at the goal's
    own place) multiplies the chance above: a box's edge goal over a taller box's edge,
    3 cm higher, does not find it as hypothesized (in the simulator, 40 of 40 goals of
    the box on the tall box and back ended so).

    Parameters
    ----------
    model : april_recognition.models.RecognitionModel
        Hypothesis ``hyp``'s model.
    hyp : april_recognition.recognizer.Hypothesis
    kind : int
        PLANE or EDGE.
    goals : numpy.ndarray, shape (n, 6)
        The goals' frames in world (m, rad).
    lengths : sequence of float, length n
        The goals' lengths (m): an edge goal's middle is half its length along it.
    limits : SensingLimits
    spans : sequence of float, length n, optional
        The frontal pair's span each goal is sensed with (m; default ``pair_span``).
    insets : sequence of float, length n, optional
        How far into its face an edge goal senses the face (m; default: its chance is 1).
    chances : bool
        Also return each goal's chance of finding its feature.
    goal_covs : sequence of numpy.ndarray (6, 6), length n, optional
        The goals' Cov(e), each in its goal's frame (default: no gate).

    Returns
    -------
    list of (numpy.ndarray (6,), numpy.ndarray (6, 6)) or None, length n
        With ``chances``, a tuple of it and the chances, numpy.ndarray (n,) in [0, 1]
        (0 where None).
    """
    goals = np.asarray(goals, dtype=float).reshape(-1, 6)
    n = len(goals)
    out, chance = [None] * n, np.zeros(n)
    met = _found(model, hyp, kind, goals, lengths, limits, spans, insets)
    if met is not None:
        rows, xs, covs, on = met
        if goal_covs is not None:
            goal_covs = np.asarray(goal_covs, dtype=float).reshape(n, 6, 6)
            on = on * gate_chances(kind, goals[rows], goal_covs[rows], xs)
        _place(out, chance, rows, xs, covs, on)
    return (out, chance) if chances else out


def gate_distances(kind: int, goals: np.ndarray, goal_covs: np.ndarray,
                   xs: np.ndarray) -> np.ndarray:
    """The sensing's test of the hypothesis (april_sensing.runner) for features at ``xs``
    against their goals: april_spmodel.hypothesis_distances with the sensing ``noise``
    as the features' covariance (0 where the goal's covariance is singular in the bound
    components: the runner does not test those).

    Parameters
    ----------
    kind : int
        PLANE, EDGE or VERTEX.
    goals : numpy.ndarray, shape (n, 6)
        The goals' frames in world (m, rad).
    goal_covs : numpy.ndarray, shape (n, 6, 6)
        Their Cov(e), each in its goal's frame.
    xs : numpy.ndarray, shape (n, 6)
        The features, in world (m, rad).

    Returns
    -------
    numpy.ndarray, shape (n,)
        Each feature's squared Mahalanobis distance from its goal in the components
        ``kind`` binds.
    """
    sensed = np.broadcast_to(np.diag(SENSING_STD[kind] ** 2), (len(xs), 6, 6))
    return sp.hypothesis_distances(kind, goals, goal_covs, xs, sensed)


def gate_limit(kind: int) -> float:
    """The sensing's gate on ``gate_distances``: ``chi2.ppf(FUSION_GATE, k)``."""
    return float(chi2.ppf(FUSION_GATE, len(sp.BOUND_COMPONENTS[kind])))


def gate_chances(kind: int, goals: np.ndarray, goal_covs: np.ndarray,
                 xs: np.ndarray) -> np.ndarray:
    """The chance that a feature predicted at ``xs`` passes the sensing's test against its
    goal (``gate_distances``), relative to the goal's own feature's: 1 at the goal's
    place, where the test refuses 1 - FUSION_GATE of the features it hypothesized, which
    the misses' rate counts already.

    The sensed feature is taken as the prediction plus noise whose covariance is the
    gate's own (a hypothesis about as certain as the goal's; exact for the goal's own
    hypothesis): its squared distance is then a noncentral chi-square of k degrees of
    freedom whose noncentrality is the prediction's own squared distance.

    Parameters
    ----------
    kind, goals, goal_covs, xs
        As ``gate_distances``'s.

    Returns
    -------
    numpy.ndarray, shape (n,)
        In [0, 1]; 1 where the goal is not tested.
    """
    d2 = gate_distances(kind, goals, goal_covs, xs)
    k = len(sp.BOUND_COMPONENTS[kind])
    return np.minimum(chndtr(gate_limit(kind), k, d2) / FUSION_GATE, 1.0)


def _found(model, hyp, kind, goals, lengths, limits, spans, insets) -> tuple | None:
    """``found_by_many``'s goals that meet a feature, before the gate: ``(rows (m,),
    xs (m, 6), covs (m, 6, 6), chances (m,))``, the goals' indices, the features
    predicted in world and their chances; None when none does."""
    n = len(goals)
    if not n:
        return None
    t = sp.location_to_matrix(hyp.x)
    r, p = t[:3, :3], t[:3, 3]
    r_goals = sp.angles_to_rotation(goals[:, 3:])
    spots = goals[:, :3]
    shape = outline(model)
    faces = model.model.faces
    spans = np.full(n, limits.pair_span) if spans is None else np.asarray(spans, float)
    cos_tilt = np.maximum(np.cos(np.arctan2(limits.step, spans)),
                          np.cos(USABLE_ANGLE))                            # (n,)
    if kind == sp.PLANE:
        normals = shape.normals @ r.T                                    # (F, 3) world
        origins = shape.centroids @ r.T + p
        facing = r_goals[:, :, 2] @ normals.T >= np.cos(MATCH_ANGLE)      # (n, F)
        d = np.einsum("fi,nfi->nf", normals, spots[:, None] - origins[None])
        feet = (spots[:, None] - d[..., None] * normals[None] - p) @ r   # model frame
        valid = facing & (np.abs(d) <= limits.reach)
        for i, face in enumerate(faces):
            rows = np.flatnonzero(valid[:, i])
            if len(rows):
                valid[rows, i] = face.outside_distance(feet[rows, i]) <= limits.margin
        score = np.where(valid, d, -np.inf)           # the face nearest the sensors
        best = np.argmax(score, axis=1)
        met = np.isfinite(score[np.arange(n), best])
        square = np.einsum("ni,ni->n", r_goals[:, :, 2], normals[best]) >= cos_tilt
        rows = np.flatnonzero(met & square)
        if not len(rows):
            return None
        spots_on = np.zeros((len(rows), 6))          # each spot's foot in its face's frame
        room = np.zeros(len(rows))                    # and its room on the face
        for f in set(best[rows].tolist()):
            mine = best[rows] == f
            spots_on[mine, :2] = faces[f].local_xy(feet[rows[mine], f])
            room[mine] = faces[f].room(feet[rows[mine], f])
        frames = sp.oplus(shape.face_frames[best[rows]], spots_on)
        xs, covs = sp.move_frames(hyp.x, hyp.cov, frames)
        return rows, xs, covs, _on_face(room, spans[rows], covs)
    if not len(shape.edges):
        return None
    points = shape.points @ r.T + p                                       # (E, 3) world
    directions = shape.directions @ r.T
    along_goal = r_goals[:, :, 0]                                          # (n, 3)
    middles = spots + along_goal * np.asarray(lengths, dtype=float)[:, None] / 2
    cosines = along_goal @ directions.T                                    # (n, E)
    along = np.einsum("ei,nei->ne", directions, middles[:, None] - points[None])
    off = middles[:, None] - points[None] - along[..., None] * directions[None]
    distance = np.linalg.norm(off, axis=2)
    square = r_goals[:, :, 2] @ (shape.followed @ r.T).T >= cos_tilt[:, None]  # (n, E)
    valid = ((np.abs(cosines) >= np.cos(MATCH_ANGLE)) & (along >= 0.0)
             & (along <= shape.lengths) & (distance <= limits.reach) & square)
    score = np.where(valid, -distance, -np.inf)       # the nearest
    best = np.argmax(score, axis=1)
    met = np.isfinite(score[np.arange(n), best])
    rows = np.flatnonzero(met & (np.abs(cosines[np.arange(n), best]) >= np.cos(USABLE_ANGLE)))
    if not len(rows):
        return None
    e = best[rows]
    # The edge's frame with x the goal's way, its origin at the foot of the goal's.
    feet = np.einsum("ri,ri->r", directions[e], spots[rows] - points[e])
    frames = sp.oplus(shape.crossed[e], np.column_stack([feet, np.zeros((len(rows), 5))]))
    turned = cosines[rows, e] < 0
    frames[turned] = sp.oplus(frames[turned], sp.HALF_TURN_Z)
    xs, covs = sp.move_frames(hyp.x, hyp.cov, frames)
    on = np.ones(len(rows))
    if insets is not None:             # the beams' circle on the face, at its face point
        points = (middles[rows] + r_goals[rows, :, 1] * np.asarray(insets, float)[rows, None]
                  - p) @ r
        room = np.zeros(len(rows))
        for f in set(shape.followed_faces[e].tolist()):
            mine = shape.followed_faces[e] == f
            room[mine] = faces[f].room(points[mine])
        on = _on_face(room, spans[rows], covs)
    return rows, xs, covs, on


def _on_face(room: np.ndarray, spans: np.ndarray, covs: np.ndarray) -> np.ndarray:
    """The chance that the beams' circle (radius ``spans / 2``, m) round a point with
    ``room`` (m) on a face lies on it, the point's place on the face normal with the
    predicted feature's in-plane standard deviation (its larger axis; ``covs``
    (n, 6, 6), Cov(e) in the feature's frame)."""
    std = np.sqrt(np.maximum(np.linalg.eigvalsh(covs[:, :2, :2])[:, -1], 1e-12))
    return ndtr((room - spans / 2) / std)


def _place(out: list, chance: np.ndarray, rows, xs: np.ndarray, covs: np.ndarray,
           on: np.ndarray) -> list:
    """``out`` with ``(xs[i], covs[i])`` at each of ``rows`` whose chance ``on[i]`` is at
    least CHANCE_FLOOR, and that chance in ``chance``."""
    keep = on >= CHANCE_FLOOR
    chance[rows[keep]] = on[keep]
    for k, x, cov in zip(rows[keep], xs[keep], covs[keep], strict=True):
        out[k] = (x, cov)
    return out


def miss_likelihood(chance, miss_rate: float):
    """The probability that a goal finds nothing under a hypothesis that gives it
    ``chance`` (scalar or array) of its feature there: not there, or there and missed
    with ``miss_rate``. The chooser's outcome model (april_recognition.choice) and the
    weight of a miss (april_recognition.evidence.weigh) are both this."""
    return 1.0 - (1.0 - miss_rate) * chance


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
