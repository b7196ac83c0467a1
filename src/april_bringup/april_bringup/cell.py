"""``cell``: the whole APRIL cell from one configuration file.

Run: ``ros2 run april_bringup cell [--config FILE] [--scene NAME_OR_FILE] [--seed N]
[--processes] [--executor single|multi|events] [--discovery-wait SECONDS]`` (here:
``april run april_bringup cell ...``). It reads config/cell.yaml of april_bringup
(april_bringup.cell_config), checks the scene, looks for another cell's nodes in its
domain for ``--discovery-wait`` s (DISCOVERY_WAIT by default), and starts the simulator,
the compliance controller, the sensing server, the recognition node and the Recognize
server: in this one process on one executor, or with ``--processes`` each in a process of
its own on that executor, which it supervises. Ctrl-C or SIGTERM ends every node (exit
0); a bad file, a domain where another cell already runs, or a node that ends on its own
stop the cell with one line saying why (exit 1). A node that ends on its own is named on
/april/cell/stopping first (std_msgs/String), so that a Recognize goal in flight ends
aborted with that message and its sensing goal is canceled (the robot stopped), before
the other nodes are ended.
"""

import argparse
import importlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import rclpy
import yaml
from action_msgs.msg import GoalStatus, GoalStatusArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.utilities import remove_ros_args
from std_msgs.msg import String

from april_bringup.cell_config import NODES, CellConfig, load_cell_config, node_parameters
from april_description import names
from april_description.config_file import ConfigError, share_file
from april_description.models import load_models
from april_ros.processes import end_processes
from april_ros.qos import LATCHED
from april_ros.run_node import run_nodes
from april_sim import scene as scenes
from april_sim.scene import load_scene, scene_path

PROGRAM = "cell"
#: How long the cell looks for another cell's nodes in its domain before it starts (s): a
#: second cell would share the first's topics, and DDS discovery shows a running cell's
#: nodes the later the busier the machine, so the wait is long enough for a loaded one.
DISCOVERY_WAIT = 5.0
#: How long a node process is given to end after SIGTERM (s).
STOP_WAIT = 10.0
#: How long, once a node died, the cell waits for a Recognize goal in flight to end
#: aborted with the cell's message before it ends the other nodes (s of wall time).
STOP_GRACE = 5.0
#: How long, after that goal ended (and at least after the cell said why it stops), its
#: result is given to reach its client before the nodes are ended (s of wall time).
STOP_LINGER = 0.5
#: The goal states of an action goal that has not ended (action_msgs/GoalStatus).
IN_FLIGHT = (GoalStatus.STATUS_ACCEPTED, GoalStatus.STATUS_EXECUTING,
             GoalStatus.STATUS_CANCELING)


def default_config() -> str:
    return share_file("april_bringup", __file__, "config", "cell.yaml")


def parse(argv) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog=PROGRAM, description=__doc__.splitlines()[0])
    parser.add_argument("--config", help="a cell file (default: april_bringup's "
                                         "config/cell.yaml)")
    parser.add_argument("--scene", help="a scene of april_sim by name, or a scene file")
    parser.add_argument("--seed", type=int, help="the simulator's seed")
    parser.add_argument("--processes", action="store_true", default=None,
                        help="each node in a process of its own, supervised")
    parser.add_argument("--executor", help="the one process's executor: single, multi or "
                                           "events (default: the file's)")
    parser.add_argument("--discovery-wait", type=_seconds, default=DISCOVERY_WAIT,
                        metavar="SECONDS",
                        help="how long to look for another cell in the domain before "
                             "starting (default: %(default)g s; a fresh domain needs less)")
    return parser.parse_args(argv)


def _seconds(text: str) -> float:
    """A command-line duration: a finite number of seconds >= 0."""
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0.0 <= value < float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds >= 0")
    return value


