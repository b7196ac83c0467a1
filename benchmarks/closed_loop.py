"""The synchronous closed loop's cost per step, over ROS and without (the floor).

    python benchmarks/closed_loop.py [--repeats 5] [--kinds plane edge] [--json FILE]
    python benchmarks/closed_loop.py --split [--kinds edge]   # one process, by callback

The same goal (the default scene's box top, PLANE, its -y top edge, EDGE, or the vertex
at that edge's end, VERTEX, from one hypothesis 1 cm and 3 deg off, the same seed) is
sensed, interleaved, repeat by repeat:

- ``floor``: without ROS, april_bringup.offline.run_goal (the one loop the node graph
  closes, in one Python loop), in a fresh process each time (``--floor KIND``);
- ``one process``: the simulator (synchronous mode), the compliance controller and the
  sensing server in this process on one executor, ``single`` or ``events``, a client
  node beside them;
- ``three processes``: the same three nodes as ``april run`` processes on that executor
  (``--executor``), the client in this process.

Each goal is sent once the simulator steps. For each: the wall time from the goal sent
to its result, the simulator's steps meanwhile (/april/robot_status) and their ratio, ms
per step; medians over the repeats, and each configuration's median against the floor's
of the same run.
Every ROS configuration runs on a ROS_DOMAIN_ID of its own (APRIL_BENCH_DOMAIN, default
64, and up), discovery on localhost; the processes it starts it ends, by their ids.
"""

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np
import rclpy
from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rosgraph_msgs.msg import Clock

import april_spmodel as sp
from april_bringup import offline
from april_cli import rosenv
from april_control.controller_node import ComplianceControllerNode
from april_description import names
from april_description.cell import load_cell
from april_description.models import load_models
from april_interfaces.action import SenseFeature
from april_ros import messages, processes
from april_ros.run_node import EXECUTORS
from april_sensing.conversions import goal_msg
from april_sensing.goals import check_goal
from april_sensing.planning import Settings
from april_sensing.runner import GoalRunner, Sequencer
from april_sensing.sensing_node import SensingServerNode
from april_sim import scene as scenes
from april_sim.scene import load_scene
from april_sim.settings import SimConfig
from april_sim.sim_node import CellSimNode
from april_sim.simulation import CellSimulation

DOMAIN = int(os.environ.get("APRIL_BENCH_DOMAIN", "64"))
SEED = 3
#: The goals sensed, by name: (feature kind, edge length m).
GOALS = {"plane": (sp.PLANE, 0.0), "edge": (sp.EDGE, 0.16), "vertex": (sp.VERTEX, 0.12)}
HYPOTHESIS_COV = np.diag([0.01**2] * 3 + [np.radians(3.0)**2] * 3)
RESULT_TIMEOUT = 600.0


def hypothesis(kind_name: str) -> np.ndarray:
    """The goal's hypothesis (a location vector in ``world``, m and rad), the same every
    run: the true feature moved 1 cm and 3 deg by a seeded draw."""
    library = load_models()
    scene = load_scene(library)
    truth = {"plane": lambda: scenes.true_face(scene, library, "box_1", "face_1"),
             "edge": lambda: scenes.true_edge(scene, library, "box_1", 4, 5, "face_1"),
             "vertex": lambda: scenes.true_vertex(scene, library, "box_1", 4, 5, 7,
                                                  "face_1")}[kind_name]()
    return scenes.perturbed(truth, 0.01, np.radians(3.0), np.random.default_rng(7))


def floor(kind_name: str) -> dict:
    """The goal without ROS: wall s, steps, ms per step."""
    cell, library = load_cell(), load_models()
    settings = Settings.from_cell(cell)
    kind, length = GOALS[kind_name]
    position, quaternion, ros_cov = sp.to_pose_with_covariance(hypothesis(kind_name),
                                                               HYPOTHESIS_COV)
    goal = check_goal(kind, position, quaternion, ros_cov.ravel(), length, 0.05, 0.0, 0.0,
                      settings)
    sim = CellSimulation(cell, library, load_scene(library), SimConfig(seed=SEED))
    try:
        start = time.perf_counter()
        run = offline.run_goal(sim, Sequencer(goal, settings))
        wall = time.perf_counter() - start
    finally:
        sim.close()
    ok = run.error is None
    return row(wall, run.steps, ok, "" if ok else str(run.error))


