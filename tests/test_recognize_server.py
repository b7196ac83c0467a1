"""The Recognize action over ROS with the simulator (synchronous mode), the compliance
controller and the sensing server: an object recognized and located from the vision's
footprint, a cancel mid-goal, a budget spent, bad goals."""

import numpy as np
import pytest
import yaml
from action_msgs.msg import GoalStatus
from node_tools import Inbox, controller, sensing_server, sim_node
from rclpy.action import ActionClient
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from scipy.stats import chi2

import april_spmodel as sp
from april_bringup.active import one_object_scene
from april_description import names
from april_description.config_file import share_file
from april_description.models import load_models
from april_interfaces.action import Recognize
from april_interfaces.msg import Footprint, ObjectPoseArray, RobotStatus
from april_recognition.recognize_server import RecognizeServerNode
from april_sim import scene as scenes

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
BASE = share_file("april_sim", scenes.__file__, "config", "scenes", "default.yaml")


def recognize_server(ros, **parameters):
    overrides = [Parameter(k, value=v) for k, v in parameters.items()]
    return ros.add(RecognizeServerNode(context=ros.context, parameter_overrides=overrides))


def cell(ros, tmp_path, seed, **server):
    """The cell on a one-object scene of ``seed``; the probe's client and inboxes."""
    scene = tmp_path / "scene.yaml"
    scene.write_text(yaml.safe_dump(one_object_scene(BASE, seed)))
    sim_node(ros, time_mode="synchronous", seed=seed, scene_file=str(scene))
    controller(ros, use_sim_time=True)
    sensing_server(ros, use_sim_time=True)
    node = recognize_server(ros, **server)
    probe = ros.node("probe")
    inboxes = {"objects": Inbox(probe, ObjectPoseArray, names.TRUE_OBJECTS, LATCHED),
               "status": Inbox(probe, RobotStatus, names.ROBOT_STATUS)}
    client = ActionClient(probe, Recognize, names.RECOGNIZE)
    assert client.wait_for_server(timeout_sec=10.0)
    return node, client, inboxes


def send(ros, client, goal, feedback):
    handle = ros.result(client.send_goal_async(goal, feedback_callback=feedback), 10.0,
                        "the goal's acceptance")
    assert handle.accepted
    return handle


def box_footprint() -> Footprint:
    """The box's footprint at (0.62, 0, yaw 0) as the vision would measure it."""
    box = load_models()["box"]
    (length, width), std = box.footprint_size, 0.005
    return Footprint(x=0.62, y=0.0, yaw=0.0, covariance=[2.5e-5, 0, 0, 0, 2.5e-5, 0, 0, 0,
                                                         1.2e-3],
                     length=float(length), width=float(width),
                     area=float(box.footprint_area), size_std=std)


def location_of(pose) -> np.ndarray:
    """The location vector (6,) of a geometry_msgs/Pose."""
    p, q = pose.position, pose.orientation
    x, _ = sp.from_pose_with_covariance([p.x, p.y, p.z], [q.x, q.y, q.z, q.w],
                                        np.zeros((6, 6)))
    return x


def test_the_tall_box_is_recognized_and_located_within_3_sigma(ros, tmp_path):
    """Seed 1: a tall box. From the vision's footprint (the goal's prior left empty), the
    server senses until one hypothesis is left, past a sensing goal that failed; the
    feedback names the feature chosen and why; the result's location is within the
    99.7 % gate of the ground truth, for one of the model's symmetric frames."""
    _, client, inboxes = cell(ros, tmp_path, seed=1)
    feedback = []
    handle = send(ros, client, Recognize.Goal(), lambda f: feedback.append(f.feedback))
    answer = ros.result(handle.get_result_async(), 240.0, "the recognition")
    result = answer.result
    assert answer.status == GoalStatus.STATUS_SUCCEEDED, result.message
    assert result.recognized and result.message.startswith("recognized: tall_box")
    best = result.hypotheses[0]
    assert best.model == "tall_box" and result.goals >= 1
    assert len(result.goal_outcomes) == result.goals and len(result.features) >= 1
    # The box's top, sought first, is not where the box would have it (the tall box's
    # is higher): a failed sensing goal, taken as evidence, and the recognition went on.
    assert result.goal_outcomes[0].startswith("plane face_1 of box: missed (feature not "
                                              "found")
    sensing = [f for f in feedback if f.phase == "sensing"]
    assert sensing and all(f.feature and f.reason for f in sensing)
    assert sensing[0].hypotheses_left > 1          # the footprint alone left several
    ros.wait_for(lambda: len(inboxes["objects"]) > 0, 10.0, "the ground truth")
    truth = location_of(inboxes["objects"].last.objects[0].pose)
    x = location_of(best.pose.pose)
    cov = np.reshape(best.spmodel_covariance, (6, 6))
    turned = sp.oplus(truth, [0, 0, 0, 0, 0, np.pi])        # the box's half-turn symmetry
    nees = min(float(e @ np.linalg.solve(cov, e)) for e in
               (sp.oplus(sp.ominus(x), t) for t in (truth, turned)))
    assert nees < chi2.ppf(0.997, 6)


