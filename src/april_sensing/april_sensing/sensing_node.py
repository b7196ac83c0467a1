"""The ROS 2 shell of the active-sensing strategies: the SenseFeature action server.

Run: ``ros2 run april_sensing sensing_server --ros-args -p use_sim_time:=true`` (here:
``april run april_sensing sensing_server ...``). The sequences and the estimation are in
april_sensing.strategies, april_sensing.motions, april_sensing.planning and april_spmodel,
and one goal runs in april_sensing.runner; this node hands each of the driver's states
(one a control period) to the goal's runner, and publishes and calls what it says. What
every APRIL action server shares (one goal at a time, a wait within the goal's deadline,
its end and its log line) is april_ros.actions'.
"""

import sys
import time

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseWithCovarianceStamped, TwistStamped
from rclpy.action import ActionServer, CancelResponse
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from std_msgs.msg import Header

import april_spmodel as sp
from april_description import names
from april_description.cell import load_cell
from april_description.parameters import Parameter, documented
from april_interfaces.action import SenseFeature
from april_interfaces.msg import ComplianceStatus, DriverState, Feature, RangeSample
from april_interfaces.srv import SetCompliance, SetGripper
from april_ros import messages
from april_ros.actions import (
    ABORTED,
    CANCELED,
    SUCCEEDED,
    Deadline,
    GoalEndError,
    SingleGoal,
    duration,
    end_goal,
    log_end,
    wait_until,
)
from april_ros.diagnostics import Diagnostics
from april_ros.parameters import declare_table
from april_ros.run_node import run
from april_sensing import observations as ob
from april_sensing import planning
from april_sensing.conversions import driver_sample, goal_from_msg
from april_sensing.health import FAULTS, SAFETY_STOPS, sensing_health
from april_sensing.runner import GRIPPER_CALL, GoalRunner, Sequencer
from april_sensing.sensor_watch import SensorWatch

#: The node's own parameters; the others configure the motions (planning.PARAMETERS).
NODE_PARAMETERS = {
    "cell_file": Parameter("", "The cell file (sensor mounts and ranges, the gripper on the "
                               "flange); empty: april_description's"),
    "driver_timeout": Parameter(2.0, "No driver state for this long aborts a running goal, s "
                                     "of wall time (with sim time, a silent driver also "
                                     "stops the clock)", 0.05, 60.0),
    "service_timeout": Parameter(2.0, "No answer to a SetCompliance or SetGripper call for "
                                      "this long aborts the goal (asked again after half of "
                                      "it), s of wall time", 0.05, 60.0),
}
#: Every parameter the server declares, as its docstring and docs/sensing.md list them.
SERVER_PARAMETERS = {**NODE_PARAMETERS, **planning.PARAMETERS}
#: Feedback is published every this many samples.
FEEDBACK_EVERY = 10
#: Wall s without a first sample before the feedback says the goal waits for the driver.
TELL_WAITING = 0.5
#: The watchdog's period (s of wall time): silent driver, unanswered calls, heartbeat.
WATCHDOG_PERIOD = 0.1


class _Active:
    """The goal being run: its handle, its runner and when it started."""

    def __init__(self, handle, runner: GoalRunner, started: float, wait: float):
        self.handle = handle
        self.runner = runner
        self.started = started          # node clock, s
        self.wait = wait                # wall s the first sample may take (goal's timeout)
        self.told_waiting = False
        self.done = Future()
        self.asked_at = None            # wall time of the SetCompliance/SetGripper call
        self.asked = None               # that call: (client, request, answered, number)
        self.calls = 0                  # calls made (their numbers)
        self.resent = False             # the call asked again


