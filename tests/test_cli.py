"""The ``april`` command: run, send-goal and echo, and their error paths."""

import os
import stat

import pytest
import yaml
from node_tools import SenseFeatureStub
from ros_harness import april_command

from april_cli.interfaces import INTERFACE_KINDS, get_interface
from april_interfaces.msg import Feature

APRIL = april_command()


def assert_one_line_error(proc, *fragments):
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("april: error: "), proc.stderr
    for fragment in fragments:
        assert fragment in lines[0]


@pytest.fixture
def fake_prefix(tmp_path, monkeypatch):
    """An ament prefix holding package ``fakepkg`` with executable ``hello``."""
    (tmp_path / "share/ament_index/resource_index/packages").mkdir(parents=True)
    (tmp_path / "share/ament_index/resource_index/packages/fakepkg").touch()
    exe = tmp_path / "lib/fakepkg/hello"
    exe.parent.mkdir(parents=True)
    exe.write_text("#!/bin/sh\necho \"hello $ROS_AUTOMATIC_DISCOVERY_RANGE $*\"\n")
    exe.chmod(exe.stat().st_mode | stat.S_IXUSR)
    monkeypatch.setenv("AMENT_PREFIX_PATH",
                       os.pathsep.join([str(tmp_path), os.environ["AMENT_PREFIX_PATH"]]))
    return tmp_path


# --- run -------------------------------------------------------------------------------------

def test_run_resolves_the_executable_as_ros2_run_does(ros, fake_prefix):
    proc = ros.run([*APRIL, "run", "fakepkg", "hello", "a", "--b"])
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "hello LOCALHOST a --b"


def test_run_starts_an_installed_executable_of_the_workspace(ros):
    proc = ros.run([*APRIL, "run", "april_sensing", "spmodel_demo", "--seed", "4"])
    assert proc.returncode == 0, proc.stderr
    assert "plane (Fig. 3)" in proc.stdout and "edge (Fig. 4)" in proc.stdout


def test_run_unknown_package(ros):
    assert_one_line_error(ros.run([*APRIL, "run", "no_such_pkg", "x"]), "'no_such_pkg'")


def test_run_unknown_executable_lists_the_known_ones(ros, fake_prefix):
    assert_one_line_error(ros.run([*APRIL, "run", "fakepkg", "nope"]), "'nope'", "hello")


# --- echo ------------------------------------------------------------------------------------

@pytest.fixture
def feature_talker(ros):
    node = ros.node("feature_talker")
    pub = node.create_publisher(Feature, "/april/features", 10)
    msg = Feature(kind=Feature.PLANE, id=3)
    msg.header.frame_id = "world"
    msg.pose.pose.position.x = 0.25
    node.create_timer(0.05, lambda: pub.publish(msg))
    return pub


@pytest.mark.parametrize("explicit_type", [False, True])
def test_echo_prints_a_message_as_yaml(ros, feature_talker, explicit_type):
    args = [*APRIL, "echo", "/april/features", "--once", "--timeout", "20"]
    if explicit_type:
        args.insert(3, "april_interfaces/msg/Feature")
    proc = ros.run(args)
    assert proc.returncode == 0, proc.stderr
    text, sep, _ = proc.stdout.partition("---")
    assert sep
    data = yaml.safe_load(text)
    assert data["kind"] == Feature.PLANE and data["id"] == 3
    assert data["header"]["frame_id"] == "world"
    assert data["pose"]["pose"]["position"]["x"] == 0.25
    assert len(data["spmodel_covariance"]) == 36


def test_echo_count_prints_that_many(ros, feature_talker):
    proc = ros.run([*APRIL, "echo", "april/features", "-n", "3", "--timeout", "20"])
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count("---") == 3


def test_echo_topic_without_publisher(ros):
    assert_one_line_error(ros.run([*APRIL, "echo", "/nobody", "--wait", "0.5"]), "'/nobody'")


def test_echo_unknown_type(ros):
    assert_one_line_error(
        ros.run([*APRIL, "echo", "/x", "april_interfaces/msg/Nope", "--timeout", "1"]),
        "no msg 'Nope'")


