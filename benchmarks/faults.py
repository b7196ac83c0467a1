"""The fault campaign: malformed goals fuzzed over ROS, and faults put into a running cell.

Run (here: ``source scripts/activate.sh`` first; the bench's ``faults`` table calls the
same functions)::

    python benchmarks/faults.py fuzz --goals 1000 [--seed 0]
    python benchmarks/faults.py controller-death --runs 20 [--seed 0]
    python benchmarks/faults.py driver-stall --runs 20 [--seed 0]
    python benchmarks/faults.py sensing-death --runs 20 [--seed 0]
    python benchmarks/faults.py offline --runs 20 [--seed 0] [--jobs 2]

``fuzz``: the simulator, the compliance controller, the sensing server and the Recognize
server in this process on the EventsExecutor, and a client sending ``--goals`` malformed
SenseFeature, Recognize and RecognizeScene goals drawn from ``--seed`` (``bad_goals``:
NaN and infinite fields, non-positive-definite and asymmetric covariances, unknown kinds,
quaternions off unit norm, negative lengths and timeouts, standoffs and openings out of
range, frames far off the table, priors half given, arrays of more footprints than a
scene takes). Each must end aborted with a message naming its field; then a good sensing
goal must succeed (the servers still serve), and every node must still spin.

``controller-death``, ``driver-stall``, ``sensing-death``: the nodes each in a process of
its own (benchmarks/process_faults.py, whose docstring says what each does and measures):
the controller killed mid-goal, the simulator's process stopped 0.5 s, the sensing server
killed mid-recognition; per run, a box at a random place and yaw (``--seed`` + run). For
each: when the robot stopped after the fault (simulated and wall time; goal: within
0.25 s simulated of the controller's death), how the goal ended (a right end, or aborted
naming the fault), contacts (goal: none), whether the next goal is served.

``offline``: per fault of OFFLINE_FAULTS (a stuck sensor, a NaN sensor, 10 % of the
ranges lost to the controller, the object moved 1 cm during a goal, the footprint 3 cm
off), ``--runs`` recognitions of any_object's placements from ``--seed`` in the ROS-free
closed loop (april_bringup.active.recognize_offline with the fault put into its
simulator, ``FaultyCell``), the fault from a drawn time in the first goals on: how each
ends (right, or the message it ended with; a sensor fault's abort counts as naming it when
it names the faulty sensor), contacts, how long the robot moved on.

Prints one JSON object. Processes started here are ended here, by their ids.
"""

import argparse
import dataclasses
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from april_cli import rosenv  # noqa: E402

rosenv.apply(os.environ)

import rclpy  # noqa: E402
from action_msgs.msg import GoalStatus  # noqa: E402
from process_faults import (  # noqa: E402
    DOMAIN,
    GOAL_TIMEOUT,
    HYPOTHESIS_COV,
    STOPPED_SPEED,
    Spinner,
    controller_death,
    driver_stall,
    sensing_death,
    wait_for,
)
from rclpy.action import ActionClient  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

import april_spmodel as sp  # noqa: E402
from april_control.controller_node import ComplianceControllerNode  # noqa: E402
from april_description import names  # noqa: E402
from april_description.models import load_models  # noqa: E402
from april_interfaces.action import Recognize, RecognizeScene, SenseFeature  # noqa: E402
from april_interfaces.msg import Footprint  # noqa: E402
from april_recognition.recognize_server import RecognizeServerNode  # noqa: E402
from april_recognition.scene import MAX_FOOTPRINTS  # noqa: E402
from april_ros.run_node import destroy_nodes  # noqa: E402
from april_sensing.conversions import goal_msg  # noqa: E402
from april_sensing.sensing_node import SensingServerNode  # noqa: E402
from april_sim import scene as scenes  # noqa: E402
from april_sim.sim_node import CellSimNode  # noqa: E402

#: How long a malformed goal may take to be refused (s of wall time).
REFUSAL_TIMEOUT = 10.0


# -- the malformed goals -----------------------------------------------------------------------