@documented(SERVER_PARAMETERS)
class SensingServerNode(Node):
    """Senses planes, edges and vertices with guarded and compliant motions (Fig. 3, 4).

    Parameters (read-only; ``ros2 param describe`` explains each), from
    ``SERVER_PARAMETERS`` (april_sensing.planning.PARAMETERS and NODE_PARAMETERS)
{parameters}
        use_sim_time (bool): true with the simulator.

    Subscribed topics
        /april/driver_state (april_interfaces/DriverState): one observation per control
            period (ranges, tool pose in world, robot status, joints, gripper opening); a
            sensor of the cell it carries no range of reads NaN.
        /april/compliance_status (april_interfaces/ComplianceStatus): to see the
            controller answer.

    Published topics
        /april/nominal_twist (geometry_msgs/TwistStamped): Xs', frame ``tool``, one per
            observation stepped while a goal runs, stamped with its stamp (the
            simulator's synchronous mode steps on it); a zero one when the goal asks the
            controller for a new compliance, and the next observation waits for its
            answer (april_sensing.runner); a zero, unstamped one when a goal ends.
        /april/features (april_interfaces/Feature): every feature sensed (an edge's
            plane too).
        /april/feature_poses (geometry_msgs/PoseWithCovarianceStamped): the same, as poses.
        /diagnostics (diagnostic_msgs/DiagnosticArray): once a second of wall time, the
            server's health (april_sensing.health: the goal, its phase, the last fault,
            the failed sensors; docs/diagnostics.md).

    Service clients
        /april/set_compliance (april_interfaces/srv/SetCompliance): C scaled to the
            frontal pair's span at the goal's opening (april_sensing.planning).
        /april/set_gripper (april_interfaces/srv/SetGripper): the goal's opening, when
            the fingers are not there (the motion "opening", before the others); a
            refusal ends the goal as ``obstacle``, the robot not moved.

    Actions
        /april/sense_feature (april_interfaces/action/SenseFeature): one goal at a time; a
            goal that arrives while one runs is rejected. A goal with bad input is
            accepted and aborted at once, before any motion, with a message naming the
            field. A goal's ``opening`` 0 lets the server choose the largest the face
            allows (april_sensing.strategies). Before it starts, a goal waits for the
            SetCompliance service (and the SetGripper service, for an opening other than
            the fingers' last reported) and the driver's first sample as long as its own
            timeout (``goal_timeout`` when the goal gives none), saying in feedback what
            it waits for: nodes started together and a goal sent at once work. Feedback
            comes at least every SENSE_FEEDBACK_PERIOD (0.5 s of wall time,
            april_description.names) while a goal executes: the client's heartbeat. Cancel
            stops the robot (nominal zero, compliance off) at once. A sensor the server
            judges failed (april_sensing.sensor_watch: stuck at one reading, or NaN over
            seconds of motion) ends the goal as ``sensor fault`` naming it, and every
            later goal at once: restart the server once the sensor is mended.
    """

    def __init__(self, **kwargs):
        super().__init__(names.SENSING_NODE, **kwargs)
        own = declare_table(self, NODE_PARAMETERS)
        self.cell = load_cell(own["cell_file"] or None)
        self.driver_timeout = own["driver_timeout"]
        self.service_timeout = own["service_timeout"]
        self.settings = planning.Settings.from_cell(self.cell,
                                                    **declare_table(self, planning.PARAMETERS))
        self.active: _Active | None = None
        self.gate = SingleGoal(self, "a sensing goal")
        self.feature_count = 0
        self.last_sample_wall = time.monotonic()
        self.compliance_time = None
        self.last_ranges = RangeSample()
        self.last_opening = None        # the driver's latest gripper opening (m)
        self.watch = SensorWatch()      # the sensors' judge, across goals
        self.executing, self.fed_at = None, 0.0    # the goal executing; its last feedback

        self.nominal_pub = self.create_publisher(TwistStamped, names.NOMINAL_TWIST, 10)
        self._nominal = TwistStamped(header=Header(frame_id=names.TOOL_FRAME))
        self.feature_pub = self.create_publisher(Feature, names.FEATURES, 10)
        self.feature_pose_pub = self.create_publisher(PoseWithCovarianceStamped,
                                                      names.FEATURE_POSES, 10)
        self.create_subscription(DriverState, names.DRIVER_STATE, self._on_state, 10)
        self.create_subscription(ComplianceStatus, names.COMPLIANCE_STATUS,
                                 self._on_compliance_status, 10)
        self.compliance_client = self.create_client(SetCompliance, names.SET_COMPLIANCE)
        self.gripper_client = self.create_client(SetGripper, names.SET_GRIPPER)
        self.action = ActionServer(self, SenseFeature, names.SENSE_FEATURE,
                                   execute_callback=self._execute,
                                   goal_callback=self.gate.on_goal,
                                   cancel_callback=self._on_cancel)
        # Wall clock: with use_sim_time a silent driver also stops simulated time.
        self.wall_clock = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(WATCHDOG_PERIOD, self._watchdog, clock=self.wall_clock)
        # What /diagnostics says: the goal running (its kind) and its phase, the ends.
        self.goal_kind, self.phase = None, ""
        self.ended = {"goals": 0, "succeeded": 0}
        self.last_end, self.last_fault = (None, ""), ""
        self.diagnostics = Diagnostics(self, "sensing server", self._health)

    def _health(self, _elapsed: float):
        cause, message = self.last_end
        return sensing_health(goal=self.goal_kind, phase=self.phase,
                              goals=self.ended["goals"], succeeded=self.ended["succeeded"],
                              last_cause=cause, last_message=message,
                              last_fault=self.last_fault,
                              driver_quiet=time.monotonic() - self.last_sample_wall,
                              driver_timeout=self.driver_timeout,
                              failed_sensors=self.watch.failed)

    # -- samples -----------------------------------------------------------------------------
    def _on_state(self, msg: DriverState) -> None:
        self.last_ranges = msg.ranges
        self.last_opening = msg.gripper_opening
        self.last_sample_wall = time.monotonic()
        a = self.active
        if a is None or a.done.done():
            return
        try:
            sample = driver_sample(msg, self.cell.sensors, self.compliance_time)
        except ValueError as error:
            self._finish(a, a.runner.abort(ob.ROBOT_STOPPED, "the driver sent a bad "
                                           f"observation ({error}); robot stopped"))
            return
        self._take(a, a.runner.on_sample(sample))

    def _on_compliance_status(self, msg: ComplianceStatus) -> None:
        self.compliance_time = messages.seconds(msg.header.stamp)

    def _take(self, a: _Active, step) -> None:
        """Do what the runner says for one sample: publish, ask, or end."""
        if step.ending is not None:
            self._finish(a, step.ending)
            return
        if step.request is not None:
            self._request_compliance(a, step.request.compliance)
        if step.gripper is not None:
            self._request_opening(a, step.gripper)
        if step.command is not None:
            self.phase = step.command.phase
        if step.twist is not None:
            self._publish_nominal(messages.time_from_nanoseconds(step.stamp), step.twist)
            if a.runner.samples % FEEDBACK_EVERY == 0:
                self._feedback(a.handle, step.command.phase, step.command.motion)

    def _publish_nominal(self, stamp, twist) -> None:
        """Publish ``twist`` (6,) (tool frame; m/s, rad/s) stamped ``stamp``
        (builtin_interfaces/Time; unstamped when a goal ends). Refilled, not made anew."""
        msg = self._nominal
        msg.header.stamp = stamp
        messages.fill_twist(msg.twist, twist)
        self.nominal_pub.publish(msg)

    # -- compliance --------------------------------------------------------------------------
    def _compliance_request(self, compliance) -> SetCompliance.Request:
        if compliance is None:
            return SetCompliance.Request(enable=False)
        return SetCompliance.Request(
            enable=True, sensors=list(compliance.sensors),
            gain_matrix=[float(g) for g in np.ravel(compliance.gain)],
            setpoints=[float(d) for d in compliance.setpoints])

    def _request_compliance(self, a: _Active, compliance) -> None:
        self._ask(a, self.compliance_client, self._compliance_request(compliance),
                  a.runner.compliance_answered)

    def _request_opening(self, a: _Active, opening: float) -> None:
        self._ask(a, self.gripper_client, SetGripper.Request(opening=float(opening)),
                  a.runner.gripper_answered)

    def _ask(self, a: _Active, client, request, answered) -> None:
        """Call ``client`` with ``request`` for goal ``a``; its answer to ``answered``.
        Asked again once after half of service_timeout without an answer (watchdog)."""
        a.calls += 1
        a.asked, a.asked_at = (client, request, answered, a.calls), time.monotonic()
        a.resent = False
        self._call(a)

    def _call(self, a: _Active) -> None:
        client, request, answered, number = a.asked
        future = client.call_async(request)
        future.add_done_callback(lambda f: self._on_answer(a, f, answered, number))

    def _on_answer(self, a: _Active, future, answered, number: int) -> None:
        """A SetCompliance or SetGripper answer for goal ``a``: to the runner's
        ``answered``, and the steps it releases taken; an answer to an earlier call, or
        the second to one asked again, is not taken."""
        if (a is not self.active or a.done.done() or a.asked_at is None
                or number != a.asked[3]):
            return
        a.asked_at = None
        response = future.result()
        success = response is not None and response.success
        why = "no answer" if response is None else response.message
        for step in answered(success, why):
            self._take(a, step)

    # -- the action --------------------------------------------------------------------------
    def _on_cancel(self, _handle) -> CancelResponse:
        a = self.active
        if a is not None and not a.done.done():
            self._finish(a, a.runner.cancel())
        return CancelResponse.ACCEPT

    async def _execute(self, handle):
        """Run one goal to its end and report it: the result's ``cause`` says why it ended
        (empty for a success); the gate opens for the next goal whatever the end."""
        self.executing, self.fed_at = handle, time.monotonic()
        try:
            status, result = await self._sense(handle)
        finally:
            self.active = self.executing = None
            self.goal_kind, self.phase = None, ""
            self.gate.release()
        self.ended["goals"] += 1
        self.ended["succeeded"] += status == SUCCEEDED
        self.last_end = (result.cause, result.message)
        if result.cause in FAULTS + SAFETY_STOPS:
            self.last_fault = result.message
        end_goal(handle, status)
        log_end(self.get_logger(), status, result.message)
        return result

    async def _sense(self, handle) -> tuple:
        """Check the goal, wait for the controller, run it; ``(status, SenseFeature.Result)``
        of its end."""
        started = self._now()
        try:
            goal = goal_from_msg(handle.request, self.settings)
        except ob.SensingError as error:
            return ABORTED, SenseFeature.Result(
                message=f"goal rejected, robot not moved: {error}", cause=error.cause)
        self.goal_kind = sp.KIND_NAMES.get(goal.kind, str(goal.kind))
        # Wall time: a controller started with the server may not be up or discovered yet.
        wait = goal.timeout or self.settings.goal_timeout
        services = [(self.compliance_client, names.SET_COMPLIANCE,
                     "the compliance controller", ob.CONTROLLER_SILENT)]
        # The gripper's service only when the fingers are to move (a driver whose fingers
        # do not move need not have it): the opening last reported, or the cell's default.
        now = self.settings.opening if self.last_opening is None else self.last_opening
        if abs(goal.opening - now) > self.settings.opening_tolerance:
            services.append((self.gripper_client, names.SET_GRIPPER, "the driver's gripper",
                             ob.DRIVER_SILENT))
        for client, service, whose, silent in services:
            try:
                await wait_until(self, handle, client.service_is_ready, Deadline(wait),
                                 f"{service} ({whose})",
                                 on_wait=lambda phase: self._waiting(handle, phase),
                                 late=f"{silent}: no {service} service within {wait:g} s "
                                      "(the goal's timeout)")
            except GoalEndError as end:
                cause = CANCELED if end.status == CANCELED else silent
                return end.status, SenseFeature.Result(message=f"{end}; robot not moved",
                                                       cause=cause)
        runner = GoalRunner(Sequencer(goal, self.settings, self.watch))
        a = _Active(handle, runner, started, wait)
        self.last_sample_wall = time.monotonic()
        self.active = a
        ending = await a.done
        result = SenseFeature.Result(message=ending.message, cause=ending.cause)
        result.motions = list(a.runner.sequencer.motions)
        result.duration = duration(self._now() - a.started)
        if ending.outcome is not None:
            stamp = self.get_clock().now().to_msg()
            result.by_products = [self._publish_feature(f, stamp)
                                  for f in ending.outcome.by_products]
            result.feature = self._publish_feature(ending.outcome.feature, stamp)
        return ending.status, result

    def _waiting(self, handle, phase: str) -> None:
        """Say in feedback (``phase``, "waiting for ...") and in the log what the goal
        waits for before it can start."""
        self.get_logger().info(f"goal {phase}")
        self.phase = phase
        self._feedback(handle, phase)

    def _finish(self, a: _Active, ending) -> None:
        """End the goal: stop the robot (nominal zero, compliance off), report."""
        if a.done.done():
            return
        self._publish_nominal(Time(), ob.STOP)
        if ending.disable_compliance:
            self.compliance_client.call_async(self._compliance_request(None))
        a.asked_at = None
        a.done.set_result(ending)

    def _publish_feature(self, feature, stamp) -> Feature:
        self.feature_count += 1
        msg = messages.feature_msg(feature, self.feature_count, stamp, names.WORLD_FRAME)
        self.feature_pub.publish(msg)
        self.feature_pose_pub.publish(messages.feature_pose(msg))
        return msg

    def _feedback(self, handle, phase: str, motion_index: int = 0) -> None:
        handle.publish_feedback(SenseFeature.Feedback(phase=phase, motion_index=motion_index,
                                                      ranges=self.last_ranges))
        self.fed_at = time.monotonic()

    def _watchdog(self) -> None:
        now = time.monotonic()
        executing, a = self.executing, self.active      # read once: another thread ends them
        # The client's heartbeat, whatever the goal does: this timer's period early, so
        # that two feedbacks are at most SENSE_FEEDBACK_PERIOD apart.
        if (executing is not None
                and now - self.fed_at > names.SENSE_FEEDBACK_PERIOD - WATCHDOG_PERIOD):
            command = a.runner.sequencer.command if a is not None else None
            self._feedback(executing, self.phase or "starting", command.motion if command else 0)
        if a is None or a.done.done():
            return
        if (a.asked_at is not None and not a.resent
                and now - a.asked_at > self.service_timeout / 2):
            # A server restarted may not have matched the first request yet (the old one
            # still in the graph until its DDS lease ends): the same request again.
            a.resent = True
            self.get_logger().warning(f"no answer to {a.runner.asking_for} within "
                                      f"{self.service_timeout / 2:g} s: asked again")
            self._call(a)
        if a.asked_at is not None and now - a.asked_at > self.service_timeout:
            call = a.runner.asking_for
            cause = ob.DRIVER_SILENT if call == GRIPPER_CALL else ob.CONTROLLER_SILENT
            self._finish(a, a.runner.abort(cause, f"no answer to {call} within "
                                           f"{self.service_timeout:g} s; robot stopped"))
        elif a.runner.samples == 0:           # not started: the driver may be coming up
            if now - self.last_sample_wall > a.wait:
                self._finish(a, a.runner.abort(ob.DRIVER_SILENT, "no driver state on "
                                               f"{names.DRIVER_STATE} within {a.wait:g} s (the "
                                               "goal's timeout); robot not moved"))
            elif now - self.last_sample_wall > TELL_WAITING and not a.told_waiting:
                a.told_waiting = True
                self._waiting(a.handle, f"waiting for the driver ({names.DRIVER_STATE})")
        elif now - self.last_sample_wall > self.driver_timeout:
            self._finish(a, a.runner.abort(ob.DRIVER_SILENT, f"no driver state on "
                                           f"{names.DRIVER_STATE} for {self.driver_timeout:g} "
                                           "s; robot stopped"))

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9


def main(args=None) -> int:
    """``ros2 run april_sensing sensing_server``: run the node until Ctrl-C."""
    return run(SensingServerNode, "sensing_server", args)


if __name__ == "__main__":
    sys.exit(main())
