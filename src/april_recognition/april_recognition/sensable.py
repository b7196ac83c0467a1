"""What a sensing goal can look for, and what it would find (pure numpy; no rclpy).

The targets of a model (april_recognition.models) that the sensing strategies can sense:
spots on a face with room for the frontal pair's quarter turn, the convex edges a
crossing finds (april_recognition.models.findable, where it finds them) with their face
(``targets``, ``SensingLimits``), made once for a library (``Sensable``). A
``Candidate`` is one of them at the place a hypothesis predicts it in the world. For a
goal there, what a hypothesis (a model at a location) predicts the goal finds, as an
observation with its covariance (``predicted``, ``found_by``, the sensing ``noise``),
and whether the goal's beams would straddle a boundary of that hypothesis's model, where
a sensed plane is biased (``straddling``, every candidate of a decision at once, by ray
casting ``first_hits``). april_recognition.choice chooses among them.
"""

from dataclasses import dataclass, field
from functools import cache

import numpy as np
import shapely

import april_spmodel as sp
from april_recognition.models import findable, into_face, upper_face

#: The standard deviations of a sensed feature's differential location (m, rad) the
#: chooser expects: plane, edge, vertex (close to what the sensing server reports,
#: docs/sensing.md; april_recognition.synthetic draws from them).
SENSING_STD = {
    sp.PLANE: np.array([0.002, 0.002, 0.001, 0.005, 0.005, 0.005]),
    sp.EDGE: np.array([0.002, 0.001, 0.001, 0.002, 0.014, 0.015]),
    sp.VERTEX: np.array([0.0015, 0.0015, 0.0015, 0.0, 0.0, 0.0]),
}
#: A face whose outward normal, in the model frame, points further down than this (its z
#: below) is not sensed: the gripper cannot look up at it.
LOWEST_NORMAL_Z = -0.2
#: A feature of another hypothesis is the one a goal finds when its direction is within
#: this of the goal's (rad).
MATCH_ANGLE = np.radians(20.0)
#: Beams round the circle the frontal pair sweeps, for the straddle test.
RING = 12
#: Goal spots spread over each face.
SPOTS = 5


@dataclass(frozen=True)
class SensingLimits:
    """What the sensing strategies need of a feature (m), and how far they look for it.

    Attributes
    ----------
    pair_span : float
        Distance between the frontal pair's beams: a plane's spot needs half of it (and a
        margin) of face all round, for the quarter turn.
    end_margin : float
        An edge's points are sensed this far from its ends.
    face_inset : float
        An edge's face is sensed this far in from the edge.
    reach : float
        How far from the hypothesized spot, along its normal, a guarded approach finds a
        face, and how far from the hypothesized line a crossing finds an edge.
    plane_region : float
        The largest region side a plane goal asks for.
    margin : float
        Room kept from a face's boundary beyond what the beams need.
    step : float
        Surfaces under the pair's circle further apart than this along the approach are
        a step the fingers could come down on (the sensing's ``off_surface``).
    tilt : float
        The largest angle (rad) between a goal's normal and a face the strategies sense
        there: beyond it one frontal beam reads the standoff while the other reads past
        ``step`` from it, ``atan(step / pair_span)``, and the goal fails (not on one face).
    """

    pair_span: float = 0.072
    end_margin: float = 0.02
    face_inset: float = 0.055
    reach: float = 0.05
    plane_region: float = 0.10
    margin: float = 0.005
    step: float = 0.02
    tilt: float = float(np.arctan2(0.02, 0.072))

    @classmethod
    def from_settings(cls, settings, **values) -> "SensingLimits":
        """The limits of april_sensing.planning.Settings (the sensing server's)."""
        return cls(pair_span=settings.pair_span, end_margin=settings.end_margin,
                   face_inset=settings.face_inset,
                   reach=settings.search + settings.crossing_start,
                   step=settings.off_surface,
                   tilt=float(np.arctan2(settings.off_surface, settings.pair_span)), **values)


@dataclass(frozen=True)
class Target:
    """A model feature a sensing goal can be made for, in the model frame.

    ``frame`` (6,) is the goal's hypothesis frame in the model frame (m, rad), in the
    conventions of april_sensing.strategies (a plane: origin a spot on the face with room
    for the frontal pair, z the outward normal; an edge: origin at one end, x along it, z
    the normal of the face the sensors follow, y into that face); ``length`` the goal's
    (a plane's region side, an edge's length, m).
    """

    feature: str
    kind: int
    frame: np.ndarray = field(repr=False)
    length: float
    spot: int = 0

    @property
    def label(self) -> str:
        """``face_1`` or, for a face's other spots, ``face_1 (spot 2)``."""
        return self.feature if self.spot == 0 else f"{self.feature} (spot {self.spot})"


