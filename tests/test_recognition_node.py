"""The recognition node over ROS: features in one by one, hypotheses out, narrowing."""

import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from node_tools import Inbox
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

import april_spmodel as sp
from april_description import names
from april_description.models import load_models
from april_description.parameters import markdown
from april_interfaces.msg import Feature, Footprint, ObjectHypothesisArray
from april_recognition import recognition_node as node_module
from april_recognition import recognize_server
from april_recognition import synthetic as syn
from april_recognition.models import compile_library
from april_recognition.recognition_node import RecognitionNode
from april_ros import messages
from april_ros.qos import LATCHED

MODELS = compile_library(load_models())


def recognition_node(ros, **parameters):
    overrides = [Parameter(k, value=v) for k, v in parameters.items()]
    return ros.add(RecognitionNode(context=ros.context, parameter_overrides=overrides))


def feature_msgs(name, pose, rng):
    """The Feature messages of every face but the base of model ``name`` at ``pose``."""
    model = MODELS[name]
    out = []
    for k, face in enumerate(f for f in model.model.faces if f is not model.model.base_face):
        f = syn.observe(model, face.name, pose, rng)
        out.append(messages.feature_msg(SimpleNamespace(kind=f.kind, x=f.x, cov=f.cov,
                                                        points=f.support_points),
                                        100 + k, messages.stamp(1.0)))
    return out


def footprint_msg(name, pose) -> Footprint:
    model = MODELS[name]
    centre = sp.oplus(pose, np.r_[model.model.footprint_origin, 0.0, 0, 0, 0])[:2]
    yaw = (pose[5] + np.pi / 2) % np.pi - np.pi / 2
    return Footprint(x=float(centre[0]), y=float(centre[1]), yaw=float(yaw),
                     covariance=np.diag([2.5e-5, 2.5e-5, 1.2e-3]).ravel().tolist())


def test_hypotheses_narrow_as_features_come_and_a_reset_forgets_them(ros):
    node = recognition_node(ros)
    probe = ros.node("probe")
    inbox = Inbox(probe, ObjectHypothesisArray, names.HYPOTHESES, LATCHED)
    features = probe.create_publisher(Feature, names.FEATURES, 10)
    prior = probe.create_publisher(Footprint, names.RECOGNITION_PRIOR, 10)
    ros.wait_for(lambda: len(inbox) > 0 and features.get_subscription_count() > 0
                 and prior.get_subscription_count() > 0, 10.0, "the node")
    assert inbox.last.features == 0 and not inbox.last.hypotheses
    rng = np.random.default_rng(7)
    pose = syn.random_resting_pose(rng)
    prior.publish(footprint_msg("chamfered_box", pose))
    ros.wait_for(lambda: len(inbox.last.hypotheses) > 0, 10.0, "the prior's hypotheses")
    def plausible():        # the models holding more than 1 % of the probability
        mass = {}
        for h in inbox.last.hypotheses:
            mass[h.model] = mass.get(h.model, 0.0) + h.probability
        return sorted(m for m, p in mass.items() if p > 0.01)

    models = [plausible()]
    for k, msg in enumerate(feature_msgs("chamfered_box", pose, rng)):
        features.publish(msg)
        ros.wait_for(lambda k=k: inbox.last.features == k + 1, 10.0, f"feature {k}")
        models.append(plausible())
    assert len(models[0]) == len(MODELS)               # the prior allows every model
    sizes = [len(m) for m in models]
    assert sizes == sorted(sizes, reverse=True), models        # they narrow ...
    assert models[-1] == ["chamfered_box"]                     # ... to the object
    best = inbox.last.hypotheses[0]
    assert best.model == "chamfered_box" and best.probability > 0.5
    assert best.footprint_left_out is False             # the footprint agrees
    assert [p.sensed_id for p in best.pairings] == list(range(100, 106))
    paired = [p.model_feature for p in best.pairings]
    # A face paired with a face of the model, or (a rare 99 % gate's miss) left spurious:
    # an empty name.
    assert all(m.startswith("face_") or m == "" for m in paired) and paired.count("") <= 1
    np.testing.assert_allclose([best.pose.pose.position.x, best.pose.pose.position.y],
                               pose[:2], atol=0.005)
    assert inbox.last.nodes_expanded > 0
    # A late subscriber sees the current answer (transient local).
    late = Inbox(ros.node("late"), ObjectHypothesisArray, names.HYPOTHESES, LATCHED)
    ros.wait_for(lambda: len(late) > 0, 10.0, "the latched hypotheses")
    assert late.last.hypotheses[0].model == "chamfered_box"
    client = probe.create_client(Trigger, names.RECOGNITION_RESET)
    assert client.wait_for_service(timeout_sec=10.0)
    answer = ros.result(client.call_async(Trigger.Request()), 10.0, "the reset")
    assert answer.success
    ros.wait_for(lambda: inbox.last.features == 0 and not inbox.last.hypotheses, 10.0,
                 "the empty answer")
    assert node.features == [] and node.prior is None


