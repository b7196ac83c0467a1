"""``demo``: recognize one object, or a scene of several, in the simulated cell, end to
end, and leave a record.

Run: ``ros2 run april_bringup demo [--seed N] [--model NAME | --scene NAME] [--out DIR]
[--config FILE] [--budget N] [--no-pictures]`` (here: ``april run april_bringup demo``;
``make demo``, ``make demo SCENE=NAME``). It writes a scene with one object drawn among
the library's confusable models (april_bringup.active.CONFUSABLE), or of the model
``--model`` names, at a random place and yaw (``--seed`` fixes both), or the scene
``--scene`` names (a file, or one of april_bringup's scenes: ``three_lookalikes``, or any
study scene, whose ``draw:`` the seed draws), starts the cell on it in this process (the
nodes of april_bringup.cell), sends one Recognize goal with the prior left empty (the
fixed vision's footprint), or for a scene one RecognizeScene goal with its footprints
left empty, prints what the server does while it runs, and at the end each answer against
the simulator's ground truth. In the folder it names it leaves:

- ``cell.png``: the cell rendered (pybullet's tiny renderer) when the first feature was
  sensed, the robot at its sensing pose (the pictures left out with ``--no-pictures``);
- ``scene.png``: the scene from above and from the side, with the tool path, the sensed
  points and the features' 3-sigma ellipses, and every answer's outline over the truth;
- ``hypotheses.png``: each model's probability after each sensing goal (a scene: each
  object's hypotheses left after each goal);
- ``run/``: a rosbag2 file (MCAP) of the run, ``/april/markers`` included;
- ``scene.yaml`` and ``result.yaml`` (the answer, or every object's, its error in
  sigmas, the times).

It publishes ``visualization_msgs/MarkerArray`` on ``/april/markers`` while it runs
(for a scene, every object's current answer from ``/april/objects``). Exit 0 when every
true model is recognized and located within 3 sigma; 1 otherwise.
"""

import argparse
import shutil
import sys
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import rclpy
import yaml
from geometry_msgs.msg import PoseWithCovarianceStamped
from rclpy.action import ActionClient
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState, Range
from visualization_msgs.msg import MarkerArray

import april_spmodel as sp
from april_bringup import pictures
from april_bringup.active import CONFUSABLE, error_in_sigmas, match_objects, one_object_scene
from april_bringup.cell import default_config, make_nodes
from april_bringup.cell_config import load_cell_config, node_parameters
from april_bringup.markers import beams_of, cell_markers, meshes
from april_bringup.placements import load_study_scene
from april_bringup.record import write_bag
from april_bringup.study import resolve_scene
from april_description import names
from april_description.cell import SENSOR_NAMES, load_cell
from april_description.config_file import ConfigError, share_file
from april_description.models import load_models
from april_interfaces.action import Recognize, RecognizeScene
from april_interfaces.msg import Feature, FootprintArray, ObjectPoseArray
from april_recognition.models import compile_library
from april_ros import messages
from april_ros.qos import LATCHED
from april_ros.run_node import EXECUTORS, destroy_nodes
from april_sim import scene as scenes
from april_spmodel import chi2

PROGRAM = "demo"
#: What the bag keeps: topic, message class.
RECORDED = {
    names.TOOL_POSE: PoseWithCovarianceStamped,
    names.JOINT_STATES: JointState,
    names.FEATURES: Feature,
    names.FOOTPRINTS: FootprintArray,
    names.TRUE_OBJECTS: ObjectPoseArray,
    names.OBJECTS: ObjectPoseArray,
    names.MARKERS: MarkerArray,
    **{names.range_topic(s): Range for s in SENSOR_NAMES},
}
#: The least probability of a hypothesis the progress lines name.
PLAUSIBLE = 0.01
#: How often the markers are drawn again for the beams (s of wall time).
BEAMS_PERIOD = 0.1
#: Where the rendering camera stands and looks (world, m).
CAMERA = ((1.35, -0.85, 0.85), (0.62, 0.0, 0.25))


