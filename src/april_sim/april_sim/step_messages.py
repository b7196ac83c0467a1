"""The messages of one simulator step, filled from its result (message packages, no rclpy).

``StepMessages`` is what the simulator node (april_sim.sim_node.StepPublishers) publishes
each step, and what the ROS-free closed loop (april_bringup.offline) reads its driver
samples from, so that both see a step the same way: the ranges as sensor_msgs/Range's
and RangeSample's float32, the reported tool pose as a position and a quaternion with the
ROS covariance, integer-nanosecond stamps. Frames: world for the poses, the tool for the
robot status's twists, each sensor's own for its Range.
"""

import array

import numpy as np
from geometry_msgs.msg import PoseWithCovarianceStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, Range
from std_msgs.msg import Header

from april_description import names, puma560
from april_interfaces.msg import DriverState, RangeSample, RobotStatus
from april_ros import messages


class StepMessages:
    """The messages a step publishes, built once and refilled each step: their constant
    fields (frames, names, the sensors' fields of view and limits) are set once, so that a
    step writes only what changes (rclpy serializes a message when it is published, so the
    next step may refill it; docs/sim.md gives what it saves). The DriverState holds the
    very RangeSample /april/ranges carries. benchmarks/message_floor.py publishes the
    same."""

    def __init__(self, cell):
        self.clock = Clock()
        sensors = list(cell.sensors)
        self.range_sample = RangeSample(header=Header(), sensors=sensors)
        self.state = DriverState(header=Header(), ranges=self.range_sample)
        self.joints = JointState(header=Header(),
                                 name=[*puma560.JOINT_NAMES, *names.FINGER_JOINTS])
        self.ranges = {name: Range(header=Header(frame_id=names.sensor_frame(name)),
                                   radiation_type=Range.INFRARED,
                                   field_of_view=float(s.model.field_of_view),
                                   min_range=float(s.model.min_range),
                                   max_range=float(s.model.max_range))
                       for name, s in cell.sensors.items()}
        self.pose = PoseWithCovarianceStamped(header=Header(frame_id=names.WORLD_FRAME))
        self.status = RobotStatus(header=Header(frame_id=names.TOOL_FRAME))

    def fill_samples(self, stamp, r, reported_pose) -> None:
        """Refill /clock, the RangeSample and the DriverState for step result ``r``
        (april_sim.simulation.StepResult), stamped ``stamp`` (builtin_interfaces/Time);
        ``reported_pose`` is CellSimulation.reported_pose's (position (3,) m, quaternion
        (4,), ROS covariance (6, 6)), in world."""
        self.clock.clock = stamp
        sample, state = self.range_sample, self.state
        sample.header.stamp = state.header.stamp = stamp
        sample.range = array.array("f", [r.ranges[n].range for n in sample.sensors])
        sample.variance = array.array("f", [r.ranges[n].variance for n in sample.sensors])
        position, quaternion, ros_cov = reported_pose
        p, q = state.tool_pose.position, state.tool_pose.orientation
        p.x, p.y, p.z = position.tolist()
        q.x, q.y, q.z, q.w = quaternion.tolist()
        state.tool_pose_covariance = np.ravel(ros_cov)
        state.robot_state, state.robot_detail = r.state, r.detail
        state.joint_position = array.array("d", r.q.tolist())
        state.gripper_opening = float(r.opening)

    def fill_joints(self, stamp, r) -> JointState:
        """/joint_states of step result ``r``: every joint of the URDF, puma_joint_1..6
        (rad, rad/s) then the two finger joints (m, m/s: half the opening and of its
        rate each)."""
        self.joints.header.stamp = stamp
        half, rate = float(r.opening) / 2.0, float(r.opening_velocity) / 2.0
        self.joints.position = [*r.q.tolist(), half, half]
        self.joints.velocity = [*r.qdot.tolist(), rate, rate]
        return self.joints

    def fill_range(self, stamp, name: str, r) -> Range:
        """The sensor_msgs/Range of sensor ``name`` in step result ``r`` (m, m^2)."""
        msg = self.ranges[name]
        msg.header.stamp = stamp
        reading = r.ranges[name]
        msg.range, msg.variance = float(reading.range), float(reading.variance)
        return msg

    def fill_pose(self, stamp) -> PoseWithCovarianceStamped:
        """The tool pose as fill_samples last filled it, stamped ``stamp``."""
        msg, state = self.pose, self.state
        msg.header.stamp = stamp
        msg.pose.pose = state.tool_pose
        msg.pose.covariance = state.tool_pose_covariance
        return msg

    def fill_status(self, stamp, r, contacts: int) -> RobotStatus:
        """The robot status of step result ``r``, with the contacts counted so far; its
        commanded and applied twists in the tool frame (m/s, rad/s)."""
        msg = self.status
        msg.header.stamp = stamp
        msg.state, msg.detail, msg.step, msg.contacts = r.state, r.detail, r.step, contacts
        msg.jacobian_condition = float(r.condition)
        msg.velocity_scale = float(r.velocity_scale)
        messages.fill_twist(msg.commanded, r.commanded)
        messages.fill_twist(msg.applied, r.applied)
        return msg
