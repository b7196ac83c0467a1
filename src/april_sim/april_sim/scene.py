"""Scene files: the table, the objects on it and the robot's start (pure numpy).

A scene names models of the library (april_description/config/models.yaml) and places
each on the table by the location of its model frame: ``x``, ``y`` (m, world) and
``yaw`` (rad, about world z); the object rests on the table top. The loader refuses, with
the file and the field, an unknown model, an object off the table, two objects that
overlap, and a start configuration outside the joint limits.

The scene's true features, as location vectors in world (m, rad) in the conventions of
the sensing goals' hypotheses (april_sensing.strategies), are here too (``true_face``,
``true_edge``, ``true_vertex``, and ``perturbed`` for a hypothesis off the truth): for
tests, benchmarks and the evaluation of estimates, never for the robot's own use.
"""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely

import april_spmodel as sp
from april_description import puma560
from april_description.config_file import Section, load_yaml, share_file
from april_description.models import ModelLibrary


@dataclass(frozen=True)
class Table:
    """The table: a slab whose top is at ``height`` (world z, m)."""

    centre: tuple
    size: tuple
    height: float
    thickness: float
    reflectance: float

    def contains(self, xy: np.ndarray) -> bool:
        """Whether all points ``xy`` (n, 2), world m, are on the table top."""
        half = np.asarray(self.size) / 2
        return bool(np.all(np.abs(np.asarray(xy) - self.centre) <= half))


@dataclass(frozen=True)
class SceneObject:
    """One object: a model of the library placed on the table."""

    name: str
    model: str
    x: float
    y: float
    yaw: float
    reflectance: float
    pose: np.ndarray = field(repr=False)  # (4, 4) model frame in world

    def footprint(self, library: ModelLibrary) -> np.ndarray:
        """The base face's outline in world x, y (m), shape (n, 2), counter-clockwise."""
        model = library[self.model]
        outline = model.vertices[list(model.base_face.vertices)][::-1]  # clockwise from above
        return (outline @ self.pose[:3, :3].T + self.pose[:3, 3])[:, :2]


@dataclass(frozen=True)
class Vision:
    """The fixed 2D vision stand-in: footprint noise, publication rate and resolution
    (objects closer than ``resolution``, m, are one blob: april_sim.vision.blobs)."""

    rate: float
    position_std: float
    yaw_std: float
    size_std: float = 0.005
    resolution: float = 0.01


@dataclass(frozen=True)
class Scene:
    table: Table
    objects: tuple
    initial_joints: np.ndarray = field(repr=False)
    vision: Vision
    file: str


def object_pose(x: float, y: float, yaw: float, height: float) -> np.ndarray:
    """The model frame of an object standing on the table, shape (4, 4) in world (m)."""
    c, s = np.cos(yaw), np.sin(yaw)
    t = np.eye(4)
    t[:2, :2] = [[c, -s], [s, c]]
    t[:3, 3] = [x, y, height]
    return t


