"""The cell simulator node over ROS: topics, commands, safety, services, parameters, modes."""

import threading
import time

import numpy as np
import pytest
from geometry_msgs.msg import PoseWithCovarianceStamped, TwistStamped
from node_tools import Inbox, sim_node
from rclpy.parameter import Parameter
from ros_harness import april_command
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, Range
from sim_tools import make_sim
from std_srvs.srv import Trigger

from april_description import names, puma560
from april_description.cell import SENSOR_NAMES
from april_description.parameters import describe
from april_interfaces.msg import (
    DriverState,
    FootprintArray,
    ObjectPoseArray,
    RangeSample,
    RobotStatus,
)
from april_interfaces.srv import SetGripper
from april_ros import messages
from april_ros.qos import LATCHED
from april_sim.pacing import Decision
from april_sim.settings import PARAMETERS, SimConfig
from april_sim.sim_node import SYNC_WATCH_PERIOD, CellSimNode


def twist(frame="tool", linear=(0.0, 0.0, 0.0), angular=(0.0, 0.0, 0.0), stamp=None):
    msg = TwistStamped()
    msg.header.frame_id = frame
    if stamp is not None:
        msg.header.stamp = stamp
    msg.twist.linear.x, msg.twist.linear.y, msg.twist.linear.z = linear
    msg.twist.angular.x, msg.twist.angular.y, msg.twist.angular.z = angular
    return msg


def test_every_topic_is_published_as_documented(ros):
    probe = ros.node("probe")
    ranges = {n: Inbox(probe, Range, names.range_topic(n)) for n in SENSOR_NAMES}
    joints = Inbox(probe, JointState, names.JOINT_STATES)
    clock = Inbox(probe, Clock, names.CLOCK)
    pose = Inbox(probe, PoseWithCovarianceStamped, names.TOOL_POSE)
    status = Inbox(probe, RobotStatus, names.ROBOT_STATUS)
    prints = Inbox(probe, FootprintArray, names.FOOTPRINTS)
    objects = Inbox(probe, ObjectPoseArray, names.TRUE_OBJECTS, LATCHED)
    samples = Inbox(probe, RangeSample, names.RANGES)
    states = Inbox(probe, DriverState, names.DRIVER_STATE)
    node = sim_node(ros)
    ros.wait_for(lambda: all(len(i) > 5 for i in (*ranges.values(), samples, states))
                 and len(prints) > 0 and len(objects) > 0, 20.0, "every topic")
    # The same cell and seed stepped directly, with no command, reads the same at each step:
    # every Range carries the simulator's reading of the step its stamp names.
    checked = [m for inbox in (*ranges.values(), pose, samples, states)
               for m in inbox.messages[:5]]
    last = max(messages.nanoseconds(m.header.stamp) for m in checked)
    direct = make_sim(seed=0)
    try:
        readings = {}
        while direct.stamp < last:
            step = direct.step()
            readings[step.stamp] = (step, direct.reported_pose(step))
    finally:
        direct.close()
    for name, inbox in ranges.items():
        model = node.cell.sensor(name).model
        for msg in inbox.messages[:5]:
            assert msg.header.frame_id == names.sensor_frame(name)
            assert msg.radiation_type == Range.INFRARED
            assert msg.min_range == pytest.approx(model.min_range)
            assert msg.max_range == pytest.approx(model.max_range)
            assert msg.field_of_view == pytest.approx(model.field_of_view)
            reading = readings[messages.nanoseconds(msg.header.stamp)][0].ranges[name]
            np.testing.assert_array_equal([msg.range, msg.variance],
                                          np.float32([reading.range, reading.variance]))
    assert np.isfinite(ranges["lf"].last.range)   # the box top, 14 cm below the tool
    # The one-message topics say the same of their step, to the bit.
    for msg in [*samples.messages[:5], *(m.ranges for m in states.messages[:5])]:
        step = readings[messages.nanoseconds(msg.header.stamp)][0]
        assert list(msg.sensors) == list(SENSOR_NAMES)
        np.testing.assert_array_equal(msg.range, np.float32([step.ranges[n].range
                                                             for n in SENSOR_NAMES]))
        np.testing.assert_array_equal(msg.variance, np.float32([step.ranges[n].variance
                                                                for n in SENSOR_NAMES]))
    for msg in states.messages[:5]:
        step, (position, quaternion, ros_cov) = readings[messages.nanoseconds(
            msg.header.stamp)]
        assert msg.ranges.header.stamp == msg.header.stamp
        p, q = msg.tool_pose.position, msg.tool_pose.orientation
        np.testing.assert_array_equal([p.x, p.y, p.z, q.x, q.y, q.z, q.w],
                                      np.concatenate([position, quaternion]))
        np.testing.assert_array_equal(np.reshape(msg.tool_pose_covariance, (6, 6)), ros_cov)
        np.testing.assert_array_equal(msg.joint_position, step.q)
        assert msg.gripper_opening == step.opening == node.cell.gripper.opening
        assert (msg.robot_state, msg.robot_detail) == (step.state, step.detail)
    for msg in pose.messages[:5]:
        _, (position, quaternion, ros_cov) = readings[messages.nanoseconds(msg.header.stamp)]
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        np.testing.assert_array_equal([p.x, p.y, p.z, q.x, q.y, q.z, q.w],
                                      np.concatenate([position, quaternion]))
        np.testing.assert_array_equal(np.reshape(msg.pose.covariance, (6, 6)), ros_cov)
    # Every joint of the URDF: the arm's, then each finger's at half the opening.
    assert joints.last.name == [*puma560.JOINT_NAMES, *names.FINGER_JOINTS]
    np.testing.assert_allclose(joints.messages[0].position[:6], node.scene.initial_joints,
                               atol=1e-9)
    assert list(joints.messages[0].position[6:]) == [node.cell.gripper.opening / 2] * 2
    stamps = [m.clock.sec + m.clock.nanosec * 1e-9 for m in clock.messages[:20]]
    np.testing.assert_allclose(np.diff(stamps), 0.01, atol=1e-9)   # one period per step
    cov = np.reshape(pose.last.pose.covariance, (6, 6))
    assert pose.last.header.frame_id == names.WORLD_FRAME
    # A = diag(R, R) keeps the trace of the tool-frame covariance.
    assert np.trace(cov) == pytest.approx(np.sum(node.cell.positioning_std**2))
    assert status.last.state == RobotStatus.IDLE and status.last.contacts == 0
    assert len(prints.last.footprints) == 3
    assert [o.name for o in objects.last.objects] == ["box_1", "wedge_1", "l_block_1"]


