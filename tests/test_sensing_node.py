"""The SenseFeature action server over ROS: the same commands as the offline loop for the
same driver samples, and the same plane (its result, features and feedback); a cold
start with the simulator (synchronous mode) and the compliance controller coming later;
cancel and a second goal; the sense command; bad goals and bad observations; a silent
driver or controller. The sequences themselves are test_sensing_sim's, without ROS."""

import time
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from geometry_msgs.msg import PoseWithCovarianceStamped, TwistStamped
from node_tools import (
    Inbox,
    ReplayDriver,
    ScriptedSensing,
    controller,
    sensing_server,
    sim_node,
)
from rclpy.action import ActionClient
from ros_harness import april_command
from sim_tools import make_sim
from std_msgs.msg import Header

import april_spmodel as sp
from april_bringup import offline
from april_description import names
from april_description.cell import SENSOR_NAMES, load_cell
from april_description.models import load_models
from april_interfaces.action import SenseFeature
from april_interfaces.msg import DriverState, Feature, ObjectPoseArray, RangeSample, RobotStatus
from april_recognition.loop import SensingEnd
from april_recognition.sensed import SensedFeature
from april_ros.messages import feature_from_msg
from april_ros.qos import LATCHED
from april_sensing import conversions
from april_sensing import observations as ob
from april_sensing import planning as pl
from april_sensing.runner import Sequencer
from april_sensing.sensing_node import SERVER_PARAMETERS
from april_sim import scene as scenes
from april_sim.scene import load_scene
from april_sim.step_messages import StepMessages

LIBRARY = load_models()


def cell(ros, seed=1):
    """The simulator, the controller and the server; a probe node with inboxes."""
    sim = sim_node(ros, time_mode="synchronous", seed=seed)
    controller(ros, use_sim_time=True)
    node = sensing_server(ros, use_sim_time=True)
    probe = ros.node("probe")
    inboxes = {
        "objects": Inbox(probe, ObjectPoseArray, names.TRUE_OBJECTS, LATCHED),
        "status": Inbox(probe, RobotStatus, names.ROBOT_STATUS),
        "features": Inbox(probe, Feature, names.FEATURES),
        "poses": Inbox(probe, PoseWithCovarianceStamped, names.FEATURE_POSES),
    }
    client = ActionClient(probe, SenseFeature, names.SENSE_FEATURE)
    assert client.wait_for_server(timeout_sec=10.0)
    return sim, node, probe, client, inboxes


def true_scene(ros, objects):
    """The scene as the simulator's ground truth topic gives it."""
    ros.wait_for(lambda: len(objects) > 0, 10.0, "the ground truth")

    objects_in_world = []
    for o in objects.last.objects:
        x, _ = sp.from_pose_with_covariance(
            [o.pose.position.x, o.pose.position.y, o.pose.position.z],
            [o.pose.orientation.x, o.pose.orientation.y, o.pose.orientation.z,
             o.pose.orientation.w], np.zeros((6, 6)))
        objects_in_world.append(SimpleNamespace(name=o.name, model=o.model,
                                                pose=sp.location_to_matrix(x)))
    return SimpleNamespace(objects=objects_in_world)   # what scenes.true_* read


OFF = (0.01, np.radians(3.0))     # the hypotheses' standard deviations (m, rad)


def goal_msg(kind, hypothesis, length=0.0, timeout=0.0, opening=0.0):
    return conversions.goal_msg(kind, hypothesis, np.diag([OFF[0]**2] * 3 + [OFF[1]**2] * 3),
                                length, timeout=timeout, opening=opening)


def send(ros, client, goal, feedback=None):
    sent = ros.result(client.send_goal_async(goal, feedback_callback=feedback), 10.0,
                      "the goal's acceptance")
    return sent


