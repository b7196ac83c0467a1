"""Rays against a static set of triangles, in numpy (no pybullet, no rclpy).

The proximity sensors' beams are many short rays from a few points near the tool, against a
table and a few polyhedra that never move. pybullet's ``rayTestBatch`` traces them one by
one through its broadphase and returns a tuple per ray; here every ray meets every triangle
at once, in three matrix products:

- a ray ``o + s d`` (``|d| = 1``) as the Pluecker line ``(d, o x d)``, and each triangle
  edge ``a -> b`` as ``(a x b, b - a) / |b - a|``: their product
  ``d . ((a - o) x (b - o)) / |b - a|`` (m) is negative when the ray passes the edge
  counter-clockwise, so the ray's line crosses a triangle's front side when it is at most
  ``EDGE_TOLERANCE`` for its three edges (a ray through the edge two triangles share hits
  both, so it does not slip through);
- the distance to the triangle's plane (unit normal ``n``, a vertex ``v0``) is
  ``s = (n . v0 - n . o) / (n . d)``, and counts when ``0 <= s <= length``.

The bodies are closed solids, their triangles wound counter-clockwise seen from outside
(april_description.models checks it of every model): a triangle is hit from outside only,
so a ray that starts inside a body meets nothing of it, and a ray in a triangle's plane
meets nothing there. Every triangle is tried: the packaged scene has 52; a scene of
thousands would want a broadphase first. ``tests/test_sim.py`` checks the result against
pybullet's ``rayTestBatch`` on the packaged scene (pybullet's box, a convex shape with a
collision margin, is off by up to millimetres at grazing incidence; its meshes agree within
the test's 1e-9 m, by 3e-15 m measured).
"""

import numpy as np

#: How far (m) outside an edge a ray still counts as passing through the triangle.
EDGE_TOLERANCE = 1e-9


def box_triangles(centre, half_extents) -> np.ndarray:
    """The 12 triangles of an axis-aligned box, shape (12, 3, 3) (the frame of ``centre``,
    m), counter-clockwise seen from outside.

    Parameters
    ----------
    centre : array-like, shape (3,)
        The box's centre (m).
    half_extents : array-like, shape (3,)
        Half its size along x, y, z (m).
    """
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    corners = np.asarray(centre, float) + signs * np.asarray(half_extents, float)
    # Each face as two triangles of corner indices (corner i has bits x, y, z of i).
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4),
             (1, 5, 7, 3)]
    return np.array([corners[list(t)] for a, b, c, d in faces for t in ((a, b, c), (a, c, d))])


class TriangleScene:
    """Static triangles and the body each belongs to, ready to be ray cast.

    Parameters
    ----------
    triangles : numpy.ndarray, shape (t, 3, 3)
        Each triangle's three vertices (world, m), counter-clockwise seen from outside its
        body; degenerate triangles are dropped.
    bodies : numpy.ndarray, shape (t,)
        An integer id per triangle (what ``cast`` reports for a hit).
    """

    def __init__(self, triangles, bodies):
        triangles = np.asarray(triangles, dtype=float).reshape(-1, 3, 3)
        bodies = np.asarray(bodies, dtype=int).reshape(-1)
        if len(bodies) != len(triangles):
            raise ValueError(f"{len(triangles)} triangles but {len(bodies)} body ids")
        normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
        area2 = np.linalg.norm(normals, axis=1)
        keep = area2 > 1e-12
        self.triangles, self.bodies = triangles[keep], bodies[keep]
        unit = normals[keep] / area2[keep, None]
        #: The unit normals as columns, (3, t), and ``n . v0`` (m), (t,).
        self.normals = np.ascontiguousarray(unit.T)
        self.offsets = np.einsum("ij,ij->i", unit, self.triangles[:, 0])
        # Each edge a -> b as a Pluecker line (a x b, b - a) / |b - a|; the columns are the
        # triangles' first edges, then their second, then their third: (6, 3t).
        a, b = self.triangles, np.roll(self.triangles, -1, axis=1)
        lines = np.concatenate([np.cross(a, b), b - a], axis=2)
        lines /= np.linalg.norm(b - a, axis=2, keepdims=True)
        self.edges = np.ascontiguousarray(np.concatenate([lines[:, j] for j in range(3)]).T)

    def cast(self, origins, directions, length: float) -> tuple:
        """The first triangle each ray meets within ``length``.

        Parameters
        ----------
        origins : numpy.ndarray, shape (n, 3)
            Ray starts (world, m).
        directions : numpy.ndarray, shape (n, 3)
            Unit directions (world).
        length : float
            How far each ray goes (m).

        Returns
        -------
        distances : numpy.ndarray, shape (n,)
            m from the start to the first hit, ``inf`` for none.
        cos_incidence : numpy.ndarray, shape (n,)
            ``|n . d|`` at the hit (0 where none).
        bodies : numpy.ndarray, shape (n,)
            The body id of the triangle hit, -1 for none.
        """
        origins = np.asarray(origins, dtype=float).reshape(-1, 3)
        directions = np.asarray(directions, dtype=float).reshape(-1, 3)
        n, t = len(origins), len(self.bodies)
        if n == 0 or t == 0:
            return np.full(n, np.inf), np.zeros(n), np.full(n, -1)
        line = np.empty((n, 6))                                         # (d, o x d)
        line[:, :3] = directions
        ox, oy, oz = origins.T
        dx, dy, dz = directions.T
        line[:, 3] = oy * dz - oz * dy
        line[:, 4] = oz * dx - ox * dz
        line[:, 5] = ox * dy - oy * dx
        passes = line @ self.edges <= EDGE_TOLERANCE                    # (n, 3t)
        facing = directions @ self.normals                              # n . d, (n, t)
        with np.errstate(divide="ignore", invalid="ignore"):
            dist = (self.offsets - origins @ self.normals) / facing     # (n, t), m
        hit = (passes[:, :t] & passes[:, t:2 * t] & passes[:, 2 * t:]
               & (dist >= 0.0) & (dist <= length))
        dist = np.where(hit, dist, np.inf)
        first = dist.argmin(axis=1)
        rows = np.arange(n)
        distances = dist[rows, first]
        found = np.isfinite(distances)
        cos_incidence = np.where(found, np.abs(facing[rows, first]), 0.0)
        return distances, cos_incidence, np.where(found, self.bodies[first], -1)