def _type_name(cls) -> str:
    module = cls.__module__.split(".")
    return f"{module[0]}/{module[1]}/{cls.__name__}"


def location(pose) -> np.ndarray:
    """The location vector (6,) of a geometry_msgs/Pose (world)."""
    p, q = pose.position, pose.orientation
    x, _ = sp.from_pose_with_covariance([p.x, p.y, p.z], [q.x, q.y, q.z, q.w],
                                        np.zeros((6, 6)))
    return x


class DemoClient(Node):
    """Sends the Recognize (or RecognizeScene) goal, prints its feedback, keeps what the
    bag and the pictures need, and publishes the markers.

    Subscribed topics: those of RECORDED (kept serialized). Published topics:
    /april/markers (visualization_msgs/MarkerArray: objects, hypotheses (a scene's: every
    object's answer on /april/objects), features, and the beams, drawn again every
    BEAMS_PERIOD). Action clients: /april/recognize, /april/recognize_scene.
    """

    def __init__(self, shapes: dict, on_first_feature, cell, **kwargs):
        super().__init__("april_demo", **kwargs)
        self.shapes = shapes
        self.meshes = meshes(shapes)            # made once: the markers redraw often
        self.mounts = {n: s.mount for n, s in cell.sensors.items()}
        self.max_ranges = {n: s.model.max_range for n, s in cell.sensors.items()}
        self.latest: dict = {}             # topic -> its latest message, serialized
        self.on_first_feature = on_first_feature
        self.kept: list = []
        self.features: list = []
        self.objects: list = []
        self.hypotheses: list = []
        self.steps: list = []
        self.started = time.monotonic()
        self.last_told = None
        self.markers_pub = self.create_publisher(MarkerArray, names.MARKERS, 10)
        for topic, cls in RECORDED.items():
            qos = LATCHED if topic in (names.TRUE_OBJECTS, names.OBJECTS) else 10
            self.create_subscription(cls, topic, lambda data, t=topic, c=cls:
                                     self._keep(t, c, data), qos, raw=True)
        self.client = ActionClient(self, Recognize, names.RECOGNIZE)
        self.scene_client = ActionClient(self, RecognizeScene, names.RECOGNIZE_SCENE)
        # The beams drawn ten times a second of wall time, from the latest tool pose and
        # ranges (deserialized then only: they come a hundred times a second of sim time).
        self.create_timer(BEAMS_PERIOD, self._markers)

    def _keep(self, topic: str, cls, data: bytes) -> None:
        self.kept.append((topic, _type_name(cls), time.time_ns(), data))
        self.latest[topic] = data
        if topic == names.FEATURES:
            msg = deserialize_message(data, cls)
            kind, x, cov = messages.feature_from_msg(msg)
            points = np.array([[p.x, p.y, p.z] for p in msg.support_points]).reshape(-1, 3)
            self.features.append(pictures.SensedRecord(kind, x, cov, points))
            if len(self.features) == 1:
                self.on_first_feature()
            self._markers()
        elif topic == names.TRUE_OBJECTS:
            msg = deserialize_message(data, cls)
            self.objects = [(o.model, location(o.pose)) for o in msg.objects]
            self._markers()
        elif topic == names.OBJECTS:
            msg = deserialize_message(data, cls)
            self.hypotheses = [(o.model, 1.0, location(o.pose)) for o in msg.objects]
            self._markers()

    def _beams(self) -> list:
        tool = self.latest.get(names.TOOL_POSE)
        if tool is None:
            return []
        x = location(deserialize_message(tool, PoseWithCovarianceStamped).pose.pose)
        readings = {s: deserialize_message(self.latest[names.range_topic(s)], Range).range
                    for s in SENSOR_NAMES if names.range_topic(s) in self.latest}
        return beams_of(x, self.mounts, readings, self.max_ranges)

    def _markers(self) -> None:
        self.markers_pub.publish(cell_markers(
            self.get_clock().now().to_msg(), self.meshes, self.objects, self.hypotheses,
            [(f.kind, f.x, f.cov) for f in self.features], self._beams()))

    def scene_feedback(self, message) -> None:
        f = message.feedback
        left = ", ".join(f"{name} {n}" for name, n in zip(f.object_names, f.hypotheses_left,
                                                          strict=True))
        told = (f.phase, f.object, f.feature, f.goals, left)
        if told == self.last_told:
            return
        self.last_told = told
        at = f"[{time.monotonic() - self.started:6.1f} s]"
        if f.phase == "sensing":
            print(f"{at} sensing {f.feature} on {f.object}\n{' ' * 11}why: {f.reason}",
                  flush=True)
        elif f.phase == "recognizing" and f.object_names:
            label = "footprints" if f.goals == 0 else f"goal {f.goals}"
            if self.steps and self.steps[-1][0] == label:
                self.steps.pop()
            self.steps.append((label, list(zip(f.object_names, f.hypotheses_left,
                                               strict=True))))
            print(f"{at} after {f.goals} goals, hypotheses left: {left}", flush=True)
        else:
            print(f"{at} {f.phase}", flush=True)
        self._markers()

    def feedback(self, message) -> None:
        f = message.feedback
        hyps = [(h.model, h.probability, location(h.pose.pose)) for h in f.hypotheses]
        if f.hypotheses:
            self.hypotheses = hyps
        plausible = [(m, p) for m, p, _ in hyps if p >= PLAUSIBLE]
        shown = ", ".join(f"{m} {p:.2f}" for m, p in plausible)
        told = (f.phase, f.feature, f.goals, shown)
        if told == self.last_told:
            return
        self.last_told = told
        at = f"[{time.monotonic() - self.started:6.1f} s]"
        if f.phase == "sensing":
            print(f"{at} sensing {f.feature}\n{' ' * 11}why: {f.reason}", flush=True)
        elif f.phase == "recognizing" and f.hypotheses:
            label = "footprint" if f.goals == 0 else f"goal {f.goals}"
            if self.steps and self.steps[-1][0] == label:
                self.steps.pop()                   # the same goal's evidence, again
            self.steps.append((label, [(m, p) for m, p, _ in hyps]))
            print(f"{at} after {f.goals} goals, {f.features_sensed} features: "
                  f"{f.hypotheses_left} hypotheses; the likeliest: {shown}", flush=True)
        else:
            print(f"{at} {f.phase}", flush=True)
        self._markers()


