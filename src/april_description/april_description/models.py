"""The object model library: polyhedra as vertices and faces, read from YAML (pure numpy).

The simulator builds its objects from this library and recognition matches sensed features
against it: one source of truth, ``config/models.yaml`` of this package.

A model is written in its own frame (m): z up, the object resting on ``z = 0``. Each face
lists its vertex indices counter-clockwise seen from outside, so its normal, by the right
hand rule, points out. The loader checks that the faces close the solid (every edge is
shared by exactly two faces, in opposite directions), that each face is planar and
simple, that no two faces sharing an edge are coplanar, and that the solid rests on
``z = 0`` with a base face there.

Derived here, once, for every model: its features in the SPmodel conventions (frames in
the model frame, m): faces as plane frames (z along the outward normal) with their
polygons; edges with their two faces, length, dihedral angle and an edge frame (x along
the edge); vertices with their edges and faces (a vertex frame has the model's axes:
its orientation is free). Also the triangles of a mesh, the footprint the fixed 2D vision
sees (centroid of the base face), and the model's rotational symmetries: the rigid
motions that map the solid onto itself, so that recognition reports one physical answer
once.
"""

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import shapely

from april_description.config_file import Section, load_yaml, share_file

PLANARITY_TOLERANCE = 1e-6  # m
BASE_TOLERANCE = 1e-9  # m
COPLANAR_TOLERANCE = 1e-6  # rad


@dataclass(frozen=True)
class Face:
    """A planar face. ``frame`` (4, 4): origin at the face centroid, z along the outward
    normal, x along the face's first edge, in the model frame (m). ``polygon`` (n, 3): its
    vertices, counter-clockwise seen from outside (m)."""

    name: str
    vertices: tuple
    normal: np.ndarray = field(repr=False)
    centroid: np.ndarray = field(repr=False)
    area: float
    frame: np.ndarray = field(repr=False)
    polygon: np.ndarray = field(repr=False)

    @cached_property
    def outline(self) -> shapely.Polygon:
        """The face's polygon in its own frame's x, y (m): made once, prepared for the
        vectorized point tests."""
        ring = (self.polygon - self.frame[:3, 3]) @ self.frame[:3, :3]
        outline = shapely.Polygon(ring[:, :2])
        shapely.prepare(outline)
        return outline

    def local_xy(self, points) -> np.ndarray:
        """``points`` (n, 3) or (3,), model frame (m), projected on the face's plane: their
        x, y in the face's frame (m), shape (n, 2) or (2,)."""
        p = np.asarray(points, dtype=float)
        return ((p - self.frame[:3, 3]) @ self.frame[:3, :3])[..., :2]

    def contains(self, point, tolerance: float = 0.0):
        """Whether ``point`` ((3,) or (n, 3), model frame, m), projected on the face's
        plane, lies in its polygon or within ``tolerance`` (m) of it: a bool, or (n,)."""
        return self.outside_distance(point) <= tolerance

    def outside_distance(self, point):
        """How far (m) ``point``'s projection on the face's plane lies outside its polygon
        (0 inside and on it): a float for a (3,) point, (n,) for (n, 3)."""
        d = np.maximum(-self.room(point), 0.0)
        return float(d) if d.ndim == 0 else d

    def room(self, point):
        """The signed distance (m) of ``point``'s projection on the face's plane from the
        polygon's boundary: positive inside (the room it has all round), negative outside
        (a float for a (3,) point, (n,) for (n, 3))."""
        xy = self.local_xy(point)
        flat = xy.reshape(-1, 2)
        inside = shapely.contains_xy(self.outline, flat[:, 0], flat[:, 1])
        d = shapely.distance(self.outline.exterior, shapely.points(flat))
        out = np.where(inside, d, -d)
        return out.reshape(xy.shape[:-1]) if xy.ndim > 1 else out[0]


