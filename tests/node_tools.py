"""Helpers and stubs the node tests share (no test file imports another).

Nodes made on a harness's context (``sim_node``, ``controller``, ``sensing_server``), an
inbox of one topic's messages, a SetCompliance call, a SenseFeature stub server and one
whose goals end as a script says, and a driver that replays recorded samples to the
sensing server in lockstep.
"""

import threading
from types import SimpleNamespace

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistStamped
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.parameter import Parameter
from std_msgs.msg import Header

import april_spmodel as sp
from april_control import compliance as law
from april_control.controller_node import ComplianceControllerNode
from april_description import names
from april_interfaces.action import SenseFeature
from april_interfaces.msg import ComplianceStatus, DriverState, RangeSample
from april_interfaces.srv import SetCompliance, SetGripper
from april_ros import messages, waits
from april_sensing import conversions
from april_sensing.sensing_node import SensingServerNode
from april_sim.sim_node import CellSimNode


def _overrides(parameters: dict) -> list:
    return [Parameter(k, value=v) for k, v in parameters.items()]


def sim_node(ros, **parameters):
    """The simulator node; lockstep unless the test asks for another time mode."""
    parameters.setdefault("time_mode", "lockstep")
    return ros.add(CellSimNode(context=ros.context, parameter_overrides=_overrides(parameters)))


def controller(ros, **parameters):
    """The compliance controller node."""
    return ros.add(ComplianceControllerNode(context=ros.context,
                                            parameter_overrides=_overrides(parameters)))


def sensing_server(ros, **parameters):
    """The SenseFeature server node."""
    return ros.add(SensingServerNode(context=ros.context,
                                     parameter_overrides=_overrides(parameters)))


class Inbox:
    """The messages of one topic, kept by a subscription of ``node``."""

    def __init__(self, node, kind, topic, qos=10):
        self.messages = []
        self._lock = threading.Lock()
        node.create_subscription(kind, topic, self._take, qos)

    def _take(self, msg):
        with self._lock:
            self.messages.append(msg)

    def __len__(self):
        with self._lock:
            return len(self.messages)

    @property
    def last(self):
        with self._lock:
            return self.messages[-1]


def set_compliance(ros, node, enable=True, sensors=("rf", "lf"), gain=None,
                   setpoints=(0.05, 0.05)):
    """Call SetCompliance from ``node``; the response."""
    client = node.create_client(SetCompliance, names.SET_COMPLIANCE)
    assert client.wait_for_service(timeout_sec=10.0)
    gain = law.frontal_gain(-5.0, -20.0).ravel() if gain is None else gain
    request = SetCompliance.Request(enable=enable, sensors=list(sensors),
                                    gain_matrix=[float(g) for g in gain],
                                    setpoints=[float(d) for d in setpoints])
    return ros.result(client.call_async(request), 10.0, "SetCompliance")


class SenseFeatureStub:
    """A SenseFeature server on ``node`` that does no sensing.

    ``mode="echo"``: one feedback (phase ``approach``, motion 1), then success at once,
    the result's feature of the goal's kind at its hypothesis, motions ``["guarded
    approach"]`` and the message ``standoff <goal's standoff>``; a goal with a negative
    standoff is rejected. ``mode="until_cancel"``: feedback every 50 ms until canceled.

    Attributes
    ----------
    goals : list
        The goals received.
    canceled : threading.Event
        Set when a goal was canceled.
    """

    def __init__(self, node, mode: str = "echo"):
        self.goals = []
        self.canceled = threading.Event()
        execute = self._echo if mode == "echo" else self._until_cancel
        self.server = ActionServer(node, SenseFeature, names.SENSE_FEATURE, execute,
                                   goal_callback=self._accept,
                                   cancel_callback=lambda _: CancelResponse.ACCEPT,
                                   callback_group=ReentrantCallbackGroup())

    @staticmethod
    def _accept(goal):
        return GoalResponse.REJECT if goal.standoff < 0 else GoalResponse.ACCEPT

    def _echo(self, handle):
        self.goals.append(handle.request)
        handle.publish_feedback(SenseFeature.Feedback(phase="approach", motion_index=1))
        handle.succeed()
        result = SenseFeature.Result(motions=["guarded approach"],
                                     message=f"standoff {handle.request.standoff}")
        result.feature.kind = handle.request.kind
        result.feature.pose = handle.request.hypothesis
        return result

    def _until_cancel(self, handle):
        self.goals.append(handle.request)
        while not handle.is_cancel_requested:
            handle.publish_feedback(SenseFeature.Feedback(phase="approach"))
            threading.Event().wait(0.05)
        handle.canceled()
        self.canceled.set()
        return SenseFeature.Result(message="canceled")