def test_an_interface_is_looked_up_as_one_of_its_kinds_only():
    """get_interface takes a msg, srv or action type name; any other kind is a caller's
    mistake, refused before the name is read."""
    assert INTERFACE_KINDS == ("msg", "srv", "action")
    assert get_interface("april_interfaces/msg/Feature", "msg") is Feature
    assert get_interface("april_interfaces/Feature", "msg") is Feature
    with pytest.raises(ValueError, match="kind 'idl': one of msg, srv, action"):
        get_interface("april_interfaces/idl/Feature", "idl")


def test_echo_times_out_when_nothing_comes(ros):
    proc = ros.run([*APRIL, "echo", "/quiet", "std_msgs/msg/Empty", "--timeout", "0.5"])
    assert_one_line_error(proc, "no message on '/quiet'")


# --- send-goal -------------------------------------------------------------------------------

@pytest.fixture
def sense_server(ros_mt):
    """A SenseFeature server that echoes the goal back; rejects a negative standoff."""
    return SenseFeatureStub(ros_mt.node("sense_server"), "echo").goals


SEND = [*APRIL, "send-goal", "/april/sense_feature", "april_interfaces/action/SenseFeature"]


def test_send_goal_fills_the_goal_prints_feedback_and_result(ros_mt, sense_server):
    covariance = [1e-4] + [0] * 35
    goal = ("{kind: 1, standoff: 0.05, length: 1, timeout: {sec: 30}, hypothesis: "
            f"{{pose: {{position: {{x: 0.5, y: -0.1}}}}, covariance: {covariance}}}}}")
    proc = ros_mt.run([*SEND, goal, "-f"])
    assert proc.returncode == 0, proc.stderr + proc.stdout
    out = proc.stdout
    assert "Goal accepted with ID:" in out
    assert "Feedback:" in out and "phase: approach" in out
    assert "Result:" in out and "- guarded approach" in out and "standoff 0.05" in out
    assert out.strip().endswith("Goal finished with status: SUCCEEDED")
    (received,) = sense_server
    assert received.kind == Feature.EDGE and received.standoff == 0.05
    assert received.length == 1.0 and received.timeout.sec == 30
    assert received.hypothesis.pose.position.x == 0.5
    assert received.hypothesis.covariance[0] == 1e-4


def test_send_goal_rejected(ros_mt, sense_server):
    proc = ros_mt.run([*SEND, "{standoff: -1.0}"])
    assert proc.returncode == 1
    assert "Goal was rejected." in proc.stdout


@pytest.mark.parametrize(("goal", "fragments"), [
    ("{kind: 1, standoff: [", ("malformed YAML", "line 1")),
    ("[1, 2]", ("must be a YAML mapping",)),
    ("{kind: 1, stand_off: 0.05}", ("no field 'stand_off'", "standoff")),
    ("{standoff: fast}", ("field 'standoff'", "'fast'")),
    ("{hypothesis: {pose: {position: {w: 1}}}}", ("no field 'hypothesis.pose.position.w'",)),
    ("{hypothesis: 3}", ("field 'hypothesis'", "mapping")),
    ("{kind: 300}", ("field 'kind'", "outside [0, 255]")),
    ("{kind: true}", ("field 'kind' is uint8",)),
    ("{hypothesis: {covariance: [1, 2]}}", ("exactly 36 values",)),
    ("{motions: oops}", ("no field 'motions'",)),
    ("{previous: {support_points: [{x: a}]}}", ("previous.support_points[0].x",)),
])
def test_send_goal_bad_goal(ros, goal, fragments):
    assert_one_line_error(ros.run([*SEND, goal]), *fragments)


def test_send_goal_unknown_action_type(ros):
    proc = ros.run([*APRIL, "send-goal", "/a", "april_interfaces/action/Nope", "{}"])
    assert_one_line_error(proc, "no action 'Nope'")
    proc = ros.run([*APRIL, "send-goal", "/a", "april_interfaces/msg/Feature", "{}"])
    assert_one_line_error(proc, "not a action type name")


def test_send_goal_without_server(ros):
    proc = ros.run([*SEND, "{}", "--server-timeout", "0.5"])
    assert_one_line_error(proc, "no action server '/april/sense_feature'")


