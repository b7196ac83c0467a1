"""The compliance controller over ROS: SetCompliance, samples, bad data, the closed loop."""


import numpy as np
import pytest
from geometry_msgs.msg import TwistStamped
from node_tools import Inbox, controller, set_compliance, sim_node
from ros_harness import april_command
from std_msgs.msg import Header

from april_control import compliance as law
from april_control.controller_node import ComplianceControllerNode
from april_description import names
from april_description.config_file import share_file
from april_description.parameters import describe
from april_interfaces.msg import ComplianceStatus, RangeSample, RobotStatus
from april_ros import messages
from april_sim import scene as scene_module


class Ranges:
    """Publishes the readings of one sample as the driver does: one RangeSample."""

    def __init__(self, node):
        self.pub = node.create_publisher(RangeSample, names.RANGES, 10)

    def send(self, stamp_ns, variances=None, **readings):
        """Publish ``sensor=distance`` readings stamped ``stamp_ns`` (variances: one per
        reading, 1e-6 m^2 each by default)."""
        stamp = messages.time_from_nanoseconds(stamp_ns)
        self.pub.publish(RangeSample(
            header=Header(stamp=stamp), sensors=list(readings),
            range=[float(d) for d in readings.values()],
            variance=[1e-6] * len(readings) if variances is None else variances))


def wired(ros, configure=False, **compliance):
    """A probe node publishing ranges and listening to corrections and statuses; with
    ``configure``, the controller configured (``set_compliance``) and subscribed."""
    probe = ros.node("probe")
    corrections = Inbox(probe, TwistStamped, names.TWIST_CORRECTION)
    status = Inbox(probe, ComplianceStatus, names.COMPLIANCE_STATUS)
    ranges = Ranges(probe)
    if configure:
        assert set_compliance(ros, probe, **compliance).success
        ros.wait_for(lambda: ranges.pub.get_subscription_count() > 0, 10.0,
                     "the controller's subscription")
    return probe, ranges, corrections, status


def test_set_compliance_refuses_bad_requests_and_keeps_the_configuration(ros):
    node = controller(ros)
    client_node = ros.node("client")
    ok = set_compliance(ros, client_node)
    assert ok.success and "compliance on rf, lf" in ok.message
    for kwargs, expected in (
        ({"sensors": ("rf", "zz")}, "unknown sensor 'zz'"),
        ({"gain": [1.0] * 7}, "gain_matrix: 7 values"),
        ({"gain": [float("nan")] * 12}, "gain_matrix[0] (row vx, column rf) is nan"),
        ({"setpoints": (0.05,)}, "setpoints: 1 values for 2 sensor"),
    ):
        refused = set_compliance(ros, client_node, **kwargs)
        assert not refused.success
        assert refused.message.startswith("refused, configuration unchanged: ")
        assert expected in refused.message
    assert node.config.sensors == ("rf", "lf")
    np.testing.assert_allclose(node.config.gain, law.frontal_gain(-5.0, -20.0))
    off = set_compliance(ros, client_node, enable=False)
    assert off.success and node.config is law.DISABLED_CONFIG


def test_each_sample_gets_the_laws_correction_with_its_stamp(ros):
    node = controller(ros)
    gain = law.frontal_gain(-5.0, -20.0)               # within the saturation limits
    probe, ranges, corrections, status = wired(ros, configure=True, gain=gain.ravel())
    stamp = node.get_clock().now().nanoseconds           # fresh: not stale
    ranges.send(stamp, rf=0.06, lf=0.04)
    ros.wait_for(lambda: len(corrections) == 1, 10.0, "the correction")
    msg = corrections.last
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == divmod(stamp, 1_000_000_000)
    assert msg.header.frame_id == names.TOOL_FRAME
    expected = gain @ np.array([0.05 - 0.06, 0.05 - 0.04])
    np.testing.assert_allclose([msg.twist.linear.z, msg.twist.angular.x], expected[[2, 3]],
                               atol=1e-6)   # Range carries float32
    ros.wait_for(lambda: len(status) == 1, 10.0, "the status")
    assert status.last.state == ComplianceStatus.ACTIVE
    np.testing.assert_allclose(status.last.errors, [-0.01, 0.01], atol=1e-7)


