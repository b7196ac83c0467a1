"""Every node's ROS surface, on each executor the nodes run on (rclpy's default and the
EventsExecutor): the topics it publishes and subscribes, its services and actions with
their types, its read-only parameters each with a description, and one service call or
action goal answered. The other node tests run on the EventsExecutor only; the executor
is what this module tests."""

import pytest
from action_msgs.msg import GoalStatus
from node_tools import controller, sensing_server, sim_node
from rclpy.action import ActionClient, get_action_server_names_and_types_by_node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from april_description import names
from april_interfaces.action import Recognize, SenseFeature
from april_interfaces.srv import SetCompliance
from april_recognition.recognition_node import RecognitionNode
from april_recognition.recognize_server import RecognizeServerNode
from april_sensing import observations as ob


def recognition_node(ros):
    return ros.add(RecognitionNode(context=ros.context))


def recognize_server(ros):
    return ros.add(RecognizeServerNode(context=ros.context,
                                       parameter_overrides=[Parameter("goal_timeout",
                                                                      value=2.0)]))


def _call(ros, probe, kind, service, request):
    client = probe.create_client(kind, service)
    assert client.wait_for_service(timeout_sec=10.0), f"no {service}"
    return ros.result(client.call_async(request), 10.0, service)


def _goal(ros, probe, kind, action, goal):
    client = ActionClient(probe, kind, action)
    assert client.wait_for_server(timeout_sec=10.0), f"no {action}"
    handle = ros.result(client.send_goal_async(goal), 10.0, f"{action}'s acceptance")
    assert handle.accepted
    return ros.result(handle.get_result_async(), 10.0, f"{action}'s result")


def _reset_the_sim(ros, probe):
    assert _call(ros, probe, Trigger, names.SIM_RESET, Trigger.Request()).success


def _configure_the_controller(ros, probe):
    request = SetCompliance.Request(enable=True, sensors=["rf", "lf"], setpoints=[0.05] * 2,
                                    gain_matrix=[0, 0, 0, 0, -8, -8, 100, -100, 0, 0, 0, 0])
    assert _call(ros, probe, SetCompliance, names.SET_COMPLIANCE, request).success


def _refuse_a_bad_sensing_goal(ros, probe):
    answer = _goal(ros, probe, SenseFeature, names.SENSE_FEATURE,
                   SenseFeature.Goal(kind=9, standoff=0.05))
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.cause == ob.BAD_GOAL and "kind" in answer.result.message


def _reset_the_recognition(ros, probe):
    assert _call(ros, probe, Trigger, names.RECOGNITION_RESET, Trigger.Request()).success


def _refuse_a_bad_recognize_goal(ros, probe):
    goal = Recognize.Goal(position_precision=float("nan"))
    goal.prior.covariance = [1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 1e-3]
    answer = _goal(ros, probe, Recognize, names.RECOGNIZE, goal)
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.message.startswith("bad goal: position_precision nan")


#: Per node: how the test makes it, its name, the topics it publishes and subscribes and
#: the services and actions it offers (name -> type), and one thing it must answer.
SURFACE = {
    "cell_sim": (sim_node, names.SIM_NODE, {
        names.CLOCK: "rosgraph_msgs/msg/Clock",
        names.RANGES: "april_interfaces/msg/RangeSample",
        names.DRIVER_STATE: "april_interfaces/msg/DriverState",
        names.JOINT_STATES: "sensor_msgs/msg/JointState",
        names.range_topic("rf"): "sensor_msgs/msg/Range",
        names.TOOL_POSE: "geometry_msgs/msg/PoseWithCovarianceStamped",
        names.ROBOT_STATUS: "april_interfaces/msg/RobotStatus",
        names.FOOTPRINTS: "april_interfaces/msg/FootprintArray",
        names.TRUE_OBJECTS: "april_interfaces/msg/ObjectPoseArray",
        names.ROBOT_DESCRIPTION: "std_msgs/msg/String",
        names.DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    }, {
        names.NOMINAL_TWIST: "geometry_msgs/msg/TwistStamped",
        names.TWIST_CORRECTION: "geometry_msgs/msg/TwistStamped",
    }, {names.SIM_RESET: "std_srvs/srv/Trigger",
        names.SET_GRIPPER: "april_interfaces/srv/SetGripper"}, {}, _reset_the_sim),
    "compliance_controller": (controller, names.CONTROLLER_NODE, {
        names.TWIST_CORRECTION: "geometry_msgs/msg/TwistStamped",
        names.COMPLIANCE_STATUS: "april_interfaces/msg/ComplianceStatus",
        names.DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    }, {names.RANGES: "april_interfaces/msg/RangeSample"},
        {names.SET_COMPLIANCE: "april_interfaces/srv/SetCompliance"}, {},
        _configure_the_controller),
    "sensing_server": (sensing_server, names.SENSING_NODE, {
        names.NOMINAL_TWIST: "geometry_msgs/msg/TwistStamped",
        names.FEATURES: "april_interfaces/msg/Feature",
        names.FEATURE_POSES: "geometry_msgs/msg/PoseWithCovarianceStamped",
        names.DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    }, {
        names.DRIVER_STATE: "april_interfaces/msg/DriverState",
        names.COMPLIANCE_STATUS: "april_interfaces/msg/ComplianceStatus",
    }, {}, {names.SENSE_FEATURE: "april_interfaces/action/SenseFeature"},
        _refuse_a_bad_sensing_goal),
    "recognition_node": (recognition_node, names.RECOGNITION_NODE, {
        names.HYPOTHESES: "april_interfaces/msg/ObjectHypothesisArray",
        names.DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    }, {
        names.FEATURES: "april_interfaces/msg/Feature",
        names.RECOGNITION_PRIOR: "april_interfaces/msg/Footprint",
    }, {names.RECOGNITION_RESET: "std_srvs/srv/Trigger"}, {}, _reset_the_recognition),
    "recognize_server": (recognize_server, names.RECOGNIZE_NODE, {
        names.OBJECTS: "april_interfaces/msg/ObjectPoseArray",
        names.DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    }, {
        names.FOOTPRINTS: "april_interfaces/msg/FootprintArray",
    }, {}, {names.RECOGNIZE: "april_interfaces/action/Recognize"},
        _refuse_a_bad_recognize_goal),
}


def _missing(expected: dict, found) -> dict:
    have = {name: set(types) for name, types in found}
    return {n: t for n, t in expected.items() if t not in have.get(n, set())}


@pytest.mark.parametrize("which", SURFACE)
def test_each_nodes_surface_on_each_executor(ros_each, which):
    make, name, publishes, subscribes, services, actions, answered = SURFACE[which]
    node = make(ros_each)
    assert node.get_name() == name
    probe = ros_each.node("probe")
    for what, expected, listing in (
            ("publishers", publishes, probe.get_publisher_names_and_types_by_node),
            ("subscriptions", subscribes, probe.get_subscriber_names_and_types_by_node),
            ("services", services, probe.get_service_names_and_types_by_node)):
        ros_each.wait_for(lambda e=expected, f=listing: not _missing(e, f(name, "/")), 10.0,
                          f"{name}'s {what}: {_missing(expected, listing(name, '/'))}")
    ros_each.wait_for(lambda: not _missing(actions, get_action_server_names_and_types_by_node(
        probe, name, "/")), 10.0, f"{name}'s actions")
    declared = [n for n in node.list_parameters([], 1).names if n != "use_sim_time"]
    assert declared, f"{name} declares no parameter"
    for descriptor in node.describe_parameters(declared):
        assert descriptor.read_only and descriptor.description, descriptor.name
    answered(ros_each, probe)