def configure(argv) -> tuple:
    """``(config, parameters by node, discovery wait s)`` from the command line, the file
    and the scene; raises ConfigError naming what is wrong."""
    args = parse(argv)
    config = load_cell_config(args.config or default_config(), args.scene, args.seed,
                              args.processes, args.executor)
    path = Path(scene_path(config.scene))
    if not path.is_file():
        scenes_folder = share_file("april_sim", scenes.__file__, "config", "scenes")
        known = ", ".join(sorted(p.stem for p in Path(scenes_folder).glob("*.yaml")))
        raise ConfigError(f"{config.file}: scene: {config.scene!r} is neither a scene of "
                          f"april_sim ({known}) nor a file")
    scene = load_scene(load_models(), path)
    return config, node_parameters(config, float(scene.table.height)), args.discovery_wait


def others_in_domain(context: Context | None = None, wait: float = DISCOVERY_WAIT) -> list:
    """The nodes of a cell (april_description.names.CELL_NODES) already running in this
    domain, as soon as discovery shows one; empty after ``wait`` s without. Other nodes
    (a client sending it a goal, say) are no cell."""
    node = rclpy.create_node("april_cell_probe", context=context,
                             start_parameter_services=False)
    try:
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline:
            found = {name for name, _ in node.get_node_names_and_namespaces()
                     if name in names.CELL_NODES}
            if found:
                return sorted(found)
            time.sleep(0.1)
        return []
    finally:
        node.destroy_node()


def _domain_error(found: list) -> str:
    domain = os.environ.get("ROS_DOMAIN_ID", "0")
    return (f"ROS domain {domain} already runs {', '.join(found)} (another cell?): stop it "
            "or give this one another ROS_DOMAIN_ID")


def make_nodes(config: CellConfig, parameters: dict, nodes: list) -> None:
    """Make the nodes of ``config`` (after rclpy.init), appending each to ``nodes``."""
    for name in config.nodes:
        module, cls, _ = NODES[name]
        make_node = getattr(importlib.import_module(module), cls)
        nodes.append(make_node(parameter_overrides=[
            Parameter(k, value=v) for k, v in parameters[name].items()]))


def in_one_process(config: CellConfig, parameters: dict, argv: list,
                   discovery_wait: float) -> int:
    """Every node in this process, on the configured executor, once ``discovery_wait`` s
    showed no other cell in the domain; ``argv`` the command line (its ROS arguments,
    ``--ros-args ...``, go to rclpy.init)."""

    def make(nodes):
        others = others_in_domain(wait=discovery_wait)
        if others:
            raise ValueError(_domain_error(others))
        make_nodes(config, parameters, nodes)
        nodes[0].get_logger().info(
            f"cell up: {', '.join(config.nodes)} in one process ({config.executor} "
            f"executor), scene {config.scene}, seed {config.seed}, {config.time_mode}")

    return run_nodes(make, PROGRAM, args=argv, executor=config.executor)


def command(name: str, parameters: dict, executor: str) -> list:
    """The command line of node ``name`` in a process of its own, on ``executor``."""
    module = NODES[name][0]
    out = [sys.executable, "-m", module, "--executor", executor, "--ros-args"]
    for key, value in parameters.items():
        out += ["-p", f"{key}:={yaml.safe_dump(value, default_flow_style=True).strip()}"
                      .replace("\n...", "")]
    return out


