"""The URDF of the APRIL PUMA 560, generated from the DH table and the cell file.

Links: ``base`` (DH frame 0, with the pedestal), ``puma_link_1`` ... ``puma_link_6``,
``flange`` (DH frame 6), ``tool`` (the compliance frame R, with the palm), the two fingers
``gripper_right_finger`` and ``gripper_left_finger`` and one ``april_<sensor>`` frame per
proximity sensor, x along its beam, on its finger. Each finger hangs from the tool on a
prismatic joint of its own (``gripper_<finger>_finger_joint``, along the tool's -y for the
right finger and +y for the left), its position half the opening (m), limited to half the
cell's travel: two joints rather than a mimic, so that /joint_states carries both and
every tool (pybullet, which has no mimic joints, too) reads them alike; the simulator
moves them together. URDF turns a joint about its child link's z after
the joint's origin, so link ``i``'s frame is DH frame ``i-1`` turned by ``q_i``; DH frame
``i`` is link ``i``'s frame times ``Tz(d_i) Tx(a_i) Rx(alpha_i)``, which is the origin of
the next joint. Inertias are Corke's; the shapes are simple boxes and cylinders close to
the robot's envelope, used for contact detection.

``ros2 run april_description puma560_urdf`` prints it (for robot_state_publisher on a
full ROS install); the simulator writes it to a temporary file for pybullet.
"""

import argparse
import sys
import xml.etree.ElementTree as ET

import numpy as np

import april_spmodel as sp
from april_description import names, puma560
from april_description.cell import Cell, load_cell, sensor_in_finger


def _fmt(values) -> str:
    return " ".join(f"{v:.12g}" for v in np.asarray(values, dtype=float).ravel())


def _origin(parent: ET.Element, t: np.ndarray) -> None:
    ET.SubElement(parent, "origin", xyz=_fmt(t[:3, 3]), rpy=_fmt(sp.rotation_to_angles(t[:3, :3])))


def _translation(x, y, z) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = [x, y, z]
    return t


def _rotation_y(angle: float) -> np.ndarray:
    t = np.eye(4)
    c, s = np.cos(angle), np.sin(angle)
    t[[0, 0, 2, 2], [0, 2, 0, 2]] = [c, s, -s, c]
    return t


def _shape(link: ET.Element, pose: np.ndarray, geometry: tuple, material: str,
           collide: bool = True) -> None:
    kind, *size = geometry
    tags = ("visual", "collision") if collide else ("visual",)
    for tag in tags:
        element = ET.SubElement(link, tag)
        _origin(element, pose)
        geo = ET.SubElement(element, "geometry")
        if kind == "box":
            ET.SubElement(geo, "box", size=_fmt(size))
        elif kind == "cylinder":
            ET.SubElement(geo, "cylinder", radius=_fmt(size[:1]), length=_fmt(size[1:]))
        else:
            ET.SubElement(geo, "sphere", radius=_fmt(size))
        if tag == "visual":
            ET.SubElement(element, "material", name=material)


def _inertial(link: ET.Element, pose: np.ndarray, mass: float, principal) -> None:
    inertial = ET.SubElement(link, "inertial")
    _origin(inertial, pose)
    ET.SubElement(inertial, "mass", value=_fmt([mass]))
    ixx, iyy, izz = principal
    ET.SubElement(inertial, "inertia", ixx=_fmt([ixx]), ixy="0", ixz="0", iyy=_fmt([iyy]),
                  iyz="0", izz=_fmt([izz]))


def _joint(robot, name, kind, parent, child, origin, limits=None, axis=(0, 0, 1),
           velocity=3.0) -> None:
    joint = ET.SubElement(robot, "joint", name=name, type=kind)
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)
    _origin(joint, origin)
    if limits is not None:
        ET.SubElement(joint, "axis", xyz=_fmt(axis))
        ET.SubElement(joint, "limit", lower=_fmt([limits[0]]), upper=_fmt([limits[1]]),
                      effort="100", velocity=_fmt([velocity]))


# Shapes of the arm in DH frame i (pose, geometry): an envelope, not the real castings.
_ARM_SHAPES = {
    1: [(np.eye(4), ("cylinder", 0.09, 0.20))],
    2: [(_translation(-puma560.DH_A[1] / 2, 0.0, 0.0) @ _rotation_y(np.pi / 2),
         ("box", 0.08, 0.10, puma560.DH_A[1] + 0.12))],
    3: [(_translation(0.0, 0.0, puma560.DH_D[3] / 2 - 0.05),
         ("cylinder", 0.045, puma560.DH_D[3] - 0.02))],
    4: [(np.eye(4), ("cylinder", 0.04, 0.07))],
    5: [(np.eye(4), ("sphere", 0.035))],
    6: [(np.eye(4), ("cylinder", 0.03, 0.02))],
}