def parse(argv) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog=PROGRAM, description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=1, help="the object's model and place, "
                                                            "and the simulator's noise")
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--model", help="the object's model, any of the library's "
                                       "(default: drawn among the confusable models)")
    which.add_argument("--scene", help="a scene of several objects to recognize with one "
                                       "RecognizeScene goal: a file, or the name of one of "
                                       "april_bringup's scenes (three_lookalikes; a study "
                                       "scene's draw: the seed draws)")
    parser.add_argument("--out", help="the folder to write (default: april-demo-SEED)")
    parser.add_argument("--config", help="a cell file (april_bringup.cell_config: the "
                                         "nodes' extra parameters, the executor; default "
                                         "april_bringup's config/cell.yaml); its scene and "
                                         "seed are the demo's")
    parser.add_argument("--timeout", type=float, default=600.0,
                        help="the longest the recognition may take (s, wall)")
    parser.add_argument("--no-pictures", action="store_true",
                        help="leave out cell.png, scene.png and hypotheses.png (a headless "
                             "run: result.yaml and the record only)")
    parser.add_argument("--budget", type=int, default=0,
                        help="the sensing goals the recognition may send (0: the "
                             "server's default, for a scene its default for each object)")
    return parser.parse_args(argv)


def main(args=None) -> int:
    argv = sys.argv[1:] if args is None else list(args)
    options = parse(rclpy.utilities.remove_ros_args([PROGRAM, *argv])[1:])
    library = load_models()
    if options.model is not None and options.model not in library.models:
        print(f"{PROGRAM}: error: --model {options.model!r} is not a model of the library "
              f"(one of {', '.join(sorted(library.models))})", file=sys.stderr)
        return 1
    out = Path(options.out or f"april-demo-{options.seed}").resolve()
    out.mkdir(parents=True, exist_ok=True)
    if options.scene is None:
        base = share_file("april_sim", scenes.__file__, "config", "scenes", "default.yaml")
        scene_data = one_object_scene(base, options.seed, CONFUSABLE if options.model is None
                                      else (options.model,))
    else:
        try:
            scene_data = load_study_scene(resolve_scene(options.scene), library,
                                          [options.seed], options.scene).placement(
                                              options.seed)
        except ConfigError as error:
            print(f"{PROGRAM}: error: {error}", file=sys.stderr)
            return 1
    (out / "scene.yaml").write_text(yaml.safe_dump(scene_data, sort_keys=False))
    scene = scenes.load_scene(library, out / "scene.yaml")
    shapes = {name: (m.vertices, tuple(f.vertices for f in m.faces))
              for name, m in library.models.items()}
    try:
        config = load_cell_config(options.config or default_config(),
                                  scene=str(out / "scene.yaml"), seed=options.seed)
    except ConfigError as error:
        print(f"{PROGRAM}: error: {error}", file=sys.stderr)
        return 1
    parameters = node_parameters(config, float(scene.table.height))
    several = options.scene is not None
    print(f"APRIL demo, seed {options.seed}: "
          + (f"{len(scene.objects)} objects on the table ({options.scene}; which, and "
             "where, the cell does not know)" if several else
             "one object on the table (which, the cell does not know)")
          + f"; writing to {out}", flush=True)

    rclpy.init(args=[PROGRAM, *argv], signal_handler_options=SignalHandlerOptions.NO)
    nodes, status, executor = [], 1, None
    try:
        make_nodes(config, parameters, nodes)
        sim = nodes[0].sim
        rendered = []

        def render():
            if not options.no_pictures:
                rendered.append(sim.world.render(*CAMERA))

        demo = DemoClient(shapes, render, load_cell())
        nodes.append(demo)
        executor = EXECUTORS[config.executor]()
        for node in nodes:
            executor.add_node(node)
        wall0, sim0 = time.monotonic(), sim.time
        client = demo.scene_client if several else demo.client
        while not client.server_is_ready():
            executor.spin_once(timeout_sec=0.05)
        budget = max(options.budget, 0)
        sent = (client.send_goal_async(RecognizeScene.Goal(feature_budget=budget),
                                       feedback_callback=demo.scene_feedback) if several
                else client.send_goal_async(Recognize.Goal(feature_budget=budget),
                                            feedback_callback=demo.feedback))
        deadline = wall0 + options.timeout
        answer, result_future = None, None
        while answer is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            if result_future is None and sent.done():
                if not sent.result().accepted:
                    print(f"{PROGRAM}: error: the "
                          f"{'RecognizeScene' if several else 'Recognize'} goal was "
                          "rejected", file=sys.stderr)
                    return 1
                result_future = sent.result().get_result_async()
            if result_future is not None and result_future.done():
                answer = result_future.result()
        wall, simulated = time.monotonic() - wall0, sim.time - sim0
        for _ in range(20):                    # the last markers and features into the bag
            executor.spin_once(timeout_sec=0.01)
        if answer is None:
            print(f"{PROGRAM}: error: no result within {options.timeout:g} s", file=sys.stderr)
            return 1
        status = (report_scene if several else report)(
            out, answer, scene.objects, library, demo, rendered, wall, simulated,
            not options.no_pictures)
    except KeyboardInterrupt:
        print(f"{PROGRAM}: interrupted", file=sys.stderr)
    finally:
        if executor is not None:
            executor.shutdown()
        destroy_nodes(nodes)
        rclpy.try_shutdown()
    return status