def floor_process(kind_name: str) -> dict:
    """``floor`` in a fresh Python process: one that never ran ROS (a process that did
    keeps Fast DDS's threads and rclpy's objects, which slow the floor down)."""
    try:
        return _fresh_floor(kind_name)
    except RuntimeError as error:
        return row(0.0, 0, False, str(error))


def _fresh_floor(kind_name: str, *flags: str) -> dict:
    """The JSON line of ``closed_loop.py --floor KIND [flags]`` run in a fresh process;
    RuntimeError naming its exit status and last line of stderr if it failed."""
    done = subprocess.run([sys.executable, __file__, "--floor", kind_name, *flags],
                          capture_output=True, text=True, timeout=RESULT_TIMEOUT)
    if done.returncode != 0:
        raise RuntimeError(f"floor process exited {done.returncode}: "
                           f"{done.stderr.strip().splitlines()[-1:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def row(wall: float, steps: int, ok: bool, message: str) -> dict:
    return {"wall_s": wall, "steps": int(steps), "ms_per_step": 1e3 * wall / max(steps, 1),
            "ok": bool(ok), "message": message}


class StepWatch:
    """The simulator's step count, from /clock (a step a control period): the lightest
    message the simulator publishes anyway, so that watching costs the loop the least."""

    def __init__(self, node, period: float = SimConfig().period):
        self.step = None
        self.period_ns = round(period * 1e9)
        node.create_subscription(Clock, names.CLOCK, self._on_clock, 10)

    def _on_clock(self, msg):
        self.step = round(messages.nanoseconds(msg.clock) / self.period_ns)


def send_and_time(node, client, kind_name: str, spin, spin_once) -> dict:
    """Once the simulator steps, send the goal from ``node``'s ``client``;
    ``spin(future, timeout)`` until done. The steps are the simulator's from the goal
    sent to its result."""
    kind, length = GOALS[kind_name]
    goal = goal_msg(kind, hypothesis(kind_name), HYPOTHESIS_COV, length)
    watch = StepWatch(node)
    deadline = time.monotonic() + 60.0
    while (watch.step is None or not client.server_is_ready()) \
            and time.monotonic() < deadline:
        spin_once()
    if watch.step is None:
        return row(0.0, 0, False, "the simulator did not step in 60 s")
    first = watch.step
    start = time.perf_counter()
    sent = client.send_goal_async(goal)
    spin(sent, 30.0)
    handle = sent.result()
    if handle is None or not handle.accepted:
        return row(time.perf_counter() - start, 0, False, "goal not accepted")
    result = handle.get_result_async()
    spin(result, RESULT_TIMEOUT)
    wall = time.perf_counter() - start
    answer = result.result()
    if answer is None:
        return row(wall, 0, False, f"no result in {RESULT_TIMEOUT:g} s")
    ok = answer.status == GoalStatus.STATUS_SUCCEEDED
    return row(wall, watch.step - first, ok, answer.result.message)


def one_process(kind_name: str, executor_name: str, domain: int) -> dict:
    """The three nodes and the client in this process on one executor."""
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    executor = EXECUTORS[executor_name](context=context)
    quiet = Parameter("use_sim_time", value=True)
    nodes = [CellSimNode(context=context, parameter_overrides=[
                 Parameter("time_mode", value="synchronous"), Parameter("seed", value=SEED),
                 Parameter("publish_ground_truth", value=False)]),
             ComplianceControllerNode(context=context, parameter_overrides=[quiet]),
             SensingServerNode(context=context, parameter_overrides=[quiet])]
    return client_run(context, executor, nodes, kind_name)


#: What ``split`` times in the one-process run: (owner, method, label).
SPLIT = (
    (CellSimNode, "_on_twist", "simulator: the twist callbacks, a step's work in them"),
    (CellSimulation, "step", "  of which CellSimulation.step"),
    (CellSimNode, "_publish", "  of which building and publishing its messages"),
    (SensingServerNode, "_on_state", "sensing server: its driver state callback"),
    (SensingServerNode, "_on_compliance_status", "sensing server: its compliance status "
                                                 "callback"),
    (GoalRunner, "on_sample", "  of which the goal runner"),
    (ComplianceControllerNode, "_on_ranges", "controller: its range array callback"),
    (Publisher, "publish", "every publish, all nodes"),
)


#: The floor's own work, timed the same way without ROS and in ``split``'s run.
CORE = ((CellSimulation, "step", "  of which CellSimulation.step"),
        (GoalRunner, "on_sample", "  of which the goal runner"))


def timed_calls(pairs, run):
    """``run()`` with the methods of ``pairs`` ((owner, method, label), ...) timed (each
    call's wall time, summed by label): its result and ``label -> s``."""
    spent: dict = {}
    originals = [(owner, name, getattr(owner, name)) for owner, name, _ in pairs]

    def timed(function, label):
        def call(*args, **kwargs):
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                spent[label] = spent.get(label, 0.0) + time.perf_counter() - start
        return call

    for (owner, name, label), (_, _, function) in zip(pairs, originals, strict=True):
        setattr(owner, name, timed(function, label))
    try:
        return run(), spent
    finally:
        for owner, name, function in originals:
            setattr(owner, name, function)


def core_floor(kind_name: str) -> dict:
    """``floor`` with its own work timed by call (CORE): µs per step in each."""
    r, spent = timed_calls(CORE, lambda: floor(kind_name))
    return {**r, "us_per_step": {label: 1e6 * spent.get(label, 0.0) / max(r["steps"], 1)
                                 for _, _, label in CORE}}


def core_floor_process(kind_name: str) -> dict:
    """``core_floor`` in a fresh process (as ``floor_process``); RuntimeError if it
    failed."""
    return _fresh_floor(kind_name, "--core")


def split(kind_name: str, executor_name: str = "events", domain: int = DOMAIN) -> dict:
    """``one_process`` with the nodes' callbacks timed (each call's wall time, summed):
    µs per step in each, and what is left of the wall time (the executor taking and
    dispatching the messages, the /clock callbacks)."""
    r, spent = timed_calls(SPLIT, lambda: one_process(kind_name, executor_name, domain))
    per_step = {label: 1e6 * spent.get(label, 0.0) / max(r["steps"], 1)
                for _, _, label in SPLIT}
    callbacks = sum(per_step[label] for _, _, label in SPLIT if not label.startswith((" ",
                                                                                     "every")))
    per_step["left: the executor and /clock"] = 1e3 * r["ms_per_step"] - callbacks
    return {**r, "us_per_step": per_step}


def client_run(context, executor, nodes: list, kind_name: str) -> dict:
    """Add a client node and ``nodes`` to ``executor``, sense ``kind_name`` with it, then
    shut the executor, the nodes and ``context`` down."""
    client_node = rclpy.create_node("april_bench_client", context=context)
    nodes.append(client_node)
    for node in nodes:
        node.get_logger().set_level(rclpy.logging.LoggingSeverity.WARN)
        executor.add_node(node)

    def spin(future, timeout):
        deadline = time.monotonic() + timeout
        while not future.done() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)

    try:
        client = ActionClient(client_node, SenseFeature, names.SENSE_FEATURE)
        return send_and_time(client_node, client, kind_name, spin,
                             lambda: executor.spin_once(timeout_sec=0.05))
    finally:
        executor.shutdown()
        for node in reversed(nodes):
            node.destroy_node()
        context.try_shutdown()


