"""The driver's one-message topics as their readers take them: april_ros.messages.readings
(a RangeSample) and april_sensing.conversions.driver_sample (a DriverState)."""

import math
import re

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from std_msgs.msg import Header

from april_description.cell import SENSOR_NAMES
from april_interfaces.msg import DriverState, RangeSample
from april_ros import messages
from april_sensing import conversions


def _sample(sensors=("rf", "lf"), ranges=(0.05, float("inf")), variances=(1e-6, 2e-6)):
    return RangeSample(sensors=list(sensors), range=list(ranges), variance=list(variances))


def test_a_range_sample_reads_as_each_sensors_range_and_variance():
    got = messages.readings(_sample())
    assert list(got) == ["rf", "lf"]
    assert got["rf"] == (pytest.approx(0.05), pytest.approx(1e-6))
    assert got["lf"][0] == math.inf                        # REP 117 kept: no return
    assert messages.readings(RangeSample()) == {}


@pytest.mark.parametrize(("sample", "says"), [
    (_sample(ranges=(0.05,)), "RangeSample: 2 sensors, 1 ranges and 2 variances"),
    (_sample(variances=(1e-6, 1e-6, 1e-6)), "2 sensors, 2 ranges and 3 variances"),
    (_sample(sensors=("rf", "rf")), "a sensor named twice in ['rf', 'rf']"),
])
def test_a_malformed_range_sample_is_refused_naming_what_is_wrong(sample, says):
    with pytest.raises(ValueError, match=re.escape(says)):
        messages.readings(sample)


def _state(**fields):
    state = DriverState(header=Header(stamp=Time(sec=3, nanosec=5)),
                        ranges=_sample(SENSOR_NAMES, [0.01 * (k + 1) for k in range(6)],
                                       [1e-6] * 6),
                        joint_position=[0.1 * k for k in range(6)],
                        robot_state=1, robot_detail="moving", gripper_opening=0.03,
                        **fields)
    state.tool_pose.position.x, state.tool_pose.orientation.w = 0.5, 1.0
    state.tool_pose_covariance = np.eye(6).ravel() * 1e-6
    return state


def test_a_driver_state_is_the_runners_sample_of_its_step():
    sample = conversions.driver_sample(_state(), SENSOR_NAMES, compliance_time=2.5)
    assert sample.stamp == 3_000_000_005
    np.testing.assert_array_equal(sample.position, [0.5, 0.0, 0.0])
    np.testing.assert_array_equal(sample.quaternion, [0.0, 0.0, 0.0, 1.0])
    np.testing.assert_array_equal(np.reshape(sample.pose_covariance, (6, 6)), np.eye(6) * 1e-6)
    assert list(sample.ranges) == list(SENSOR_NAMES)
    assert sample.ranges["lc"].range == pytest.approx(0.04)
    assert sample.ranges["lc"].variance == pytest.approx(1e-6)
    np.testing.assert_allclose(sample.joints, [0.1 * k for k in range(6)])
    assert (sample.robot_state, sample.robot_detail) == (1, "moving")
    assert sample.compliance_time == 2.5 and sample.opening == 0.03


def test_a_sensor_not_in_the_state_reads_nan_and_joints_not_six_are_not_given():
    state = _state()
    state.ranges = _sample()                       # only rf and lf
    state.joint_position = [0.0] * 5
    sample = conversions.driver_sample(state, SENSOR_NAMES)
    assert sample.ranges["rf"].range == pytest.approx(0.05)
    assert all(math.isnan(sample.ranges[n].range) and math.isnan(sample.ranges[n].variance)
               for n in ("rc", "lc", "re", "le"))
    assert sample.joints is None and sample.compliance_time is None


def test_a_driver_state_with_malformed_ranges_is_refused():
    state = _state()
    state.ranges = _sample(ranges=(0.05,))
    with pytest.raises(ValueError, match="RangeSample: 2 sensors, 1 ranges"):
        conversions.driver_sample(state, SENSOR_NAMES)