def test_invalid_and_missing_readings_give_zero_and_a_status(ros):
    node = controller(ros, max_sample_age=5.0)
    probe, ranges, corrections, status = wired(ros, configure=True)
    now = node.get_clock().now().nanoseconds
    ranges.send(now + 1, rf=0.06, lf=float("inf"))       # no return on lf
    ranges.send(now + 2, rf=0.06)                         # lf never comes for this stamp
    ranges.send(now + 3, rf=float("nan"), lf=0.05)
    ranges.send(now + 4, rf=0.06, lf=0.05)
    ranges.send(now + 4, rf=0.07, lf=0.05)                # a repeat: late, no correction
    ranges.send(now + 5, variances=[1e-6], rf=0.06, lf=0.05)     # malformed
    ranges.send(now + 6, rf=0.06, lf=0.05)
    ros.wait_for(lambda: len(status) == 6, 10.0, "six statuses")
    states = [m.state for m in status.messages]
    assert states == [ComplianceStatus.INVALID_READING, ComplianceStatus.MISSING_READING,
                      ComplianceStatus.INVALID_READING, ComplianceStatus.ACTIVE,
                      ComplianceStatus.MISSING_READING, ComplianceStatus.ACTIVE]
    assert "lf read +inf (no return)" in status.messages[0].detail
    assert "no reading of lf" in status.messages[1].detail
    assert ("no reading of rf, lf for this sample (RangeSample: 2 sensors, 2 ranges and 1 "
            "variances)") in status.messages[4].detail
    assert status.last.zeroed == 4 and node.order.late == 1
    ros.wait_for(lambda: len(corrections) == 6, 10.0, "six corrections")
    for msg in corrections.messages[:3] + corrections.messages[4:5]:
        assert msg.twist.linear.z == 0.0 and msg.twist.angular.x == 0.0
    assert corrections.messages[3].twist.linear.z != 0.0
    assert corrections.last.twist.linear.z != 0.0
    assert "(" not in status.last.detail        # the malformed one's cause is not kept


