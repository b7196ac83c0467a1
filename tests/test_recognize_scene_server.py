"""The RecognizeScene action over ROS, against a SenseFeature server whose goals are
answered on the scene's true objects (april_recognition.synthetic.SceneOracle): the same
goals and the same answers as the offline loop for the same sensing, with feedback
naming the object and /april/objects holding the answer; a cancel mid-goal; a malformed
footprint refused naming it; no footprints, waited for within the goal's timeout."""

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from node_tools import ScriptedSensing
from test_recognize_server import (
    DEFAULTS,
    canceled_while_sensing,
    ended_within_its_second,
    footprint_of,
    location_of,
    recognize_server,
    send,
)
from test_recognize_server import client_of as recognize_client

from april_bringup.active import OracleSensing, run_recognition
from april_description import names
from april_description.cell import load_cell
from april_interfaces.action import RecognizeScene
from april_interfaces.msg import ObjectPoseArray
from april_recognition import loop as lp
from april_recognition import scene as scn
from april_recognition import synthetic as syn
from april_recognition.conversions import prior_from_msg, recognizer_from
from april_recognition.sensable import Sensable, SensingLimits
from april_ros.qos import LATCHED
from april_sensing.planning import Settings

#: A T block and, 4 cm from its +y side, a wedge (tests/test_scene.py's pair): model
#: frames x, y, yaw in world.
POSES = {"t_block": (0.62, -0.06, 0.0), "wedge": (0.70, 0.13, 0.0)}


def client_of(ros):
    return recognize_client(ros, RecognizeScene, names.RECOGNIZE_SCENE)


def oracle(recognizer, limits, seed: int) -> syn.SceneOracle:
    rngs = np.random.default_rng(seed).spawn(len(POSES))
    return syn.SceneOracle([syn.SensingOracle(recognizer.models[m],
                                              np.array([x, y, 0.2, 0.0, 0.0, yaw]), limits,
                                              rng)
                            for (m, (x, y, yaw)), rng in zip(POSES.items(), rngs,
                                                             strict=True)])


def test_the_scene_server_and_the_offline_loop_send_the_same_goals_and_answer_alike(ros):
    """Two objects 4 cm apart, each goal answered on the true objects by the same oracle:
    through the server over ROS and through the ROS-free loop, the same goals to the same
    places and the same answers; the feedback names the object each goal is for and the
    hypotheses left of each; /april/objects holds both answers."""
    prints = [footprint_of(m, pose) for m, pose in POSES.items()]
    _, recognizer, support = recognizer_from(DEFAULTS)
    settings = Settings.from_cell(load_cell())
    limits = SensingLimits.from_settings(settings)
    sensable = Sensable(recognizer.models, limits)
    scene = scn.SceneRecognition(recognizer, sensable, [prior_from_msg(f) for f in prints],
                                 support, DEFAULTS["standoff"])
    offline = run_recognition(lp.RecognitionLoop(scene, DEFAULTS["standoff"],
                                                 DEFAULTS["sense_timeout"]),
                              OracleSensing(oracle(recognizer, limits, 3)))
    assert offline.finish.recognized, offline.finish.message

    stand_in = ScriptedSensing(ros.node("sensing"), oracle(recognizer, limits, 3).sense,
                               settings)
    recognize_server(ros)
    answers = []
    ros.node("listener").create_subscription(ObjectPoseArray, names.OBJECTS,
                                             answers.append, LATCHED)
    feedback = []
    handle = send(ros, client_of(ros), RecognizeScene.Goal(footprints=prints),
                  lambda f: feedback.append(f.feedback))
    answer = ros.result(handle.get_result_async(), 30.0, "the scene's recognition")
    result = answer.result
    assert answer.status == GoalStatus.STATUS_SUCCEEDED, result.message
    assert len(stand_in.goals) == len(offline.goals)
    for goal, record in zip(stand_in.goals, offline.goals, strict=True):
        np.testing.assert_allclose(location_of(goal.hypothesis.pose), record.candidate.x,
                                   atol=1e-9)
    labels = [scene.objects[i].label for i, _ in scene.history]
    assert result.goal_outcomes == [f"{who}: {r.outcome}"
                                    for who, r in zip(labels, offline.goals, strict=True)]
    assert result.message == offline.finish.message
    assert list(result.object_names) == ["footprint 1", "footprint 2"]
    assert list(result.recognized) == [True, True]
    assert [o.model for o in result.objects] == ["t_block", "wedge"]
    for msg, obj in zip(result.objects, scene.objects, strict=True):
        np.testing.assert_allclose(location_of(msg.pose.pose), obj.best.x, atol=1e-7)
    assert result.goals == scene.goals == len(offline.goals)
    sensing = [f for f in feedback if f.phase == "sensing"]
    assert [f.object for f in sensing] == labels
    assert all(list(f.object_names) == ["footprint 1", "footprint 2"] for f in sensing)
    assert all(len(f.hypotheses_left) == 2 for f in sensing)
    ros.wait_for(lambda: answers and len(answers[-1].objects) == 2, 5.0, "/april/objects")
    assert [(o.name, o.model) for o in answers[-1].objects] == [
        ("footprint 1", "t_block"), ("footprint 2", "wedge")]


