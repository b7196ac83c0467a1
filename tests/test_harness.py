"""The node-test harness itself: isolation, messaging, actions, bounded waits."""

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from node_tools import SenseFeatureStub
from rclpy.action import ActionClient

from april_cli import rosenv
from april_interfaces.action import SenseFeature
from april_interfaces.msg import Feature

REPO = Path(__file__).resolve().parents[1]


def test_discovery_stays_on_localhost_in_the_suite_and_its_subprocesses(ros):
    assert rosenv.load()["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    probe = "import os; print(os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'], " \
            "os.environ['ROS_DOMAIN_ID'])"
    out = ros.run([sys.executable, "-c", probe]).stdout.split()
    assert out == ["LOCALHOST", str(ros.domain_id)]


def test_each_test_has_its_own_domain(ros):
    assert ros.context.get_domain_id() == ros.domain_id
    assert 1 <= ros.domain_id <= 100


def test_enforced_setting_overrides_a_wider_range(tmp_path):
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "RMW_IMPLEMENTATION": "rmw_mine"}
    rosenv.apply(env)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["RMW_IMPLEMENTATION"] == "rmw_mine"  # a default only
    bad = tmp_path / "bad.env"
    bad.write_text("JUST A LINE\n")
    try:
        rosenv.load(bad)
    except ValueError as err:
        assert "bad.env:1" in str(err)
    else:
        raise AssertionError("a malformed env file was accepted")


def test_publisher_and_subscriber_exchange_a_project_message(ros):
    received = []
    talker = ros.node("talker")
    listener = ros.node("listener")
    pub = talker.create_publisher(Feature, "/april/features", 10)
    listener.create_subscription(Feature, "/april/features", received.append, 10)
    ros.wait_for(lambda: pub.get_subscription_count() == 1, what="discovery")
    msg = Feature(kind=Feature.EDGE, id=7)
    msg.spmodel_covariance[0] = 1e-6
    ros.wait_for(lambda: pub.publish(msg) or received, what="a Feature")
    assert received[0].kind == Feature.EDGE and received[0].id == 7
    assert received[0].spmodel_covariance[0] == 1e-6


def test_action_round_trip_with_feedback(ros_mt):
    server_node = ros_mt.node("server")
    client_node = ros_mt.node("client")
    SenseFeatureStub(server_node, "echo")
    client = ActionClient(client_node, SenseFeature, "/april/sense_feature")
    ros_mt.wait_for(client.server_is_ready, what="the action server")
    feedback = []
    goal = SenseFeature.Goal(kind=Feature.PLANE, standoff=0.05)
    handle = ros_mt.result(
        client.send_goal_async(goal, feedback_callback=feedback.append), what="acceptance")
    assert handle.accepted
    response = ros_mt.result(handle.get_result_async(), what="the result")
    assert response.result.message == "standoff 0.05"
    assert response.result.feature.kind == Feature.PLANE
    ros_mt.wait_for(lambda: feedback, what="feedback")
    assert feedback[0].feedback.phase == "approach"


INNER_TESTS = """
    import threading
    import time

    import pytest
    from std_msgs.msg import Empty

    def test_hanging_callback_fails_by_bounded_wait(ros_mt):
        node = ros_mt.node("hangs")
        release = threading.Event()
        done = []

        def hang(msg):
            release.wait()  # never set: the callback hangs
            done.append(msg)

        node.create_subscription(Empty, "/hang", hang, 10)
        pub = node.create_publisher(Empty, "/hang", 10)
        ros_mt.wait_for(lambda: pub.get_subscription_count() == 1, what="discovery")
        pub.publish(Empty())
        ros_mt.wait_for(lambda: done, timeout=1.0, what="the hanging callback")

    @pytest.mark.timeout(2)
    def test_hanging_test_body_is_stopped_by_pytest_timeout(ros):
        threading.Event().wait()
"""


def test_a_hang_fails_by_timeout_instead_of_hanging_the_suite(pytester):
    """A callback that hangs fails its test by the bounded wait (and teardown, which waits
    for it, gives up); a test body that hangs is stopped by pytest-timeout (the thread
    method ends the whole process with os._exit, so each runs in a session of its own:
    the two at once)."""
    pytester.makepyfile(test_inner=textwrap.dedent(INNER_TESTS))
    env = dict(os.environ, APRIL_TEARDOWN_TIMEOUT="0.5",
               PYTHONPATH=os.pathsep.join([str(REPO / "tests"),
                                           os.environ.get("PYTHONPATH", "")]))
    sessions = [subprocess.Popen(
        [sys.executable, "-m", "pytest", "-p", "ros_harness", "-p", "no:cacheprovider",
         "-o", "timeout_method=thread", "-k", selected, "test_inner.py"],
        cwd=pytester.path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True) for selected in ("bounded_wait", "pytest_timeout")]
    (waited, waited_out), (stopped, stopped_out) = [
        (p, p.communicate(timeout=60)[0]) for p in sessions]
    assert waited.returncode == 1, waited_out
    assert "1 failed" in waited_out
    assert "timed out after 1 s waiting for the hanging callback" in waited_out
    assert stopped.returncode != 0 and "Timeout" in stopped_out, stopped_out


def test_a_callback_that_raises_fails_the_wait_at_once_naming_the_error(ros):
    """An exception in a callback ends the executor's spin; a test waiting on anything
    then fails at once with that exception, not by its timeout, and teardown reports it."""
    node = ros.node("raiser")

    def boom():
        raise RuntimeError("boom in a timer")

    node.create_timer(0.01, boom)
    started = time.monotonic()
    with pytest.raises(pytest.fail.Exception, match=r"RuntimeError\('boom in a timer'\) and "
                                                    "ended the spin while waiting for never"):
        ros.wait_for(lambda: False, 30.0, "never")
    assert time.monotonic() - started < 5.0
    ros.spin_error = None                 # seen: teardown need not report it again
