"""/diagnostics and /robot_description over ROS: every node's health once a second, as a
person reads it, and the driver's description of the robot it simulates."""

import xml.etree.ElementTree as ET

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import TwistStamped
from node_tools import Inbox, controller, sensing_server, sim_node
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from test_ros_surface import recognition_node, recognize_server

from april_description import names
from april_ros.diagnostics import HARDWARE_ID
from april_ros.qos import LATCHED

#: Each node's status name: the node's, and what it is.
STATUS_NAMES = {
    names.SIM_NODE: f"{names.SIM_NODE}: driver",
    names.CONTROLLER_NODE: f"{names.CONTROLLER_NODE}: compliance controller",
    names.SENSING_NODE: f"{names.SENSING_NODE}: sensing server",
    names.RECOGNITION_NODE: f"{names.RECOGNITION_NODE}: recognition",
    names.RECOGNIZE_NODE: f"{names.RECOGNIZE_NODE}: recognize server",
}


def statuses(inbox, name: str) -> list:
    """``(stamp s, DiagnosticStatus)`` of the node status ``name``, in arrival order."""
    return [(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, s)
            for m in list(inbox.messages) for s in m.status if s.name == name]


def values(status) -> dict:
    return {kv.key: kv.value for kv in status.values}


def test_every_node_of_the_cell_reports_its_health_once_a_second(ros):
    """The five nodes, idle: each publishes its one status about once a second (the
    reports' stamps 0.5 to 2 s apart), OK, with the cell's hardware id and the values
    that say what it does."""
    probe = ros.node("probe")
    inbox = Inbox(probe, DiagnosticArray, names.DIAGNOSTICS)
    for make in (sim_node, controller, sensing_server, recognition_node, recognize_server):
        make(ros)
    ros.wait_for(lambda: all(len(statuses(inbox, n)) >= 3 for n in STATUS_NAMES.values()),
                 20.0, "three reports of every node")
    for name in STATUS_NAMES.values():
        reports = statuses(inbox, name)
        gaps = np.diff([stamp for stamp, _ in reports])
        assert np.all((gaps > 0.5) & (gaps < 2.0)), (name, gaps)
        last = reports[-1][1]
        assert last.level == DiagnosticStatus.OK, (name, last.message)
        assert last.hardware_id == HARDWARE_ID
    assert all(len(m.status) == 1 for m in inbox.messages)
    driver = statuses(inbox, STATUS_NAMES[names.SIM_NODE])[-1][1]
    assert values(driver)["time mode"] == "lockstep"
    assert float(values(driver)["steps per second"]) > 0.0
    assert values(driver)["contacts"] == "0"
    control = statuses(inbox, STATUS_NAMES[names.CONTROLLER_NODE])[-1][1]
    assert control.message == "disabled: zero corrections"
    assert float(values(control)["samples per second"]) > 0.0     # the ranges flow
    sensing = statuses(inbox, STATUS_NAMES[names.SENSING_NODE])[-1][1]
    assert (sensing.message, values(sensing)["goal"]) == ("idle", "none")
    assert float(values(sensing)["driver state age (s)"]) < 1.0
    assert statuses(inbox, STATUS_NAMES[names.RECOGNIZE_NODE])[-1][1].message == "idle"


def _bad_twist() -> TwistStamped:
    msg = TwistStamped()
    msg.header.frame_id = "world"
    msg.twist.linear.z = 0.01
    return msg


def test_the_driver_warns_of_a_stop_and_reports_a_contact_as_an_error(ros):
    """A bad command stops the robot for a step: the next report is a WARN naming it.
    A contact (the simulator's latched stop, put in place here as a step detects it)
    is an ERROR until the reset; then OK again."""
    node = sim_node(ros)
    probe = ros.node("probe")
    inbox = Inbox(probe, DiagnosticArray, names.DIAGNOSTICS)
    publisher = probe.create_publisher(TwistStamped, names.NOMINAL_TWIST, 10)
    name = STATUS_NAMES[names.SIM_NODE]
    ros.wait_for(lambda: statuses(inbox, name)
                 and probe.count_subscribers(names.NOMINAL_TWIST), 10.0, "the driver")
    publisher.publish(_bad_twist())
    ros.wait_for(lambda: any(s.level == DiagnosticStatus.WARN for _, s in statuses(inbox, name)),
                 10.0, "a WARN")
    warned = next(s for _, s in statuses(inbox, name) if s.level == DiagnosticStatus.WARN)
    assert "(1 bad command)" in warned.message and "frame 'world'" in warned.message
    node.sim.contact_count += 1
    node.sim.faulted = "contact: gripper_right_finger touched box_1"
    ros.wait_for(lambda: statuses(inbox, name)[-1][1].level == DiagnosticStatus.ERROR,
                 10.0, "an ERROR")
    error = statuses(inbox, name)[-1][1]
    assert error.message == "stopped by a contact: contact: gripper_right_finger touched box_1"
    assert values(error)["contacts"] == "1" and values(error)["robot state"] == "contact"
    node.sim.reset()
    seen = len(statuses(inbox, name))
    ros.wait_for(lambda: len(statuses(inbox, name)) > seen + 1, 10.0, "two reports more")
    assert statuses(inbox, name)[-1][1].level == DiagnosticStatus.OK


def test_the_robot_description_is_the_urdf_simulated_and_names_every_joint_state(ros):
    """/robot_description (transient local: a subscriber that comes after the driver
    gets it) is the URDF the simulator loaded; its moving joints are /joint_states'."""
    node = sim_node(ros)
    probe = ros.node("probe")
    joints = Inbox(probe, JointState, names.JOINT_STATES)
    description = Inbox(probe, String, names.ROBOT_DESCRIPTION, LATCHED)
    ros.wait_for(lambda: len(description) and len(joints), 10.0, "the description")
    text = description.last.data
    assert text == node.sim.world.urdf
    robot = ET.fromstring(text)
    moving = [j.get("name") for j in robot.iter("joint") if j.get("type") != "fixed"]
    assert sorted(moving) == sorted(joints.last.name)
    assert len(description) == 1