def test_cancel_mid_goal_stops_the_sensing_and_the_robot(ros, tmp_path):
    node, client, inboxes = cell(ros, tmp_path, seed=1)
    feedback = []
    handle = send(ros, client, Recognize.Goal(), lambda f: feedback.append(f.feedback))
    ros.wait_for(lambda: any(f.phase == "sensing" for f in feedback), 60.0, "a sensing goal")
    ros.wait_for(lambda: len(inboxes["status"]) > 0, 10.0, "the robot's status")
    ros.result(handle.cancel_goal_async(), 10.0, "the cancel")
    answer = ros.result(handle.get_result_async(), 30.0, "the result")
    assert answer.status == GoalStatus.STATUS_CANCELED
    assert answer.result.message.startswith("canceled while sensing")
    count = len(inboxes["status"])
    ros.wait_for(lambda: len(inboxes["status"]) > count + 5, 10.0, "more status")
    commanded = inboxes["status"].last.commanded
    assert commanded.linear.x == commanded.linear.y == commanded.linear.z == 0.0
    assert not node.busy


def test_a_budget_of_one_goal_is_spent_and_said(ros, tmp_path):
    """Seed 4: a ramp, which one plane does not tell from the box and the tall box."""
    _, client, _ = cell(ros, tmp_path, seed=4)
    handle = send(ros, client, Recognize.Goal(feature_budget=1), lambda f: None)
    answer = ros.result(handle.get_result_async(), 120.0, "the result")
    assert answer.status == GoalStatus.STATUS_ABORTED, answer.result.message
    assert answer.result.message.startswith("feature budget spent (1 goals)")
    assert answer.result.goals == 1 and len(answer.result.hypotheses) > 1
    # The one goal, for the box's top, found no face there: the box, which predicted one,
    # lost weight against the ramp, which did not (the probabilities are the runner's,
    # after the miss, not the recognizer's from the footprint alone).
    assert answer.result.goal_outcomes[0].startswith("plane face_1 of box: missed")
    hyps = answer.result.hypotheses
    assert sum(h.probability for h in hyps) == pytest.approx(1.0, abs=1e-9)
    best = {m: max(h.probability for h in hyps if h.model == m) for m in ("box", "ramp")}
    assert best["box"] / best["ramp"] == pytest.approx(0.05, rel=1e-6)   # the miss rate


@pytest.mark.parametrize(("goal", "message"), [
    (Recognize.Goal(position_precision=float("nan")),
     "bad goal: position_precision nan is not a finite value >= 0"),
])
def test_a_bad_goal_is_aborted_naming_the_field(ros, goal, message):
    recognize_server(ros)
    probe = ros.node("probe")
    client = ActionClient(probe, Recognize, names.RECOGNIZE)
    assert client.wait_for_server(timeout_sec=10.0)
    goal.prior.covariance = [1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 1e-3]
    goal.prior.x, goal.prior.y = 0.6, 0.0
    handle = send(ros, client, goal, lambda f: None)
    answer = ros.result(handle.get_result_async(), 10.0, "the result")
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.message == message


def test_no_footprint_and_no_sensing_server_wait_within_the_goals_timeout(ros):
    recognize_server(ros)
    probe = ros.node("probe")
    client = ActionClient(probe, Recognize, names.RECOGNIZE)
    assert client.wait_for_server(timeout_sec=10.0)
    phases = []
    goal = Recognize.Goal()
    goal.timeout.sec = 1
    handle = send(ros, client, goal, lambda f: phases.append(f.feedback.phase))
    answer = ros.result(handle.get_result_async(), 10.0, "the result")
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.message == ("timeout: no footprint on /april/vision/footprints "
                                     "within 1 s")
    assert phases == ["waiting for /april/vision/footprints"]
    goal.prior = box_footprint()
    phases.clear()
    handle = send(ros, client, goal, lambda f: phases.append(f.feedback.phase))
    answer = ros.result(handle.get_result_async(), 10.0, "the result")
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.message == ("timeout: no /april/sense_feature server within 1 s")
    assert "waiting for /april/sense_feature" in phases
