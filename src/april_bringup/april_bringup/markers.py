"""visualization_msgs/MarkerArray of the cell for RViz and Foxglove (world frame, m).

Namespaces: ``objects`` (the scene's objects, grey meshes), ``hypotheses`` (each model
hypothesis left, a translucent blue mesh at its location, with its name and probability),
``features`` (each sensed feature: its 3-sigma position ellipsoid and an arrow along its
normal, a plane's z, or its direction, an edge's x), ``beams`` (each proximity sensor's
beam from its window to what it reads: red to a return, grey to its maximum range
without one).
"""

import numpy as np
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

import april_spmodel as sp
from april_description import names

KIND_RGBA = {sp.PLANE: (0.2, 0.7, 0.3, 0.6), sp.EDGE: (0.85, 0.2, 0.2, 0.6),
             sp.VERTEX: (0.6, 0.3, 0.8, 0.6)}


def _pose(x) -> Pose:
    position, quaternion, _ = sp.to_pose_with_covariance(np.asarray(x, float),
                                                         np.zeros((6, 6)))
    return Pose(position=Point(x=float(position[0]), y=float(position[1]),
                               z=float(position[2])),
                orientation=Quaternion(x=float(quaternion[0]), y=float(quaternion[1]),
                                       z=float(quaternion[2]), w=float(quaternion[3])))


def _triangles(vertices, faces) -> list:
    """The faces (polygons, convex or not, fanned from their first vertex) as triangles."""
    points = []
    for face in faces:
        for k in range(1, len(face) - 1):
            for i in (face[0], face[k], face[k + 1]):
                v = vertices[i]
                points.append(Point(x=float(v[0]), y=float(v[1]), z=float(v[2])))
    return points


def meshes(shapes: dict) -> dict:
    """Each model's mesh as a TRIANGLE_LIST's points in its model frame, made once:
    ``shapes`` maps a model's name to ``(vertices (V, 3), faces)``."""
    return {name: _triangles(np.asarray(vertices, float), faces)
            for name, (vertices, faces) in shapes.items()}


def mesh(ns: str, marker_id: int, points: list, x, rgba, header: Header) -> Marker:
    """A model's mesh (``points``, its triangles in the model frame: ``meshes``) at ``x``
    (6,), world."""
    return Marker(header=header, ns=ns, id=marker_id, type=Marker.TRIANGLE_LIST,
                  action=Marker.ADD, pose=_pose(x), scale=Vector3(x=1.0, y=1.0, z=1.0),
                  color=ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]),
                  points=points)


def feature_markers(marker_id: int, kind: int, x, cov, header: Header) -> list:
    """A feature's 3-sigma position ellipsoid and its axis arrow."""
    x = np.asarray(x, float)
    r = sp.location_to_matrix(x)[:3, :3]
    values, vectors = np.linalg.eigh(r @ np.asarray(cov, float)[:3, :3] @ r.T)
    if np.linalg.det(vectors) < 0:
        vectors[:, 0] = -vectors[:, 0]
    axes = sp.matrix_to_location(np.block([[vectors, x[:3, None]], [np.zeros((1, 3)),
                                                                      np.ones((1, 1))]]))
    size = 2 * 3 * np.sqrt(np.clip(values, 1e-12, None))
    rgba = KIND_RGBA.get(kind, (0.5, 0.5, 0.5, 0.6))
    colour = ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
    ellipsoid = Marker(header=header, ns="features", id=2 * marker_id, type=Marker.SPHERE,
                       action=Marker.ADD, pose=_pose(axes),
                       scale=Vector3(x=float(size[0]), y=float(size[1]), z=float(size[2])),
                       color=colour)
    direction = r[:, 2] if kind == sp.PLANE else r[:, 0]
    tip = x[:3] + 0.04 * direction
    arrow = Marker(header=header, ns="features", id=2 * marker_id + 1, type=Marker.ARROW,
                   action=Marker.ADD, scale=Vector3(x=0.003, y=0.006, z=0.01),
                   color=ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=1.0),
                   points=[Point(x=float(a[0]), y=float(a[1]), z=float(a[2]))
                           for a in (x[:3], tip)])
    arrow.pose.orientation.w = 1.0
    return [ellipsoid, arrow]