@dataclass(frozen=True)
class Edge:
    """An edge between vertices ``a < b`` and the two faces that meet there.

    ``dihedral`` is the interior angle between the faces (rad): pi/2 for a box's edges,
    more than pi for a concave (re-entrant) edge.
    """

    name: str
    a: int
    b: int
    faces: tuple
    length: float
    direction: np.ndarray = field(repr=False)
    dihedral: float
    frame: np.ndarray = field(repr=False)

    @property
    def convex(self) -> bool:
        return self.dihedral < np.pi


@dataclass(frozen=True)
class Vertex:
    """A vertex, ``position`` (3,) in the model frame (m), with the edges and faces that
    meet there. ``frame`` (4, 4): origin at the vertex, the model's axes."""

    name: str
    index: int
    position: np.ndarray = field(repr=False)
    edges: tuple
    faces: tuple

    @property
    def frame(self) -> np.ndarray:
        t = np.eye(4)
        t[:3, 3] = self.position
        return t


@dataclass(frozen=True)
class Model:
    """One polyhedral object model (model frame, m)."""

    name: str
    description: str
    reflectance: float
    vertices: np.ndarray = field(repr=False)
    faces: tuple
    edges: tuple
    triangles: np.ndarray = field(repr=False)
    footprint_origin: np.ndarray = field(repr=False)
    corners: tuple = ()
    symmetries: tuple = field(default=(), repr=False)

    @property
    def height(self) -> float:
        return float(self.vertices[:, 2].max())

    @property
    def base_outline(self) -> np.ndarray:
        """The base face's vertices in order round it, model frame x and y (m), (n, 2)."""
        return self.vertices[list(self.base_face.vertices)][:, :2]

    @property
    def footprint_size(self) -> np.ndarray:
        """The base's extent along the model frame's x and y (m), shape (2,): what the
        fixed vision sees of the footprint's length and width."""
        base = self.base_outline
        return base.max(axis=0) - base.min(axis=0)

    @property
    def footprint_area(self) -> float:
        """The base's area (m^2): what the fixed vision sees of the footprint's area."""
        return float(self.base_face.area)

    @property
    def base_face(self) -> Face:
        """The face the model rests on: in z = 0, normal along -z."""
        return next(f for f in self.faces if _is_base(f))

    def face(self, name: str) -> Face:
        for f in self.faces:
            if f.name == name:
                return f
        raise ValueError(f"model {self.name!r} has no face {name!r}")

    @property
    def volume(self) -> float:
        """The solid's volume (m^3), from its mesh (divergence theorem)."""
        tri = self.vertices[self.triangles]
        return float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum()
                     / 6.0)


@dataclass(frozen=True)
class ModelLibrary:
    """All models of a library file, by name."""

    models: dict
    file: str

    def __getitem__(self, name: str) -> Model:
        try:
            return self.models[name]
        except KeyError:
            raise ValueError(
                f"unknown model {name!r} (the library {self.file} has "
                f"{', '.join(sorted(self.models))})"
            ) from None

    def __contains__(self, name) -> bool:
        return name in self.models

    def names(self) -> list:
        return sorted(self.models)


def _is_base(face: Face) -> bool:
    return face.normal[2] < -1 + 1e-9 and abs(face.centroid[2]) < BASE_TOLERANCE


def _newell_normal(points: np.ndarray) -> np.ndarray:
    """Area-weighted normal of a polygon (right hand rule over its vertex order)."""
    nxt = np.roll(points, -1, axis=0)
    return 0.5 * np.cross(points, nxt).sum(axis=0)


def _in_triangle(p, a, b, c) -> bool:
    def side(u, v, w):
        return (v[0] - u[0]) * (w[1] - u[1]) - (v[1] - u[1]) * (w[0] - u[0])

    return side(a, b, p) >= 0 and side(b, c, p) >= 0 and side(c, a, p) >= 0