class _Sending:
    """A send_goal_async future: answered when its spin turn comes (``answer_at``, or
    never), with a handle that counts its cancels."""

    def __init__(self, answer_at, accepted=True):
        self.answer_at, self.accepted, self.callbacks, self.canceled = answer_at, accepted, [], 0
        self._done = False

    def done(self):
        return self._done

    def answer(self):
        self._done = True
        for callback in self.callbacks:
            callback(self)

    def result(self):
        return self

    def add_done_callback(self, callback):
        self.callbacks.append(callback)
        if self._done:
            callback(self)

    def cancel_goal_async(self):
        self.canceled += 1


class _Spin:
    """A Spinner whose turns answer the sendings due then; ``interrupt_at`` sets Ctrl-C."""

    def __init__(self, sendings, interrupt_at=None):
        import threading
        self.sendings, self.turn, self.waits = sendings, 0, []
        self.interrupted, self.interrupt_at = threading.Event(), interrupt_at

    def until(self, done, timeout=None, stop_on_interrupt=True):
        self.waits.append(timeout)
        self.turn += 1
        if self.turn == self.interrupt_at:
            self.interrupted.set()
        for s in self.sendings:
            if s.answer_at is not None and s.answer_at <= self.turn and not s.done():
                s.answer()
        return done()


def _sender(plan):
    """``send()`` handing out the futures of ``plan`` in order, and the list sent."""
    sent = []

    def send():
        sent.append(plan[len(sent)])
        return sent[-1]
    return send, sent


def test_a_goal_answered_at_once_is_sent_once():
    from april_cli.send_goal import first_answer

    plan = [_Sending(1), _Sending(1)]
    send, sent = _sender(plan)
    assert first_answer(send, _Spin(plan), 30.0, wait=2.0) is plan[0]
    assert sent == plan[:1]


def test_a_goal_unanswered_is_sent_again_and_a_late_acceptance_canceled(capsys):
    """The first sending lost (answered only later): sent again after the wait, the
    second taken; the first, accepted at last, is canceled, the second not."""
    from april_cli.send_goal import first_answer

    plan = [_Sending(None), _Sending(2)]
    send, sent = _sender(plan)
    spin = _Spin(plan)
    assert first_answer(send, spin, 30.0, wait=2.0) is plan[1]
    assert sent == plan and spin.waits == [2.0, 2.0]
    assert "sending it again" in capsys.readouterr().out
    plan[0].answer()
    assert plan[0].canceled == 1 and plan[1].canceled == 0
    # Rejected late: nothing to cancel.
    plan = [_Sending(None, accepted=False), _Sending(2)]
    send, _ = _sender(plan)
    first_answer(send, _Spin(plan), 30.0, wait=2.0)
    plan[0].answer()
    assert plan[0].canceled == 0


def test_a_goal_never_answered_ends_at_the_timeout_and_after_a_ctrl_c_is_sent_no_more():
    from april_cli.send_goal import first_answer

    plan = [_Sending(None) for _ in range(3)]
    send, sent = _sender(plan)
    assert first_answer(send, _Spin(plan), 0.0, wait=2.0) is None
    assert sent == plan[:1]                 # no time left for another
    # Ctrl-C during the first wait: no second sending; the answer still waited for.
    plan = [_Sending(2), _Sending(1)]
    send, sent = _sender(plan)
    spin = _Spin(plan, interrupt_at=1)
    assert first_answer(send, spin, 30.0, wait=2.0) is plan[0]
    assert sent == plan[:1] and len(spin.waits) == 2 and spin.waits[1] > 2.0


def test_send_goal_interrupted_cancels(ros_mt):
    """Ctrl-C while a goal runs cancels it, as ros2 action send_goal does."""
    stub = SenseFeatureStub(ros_mt.node("slow_server"), "until_cancel")
    proc = ros_mt.popen([*SEND, "{}"])
    line = ""
    while "Feedback:" not in line:
        line = proc.stdout.readline()
        assert line, proc.stderr.read()
    proc.send_signal(2)  # SIGINT
    out, err = proc.communicate(timeout=20)
    ros_mt.wait_for(stub.canceled.is_set, timeout=10, what="the server to cancel")
    assert "Goal finished with status: CANCELED" in out, out + err
    assert "Traceback" not in err