class Supervisor:
    """The ROS side of a cell in processes: it tells the nodes why the cell stops
    (/april/cell/stopping, std_msgs/String: the Recognize server ends its goal in flight
    aborted with it and cancels its sensing goal, whose server stops the robot), and it
    sees whether a Recognize or RecognizeScene goal is still in flight (their
    ``_action/status`` topics)."""

    def __init__(self, listeners: int = 0):
        self.listeners = listeners          # the nodes that take /april/cell/stopping
        self.node = rclpy.create_node(names.SUPERVISOR_NODE, start_parameter_services=False)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        # Latched: a node whose subscription has not matched the publisher yet (it came up
        # a moment ago) still gets it.
        self.stopping = self.node.create_publisher(String, names.CELL_STOPPING, LATCHED)
        self.goals = {}
        for action in (names.RECOGNIZE, names.RECOGNIZE_SCENE):
            self.node.create_subscription(
                GoalStatusArray, f"{action}/_action/status",
                lambda msg, a=action: self.goals.__setitem__(
                    a, [g.status for g in msg.status_list]), 10)

    def spin(self, seconds: float) -> None:
        """Take the messages that came, for up to ``seconds`` s."""
        self.executor.spin_once(timeout_sec=seconds)

    def in_flight(self) -> bool:
        """Whether a recognition goal has not ended."""
        return any(s in IN_FLIGHT for states in self.goals.values() for s in states)

    def stop(self, why: str, grace: float = STOP_GRACE) -> None:
        """Say ``why`` the cell stops, and wait up to ``grace`` s for the nodes that take it
        (``listeners``) to have it, for the recognition goal in flight, if any, to end,
        and STOP_LINGER more (at least that long in all) for its result to reach its
        client."""
        self.stopping.publish(String(data=why))
        start = time.monotonic()
        while (self.stopping.get_subscription_count() < self.listeners
               and time.monotonic() < start + grace):
            self.spin(0.02)      # not matched yet (seen: 0.1 to 0.5 s late); latched, it gets it
        ended = None
        while time.monotonic() < start + grace:
            self.spin(0.02)
            now = time.monotonic()
            if self.in_flight():
                ended = None
            elif ended is None:
                ended = now
            if ended is not None and now - max(ended, start) >= STOP_LINGER:
                break

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def in_processes(config: CellConfig, parameters: dict, discovery_wait: float) -> int:
    """Each node in a process of its own, once ``discovery_wait`` s showed no other cell
    in the domain; the cell ends with the first that ends: the others are told why
    (Supervisor.stop), then ended, the driver with them (its stale-command halt has
    stopped the robot when the node that died commanded it)."""
    rclpy.init(args=[PROGRAM])
    try:
        others = others_in_domain(wait=discovery_wait)
        if others:
            print(f"{PROGRAM}: error: {_domain_error(others)}", file=sys.stderr)
            return 1
        return _supervise(config, parameters, Supervisor(int("recognize" in config.nodes)))
    finally:
        rclpy.try_shutdown()


def _supervise(config: CellConfig, parameters: dict, supervisor: Supervisor) -> int:
    asked = []                       # a signal came: end every node
    for number in (signal.SIGTERM, signal.SIGINT):
        signal.signal(number, lambda _n, _f: asked.append(True))
    children = {}
    status = 0
    try:
        for name in config.nodes:
            children[name] = subprocess.Popen(command(name, parameters[name],
                                                       config.executor))
        print(f"{PROGRAM}: {', '.join(f'{n} (pid {p.pid})' for n, p in children.items())}; "
              f"scene {config.scene}, seed {config.seed}, {config.time_mode}", flush=True)
        while not asked:
            ended = [(n, p) for n, p in children.items() if p.poll() is not None]
            if ended:
                name, proc = ended[0]
                why = f"node {name} (pid {proc.pid}) ended with status {proc.returncode}"
                print(f"{PROGRAM}: error: {why}; stopping the cell", file=sys.stderr,
                      flush=True)
                supervisor.stop(why)
                status = 1
                break
            supervisor.spin(0.1)
    finally:
        supervisor.close()
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        for name, proc in end_processes(children, STOP_WAIT):
            print(f"{PROGRAM}: node {name} (pid {proc.pid}) ignored SIGTERM; killed",
                  file=sys.stderr)
            status = 1
    return status


def main(args=None) -> int:
    """``ros2 run april_bringup cell``."""
    argv = sys.argv if args is None else [PROGRAM, *args]
    try:
        config, parameters, discovery_wait = configure(remove_ros_args(argv)[1:])
    except ConfigError as error:
        print(f"{PROGRAM}: error: {error}", file=sys.stderr)
        return 1
    if config.processes:
        return in_processes(config, parameters, discovery_wait)
    return in_one_process(config, parameters, argv, discovery_wait)


if __name__ == "__main__":
    sys.exit(main())