def report(out: Path, answer, truths, library, demo, rendered, wall, simulated,
           draw: bool = True) -> int:
    """Print the answer against the truth, write the pictures (``draw``), the bag and
    result.yaml."""
    result = answer.result
    truth_object, = truths
    truth = sp.matrix_to_location(truth_object.pose)
    compiled = compile_library(library)
    print()
    print(f"result: {result.message}")
    best = result.hypotheses[0] if result.hypotheses else None
    summary = {"seed_object": truth_object.model, "message": result.message,
               "recognized": bool(result.recognized), "goals": int(result.goals),
               "goal_outcomes": list(result.goal_outcomes),
               "features_sensed": len(result.features),
               "wall_time_s": round(wall, 2), "sim_time_s": round(simulated, 2)}
    within = False
    if best is not None:
        x = location(best.pose.pose)
        cov = np.reshape(best.spmodel_covariance, (6, 6))
        nees, sigmas = error_in_sigmas(truth, x, cov, compiled[best.model].model.symmetries
                                       if best.model == truth_object.model else [np.eye(4)])
        within = best.model == truth_object.model and nees < chi2.ppf(0.997, 6)
        std = np.sqrt(np.diag(cov))
        print(f"  model {best.model} (the object is a {truth_object.model}), probability "
              f"{best.probability:.3f}")
        print(f"  location (world, m and deg): x {x[0]:.4f}  y {x[1]:.4f}  z {x[2]:.4f}  "
              f"yaw {np.degrees(x[5]):.2f}")
        print(f"  standard deviations (mm, deg): {1e3 * std[0]:.1f} {1e3 * std[1]:.1f} "
              f"{1e3 * std[2]:.1f}, {np.degrees(std[3]):.2f} {np.degrees(std[4]):.2f} "
              f"{np.degrees(std[5]):.2f}")
        print(f"  error against the ground truth, in sigmas: "
              f"{' '.join(f'{s:+.2f}' for s in sigmas)}; NEES {nees:.2f} (3-sigma gate "
              f"{chi2.ppf(0.997, 6):.1f}): {'within' if within else 'OUTSIDE'}")
        summary.update({"model": best.model, "probability": float(best.probability),
                        "location": [float(v) for v in x],
                        "covariance": [float(v) for v in cov.ravel()],
                        "error_in_sigmas": [float(v) for v in sigmas], "nees": float(nees),
                        "within_3_sigma": bool(within)})
    print(f"  {result.goals} sensing goals, {len(result.features)} features sensed; "
          f"{wall:.1f} s of wall time, {simulated:.1f} s simulated")
    for line in result.goal_outcomes:
        print(f"    {line[:150]}")
    answers = [] if best is None else [best]
    write_record(out, demo, rendered, summary, [(truth_object.model, truth)], answers,
                 f"{truth_object.model}: {result.message[:90]}",
                 pictures.pruning if draw else None)
    return 0 if (result.recognized and within) else 1


