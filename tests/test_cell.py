"""The cell executable (april_bringup.cell): its configuration, a goal served by it in one
process, its supervision of separate processes, and its refusals (a bad file, an unknown
scene, a domain another cell runs in)."""

import os
import signal
import subprocess
import sys
import time

import pytest
import yaml
from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient

from april_bringup.active import one_object_scene
from april_bringup.cell import DISCOVERY_WAIT, default_config, parse
from april_bringup.cell_config import NODES, CellConfig, load_cell_config, node_parameters
from april_description import names
from april_description.config_file import ConfigError, share_file
from april_interfaces.action import Recognize
from april_sim import scene as scenes

BASE = share_file("april_sim", scenes.__file__, "config", "scenes", "default.yaml")
#: How long a cell started in the test's own fresh domain looks for another (s): no other
#: cell can be there, so a short look does.
FRESH_DOMAIN = ("--discovery-wait", "0.2")
#: Sensing that moves briskly (tests/test_demo.py's), for a goal within a test's time.
BRISK = """\
parameters:
  sensing: {speed: 0.2, approach_speed: 0.08, angular_speed: 1.5, crossing_speed: 0.015,
            clearance: 0.01, transfer_height: 0.06, settle_time: 0.1, settle_tolerance: 0.003}
"""


def write(tmp_path, text: str):
    path = tmp_path / "cell.yaml"
    path.write_text(text)
    return path


def test_the_packaged_cell_file_starts_every_node_in_one_process():
    config = load_cell_config(default_config())
    assert config.nodes == tuple(NODES) and not config.processes
    assert (config.scene, config.seed, config.time_mode) == ("default", 1, "synchronous")
    assert config.executor == "events"
    overridden = load_cell_config(default_config(), scene="plane_far", seed=7, processes=True,
                                  executor="single")
    assert (overridden.scene, overridden.seed, overridden.processes, overridden.executor) == (
        "plane_far", 7, True, "single")


def test_each_node_gets_the_scene_the_clock_and_the_table():
    config = CellConfig(scene="plane_far", seed=3, nodes=("sim", "sensing", "recognize"),
                        parameters={"sensing": {"speed": 0.04}})
    params = node_parameters(config, 0.25)
    assert params == {
        "sim": {"scene_file": "plane_far", "seed": 3, "time_mode": "synchronous"},
        "sensing": {"use_sim_time": True, "speed": 0.04},
        "recognize": {"support_height": 0.25},
    }


@pytest.mark.parametrize(("text", "message"), [
    ("scene: [", "cannot read the cell file"),
    ("- a list", "a cell file is a mapping of scene, seed"),
    ("sceen: default", "unknown field(s) sceen; the fields are scene, seed"),
    ("seed: -1", "seed: an integer >= 0, got -1"),
    ("seed: true", "seed: an integer >= 0, got True"),
    ("time_mode: fast", "time_mode: one of lockstep, synchronous, realtime, got 'fast'"),
    ("executor: async", "executor: one of single, multi, events, got 'async'"),
    ("nodes: [sim, planner]", "nodes: unknown node(s) planner; the nodes are sim, "),
    ("nodes: [sim, sim]", "nodes: a node is named twice"),
    ("nodes: []", "nodes: a list of some of sim, controller"),
    ("processes: 2", "processes: true or false, got 2"),
    ("parameters: {planner: {a: 1}}", "parameters: unknown node(s) planner"),
    ("parameters: {sim: 3}", "parameters: a mapping from node names to mappings"),
])
def test_a_bad_cell_file_is_refused_naming_the_file_and_the_field(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_cell_config(path)
    assert str(info.value).startswith(f"{path}: ") and message in str(info.value)


def test_the_discovery_wait_is_an_option_of_seconds():
    assert parse([]).discovery_wait == DISCOVERY_WAIT == 5.0
    assert parse(["--discovery-wait", "0.5"]).discovery_wait == 0.5
    assert parse(["--discovery-wait", "0"]).discovery_wait == 0.0


@pytest.mark.parametrize("value", ["-1", "soon", "inf", "nan"])
def test_a_bad_discovery_wait_is_refused_naming_it(value, capsys):
    with pytest.raises(SystemExit) as info:
        parse(["--discovery-wait", value])
    assert info.value.code == 2
    assert f"--discovery-wait: {value!r} is not a number of seconds >= 0" in \
        capsys.readouterr().err


def cell_command(*args) -> list:
    return [sys.executable, "-m", "april_bringup.cell", *args]


def start(ros, tmp_path, *args):
    """The cell as a process of this test (its output to a file: its nodes log a lot)."""
    out = open(tmp_path / f"cell-{len(ros.processes)}.log", "w")   # noqa: SIM115
    proc = subprocess.Popen(cell_command(*args), env=ros.env, stdout=out,
                            stderr=subprocess.STDOUT, text=True)
    ros.processes.append(proc)
    return proc


def log_of(tmp_path, index: int) -> str:
    return (tmp_path / f"cell-{index}.log").read_text()


def one_object(tmp_path, seed: int):
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(one_object_scene(BASE, seed)))
    return path


