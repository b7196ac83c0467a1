"""What a sensing goal would find on a hypothesis (pure numpy; no rclpy).

For a goal (april_recognition.sensable: a target at the place a hypothesis predicts it),
what another hypothesis (a model at a location) predicts the goal finds, as an
observation with its covariance (``predicted``, ``found_by``, ``found_by_many``, the
sensing ``noise``), with its chance, and that of its passing the sensing's test of the
hypothesis (``gate_chances``). Whether the goal's beams would straddle a boundary of that
hypothesis's model is april_recognition.straddle's. A model's faces and findable edges
are read as arrays (``outline``), made once per model.
"""

from dataclasses import dataclass, field
from functools import cache

import numpy as np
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