def test_the_standard_topics_flow_only_while_somebody_listens(ros):
    """Lockstep, nobody on /april/range/rf: the simulator neither fills nor publishes it,
    while /april/ranges flows; once subscribed, each reading equals rf's in the sample of
    its stamp."""
    node = sim_node(ros, time_mode="lockstep")
    probe = ros.node("probe")
    samples = Inbox(probe, RangeSample, names.RANGES)
    ros.wait_for(lambda: len(samples) > 20, 20.0, "range samples")
    assert node._step_publishers.ranges["rf"].get_subscription_count() == 0
    out = node._step_publishers.messages      # nobody listens to the standard topics:
    for msg in (out.ranges["rf"], out.pose, out.joints, out.status):        # never filled
        assert messages.nanoseconds(msg.header.stamp) == 0
    assert node.true_pose_pub.get_subscription_count() == 0
    rf = Inbox(probe, Range, names.range_topic("rf"))
    ros.wait_for(lambda: len(rf) > 5, 20.0, "rf, once subscribed")
    wanted = {messages.nanoseconds(m.header.stamp) for m in rf.messages[:5]}
    ros.wait_for(lambda: wanted <= {messages.nanoseconds(m.header.stamp)
                                    for m in samples.messages}, 10.0, "their samples")
    by_stamp = {messages.nanoseconds(m.header.stamp): m for m in samples.messages}
    for msg in rf.messages[:5]:
        sample = by_stamp[messages.nanoseconds(msg.header.stamp)]
        assert msg.range == sample.range[list(sample.sensors).index("rf")]


def test_nominal_twist_moves_the_robot_and_a_stale_one_halts_it(ros):
    node = sim_node(ros)
    commander = ros.node("commander")
    publisher = commander.create_publisher(TwistStamped, names.NOMINAL_TWIST, 10)
    status = Inbox(commander, RobotStatus, names.ROBOT_STATUS)
    sending = threading.Event()
    sending.set()

    def on_status(_msg):   # a sequencer on sim time: one command per control period
        if sending.is_set():
            publisher.publish(twist(linear=(0.0, 0.0, 0.02)))

    commander.create_subscription(RobotStatus, names.ROBOT_STATUS, on_status, 10)
    start = node.sim.tool_pose()
    ros.wait_for(lambda: len(status) > 0 and status.last.state == RobotStatus.MOVING, 10.0,
                 "the robot to move")
    ros.wait_for(lambda: status.last.step > 120, 10.0, "a second of motion")
    sending.clear()
    ros.wait_for(lambda: status.last.state == RobotStatus.IDLE
                 and "older than 0.1 s" in status.last.detail, 10.0, "the halt")
    moved = start[:3, :3].T @ (node.sim.tool_pose()[:3, 3] - start[:3, 3])
    assert moved[2] > 0.015 and abs(moved[0]) < 1e-3 and abs(moved[1]) < 1e-3