def good_sensing_goal() -> SenseFeature.Goal:
    """A plane goal on the default scene's box top, 1 cm and 3 deg off."""
    library = load_models()
    truth = scenes.true_face(scenes.load_scene(library), library, "box_1", "face_1")
    return goal_msg(sp.PLANE, scenes.perturbed(truth, 0.01, np.radians(3.0),
                                               np.random.default_rng(7)), HYPOTHESIS_COV)


def good_footprint() -> Footprint:
    return Footprint(x=0.6, y=0.0, yaw=0.2, covariance=[2.5e-5, 0, 0, 0, 2.5e-5, 0, 0, 0,
                                                        1.2e-3],
                     length=0.16, width=0.12, area=0.0192, size_std=0.005, middle=0.0)


def _bad_value(rng) -> float:
    return float(rng.choice([np.nan, np.inf, -np.inf]))


def bad_sensing_goal(rng) -> tuple:
    """``(SenseFeature.Goal, the field its refusal must name)``: a good goal, one field
    made bad."""
    goal = good_sensing_goal()
    pose = goal.hypothesis.pose
    how = rng.integers(11)
    if how == 0:
        name = str(rng.choice(["length", "standoff", "speed_limit", "opening", "width"]))
        setattr(goal, name, _bad_value(rng))
    elif how == 1:
        name = str(rng.choice(["length", "speed_limit", "opening", "width"]))
        setattr(goal, name, -float(rng.uniform(1e-6, 1e3)))
    elif how == 2:
        name = "hypothesis.pose.position"
        setattr(pose.position, str(rng.choice(["x", "y", "z"])), _bad_value(rng))
    elif how == 3:
        name = "hypothesis.pose.orientation"
        setattr(pose.orientation, str(rng.choice(["x", "y", "z", "w"])), _bad_value(rng))
    elif how in (4, 5):
        name = "hypothesis.covariance"
        cov = np.array(goal.hypothesis.covariance).reshape(6, 6)
        i = int(rng.integers(6))
        if how == 4:
            cov[i, i] = -float(rng.uniform(1e-6, 1.0)) if rng.random() < 0.5 \
                else _bad_value(rng)
        else:
            cov[i, (i + int(rng.integers(1, 6))) % 6] += float(rng.uniform(1e-3, 1.0))
        goal.hypothesis.covariance = cov.ravel().tolist()
    elif how == 6:
        name = "kind"
        goal.kind = int(rng.integers(3, 256))
    elif how == 7:
        name = "hypothesis.pose.orientation"
        q = pose.orientation
        scale = float(rng.uniform(1.1, 1e3))
        q.x, q.y, q.z, q.w = q.x * scale, q.y * scale, q.z * scale, q.w * scale
    elif how == 8:
        name = "standoff"
        goal.standoff = float(rng.choice([rng.uniform(-1.0, 0.02), rng.uniform(0.4, 1e3)]))
    elif how == 9:
        name = "timeout"
        goal.timeout.sec = -int(rng.integers(1, 10**6))
    else:
        name = "hypothesis.pose.position"
        direction = rng.normal(size=3)
        far = float(rng.uniform(2.5, 1e4)) * direction / np.linalg.norm(direction)
        pose.position.x, pose.position.y, pose.position.z = far.tolist()
    return goal, name


def _bad_footprint(rng, msg: Footprint) -> str:
    """Make one field of ``msg`` bad; the field."""
    how = rng.integers(4)
    if how == 0:
        name = str(rng.choice(["x", "y", "yaw", "length", "width", "area", "size_std",
                               "middle"]))
        setattr(msg, name, _bad_value(rng))
        return name
    if how == 1:
        cov = np.array(msg.covariance).reshape(3, 3)
        cov[int(rng.integers(3)), int(rng.integers(3))] = -float(rng.uniform(1e-3, 1.0))
        msg.covariance = cov.ravel().tolist()
        return "covariance"
    if how == 2:
        setattr(msg, str(rng.choice(["length", "width"])), -float(rng.uniform(0.0, 1.0)))
        return "length and width"
    msg.size_std = -float(rng.uniform(1e-6, 1.0))
    return "size_std"


