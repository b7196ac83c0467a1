"""What the recognition shells share: the recognizer made from its parameters, and the
messages of hypotheses, sensed features, footprints, sensing goals' ends and the scene's
answer to and from ROS (world frame); used by recognition_node and recognize_server."""

import numpy as np
from action_msgs.msg import GoalStatus
from geometry_msgs.msg import Pose

import april_spmodel as sp
from april_description import names
from april_description.models import load_models
from april_interfaces.msg import (
    Feature,
    FeaturePairing,
    Footprint,
    ObjectHypothesis,
    ObjectPose,
    ObjectPoseArray,
)
from april_recognition import active as ac
from april_recognition import loop as lp
from april_recognition.models import compile_library
from april_recognition.recognizer import Recognizer
from april_recognition.sensed import InputError, Support, footprint, from_sensing
from april_ros import messages
from april_sensing.runner import ABORTED  # the goal status's name (pure: no rclpy)


def recognizer_from(p: dict) -> tuple:
    """``(library, Recognizer, Support or None)`` of the values of
    april_recognition.recognizer.PARAMETERS."""
    library = load_models(p["models_file"] or None)
    recognizer = Recognizer(compile_library(library, p["crossing_jump"]), gate=p["gate"],
                            max_nulls=p["max_nulls"],
                            footprint_outlier=p["footprint_outlier"])
    support = Support(p["support_height"]) if p["support_height"] >= 0 else None
    return library, recognizer, support


def hypothesis_msg(h, sensed_ids) -> ObjectHypothesis:
    """A recognizer Hypothesis as april_interfaces/ObjectHypothesis (world frame)."""
    msg = ObjectHypothesis(model=h.model, score=float(h.score),
                           probability=float(h.probability),
                           footprint_left_out=bool(h.footprint_left_out),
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


def hypothesis_msgs(runner: ac.ActiveRecognition, count: int | None = None) -> list:
    """The runner's hypotheses, best first, as messages carrying its probabilities (the
    recognizer's, weighed by the goals that missed and merged per answer) and the
    covariances it reports (ActiveRecognition.reported)."""
    ids = list(range(1, len(runner.features) + 1))
    out = []
    for h, p in zip(runner.hypotheses[:count], runner.probabilities[:count], strict=True):
        msg = hypothesis_msg(runner.reported(h), ids)
        msg.probability = float(p)
        out.append(msg)
    return out


def sensing_end(result, status: int) -> lp.SensingEnd:
    """A SenseFeature result as the loop takes it.

    Raises
    ------
    InputError, ValueError
        A feature of the result that is not one (a NaN, a covariance not PSD).
    """
    by = tuple(sensed_from_msg(f) for f in result.by_products)
    main = sensed_from_msg(result.feature) if result.feature.id > 0 else None
    cause = "" if status == GoalStatus.STATUS_SUCCEEDED else result.cause or ABORTED
    return lp.SensingEnd(cause, result.message, main, by, tuple(result.motions))


#: The numbers of a Footprint prior that an empty one (covariance all zero) leaves at 0.
PRIOR_FIELDS = ("x", "y", "yaw", "length", "width", "area", "size_std", "middle")

def objects_msg(scene, stamp) -> ObjectPoseArray:
    """The scene's current answer (april_recognition.scene.SceneRecognition): each
    object's best hypothesis as an ObjectPose named by its label, in world, stamped
    ``stamp`` (builtin_interfaces/Time)."""
    msg = ObjectPoseArray()
    msg.header.frame_id = names.WORLD_FRAME
    msg.header.stamp = stamp
    for o in scene.objects:
        if o.best is None:
            continue
        pose = messages.pose_with_covariance_msg(
            *sp.to_pose_with_covariance(o.best.x, o.best.cov)).pose
        msg.objects.append(ObjectPose(name=o.label, model=o.best.model,
                                      pose=Pose(position=pose.position,
                                                orientation=pose.orientation)))
    return msg


def half_given(prior: Footprint) -> str | None:
    """The first of PRIOR_FIELDS a prior whose covariance is all zero (no prior) still
    sets, or None."""
    return next((f for f in PRIOR_FIELDS if getattr(prior, f) != 0.0), None)
