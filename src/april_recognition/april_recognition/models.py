"""Object models as recognition sees them (pure numpy): features, pair values, symmetries.

A ``RecognitionModel`` is compiled once from an april_description Model. Its features are
the model's planes (faces), edges and vertices, each with its SPmodel frame in the model
frame (m, rad), kept in three arrays by kind so that a constraint between every pair of
features of two kinds is one numpy expression:

- plane-plane: the angle between the outward normals (rad, 0..pi) and, for parallel or
  opposite faces, the distance between their planes (m);
- edge-edge: the angle between the lines (0..pi/2) and, for parallel edges, their
  distance;
- edge-plane: the angle between the line and the normal (0..pi/2) and, for an edge
  parallel to the face, its signed distance from the face's plane (m, positive outside);
- vertex-plane: the vertex's signed distance from the plane; vertex-edge: its distance
  from the line; vertex-vertex: their distance.

The model's rotational symmetries (april_description.models.find_symmetries) act on the
features as permutations: two interpretations that one maps onto the other are one
physical answer.

An edge is where a guarded crossing finds it (``crossing_offset``): the sensors follow
the edge's upper face outwards and watch for the range to jump by the sensing's
``jump_threshold``. Past a box's edge the range jumps at once; past a chamfer's (an
interior angle of 135 deg) the face beyond slopes down, the range grows by
``tan(pi - angle)`` per metre out, and the crossing finds the edge ``jump / tan(pi -
angle)`` out across it (5 mm for a 45 deg chamfer and the 5 mm threshold; 4-6 mm measured
in the cell). A model compiled with the sensing's threshold (``crossing_jump``) has its
edges there, so that a sensed edge pairs with the model edge it is; edges flatter than
FLATTEST are not found at all (``findable``).
"""

from dataclasses import dataclass, field

import numpy as np

import april_spmodel as sp

KINDS = (sp.PLANE, sp.EDGE, sp.VERTEX)
#: Below this sine two directions count as parallel in a model (exact geometry).
PARALLEL_SINE = 1e-6
#: The largest interior angle (rad) of a convex edge a guarded crossing finds: past it the
#: face beyond falls away too gently (under 30 deg) for the range to jump near the edge.
FLATTEST = np.radians(150.0)


def upper_face(model, edge):
    """The face of ``edge`` (april_description Edge of ``model``) the sensors follow to
    cross it: the one whose outward normal points up most (model frame)."""
    return max((model.face(n) for n in edge.faces), key=lambda f: f.normal[2])


def into_face(model, edge) -> np.ndarray:
    """The unit direction (3,), model frame, square to ``edge`` in its upper face and into
    that face from the edge."""
    face = upper_face(model, edge)
    y = np.cross(face.normal, edge.direction)
    mid = (model.vertices[edge.a] + model.vertices[edge.b]) / 2
    return y if face.contains(mid + 0.005 * y) else -y


def findable(edge) -> bool:
    """Whether a guarded crossing finds ``edge``: convex, and no flatter than FLATTEST."""
    return edge.convex and edge.dihedral <= FLATTEST


def crossing_offset(edge, jump: float) -> float:
    """How far out across a findable ``edge``, along its upper face, a crossing that
    watches for a jump of ``jump`` (m) in the range finds it (m): 0 where the face beyond
    falls away at once (an interior angle of 90 deg or less), else ``jump / tan(pi -
    angle)``."""
    drop = np.pi - edge.dihedral
    return 0.0 if drop >= np.pi / 2 else float(jump / np.tan(drop))


@dataclass(frozen=True)
class ModelFeature:
    """One feature of a model, in the model frame.

    Attributes
    ----------
    name : str
        The library's name (``face_1``, ``edge_4_5``, ``vertex_2``).
    kind : int
        april_spmodel.PLANE, EDGE or VERTEX.
    x : numpy.ndarray, shape (6,)
        Its SPmodel frame (m, rad): a plane's z is its outward normal, its origin the
        face's centroid; an edge's x runs along it from its first vertex; a vertex's
        origin is the vertex.
    length : float
        An edge's length (m); 0 for the others.
    diameter : float
        A face's largest extent (m): the largest distance between two of its vertices.
    face : object
        The april_description Face of a plane (its polygon), else None.
    """

    name: str
    kind: int
    x: np.ndarray = field(repr=False)
    length: float = 0.0
    diameter: float = 0.0
    face: object = field(default=None, repr=False)


def _angles(a: np.ndarray, b: np.ndarray, lines: bool) -> np.ndarray:
    """Angles (rad) between every row of ``a`` (n, 3) and of ``b`` (m, 3) unit vectors;
    between lines (0..pi/2) when ``lines``."""
    c = np.clip(a @ b.T, -1.0, 1.0)
    return np.arccos(np.abs(c)) if lines else np.arccos(c)


