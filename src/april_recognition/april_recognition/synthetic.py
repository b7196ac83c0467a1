"""Synthetic sensed features of a model at a pose, for tests and benchmarks (pure numpy).

A feature of the model, placed in the world by the object's location, is observed as the
sensing strategies would report it: its frame moved along its free components (a plane's
origin somewhere on the face and turned about its normal, an edge's origin somewhere on
it and either way along it), then perturbed by a draw of its covariance (``x (+) e``,
``e ~ N(0, Cov)``). A plane comes with support points on its face; an edge with a sensed
length, a part of its own.

``measured_footprint`` draws the fixed vision's footprint of a model at a pose.
``held_out_case`` draws a whole query of one model on the table, as the ``recognize``
command takes one: every face but the base and a few edges, no footprint.

``SensingOracle`` answers a recognition's sensing goals (april_recognition.loop) without a
simulator: what the goal would find on the true object, so observed, or nothing.
"""

import numpy as np

import april_spmodel as sp
from april_description.footprints import footprint_area_std
from april_recognition.loop import SensingEnd
from april_recognition.models import findable
from april_recognition.predictions import SENSING_STD, found_by, gate_distances, gate_limit
from april_recognition.recognizer import Hypothesis
from april_recognition.sensed import SensedFeature, footprint
from april_sensing.observations import NOT_FOUND

#: Standard deviations of a sensed feature's differential location (m, rad): the ones the
#: choice of what to sense expects (april_recognition.predictions.SENSING_STD).
STD = SENSING_STD


#: The fixed vision's covariance of a footprint's (x, y, yaw) (m^2, rad^2) and the
#: standard deviation of its measured length and width (m): april_sim's default scene's.
FOOTPRINT_COV = np.diag([0.005**2, 0.005**2, np.radians(2.0) ** 2])
SIZE_STD = 0.005


def measured_footprint(model, pose, rng, cov=FOOTPRINT_COV, size_std=None):
    """The fixed vision's footprint of a RecognitionModel at ``pose`` (6,), world: its
    centre and its yaw modulo a half turn with ``cov``'s noise and, with ``size_std``
    (m), its length, width and area measured with that noise (as april_sim.vision draws
    them); without, its size unknown. An april_recognition.sensed.Footprint."""
    m = model.model
    centre = sp.oplus(pose, np.r_[m.footprint_origin, 0.0, 0, 0, 0])[:2]
    noise = rng.multivariate_normal(np.zeros(3), cov)
    yaw = (pose[5] + noise[2] + np.pi / 2) % np.pi - np.pi / 2
    if size_std is None:
        return footprint(centre[0] + noise[0], centre[1] + noise[1], yaw, cov)
    size = m.footprint_size + rng.normal(0.0, size_std, 2)
    area = m.footprint_area + rng.normal(0.0, footprint_area_std(m.footprint_size, size_std))
    return footprint(centre[0] + noise[0], centre[1] + noise[1], yaw, cov, size=size,
                     size_std=size_std, area=area)


def random_resting_pose(rng, x=(0.5, 0.8), y=(-0.25, 0.25), height=0.20,
                        support=None) -> np.ndarray:
    """A model frame resting on a table at ``height`` (m), at a random x, y and yaw; with
    ``support`` (april_recognition.sensed.Support), its height and tilt drawn from that
    support's standard deviations, so that the support is a measurement with that error."""
    pose = np.array([rng.uniform(*x), rng.uniform(*y), height, 0.0, 0.0,
                     rng.uniform(-np.pi, np.pi)])
    if support is not None:
        pose[2] = support.height + rng.normal(0.0, support.height_std)
        pose[3:5] = rng.normal(0.0, support.tilt_std, 2)
    return pose