@pytest.mark.parametrize(("msg", "expected"), [
    (twist(frame="world", linear=(0.0, 0.0, 0.01)), "frame 'world': only 'tool'"),
    (twist(linear=(0.0, float("nan"), 0.0)), "not finite"),
])
def test_a_bad_twist_stops_the_robot_and_is_reported(ros, msg, expected):
    sim_node(ros)
    commander = ros.node("commander")
    publisher = commander.create_publisher(TwistStamped, names.NOMINAL_TWIST, 10)
    bad = Inbox(commander, RobotStatus, names.ROBOT_STATUS)
    ros.wait_for(lambda: len(bad) > 0 and commander.count_subscribers(names.NOMINAL_TWIST),
                 10.0, "the simulator")
    publisher.publish(msg)
    ros.wait_for(lambda: any(m.state == RobotStatus.BAD_COMMAND for m in bad.messages),
                 10.0, "the refusal")
    refused = next(m for m in bad.messages if m.state == RobotStatus.BAD_COMMAND)
    assert expected in refused.detail and "robot stopped" in refused.detail
    assert refused.applied.linear.z == 0.0


def test_reset_service_brings_the_robot_back(ros):
    node = sim_node(ros)
    node.sim.q = node.sim.q + 0.05
    client = ros.node("client").create_client(Trigger, names.SIM_RESET)
    assert client.wait_for_service(timeout_sec=10.0)
    response = ros.result(client.call_async(Trigger.Request()), 10.0, "the reset")
    assert response.success and "start" in response.message
    np.testing.assert_array_equal(node.sim.q, node.scene.initial_joints)


def test_set_gripper_moves_the_fingers_at_their_speed_and_refuses_bad_openings(ros):
    """The fingers go to the opening asked for at the cell's speed, /joint_states and the
    driver state saying where they are; an opening out of the travel or not a number is
    refused naming the field, nothing moved."""
    node = sim_node(ros)
    probe = ros.node("client")
    client = probe.create_client(SetGripper, names.SET_GRIPPER)
    states = Inbox(probe, DriverState, names.DRIVER_STATE)
    joints = Inbox(probe, JointState, names.JOINT_STATES)
    assert client.wait_for_service(timeout_sec=10.0)
    for bad, words in ((0.09, "opening 0.09 m is outside the gripper's travel [0, 0.08] m"),
                       (float("nan"), "opening is not finite")):
        response = ros.result(client.call_async(SetGripper.Request(opening=bad)), 10.0,
                              "the refusal")
        assert not response.success and words in response.message
        assert "gripper not moved" in response.message
    assert node.sim.opening_target == node.cell.gripper.opening
    response = ros.result(client.call_async(SetGripper.Request(opening=0.02)), 10.0,
                          "the answer")
    assert response.success and "0.0600 -> 0.0200 m, 0.80 s at 0.05 m/s" in response.message
    ros.wait_for(lambda: len(states) and states.last.gripper_opening == 0.02, 20.0,
                 "the fingers at 0.02 m")
    openings = [m.gripper_opening for m in states.messages]
    steps = np.diff(openings)
    assert np.all(steps <= 1e-12) and np.min(steps) == pytest.approx(-0.05 * 0.01)
    ros.wait_for(lambda: len(joints) and joints.last.position[6] == 0.01, 10.0, "the joints")
    assert list(joints.last.position[6:]) == [0.01, 0.01]


def test_parameters_are_described_and_bad_ones_refused(ros):
    node = sim_node(ros, control_period=0.005)
    described = node.describe_parameter("control_period")
    assert described.read_only and "Control period, s" in described.description
    assert described.floating_point_range[0].from_value == pytest.approx(1e-4)
    assert node.sim.config.period == 0.005
    assert "lockstep" in node.describe_parameter("time_mode").additional_constraints
    with pytest.raises(ValueError, match="parameter time_mode: 'fast' is not one of "
                                         "lockstep, synchronous, realtime"):
        CellSimNode(context=ros.context,
                    parameter_overrides=[Parameter("time_mode", value="fast")])


