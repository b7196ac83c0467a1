"""The Recognize action over ROS, against a SenseFeature server whose goals end as a test
says: the same goals and the same answer as the offline loop for the same sensing; a
cancel mid-goal; a budget spent; the goal's timeout kept while it waits and while it
computes; bad goals. A recognition with the simulator, the compliance controller and the
sensing server is the demo's (tests/test_demo.py)."""

import time

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from node_tools import ScriptedSensing
from rclpy.action import ActionClient
from rclpy.parameter import Parameter
from rclpy.task import Future
from std_msgs.msg import String

import april_spmodel as sp
from april_bringup.active import OracleSensing, run_recognition
from april_description import names
from april_description.cell import load_cell
from april_description.config_file import share_file
from april_description.models import load_models
from april_interfaces.action import Recognize
from april_interfaces.msg import Footprint
from april_recognition import active as ac
from april_recognition import loop as lp
from april_recognition import synthetic as syn
from april_recognition.conversions import prior_from_msg, recognizer_from
from april_recognition.recognize_server import PARAMETERS, RecognizeServerNode
from april_recognition.sensable import Sensable, SensingLimits
from april_ros.qos import LATCHED
from april_sensing.planning import Settings
from april_sim import scene as scenes

BASE = share_file("april_sim", scenes.__file__, "config", "scenes", "default.yaml")
DEFAULTS = {name: p.default for name, p in PARAMETERS.items()}


def recognize_server(ros, **parameters):
    overrides = [Parameter(k, value=v) for k, v in parameters.items()]
    return ros.add(RecognizeServerNode(context=ros.context, parameter_overrides=overrides))


def client_of(ros, action=Recognize, name: str = names.RECOGNIZE):
    client = ActionClient(ros.node("probe"), action, name)
    assert client.wait_for_server(timeout_sec=10.0)
    return client


def send(ros, client, goal, feedback):
    handle = ros.result(client.send_goal_async(goal, feedback_callback=feedback), 10.0,
                        "the goal's acceptance")
    assert handle.accepted
    return handle


def footprint_of(name: str, pose) -> Footprint:
    """Model ``name``'s footprint at ``pose`` (x, y, yaw of the model frame, world) as the
    vision would measure it: exact, with the vision's covariance and size noise."""
    model = load_models()[name]
    (length, width), std = model.footprint_size, 0.005
    x, y, _ = sp.oplus(np.r_[pose[0], pose[1], 0.2, 0, 0, pose[2]],
                       np.r_[model.footprint_origin, 0.0, 0, 0, 0])[:3]
    return Footprint(x=float(x), y=float(y), yaw=float(pose[2]),
                     covariance=[2.5e-5, 0, 0, 0, 2.5e-5, 0, 0, 0, 1.2e-3],
                     length=float(length), width=float(width),
                     area=float(model.footprint_area), size_std=std)


BOX = (0.62, 0.0, 0.0)
BOX_FOOTPRINT = footprint_of("box", BOX)


def location_of(pose) -> np.ndarray:
    """The location vector (6,) of a geometry_msgs/Pose."""
    p, q = pose.position, pose.orientation
    x, _ = sp.from_pose_with_covariance([p.x, p.y, p.z], [q.x, q.y, q.z, q.w],
                                        np.zeros((6, 6)))
    return x