def _located(h) -> tuple:
    """``(model, x (6,), Cov(e) (6, 6))`` of an ObjectHypothesis."""
    return h.model, location(h.pose.pose), np.reshape(h.spmodel_covariance, (6, 6))


def report_scene(out: Path, answer, truths, library, demo, rendered, wall,
                 simulated, draw: bool = True) -> int:
    """Print every answer against the truth (each true object matched with the nearest
    answer, april_bringup.active.match_objects), write the pictures (``draw``), the bag
    and result.yaml."""
    result = answer.result
    compiled = compile_library(library)
    gate = chi2.ppf(0.997, 6)
    print()
    print(f"result: {result.message[:300]}")
    answers = [_located(h) if h.model else None for h in result.objects]
    places = [a[1][:2] if a is not None else np.full(2, np.inf) for a in answers]
    matched = match_objects(truths, places)
    rows, right = [], 0
    for truth_object, j in zip(truths, matched, strict=True):
        truth = sp.matrix_to_location(truth_object.pose)
        row = {"object": truth_object.name, "true_model": truth_object.model}
        a = None if j is None else answers[j]
        if a is None:
            print(f"  {truth_object.name} ({truth_object.model}): no answer")
            rows.append({**row, "answer": None, "within_3_sigma": False})
            continue
        model, x, cov = a
        nees, sigmas = error_in_sigmas(truth, x, cov, compiled[model].model.symmetries
                                       if model == truth_object.model else [np.eye(4)])
        within = bool(model == truth_object.model and nees < gate and result.recognized[j])
        right += within
        std = np.sqrt(np.diag(cov))
        print(f"  {truth_object.name} ({truth_object.model}): {result.object_names[j]} "
              f"answers {model}, {'recognized' if result.recognized[j] else 'not recognized'}"
              f"; std {1e3 * std[:3].max():.1f} mm, {np.degrees(std[3:].max()):.2f} deg; "
              f"NEES {nees:.2f} ({'within' if within else 'OUTSIDE'} 3 sigma)")
        rows.append({**row, "answer": result.object_names[j], "model": model,
                     "recognized": bool(result.recognized[j]),
                     "message": result.object_messages[j],
                     "location": [float(v) for v in x],
                     "covariance": [float(v) for v in cov.ravel()],
                     "error_in_sigmas": [float(v) for v in sigmas], "nees": float(nees),
                     "within_3_sigma": within})
    print(f"  {right} of {len(truths)} objects right; {result.goals} sensing goals, "
          f"{len(result.features)} features sensed; {wall:.1f} s of wall time, "
          f"{simulated:.1f} s simulated")
    for line in result.goal_outcomes:
        print(f"    {line[:150]}")
    summary = {"objects": rows, "message": result.message,
               "recognized": [bool(v) for v in result.recognized],
               "goals": int(result.goals), "goal_outcomes": list(result.goal_outcomes),
               "features_sensed": len(result.features), "wall_time_s": round(wall, 2),
               "sim_time_s": round(simulated, 2)}
    write_record(out, demo, rendered, summary,
                 [(o.model, sp.matrix_to_location(o.pose)) for o in truths],
                 [h for h in result.objects if h.model],
                 f"{right} of {len(truths)} right: {result.message[:80]}",
                 pictures.hypotheses_left if draw else None)
    return 0 if right == len(truths) else 1