def bad_recognize_goal(rng) -> tuple:
    """``(Recognize.Goal, the field its refusal must name)``."""
    goal = Recognize.Goal(prior=good_footprint())
    how = rng.integers(4)
    if how == 0:
        name = f"the goal's prior: footprint 0: {_bad_footprint(rng, goal.prior)}"
    elif how == 1:
        name = str(rng.choice(["position_precision", "angle_precision"]))
        setattr(goal, name, _bad_value(rng) if rng.random() < 0.5
                else -float(rng.uniform(1e-6, 1.0)))
    elif how == 2:                  # a prior half given: one number, the covariance zero
        goal.prior = Footprint()
        field = str(rng.choice(["x", "y", "yaw", "length"]))
        setattr(goal.prior, field, _bad_value(rng) if rng.random() < 0.5
                else float(rng.uniform(0.01, 1.0)))
        name = f"prior.{field}"
    else:
        name = "timeout"
        goal.timeout.sec = -int(rng.integers(1, 10**6))
    return goal, name


def bad_scene_goal(rng) -> tuple:
    """``(RecognizeScene.Goal, the field its refusal must name)``."""
    goal = RecognizeScene.Goal(footprints=[good_footprint() for _ in range(3)])
    how = rng.integers(3)
    if how == 0:
        i = int(rng.integers(3))
        name = f"footprints[{i}]: footprint 0: {_bad_footprint(rng, goal.footprints[i])}"
    elif how == 1:
        count = int(rng.integers(MAX_FOOTPRINTS + 1, 2000))
        goal.footprints = [good_footprint() for _ in range(count)]
        name = "footprints"
    else:
        name = str(rng.choice(["position_precision", "angle_precision"]))
        setattr(goal, name, _bad_value(rng))
    return goal, name


#: The actions fuzzed: name, type, its malformed goals, and how often (of 10).
FUZZED = ((names.SENSE_FEATURE, SenseFeature, bad_sensing_goal, 5),
          (names.RECOGNIZE, Recognize, bad_recognize_goal, 3),
          (names.RECOGNIZE_SCENE, RecognizeScene, bad_scene_goal, 2))


def bad_goals(seed: int, n: int) -> list:
    """``n`` malformed goals from ``seed``: ``(action name, goal, field named)``."""
    rng = np.random.default_rng(seed)
    weights = np.array([w for *_, w in FUZZED], dtype=float)
    out = []
    for k in rng.choice(len(FUZZED), size=n, p=weights / weights.sum()):
        action, _, make, _ = FUZZED[k]
        goal, field = make(rng)
        out.append((action, goal, field))
    return out


# -- the fuzz over ROS -------------------------------------------------------------------------

class Cell:
    """The cell's nodes in this process (the simulator synchronous, the others on
    simulated time) on the EventsExecutor, spun on a thread, and a client node."""

    def __init__(self, domain: int, scene_file: str = ""):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        sim_time = Parameter("use_sim_time", value=True)
        sim = [Parameter("publish_ground_truth", value=False)]
        if scene_file:
            sim.append(Parameter("scene_file", value=scene_file))
        self.nodes = [CellSimNode(context=self.context, parameter_overrides=sim),
                      ComplianceControllerNode(context=self.context,
                                               parameter_overrides=[sim_time]),
                      SensingServerNode(context=self.context, parameter_overrides=[sim_time]),
                      RecognizeServerNode(context=self.context,
                                          parameter_overrides=[sim_time])]
        self.client = rclpy.create_node("april_fault_client", context=self.context)
        # Made before the node spins (the EventsExecutor spinning on another thread blocks
        # a node that makes an entity meanwhile).
        self.actions = {action: ActionClient(self.client, kind, action)
                        for action, kind, _, _ in FUZZED}
        self.executor = EventsExecutor(context=self.context)
        for node in (*self.nodes, self.client):
            self.executor.add_node(node)
        self.error = None
        self.spinner = Spinner(self.executor)

    @property
    def thread(self):
        return self.spinner.thread

    @staticmethod
    def wait(future, seconds: float):
        """The future's result, or None after ``seconds`` of wall time."""
        return wait_for(future, seconds)

    def close(self):
        self.error = self.spinner.stop()
        destroy_nodes([*self.nodes, self.client])
        rclpy.try_shutdown(context=self.context)