def test_the_server_and_the_offline_loop_send_the_same_goals_and_answer_alike(ros):
    """One recognition of a box, each goal answered by the same sensing oracle (the true
    object, the same noise draws): through the Recognize server over ROS (a SenseFeature
    server that asks the oracle) and through the ROS-free loop (april_bringup.active).
    Both send the same goals, in the same order, to the same places, and end with the
    same answer: one loop, driven twice."""
    pose, name = np.array([0.60, 0.03, 0.2, 0.0, 0.0, 0.4]), "box"
    prior = footprint_of(name, pose[[0, 1, 5]])
    _, recognizer, support = recognizer_from(DEFAULTS)
    settings = Settings.from_cell(load_cell())
    limits = SensingLimits.from_settings(settings)
    sensable = Sensable(recognizer.models, limits)
    oracle = syn.SensingOracle(recognizer.models[name], pose, limits,
                               np.random.default_rng(5))
    runner = ac.ActiveRecognition(recognizer, sensable, prior_from_msg(prior), support)
    offline = run_recognition(lp.RecognitionLoop(runner, DEFAULTS["standoff"],
                                                 DEFAULTS["sense_timeout"]),
                              OracleSensing(oracle))
    assert offline.finish.recognized and len(offline.goals) >= 2, offline.finish.message

    stand_in = ScriptedSensing(ros.node("sensing"), syn.SensingOracle(
        recognizer.models[name], pose, limits, np.random.default_rng(5)).sense, settings)
    recognize_server(ros)
    handle = send(ros, client_of(ros), Recognize.Goal(prior=prior), lambda f: None)
    answer = ros.result(handle.get_result_async(), 30.0, "the recognition")
    assert [g.kind for g in stand_in.goals] == [r.candidate.kind for r in offline.goals]
    for goal, record in zip(stand_in.goals, offline.goals, strict=True):
        np.testing.assert_allclose(location_of(goal.hypothesis.pose), record.candidate.x,
                                   atol=1e-9)
        assert goal.length == pytest.approx(record.candidate.length, abs=1e-12)
        assert goal.standoff == DEFAULTS["standoff"]
    result = answer.result
    assert answer.status == GoalStatus.STATUS_SUCCEEDED
    assert result.message == offline.finish.message
    assert result.goal_outcomes == [r.outcome for r in offline.goals]
    best = result.hypotheses[0]
    assert best.model == runner.best.model == name
    np.testing.assert_allclose(location_of(best.pose.pose), runner.best.x, atol=1e-7)


def sensing_goal_running(ros, goal, make_client=client_of, **stand_in) -> tuple:
    """A RecognizeServerNode and a stand-in sensing server (ScriptedSensing with
    ``stand_in``'s options: its goals run until canceled), ``goal`` sent by a client
    ``make_client(ros)`` makes, and waited for until its feedback says it senses:
    ``(stand-in, server, client, goal handle)``."""
    sensing = ScriptedSensing(ros.node("sensing"), **stand_in)
    node = recognize_server(ros)
    client = make_client(ros)
    feedback = []
    handle = send(ros, client, goal, lambda f: feedback.append(f.feedback))
    ros.wait_for(lambda: any(f.phase == "sensing" for f in feedback), 10.0, "a sensing goal")
    return sensing, node, client, handle


def canceled_while_sensing(ros, goal, make_client=client_of) -> tuple:
    """Send ``goal`` (by a client ``make_client(ros)`` makes) to a server whose sensing
    goals run until canceled (the server, a RecognizeServerNode, and the stand-in made
    here), cancel it while it senses: it ends canceled, saying what it was sensing, the
    sensing goal canceled and the server free again. ``(result, client)``."""
    stand_in, node, client, handle = sensing_goal_running(ros, goal, make_client)
    ros.result(handle.cancel_goal_async(), 10.0, "the cancel")
    answer = ros.result(handle.get_result_async(), 10.0, "the result")
    assert answer.status == GoalStatus.STATUS_CANCELED
    assert answer.result.message.startswith("canceled while sensing ")
    assert stand_in.canceled.is_set() and not node.gate.busy
    return answer.result, client


def test_cancel_mid_goal_cancels_the_sensing_goal(ros):
    """Cancel while a sensing goal runs: the server cancels that goal (whose server stops
    the robot) and ends canceled, saying what it was sensing; the next goal is served."""
    _, client = canceled_while_sensing(ros, Recognize.Goal(prior=BOX_FOOTPRINT))
    again = send(ros, client, Recognize.Goal(prior=BOX_FOOTPRINT, feature_budget=1),
                 lambda f: None)
    ros.result(again.cancel_goal_async(), 10.0, "the second cancel")
    assert ros.result(again.get_result_async(), 10.0, "the second result").status == \
        GoalStatus.STATUS_CANCELED


def test_the_cell_stopping_ends_the_goal_in_flight_and_cancels_its_sensing_goal(ros):
    """The supervisor of a cell in processes says on /april/cell/stopping why the cell
    stops: the goal sensing at that moment ends aborted with that message at once (not
    after its sensing goal's end), the sensing goal canceled, the server free again."""
    stand_in, node, _, handle = sensing_goal_running(ros, Recognize.Goal(prior=BOX_FOOTPRINT))
    result = handle.get_result_async()
    supervisor = ros.node("supervisor")
    stopping = supervisor.create_publisher(String, names.CELL_STOPPING, LATCHED)
    ros.wait_for(lambda: stopping.get_subscription_count() > 0, 10.0, "the subscription")
    stopping.publish(String(data="node controller (pid 1) ended with status -9"))
    answer = ros.result(result, 10.0, "the result")
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.message.startswith("the cell is stopping: node controller (pid 1) "
                                            "ended with status -9 (while sensing ")
    ros.wait_for(stand_in.canceled.is_set, 10.0, "the sensing goal's cancel")
    assert not node.gate.busy