def triangulate_polygon(points_2d: np.ndarray) -> list:
    """Ear-clipping triangulation of a simple counter-clockwise polygon.

    Parameters
    ----------
    points_2d : numpy.ndarray, shape (n, 2)
        The polygon's vertices, counter-clockwise, no repeats.

    Returns
    -------
    list of tuple
        ``n - 2`` triangles as index triples into ``points_2d``, counter-clockwise.

    Raises
    ------
    ValueError
        The polygon is not simple (no ear can be cut).
    """
    index = list(range(len(points_2d)))
    triangles = []
    while len(index) > 3:
        for k in range(len(index)):
            i0, i1, i2 = index[k - 1], index[k], index[(k + 1) % len(index)]
            a, b, c = points_2d[i0], points_2d[i1], points_2d[i2]
            cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
            if cross <= 1e-14:
                continue
            others = (points_2d[j] for j in index if j not in (i0, i1, i2))
            if any(_in_triangle(p, a, b, c) for p in others):
                continue
            triangles.append((i0, i1, i2))
            del index[k]
            break
        else:
            raise ValueError("the face is not a simple polygon")
    triangles.append(tuple(index))
    return triangles


def _edge_frame(origin, direction, normals_sum) -> np.ndarray:
    """An edge frame: origin at ``origin``, x along ``direction``, z along the sum of the
    two faces' outward normals made normal to x (the frame's roll is the edge's free
    degree: any z normal to x would do; this one is the same for every copy)."""
    z = normals_sum - (normals_sum @ direction) * direction
    z /= np.linalg.norm(z)
    t = np.eye(4)
    t[:3, :3] = np.column_stack([direction, np.cross(z, direction), z])
    t[:3, 3] = origin
    return t


#: Largest misfit (m) of a vertex mapped by a symmetry onto another one.
SYMMETRY_TOLERANCE = 1e-7


def find_symmetries(vertices: np.ndarray, faces) -> tuple:
    """The proper rigid motions that map a solid onto itself, identity first.

    A candidate maps three vertices that span the solid (the first, the farthest from it,
    the farthest from their line) onto any three with the same distances between them; it
    is a symmetry if it maps every vertex onto a vertex and every face onto a face.

    Parameters
    ----------
    vertices : numpy.ndarray, shape (n, 3)
        Model frame (m).
    faces : sequence of sequences of int
        Each face's vertex indices.

    Returns
    -------
    tuple of numpy.ndarray, shape (4, 4)
        Homogeneous transforms T with ``T v`` a vertex for every vertex ``v``.
    """
    v = np.asarray(vertices, dtype=float)
    i0 = 0
    i1 = int(np.argmax(np.linalg.norm(v - v[i0], axis=1)))
    line = v[i1] - v[i0]
    off = np.linalg.norm(np.cross(v - v[i0], line), axis=1)
    i2 = int(np.argmax(off))
    ref = v[[i0, i1, i2]]
    dist = np.linalg.norm(v[:, None] - v[None], axis=2)
    face_sets = {frozenset(f) for f in faces}
    found = [np.eye(4)]
    n = len(v)
    for j0 in range(n):
        for j1 in range(n):
            if abs(dist[j0, j1] - dist[i0, i1]) > SYMMETRY_TOLERANCE:
                continue
            for j2 in range(n):
                if (abs(dist[j0, j2] - dist[i0, i2]) > SYMMETRY_TOLERANCE
                        or abs(dist[j1, j2] - dist[i1, i2]) > SYMMETRY_TOLERANCE):
                    continue
                t = _kabsch(ref, v[[j0, j1, j2]])
                if t is None or any(np.allclose(t, other, atol=1e-9) for other in found):
                    continue
                mapped = v @ t[:3, :3].T + t[:3, 3]
                images = np.argmin(np.linalg.norm(mapped[:, None] - v[None], axis=2), axis=1)
                if (np.max(np.linalg.norm(mapped - v[images], axis=1)) > SYMMETRY_TOLERANCE
                        or len(set(images.tolist())) != n):
                    continue
                if all(frozenset(int(images[i]) for i in f) in face_sets for f in faces):
                    found.append(t)
    return tuple(found)