class ScriptedSensing:
    """A SenseFeature server on ``node`` whose goals end as ``answer(kind, x, length)``
    says (an april_recognition.loop.SensingEnd, e.g. a SensingOracle's ``sense``: x the
    goal's hypothesis (6,), world; with the sensing server's ``settings``, also the
    frontal pair's span the server would sense it with, from the goal's opening or its
    choice), after one feedback (motion 1, ``approach``):
    succeeded when its cause is empty, else aborted with its cause and message; its
    feature and by-products in the result. With ``answer`` None, each goal runs until it
    is canceled, with feedback every 20 ms, or none (``heartbeat`` False: a server hung,
    or killed, its participant not yet seen gone).

    Attributes
    ----------
    goals : list
        The goals received (SenseFeature.Goal).
    canceled : threading.Event
        Set when a goal was canceled.
    cancels : int
        Goals canceled.
    """

    def __init__(self, node, answer=None, settings=None, heartbeat=True, one_at_a_time=False):
        self.node, self.goals, self.answer, self.settings = node, [], answer, settings
        self.heartbeat, self.one_at_a_time, self.running = heartbeat, one_at_a_time, 0
        self.canceled = threading.Event()
        self.cancels = 0
        self.server = ActionServer(node, SenseFeature, names.SENSE_FEATURE, self._execute,
                                   goal_callback=self._on_goal,
                                   cancel_callback=lambda _: CancelResponse.ACCEPT,
                                   callback_group=ReentrantCallbackGroup())

    def _on_goal(self, _goal):
        """Accept, or (``one_at_a_time``) reject while a goal runs, as the server does."""
        if self.one_at_a_time and self.running:
            return GoalResponse.REJECT
        self.running += 1
        return GoalResponse.ACCEPT

    async def _execute(self, handle):
        try:
            return await self._run(handle)
        finally:
            self.running -= 1

    async def _run(self, handle):
        goal = handle.request
        self.goals.append(goal)
        if self.answer is None:             # yields to the executor while it waits
            while not handle.is_cancel_requested:
                if self.heartbeat:
                    handle.publish_feedback(SenseFeature.Feedback(phase="approach"))
                await waits.sleep(self.node, 0.02)
            handle.canceled()
            self.cancels += 1
            self.canceled.set()
            return SenseFeature.Result(message="canceled: robot stopped", cause="canceled")
        handle.publish_feedback(SenseFeature.Feedback(phase="approach", motion_index=1))
        p, q = goal.hypothesis.pose.position, goal.hypothesis.pose.orientation
        x, _ = sp.from_pose_with_covariance([p.x, p.y, p.z], [q.x, q.y, q.z, q.w],
                                            np.zeros((6, 6)))
        if self.settings is None:
            end = self.answer(goal.kind, x, goal.length)
        else:                           # the span the sensing server would sense it with
            opening = conversions.goal_from_msg(goal, self.settings).opening
            end = self.answer(goal.kind, x, goal.length, self.settings.span_at(opening))
        result = SenseFeature.Result(message=end.message, cause=end.cause)
        ident = 10 * len(self.goals)
        stamp = Time()
        result.by_products = [messages.feature_msg(_as_sensed(f), ident + k + 1, stamp)
                              for k, f in enumerate(end.by_products)]
        if end.feature is not None:
            result.feature = messages.feature_msg(_as_sensed(end.feature), ident, stamp)
        if end.cause:
            handle.abort()
        else:
            handle.succeed()
        return result


def _as_sensed(f):
    """A SensedFeature with the ``points`` april_ros.messages.feature_msg reads."""
    return SimpleNamespace(kind=f.kind, x=f.x, cov=f.cov, points=f.support_points)


class ReplayDriver:
    """The robot's driver and the compliance controller, played from recorded samples.

    ``play(sample)`` publishes one april_sensing.runner.DriverSample as the simulator
    node does (a compliance status first, then the driver state: the six ranges, the tool
    pose, the robot status and the joints, stamped alike) and waits for the sensing
    server's nominal twist of that stamp. SetCompliance calls are taken at once and recorded;
    SetGripper calls are recorded and answered with ``gripper_answer``.

    Attributes
    ----------
    requests : list
        The SetCompliance requests received, in order.
    gripper_requests : list
        The SetGripper requests received, in order.
    gripper_answer : tuple
        ``(success, message)`` SetGripper calls are answered with (taken, by default).
    """

    def __init__(self, node):
        self.node = node
        self.state = node.create_publisher(DriverState, names.DRIVER_STATE, 10)
        self.compliance = node.create_publisher(ComplianceStatus, names.COMPLIANCE_STATUS, 10)
        self.requests = []
        self.twists = {}
        self._arrived = threading.Condition()
        node.create_subscription(TwistStamped, names.NOMINAL_TWIST, self._on_twist, 10)
        node.create_service(SetCompliance, names.SET_COMPLIANCE, self._on_set_compliance)
        self.gripper_requests = []
        self.gripper_answer = (True, "taken")
        node.create_service(SetGripper, names.SET_GRIPPER, self._on_set_gripper)

    def _on_set_compliance(self, request, response):
        self.requests.append(request)
        response.success, response.message = True, "taken"
        return response

    def _on_set_gripper(self, request, response):
        self.gripper_requests.append(request)
        response.success, response.message = self.gripper_answer
        return response

    def _on_twist(self, msg):
        with self._arrived:
            self.twists[messages.nanoseconds(msg.header.stamp)] = messages.twist_array(
                msg.twist)
            self._arrived.notify_all()

    def play(self, sample, timeout: float = 5.0):
        """Publish ``sample``; the nominal twist (6,) the server answered it with, or None
        if none came within ``timeout`` s (the goal ended)."""
        stamp = messages.time_from_nanoseconds(sample.stamp)
        self.compliance.publish(ComplianceStatus(header=Header(stamp=stamp)))
        header = Header(stamp=stamp)
        state = DriverState(
            header=header,
            ranges=RangeSample(header=header, sensors=list(sample.ranges),
                               range=[r.range for r in sample.ranges.values()],
                               variance=[r.variance for r in sample.ranges.values()]),
            tool_pose=messages.pose_from(sample.position, sample.quaternion),
            tool_pose_covariance=np.ravel(sample.pose_covariance),
            robot_state=sample.robot_state, robot_detail=sample.robot_detail,
            joint_position=[float(q) for q in sample.joints],
            gripper_opening=float(sample.opening))
        self.state.publish(state)
        with self._arrived:
            self._arrived.wait_for(lambda: sample.stamp in self.twists, timeout)
            return self.twists.get(sample.stamp)