def write_record(out: Path, demo, rendered, summary: dict, truths, answers, title: str,
                 steps_picture) -> None:
    """The pictures (``scene.png`` with ``answers``, ObjectHypothesis messages, over the
    ``truths``; ``hypotheses.png`` by ``steps_picture``; ``cell.png``; none when
    ``steps_picture`` is None), the bag and ``result.yaml`` with ``summary``."""
    if steps_picture is not None:
        tool = [location(deserialize_message(d, PoseWithCovarianceStamped).pose.pose)[:3]
                for t, _, _, d in demo.kept if t == names.TOOL_POSE]
        record = pictures.DemoRecord(
            shapes=demo.shapes, truths=truths, tool_path=np.array(tool).reshape(-1, 3),
            features=demo.features, steps=demo.steps,
            answers=[_located(h) for h in answers], title=title)
        pictures.scene_views(record, out / "scene.png")
        steps_picture(record, out / "hypotheses.png")
        print(f"  pictures: {out / 'scene.png'}, {out / 'hypotheses.png'}"
              + (f", {out / 'cell.png'}" if rendered else ""))
    if rendered:
        plt.imsave(out / "cell.png", rendered[0])
    bag = out / "run"
    if bag.exists():
        shutil.rmtree(bag)
    counts = write_bag(bag, demo.kept)
    summary["bag_messages"] = counts
    (out / "result.yaml").write_text(yaml.safe_dump(summary, sort_keys=False))
    print(f"  record: {bag} (MCAP, {sum(counts.values())} messages; ros2 bag info {bag})")


if __name__ == "__main__":
    sys.exit(main())
