"""The ROS 2 shell of recognition: features in, hypotheses out.

Run: ``ros2 run april_recognition recognition_node`` (here: ``april run april_recognition
recognition_node``). The recognition is april_recognition.recognizer; this node keeps the
features that arrive and publishes the hypotheses after each.
"""

import sys

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_msgs.msg import Header
from std_srvs.srv import Trigger

from april_description import names
from april_interfaces.msg import Feature, Footprint, ObjectHypothesisArray
from april_recognition.conversions import (
    RECOGNIZER_PARAMETERS,
    hypothesis_msg,
    prior_from_msg,
    recognizer_from,
    sensed_from_msg,
)
from april_recognition.sensed import InputError
from april_ros import parameters as params
from april_ros.run_node import run

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


class RecognitionNode(Node):
    """Recognizes and locates an object from the features sensed so far.

    Parameters (read-only; ``ros2 param describe`` explains each)
        models_file (string): the model library; empty for april_description's.
        gate (double, 0-1): confidence of the chi-square gates (0.99).
        max_nulls (integer): sensed features that may be spurious (2).
        support_height (double, m): world height of the surface objects rest on (0.20,
            the cell's table); negative: not known.
        crossing_jump (double, m): the sensing server's jump_threshold (0.005): the
            models' edges are where its crossings find them; 0: where the models have
            them.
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
        super().__init__(names.RECOGNITION_NODE, **kwargs)
        p = params.declare(self, {
            **RECOGNIZER_PARAMETERS,
            "prior_topic": (names.RECOGNITION_PRIOR, params.plain(
                params.STRING, "Footprint prior topic (april_interfaces/Footprint); "
                               "empty: none")),
        })
        self.library, self.recognizer, self.support = recognizer_from(p)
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
            self.prior = prior_from_msg(msg)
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