@pytest.mark.parametrize(("argument", "message"), [
    ("scene_file:={bad}", "cell_sim: error: {bad}: table.size: missing"),
    ("control_period:=5.0", "cell_sim: error: parameter control_period: "
                            "Invalid parameter value (5.0)"),
    ("control_period:=1", "cell_sim: error: parameter control_period: Trying to set "
                          "parameter 'control_period' to '1' of type 'INTEGER'"),
])
def test_bad_files_and_parameters_end_the_process_with_a_message(ros, tmp_path, argument,
                                                                 message):
    bad = tmp_path / "scene.yaml"
    bad.write_text("table: {centre: [0.6, 0]}\n")
    out = ros.run([*april_command(), "run", "april_sim", "cell_sim", "--ros-args", "-p",
                   argument.format(bad=bad)])
    assert out.returncode == 1
    assert message.format(bad=bad) in out.stderr
    assert "Traceback" not in out.stderr


def law(distance: float) -> float:
    """A stand-in compliance law: approach to 8 cm along the tool z."""
    return 0.0 if not np.isfinite(distance) else 0.5 * (distance - 0.08)


def test_synchronous_mode_gives_the_direct_run_whatever_the_delays(ros):
    """Each step waits for the correction computed from the ranges before it, so a busy
    controller (random 0-4 ms delays) changes nothing: the ranges equal a direct run's."""
    steps = 120
    node = sim_node(ros, time_mode="synchronous", seed=5)
    controller = ros.node("controller")
    publisher = controller.create_publisher(TwistStamped, names.TWIST_CORRECTION, 10)
    seen = []
    jitter = np.random.default_rng(0)

    def on_range(msg):
        seen.append(msg.range)
        time.sleep(jitter.uniform(0.0, 0.004))
        publisher.publish(twist(linear=(0.0, 0.0, law(msg.range)), stamp=msg.header.stamp))

    controller.create_subscription(Range, names.range_topic("lf"), on_range, 10)
    ros.wait_for(lambda: len(seen) >= steps, 30.0, f"{steps} synchronous steps")
    assert node.pacer.misses == 0

    direct = make_sim(seed=5)
    try:
        expected = []
        for _ in range(steps):
            reading = float(np.float32(direct.step().ranges["lf"].range))  # Range: float32
            expected.append(reading)
            direct.command("correction", [0.0, 0.0, law(reading), 0.0, 0.0, 0.0])
    finally:
        direct.close()
    np.testing.assert_array_equal(seen[:steps], expected)
    assert abs(expected[-1] - 0.08) < abs(expected[0] - 0.08)   # the law did act


def test_realtime_mode_paces_the_steps_by_the_wall_clock(ros):
    """Loose bounds on purpose (shared machines): lockstep runs several times faster."""
    node = sim_node(ros, time_mode="realtime")
    start = time.monotonic()
    time.sleep(1.0)
    simulated, wall = node.sim.time, time.monotonic() - start
    assert 0.3 * wall < simulated < 1.5 * wall


def test_the_node_declares_and_lists_its_parameter_table(ros):
    """Every parameter of april_sim.settings.PARAMETERS is declared read-only with its
    default and description (what ``ros2 param describe`` shows), nothing else is, and the
    class docstring lists the table as rendered from it (docs/sim.md too:
    tests/test_sim_core.py)."""
    node = sim_node(ros)
    declared = set(node._parameters) - {"use_sim_time", "start_type_description_service"}
    assert declared == set(PARAMETERS)
    for name, p in PARAMETERS.items():
        described = node.describe_parameter(name)
        assert described.read_only and described.description == p.description, name
        expected = "lockstep" if name == "time_mode" else p.default   # the test's mode
        assert node.get_parameter(name).value == (
            list(expected) if isinstance(expected, tuple) else expected), name
    assert node.describe_parameter("max_joint_velocity").additional_constraints == (
        "6 values > 0")
    assert describe(PARAMETERS, indent="        ") in CellSimNode.__doc__
    assert node.sim.config == SimConfig()


