"""The ROS 2 shell of recognition: features in, hypotheses out.

Run: ``ros2 run april_recognition recognition_node`` (here: ``april run april_recognition
recognition_node``). The recognition is april_recognition.recognizer; this node keeps the
features that arrive and publishes the hypotheses after each.
"""

import sys

from rclpy.node import Node
from std_msgs.msg import Header
from std_srvs.srv import Trigger

from april_description import names
from april_description.parameters import Parameter, documented
from april_interfaces.msg import Feature, Footprint, ObjectHypothesisArray
from april_recognition.conversions import (
    hypothesis_msg,
    prior_from_msg,
    recognizer_from,
    sensed_from_msg,
)
from april_recognition.health import recognition_node_health
from april_recognition.recognizer import PARAMETERS as RECOGNIZER_PARAMETERS
from april_recognition.sensed import InputError
from april_ros.diagnostics import Diagnostics
from april_ros.parameters import declare_table
from april_ros.qos import LATCHED
from april_ros.run_node import run

#: The node's parameters: the recognizer's (april_recognition.recognizer.PARAMETERS) and
#: where the prior comes from.
PARAMETERS = {
    **RECOGNIZER_PARAMETERS,
    "prior_topic": Parameter(names.RECOGNITION_PRIOR, "Where the fixed vision's footprint "
                                                      "of the object comes from "
                                                      "(april_interfaces/Footprint, world); "
                                                      "empty: no prior"),
}


@documented(PARAMETERS)
class RecognitionNode(Node):
    """Recognizes and locates an object from the features sensed so far.

    Parameters (read-only; ``ros2 param describe`` explains each), from ``PARAMETERS``
{parameters}

    Subscribed topics
        /april/features (april_interfaces/Feature): each sensed feature, world frame. A
            feature that is not one (a NaN, a covariance that is not PSD, an unknown kind)
            is refused with an error naming its id; the hypotheses held stay.
        /april/recognition/prior (april_interfaces/Footprint, the default prior_topic).

    Published topics
        /april/hypotheses (april_interfaces/ObjectHypothesisArray, transient local): the
            hypotheses, best first, after each feature, the prior and a reset.
        /diagnostics (diagnostic_msgs/DiagnosticArray): once a second of wall time, the
            node's health (april_recognition.health: features held, hypotheses, inputs
            refused; docs/diagnostics.md).

    Services
        /april/recognition/reset (std_srvs/Trigger): forget the features and the prior.
    """

    def __init__(self, **kwargs):
        super().__init__(names.RECOGNITION_NODE, **kwargs)
        p = declare_table(self, PARAMETERS)
        self.library, self.recognizer, self.support = recognizer_from(p)
        self.features, self.ids, self.prior = [], [], None
        self.hypotheses_pub = self.create_publisher(ObjectHypothesisArray, names.HYPOTHESES,
                                                    LATCHED)
        self.create_subscription(Feature, names.FEATURES, self._on_feature, 10)
        if p["prior_topic"]:
            self.create_subscription(Footprint, p["prior_topic"], self._on_prior, 10)
        self.create_service(Trigger, names.RECOGNITION_RESET, self._on_reset)
        self.refused, self.refused_last = 0, ""      # since the last report
        self.hypotheses: list = []                     # the last published, best first
        self.diagnostics = Diagnostics(self, "recognition", self._health)
        self._publish()

    def _health(self, _elapsed: float):
        refused, self.refused = self.refused, 0
        best = ""
        if self.hypotheses:
            h = self.hypotheses[0]
            best = f"{h.model}, probability {h.probability:.3f}"
        return recognition_node_health(features=len(self.features),
                                       hypotheses=len(self.hypotheses), best=best,
                                       refused=refused, refused_last=self.refused_last)

    def _refused(self, text: str) -> None:
        self.get_logger().error(text)
        self.refused += 1
        self.refused_last = text

    def _on_feature(self, msg: Feature) -> None:
        try:
            feature = sensed_from_msg(msg)
        except (InputError, ValueError) as error:
            self._refused(f"feature refused, hypotheses kept: {error}")
            return
        self.features.append(feature)
        self.ids.append(msg.id)
        self._publish()

    def _on_prior(self, msg: Footprint) -> None:
        try:
            self.prior = prior_from_msg(msg)
        except InputError as error:
            self._refused(f"prior refused, hypotheses kept: {error}")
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
        self.hypotheses = []
        if self.features or self.prior is not None:
            result = self.recognizer.recognize(self.features, self.prior, self.support)
            self.hypotheses = list(result.hypotheses)
            out.hypotheses = [hypothesis_msg(h, self.ids) for h in result.hypotheses]
            out.nodes_expanded = result.nodes_expanded
        self.hypotheses_pub.publish(out)


def main(args=None) -> int:
    """``ros2 run april_recognition recognition_node``: run the node until Ctrl-C."""
    return run(RecognitionNode, "recognition_node", args)


if __name__ == "__main__":
    sys.exit(main())