def fuzz(n: int, seed: int, domain: int = DOMAIN) -> dict:
    """Send ``n`` malformed goals (``bad_goals``) to the cell's servers, then a good one."""
    goals = bad_goals(seed, n)
    cell = Cell(domain)
    try:
        clients = cell.actions
        for client in clients.values():
            if not client.wait_for_server(timeout_sec=30.0):
                raise RuntimeError("a server did not come up in 30 s")
        named, unnamed, by_action = 0, [], {}
        start = time.perf_counter()
        for action, goal, field in goals:
            sent = cell.wait(clients[action].send_goal_async(goal), REFUSAL_TIMEOUT)
            answer = None
            if sent is not None and sent.accepted:
                answer = cell.wait(sent.get_result_async(), REFUSAL_TIMEOUT)
            ok = (answer is not None and answer.status == GoalStatus.STATUS_ABORTED
                  and field in answer.result.message)
            named += ok
            tally = by_action.setdefault(action, {"goals": 0, "named": 0})
            tally["goals"] += 1
            tally["named"] += ok
            if not ok and len(unnamed) < 20:
                unnamed.append({"action": action, "field": field,
                                "message": None if answer is None
                                else answer.result.message})
        seconds = time.perf_counter() - start
        good = cell.wait(clients[names.SENSE_FEATURE].send_goal_async(good_sensing_goal()),
                         REFUSAL_TIMEOUT)
        served = cell.wait(good.get_result_async(), GOAL_TIMEOUT) if good else None
        return {"goals": n, "seed": seed, "named": int(named), "unnamed": unnamed,
                "by_action": by_action, "seconds": seconds,
                "good_goal_after": bool(served is not None
                                        and served.status == GoalStatus.STATUS_SUCCEEDED),
                "good_goal_message": None if served is None else served.result.message,
                "spinning": cell.thread.is_alive() and cell.spinner.error is None}
    finally:
        cell.close()


# -- faults put into the ROS-free cell -------------------------------------------------------

#: The faults the ROS-free closed loop takes (april_bringup.active.recognize_offline runs
#: the sensing server's runner and the controller's law over the simulator, as the nodes
#: do): what each does from its start on.
OFFLINE_FAULTS = {
    "stuck sensor": "one sensor, drawn, reads what it read at the fault's start",
    "NaN sensor": "one sensor, drawn, reads NaN",
    "10 % of the ranges dropped": "the controller misses 10 % of the samples (a best-effort "
                                  "subscription): no correction for them",
    "object moved 1 cm": "the object moved 1 cm, in a drawn direction, during a goal",
    "footprint off 3 cm": "the vision's footprint 3 cm off, in a drawn direction",
    "footprint off 3 cm, precision from the features": "the same, the recognition's "
                                                        "precision judged from the sensed "
                                                        "features alone (precision_from "
                                                        "features)",
}
#: A fault's recognition settings other than the defaults (april_recognition.active.
#: PARAMETERS), by what its name says after the comma.
SETTINGS = {"precision from the features": {"precision_from": "features"}}
#: The runs without a fault: each fault's placements, with its settings.
NO_FAULT = "no fault"


def _settings(kind: str) -> dict:
    return SETTINGS.get(kind.partition(", ")[2], {})


def _without(kind: str) -> str:
    """The runs without a fault that a fault's are compared with: its settings'."""
    extra = kind.partition(", ")[2]
    return f"{NO_FAULT}, {extra}" if extra in SETTINGS else NO_FAULT