def stopped_within(proc, seconds: float) -> int | None:
    try:
        return proc.wait(seconds)
    except subprocess.TimeoutExpired:
        return None


def test_the_cell_in_one_process_serves_a_goal_then_stops_cleanly(ros, tmp_path):
    """The whole cell in one process, on the default executor; a Recognize goal sent as
    soon as the server answers, by a client that was there first, named as `april
    send-goal`'s (a node of no cell): a bad one, refused naming the field (a recognition
    through the cell's nodes is the demo's, tests/test_demo.py). SIGTERM ends it, exit 0.
    The nodes on each executor are tests/test_ros_surface.py's."""
    probe = ros.node("april_send_goal")
    client = ActionClient(probe, Recognize, names.RECOGNIZE)
    proc = start(ros, tmp_path, "--scene", str(one_object(tmp_path, 1)), "--seed", "1",
                 *FRESH_DOMAIN)
    assert client.wait_for_server(timeout_sec=30.0), log_of(tmp_path, 0)
    goal = Recognize.Goal(position_precision=float("nan"))
    sent = ros.result(client.send_goal_async(goal), 30.0, "the acceptance")
    answer = ros.result(sent.get_result_async(), 30.0, "the answer")
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.message == ("bad goal: position_precision nan is not a finite "
                                     "value >= 0")
    proc.send_signal(signal.SIGTERM)
    assert stopped_within(proc, 10.0) == 0, log_of(tmp_path, 0)
    assert ("cell up: sim, controller, sensing, recognition, recognize in one process "
            "(events executor)") in log_of(tmp_path, 0)


#: A cell of two light nodes (no simulator): what the supervision tests need of one.
LIGHT = "scene: plane_far\nnodes: [controller, recognition]\n"
#: The ROS name of each node of the cell file.
NODE_NAMES = {"sim": names.SIM_NODE, "controller": names.CONTROLLER_NODE,
              "sensing": names.SENSING_NODE, "recognition": names.RECOGNITION_NODE,
              "recognize": names.RECOGNIZE_NODE}


def started_in_processes(ros, tmp_path, probe, nodes=("controller", "recognition")) -> tuple:
    """A light cell of ``nodes`` in processes, its nodes up: (process, pids by node, log
    index). The test's domain holds no other cell (a first one is gone from the graph
    before a second starts): a short discovery wait."""
    index = len(ros.processes)
    config = write(tmp_path, LIGHT.replace("controller, recognition", ", ".join(nodes)))
    proc = start(ros, tmp_path, "--config", str(config), "--processes", *FRESH_DOMAIN)
    deadline = time.monotonic() + 30.0
    while "(pid " not in log_of(tmp_path, index) and time.monotonic() < deadline:
        time.sleep(0.1)
    first = log_of(tmp_path, index)
    pids = {name: int(first.split(f"{name} (pid ")[1].split(")")[0]) for name in nodes}
    ros.wait_for(lambda: {NODE_NAMES[n] for n in nodes} <= {
        n for n, _ in probe.get_node_names_and_namespaces()}, 30.0, "the nodes")
    return proc, pids, index