def polygons_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two simple polygons (n, 2) overlap: their interiors share some area (edges
    that cross, or one inside the other); touching along an edge or at a corner is not
    overlapping."""
    pa, pb = shapely.Polygon(a), shapely.Polygon(b)
    return bool(shapely.intersects(pa, pb) and not shapely.touches(pa, pb))


def scene_path(value: str):
    """A scene parameter as a path: a packaged scene's name (``plane_far``) or a file
    (None for an empty value: the default scene)."""
    if value and "/" not in value and not value.endswith((".yaml", ".yml")):
        return share_file("april_sim", __file__, "config", "scenes", f"{value}.yaml")
    return value or None


def load_scene(library: ModelLibrary, path=None) -> Scene:
    """Read a scene file.

    Parameters
    ----------
    library : april_description.models.ModelLibrary
        The models the scene may name.
    path : str or pathlib.Path, optional
        The file; april_sim's ``config/scenes/default.yaml`` if omitted.

    Returns
    -------
    Scene

    Raises
    ------
    april_description.config_file.ConfigError
        Naming the file, the field and the problem.
    """
    if path is None:
        path = share_file("april_sim", __file__, "config", "scenes", "default.yaml")
    path = Path(path)
    top = load_yaml(path)

    t = top.section("table")
    table = Table(
        centre=tuple(t.vector("centre", 2)),
        size=tuple(t.vector("size", 2, low=0.05)),
        height=t.number("height", low=0.0, high=1.5),
        thickness=t.number("thickness", 0.04, low=0.005),
        reflectance=t.number("reflectance", 0.35, low=0.0, high=1.0, low_open=True),
    )
    t.finish()

    r = top.section("robot")
    joints = np.array(r.vector("initial_joints", 6))
    outside = np.flatnonzero(~puma560.within_limits(joints))
    if outside.size:
        i = int(outside[0])
        r.fail(f"joint {i + 1} at {np.degrees(joints[i]):.1f} deg is outside its limits, "
               f"{puma560.describe_limit(i)}", "initial_joints")
    r.finish()

    objects = []
    for k, raw in enumerate(top.sequence("objects")):
        o = Section(raw, top.file, f"objects[{k}]")
        name = o.string("name")
        if any(name == other.name for other in objects):
            o.fail(f"a second object is named {name!r}", "name")
        model = o.string("model", choices=library.names())
        x, y, yaw = o.number("x"), o.number("y"), o.number("yaw", 0.0)
        reflectance = o.number("reflectance", library[model].reflectance, low=0.0, high=1.0,
                               low_open=True)
        o.finish()
        obj = SceneObject(name, model, x, y, yaw, reflectance,
                          object_pose(x, y, yaw, table.height))
        outline = obj.footprint(library)
        if not table.contains(outline):
            o.fail("the object is not wholly on the table")
        for other in objects:
            if polygons_overlap(outline, other.footprint(library)):
                o.fail(f"the object overlaps {other.name!r}")
        objects.append(obj)

    v = top.section("vision", {})
    vision = Vision(
        rate=v.number("rate", 2.0, low=0.0, low_open=True, high=100.0),
        position_std=v.number("position_std", 0.005, low=0.0),
        yaw_std=v.number("yaw_std", 0.03, low=0.0),
        size_std=v.number("size_std", 0.005, low=0.0),
        resolution=v.number("resolution", 0.01, low=0.0, high=0.5),
    )
    v.finish()
    top.finish()
    return Scene(table, tuple(objects), joints, vision, str(path))


# --------------------------------------------------------------------------------------------
# The scene's true features (for tests, benchmarks and evaluation)
# --------------------------------------------------------------------------------------------

def find_object(scene, name: str):
    for obj in scene.objects:
        if obj.name == name:
            return obj
    known = ", ".join(o.name for o in scene.objects)
    raise ValueError(f"no object {name!r} in the scene (known: {known})")


def true_face(scene, library, object_name: str, face: str) -> np.ndarray:
    """A face of an object: origin at its centroid, z its outward normal (world)."""
    obj = find_object(scene, object_name)
    return sp.matrix_to_location(obj.pose @ library[obj.model].face(face).frame)


def true_edge(scene, library, object_name: str, a: int, b: int, face: str) -> np.ndarray:
    """The edge from vertex ``a`` to ``b`` of an object, as an EDGE hypothesis frame:
    origin at ``a``, x towards ``b``, z the outward normal of ``face`` (which holds the
    edge), y into that face (world)."""
    obj = find_object(scene, object_name)
    model = library[obj.model]
    va, vb = (obj.pose[:3, :3] @ model.vertices[i] + obj.pose[:3, 3] for i in (a, b))
    z = obj.pose[:3, :3] @ model.face(face).normal
    x = (vb - va) / np.linalg.norm(vb - va)
    return np.concatenate([va, sp.rotation_to_angles(np.column_stack([x, np.cross(z, x), z]))])


def true_vertex(scene, library, object_name: str, vertex: int, along_x: int, along_y: int,
                face: str) -> np.ndarray:
    """A vertex as a VERTEX hypothesis frame: origin at it, x towards ``along_x``, z the
    outward normal of ``face``, y = z cross x (towards ``along_y`` for a right angle)."""
    frame = true_edge(scene, library, object_name, vertex, along_x, face)
    obj = find_object(scene, object_name)
    towards = obj.pose[:3, :3] @ (library[obj.model].vertices[along_y]
                                  - library[obj.model].vertices[vertex])
    if towards @ sp.angles_to_rotation(frame[3:])[:, 1] <= 0:
        raise ValueError(f"vertex {along_y} is not on the +y side of the edge "
                         f"{vertex}-{along_x} in {face}")
    return frame


def perturbed(x, position_error, angle_error, rng=None) -> np.ndarray:
    """A hypothesis off the truth: ``x (+) e`` with ``e`` of the given size (m, rad) in
    random directions (or along fixed ones without ``rng``: x, y, z and about x, y, z
    equally)."""
    if rng is None:
        d, w = np.ones(3) / np.sqrt(3), np.ones(3) / np.sqrt(3)
    else:
        d, w = rng.normal(size=3), rng.normal(size=3)
        d, w = d / np.linalg.norm(d), w / np.linalg.norm(w)
    return sp.oplus(x, np.concatenate([position_error * d, angle_error * w]))
