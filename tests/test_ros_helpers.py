"""What every APRIL node shares from april_ros, on its own: durations, deadlines, the
one-goal gate, a log line per severity, ending child processes, and destroying nodes
with their action servers and clients."""

import subprocess
import sys
import time
from types import SimpleNamespace

import pytest
from rclpy.action import GoalResponse

from april_ros import actions
from april_ros.processes import end_processes
from april_ros.run_node import destroy_nodes


def test_a_duration_is_to_the_nanosecond_and_never_negative():
    assert (actions.duration(1.5).sec, actions.duration(1.5).nanosec) == (1, 500_000_000)
    late = actions.duration(2.9999999999)                     # rounds up to 3 s
    assert (late.sec, late.nanosec) == (3, 0)
    assert (actions.duration(-4.0).sec, actions.duration(-4.0).nanosec) == (0, 0)
    assert actions.duration(1e-9).nanosec == 1


def test_a_deadline_passes_after_its_seconds():
    deadline = actions.Deadline(0.05)
    assert not deadline.passed and 0.0 <= deadline.elapsed < 0.05
    time.sleep(0.06)
    assert deadline.passed and deadline.elapsed >= 0.05 and deadline.seconds == 0.05


class Logger:
    """A stand-in for rclpy's logger: what was logged at which severity."""

    def __init__(self):
        self.lines = []

    def __getattr__(self, severity):
        return lambda text: self.lines.append((severity, text))


def test_one_goal_at_a_time_the_next_rejected_with_a_warning():
    logger = Logger()
    gate = actions.SingleGoal(SimpleNamespace(get_logger=lambda: logger), "a recognition")
    assert gate.on_goal(None) == GoalResponse.ACCEPT and gate.busy
    assert gate.on_goal(None) == GoalResponse.REJECT
    assert logger.lines == [("warning", "goal rejected: a recognition is running (one at a "
                                        "time; cancel it first)")]
    gate.release()
    assert not gate.busy and gate.on_goal(None) == GoalResponse.ACCEPT


def test_each_severity_is_logged_from_a_site_of_its_own():
    logger = Logger()
    for severity in ("debug", "info", "warning", "error"):
        actions.log(logger, severity, severity)
    actions.log_end(logger, actions.SUCCEEDED, "done")
    actions.log_end(logger, actions.ABORTED, "failed")
    assert logger.lines == [("debug", "debug"), ("info", "info"), ("warning", "warning"),
                            ("error", "error"), ("info", "done"), ("warning", "failed")]
    with pytest.raises(KeyError):
        actions.log(logger, "fatal", "no such severity here")


def test_ending_children_kills_only_the_one_that_ignores_sigterm_and_says_which():
    """Two children: one ends on SIGTERM, one ignores it and is killed after the wait;
    the list names the one killed."""
    polite = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    stubborn = subprocess.Popen([sys.executable, "-c",
                                 "import signal, sys, time\n"
                                 "signal.signal(signal.SIGTERM, signal.SIG_IGN)\n"
                                 "print('ready', flush=True); time.sleep(60)"],
                                stdout=subprocess.PIPE, text=True)
    assert stubborn.stdout.readline().strip() == "ready"     # its handler is set
    started = time.monotonic()
    killed = end_processes({"polite": polite, "stubborn": stubborn}, wait=0.5)
    assert [name for name, _ in killed] == ["stubborn"]
    assert polite.returncode == -15 and stubborn.returncode == -9
    assert time.monotonic() - started < 5.0
    ended = subprocess.Popen([sys.executable, "-c", "pass"])
    ended.wait()
    assert end_processes([ended]) == []                       # already gone: nothing to do


def test_destroying_nodes_destroys_their_action_servers_and_clients_too(ros):
    """Node.destroy_node leaves an action server alive (answering in the domain, as the
    demo's did for the tests after it); destroy_nodes takes each node's action servers
    and clients with it."""
    from rclpy.action import ActionClient, ActionServer

    from april_interfaces.action import SenseFeature

    server_node, client_node = ros.node("with_server"), ros.node("with_client")
    server = ActionServer(server_node, SenseFeature, "/test/sense", lambda handle: None)
    client = ActionClient(client_node, SenseFeature, "/test/sense")
    assert server in list(server_node.waitables) and client in list(client_node.waitables)
    for node in (server_node, client_node):       # off the harness's spin first
        ros.nodes.remove(node)
        ros.executor.remove_node(node)
    destroy_nodes([server_node, client_node])
    assert list(server_node.waitables) == [] and list(client_node.waitables) == []
