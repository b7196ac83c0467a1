"""The ROS 2 shell of recognition: features in, hypotheses out.

Run: ``ros2 run april_recognition recognition_node`` (here: ``april run april_recognition
recognition_node``). The recognition is april_recognition.recognizer; this node keeps the
features that arrive and publishes the hypotheses after each.
"""

import sys

import numpy as np
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_msgs.msg import Header
from std_srvs.srv import Trigger

import april_spmodel as sp
from april_description import names
from april_description.models import load_models
from april_interfaces.msg import (
    Feature,
    FeaturePairing,
    Footprint,
    ObjectHypothesis,
    ObjectHypothesisArray,
)
from april_recognition.models import compile_library
from april_recognition.recognizer import Recognizer
from april_recognition.sensed import InputError, Support, footprint, sensed_feature
from april_ros import messages
from april_ros import parameters as params
from april_ros.run_node import run

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def hypothesis_msg(h, sensed_ids) -> ObjectHypothesis:
    """A recognizer Hypothesis as april_interfaces/ObjectHypothesis (world frame)."""
    msg = ObjectHypothesis(model=h.model, score=float(h.score),
                           probability=float(h.probability),
                           pose=messages.pose_with_covariance_msg(
                               *sp.to_pose_with_covariance(h.x, h.cov)))
    msg.spmodel_covariance = [float(v) for v in np.ravel(h.cov)]
    msg.pairings = [FeaturePairing(sensed_id=int(i), model_feature=name or "")
                    for i, name in zip(sensed_ids, h.pairings, strict=True)]
    return msg


def sensed_from_msg(msg: Feature):
    """A SensedFeature of a Feature message; an edge's length is the distance between its
    two support points (the sensed points, a lower bound of the edge's)."""
    kind, x, cov = messages.feature_from_msg(msg)
    points = np.array([[p.x, p.y, p.z] for p in msg.support_points]).reshape(-1, 3)
    length = 0.0
    if kind == sp.EDGE and len(points) >= 2:
        length = float(np.linalg.norm(points[-1] - points[0]))
    return sensed_feature(kind, x, cov, length, points if kind == sp.PLANE else (),
                          f"feature id {msg.id}")


class RecognitionNode(Node):
    """Recognizes and locates an object from the features sensed so far.

    Parameters (read-only; ``ros2 param describe`` explains each)
        models_file (string): the model library; empty for april_description's.
        gate (double, 0-1): confidence of the chi-square gates (0.99).
        max_nulls (integer): sensed features that may be spurious (2).
        support_height (double, m): world height of the surface objects rest on (0.20,
            the cell's table); negative: not known.
        prior_topic (string): where the fixed vision's footprint of the object comes from
            (april_interfaces/Footprint, world); empty: no prior.

    Subscribed topics
        /april/features (april_interfaces/Feature): each sensed feature, world frame. A
            feature that is not one (a NaN, a covariance that is not PSD, an unknown kind)
            is refused with an error naming its id; the hypotheses held stay.
        /april/recognition/prior (april_interfaces/Footprint, the default prior_topic).

    Published topics
        /april/hypotheses (april_interfaces/ObjectHypothesisArray, transient local): the
            hypotheses, best first, after each feature, the prior and a reset.

    Services
        /april/recognition/reset (std_srvs/Trigger): forget the features and the prior.
    """

    def __init__(self, **kwargs):
        super().__init__("april_recognition", **kwargs)
        p = params.declare(self, {
            "models_file": ("", params.plain(params.STRING, "Object model library; empty: "
                                                            "april_description's")),
            "gate": (0.99, params.double(0.5, 0.999999, "Confidence of the chi-square "
                                                        "gates of the constraints")),
            "max_nulls": (2, params.integer(0, 20, "Sensed features that may be spurious "
                                                   "(the null branch)")),
            "support_height": (0.20, params.double(-1.0, 2.0, "World height of the surface "
                                                              "objects rest on, m; negative: "
                                                              "not known")),
            "prior_topic": (names.RECOGNITION_PRIOR, params.plain(
                params.STRING, "Footprint prior topic (april_interfaces/Footprint); "
                               "empty: none")),
        })
        self.library = load_models(p["models_file"] or None)
        self.recognizer = Recognizer(compile_library(self.library), gate=p["gate"],
                                     max_nulls=p["max_nulls"])
        self.support = Support(p["support_height"]) if p["support_height"] >= 0 else None
        self.features, self.ids, self.prior = [], [], None
        self.hypotheses_pub = self.create_publisher(ObjectHypothesisArray, names.HYPOTHESES,
                                                    LATCHED)
        self.create_subscription(Feature, names.FEATURES, self._on_feature, 10)
        if p["prior_topic"]:
            self.create_subscription(Footprint, p["prior_topic"], self._on_prior, 10)
        self.create_service(Trigger, names.RECOGNITION_RESET, self._on_reset)
        self._publish()

    def _on_feature(self, msg: Feature) -> None:
        try:
            feature = sensed_from_msg(msg)
        except (InputError, ValueError) as error:
            self.get_logger().error(f"feature refused, hypotheses kept: {error}")
            return
        self.features.append(feature)
        self.ids.append(msg.id)
        self._publish()

    def _on_prior(self, msg: Footprint) -> None:
        try:
            self.prior = footprint(msg.x, msg.y, msg.yaw, msg.covariance,
                                   f"footprint {msg.id}")
        except InputError as error:
            self.get_logger().error(f"prior refused, hypotheses kept: {error}")
            return
        self._publish()

    def _on_reset(self, _request, response):
        self.features, self.ids, self.prior = [], [], None
        self._publish()
        response.success, response.message = True, "features and prior forgotten"
        return response

    def _publish(self) -> None:
        out = ObjectHypothesisArray(header=Header(stamp=self.get_clock().now().to_msg(),
                                                  frame_id=names.WORLD_FRAME),
                                    features=len(self.features))
        if self.features or self.prior is not None:
            result = self.recognizer.recognize(self.features, self.prior, self.support)
            out.hypotheses = [hypothesis_msg(h, self.ids) for h in result.hypotheses]
            out.nodes_expanded = result.nodes_expanded
        self.hypotheses_pub.publish(out)


def main(args=None) -> int:
    """``ros2 run april_recognition recognition_node``: run the node until Ctrl-C."""
    return run(RecognitionNode, "recognition_node", args)


if __name__ == "__main__":
    sys.exit(main())
