"""The ROS 2 shell of the cell simulator: parameters, topics, the stepping loop.

Run: ``ros2 run april_sim cell_sim`` (here: ``april run april_sim cell_sim``). The science
is in april_sim.simulation and the modules it uses; this node only wires them to ROS.
"""

import sys

import numpy as np
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, TwistStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, Range
from std_msgs.msg import Header, String
from std_srvs.srv import Trigger

from april_description import names, robot_states
from april_description.cell import load_cell
from april_description.health import Tally
from april_description.models import load_models
from april_description.parameters import documented
from april_interfaces.msg import (
    DriverState,
    Footprint,
    FootprintArray,
    ObjectPose,
    ObjectPoseArray,
    RangeSample,
    RobotStatus,
)
from april_interfaces.srv import SetGripper
from april_ros import messages
from april_ros.diagnostics import Diagnostics
from april_ros.parameters import declare_table
from april_ros.qos import LATCHED
from april_ros.run_node import run
from april_sim.health import driver_health
from april_sim.pacing import SynchronousPacer
from april_sim.scene import load_scene, scene_path
from april_sim.settings import PARAMETERS, sim_config
from april_sim.simulation import CellSimulation
from april_sim.step_messages import StepMessages

#: Synchronous mode: the wall-clock period (s) at which the simulator looks at what it
#: waits for without a message to wake it: the first step's controller, sync_timeout, a
#: controller gone.
SYNC_WATCH_PERIOD = 0.01
#: Lockstep and realtime modes: the wall-clock period (s) at which the simulator looks
#: whether a compliance controller is still there (synchronous mode: at SYNC_WATCH_PERIOD).
CONTROLLER_WATCH_PERIOD = 0.5


