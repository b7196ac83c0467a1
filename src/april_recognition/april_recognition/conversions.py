"""What the recognition shells share: the recognizer made from its parameters, and the
messages of hypotheses, sensed features and footprints to and from ROS (world frame);
used by recognition_node and recognize_server."""

import numpy as np

import april_spmodel as sp
from april_description.models import load_models
from april_interfaces.msg import Feature, FeaturePairing, Footprint, ObjectHypothesis
from april_recognition.models import compile_library
from april_recognition.recognizer import Recognizer
from april_recognition.sensed import InputError, Support, footprint, from_sensing
from april_ros import messages


def recognizer_from(p: dict) -> tuple:
    """``(library, Recognizer, Support or None)`` of the values of
    april_recognition.recognizer.PARAMETERS."""
    library = load_models(p["models_file"] or None)
    recognizer = Recognizer(compile_library(library, p["crossing_jump"]), gate=p["gate"],
                            max_nulls=p["max_nulls"])
    support = Support(p["support_height"]) if p["support_height"] >= 0 else None
    return library, recognizer, support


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
    points = [[p.x, p.y, p.z] for p in msg.support_points]
    return from_sensing(kind, x, cov, points, f"feature id {msg.id}")


def prior_from_msg(msg: Footprint):
    """The recognition prior of a Footprint message (its size when it has one), or of
    anything with its fields (april_sim.vision.Footprint, the simulator's own)."""
    name = f"footprint {msg.id}"
    for field_name in ("length", "width", "middle"):    # checked even without a size
        if not np.isfinite(getattr(msg, field_name)):
            raise InputError(f"{name}: {field_name} is not finite: {getattr(msg, field_name)}")
    size = [msg.length, msg.width] if msg.size_std != 0.0 else None
    return footprint(msg.x, msg.y, msg.yaw, msg.covariance, name, size, msg.size_std,
                     msg.area, msg.middle if size is not None else None)
