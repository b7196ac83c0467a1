"""``demo``: recognize one object in the simulated cell, end to end, and leave a record.

Run: ``ros2 run april_bringup demo [--seed N] [--model NAME] [--out DIR] [--config FILE]``
(here: ``april run april_bringup demo``; ``make demo``). It writes a scene with one object
drawn among the library's confusable models (april_bringup.active.CONFUSABLE), or of the
model ``--model`` names, at a random place and yaw (``--seed`` fixes both), starts the
cell on it in this process (the nodes of april_bringup.cell), sends one Recognize goal
with the prior left empty (the fixed vision's footprint), prints what the server does
while it runs, and at the end the answer against the simulator's ground truth. In the
folder it names it leaves:

- ``cell.png``: the cell rendered (pybullet's tiny renderer) when the first feature was
  sensed, the robot at its sensing pose;
- ``scene.png``: the scene from above and from the side, with the tool path, the sensed
  points and the features' 3-sigma ellipses, and the answer's outline;
- ``hypotheses.png``: each model's probability after each sensing goal;
- ``run/``: a rosbag2 file (MCAP) of the run, ``/april/markers`` included;
- ``scene.yaml`` and ``result.yaml`` (the answer, its error in sigmas, the times).

It publishes ``visualization_msgs/MarkerArray`` on ``/april/markers`` while it runs.
Exit 0 when the true model is recognized and located within 3 sigma; 1 otherwise.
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
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState, Range
from visualization_msgs.msg import MarkerArray

import april_spmodel as sp
from april_bringup import pictures
from april_bringup.active import CONFUSABLE, error_in_sigmas, one_object_scene
from april_bringup.cell import default_config, make_nodes
from april_bringup.cell_config import load_cell_config, node_parameters
from april_bringup.markers import beams_of, cell_markers, meshes
from april_bringup.record import write_bag
from april_description import names
from april_description.cell import SENSOR_NAMES, load_cell
from april_description.config_file import ConfigError, share_file
from april_description.models import load_models
from april_interfaces.action import Recognize
from april_interfaces.msg import Feature, FootprintArray, ObjectPoseArray
from april_recognition.models import compile_library
from april_ros import messages
from april_ros.run_node import EXECUTORS, destroy_nodes
from april_sim import scene as scenes
from april_spmodel import chi2

PROGRAM = "demo"
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: What the bag keeps: topic, message class.
RECORDED = {
    names.TOOL_POSE: PoseWithCovarianceStamped,
    names.JOINT_STATES: JointState,
    names.FEATURES: Feature,
    names.FOOTPRINTS: FootprintArray,
    names.TRUE_OBJECTS: ObjectPoseArray,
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
    """Sends the Recognize goal, prints its feedback, keeps what the bag and the pictures
    need, and publishes the markers.

    Subscribed topics: those of RECORDED (kept serialized). Published topics:
    /april/markers (visualization_msgs/MarkerArray: objects, hypotheses, features, and
    the beams, drawn again every BEAMS_PERIOD). Action clients: /april/recognize.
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
            qos = LATCHED if topic == names.TRUE_OBJECTS else 10
            self.create_subscription(cls, topic, lambda data, t=topic, c=cls:
                                     self._keep(t, c, data), qos, raw=True)
        self.client = ActionClient(self, Recognize, names.RECOGNIZE)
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
    parser.add_argument("--model", help="the object's model, any of the library's "
                                        "(default: drawn among the confusable models)")
    parser.add_argument("--out", help="the folder to write (default: april-demo-SEED)")
    parser.add_argument("--config", help="a cell file (april_bringup.cell_config: the "
                                         "nodes' extra parameters, the executor; default "
                                         "april_bringup's config/cell.yaml); its scene and "
                                         "seed are the demo's")
    parser.add_argument("--timeout", type=float, default=600.0,
                        help="the longest the recognition may take (s, wall)")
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
    base = share_file("april_sim", scenes.__file__, "config", "scenes", "default.yaml")
    scene_data = one_object_scene(base, options.seed,
                                  CONFUSABLE if options.model is None else (options.model,))
    (out / "scene.yaml").write_text(yaml.safe_dump(scene_data, sort_keys=False))
    scene = scenes.load_scene(library, out / "scene.yaml")
    truth_object = scene.objects[0]
    shapes = {name: (m.vertices, tuple(f.vertices for f in m.faces))
              for name, m in library.models.items()}
    try:
        config = load_cell_config(options.config or default_config(),
                                  scene=str(out / "scene.yaml"), seed=options.seed)
    except ConfigError as error:
        print(f"{PROGRAM}: error: {error}", file=sys.stderr)
        return 1
    parameters = node_parameters(config, float(scene.table.height))
    print(f"APRIL demo, seed {options.seed}: one object on the table (which, the cell does "
          f"not know); writing to {out}", flush=True)

    rclpy.init(args=[PROGRAM, *argv], signal_handler_options=SignalHandlerOptions.NO)
    nodes, status, executor = [], 1, None
    try:
        make_nodes(config, parameters, nodes)
        sim = nodes[0].sim
        rendered = []

        def render():
            rendered.append(sim.world.render(*CAMERA))

        demo = DemoClient(shapes, render, load_cell())
        nodes.append(demo)
        executor = EXECUTORS[config.executor]()
        for node in nodes:
            executor.add_node(node)
        wall0, sim0 = time.monotonic(), sim.time
        while not demo.client.server_is_ready():
            executor.spin_once(timeout_sec=0.05)
        sent = demo.client.send_goal_async(Recognize.Goal(), feedback_callback=demo.feedback)
        deadline = wall0 + options.timeout
        answer, result_future = None, None
        while answer is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            if result_future is None and sent.done():
                if not sent.result().accepted:
                    print(f"{PROGRAM}: error: the Recognize goal was rejected",
                          file=sys.stderr)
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
        status = report(out, answer, truth_object, library, demo, rendered, wall, simulated)
    except KeyboardInterrupt:
        print(f"{PROGRAM}: interrupted", file=sys.stderr)
    finally:
        if executor is not None:
            executor.shutdown()
        destroy_nodes(nodes)
        rclpy.try_shutdown()
    return status