@documented(PARAMETERS)
class CellSimNode(Node):
    """The PUMA 560 cell with its six infrared proximity sensors, stepped in pybullet.

    Parameters (read-only; ``ros2 param describe`` explains each), from
    april_sim.settings.PARAMETERS
{parameters}

    Time modes (``time_mode``)
        ``synchronous`` (default): step as fast as possible and publish /clock, but start
            once a correction publisher and a range subscriber are present, or after
            start_timeout, and let step k+1 wait, up to sync_timeout of wall time, for the
            correction stamped with step k's time, and for the nominal twist stamped so
            while the nominal twists come stamped with each step's time, as the sensing
            server's do; the step is made when they arrive, not on a polling timer.
        ``lockstep``: step as fast as possible, waiting for nobody.
        ``realtime``: step every control_period / real_time_factor of wall time.

    Subscribed topics
        /april/nominal_twist (geometry_msgs/TwistStamped): Xs', the motion sequencer's
            velocity, frame ``tool`` (empty is taken as tool).
        /april/twist_correction (geometry_msgs/TwistStamped): dXc', the compliance
            controller's correction, frame ``tool``, stamped with the time of the ranges it
            was computed from.

    Published topics (every control period unless said, in this order)
        /clock (rosgraph_msgs/Clock): simulated time.
        /april/ranges (april_interfaces/RangeSample): the six readings below, in one
            message (the compliance controller's input).
        /april/driver_state (april_interfaces/DriverState): the ranges, tool pose, robot
            state, joints and gripper opening below, in one message (the sensing
            server's input).
        /joint_states (sensor_msgs/JointState): every joint of the URDF: puma_joint_1..6
            (rad, rad/s), then gripper_right_finger_joint and gripper_left_finger_joint
            (m, m/s: each half the opening).
        /april/range/{rf,lf,rc,lc,re,le} (sensor_msgs/Range): INFRARED, frame april_<name>,
            REP 117 readings.
        /april/tool_pose (geometry_msgs/PoseWithCovarianceStamped): the tool pose as the
            robot reports it, in ``world``, with the positioning error's covariance.
        /april/robot_status (april_interfaces/RobotStatus): state, why it stopped, contacts.
        /april/vision/footprints (april_interfaces/FootprintArray): at the scene's vision
            rate.
        /robot_description (std_msgs/String, transient local): the URDF it simulates
            (april_description.urdf), the gripper's finger joints included: the joints
            /joint_states names.
        /diagnostics (diagnostic_msgs/DiagnosticArray): once a second of wall time, the
            driver's health (april_sim.health: time mode, steps per second, late
            commands, contacts, the robot state; docs/diagnostics.md).
        /april/ground_truth/tool_pose (geometry_msgs/PoseStamped): the true tool pose.
        /april/ground_truth/objects (april_interfaces/ObjectPoseArray, transient local):
            the scene's objects. Both ground truth topics are for evaluation only.
        The standard topics (/joint_states, the six ranges, the tool pose, the robot status)
        and the true tool pose are filled and published only while somebody subscribes.

    Services
        /april/sim/reset (std_srvs/Trigger): back to the scene's start (and the cell's
            default opening), clearing a contact stop.
        /april/set_gripper (april_interfaces/SetGripper): the fingers to an opening (m,
            between their inner faces), within the cell file's travel; answered at once,
            the fingers then move at the cell's gripper speed (the driver state's
            gripper_opening says where they are). Refused, nothing moved, for an opening
            not finite or out of the travel, a robot stopped by a contact, or a finger
            that would touch something on the way (the cell is non-contact); a finger that
            touches while the arm moves is a contact like any other.
    """

    def __init__(self, **kwargs):
        super().__init__(names.SIM_NODE, **kwargs)
        p = declare_table(self, PARAMETERS)
        config = sim_config(p)
        self.cell = load_cell(p["cell_file"] or None)
        self.library = load_models(p["models_file"] or None)
        self.scene = load_scene(self.library, scene_path(p["scene_file"]))
        self.sim = CellSimulation(self.cell, self.library, self.scene, config, gui=p["gui"])
        self.time_mode = p["time_mode"]
        self.pacer = SynchronousPacer(config.period, p["start_timeout"], p["sync_timeout"])
        self.ground_truth = p["publish_ground_truth"]
        self.last_correction_stamp = -np.inf
        self.last_nominal_stamp = -np.inf

        self._step_publishers = StepPublishers(self, self.cell)
        self.description_pub = self.create_publisher(String, names.ROBOT_DESCRIPTION, LATCHED)
        self.description_pub.publish(String(data=self.sim.world.urdf))
        self._state = (robot_states.IDLE, "")        # the last step's robot state, detail
        self._last_stop = ""                          # the last stopped step's detail
        self._tally = Tally("steps", "late", *robot_states.NAMES)
        self.diagnostics = Diagnostics(self, "driver", self._health)
        self.footprint_pub = self.create_publisher(FootprintArray, names.FOOTPRINTS, 10)
        if self.ground_truth:
            self.true_pose_pub = self.create_publisher(PoseStamped, names.TRUE_TOOL_POSE, 10)
            self.true_objects_pub = self.create_publisher(ObjectPoseArray, names.TRUE_OBJECTS,
                                                          LATCHED)
            self._publish_objects()
        self.create_subscription(TwistStamped, names.NOMINAL_TWIST,
                                 lambda m: self._on_twist("nominal", m), 10)
        self.create_subscription(TwistStamped, names.TWIST_CORRECTION,
                                 lambda m: self._on_twist("correction", m), 10)
        self.create_service(Trigger, names.SIM_RESET, self._on_reset)
        self.create_service(SetGripper, names.SET_GRIPPER, self._on_set_gripper)

        period = 0.0
        if self.time_mode == "realtime":
            period = config.period / p["real_time_factor"]
        # Wall-clock timers: the node is the time source, it does not run on /clock. In
        # synchronous mode the step timer runs only while nobody is waited for; a step
        # that waits for its commands is made when they arrive (_on_twist), and the watch
        # timer sees to the start and to sync_timeout.
        self.controller_present = False   # synchronous mode: seen by the watch timer
        self.step_timer = self.create_timer(period, self._advance)
        if self.time_mode == "synchronous":
            self.watch_timer = self.create_timer(SYNC_WATCH_PERIOD, self._on_watch)
        else:
            self.create_timer(CONTROLLER_WATCH_PERIOD, self._watch_controller)
        self.get_logger().info(
            f"cell ready: {len(self.scene.objects)} objects from {self.scene.file}, "
            f"{1.0 / config.period:g} Hz control, {self.time_mode}, seed {config.seed}")

    # -- callbacks ---------------------------------------------------------------------------
    def _on_twist(self, source: str, msg: TwistStamped) -> None:
        frame = msg.header.frame_id
        if frame not in ("", names.TOOL_FRAME):
            problem = self.sim.refuse(f"refused {source} twist in frame {frame!r}: only "
                                      f"{names.TOOL_FRAME!r} is supported")
        else:
            problem = self.sim.command(source, messages.twist_array(msg.twist))
        if problem:
            self.get_logger().error(problem)
        if source == "correction":
            self.last_correction_stamp = messages.seconds(msg.header.stamp)
            self.controller_present = True
        else:
            self.last_nominal_stamp = messages.seconds(msg.header.stamp)
        if self.time_mode == "synchronous":
            self._advance()

    def _on_reset(self, _request, response):
        self.sim.reset()
        response.success, response.message = True, "robot back at the scene's start"
        self.get_logger().info(response.message)
        return response

    def _on_set_gripper(self, request, response):
        before = self.sim.opening
        problem = self.sim.set_gripper(request.opening)
        response.success = not problem
        if problem:
            response.message = problem
            self.get_logger().warning(f"set_gripper: {problem}")
        else:
            target = self.sim.opening_target
            speed = self.cell.gripper.opening_speed
            response.message = (f"opening {before:.4f} -> {target:.4f} m, "
                                f"{abs(target - before) / speed:.2f} s at {speed:g} m/s")
            self.get_logger().info(f"set_gripper: {response.message}")
        return response

    def _on_watch(self) -> None:
        # The graph is asked on this timer, not before each step: a graph query costs
        # several times a publisher's subscription count (docs/sim.md, "Time"), and a
        # controller that comes or goes needs no quicker answer than SYNC_WATCH_PERIOD.
        self._watch_controller()
        self._advance()

    def _watch_controller(self) -> None:
        """Whether a correction publisher is there; without one, corrections that came
        no longer hold the nominal twist back (CellSimulation.forget_corrections)."""
        self.controller_present = self.count_publishers(names.TWIST_CORRECTION) > 0
        if not self.controller_present:
            self.sim.forget_corrections()

    def _advance(self) -> None:
        """Make the next step if it may run; in synchronous mode, run the step timer only
        while the step after waits for nobody."""
        synchronous = self.time_mode == "synchronous"
        if synchronous and not self._commands_ready():
            return
        try:
            result = self.sim.step()
        except ValueError as error:  # a state the controller cannot handle: stop, say why
            self.sim.refuse(f"step failed: {error}")
            self.get_logger().error(f"step failed, robot stopped: {error}",
                                    throttle_duration_sec=5.0)
            return
        self._publish(result)
        if synchronous:
            if self._commands_ready():
                self.step_timer.reset()
            else:
                self.step_timer.cancel()

    def _commands_ready(self) -> bool:
        """Synchronous mode: whether the next step may run (april_sim.pacing)."""
        controller = self.controller_present
        listening = self.sim.step_count == 0 and self._step_publishers.listened()
        decision = self.pacer.ready(self.sim.step_count, self.sim.time, controller, listening,
                                    self.last_correction_stamp, self.last_nominal_stamp)
        if decision.log is not None:
            self._log_pacing(*decision.log, decision.throttled)
        return decision.ready

    def _log_pacing(self, level: str, text: str, throttled: bool) -> None:
        # One call site per severity: rclpy keys a call's throttling and "once" state by
        # its file and line, and raises when one site logs at two severities.
        logger = self.get_logger()
        if level == "warning" and throttled:
            logger.warning(text, throttle_duration_sec=5.0)
        elif level == "warning":
            logger.warning(text)
        elif throttled:
            logger.info(text, throttle_duration_sec=5.0)
        else:
            logger.info(text)

    # -- publishing --------------------------------------------------------------------------
    def _health(self, elapsed: float):
        self._tally.set_total("steps", self.sim.step_count)
        self._tally.set_total("late", self.pacer.misses)
        state, detail = self._state
        waiting = ""
        if self.time_mode == "synchronous" and self.sim.step_count == 0:
            waiting = ("a compliance controller and a subscriber of the ranges, up to "
                       "start_timeout")
        return driver_health(self._tally.report(), elapsed, time_mode=self.time_mode,
                             sim_time=self.sim.time, period=self.sim.config.period,
                             contacts=self.sim.contact_count, state=state, detail=detail,
                             last_stop=self._last_stop, waiting_for=waiting)

    def _publish(self, r) -> None:
        self._state = (r.state, r.detail)
        self._tally.add(robot_states.NAMES[r.state])
        if r.state in robot_states.STOPPED or r.state == robot_states.CONTACT:
            self._last_stop = r.detail
        stamp = messages.time_from_nanoseconds(r.stamp)
        self._step_publishers.publish(stamp, r, self.sim.reported_pose(r),
                                      self.sim.contact_count)
        if self.ground_truth and self.true_pose_pub.get_subscription_count():
            self.true_pose_pub.publish(PoseStamped(
                header=Header(stamp=stamp, frame_id=names.WORLD_FRAME),
                pose=messages.pose_msg(r.tool_true)))
        if self.sim.footprints_due():
            self.footprint_pub.publish(FootprintArray(
                header=Header(stamp=stamp, frame_id=names.WORLD_FRAME),
                footprints=[Footprint(header=Header(stamp=stamp, frame_id=names.WORLD_FRAME),
                                      id=f.id, x=f.x, y=f.y, yaw=f.yaw,
                                      covariance=f.covariance.ravel().tolist(),
                                      length=f.length, width=f.width, area=f.area,
                                      size_std=f.size_std, middle=f.middle)
                            for f in self.sim.footprints()]))

    def _publish_objects(self) -> None:
        self.true_objects_pub.publish(ObjectPoseArray(
            header=Header(stamp=messages.time_from_nanoseconds(self.sim.stamp),
                          frame_id=names.WORLD_FRAME),
            objects=[ObjectPose(name=o.name, model=o.model, pose=messages.pose_msg(o.pose))
                     for o in self.scene.objects]))

    def destroy_node(self):
        self.sim.close()
        return super().destroy_node()