def test_a_bad_feature_is_refused_and_the_hypotheses_are_kept(ros):
    node = recognition_node(ros)
    probe = ros.node("probe")
    inbox = Inbox(probe, ObjectHypothesisArray, names.HYPOTHESES, LATCHED)
    features = probe.create_publisher(Feature, names.FEATURES, 10)
    ros.wait_for(lambda: len(inbox) > 0 and features.get_subscription_count() > 0, 10.0,
                 "the node")
    rng = np.random.default_rng(8)
    pose = syn.random_resting_pose(rng)
    good = feature_msgs("box", pose, rng)[0]
    features.publish(good)
    ros.wait_for(lambda: inbox.last.features == 1, 10.0, "the good feature")
    held = [h.model for h in inbox.last.hypotheses]
    assert held
    bad = feature_msgs("box", pose, rng)[1]
    bad.id = 77
    bad.spmodel_covariance = (-np.eye(6)).ravel().tolist()
    count = len(inbox)
    features.publish(bad)
    time.sleep(0.5)                                  # nothing is published for it ...
    assert len(inbox) == count and len(node.features) == 1
    assert [h.model for h in inbox.last.hypotheses] == held     # ... and the answer stays


def test_parameters_are_described(ros):
    node = recognition_node(ros, gate=0.95, max_nulls=1)
    described = node.describe_parameter("gate")
    assert described.read_only and "chi-square" in described.description
    assert node.recognizer.gate == 0.95 and node.recognizer.max_nulls == 1
    assert node.describe_parameter("support_height").floating_point_range[0].from_value == -1.0


def test_the_docs_and_the_docstrings_list_the_parameters_from_their_tables():
    """docs/recognition.md carries each recognition node's parameter table as rendered from
    the node's PARAMETERS, and the nodes' docstrings list every parameter they declare."""
    doc = (Path(__file__).resolve().parents[1] / "docs" / "recognition.md").read_text()
    for module in (node_module, recognize_server):
        assert markdown(module.PARAMETERS) in doc, module.__name__
    for cls, table in ((node_module.RecognitionNode, node_module.PARAMETERS),
                       (recognize_server.RecognizeServerNode, recognize_server.PARAMETERS)):
        assert "{parameters}" not in cls.__doc__
        for name, p in table.items():
            assert f"{name} ({p.kind}" in cls.__doc__ and p.description in cls.__doc__


def test_a_hypothesis_message_says_whether_it_takes_the_footprint_for_a_gross_error():
    """ObjectHypothesis.footprint_left_out carries the hypothesis's own flag."""
    from april_recognition.conversions import hypothesis_msg
    from april_recognition.recognizer import Hypothesis

    for flag in (True, False):
        h = Hypothesis("box", np.zeros(6), np.eye(6) * 1e-6, ("face_1",), 1.0, 1.0,
                       footprint_left_out=flag)
        msg = hypothesis_msg(h, [7])
        assert msg.footprint_left_out is flag
        assert [(q.sensed_id, q.model_feature) for q in msg.pairings] == [(7, "face_1")]