def test_a_budget_of_one_goal_is_spent_and_said(ros):
    """The box's footprint, the goals' cost their sensing time (the first choice a plane:
    a top, the box's or the chamfered box's); the one goal finds nothing there: the box,
    which predicted a face there, lost weight against the ramp, which did not (their
    footprint's prior the same), by the likelihood of the miss, ``1 - (1 - miss) q``:
    between the miss rate (q = 1, its face surely under the beams) and a half (q above
    1/2 for a top's spot); the result's probabilities are the loop's, after the miss."""
    ScriptedSensing(ros.node("sensing"),
                    lambda *_: lp.SensingEnd("feature not found", "feature not found: no "
                                                                  "surface within 0.06 m"))
    recognize_server(ros, cost="time")
    handle = send(ros, client_of(ros), Recognize.Goal(prior=BOX_FOOTPRINT, feature_budget=1),
                  lambda f: None)
    answer = ros.result(handle.get_result_async(), 10.0, "the result")
    assert answer.status == GoalStatus.STATUS_ABORTED, answer.result.message
    assert answer.result.message.startswith("feature budget spent (1 goals)")
    assert answer.result.goals == 1 and len(answer.result.hypotheses) > 1
    outcome, = answer.result.goal_outcomes
    assert outcome.startswith("plane face_1 of ") and outcome.endswith(
        " missed (feature not found: no surface within 0.06 m)")
    hyps = answer.result.hypotheses
    assert sum(h.probability for h in hyps) == pytest.approx(1.0, abs=1e-9)
    best = {m: max(h.probability for h in hyps if h.model == m) for m in ("box", "ramp")}
    assert DEFAULTS["miss_rate"] * (1 - 1e-9) <= best["box"] / best["ramp"] < 0.5


def test_the_footprints_settings_reach_the_recognizer_and_each_recognition(ros):
    """footprint_outlier is the recognizer's, precision_from each recognition's."""
    node = recognize_server(ros, footprint_outlier=0.0, precision_from="features")
    assert node.recognizer.footprint_outlier == 0.0
    assert node._loop(Recognize.Goal(), None).recognition.precision_from == "features"
    assert recognize_server(ros).recognizer.footprint_outlier == DEFAULTS["footprint_outlier"]


def test_a_sensing_goal_whose_request_is_lost_is_sent_again(ros, monkeypatch):
    """The first SenseFeature goal request lost (a sensing server restarted, the old one
    still in the graph): sent again after ACCEPT_WAIT (0.5 s here), and the recognition
    goes on with its answer, its budget of one goal spent by that one."""
    from april_recognition import sensing_goal
    monkeypatch.setattr(sensing_goal, "ACCEPT_WAIT", 0.5)
    stand_in = ScriptedSensing(ros.node("sensing"),
                               lambda *_: lp.SensingEnd("feature not found", "feature not "
                                                        "found: no surface within 0.06 m"))
    node = recognize_server(ros, cost="time")
    real, lost = node.sense_client.send_goal_async, []

    def lossy(goal, **kwargs):
        if not lost:
            lost.append(time.monotonic())
            return Future()                                  # never answered
        return real(goal, **kwargs)

    node.sense_client.send_goal_async = lossy
    handle = send(ros, client_of(ros), Recognize.Goal(prior=BOX_FOOTPRINT, feature_budget=1),
                  lambda f: None)
    answer = ros.result(handle.get_result_async(), 10.0, "the result")
    assert lost and len(stand_in.goals) == 1
    assert answer.result.message.startswith("feature budget spent (1 goals)")
    assert answer.result.goals == 1