def test_synchronous_mode_waits_for_a_nominal_twist_that_keeps_step(ros):
    """Once a nominal twist comes stamped with a step's time, the next steps wait for
    theirs like for the correction, even when they come late (20 ms of wall time); an
    unstamped one ends that, and the node steps on."""
    node = sim_node(ros, time_mode="synchronous", sync_timeout=5.0)
    peer = ros.node("peer")
    correction = peer.create_publisher(TwistStamped, names.TWIST_CORRECTION, 10)
    nominal = peer.create_publisher(TwistStamped, names.NOMINAL_TWIST, 10)
    due, lags = [], []

    def on_range(msg):
        correction.publish(twist(stamp=msg.header.stamp))
        if not lags:                        # the first at once: from then on, in step
            lags.append(0.0)
            nominal.publish(twist(stamp=msg.header.stamp))
        else:
            due.append(msg.header.stamp)

    def answer_late():                      # 20 ms of wall time after each step
        if due and len(lags) < 20:
            stamp = due.pop(0)
            lags.append(node.sim.time - (stamp.sec + stamp.nanosec * 1e-9))
            nominal.publish(twist(stamp=stamp))
        elif len(lags) == 20:
            lags.append(None)
            nominal.publish(twist())        # unstamped: no longer in step

    peer.create_subscription(Range, names.range_topic("rf"), on_range, 10)
    peer.create_timer(0.02, answer_late)
    ros.wait_for(lambda: node.sim.step_count > 200, 30.0, "200 steps")
    assert lags[1:20] == pytest.approx([0.0] * 19, abs=1e-9)   # the node waited each time
    assert node.pacer.misses == 0 and node.last_nominal_stamp == 0.0


def test_synchronous_mode_steps_when_the_awaited_correction_arrives_not_on_a_poll(ros):
    """With a controller present the step timer stops after each step (no polling); the
    step waits (sync_timeout 5 s) until the correction stamped with its time arrives, and
    that arrival makes the next step. A correction stamped earlier does not."""
    node = sim_node(ros, time_mode="synchronous", sync_timeout=5.0)
    peer = ros.node("peer")
    correction = peer.create_publisher(TwistStamped, names.TWIST_CORRECTION, 10)
    ranges = Inbox(peer, Range, names.range_topic("rf"))
    ros.wait_for(lambda: len(ranges) >= 1, 10.0, "the first step's ranges")
    time.sleep(0.3)
    assert node.sim.step_count == 1 and node.step_timer.is_canceled()
    correction.publish(twist(stamp=messages.time_from_nanoseconds(0)))   # before: no step
    time.sleep(0.3)
    assert node.sim.step_count == 1
    correction.publish(twist(stamp=ranges.last.header.stamp))
    ros.wait_for(lambda: node.sim.step_count == 2, 2.0, "the step its correction makes")
    time.sleep(0.3)
    assert node.sim.step_count == 2 and node.pacer.misses == 0


def test_synchronous_mode_runs_free_once_its_controller_is_gone(ros):
    """Without a correction publisher synchronous mode steps on as lockstep does, by the
    step timer: hundreds of steps in a second, where the 10 ms watch alone would make
    about 100 (a bound with a factor 3 of slack for a loaded machine)."""
    node = sim_node(ros, time_mode="synchronous", start_timeout=0.0)
    ros.wait_for(lambda: node.sim.step_count > 0, 10.0, "the first step")
    start = node.sim.step_count
    time.sleep(1.0)
    assert node.sim.step_count - start > 3 / SYNC_WATCH_PERIOD


def test_synchronous_mode_starts_without_a_controller_after_start_timeout(ros):
    waiting = sim_node(ros, time_mode="synchronous", start_timeout=600.0)
    time.sleep(1.0)
    assert waiting.sim.step_count == 0                   # still waiting for a controller
    ros.executor.remove_node(waiting)
    started = sim_node(ros, time_mode="synchronous", start_timeout=0.3)
    ros.wait_for(lambda: started.sim.step_count > 10, 10.0, "steps without a controller")
    ros.executor.remove_node(started)
    default = ros.add(CellSimNode(context=ros.context))   # the default mode
    assert default.get_parameter("time_mode").value == "synchronous"


def test_pacing_logs_at_two_severities_without_stopping_the_node(ros):
    """The pacer logs a throttled info (waiting for a controller) and later a throttled
    warning (a step's correction late). rclpy keys a throttled call by its file and line
    and raises ValueError when one line logs at two severities: that exception, raised in
    the step timer, used to end the executor's spin (seen as a hung cell). Both decisions
    now log and the step still runs."""
    node = CellSimNode(context=ros.context,       # not spun: the test calls its timer
                       parameter_overrides=[Parameter("time_mode", value="synchronous")])
    decisions = iter([Decision(False, ("info", "waiting"), throttled=True),
                      Decision(True, ("warning", "late"), throttled=True),
                      Decision(False)])    # after the step: wait for its commands

    class Scripted:
        def ready(self, *_args):
            return next(decisions)

    try:
        node.pacer = Scripted()
        steps = node.sim.step_count
        node._advance()
        node._advance()
        assert node.sim.step_count == steps + 1
        assert node.step_timer.is_canceled()   # waiting: the commands' arrival steps
    finally:
        node.destroy_node()