class FaultyCell:
    """A CellSimulation with one fault of OFFLINE_FAULTS in it from ``at`` (s of simulated
    time) on; everything else the simulation's own. ``began`` is when the fault began
    (s), ``stopped`` when the robot was first stopped after it (applied twist under
    STOPPED_SPEED; None: not yet)."""

    def __init__(self, sim, kind: str, rng, at: float):
        self.sim, self.kind, self.rng, self.at = sim, kind.partition(", ")[0], rng, float(at)
        self.sensor = str(rng.choice(list(sim.cell.sensors)))
        angle = float(rng.uniform(-np.pi, np.pi))
        self.direction = np.array([np.cos(angle), np.sin(angle)])
        self.stuck = None
        self.began = self.stopped = None
        if self.kind == "footprint off 3 cm":
            self.began = 0.0

    def __getattr__(self, name):
        return getattr(self.sim, name)

    def step(self):
        r = self.sim.step()
        if r.time < self.at or self.kind in ("footprint off 3 cm", NO_FAULT):
            return self._watch(r)
        if self.began is None:
            self.began = r.time
            if self.kind == "object moved 1 cm":
                obj = self.sim.scene.objects[0]
                x, y = np.array([obj.x, obj.y]) + 0.01 * self.direction
                self.sim.move_object(obj.name, x, y, obj.yaw)
        if self.kind in ("stuck sensor", "NaN sensor"):
            ranges = dict(r.ranges)
            if self.kind == "stuck sensor":
                self.stuck = ranges[self.sensor] if self.stuck is None else self.stuck
                ranges[self.sensor] = self.stuck
            else:
                ranges[self.sensor] = dataclasses.replace(ranges[self.sensor],
                                                          range=float("nan"), variance=0.0)
            r = dataclasses.replace(r, ranges=ranges)
        return self._watch(r)

    def _watch(self, r):
        if self.began is not None and self.stopped is None and (
                np.linalg.norm(r.applied[:3]) < STOPPED_SPEED[0]
                and np.linalg.norm(r.applied[3:]) < STOPPED_SPEED[1]):
            self.stopped = r.time
        return r

    def command(self, source: str, twist) -> str:
        if (self.kind == "10 % of the ranges dropped" and source == "correction"
                and self.sim.time >= self.at and self.rng.random() < 0.1):
            return ""                                   # the controller never saw it
        return self.sim.command(source, twist)

    def footprints(self) -> list:
        seen = self.sim.footprints()
        if self.kind == "footprint off 3 cm":
            for f in seen:
                f.x, f.y = f.x + 0.03 * self.direction[0], f.y + 0.03 * self.direction[1]
        return seen


def offline_fault_run(kind: str, seed: int) -> dict:
    """One recognition of any_object's placement ``seed`` with the fault ``kind`` from a
    drawn time of its first goals on (``NO_FAULT`` or ``NO_FAULT, ...``: none): how it
    ended, contacts, how long the robot moved on after the fault began."""
    from april_bringup import trials
    from april_bringup.active import recognize_offline
    from april_bringup.placements import load_study_scene
    from april_bringup.study import resolve_models, resolve_scene

    models = resolve_models("models")
    setup = trials.setup_of(Path(models).read_text())
    placed = load_study_scene(resolve_scene("any_object"), setup.library, [seed])
    data = placed.placement(seed)
    rng = np.random.default_rng([seed, 27])
    made = {}

    def cell(sim):
        made["cell"] = FaultyCell(sim, kind, rng, sim.time + float(rng.uniform(2.0, 20.0)))
        return made["cell"]

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "scene.yaml"
        path.write_text(yaml.safe_dump(data))
        run, runner, scene = recognize_offline(path, seed, setup=setup, cell=cell,
                                               settings=_settings(kind))
    f = made["cell"]
    truth = f.sim.scene.objects[0]            # where the object is at the end (moved)
    recognized = bool(run.finish.recognized)
    nees, right = trials._right(setup, truth, runner, recognized)
    return {"kind": kind, "seed": seed, "model": truth.model, "sensor": f.sensor,
            "right": bool(right), "recognized": recognized, "message": run.finish.message,
            "nees": None if nees is None else float(nees),
            "goal_ends": [g.outcome for g in run.goals],
            "contacts": int(sum(g.contacts for g in run.runs)),
            "fault_began_s": f.began,
            "moved_on_s": None if f.began is None or f.stopped is None
            else f.stopped - f.began}