def three_processes(kind_name: str, executor_name: str, domain: int) -> dict:
    """The three nodes as processes on ``executor_name``; the client here."""
    env = dict(os.environ)
    rosenv.apply(env)
    env["ROS_DOMAIN_ID"] = str(domain)
    quiet = ["--ros-args", "--log-level", "warn"]
    run = [sys.executable, "-m", "april_cli.main", "run"]
    commands = [[*run, "april_sim", "cell_sim", "--executor", executor_name, *quiet,
                 "-p", "time_mode:=synchronous", "-p", f"seed:={SEED}",
                 "-p", "publish_ground_truth:=false"],
                [*run, "april_control", "compliance_controller", "--executor",
                 executor_name, *quiet, "-p", "use_sim_time:=true"],
                [*run, "april_sensing", "sensing_server", "--executor", executor_name,
                 *quiet, "-p", "use_sim_time:=true"]]
    procs = [subprocess.Popen(c, env=env) for c in commands]
    try:
        context = Context()
        rclpy.init(context=context, domain_id=domain)
        return client_run(context, EXECUTORS[executor_name](context=context), [], kind_name)
    finally:
        end_processes(procs)


def end_processes(procs) -> None:
    """End the processes started here (april_ros.processes), saying which were killed."""
    for name, _ in processes.end_processes(procs, 10.0):
        print(f"process {name} ignored SIGTERM for 10 s; killed", file=sys.stderr)