def test_cancel_mid_goal_cancels_the_sensing_goal_and_the_scene(ros):
    goal = RecognizeScene.Goal(footprints=[footprint_of(m, p) for m, p in POSES.items()])
    result, _ = canceled_while_sensing(ros, goal, client_of)
    assert list(result.object_names) == ["footprint 1", "footprint 2"]
    assert list(result.recognized) == [False, False]
    assert all(m.startswith("not finished: canceled while sensing ")
               for m in result.object_messages)


@pytest.mark.parametrize(("field", "value", "message"), [
    ("x", float("nan"), "bad goal: footprints[1]: footprint 0: x is not finite: nan"),
    ("covariance", [1.0, 0, 0, 0, -1.0, 0, 0, 0, 1.0],
     "bad goal: footprints[1]: footprint 0: covariance is not positive semi-definite"),
])
def test_a_malformed_footprint_is_refused_naming_it(ros, field, value, message):
    stand_in = ScriptedSensing(ros.node("sensing"))
    recognize_server(ros)
    bad = footprint_of("wedge", POSES["wedge"])
    setattr(bad, field, value)
    goal = RecognizeScene.Goal(footprints=[footprint_of("t_block", POSES["t_block"]), bad])
    handle = send(ros, client_of(ros), goal, lambda f: None)
    answer = ros.result(handle.get_result_async(), 10.0, "the result")
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.message.startswith(message), answer.result.message
    assert not stand_in.goals and not answer.result.objects


def test_more_footprints_than_a_scene_takes_are_refused_at_once(ros):
    from april_recognition.scene import MAX_FOOTPRINTS

    stand_in = ScriptedSensing(ros.node("sensing"))
    recognize_server(ros)
    many = [footprint_of("wedge", POSES["wedge"])] * (MAX_FOOTPRINTS + 1)
    handle = send(ros, client_of(ros), RecognizeScene.Goal(footprints=many), lambda f: None)
    answer = ros.result(handle.get_result_async(), 10.0, "the result")
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.message == (f"bad goal: footprints: {MAX_FOOTPRINTS + 1} "
                                     f"footprints, more than a scene takes "
                                     f"({MAX_FOOTPRINTS})")
    assert not stand_in.goals


def test_no_footprints_are_waited_for_within_the_goals_timeout(ros):
    recognize_server(ros)
    answer, phases = ended_within_its_second(ros, client_of(ros), RecognizeScene.Goal())
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.message == ("timeout: still waiting for the footprints on "
                                     "/april/vision/footprints after 1 s (the goal's "
                                     "timeout)")
    assert phases == ["waiting for the footprints on /april/vision/footprints"]