def test_a_goal_whose_acceptance_is_lost_is_canceled_when_the_one_sent_again_is_refused(
        ros, monkeypatch):
    """The first SenseFeature goal accepted by the server, its acceptance lost on the way
    back (the goal runs, no one waits for it): the goal sent again after ACCEPT_WAIT is
    refused (the server runs one at a time), so every goal of the server is canceled (the
    orphan stops) and the one sent next runs, waited for; a cancel ends it."""
    from april_recognition import sensing_goal
    monkeypatch.setattr(sensing_goal, "ACCEPT_WAIT", 0.5)
    stand_in = ScriptedSensing(ros.node("sensing"), one_at_a_time=True)
    node = recognize_server(ros)
    real, lost = node.sense_client.send_goal_async, []

    def lossy(goal, **kwargs):
        sending = real(goal, **kwargs)
        if not lost:
            lost.append(sending)
            return Future()                 # its acceptance never comes back
        return sending

    node.sense_client.send_goal_async = lossy
    feedback = []
    handle = send(ros, client_of(ros), Recognize.Goal(prior=BOX_FOOTPRINT),
                  lambda f: feedback.append(f.feedback))
    ros.wait_for(lambda: stand_in.cancels >= 1, 10.0, "the orphan's cancel")
    assert lost[0].result().accepted                          # it had run, unwaited for
    ros.wait_for(lambda: node.sensing is not None, 10.0, "a goal sent again, waited for")
    assert len(stand_in.goals) >= 2 and stand_in.running == 1    # that one alone runs
    ros.result(handle.cancel_goal_async(), 10.0, "the cancel")
    answer = ros.result(handle.get_result_async(), 10.0, "the result")
    assert answer.status == GoalStatus.STATUS_CANCELED
    ros.wait_for(lambda: stand_in.running == 0, 10.0, "every sensing goal ended")


def test_a_goal_keeps_its_timeout_while_the_recognition_computes(ros, monkeypatch):
    """A decision that takes 2 s and a goal of 1 s: the goal ends aborted within 1.5 s,
    saying what it was doing; the server serves the next goal."""
    decide = ac.ActiveRecognition.decide

    def slow(self):
        time.sleep(2.0)
        return decide(self)

    monkeypatch.setattr(ac.ActiveRecognition, "decide", slow)
    _, _, client, answer, took = one_second_goal(ros)
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.message == ("timeout: the goal's 1 s passed while choosing the "
                                     "next feature")
    assert took < 1.5
    monkeypatch.setattr(ac.ActiveRecognition, "decide", decide)
    served_after(ros, client)


def one_second_goal(ros) -> tuple:
    """A Recognize goal of the box's footprint with a timeout of 1 s, to a server whose
    sensing goals (the stand-in's) run until canceled: ``(stand-in, server, client,
    answer, wall s it took)``."""
    stand_in = ScriptedSensing(ros.node("sensing"))
    node = recognize_server(ros)
    client = client_of(ros)
    goal = Recognize.Goal(prior=BOX_FOOTPRINT)
    goal.timeout.sec = 1
    started = time.monotonic()
    handle = send(ros, client, goal, lambda f: None)
    answer = ros.result(handle.get_result_async(), 10.0, "the result")
    return stand_in, node, client, answer, time.monotonic() - started


def served_after(ros, client) -> None:
    """The server takes the next goal (one goal, canceled: it ends canceled)."""
    again = send(ros, client, Recognize.Goal(prior=BOX_FOOTPRINT, feature_budget=1),
                 lambda f: None)
    ros.result(again.cancel_goal_async(), 10.0, "the cancel")
    assert ros.result(again.get_result_async(), 10.0, "the next result").status == \
        GoalStatus.STATUS_CANCELED


def test_a_sensing_server_silent_for_sensing_silence_ends_the_recognition_naming_it(
        ros, monkeypatch):
    """A sensing server that sends no feedback (hung, or killed and not yet seen gone):
    SENSING_SILENCE after its goal's acceptance (0.6 s here), the recognition ends aborted
    naming it, its goal canceled; not before."""
    monkeypatch.setattr(names, "SENSING_SILENCE", 0.6)
    stand_in, node, _, handle = sensing_goal_running(
        ros, Recognize.Goal(prior=BOX_FOOTPRINT), heartbeat=False)
    result = handle.get_result_async()
    began = time.monotonic()
    answer = ros.result(result, 10.0, "the result")
    took = time.monotonic() - began
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.message.startswith("sensing server silent: no feedback for 0.6 s "
                                            "while sensing ")
    assert 0.4 < took < 3.0
    ros.wait_for(stand_in.canceled.is_set, 10.0, "the sensing goal's cancel")
    assert not node.gate.busy
    assert node.faulted                          # a fault of the cell: ERROR on /diagnostics