class StepPublishers:
    """The publishers of a step's messages, and the order they go out in: /clock, then
    the controller's input (/april/ranges) and the sensing server's (/april/driver_state),
    then the standard topics for every other client (/joint_states, the six Range topics,
    /april/tool_pose, /april/robot_status), each filled and published only while somebody
    subscribes to it: asking a publisher for its subscription count costs less than
    filling a message and publishing it to nobody (docs/sim.md, "Sensors").
    ``messages`` (StepMessages) are the ones it refills. benchmarks/message_floor.py
    publishes with these too."""

    def __init__(self, node, cell):
        self.messages = StepMessages(cell)
        self.clock = node.create_publisher(Clock, names.CLOCK, 10)
        self.range_sample = node.create_publisher(RangeSample, names.RANGES, 10)
        self.state = node.create_publisher(DriverState, names.DRIVER_STATE, 10)
        self.joints = node.create_publisher(JointState, names.JOINT_STATES, 10)
        self.ranges = {name: node.create_publisher(Range, names.range_topic(name), 10)
                       for name in cell.sensors}
        self.pose = node.create_publisher(PoseWithCovarianceStamped, names.TOOL_POSE, 10)
        self.status = node.create_publisher(RobotStatus, names.ROBOT_STATUS, 10)

    def listened(self) -> bool:
        """Whether anybody subscribes to the ranges, in one message or one by one."""
        return any(p.get_subscription_count()
                   for p in (self.range_sample, *self.ranges.values()))

    def publish(self, stamp, r, reported_pose, contacts: int) -> None:
        """Fill and publish the messages of step result ``r`` (StepMessages.fill_samples'
        arguments; ``contacts`` for the robot status)."""
        out = self.messages
        out.fill_samples(stamp, r, reported_pose)
        self.clock.publish(out.clock)
        self.range_sample.publish(out.range_sample)
        self.state.publish(out.state)
        if self.joints.get_subscription_count():
            self.joints.publish(out.fill_joints(stamp, r))
        for name, pub in self.ranges.items():
            if pub.get_subscription_count():
                pub.publish(out.fill_range(stamp, name, r))
        if self.pose.get_subscription_count():
            self.pose.publish(out.fill_pose(stamp))
        if self.status.get_subscription_count():
            self.status.publish(out.fill_status(stamp, r, contacts))


def main(args=None) -> int:
    """``ros2 run april_sim cell_sim``: run the node until Ctrl-C."""
    return run(CellSimNode, "cell_sim", args)


if __name__ == "__main__":
    sys.exit(main())