def report(out: Path, answer, truth_object, library, demo, rendered, wall, simulated) -> int:
    """Print the answer against the truth, write the pictures, the bag and result.yaml."""
    result = answer.result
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
    tool = [location(deserialize_message(d, PoseWithCovarianceStamped).pose.pose)[:3]
            for t, _, _, d in demo.kept if t == names.TOOL_POSE]
    record = pictures.DemoRecord(
        shapes=demo.shapes, model_name=truth_object.model, truth=truth,
        tool_path=np.array(tool).reshape(-1, 3), features=demo.features, steps=demo.steps,
        best=None if best is None else (best.model, location(best.pose.pose),
                                        np.reshape(best.spmodel_covariance, (6, 6))),
        title=f"{truth_object.model}: {result.message[:90]}")
    pictures.scene_views(record, out / "scene.png")
    pictures.pruning(record, out / "hypotheses.png")
    if rendered:
        plt.imsave(out / "cell.png", rendered[0])
    bag = out / "run"
    if bag.exists():
        shutil.rmtree(bag)
    counts = write_bag(bag, demo.kept)
    summary["bag_messages"] = counts
    (out / "result.yaml").write_text(yaml.safe_dump(summary, sort_keys=False))
    print(f"  pictures: {out / 'cell.png'}, {out / 'scene.png'}, {out / 'hypotheses.png'}")
    print(f"  record: {bag} (MCAP, {sum(counts.values())} messages; ros2 bag info {bag})")
    return 0 if (result.recognized and within) else 1


if __name__ == "__main__":
    sys.exit(main())