class RecognitionModel:
    """One model compiled for recognition.

    Parameters
    ----------
    model : april_description.models.Model
    crossing_jump : float
        The sensing's ``jump_threshold`` (m): the edges are where a crossing finds them
        (``crossing_offset``); 0 puts them where the model has them.

    Attributes
    ----------
    name : str
    model : april_description.models.Model
    features : tuple of ModelFeature
        Planes first, then edges, then vertices; a feature's index is its place here.
    by_kind : dict
        ``kind -> numpy.ndarray`` of the indices of that kind's features.
    orbits : numpy.ndarray, shape (n,)
        Each feature's orbit under the symmetries: the smallest index it maps to.
    permutations : numpy.ndarray, shape (s, n)
        Where each symmetry takes each feature (the identity first).
    classes : numpy.ndarray, shape (n,)
        Each feature's class: the smallest index of the features that are one plane or
        one line (``geometric_classes``). No constraint between features, and no
        location, tells the features of a class apart: only their extents do (a face's
        polygon, an edge's length).
    """

    def __init__(self, model, crossing_jump: float = 0.0):
        self.name, self.model = model.name, model
        self.crossing_jump = float(crossing_jump)
        features = [ModelFeature(f.name, sp.PLANE, sp.matrix_to_location(f.frame),
                                 diameter=float(np.max(np.linalg.norm(
                                     f.polygon[:, None] - f.polygon[None], axis=2))),
                                 face=f) for f in model.faces]
        features += [ModelFeature(e.name, sp.EDGE, self._as_crossed(e), length=e.length)
                     for e in model.edges]
        features += [ModelFeature(v.name, sp.VERTEX, sp.matrix_to_location(v.frame))
                     for v in model.corners]
        self.features = tuple(features)
        self.index = {f.name: i for i, f in enumerate(features)}
        kinds = np.array([f.kind for f in features])
        self.by_kind = {k: np.flatnonzero(kinds == k) for k in KINDS}
        frames = np.array([sp.angles_to_rotation(f.x[3:]) for f in features])
        origins = np.array([f.x[:3] for f in features])
        self.axis = {sp.PLANE: frames[self.by_kind[sp.PLANE], :, 2],
                     sp.EDGE: frames[self.by_kind[sp.EDGE], :, 0]}
        self.origin = {k: origins[self.by_kind[k]] for k in KINDS}
        self.lengths = np.array([f.length for f in features])[self.by_kind[sp.EDGE]]
        self.diameters = np.array([f.diameter for f in features])[self.by_kind[sp.PLANE]]
        self.pairs = self._pair_values()
        self.permutations = self._permutations(model.symmetries)
        # The symmetries that keep the model standing on its base (turns about the model's
        # z axis): those that still apply when the object is known to rest on its base.
        self.upright = np.array([bool(np.allclose(s[:3, 2], [0.0, 0.0, 1.0], atol=1e-9)
                                      and abs(s[2, 3]) < 1e-9) for s in model.symmetries])
        #: Whether a half turn about the model's z axis is one of its upright symmetries:
        #: then the footprint's yaw and its half turn put it in one pose, not two.
        self.half_turn = bool(any(
            up and np.allclose(s[:3, :3], np.diag([-1.0, -1.0, 1.0]), atol=1e-9)
            for s, up in zip(model.symmetries, self.upright, strict=True)))
        self.orbits = self.permutations.min(axis=0)
        self.upright_orbits = self.permutations[self.upright].min(axis=0)
        self.classes = geometric_classes(self.features)

    def _as_crossed(self, edge) -> np.ndarray:
        """An edge's frame (6,), model frame, moved out across it by its crossing offset."""
        t = edge.frame.copy()
        if findable(edge) and self.crossing_jump > 0.0:
            t[:3, 3] -= crossing_offset(edge, self.crossing_jump) * into_face(self.model, edge)
        return sp.matrix_to_location(t)

    # -- pair values ------------------------------------------------------------------------
    def _pair_values(self) -> dict:
        """``(kind_a, kind_b) -> {constraint: (values, applies)}``: arrays over the pairs of
        features of the two kinds (rows kind_a, columns kind_b)."""
        n_p, u_e = self.axis[sp.PLANE], self.axis[sp.EDGE]
        o_p, o_e, o_v = (self.origin[k] for k in KINDS)
        out = {}
        angle = _angles(n_p, n_p, lines=False)
        parallel = np.abs(np.sin(angle)) < PARALLEL_SINE
        gap = np.abs(np.einsum("ik,ijk->ij", n_p, o_p[None, :] - o_p[:, None]))
        out[sp.PLANE, sp.PLANE] = {"angle": (angle, np.ones_like(parallel)),
                                   "distance": (gap, parallel)}
        angle = _angles(u_e, u_e, lines=True)
        parallel = angle < PARALLEL_SINE
        w = o_e[None, :] - o_e[:, None]                       # (i, j, 3): from i to j
        along = np.einsum("ik,ijk->ij", u_e, w)
        gap = np.sqrt(np.maximum(np.einsum("ijk,ijk->ij", w, w) - along**2, 0.0))
        out[sp.EDGE, sp.EDGE] = {"angle": (angle, np.ones_like(parallel)),
                                 "distance": (gap, parallel)}
        angle = _angles(u_e, n_p, lines=True)                 # edge rows, plane columns
        parallel = np.abs(angle - np.pi / 2) < PARALLEL_SINE
        signed = np.einsum("jk,ijk->ij", n_p, o_e[:, None] - o_p[None, :])
        out[sp.EDGE, sp.PLANE] = {"angle": (angle, np.ones_like(parallel)),
                                  "signed distance": (signed, parallel)}
        signed = np.einsum("jk,ijk->ij", n_p, o_v[:, None] - o_p[None, :])
        out[sp.VERTEX, sp.PLANE] = {"signed distance": (signed, np.ones_like(signed, bool))}
        w = o_v[:, None] - o_e[None, :]                       # vertex rows, edge columns
        along = np.einsum("jk,ijk->ij", u_e, w)
        gap = np.sqrt(np.maximum(np.einsum("ijk,ijk->ij", w, w) - along**2, 0.0))
        out[sp.VERTEX, sp.EDGE] = {"distance": (gap, np.ones_like(gap, bool))}
        gap = np.linalg.norm(o_v[:, None] - o_v[None, :], axis=2)
        out[sp.VERTEX, sp.VERTEX] = {"distance": (gap, np.ones_like(gap, bool))}
        return out

    # -- symmetries -------------------------------------------------------------------------
    def _permutations(self, symmetries) -> np.ndarray:
        """Where each symmetry takes each feature, shape (len(symmetries), n)."""
        m = self.model
        perms = []
        for t in symmetries:
            mapped = m.vertices @ t[:3, :3].T + t[:3, 3]
            image = np.argmin(np.linalg.norm(mapped[:, None] - m.vertices[None], axis=2),
                              axis=1)
            names = {}
            for f in m.faces:
                target = {int(image[i]) for i in f.vertices}
                names[f.name] = next(g.name for g in m.faces if set(g.vertices) == target)
            for e in m.edges:
                a, b = sorted((int(image[e.a]), int(image[e.b])))
                names[e.name] = f"edge_{a}_{b}"
            for v in m.corners:
                names[v.name] = f"vertex_{int(image[v.index])}"
            perms.append([self.index[names[f.name]] for f in self.features])
        return np.array(perms, dtype=int).reshape(len(perms), len(self.features))

    def canonical(self, pairing: tuple, upright: bool = False) -> tuple:
        """The smallest image of an interpretation (a model feature index or None per sensed
        feature) under the symmetries (those that keep the model on its base, with
        ``upright``): equal for two that are one physical answer."""
        perms = self.permutations[self.upright] if upright else self.permutations
        return min(tuple(-1 if a is None else int(perm[a]) for a in pairing)
                   for perm in perms)