def test_a_sensing_server_that_keeps_its_heartbeat_is_waited_for(ros, monkeypatch):
    """The same, the server's feedback coming every 20 ms: the goal still sensing after
    three times SENSING_SILENCE; a cancel ends it."""
    monkeypatch.setattr(names, "SENSING_SILENCE", 0.3)
    stand_in, _, _, handle = sensing_goal_running(ros, Recognize.Goal(prior=BOX_FOOTPRINT))
    result = handle.get_result_async()
    time.sleep(3 * names.SENSING_SILENCE)
    assert not result.done() and not stand_in.canceled.is_set()
    ros.result(handle.cancel_goal_async(), 10.0, "the cancel")
    assert ros.result(result, 10.0, "the result").status == GoalStatus.STATUS_CANCELED


def test_a_goal_keeps_its_timeout_while_a_sensing_goal_runs(ros):
    """A goal of 1 s and a sensing server that never ends its goals by itself: the
    sensing goal is sent with what is left of the second as its timeout, and when its
    server has not ended it SENSING_GRACE past the deadline, it is canceled, its end
    waited for, and the goal ends aborted saying so; the server serves the next goal at
    once."""
    from april_recognition import sensing_goal as rs
    stand_in, node, client, answer, took = one_second_goal(ros)
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.message.startswith("timeout: the goal's 1 s passed while sensing ")
    assert answer.result.message.endswith(", whose server did not end it; its goal canceled "
                                          "(its server stops the robot)")
    sent, = stand_in.goals
    assert 0.0 < sent.timeout.sec + 1e-9 * sent.timeout.nanosec <= 1.0
    assert 1.0 + rs.SENSING_GRACE - 0.2 < took < 1.0 + 2 * rs.SENSING_GRACE + 0.5
    assert stand_in.canceled.is_set() and not node.gate.busy
    served_after(ros, client)


def _late(goal: Recognize.Goal) -> Recognize.Goal:
    goal.timeout.sec = -5
    return goal


@pytest.mark.parametrize(("goal", "message"), [
    (Recognize.Goal(position_precision=float("nan")),
     "bad goal: position_precision nan is not a finite value >= 0"),
    (_late(Recognize.Goal()), "bad goal: timeout -5 s is negative (0: the server's "
                              "goal_timeout)"),
])
def test_a_bad_goal_is_aborted_naming_the_field(ros, goal, message):
    recognize_server(ros)
    goal.prior.covariance = [1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 1e-3]
    goal.prior.x, goal.prior.y = 0.6, 0.0
    handle = send(ros, client_of(ros), goal, lambda f: None)
    answer = ros.result(handle.get_result_async(), 10.0, "the result")
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.message == message


def test_a_prior_half_given_is_refused_naming_the_field_not_taken_for_none(ros):
    """A prior whose covariance is all zero is "none: the vision's"; one with a number
    besides (here a NaN x) is a client's mistake, refused at once naming the field."""
    recognize_server(ros)
    goal = Recognize.Goal()
    goal.prior.x = float("nan")
    handle = send(ros, client_of(ros), goal, lambda f: None)
    answer = ros.result(handle.get_result_async(), 10.0, "the result")
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.message.startswith("bad goal: prior.x is nan but prior.covariance "
                                            "is all zero (no prior)")


def ended_within_its_second(ros, client, goal) -> tuple:
    """Send ``goal`` with a timeout of 1 s: its result, after at most 1.5 s, and the
    phases its feedback said, ``(answer, phases)``."""
    phases = []
    goal.timeout.sec = 1
    started = time.monotonic()
    handle = send(ros, client, goal, lambda f: phases.append(f.feedback.phase))
    answer = ros.result(handle.get_result_async(), 10.0, "the result")
    assert time.monotonic() - started < 1.5
    return answer, phases


def test_no_footprint_and_no_sensing_server_wait_within_the_goals_timeout(ros):
    recognize_server(ros)
    client = client_of(ros)
    goal = Recognize.Goal()
    answer, phases = ended_within_its_second(ros, client, goal)
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.message == ("timeout: still waiting for a footprint on "
                                     "/april/vision/footprints after 1 s (the goal's "
                                     "timeout)")
    assert phases == ["waiting for a footprint on /april/vision/footprints"]
    goal.prior = BOX_FOOTPRINT
    phases.clear()
    handle = send(ros, client, goal, lambda f: phases.append(f.feedback.phase))
    answer = ros.result(handle.get_result_async(), 10.0, "the result")
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.message == ("timeout: still waiting for the /april/sense_feature "
                                     "server after 1 s (the goal's timeout)")
    assert "waiting for the /april/sense_feature server" in phases