#: A beam's colour with a return and without (RGBA).
HIT_RGBA, MISS_RGBA = (0.9, 0.1, 0.1, 0.9), (0.5, 0.5, 0.5, 0.5)


def beam_marker(beams, header: Header) -> Marker:
    """The beams as one line list: each ``(origin (3,), direction (3,), distance, hit)``
    (world, m; a unit direction; ``hit`` False for a reading without a return, drawn to
    ``distance`` its maximum range)."""
    points, colours = [], []
    for origin, direction, distance, hit in beams:
        o = np.asarray(origin, float)
        end = o + float(distance) * np.asarray(direction, float)
        rgba = HIT_RGBA if hit else MISS_RGBA
        for p in (o, end):
            points.append(Point(x=float(p[0]), y=float(p[1]), z=float(p[2])))
            colours.append(ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]))
    marker = Marker(header=header, ns="beams", id=0, type=Marker.LINE_LIST,
                    action=Marker.ADD, scale=Vector3(x=0.002), points=points,
                    colors=colours, color=ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0))
    marker.pose.orientation.w = 1.0
    return marker


def beams_of(tool_x, mounts: dict, readings: dict, max_ranges: dict) -> list:
    """The beams of the sensors read (``readings``: name -> range, m; inf or nan for no
    return) from the tool at ``tool_x`` (6,), world, each ``mounts[name]`` (4, 4) in the
    tool frame (the beam along the sensor's x): ``[(origin, direction, distance, hit)]``."""
    t = sp.location_to_matrix(np.asarray(tool_x, float))
    out = []
    for name, value in readings.items():
        s = t @ mounts[name]
        hit = bool(np.isfinite(value)) and value > 0.0
        out.append((s[:3, 3], s[:3, 0], float(value) if hit else max_ranges[name], hit))
    return out


def cell_markers(stamp, models: dict, objects=(), hypotheses=(), features=(),
                 beams=()) -> MarkerArray:
    """Everything at once (a DELETEALL first, so that pruned hypotheses disappear).

    Parameters
    ----------
    stamp : builtin_interfaces/Time
    models : dict
        Model name to its mesh's points in the model frame (``meshes``).
    objects : iterable of (model, x)
        The scene's objects, x (6,) in world.
    hypotheses : iterable of (model, probability, x)
    features : iterable of (kind, x, cov)
        x (6,) in world, cov (6, 6) the SPmodel Cov(e).
    beams : list of (origin, direction, distance, hit)
        As ``beam_marker`` draws them (``beams_of``); none: no beams marker.
    """
    header = Header(stamp=stamp, frame_id=names.WORLD_FRAME)
    out = [Marker(header=header, action=Marker.DELETEALL)]
    for k, (model, x) in enumerate(objects):
        out.append(mesh("objects", k, models[model], x, (0.6, 0.6, 0.6, 1.0), header))
    for k, (model, p, x) in enumerate(hypotheses):
        out.append(mesh("hypotheses", 2 * k, models[model], x,
                        (0.2, 0.4, 0.9, 0.15 + 0.5 * float(p)), header))
        label = Marker(header=header, ns="hypotheses", id=2 * k + 1,
                       type=Marker.TEXT_VIEW_FACING, action=Marker.ADD,
                       pose=_pose(np.r_[np.asarray(x, float)[:3] + [0, 0, 0.12], 0, 0, 0]),
                       scale=Vector3(z=0.02), text=f"{model} {float(p):.2f}",
                       color=ColorRGBA(r=0.1, g=0.2, b=0.6, a=1.0))
        out.append(label)
    for k, (kind, x, cov) in enumerate(features):
        out += feature_markers(k, kind, x, cov, header)
    if beams:
        out.append(beam_marker(beams, header))
    return MarkerArray(markers=out)