CONFIGURATIONS = (("floor", None), ("one process", "events"), ("one process", "single"),
                  ("three processes", "events"), ("three processes", "single"))


def measure(kinds, repeats: int, configurations=CONFIGURATIONS) -> dict:
    """Every configuration on every kind, interleaved, ``repeats`` times; the rows and
    their medians."""
    rows = []
    domain = DOMAIN
    for repeat in range(repeats):
        for kind_name in kinds:
            for where, executor in configurations:
                if where == "floor":
                    r = floor_process(kind_name)
                elif where == "one process":
                    r = one_process(kind_name, executor, domain)
                else:
                    r = three_processes(kind_name, executor, domain)
                domain += 1
                r.update(kind=kind_name, where=where, executor=executor or "",
                         repeat=repeat)
                rows.append(r)
                print(f"{kind_name:5s} {where:15s} {executor or '':6s} "
                      f"{r['wall_s']:7.2f} s {r['steps']:6d} steps "
                      f"{r['ms_per_step']:6.3f} ms/step {'ok' if r['ok'] else r['message']}",
                      flush=True)
    return {"rows": rows, "summary": summarise(rows, kinds, configurations)}


def summarise(rows, kinds, configurations) -> list:
    out = []
    for kind_name in kinds:
        floor_rows = [r for r in rows if r["kind"] == kind_name and r["where"] == "floor"]
        floor_ms = float(np.median([r["ms_per_step"] for r in floor_rows]))
        for where, executor in configurations:
            mine = [r for r in rows if r["kind"] == kind_name and r["where"] == where
                    and r["executor"] == (executor or "")]
            ms = float(np.median([r["ms_per_step"] for r in mine]))
            out.append({"kind": kind_name, "where": where, "executor": executor or "",
                        "n": len(mine), "ok": sum(r["ok"] for r in mine),
                        "median_ms_per_step": ms,
                        "p95_ms_per_step": float(np.percentile(
                            [r["ms_per_step"] for r in mine], 95)),
                        "median_wall_s": float(np.median([r["wall_s"] for r in mine])),
                        "median_steps": float(np.median([r["steps"] for r in mine])),
                        "ratio_to_floor": ms / floor_ms})
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--kinds", nargs="+", choices=tuple(GOALS), default=["plane"])
    parser.add_argument("--json", help="write the rows and the summary to this file")
    parser.add_argument("--split", action="store_true",
                        help="one process on events, its step split by callback")
    parser.add_argument("--floor", choices=tuple(GOALS),
                        help="only the floor of this kind, as one JSON line")
    parser.add_argument("--core", action="store_true",
                        help="with --floor: its step and runner timed by call")
    args = parser.parse_args()
    if args.floor:
        print(json.dumps(core_floor(args.floor) if args.core else floor(args.floor)))
        return 0
    if args.split:
        r = split(args.kinds[0])
        print(f"{args.kinds[0]}, one process, events: {r['ms_per_step']:.3f} ms per step")
        for label, us in r["us_per_step"].items():
            print(f"{us:8.1f} us  {label}")
        return 0
    results = measure(args.kinds, args.repeats)
    print(f"\n{'kind':5s} {'where':15s} {'executor':8s} {'ms/step':>8s} {'x floor':>8s} "
          f"{'wall s':>7s} ok/n")
    for s in results["summary"]:
        print(f"{s['kind']:5s} {s['where']:15s} {s['executor']:8s} "
              f"{s['median_ms_per_step']:8.3f} {s['ratio_to_floor']:8.2f} "
              f"{s['median_wall_s']:7.2f} {s['ok']}/{s['n']}")
    if args.json:
        with open(args.json, "w") as out:
            json.dump(results, out, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