def gone(pids) -> bool:
    """Whether none of the processes ``pids`` is left (the cell reaped each)."""
    for pid in pids.values():
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            continue
        return False
    return True


def test_the_cell_in_processes_ends_every_node_on_sigterm(ros, tmp_path):
    probe = ros.node("probe")
    proc, pids, index = started_in_processes(ros, tmp_path, probe)
    proc.send_signal(signal.SIGTERM)                         # a clean stop
    assert stopped_within(proc, 15.0) == 0, log_of(tmp_path, index)
    assert gone(pids)
    ros.wait_for(lambda: not any(n.startswith("april_") and n != "april_cell_probe" for n, _
                                 in probe.get_node_names_and_namespaces()), 20.0,
                 "the nodes to leave the graph")


def test_the_cell_in_processes_ends_when_a_node_dies_naming_it(ros, tmp_path):
    probe = ros.node("probe")
    proc, pids, index = started_in_processes(ros, tmp_path, probe)
    os.kill(pids["recognition"], signal.SIGKILL)            # a node dies
    assert stopped_within(proc, 15.0) == 1, log_of(tmp_path, index)
    assert f"cell: error: node recognition (pid {pids['recognition']}) ended with status " \
           "-9; stopping the cell" in log_of(tmp_path, index)
    assert gone(pids)                                       # every other node ended too


def test_a_node_that_dies_ends_the_recognition_in_flight_with_the_cells_message(ros,
                                                                               tmp_path):
    """A Recognize goal in flight (waiting for a footprint: this cell has no vision) when
    the controller is killed: the cell tells the Recognize server why it stops, the goal
    ends aborted with that message, then the cell ends naming the node (exit 1)."""
    probe = ros.node("probe")
    client = ActionClient(probe, Recognize, names.RECOGNIZE)
    proc, pids, index = started_in_processes(ros, tmp_path, probe,
                                             ("controller", "recognize"))
    assert client.wait_for_server(timeout_sec=30.0), log_of(tmp_path, index)
    feedback = []
    goal = Recognize.Goal()
    goal.timeout.sec = 60
    sent = ros.result(client.send_goal_async(goal, feedback_callback=feedback.append), 30.0,
                      "the acceptance")
    result = sent.get_result_async()          # asked at once, as every client does
    ros.wait_for(lambda: feedback, 30.0, "the goal waiting for a footprint")
    os.kill(pids["controller"], signal.SIGKILL)
    answer = ros.result(result, 30.0, "the answer")
    why = f"node controller (pid {pids['controller']}) ended with status -9"
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.message.startswith(f"the cell is stopping: {why} (while waiting "
                                            "for a footprint"), answer.result.message
    assert stopped_within(proc, 15.0) == 1, log_of(tmp_path, index)
    assert f"cell: error: {why}; stopping the cell" in log_of(tmp_path, index)
    assert gone(pids)


def test_an_unknown_scene_ends_the_cell_with_one_line(ros):
    out = subprocess.run(cell_command("--scene", "nosuch"), env=ros.env, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 1
    assert "scene: 'nosuch' is neither a scene of april_sim (default, plane_far" in out.stderr
    assert "Traceback" not in out.stderr


def test_a_domain_in_use_ends_the_cell_with_one_line(ros, tmp_path):
    first = start(ros, tmp_path, "--config", str(write(tmp_path, LIGHT)), *FRESH_DOMAIN)
    probe = ros.node("probe")
    ros.wait_for(lambda: names.CONTROLLER_NODE in {n for n, _ in
                                                     probe.get_node_names_and_namespaces()},
                 30.0, "the first cell")
    # The second cell looks for the first for the whole default wait, long enough for a
    # loaded machine's discovery to show it.
    out = subprocess.run(cell_command("--scene", "plane_far"), env=ros.env,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 1, out.stderr
    assert f"cell: error: ROS domain {ros.domain_id} already runs april_compliance_controller" \
        in out.stderr
    first.send_signal(signal.SIGTERM)
    assert stopped_within(first, 10.0) == 0
