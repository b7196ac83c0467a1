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
    """A send_goal_async future: answered (accepted or not) at the fake time
    ``answer_at`` (s; None: never), with a handle that counts its cancels."""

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
    """A Spinner on a fake clock: ``until`` moves the time on, answering the sendings
    due, until ``done()`` or its timeout; ``interrupt_at`` (s) is a Ctrl-C. As the real
    one, it returns at once on a Ctrl-C when told to stop on one."""

    def __init__(self, sendings, interrupt_at=None):
        import threading
        self.sendings, self.now, self.waits = sendings, 0.0, []
        self.interrupted, self.interrupt_at = threading.Event(), interrupt_at

    def clock(self):
        return self.now

    def until(self, done, timeout=None, stop_on_interrupt=True):
        self.waits.append(timeout)
        end = self.now + (1e9 if timeout is None else timeout)
        while not done():
            if stop_on_interrupt and self.interrupted.is_set():
                return False
            if self.now >= end:
                return False
            self.now = round(self.now + 0.1, 6)
            if self.interrupt_at is not None and self.now >= self.interrupt_at:
                self.interrupted.set()
            for s in self.sendings:
                if s.answer_at is not None and s.answer_at <= self.now and not s.done():
                    s.answer()
        return True


def _answer(plan, timeout=30.0, interrupt_at=None):
    """first_answer over the sendings ``plan`` (each handed out at its turn): the answer,
    the sendings made, the spin."""
    from april_cli.send_goal import first_answer

    sent = []

    def send():
        sent.append(plan[len(sent)])
        return sent[-1]
    spin = _Spin(plan, interrupt_at)
    return first_answer(send, spin, timeout, wait=2.0, clock=spin.clock), sent, spin


def test_a_goal_answered_at_once_is_sent_once():
    plan = [_Sending(0.5), _Sending(0.5)]
    answer, sent, spin = _answer(plan)
    assert answer is plan[0] and sent == plan[:1]
    assert spin.now == pytest.approx(0.5)           # nothing waited for after it
    # Refused at once: the refusal is the answer, no other sending.
    plan = [_Sending(0.5, accepted=False), _Sending(0.5)]
    answer, sent, _ = _answer(plan)
    assert answer is plan[0] and sent == plan[:1]


def test_a_goal_unanswered_is_sent_again_every_wait_until_its_timeout(capsys):
    """Never answered, timeout 5 s, a sending every 2 s: three sendings, waited 2, 2 and
    the 1 left; then the sendings settled for at most SETTLE_WAIT."""
    from april_cli.send_goal import SETTLE_WAIT

    plan = [_Sending(None) for _ in range(5)]
    answer, sent, spin = _answer(plan, timeout=5.0)
    assert answer is None and sent == plan[:3]
    assert spin.waits[:3] == pytest.approx([2.0, 2.0, 1.0]) and spin.waits[3] == SETTLE_WAIT
    assert capsys.readouterr().out.count("sending it again") == 2


def test_a_lost_sending_accepted_late_is_canceled_and_the_answered_one_kept():
    """The first sending lost (accepted only at 3 s): sent again at 2 s, answered at
    2.5 s, and taken; the first, accepted during the settling, is canceled, the second
    not. A late refusal cancels nothing."""
    plan = [_Sending(3.0), _Sending(2.5)]
    answer, sent, spin = _answer(plan)
    assert answer is plan[1] and sent == plan
    assert plan[0].canceled == 1 and plan[1].canceled == 0
    plan = [_Sending(3.0, accepted=False), _Sending(2.5)]
    answer, _, _ = _answer(plan)
    assert answer is plan[1] and plan[0].canceled == 0


def test_a_refusal_while_an_earlier_sending_is_unanswered_waits_for_that_one():
    """The server busy with the first sending, its acceptance slow (at 5 s): the second
    is refused at 2.5 s; none more is sent (at 4 s), and the first, accepted, is the
    answer."""
    plan = [_Sending(5.0), _Sending(2.5, accepted=False), _Sending(0.1)]
    answer, sent, _ = _answer(plan)
    assert answer is plan[0] and sent == plan[:2] and plan[0].canceled == 0


def test_after_a_ctrl_c_none_more_is_sent_and_the_answer_still_waited_for():
    """Ctrl-C at 1 s, the first sending answered at 3 s: no second sending, the answer
    taken (so that the caller can cancel the accepted goal)."""
    plan = [_Sending(3.0), _Sending(0.1)]
    answer, sent, spin = _answer(plan, interrupt_at=1.0)
    assert answer is plan[0] and sent == plan[:1] and spin.now == pytest.approx(3.0)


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