def test_the_sense_command_sends_its_goal_and_prints_the_result(ros):
    """`sense edge X Y Z --direction D --length L` (the README's command) sends an edge
    goal at that origin, its x along the direction made square to the default normal
    (up), of that length at the default standoff, and prints the acceptance, each
    motion's feedback, the status and the feature with its standard deviations."""
    std = np.array([0.002, 0.001, 0.001, 0.002, 0.014, 0.015])
    stand_in = ScriptedSensing(ros.node("sensing"), lambda kind, x, length: SensingEnd(
        "", "edge sensed with 6 motions", SensedFeature(kind, x, np.diag(std**2))))
    out = ros.run([*april_command(), "run", "april_sensing", "sense", "edge", "0.565",
                   "-0.134", "0.26", "--direction", "0.94", "0.342", "0", "--length",
                   "0.16"], timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    (goal,) = stand_in.goals
    assert (goal.kind, goal.length, goal.standoff) == (sp.EDGE, 0.16, 0.05)
    p, q = goal.hypothesis.pose.position, goal.hypothesis.pose.orientation
    x, _ = sp.from_pose_with_covariance([p.x, p.y, p.z], [q.x, q.y, q.z, q.w],
                                        np.zeros((6, 6)))
    np.testing.assert_allclose(x[:3], [0.565, -0.134, 0.26], atol=1e-12)
    r = sp.angles_to_rotation(x[3:])
    np.testing.assert_allclose(r[:, 0], np.array([0.94, 0.342, 0.0]) / np.hypot(0.94, 0.342),
                               atol=1e-9)
    np.testing.assert_allclose(r[:, 2], [0.0, 0.0, 1.0], atol=1e-9)
    assert "goal accepted: edge" in out.stdout and "status: SUCCEEDED" in out.stdout
    assert "feedback: motion 1 (approach)" in out.stdout
    assert "std dpy: 1.000 mm" in out.stdout and "std dphi: 15.000 mrad" in out.stdout


def test_cancel_stops_the_robot_and_a_second_goal_is_rejected(ros):
    sim, node, probe, client, inbox = cell(ros, seed=5)
    truth = scenes.true_face(true_scene(ros, inbox["objects"]), LIBRARY, "box_1", "face_1")
    feedback = []
    handle = send(ros, client, goal_msg(sp.PLANE, truth), feedback.append)
    ros.wait_for(lambda: len(feedback) >= 2 and inbox["status"].last.state ==
                 RobotStatus.MOVING, 30.0, "the transfer under way")
    second = send(ros, client, goal_msg(sp.PLANE, truth))
    assert not second.accepted
    moving = inbox["status"].last
    assert moving.state == RobotStatus.MOVING
    ros.result(handle.cancel_goal_async(), 5.0, "the cancel")
    answer = ros.result(handle.get_result_async(), 10.0, "the canceled result")
    assert answer.status == GoalStatus.STATUS_CANCELED
    assert "canceled: robot stopped" in answer.result.message
    assert answer.result.cause == "canceled"
    ros.wait_for(lambda: inbox["status"].last.state == RobotStatus.IDLE, 10.0, "a stop")
    stopped = inbox["status"].last
    commanded = stopped.commanded
    assert commanded.linear.z == 0.0 and commanded.angular.z == 0.0
    assert sim.sim.contact_count == 0
    again = send(ros, client, goal_msg(sp.PLANE, truth))      # free for the next goal
    assert again.accepted
    ros.result(again.cancel_goal_async(), 5.0, "the second cancel")


def test_a_bad_goal_from_april_send_goal_is_aborted_naming_the_field(ros):
    """A bad goal from the command line: accepted, aborted before the robot moves, its
    message naming the field and its cause given (every field's check is
    test_sensing_core's)."""
    sensing_server(ros)
    controller(ros)
    out = ros.run([*april_command(), "send-goal", names.SENSE_FEATURE,
                   "april_interfaces/action/SenseFeature",
                   "{kind: 2, standoff: 0.5, hypothesis: {pose: {orientation: {w: 1.0}}}}"])
    assert out.returncode == 1, out.stderr     # accepted, aborted: not a success
    assert "Goal finished with status: ABORTED" in out.stdout
    assert "goal rejected, robot not moved: bad goal: standoff 0.5 m is outside" in out.stdout
    assert f"cause: {ob.BAD_GOAL}\n" in out.stdout


def test_a_silent_driver_or_a_missing_controller_aborts_with_the_cause(ros):
    """Waited for as long as the goal's own timeout (wall time), then the cause named; the
    feedback says what the goal waits for, again every SENSE_FEEDBACK_PERIOD; a cancel
    ends the wait."""
    node = sensing_server(ros, driver_timeout=0.5, service_timeout=0.5)
    probe = ros.node("probe")
    client = ActionClient(probe, SenseFeature, names.SENSE_FEATURE)
    assert client.wait_for_server(timeout_sec=10.0)
    plane = np.array([0.62, -0.05, 0.26, 0.0, 0.0, 0.0])
    phases = []
    started = time.monotonic()
    handle = send(ros, client, goal_msg(sp.PLANE, plane, timeout=1.5),
                  lambda f: phases.append(f.feedback.phase))
    answer = ros.result(handle.get_result_async(), 10.0, "the result")
    assert time.monotonic() - started >= 1.5                  # it waited the goal's timeout
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.message == ("controller silent: no /april/set_compliance service "
                                     "within 1.5 s (the goal's timeout); robot not moved")
    assert answer.result.cause == ob.CONTROLLER_SILENT
    # What it waits for, said at once and again at least every SENSE_FEEDBACK_PERIOD (0.5 s
    # of wall time: the client's heartbeat) over the 1.5 s.
    assert set(phases) == {"waiting for /april/set_compliance (the compliance controller)"}
    assert len(phases) >= 1.5 / names.SENSE_FEEDBACK_PERIOD - 1
    handle = send(ros, client, goal_msg(sp.PLANE, plane))      # the default: 180 s
    ros.wait_for(lambda: node.gate.busy, 5.0, "the goal to wait")
    ros.result(handle.cancel_goal_async(), 5.0, "the cancel")
    answer = ros.result(handle.get_result_async(), 5.0, "the result")
    assert answer.status == GoalStatus.STATUS_CANCELED
    assert "canceled while waiting for /april/set_compliance" in answer.result.message
    assert answer.result.cause == "canceled"
    controller(ros)                               # a controller, but no driver publishing
    ros.wait_for(node.compliance_client.service_is_ready, 10.0, "the controller")
    phases.clear()
    handle = send(ros, client, goal_msg(sp.PLANE, plane, timeout=1.5),
                  lambda f: phases.append(f.feedback.phase))
    answer = ros.result(handle.get_result_async(), 10.0, "the result")
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.message == (
        "driver silent: no driver state on /april/driver_state within 1.5 s (the goal's "
        "timeout); robot not moved")
    assert answer.result.cause == ob.DRIVER_SILENT
    # "starting" (the heartbeat's) until TELL_WAITING passes with no driver state.
    assert set(phases) - {"starting"} == {"waiting for the driver (/april/driver_state)"}


def test_a_goal_sent_before_the_controller_and_the_driver_are_up_waits_for_them(ros):
    """Cold start: the server and a goal first; the controller and the simulator 1 s
    later. The goal says what it waits for, then starts its sequence (and is canceled
    there: the rest of it is the replay test's)."""
    sensing_server(ros, use_sim_time=True)
    probe = ros.node("probe")
    client = ActionClient(probe, SenseFeature, names.SENSE_FEATURE)
    assert client.wait_for_server(timeout_sec=10.0)
    truth = scenes.true_face(load_scene(LIBRARY), LIBRARY, "box_1", "face_1")
    phases = []
    handle = send(ros, client, goal_msg(sp.PLANE, scenes.perturbed(truth, *OFF), timeout=60),
                  lambda f: phases.append(f.feedback.phase))
    assert handle.accepted
    ros.wait_for(lambda: phases, 5.0, "the feedback")
    time.sleep(1.0)
    controller(ros, use_sim_time=True)
    sim_node(ros, time_mode="synchronous", seed=1)
    ros.wait_for(lambda: "approach" in phases, 30.0, "the sequence's first phase")
    ros.result(handle.cancel_goal_async(), 5.0, "the cancel")
    answer = ros.result(handle.get_result_async(), 10.0, "the result")
    assert answer.status == GoalStatus.STATUS_CANCELED, answer.result.message
    assert phases[0] == "waiting for /april/set_compliance (the compliance controller)"
    assert phases.index("approach") > 0


def test_docs_describe_every_parameter_of_the_server(ros):
    """The server declares its two tables, each parameter read-only with the table's
    description and range (what ``ros2 param describe`` shows), and the docs name each."""
    node = sensing_server(ros)
    docs = (Path(__file__).resolve().parents[1] / "docs" / "sensing.md").read_text()
    declared = set(node._parameters) - {"use_sim_time", "start_type_description_service"}
    assert declared == set(SERVER_PARAMETERS)
    assert not [p for p in declared if f"`{p}`" not in docs]
    for name, parameter in SERVER_PARAMETERS.items():
        described = node.describe_parameter(name)
        assert described.read_only and described.description == parameter.description
    described = node.describe_parameter("crossing_speed")
    assert "across an edge" in described.description
    assert described.floating_point_range[0].to_value == 0.05


@pytest.mark.parametrize(("bad_part", "says"), [
    ("pose", "the driver sent a bad observation (position"),
    ("ranges", "the driver sent a bad observation (RangeSample: 6 sensors, 5 ranges and 6 "
               "variances); robot stopped"),
])
def test_a_bad_observation_from_the_driver_stops_the_goal_naming_it(ros, bad_part, says):
    """A driver that reports a NaN tool pose, or range arrays of different lengths: the
    goal aborts naming it, the robot is told to stop."""
    sensing_server(ros)
    controller(ros)
    probe = ros.node("driver")
    state = probe.create_publisher(DriverState, names.DRIVER_STATE, 10)
    nominal = Inbox(probe, TwistStamped, names.NOMINAL_TWIST)
    client = ActionClient(probe, SenseFeature, names.SENSE_FEATURE)
    assert client.wait_for_server(timeout_sec=10.0)
    handle = send(ros, client, goal_msg(sp.PLANE, np.array([0.62, -0.05, 0.26, 0, 0, 0])))
    stamp = probe.get_clock().now().to_msg()
    ros.wait_for(lambda: state.get_subscription_count() > 0, 10.0, "the server")
    bad = DriverState(header=Header(stamp=stamp),
                      ranges=RangeSample(sensors=list(SENSOR_NAMES), range=[0.1] * 6,
                                         variance=[1e-6] * 6),
                      joint_position=[0.0] * 6)
    bad.tool_pose.orientation.w = 1.0
    if bad_part == "pose":
        bad.tool_pose.position.x = float("nan")
    else:
        bad.ranges.range = [0.1] * 5
    state.publish(bad)
    answer = ros.result(handle.get_result_async(), 10.0, "the result")
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert says in answer.result.message and answer.result.cause == ob.ROBOT_STOPPED
    ros.wait_for(lambda: len(nominal) > 0, 5.0, "the stop")
    assert nominal.last.twist.linear.z == 0.0 and nominal.last.header.stamp.sec == 0


def fresh(sample, k: int):
    """A recorded sample played again as the k-th: its readings k um further (a real
    driver's noise never repeats a reading; five repeats are a stuck sensor)."""
    return replace(sample, ranges={n: replace(r, range=r.range + k * 1e-6)
                                   for n, r in sample.ranges.items()})


def test_the_server_asks_the_driver_for_a_narrow_faces_opening_and_waits_for_it(ros):
    """A plane goal on a 3 cm region: the server asks /april/set_gripper for 8 mm once,
    holds the robot still (zero twists) while the driver's opening comes down, and moves
    on once it is there. A second goal, the driver refusing the opening (a finger would
    touch something), ends as an obstacle with the driver's words."""
    scene = load_scene(LIBRARY)
    truth = scenes.true_face(scene, LIBRARY, "box_1", "face_1")
    settings = pl.Settings.from_cell(load_cell())
    recorded = []
    sim = make_sim(seed=3)
    try:                                  # samples of a robot standing at the start
        for _ in range(5):
            recorded.append(offline.driver_sample(sim, sim.step(), StepMessages(sim.cell)))
    finally:
        sim.close()
    node = sensing_server(ros)
    driver = ReplayDriver(ros.node("driver"))
    client = ActionClient(driver.node, SenseFeature, names.SENSE_FEATURE)
    assert client.wait_for_server(timeout_sec=10.0)
    feedback = []
    handle = send(ros, client, goal_msg(sp.PLANE, truth, length=0.03), feedback.append)
    ros.wait_for(lambda: node.active is not None, 10.0, "the goal to start")
    first = recorded[0]
    assert first.opening == settings.opening == 0.06
    twists = []
    for k, opening in enumerate(np.arange(0.06, 0.0079, -0.004)):
        twists.append(driver.play(replace(fresh(first, k), stamp=first.stamp + k * 10**7,
                                          opening=float(opening))))
    assert [r.opening for r in driver.gripper_requests] == [pytest.approx(0.008)]
    assert all(t is not None and not np.any(t) for t in twists[:-1])   # held still
    assert np.any(twists[-1])                                          # on: the transfer
    assert "opening" in {f.feedback.phase for f in feedback}
    handle.cancel_goal_async()
    answer = ros.result(handle.get_result_async(), 10.0, "the canceled goal")
    assert answer.status == GoalStatus.STATUS_CANCELED
    assert list(answer.result.motions)[:2] == ["opening", "transfer"]
    driver.gripper_answer = (False, "refused opening 0.02 m: gripper_left_finger would "
                                    "touch b ...; gripper not moved")
    refused = send(ros, client, goal_msg(sp.PLANE, truth, length=0.04, opening=0.02))
    ros.wait_for(lambda: node.active is not None, 10.0, "the second goal to start")
    driver.play(replace(first, stamp=first.stamp + 10**9, opening=0.008))
    driver.play(replace(first, stamp=first.stamp + 10**9 + 10**7, opening=0.008), timeout=1)
    answer = ros.result(refused.get_result_async(), 10.0, "the refused goal")
    assert answer.status == GoalStatus.STATUS_ABORTED and answer.result.cause == ob.OBSTACLE
    assert answer.result.message.startswith("obstacle: the gripper did not take the opening "
                                            "0.02 m: refused opening 0.02 m: gripper_left")


def test_a_call_whose_request_is_lost_is_asked_again_after_half_of_service_timeout(ros):
    """The SetGripper request lost (a server restarted, not yet matched, while the old one
    is still in the graph): the same request again once half of service_timeout (0.6 s)
    has passed with no answer, and the goal goes on with its answer; no abort."""
    from rclpy.task import Future

    scene = load_scene(LIBRARY)
    truth = scenes.true_face(scene, LIBRARY, "box_1", "face_1")
    sim = make_sim(seed=3)
    try:
        first = offline.driver_sample(sim, sim.step(), StepMessages(sim.cell))
    finally:
        sim.close()
    node = sensing_server(ros, service_timeout=1.2)
    real, lost = node.gripper_client.call_async, []

    def lossy(request):
        if not lost:
            lost.append(time.monotonic())
            return Future()                                  # never answered
        return real(request)

    node.gripper_client.call_async = lossy
    driver = ReplayDriver(ros.node("driver"))
    client = ActionClient(driver.node, SenseFeature, names.SENSE_FEATURE)
    assert client.wait_for_server(timeout_sec=10.0)
    handle = send(ros, client, goal_msg(sp.PLANE, truth, length=0.03))
    ros.wait_for(lambda: node.active is not None, 10.0, "the goal to start")
    assert driver.play(first) is not None and lost                 # asked, and lost
    ros.wait_for(lambda: driver.gripper_requests, 5.0, "the request asked again")
    again = time.monotonic() - lost[0]
    assert 0.6 - 0.15 < again < 1.2                           # half of service_timeout
    assert [r.opening for r in driver.gripper_requests] == [pytest.approx(0.008)]
    twist = driver.play(replace(fresh(first, 1), stamp=first.stamp + 10**7, opening=0.008))
    assert twist is not None and node.active is not None       # on, not aborted
    handle.cancel_goal_async()
    answer = ros.result(handle.get_result_async(), 10.0, "the canceled goal")
    assert answer.status == GoalStatus.STATUS_CANCELED


#: Faster motions than the server's defaults (within their ranges), for the replay: the
#: same sequence of motions in fewer samples.
BRISK = {"speed": 0.1, "approach_speed": 0.05, "angular_speed": 1.0, "clearance": 0.01}


def test_the_node_sends_the_commands_the_offline_loop_sends_for_the_same_samples(ros):
    """One runner, two shells: a plane goal run without ROS on the simulator, recording
    each sample as the simulator node publishes it and the nominal twist sent for it; then
    the same samples played to the sensing server over ROS, one at a time, by a driver
    that takes every SetCompliance at once. The server answers each sample with the same
    twist, to the last bit, and senses the same plane, which its result carries as a
    Feature in world (with the plane's four support points, the motions, no cause) and
    which it publishes on /april/features and /april/feature_poses; the feedback names
    the phases and carries the ranges. A goal that aborts after it ends with its own
    message and cause."""
    scene = load_scene(LIBRARY)
    truth = scenes.true_face(scene, LIBRARY, "box_1", "face_1")
    goal = goal_msg(sp.PLANE, scenes.perturbed(truth, 0.01, np.radians(3.0)))
    settings = pl.Settings.from_cell(load_cell(), **BRISK)
    recorded = []
    sim = make_sim(seed=3)
    try:
        run = offline.run_goal(sim, Sequencer(conversions.goal_from_msg(goal, settings),
                                                 settings),
                               on_step=lambda _step, sample, twist: recorded.append(
                                   (sample, twist)))
    finally:
        sim.close()
    assert run.error is None and len(recorded) > 300
    held = sum(1 for _, twist in recorded[:-1] if not np.any(twist))
    node = sensing_server(ros, **BRISK)
    driver = ReplayDriver(ros.node("driver"))
    inbox = {"features": Inbox(driver.node, Feature, names.FEATURES),
             "poses": Inbox(driver.node, PoseWithCovarianceStamped, names.FEATURE_POSES)}
    client = ActionClient(driver.node, SenseFeature, names.SENSE_FEATURE)
    assert client.wait_for_server(timeout_sec=10.0)
    feedback = []
    handle = send(ros, client, goal, feedback.append)
    ros.wait_for(lambda: node.active is not None, 10.0, "the goal to start")
    started = time.monotonic()
    for k, (sample, twist) in enumerate(recorded[:-1]):
        answered = driver.play(sample)
        assert answered is not None, f"no twist for sample {k}"
        np.testing.assert_array_equal(answered, twist, err_msg=f"sample {k}")
    print(f"replayed {len(recorded)} samples in {time.monotonic() - started:.2f} s")
    assert driver.play(recorded[-1][0], timeout=0.5) is None     # the goal ended there
    answer = ros.result(handle.get_result_async(), 10.0, "the result")
    assert answer.status == GoalStatus.STATUS_SUCCEEDED, answer.result.message
    result = answer.result
    kind, x, cov = feature_from_msg(result.feature)
    assert kind == sp.PLANE and result.feature.header.frame_id == names.WORLD_FRAME
    np.testing.assert_allclose(x, run.outcome.feature.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(cov, run.outcome.feature.cov, rtol=1e-9, atol=0)
    assert list(result.motions) == list(run.outcome.motions)
    assert result.motions[:3] == ["transfer", "descent", "guarded approach"]
    assert result.cause == "" and len(result.feature.support_points) == 4
    assert {"approach", "align", "rotate"} <= {f.feedback.phase for f in feedback}
    assert all(list(f.feedback.ranges.sensors) == list(SENSOR_NAMES) for f in feedback)
    ros.wait_for(lambda: len(inbox["features"]) == 1 and len(inbox["poses"]) == 1, 5.0,
                 "the feature on both topics")
    assert inbox["features"].last.id == result.feature.id
    np.testing.assert_allclose(inbox["poses"].last.pose.covariance,
                               result.feature.pose.covariance)
    # The frontal compliance was asked for once, the robot held still for it, and switched
    # off at the end.
    on, off = driver.requests
    assert on.enable and list(on.sensors) == ["rf", "lf"] and list(on.setpoints) == [0.05] * 2
    assert not off.enable and held == 1
    # A goal that aborts after one that succeeded ends with its own message: rclpy raises
    # when one logging line is used at two severities, which used to end this goal with
    # an empty message and an error in the action server.
    short = send(ros, client, goal_msg(sp.PLANE, truth, timeout=0.05))
    ros.wait_for(lambda: node.active is not None, 10.0, "the short goal to start")
    sample, end = recorded[0][0], recorded[-1][0].stamp
    for later in (1, 2):                      # the start, then a sample 0.1 s after it
        driver.play(replace(sample, stamp=end + later * 10**8), timeout=0.5)
    answer = ros.result(short.get_result_async(), 10.0, "the short goal")
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.message == "timeout: the goal took longer than 0.05 s"
    assert answer.result.cause == ob.TIMEOUT