def _kabsch(source: np.ndarray, target: np.ndarray):
    """The proper rigid motion taking points ``source`` (k, 3) onto ``target``, or None if
    only a reflection does."""
    cs, ct = source.mean(axis=0), target.mean(axis=0)
    u, _, vt = np.linalg.svd((source - cs).T @ (target - ct))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    if np.linalg.det(r) < 0 or not np.allclose((source - cs) @ r.T, target - ct, atol=1e-7):
        return None
    t = np.eye(4)
    t[:3, :3] = r
    t[:3, 3] = ct - r @ cs
    return t


def _face_frame(points: np.ndarray, normal: np.ndarray, centroid: np.ndarray) -> np.ndarray:
    x = points[1] - points[0]
    x = x - normal * (x @ normal)
    x /= np.linalg.norm(x)
    t = np.eye(4)
    t[:3, :3] = np.column_stack([x, np.cross(normal, x), normal])
    t[:3, 3] = centroid
    return t


def _polygon_centroid(points: np.ndarray, frame: np.ndarray) -> tuple:
    """Area and area centroid of a planar polygon given its frame (z = normal)."""
    local = (points - frame[:3, 3]) @ frame[:3, :3]
    x, y = local[:, 0], local[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = 0.5 * cross.sum()
    cx = ((x + xn) * cross).sum() / (6 * area)
    cy = ((y + yn) * cross).sum() / (6 * area)
    return area, frame[:3, 3] + frame[:3, :3] @ np.array([cx, cy, 0.0])


def _build_model(name: str, m: Section) -> Model:
    description = m.string("description") if m.has("description") else ""
    reflectance = m.number("reflectance", 0.8, low=0.0, high=1.0, low_open=True)
    raw_vertices = m.sequence("vertices")
    if len(raw_vertices) < 4:
        m.fail(f"a solid needs at least 4 vertices, got {len(raw_vertices)}", "vertices")
    vertices = np.array([m.check_vector(v, f"vertices[{i}]", 3)
                         for i, v in enumerate(raw_vertices)])
    raw_faces = m.sequence("faces")
    if len(raw_faces) < 4:
        m.fail(f"a solid needs at least 4 faces, got {len(raw_faces)}", "faces")
    faces, triangles, directed = [], [], {}
    for fi, raw in enumerate(raw_faces):
        where = f"faces[{fi}]"
        if (not isinstance(raw, (list, tuple)) or len(raw) < 3
                or not all(isinstance(i, int) and not isinstance(i, bool) for i in raw)):
            m.fail("expected a list of at least 3 vertex indices", where)
        if len(set(raw)) != len(raw):
            m.fail(f"repeats a vertex: {list(raw)}", where)
        bad = [i for i in raw if not 0 <= i < len(vertices)]
        if bad:
            m.fail(f"vertex index {bad[0]} out of range 0..{len(vertices) - 1}", where)
        points = vertices[list(raw)]
        newell = _newell_normal(points)
        area_norm = np.linalg.norm(newell)
        if area_norm < 1e-12:
            m.fail("has no area (its vertices are collinear)", where)
        normal = newell / area_norm
        off_plane = np.abs((points - points.mean(axis=0)) @ normal).max()
        if off_plane > PLANARITY_TOLERANCE:
            m.fail(f"is not planar: a vertex is {off_plane:.3g} m off its plane", where)
        frame = _face_frame(points, normal, points.mean(axis=0))
        area, centroid = _polygon_centroid(points, frame)
        frame[:3, 3] = centroid
        local = (points - centroid) @ frame[:3, :3]
        try:
            tris = triangulate_polygon(local[:, :2])
        except ValueError as error:
            m.fail(str(error), where)
        triangles += [tuple(raw[i] for i in t) for t in tris]
        for a, b in zip(raw, list(raw[1:]) + [raw[0]], strict=True):
            if (a, b) in directed:
                m.fail(f"edge {a}-{b} runs the same way in faces[{directed[(a, b)]}] and "
                       f"this one: faces must all be counter-clockwise seen from outside",
                       where)
            directed[(a, b)] = fi
        faces.append(Face(f"face_{fi}", tuple(raw), normal, centroid, float(area), frame,
                          points.copy()))
    edges = []
    for (a, b), fi in sorted(directed.items()):
        if (b, a) not in directed:
            m.fail(f"edge {a}-{b} of faces[{fi}] is not shared by another face: the faces "
                   "do not close the solid", "faces")
        if a > b:
            continue
        fj = directed[(b, a)]
        n1, n2 = faces[fi].normal, faces[fj].normal
        between = np.arccos(np.clip(n1 @ n2, -1.0, 1.0))
        if between < COPLANAR_TOLERANCE:
            m.fail(f"faces[{fi}] and faces[{fj}] are coplanar across edge {a}-{b}: merge "
                   "them", "faces")
        direction = vertices[b] - vertices[a]
        length = float(np.linalg.norm(direction))
        direction = direction / length
        # The edge runs a -> b in face fi (counter-clockwise), so fi is on its left, seen
        # from outside; the edge is convex when fj's normal turns away from fi's face.
        convex = np.cross(n1, n2) @ direction > 0
        dihedral = np.pi - between if convex else np.pi + between
        edges.append(Edge(f"edge_{a}_{b}", a, b, (faces[fi].name, faces[fj].name), length,
                          direction, float(dihedral),
                          _edge_frame(vertices[a], direction, n1 + n2)))
    used = {i for f in faces for i in f.vertices}
    unused = [i for i in range(len(vertices)) if i not in used]
    if unused:
        m.fail(f"vertex {unused[0]} is on no face", "vertices")
    tri = np.array(triangles)
    v0, v1, v2 = vertices[tri[:, 0]], vertices[tri[:, 1]], vertices[tri[:, 2]]
    volume = np.einsum("ij,ij->i", v0, np.cross(v1, v2)).sum() / 6.0
    if volume <= 0:
        m.fail("the solid has no volume or its faces are clockwise seen from outside",
               "faces")
    if abs(vertices[:, 2].min()) > BASE_TOLERANCE:
        m.fail(f"the model must rest on z = 0 (lowest vertex at z = "
               f"{vertices[:, 2].min():.6g} m)", "vertices")
    base = [f for f in faces if _is_base(f)]
    if len(base) != 1:
        m.fail("needs exactly one base face: in z = 0 with its normal along -z", "faces")
    m.finish()
    corners = tuple(
        Vertex(f"vertex_{i}", i, vertices[i].copy(),
               tuple(e.name for e in edges if i in (e.a, e.b)),
               tuple(f.name for f in faces if i in f.vertices))
        for i in range(len(vertices)))
    return Model(name, description, reflectance, vertices, tuple(faces), tuple(edges), tri,
                 base[0].centroid[:2].copy(), corners,
                 find_symmetries(vertices, [f.vertices for f in faces]))


def load_models(path=None) -> ModelLibrary:
    """Read a model library.

    Parameters
    ----------
    path : str or pathlib.Path, optional
        The file; this package's ``config/models.yaml`` if omitted.

    Returns
    -------
    ModelLibrary

    Raises
    ------
    april_description.config_file.ConfigError
        Naming the file, the model and field, and what is wrong.
    """
    if path is None:
        path = share_file("april_description", __file__, "config", "models.yaml")
    path = Path(path)
    top = load_yaml(path)
    section = top.section("models")
    if not section.keys():
        section.fail("the library has no models")
    models = {str(name): _build_model(str(name), section.section(name))
              for name in section.keys()}
    section.finish()
    top.finish()
    return ModelLibrary(models, str(path))
