"""The pybullet side of the cell: robot, table and objects; rays and contacts.

The only module of april_sim that imports pybullet. The robot is kinematic: its joints are
set each period from the resolved-rate integration (april_sim.robot_controller), and
pybullet serves forward kinematics of the URDF, contact detection and rendering. Objects and
the table are static bodies; the sensors' rays are cast against the same triangles in numpy
(april_sim.raycast, checked against pybullet's ``rayTestBatch`` in the tests; cheaper than
it, and than reading its tuples back: docs/sim.md).
The robot's links are not among those triangles, so a sensor never reads its own finger.
"""

import os
import tempfile
from dataclasses import dataclass

import numpy as np
import pybullet

from april_description import names
from april_description.urdf import build_urdf
from april_sim.raycast import TriangleScene, box_triangles

ROBOT_GROUP, WORLD_GROUP = 0b10, 0b01


@dataclass
class Contact:
    """A contact of the robot: which link touched which body, and how deep (m, <= 0)."""

    link: str
    other: str
    distance: float
    position: tuple


class PyBulletWorld:
    """A pybullet client holding the cell.

    Parameters
    ----------
    cell : april_description.cell.Cell
    library : april_description.models.ModelLibrary
    scene : april_sim.scene.Scene
    gui : bool
        Open pybullet's window (needs a display); DIRECT otherwise.
    """

    def __init__(self, cell, library, scene, gui: bool = False):
        self.client = pybullet.connect(pybullet.GUI if gui else pybullet.DIRECT)
        if self.client < 0:
            raise RuntimeError("pybullet could not connect" + (" a GUI (no display?)"
                                                                 if gui else ""))
        self._call = {"physicsClientId": self.client}
        self.body_names = {}
        self.reflectance = {}
        self._triangles, self._triangle_bodies = [], []
        self._models = {}                  # object body -> its model (move_object)
        self._load_robot(cell)
        self._load_table(scene.table)
        for obj in scene.objects:
            self._load_object(obj, library[obj.model])
        self.sensed = TriangleScene(np.concatenate(self._triangles),
                                    np.concatenate(self._triangle_bodies))

    # -- building ----------------------------------------------------------------------------
    def _load_robot(self, cell) -> None:
        self.urdf = build_urdf(cell)        # the text loaded: /robot_description's
        with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as handle:
            handle.write(self.urdf)
        try:
            self.robot = pybullet.loadURDF(handle.name, useFixedBase=True, **self._call)
        finally:
            os.unlink(handle.name)
        self.body_names[self.robot] = "robot"
        self.link_index = {names.BASE_FRAME: -1}
        self.link_names = {-1: names.BASE_FRAME}
        for j in range(pybullet.getNumJoints(self.robot, **self._call)):
            link = pybullet.getJointInfo(self.robot, j, **self._call)[12].decode()
            self.link_index[link] = j
            self.link_names[j] = link
        for link in self.link_names:
            pybullet.setCollisionFilterGroupMask(self.robot, link, ROBOT_GROUP, WORLD_GROUP,
                                                 **self._call)
        self.joint_index = [self.link_index[f"puma_link_{i}"] for i in range(1, 7)]
        # pybullet numbers a joint as its child link: the fingers' prismatic joints.
        self.finger_index = [self.link_index[names.finger_frame(f)] for f in names.FINGERS]
        self.finger_links = {names.finger_frame(f) for f in names.FINGERS}

    def _static_body(self, name, collision, visual, position, orientation, reflectance,
                     triangles):
        """A static body; ``triangles`` (k, 3, 3) are its surface in world (m), wound
        counter-clockwise seen from outside, for the rays (april_sim.raycast)."""
        body = pybullet.createMultiBody(0.0, collision, visual, position, orientation,
                                        **self._call)
        self._triangles.append(triangles)
        self._triangle_bodies.append(np.full(len(triangles), body))
        # Static bodies collide with the robot only: the objects standing on the table
        # would otherwise touch the table and each other, contacts the check would find
        # and discard each step.
        pybullet.setCollisionFilterGroupMask(body, -1, WORLD_GROUP, ROBOT_GROUP, **self._call)
        self.body_names[body] = name
        self.reflectance[body] = reflectance
        # By body id, and 1 (no body) last: the cast's lookup.
        self._reflectance_of = np.ones(max(self.reflectance) + 2)
        for b, value in self.reflectance.items():
            self._reflectance_of[b] = value
        return body

    def _load_table(self, table) -> None:
        half = [table.size[0] / 2, table.size[1] / 2, table.thickness / 2]
        collision = pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half,
                                                  **self._call)
        visual = pybullet.createVisualShape(pybullet.GEOM_BOX, halfExtents=half,
                                            rgbaColor=[0.45, 0.35, 0.25, 1], **self._call)
        centre = [table.centre[0], table.centre[1], table.height - table.thickness / 2]
        self.table = self._static_body("table", collision, visual, centre, [0, 0, 0, 1],
                                       table.reflectance, box_triangles(centre, half))

    def _load_object(self, obj, model) -> None:
        vertices = model.vertices.tolist()
        indices = model.triangles.ravel().tolist()
        collision = pybullet.createCollisionShape(
            pybullet.GEOM_MESH, vertices=vertices, indices=indices,
            flags=pybullet.GEOM_FORCE_CONCAVE_TRIMESH, **self._call)
        visual = pybullet.createVisualShape(pybullet.GEOM_MESH, vertices=vertices,
                                            indices=indices, rgbaColor=[0.2, 0.5, 0.8, 1],
                                            **self._call)
        quaternion = pybullet.getQuaternionFromEuler([0.0, 0.0, obj.yaw], **self._call)
        in_world = model.vertices[model.triangles] @ obj.pose[:3, :3].T + obj.pose[:3, 3]
        body = self._static_body(obj.name, collision, visual, obj.pose[:3, 3].tolist(),
                                 quaternion, obj.reflectance, in_world)
        self._models[body] = model

    def move_object(self, name: str, pose: np.ndarray) -> None:
        """Put the object ``name`` at ``pose`` (4, 4; its model frame in world, upright on
        the table: turned about world z only): its body, for the contacts, and its
        triangles, for the sensors' rays."""
        body = next(b for b, n in self.body_names.items() if n == name)
        model = self._models[body]
        yaw = float(np.arctan2(pose[1, 0], pose[0, 0]))
        quaternion = pybullet.getQuaternionFromEuler([0.0, 0.0, yaw], **self._call)
        pybullet.resetBasePositionAndOrientation(body, pose[:3, 3].tolist(), quaternion,
                                                 **self._call)
        index = next(i for i, bodies in enumerate(self._triangle_bodies) if bodies[0] == body)
        self._triangles[index] = (model.vertices[model.triangles] @ pose[:3, :3].T
                                  + pose[:3, 3])
        self.sensed = TriangleScene(np.concatenate(self._triangles),
                                    np.concatenate(self._triangle_bodies))

    # -- state -------------------------------------------------------------------------------
    def set_joints(self, q) -> None:
        """Put the robot at joint positions ``q`` (rad), shape (6,)."""
        pybullet.resetJointStatesMultiDof(self.robot, self.joint_index,
                                          [[value] for value in np.asarray(q).tolist()],
                                          **self._call)

    def set_opening(self, opening: float) -> None:
        """Put the fingers at ``opening`` (m, between their inner faces): each finger's
        prismatic joint at half of it."""
        half = float(opening) / 2.0
        pybullet.resetJointStatesMultiDof(self.robot, self.finger_index, [[half], [half]],
                                          **self._call)

    def finger_contacts(self, start: float, end: float, step: float) -> list:
        """The contacts the fingers would make moving from opening ``start`` to ``end``
        (m), the arm where it is: the fingers set every ``step`` (m) or less along the way
        and their contacts collected (the first found at each opening), then put back at
        ``start``. Nothing in the world is touched by asking."""
        count = max(1, int(np.ceil(abs(end - start) / step)))
        found = []
        for opening in np.linspace(start, end, count + 1)[1:]:
            self.set_opening(opening)
            touching = [c for c in self.contacts() if c.link in self.finger_links]
            if touching:
                found.append((float(opening), touching[0]))
                break
        self.set_opening(start)
        return found

    def link_pose(self, link: str) -> np.ndarray:
        """A robot link's URDF frame in world, shape (4, 4) (m)."""
        index = self.link_index[link]
        if index < 0:
            position, quaternion = pybullet.getBasePositionAndOrientation(self.robot,
                                                                          **self._call)
        else:
            state = pybullet.getLinkState(self.robot, index, computeForwardKinematics=True,
                                          **self._call)
            position, quaternion = state[4], state[5]
        t = np.eye(4)
        t[:3, :3] = np.reshape(pybullet.getMatrixFromQuaternion(quaternion, **self._call),
                               (3, 3))
        t[:3, 3] = position
        return t

    # -- sensing -----------------------------------------------------------------------------
    def cast(self, origins: np.ndarray, directions: np.ndarray, length: float) -> tuple:
        """Trace rays against the table and the objects (never the robot), in numpy
        (april_sim.raycast) on the triangles pybullet holds.

        Parameters
        ----------
        origins, directions : numpy.ndarray, shape (n, 3)
            Ray starts (world, m) and unit directions (world).
        length : float
            How far each ray goes (m).

        Returns
        -------
        distances : numpy.ndarray, shape (n,)
            m to the first hit, ``inf`` for none.
        cos_incidence : numpy.ndarray, shape (n,)
            Cosine between the ray and the surface normal at the hit (0 where none).
        reflectance : numpy.ndarray, shape (n,)
            Of the body hit (1 where none).
        bodies : numpy.ndarray, shape (n,)
            pybullet id of the body hit, -1 for none.
        """
        distances, cos_incidence, bodies = self.sensed.cast(origins, directions, length)
        reflectance = self._reflectance_of[np.where(bodies >= 0, bodies,
                                                    len(self._reflectance_of) - 1)]
        return distances, cos_incidence, reflectance, bodies

    def contacts(self) -> list:
        """Contacts of the robot with the table or an object (penetration >= 0), now."""
        pybullet.performCollisionDetection(**self._call)
        found = []
        for point in pybullet.getContactPoints(bodyA=self.robot, **self._call):
            if point[8] <= 0.0:
                found.append(Contact(self.link_names.get(point[3], str(point[3])),
                                     self.body_names.get(point[2], str(point[2])),
                                     float(point[8]), tuple(point[5])))
        return found

    def object_pose(self, name: str) -> np.ndarray:
        body = next(b for b, n in self.body_names.items() if n == name)
        position, quaternion = pybullet.getBasePositionAndOrientation(body, **self._call)
        t = np.eye(4)
        t[:3, :3] = np.reshape(pybullet.getMatrixFromQuaternion(quaternion, **self._call),
                               (3, 3))
        t[:3, 3] = position
        return t

    def render(self, eye, target, width: int = 960, height: int = 720,
               fov: float = 45.0) -> np.ndarray:
        """The cell as a camera at ``eye`` looking at ``target`` sees it (world, m; world
        z up in the image, or world x for a camera looking straight down), by pybullet's
        tiny renderer (no display needed).

        Returns
        -------
        numpy.ndarray, shape (height, width, 3), uint8
            The RGB image.
        """
        eye, target = np.asarray(eye, dtype=float), np.asarray(target, dtype=float)
        sight = (target - eye) / np.linalg.norm(target - eye)
        up = [0.0, 0.0, 1.0] if abs(sight[2]) < 0.99 else [1.0, 0.0, 0.0]   # looking down
        view = pybullet.computeViewMatrix(eye.tolist(), target.tolist(), up, **self._call)
        projection = pybullet.computeProjectionMatrixFOV(fov, width / height, 0.05, 10.0,
                                                         **self._call)
        _, _, rgba, _, _ = pybullet.getCameraImage(
            width, height, view, projection, renderer=pybullet.ER_TINY_RENDERER,
            **self._call)
        return np.reshape(np.asarray(rgba, dtype=np.uint8), (height, width, 4))[:, :, :3]

    def close(self) -> None:
        if self.client >= 0:
            try:
                pybullet.disconnect(**self._call)
            except pybullet.error:
                pass
            self.client = -1