def offline_faults(runs: int, seed: int, jobs: int = 1, map_=None) -> dict:
    """``runs`` runs of each of OFFLINE_FAULTS (placements from ``seed``), on ``jobs``
    processes (or by ``map_(function, items)``, the bench's executor): per fault, how many
    ended right, how the others ended, the longest the robot moved on after the fault
    began before it first stood still (None: not before the recognition ended), contacts;
    and how many of its placements end right without it (``right_without``, from runs of
    them without a fault, ``without``): ``lost`` counts those the fault took, ended
    neither right nor naming it."""
    from april_bringup.trials import local_pool

    healthy = sorted({_without(kind) for kind in OFFLINE_FAULTS})
    work = [(kind, seed + k) for kind in [*healthy, *OFFLINE_FAULTS] for k in range(runs)]
    if map_ is not None:
        rows = list(map_(_offline_row, work))
    elif jobs > 1:
        with local_pool(jobs) as pool:
            rows = list(pool.map(_offline_row, work))
    else:
        rows = [_offline_row(w) for w in work]
    out = {}
    for kind, what in OFFLINE_FAULTS.items():
        mine = [r for r in rows if r["kind"] == kind]
        alone = {r["seed"]: r["right"] for r in rows if r["kind"] == _without(kind)}
        moved = [r["moved_on_s"] for r in mine if r["moved_on_s"] is not None]
        ends = {}
        for r in mine:
            if not r["right"]:
                parts = r["message"].split(":")
                key = ":".join(parts[:2] if parts[0] == "the cell stopped" else parts[:1])
                ends[key] = ends.get(key, 0) + 1
        out[kind] = {"what": what, "runs": len(mine), "right": sum(r["right"] for r in mine),
                     "named": sum(names_the_fault(r) for r in mine if not r["right"]),
                     # not right, not named, though right on the placement without it
                     "lost": sum(not r["right"] and not names_the_fault(r)
                                 and alone[r["seed"]] for r in mine),
                     "right_without": sum(alone[r["seed"]] for r in mine),
                     "not_right": ends, "contacts": sum(r["contacts"] for r in mine),
                     "moved_on_s_max": max(moved) if moved else None}
    without = {kind: {"runs": sum(r["kind"] == kind for r in rows),
                      "right": sum(r["right"] for r in rows if r["kind"] == kind),
                      "contacts": sum(r["contacts"] for r in rows if r["kind"] == kind)}
               for kind in healthy}
    return {"faults": out, "without": without, "rows": rows}


def names_the_fault(row: dict) -> bool:
    """Whether a run's end names its fault: a sensor fault's abort naming the sensor the
    fault was put into (another sensor named is a false alarm, not a name); a footprint
    off, an abort saying the vision's footprint disagrees with the sensed features, or
    with the goals (the likeliest hypothesis, where it places the object, contradicted by
    the goals that missed). An answer given (recognized) names nothing: it is right or
    wrong."""
    from april_recognition import wording

    kind = row["kind"].partition(", ")[0]
    said = {"stuck sensor": (f"sensor fault: {row['sensor']} is stuck",),
            "NaN sensor": (f"sensor fault: {row['sensor']} read NaN",),
            "footprint off 3 cm": ("the vision's footprint disagrees with the sensed "
                                   "features", wording.FOOTPRINT_CONTRADICTED)}.get(kind, ())
    return any(s in row["message"] for s in said) and not row["recognized"]


def _offline_row(item) -> dict:
    return offline_fault_run(*item)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="faults", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="campaign", required=True)
    f = sub.add_parser("fuzz", help="malformed goals over ROS")
    f.add_argument("--goals", type=int, default=1000)
    f.add_argument("--seed", type=int, default=0)
    processes = {"controller-death": (controller_death, "the controller killed mid-goal"),
                 "driver-stall": (driver_stall, "the simulator's process stopped 0.5 s"),
                 "sensing-death": (sensing_death, "the sensing server killed "
                                                  "mid-recognition")}
    for name, (_, what) in processes.items():
        c = sub.add_parser(name, help=what)
        c.add_argument("--runs", type=int, default=20)
        c.add_argument("--seed", type=int, default=0)
    o = sub.add_parser("offline", help="faults put into the ROS-free closed loop")
    o.add_argument("--runs", type=int, default=20)
    o.add_argument("--seed", type=int, default=0)
    o.add_argument("--jobs", type=int, default=1)
    args = parser.parse_args(argv)
    if args.campaign == "fuzz":
        out = fuzz(args.goals, args.seed)
    elif args.campaign == "offline":
        out = offline_faults(args.runs, args.seed, args.jobs)
    else:
        out = processes[args.campaign][0](args.runs, args.seed)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