@dataclass(frozen=True)
class Candidate:
    """One sensing goal: a hypothesis's target at its predicted place in the world.

    ``x`` (6,) the goal frame in world (m, rad) and ``cov`` (6, 6) its Cov(e) from the
    hypothesis's location; ``gain`` what it is worth (april_recognition.choice); ``reason``
    says why, in words; ``label`` the feature and its spot.
    """

    model: str
    feature: str
    label: str
    kind: int
    x: np.ndarray = field(repr=False)
    cov: np.ndarray = field(repr=False)
    length: float
    gain: float
    reason: str


def spots(face, room: float, count: int = SPOTS, step: float = 0.005) -> list:
    """Up to ``count`` points of the face (model frame) with at least ``room`` (m) of face
    all round, spread over it: the roomiest first, then each the farthest from those
    chosen (on a grid of ``step`` m); each with its room, ``[(point (3,), room), ...]``."""
    r, o = face.frame[:3, :3], face.frame[:3, 3]
    ring = face.local_xy(face.polygon)
    lo, hi = ring.min(axis=0), ring.max(axis=0)
    u, v = np.meshgrid(np.arange(lo[0], hi[0] + step / 2, step),
                       np.arange(lo[1], hi[1] + step / 2, step), indexing="ij")
    grid = o + r[:, 0] * u.reshape(-1, 1) + r[:, 1] * v.reshape(-1, 1)
    rooms = face.room(grid)
    ok = np.flatnonzero(rooms >= room)
    if not len(ok):
        return []
    points = grid[ok]
    chosen = [int(np.argmax(rooms[ok]))]
    while len(chosen) < count:
        far = np.min(np.linalg.norm(points[:, None] - points[chosen][None], axis=2), axis=1)
        k = int(np.argmax(far))
        if far[k] < 2 * step:
            break
        chosen.append(k)
    return [(points[k], float(rooms[ok][k])) for k in chosen]


def targets(model, limits: SensingLimits) -> tuple:
    """The model's features the strategies can sense, resting on its base: its faces (not
    the base, not facing down) with room for the frontal pair, and its convex edges long
    enough for the pair within ``end_margin`` of each end, along a face the sensors can
    follow (the upper one) with room at ``face_inset`` from the edge."""
    m = model.model
    base = m.base_face
    half = limits.pair_span / 2 + limits.margin
    out = []
    for f in m.faces:
        if f is base or f.normal[2] < LOWEST_NORMAL_Z:
            continue
        for k, (spot, room) in enumerate(spots(f, half)):
            frame = sp.matrix_to_location(np.vstack([np.column_stack([f.frame[:3, :3],
                                                                      spot]),
                                                     [0.0, 0.0, 0.0, 1.0]]))
            out.append(Target(f.name, sp.PLANE, frame,
                              float(min(limits.plane_region, 2 * room)), k))
    need = limits.pair_span + 2 * limits.end_margin
    for e in m.edges:
        if not findable(e) or e.length < need:
            continue
        followed = upper_face(m, e)
        if followed is base or followed.normal[2] < LOWEST_NORMAL_Z:
            continue
        # Where the crossing finds it (the recognizer's edge, moved out by its offset),
        # from the end the face lies to the left of, seen from above.
        crossed = sp.location_to_matrix(model.features[model.index[e.name]].x)[:3, 3]
        x, y, z = e.direction, into_face(m, e), followed.normal
        a = crossed
        if np.cross(z, x) @ y < 0:                       # the face is on the other side
            a, x = crossed + e.length * x, -x
        mid = a + x * e.length / 2
        if followed.room(mid + limits.face_inset * y) < half:
            continue
        frame = sp.matrix_to_location(np.vstack([np.column_stack([x, y, z, a]),
                                                 [0.0, 0.0, 0.0, 1.0]]))
        out.append(Target(e.name, sp.EDGE, frame, float(e.length)))
    return tuple(out)