#: Mass (kg) and principal inertias (kg m^2) of the frames that carry nothing, and of the
#: gripper (palm and fingers, about its centre at the finger roots).
_FRAME_MASS = (1e-3, (1e-9, 1e-9, 1e-9))
_GRIPPER_MASS = (0.6, (1.2e-3, 0.8e-3, 0.9e-3))
_FINGER_MASS = (0.05, (3.5e-5, 3.6e-5, 3e-6))


def build_urdf(cell: Cell) -> str:
    """The URDF text of the robot, its gripper and its sensor frames.

    Parameters
    ----------
    cell : april_description.cell.Cell
        The gripper and sensor layout.

    Returns
    -------
    str
        A complete URDF document.
    """
    robot = ET.Element("robot", name="april_puma560")
    for name, rgba in (("grey", "0.7 0.7 0.72 1"), ("dark", "0.25 0.25 0.28 1"),
                       ("sensor", "0.9 0.2 0.1 1")):
        ET.SubElement(ET.SubElement(robot, "material", name=name), "color", rgba=rgba)

    base = ET.SubElement(robot, "link", name=names.BASE_FRAME)
    _inertial(base, np.eye(4), 0.0, (0.0, 0.0, 0.0))
    pedestal = puma560.DH_D[0] - 0.09
    _shape(base, _translation(0.0, 0.0, pedestal / 2), ("cylinder", 0.09, pedestal), "dark")

    parent = names.BASE_FRAME
    origin = np.eye(4)
    for i in range(1, 7):
        child = f"puma_link_{i}"
        _joint(robot, puma560.JOINT_NAMES[i - 1], "revolute", parent, child, origin,
               limits=(puma560.JOINT_LOWER[i - 1], puma560.JOINT_UPPER[i - 1]))
        link = ET.SubElement(robot, "link", name=child)
        fixed = puma560.dh_fixed_part(i - 1)  # DH frame i in this link's frame
        com = fixed @ _translation(*puma560.LINK_COMS[i - 1])
        _inertial(link, com, puma560.LINK_MASSES[i - 1], puma560.LINK_INERTIAS[i - 1])
        for pose, geometry in _ARM_SHAPES[i]:
            _shape(link, fixed @ pose, geometry, "grey")
        parent, origin = child, fixed

    _inertial(ET.SubElement(robot, "link", name=names.FLANGE_FRAME), np.eye(4), *_FRAME_MASS)
    _joint(robot, "flange_joint", "fixed", parent, names.FLANGE_FRAME, origin)

    g = cell.gripper
    tool = ET.SubElement(robot, "link", name=names.TOOL_FRAME)
    _inertial(tool, _translation(0.0, 0.0, -g.finger_length), *_GRIPPER_MASS)
    _joint(robot, "tool_joint", "fixed", names.FLANGE_FRAME, names.TOOL_FRAME,
           g.tool_in_flange)
    palm_top = g.finger_length + g.palm[2]
    connector = g.flange_to_tool - palm_top
    if connector > 1e-6:
        _shape(tool, _translation(0.0, 0.0, -palm_top - connector / 2),
               ("cylinder", 0.03, connector), "dark")
    _shape(tool, _translation(0.0, 0.0, -g.finger_length - g.palm[2] / 2),
           ("box", *g.palm), "dark")
    lo, hi = g.travel
    for finger in names.FINGERS:
        side = g.side(finger)
        link = ET.SubElement(robot, "link", name=names.finger_frame(finger))
        centre = _translation(0.0, side * g.finger_thickness / 2, -g.finger_length / 2)
        _inertial(link, centre, *_FINGER_MASS)
        _shape(link, centre, ("box", g.finger_width, g.finger_thickness, g.finger_length),
               "grey")
        _joint(robot, names.finger_joint(finger), "prismatic", names.TOOL_FRAME,
               names.finger_frame(finger), np.eye(4), limits=(lo / 2, hi / 2),
               axis=(0, side, 0), velocity=g.opening_speed / 2)

    for sensor in cell.sensors.values():
        frame = names.sensor_frame(sensor.name)
        link = ET.SubElement(robot, "link", name=frame)
        _inertial(link, np.eye(4), *_FRAME_MASS)
        _shape(link, _translation(-0.002, 0.0, 0.0), ("box", 0.004, 0.008, 0.008), "sensor",
               collide=False)
        _joint(robot, f"{frame}_joint", "fixed", names.finger_frame(sensor.finger), frame,
               sensor_in_finger(g, sensor.finger, sensor.face))

    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def main(argv=None) -> int:
    """Print the URDF (console script ``puma560_urdf``)."""
    parser = argparse.ArgumentParser(
        prog="puma560_urdf", description="Print the URDF of the APRIL PUMA 560 and gripper.")
    parser.add_argument("--cell", help="cell file (default: april_description's cell.yaml)")
    args, _ros_args = parser.parse_known_args(argv)
    try:
        cell = load_cell(args.cell)
    except ValueError as error:
        print(f"puma560_urdf: error: {error}", file=sys.stderr)
        return 1
    sys.stdout.write(build_urdf(cell))
    return 0