def observe(model, name: str, pose, rng, std=None, fraction=(0.6, 1.0),
            ident: str = "") -> SensedFeature:
    """One feature ``name`` of a RecognitionModel at ``pose`` (x_WM, (6,)), observed.

    ``std`` overrides the kind's standard deviations (6,); ``fraction`` is the range of the
    part of an edge its sensed length covers.
    """
    f = model.features[model.index[name]]
    std = STD[f.kind] if std is None else np.asarray(std, dtype=float)
    cov = np.diag(std**2)
    frame = sp.oplus(pose, f.x)
    points = np.zeros((0, 3))
    length = 0.0
    if f.kind == sp.PLANE:
        local = _points_on_face(f.face, rng, 4)          # model frame, on the face
        t = sp.location_to_matrix(pose)
        points = local @ t[:3, :3].T + t[:3, 3]
        in_plane = sp.oplus(sp.ominus(sp.oplus(pose, f.x)), np.r_[points[0], 0, 0, 0])[:3]
        frame = sp.oplus(frame, [in_plane[0], in_plane[1], 0.0, 0.0, 0.0,
                                 rng.uniform(-np.pi, np.pi)])
    elif f.kind == sp.EDGE:
        part = rng.uniform(*fraction) * f.length
        start = rng.uniform(0.0, f.length - part)
        frame = sp.oplus(frame, [start, 0.0, 0.0, rng.uniform(-np.pi, np.pi), 0.0, 0.0])
        if rng.random() < 0.5:
            frame = sp.oplus(frame, [part, 0.0, 0.0, 0.0, 0.0, np.pi])
        length = part
    elif f.kind == sp.VERTEX:
        frame = sp.oplus(frame, [0.0, 0.0, 0.0, *rng.uniform(-np.pi, np.pi, 3)])
    e = rng.normal(0.0, 1.0, 6) * std
    free = np.ones(6, bool)
    free[list(sp.BOUND_COMPONENTS[f.kind])] = False
    e[free] = 0.0                          # the free components are the choice above
    cov[np.ix_(free, free)] = np.diag(np.where(std[free] > 0, std[free], 0.1) ** 2)
    if f.kind == sp.EDGE and length:
        length = max(length + rng.normal(0.0, np.sqrt(2) * std[1]), 1e-3)
    return SensedFeature(f.kind, sp.oplus(frame, e), cov, length, points, ident)


def spurious_plane(rng, centre, ident: str = "") -> SensedFeature:
    """A plane that belongs to no model feature: somewhere within 0.3 m of ``centre``
    (3,), tilted at random, with a plane's covariance."""
    normal = rng.normal(size=3)
    normal[2] = abs(normal[2])
    angles = sp.rotation_to_angles(_frame_with_z(normal / np.linalg.norm(normal)))
    x = np.r_[np.asarray(centre) + rng.uniform(-0.3, 0.3, 3), angles]
    return SensedFeature(sp.PLANE, x, np.diag(STD[sp.PLANE] ** 2), 0.0, np.zeros((0, 3)),
                         ident)


def held_out_case(model, rng, support, spurious: bool = False, edges: int = 3) -> tuple:
    """A query of ``model`` (RecognitionModel) resting on ``support``
    (april_recognition.sensed.Support), as a whole sensing of it would give it: every face
    but the base, then ``edges`` of the edges a crossing finds off the base
    (april_recognition.models.findable), each kind in a random order, each observed with
    the noise of ``STD``; a spurious plane among them, anywhere, when ``spurious``. No
    footprint: the object may be anywhere on the support.

    Parameters
    ----------
    model : april_recognition.models.RecognitionModel
    rng : numpy.random.Generator
    support : april_recognition.sensed.Support
        The support's height (m) is the pose's, drawn with its standard deviations
        (``random_resting_pose``), so that the support is a measurement with that error.
    spurious : bool
    edges : int
        At most that many edges (fewer when the model has fewer).

    Returns
    -------
    sensed : list of april_recognition.sensed.SensedFeature
        World frame.
    pose : numpy.ndarray, shape (6,)
        The true model frame in world (m, rad).
    """
    pose = random_resting_pose(rng, support=support)
    base = model.model.base_face
    on_base = set(base.vertices)
    faces = [f.name for f in model.model.faces if f is not base]
    crossed = [e.name for e in model.model.edges
               if findable(e) and not {e.a, e.b} <= on_base]
    names = list(rng.permutation(faces)) + list(rng.permutation(crossed)[:edges])
    sensed = [observe(model, str(n), pose, rng) for n in names]
    if spurious:
        sensed.insert(int(rng.integers(len(sensed) + 1)), spurious_plane(rng, pose[:3]))
    return sensed, pose