def geometric_classes(features, tolerance: float = 1e-9) -> np.ndarray:
    """Which features are one plane or one line: coplanar faces with one outward normal,
    collinear edges (either way along their line); every vertex is its own.

    Parameters
    ----------
    features : sequence of ModelFeature
        Model frame (m, rad).
    tolerance : float
        Below this a direction's difference (a sine, or a unit vector's) and an offset's
        (m) are none.

    Returns
    -------
    numpy.ndarray of int, shape (n,)
        For each feature, the smallest index of its class (its own for a feature alone).
    """
    out = np.arange(len(features))
    lines = {}                                 # kind -> [(direction, offset, index)]
    for k, f in enumerate(features):
        if f.kind == sp.VERTEX:
            continue
        r = sp.angles_to_rotation(f.x[3:])
        o = f.x[:3]
        if f.kind == sp.PLANE:
            d, offset = r[:, 2], np.array([r[:, 2] @ o])
        else:
            d = r[:, 0]
            offset = o - (o @ d) * d                # the line's point nearest the origin
        for d_other, offset_other, j in lines.setdefault(f.kind, []):
            same = np.linalg.norm(d - d_other) < tolerance or (
                f.kind == sp.EDGE and np.linalg.norm(d + d_other) < tolerance)
            if same and np.linalg.norm(offset - offset_other) < tolerance:
                out[k] = j
                break
        else:
            lines[f.kind].append((d, offset, k))
    return out


def compile_library(library, crossing_jump: float = 0.0) -> dict:
    """``name -> RecognitionModel`` for every model of an april_description ModelLibrary,
    its edges where a crossing watching for ``crossing_jump`` (m) finds them."""
    return {name: RecognitionModel(library[name], crossing_jump) for name in library.names()}