def test_a_stale_sample_gives_zero(ros):
    node = controller(ros, max_sample_age=0.05)
    probe, ranges, corrections, status = wired(ros, configure=True)
    old = node.get_clock().now().nanoseconds - 1_000_000_000   # a second old
    ranges.send(old, rf=0.06, lf=0.06)
    ros.wait_for(lambda: any(m.state == ComplianceStatus.STALE and m.header.stamp.sec ==
                             old // 1_000_000_000 for m in status.messages), 10.0, "STALE")
    assert corrections.last.twist.linear.z == 0.0


def test_the_closed_loop_holds_the_setpoint_over_a_plane(ros):
    """Simulator (synchronous, the tool 5 cm over a light table) and controller: asked for
    6 cm, the frontal sensors settle there, the gripper parallel to the plane, no contact."""
    sim = sim_node(ros, time_mode="synchronous", seed=2,
                   scene_file=str(_scene("plane_far")))
    node = controller(ros, use_sim_time=True)
    probe = ros.node("probe")
    robot = Inbox(probe, RobotStatus, names.ROBOT_STATUS)
    status = Inbox(probe, ComplianceStatus, names.COMPLIANCE_STATUS)
    # Well inside the stability limits of the cell's plant (docs/control.md): -20 and -550.
    assert set_compliance(ros, probe, gain=law.frontal_gain(-8.0, -100.0).ravel(),
                          setpoints=(0.06, 0.06)).success
    ros.wait_for(lambda: len(robot) > 0 and robot.last.step > 400, 60.0, "4 s of sim time")
    assert robot.last.contacts == 0
    acting = (ComplianceStatus.ACTIVE, ComplianceStatus.SATURATED)
    last = status.messages[-100:]
    assert all(m.state in acting for m in last), {m.detail for m in last}
    errors = np.array([m.errors for m in last])
    np.testing.assert_allclose(errors.mean(axis=0), 0.0, atol=1e-3)   # held within 1 mm
    assert node.zeroed == 0 and sim.sim.contact_count == 0


def _scene(name):
    return share_file("april_sim", scene_module.__file__, "config", "scenes", f"{name}.yaml")


@pytest.mark.parametrize("argument", ["max_sample_age:=100.0", "max_linear_correction:=0.0"])
def test_bad_parameters_end_the_controller_with_a_message(ros, argument):
    out = ros.run([*april_command(), "run", "april_control", "compliance_controller",
                   "--ros-args", "-p", argument])
    assert out.returncode == 1
    assert f"compliance_controller: error: parameter {argument.split(':=')[0]}" in out.stderr
    assert "Traceback" not in out.stderr


def test_april_call_configures_the_controller_from_the_command_line(ros):
    """Three `april call`s at once: a configuration taken, one refused naming why, and a
    service nobody offers, reported within its timeout."""
    node = controller(ros)
    call = [*april_command(), "call"]
    kind = "april_interfaces/srv/SetCompliance"
    taken, refused, missing = ros.run_all([
        [*call, names.SET_COMPLIANCE, kind,
         "{enable: true, sensors: [rf, lf], setpoints: [0.05, 0.05], "
         "gain_matrix: [0, 0, 0, 0, -8, -8, 100, -100, 0, 0, 0, 0]}"],
        [*call, names.SET_COMPLIANCE, kind,
         "{enable: true, sensors: [rf], setpoints: [0.05], gain_matrix: [1]}"],
        [*call, "/no/such/service", "std_srvs/srv/Trigger", "--timeout", "1"]])
    assert taken.returncode == 0, taken.stderr
    assert "success: true" in taken.stdout and "compliance on rf, lf" in taken.stdout
    assert refused.returncode == 0 and "success: false" in refused.stdout
    assert "gain_matrix: 1 values" in refused.stdout
    np.testing.assert_allclose(node.config.gain, law.frontal_gain(-8.0, -100.0))
    assert missing.returncode == 1
    assert "april: error: no service '/no/such/service' answered within 1 s" in missing.stderr


def test_no_samples_for_max_sample_age_is_reported_stale(ros):
    node = controller(ros, max_sample_age=0.1)
    probe, _, _, status = wired(ros, configure=True)
    ros.wait_for(lambda: any(m.state == ComplianceStatus.STALE for m in status.messages),
                 10.0, "the watchdog's STALE")
    stale = next(m for m in status.messages if m.state == ComplianceStatus.STALE)
    assert "no complete sample for" in stale.detail and stale.sensors == ["rf", "lf"]
    described = node.describe_parameter("max_sample_age")
    assert described.read_only and "zero correction" in described.description
    assert described.floating_point_range[0].to_value == pytest.approx(10.0)


def test_the_controller_declares_and_lists_its_parameter_table(ros):
    """Every parameter of april_control.compliance.PARAMETERS is declared read-only with
    its default and description (what ``ros2 param describe`` shows), and the class
    docstring lists the table as rendered from it."""
    node = controller(ros)
    declared = set(node._parameters) - {"use_sim_time", "start_type_description_service"}
    assert declared == set(law.PARAMETERS)
    for name, p in law.PARAMETERS.items():
        described = node.describe_parameter(name)
        assert described.read_only and described.description == p.description, name
        assert node.get_parameter(name).value == p.default, name
    assert node.limits == law.Limits()
    assert describe(law.PARAMETERS, indent="        ") in ComplianceControllerNode.__doc__
    assert "max_sample_age (double, 0.001 to 10; default 0.05)" in ComplianceControllerNode.__doc__


@pytest.mark.parametrize("executor", ["events", "single", "multi"])
def test_a_controller_process_answers_set_compliance_and_ends_on_sigterm(ros, executor):
    """On each executor a controller process offers (ros2/rclpy#1473 breaks only async
    service callbacks): SetCompliance is answered, and SIGTERM ends the process with status
    0 even on sim time with no simulator, where its timers never fire."""
    proc = ros.popen([*april_command(), "run", "april_control", "compliance_controller",
                      "--executor", executor, "--ros-args", "-p", "use_sim_time:=true"])
    seer = ros.node("seer")
    ros.wait_for(lambda: seer.count_publishers(names.TWIST_CORRECTION) > 0
                 or proc.poll() is not None, 20.0, "the controller")
    assert proc.poll() is None, proc.communicate()[1]
    response = set_compliance(ros, seer)
    assert response.success and "rf" in response.message, response.message
    proc.terminate()
    assert proc.wait(timeout=5.0) == 0


def test_an_unknown_executor_is_refused_naming_the_choices(ros):
    """``--executor`` takes the executors rclpy has; anything else exits 2 naming them."""
    done = ros.run([*april_command(), "run", "april_control", "compliance_controller",
                    "--executor", "async"])
    assert done.returncode == 2
    assert "invalid choice: 'async'" in done.stderr and "events" in done.stderr