def _frame_with_z(z: np.ndarray) -> np.ndarray:
    a = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = a - (a @ z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _points_on_face(face, rng, count: int) -> np.ndarray:
    """``count`` points spread over a face (model frame): towards its corners, 85 % of
    the way from the centroid, as a sensing of the whole face would put them; a random
    point inside it where that falls off a non-convex face."""
    centre = face.polygon.mean(axis=0)
    corners = face.polygon[rng.permutation(len(face.polygon))]
    out = []
    for k in range(count):
        p = centre + 0.85 * (corners[k % len(corners)] - centre)
        while not face.contains(p):
            a, b = rng.choice(len(face.polygon), 2, replace=False)
            w = rng.dirichlet([1.0, 1.0, 1.0])
            p = centre + 0.8 * (w[0] * centre + w[1] * face.polygon[a]
                                + w[2] * face.polygon[b] - centre)
        out.append(p)
    return np.array(out)


class SensingOracle:
    """Sensing goals answered on the true object without a simulator: the feature a goal
    finds on the exact model at ``pose`` (april_recognition.predictions.found_by, where the
    strategies would find it), observed with the sensing noise (``STD``), or nothing; a
    feature sensed outside the goal's gate is refused as the sensing server refuses it
    (NOT_FOUND, the feature returned).

    Parameters
    ----------
    model : april_recognition.models.RecognitionModel
        The true object's model.
    pose : numpy.ndarray, shape (6,)
        Its model frame in world (m, rad).
    limits : april_recognition.sensable.SensingLimits
    rng : numpy.random.Generator
    """

    def __init__(self, model, pose, limits, rng):
        self.model, self.limits, self.rng = model, limits, rng
        self.truth = Hypothesis(model.name, np.asarray(pose, dtype=float), np.eye(6) * 1e-12,
                                (), 0.0)

    def __call__(self, request) -> SensingEnd:
        """How the goal of ``request`` (april_recognition.loop.GoalRequest) ends."""
        c = request.candidate
        return self.sense(c.kind, c.x, c.length, c.span, c.cov)

    def sense(self, kind: int, x, length: float, span: float | None = None,
              cov=None) -> SensingEnd:
        """How a goal for a feature of ``kind`` hypothesized at ``x`` (6,) (world, m,
        rad) with Cov(e) ``cov`` (6, 6; optional), of ``length`` (m), sensed with the pair
        ``span`` apart (m; default the limits' ``pair_span``), ends. With ``cov``, a
        feature sensed outside the sensing's gate against the goal is not the one
        hypothesized (april_sensing.runner): NOT_FOUND, the feature returned."""
        x = np.asarray(x, dtype=float)
        found = found_by(self.model, self.truth, kind, x, length, self.limits, span)
        if found is None:
            return SensingEnd(NOT_FOUND, f"{NOT_FOUND}: no {sp.KIND_NAMES[kind]} where "
                                         "hypothesized")
        std = STD[kind]
        e = self.rng.normal(0.0, 1.0, 6) * std
        e[[i for i in range(6) if i not in sp.BOUND_COMPONENTS[kind]]] = 0.0
        feature = SensedFeature(kind, sp.oplus(found[0], e), np.diag(std**2))
        if cov is not None:
            d2 = gate_distances(kind, x[None], np.asarray(cov, dtype=float)[None],
                                np.asarray(feature.x)[None])
            gate = gate_limit(kind)
            if d2[0] > gate:
                return SensingEnd(NOT_FOUND, f"{NOT_FOUND}: the {sp.KIND_NAMES[kind]} "
                                             "sensed is not the one hypothesized: squared "
                                             f"Mahalanobis distance {d2[0]:.1f} over the "
                                             f"gate {gate:.1f}", feature)
        return SensingEnd("", f"{sp.KIND_NAMES[kind]} sensed", feature)


class SceneOracle:
    """Sensing goals answered on a scene's true objects without a simulator: each
    object's SensingOracle, the goal finding what the first object along its approach
    has there (of those whose feature the goal finds, the one farthest out along the
    goal's normal: where the beams come down first), or nothing.

    Parameters
    ----------
    oracles : sequence of SensingOracle
        One per true object (their noise draws from each one's generator).
    """

    def __init__(self, oracles):
        self.oracles = list(oracles)

    def __call__(self, request) -> SensingEnd:
        c = request.candidate
        return self.sense(c.kind, c.x, c.length, c.span, c.cov)

    def sense(self, kind: int, x, length: float, span: float | None = None,
              cov=None) -> SensingEnd:
        """As SensingOracle.sense, on the object met first."""
        x = np.asarray(x, dtype=float)
        normal = sp.angles_to_rotation(x[3:])[:, 2]
        best, out = None, None
        for oracle in self.oracles:
            found = found_by(oracle.model, oracle.truth, kind, x, length, oracle.limits, span)
            if found is not None and (best is None or (found[0][:3] - x[:3]) @ normal > best):
                best, out = (found[0][:3] - x[:3]) @ normal, oracle
        if out is None:
            return SensingEnd(NOT_FOUND, f"{NOT_FOUND}: no {sp.KIND_NAMES[kind]} where "
                                         "hypothesized")
        return out.sense(kind, x, length, span, cov)