class Sensable:
    """What the sensing strategies can sense of every model of a library, made once with
    the library and the sensing limits (a model's targets depend on it alone).

    Parameters
    ----------
    models : dict
        ``name -> RecognitionModel`` (april_recognition.models.compile_library).
    limits : SensingLimits

    Attributes
    ----------
    targets : dict
        ``name -> tuple of Target`` (``targets``), in their fixed order.
    """

    def __init__(self, models: dict, limits: SensingLimits):
        self.models, self.limits = dict(models), limits
        self.targets = {name: targets(m, limits) for name, m in self.models.items()}


# -- predictions ----------------------------------------------------------------------------
def predicted(x_model, cov_model, frame) -> tuple:
    """A frame given in the model frame (``frame`` (6,)) at the model's location
    ``x_model`` (6,) with Cov(e) ``cov_model`` (6, 6), model frame: its location in the
    world and its Cov(e) in its own frame, ``(x (6,), cov (6, 6))``."""
    return sp.move_frame(x_model, cov_model, frame)


def noise(kind: int) -> np.ndarray:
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
    """

    normals: np.ndarray = field(repr=False)
    centroids: np.ndarray = field(repr=False)
    edges: np.ndarray = field(repr=False)
    crossed: np.ndarray = field(repr=False)
    points: np.ndarray = field(repr=False)
    directions: np.ndarray = field(repr=False)
    lengths: np.ndarray = field(repr=False)
    followed: np.ndarray = field(repr=False)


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
                   np.array([upper_face(m, m.edges[i]).normal for i in edges]).reshape(-1, 3))


def found_by(model, hyp, kind: int, goal_x: np.ndarray, length: float, limits):
    """What a goal at ``goal_x`` (world) finds on hypothesis ``hyp``'s object: the
    predicted feature ``(x (6,), cov (6, 6))`` in world, or None (``found_by_many`` for
    one goal)."""
    return found_by_many(model, hyp, kind, np.asarray(goal_x, dtype=float)[None], [length],
                         limits)[0]


def found_by_many(model, hyp, kind: int, goals: np.ndarray, lengths, limits) -> list:
    """What goals of one kind find on hypothesis ``hyp``'s object, each the predicted
    feature ``(x (6,), cov (6, 6))`` in world, or None.

    A plane goal meets the face of about its normal (within MATCH_ANGLE) that its spot
    projects into (within ``limits.margin``), within ``limits.reach`` along the normal:
    the one nearest the sensors; it finds that face if it is within ``limits.tilt`` of
    the goal's normal (tilted more, the goal fails: nothing found). An edge goal finds the
    findable edge of about its direction, where a crossing finds it, that the goal's
    middle is within ``limits.reach`` of and along, the nearest, if the face its crossing
    follows is within ``limits.tilt`` of the goal's normal.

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

    Returns
    -------
    list of (numpy.ndarray (6,), numpy.ndarray (6, 6)) or None, length n
    """
    goals = np.asarray(goals, dtype=float).reshape(-1, 6)
    n = len(goals)
    out = [None] * n
    if not n:
        return out
    t = sp.location_to_matrix(hyp.x)
    r, p = t[:3, :3], t[:3, 3]
    r_goals = sp.angles_to_rotation(goals[:, 3:])
    spots = goals[:, :3]
    shape = outline(model)
    faces = model.model.faces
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
        square = np.einsum("ni,ni->n", r_goals[:, :, 2], normals[best]) >= np.cos(limits.tilt)
        for k in np.flatnonzero(met & square):
            face = faces[best[k]]
            local = face.local_xy(feet[k, best[k]])
            out[k] = predicted(hyp.x, hyp.cov, sp.oplus(sp.matrix_to_location(face.frame),
                                                         [local[0], local[1], 0, 0, 0, 0]))
        return out
    if not len(shape.edges):
        return out
    points = shape.points @ r.T + p                                       # (E, 3) world
    directions = shape.directions @ r.T
    along_goal = r_goals[:, :, 0]                                          # (n, 3)
    middles = spots + along_goal * np.asarray(lengths, dtype=float)[:, None] / 2
    cosines = along_goal @ directions.T                                    # (n, E)
    along = np.einsum("ei,nei->ne", directions, middles[:, None] - points[None])
    off = middles[:, None] - points[None] - along[..., None] * directions[None]
    distance = np.linalg.norm(off, axis=2)
    square = r_goals[:, :, 2] @ (shape.followed @ r.T).T >= np.cos(limits.tilt)  # (n, E)
    valid = ((np.abs(cosines) >= np.cos(MATCH_ANGLE)) & (along >= 0.0)
             & (along <= shape.lengths) & (distance <= limits.reach) & square)
    score = np.where(valid, -distance, -np.inf)       # the nearest
    best = np.argmax(score, axis=1)
    for k in np.flatnonzero(np.isfinite(score[np.arange(n), best])):
        e = best[k]
        # The edge's frame with x the goal's way, its origin at the foot of the goal's.
        foot = float(directions[e] @ (spots[k] - points[e]))
        frame = sp.oplus(shape.crossed[e], [foot, 0, 0, 0, 0, 0])
        if cosines[k, e] < 0:
            frame = sp.oplus(frame, sp.HALF_TURN_Z)
        out[k] = predicted(hyp.x, hyp.cov, frame)
    return out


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


def beam_spots(kinds, goals: np.ndarray, lengths, limits) -> np.ndarray:
    """Where the frontal pair comes down for each goal (world, m), shape (n, 3): a plane
    goal's origin; an edge goal's face point, half its length along it and ``face_inset``
    into the face. ``goals`` (n, 6) in world (m, rad)."""
    goals = np.asarray(goals, dtype=float).reshape(-1, 6)
    out = goals[:, :3].copy()
    edges = np.flatnonzero(np.asarray(kinds) == sp.EDGE)
    for i in edges:
        out[i] = sp.oplus(goals[i], [lengths[i] / 2, limits.face_inset, 0, 0, 0, 0])[:3]
    return out


def straddles(model, hyp, kind: int, goal_x: np.ndarray, length: float, limits) -> bool:
    """Whether, on hypothesis ``hyp``'s object, the frontal pair would come down across a
    face's boundary at the goal's spot: ``straddling`` for one goal."""
    return bool(straddling(model, hyp, [kind], np.asarray(goal_x)[None], [length],
                           limits)[0])


def straddling(model, hyp, kinds, goals: np.ndarray, lengths, limits) -> np.ndarray:
    """Which goals' frontal pair, on hypothesis ``hyp``'s object, would come down across a
    face's boundary at the goal's spot (a plane's, or an edge's face point:
    ``beam_spots``): of the beams round the circle the pair sweeps in its quarter turn,
    some meet a surface within reach of the spot and others nothing, or neighbouring
    beams meet surfaces more than ``step`` apart (a step, not a slope). A finger beside a
    beam that sees the lower one could come down on the higher: such a goal is not sent.

    Parameters
    ----------
    model : april_recognition.models.RecognitionModel
        Hypothesis ``hyp``'s model.
    hyp : april_recognition.recognizer.Hypothesis
    kinds : sequence of int, length n
    goals : numpy.ndarray, shape (n, 6)
        The goals' frames in world (m, rad); their z is the approach's normal.
    lengths : sequence of float, length n
        The goals' lengths (m).
    limits : SensingLimits

    Returns
    -------
    numpy.ndarray, shape (n,), bool
    """
    goals = np.asarray(goals, dtype=float).reshape(-1, 6)
    n = len(goals)
    if not n:
        return np.zeros(0, dtype=bool)
    rotations = np.array([sp.angles_to_rotation(g[3:]) for g in goals])       # (n, 3, 3)
    normals = rotations[:, :, 2]
    spots_ = beam_spots(kinds, goals, lengths, limits)
    radius = limits.pair_span / 2 + limits.margin
    angles = np.linspace(0.0, 2 * np.pi, RING, endpoint=False)
    ring = (np.cos(angles)[None, :, None] * rotations[:, None, :, 0]
            + np.sin(angles)[None, :, None] * rotations[:, None, :, 1])        # (n, RING, 3)
    above = spots_ + 2 * limits.reach * normals                               # (n, 3)
    origins = np.concatenate([above[:, None], above[:, None] + radius * ring], axis=1)
    directions = np.repeat(-normals[:, None], RING + 1, axis=1)
    _, t = first_hits(model, hyp, origins.reshape(-1, 3), directions.reshape(-1, 3))
    t = t.reshape(n, RING + 1)
    near = np.abs(t - 2 * limits.reach) <= limits.reach      # within reach of the spot
    ring_t = t[:, 1:]
    with np.errstate(invalid="ignore"):
        step = np.abs(ring_t - np.roll(ring_t, 1, axis=1)).max(axis=1)
    # Nothing there is a clean miss; some beams on a surface and some past it, or a step
    # between neighbouring beams (a slope or a convex edge changes the depth smoothly).
    return near.any(axis=1) & (~near.all(axis=1) | (step > limits.step))
