"""The Recognize and RecognizeScene actions: sense, over ROS, the features that tell the
hypotheses apart, of one object or of every object the vision sees.

Run: ``ros2 run april_recognition recognize_server`` (here: ``april run april_recognition
recognize_server``). The recognition goal by goal is april_recognition.loop.RecognitionLoop
(of one object's april_recognition.active.ActiveRecognition, or of the scene's
april_recognition.scene.SceneRecognition), the loop the offline recognition
(april_bringup.active) drives too; this node only carries its sensing goals to the
sensing server as SenseFeature goals and their ends back, and keeps the goal's deadline
while it waits and while the loop computes. One goal of either action runs at a time:
there is one robot.
"""

import concurrent.futures
import sys
import time

import numpy as np
from action_msgs.msg import GoalInfo, GoalStatus
from action_msgs.srv import CancelGoal
from builtin_interfaces.msg import Time as TimeMsg
from rclpy.action import ActionClient, ActionServer, CancelResponse
from rclpy.node import Node
from std_msgs.msg import String

from april_description import names
from april_description.cell import load_cell
from april_description.parameters import Parameter, documented
from april_interfaces.action import Recognize, RecognizeScene, SenseFeature
from april_interfaces.msg import FootprintArray, ObjectHypothesis, ObjectPoseArray
from april_recognition import active as ac
from april_recognition import loop as lp
from april_recognition import scene as scn
from april_recognition import sensing_goal
from april_recognition.conversions import (
    half_given,
    hypothesis_msgs,
    objects_msg,
    prior_from_msg,
    recognizer_from,
    sensing_end,
)
from april_recognition.evidence import FATAL
from april_recognition.health import recognize_health
from april_recognition.recognizer import PARAMETERS as RECOGNIZER_PARAMETERS
from april_recognition.sensable import Sensable, SensingLimits
from april_recognition.sensed import InputError
from april_ros import actions, messages
from april_ros.actions import ABORTED, CANCELED, SUCCEEDED, Deadline, GoalEndError
from april_ros.diagnostics import Diagnostics
from april_ros.parameters import declare_table
from april_ros.qos import LATCHED
from april_ros.run_node import run
from april_sensing.conversions import goal_msg
from april_sensing.observations import SENSING_SILENT
from april_sensing.planning import Settings

#: Hypotheses the feedback carries, best first.
SHOWN = 4
#: A sensing goal is given at least this long (s), whatever is left of the recognition's.
MIN_SENSING_TIMEOUT = 1.0
#: The node's parameters: the recognizer's, the recognition's, its sensing goals', and
#: the node's own.
PARAMETERS = {
    **RECOGNIZER_PARAMETERS,
    "cell_file": Parameter("", "Cell description (the frontal pair's span, the sensing "
                               "margins); empty: the packaged one"),
    **ac.PARAMETERS,
    **lp.PARAMETERS,
    **scn.PARAMETERS,
    "goal_timeout": Parameter(600.0, "Longest a recognition may take, waiting for its "
                                     "footprint and the sensing server included, s of wall "
                                     "time (a goal's own timeout replaces it)", 1.0, 36000.0),
}


@documented(PARAMETERS)
class RecognizeServerNode(Node):
    """Recognizes and locates one object, or every object of the scene, choosing and
    sensing features until one hypothesis is left of each (Sagues & Montano's active
    sensing; docs/recognition.md).

    Parameters (read-only; ``ros2 param describe`` explains each), from ``PARAMETERS``
{parameters}

    Subscribed topics
        /april/vision/footprints (april_interfaces/FootprintArray): the latest is the
            prior of a goal that leaves its own empty (for Recognize, it must hold one
            footprint).
        /april/cell/stopping (std_msgs/String, transient local): the supervisor of a
            cell in processes (april_bringup.cell) says why the cell stops (a node
            died): the goal in flight ends aborted with that message at once, its
            sensing goal canceled (its server stops the robot).

    Published topics
        /april/objects (april_interfaces/ObjectPoseArray, transient local): a
            RecognizeScene goal's current answer, each object's best hypothesis (name:
            its object's, "footprint 2"), after the hypotheses are formed and after each
            sensing goal.
        /diagnostics (diagnostic_msgs/DiagnosticArray): once a second of wall time, the
            server's health (april_recognition.health: the goal, its objects and their
            hypotheses left, the decisions and their time, the last end;
            docs/diagnostics.md).

    Action clients
        /april/sense_feature (april_interfaces/action/SenseFeature): one goal per
            feature chosen, with the hypothesis's predicted location and covariance; sent
            again when not answered within ACCEPT_WAIT (2 s). Its feedback is the
            server's heartbeat (every SENSE_FEEDBACK_PERIOD at least,
            april_description.names): none for SENSING_SILENCE (3 s of wall time) ends
            the recognition aborted, ``sensing server silent`` (a killed server is seen
            gone by DDS only after its 20 s lease).

    Service clients
        /april/sense_feature/_action/cancel_goal (action_msgs/srv/CancelGoal): every goal
            of the sensing server canceled (a zero goal id), when a goal sent again is
            rejected while the first sending of it is unanswered (its acceptance lost).

    Actions
        /april/recognize (april_interfaces/action/Recognize): one goal at a time. The
            result succeeds when one model is left that the goals do not contradict
            (april_recognition.active) and aborts otherwise, its message saying which
            stop it was (feature budget spent, no sensable feature discriminates, no
            hypothesis, not located, contradicted) or what failed.
            Feedback each step: the phase, the feature chosen and why, the hypotheses left.
            A sensing goal that finds nothing or cannot run is evidence and the next best
            feature is tried; one that stops the cell (contact, a silent driver or
            controller, a failed sensor) ends the recognition. The goal's timeout (wall
            time) is kept while it waits for its footprint or the sensing server, while the
            recognition computes and while a sensing goal runs (sent with what is left of it
            as its timeout, canceled SENSING_GRACE past the deadline;
            april_recognition.sensing_goal): past it, the goal aborts saying what it was
            doing. Cancel cancels the sensing goal, which stops the robot.
        /april/recognize_scene (april_interfaces/action/RecognizeScene): every object of
            the goal's footprints (or of the latest the vision published), with one
            belief over the scene (april_recognition.scene): the next goal chosen across
            the objects, each planned clear of the others, a feature to the object that
            explains it, a footprint no model fits taken for two objects pushed together.
            Succeeds when every object is recognized and aborts otherwise, its message
            and ``object_messages`` saying what became of each ("could not run: out of
            reach", "no model fits footprint 2"). A malformed footprint refuses the
            goal naming it; a sensing goal that stops the cell ends the scene. The
            budget (0: ``feature_budget`` for each object), timeout and cancel as
            Recognize's; feedback names the object being worked on and the hypotheses
            left of each. Only one goal of either action runs at a time.
    """

    def __init__(self, **kwargs):
        super().__init__(names.RECOGNIZE_NODE, **kwargs)
        p = declare_table(self, PARAMETERS)
        _, self.recognizer, self.support = recognizer_from(p)
        settings = Settings.from_cell(load_cell(p["cell_file"] or None))
        self.sensable = Sensable(self.recognizer.models, SensingLimits.from_settings(settings))
        self.defaults = p
        self.footprints: FootprintArray | None = None
        self.gate = actions.SingleGoal(self, "a recognition")
        self.sensing = None              # the SenseFeature goal handle in flight
        # The recognition's computing runs beside the executor, so that the nodes sharing
        # it (the cell's one process) keep their pace meanwhile.
        self.worker = concurrent.futures.ThreadPoolExecutor(1, "recognizer")
        self.create_subscription(FootprintArray, names.FOOTPRINTS, self._on_footprints, 10)
        self.sense_client = ActionClient(self, SenseFeature, names.SENSE_FEATURE)
        # Every goal of the sensing server canceled at once (a zero goal id), for a goal
        # whose acceptance was lost (april_recognition.sensing_goal).
        self.sense_cancel = self.create_client(CancelGoal,
                                               f"{names.SENSE_FEATURE}/_action/cancel_goal")
        self.action = ActionServer(self, Recognize, names.RECOGNIZE,
                                   execute_callback=self._execute,
                                   goal_callback=self.gate.on_goal,
                                   cancel_callback=self._on_cancel)
        self.objects_pub = self.create_publisher(ObjectPoseArray, names.OBJECTS, LATCHED)
        self.scene_action = ActionServer(self, RecognizeScene, names.RECOGNIZE_SCENE,
                                         execute_callback=self._execute_scene,
                                         goal_callback=self.gate.on_goal,
                                         cancel_callback=self._on_cancel)
        # What /diagnostics says: the goal running, its recognition, its decisions.
        self.running, self.recognition = None, None
        self.decision_times: list = []      # wall s of each decision since the last report
        self.decisions, self.last_end, self.faulted = 0, None, False
        self.deadline = None                # the goal in flight's (Deadline.stop ends it)
        self.create_subscription(String, names.CELL_STOPPING, self._on_stopping, LATCHED)
        self.diagnostics = Diagnostics(self, "recognize server", self._health)

    def _health(self, _elapsed: float):
        times, self.decision_times = self.decision_times, []
        return recognize_health(running=self.running, objects=self._objects(),
                                decision_seconds=times, decisions=self.decisions,
                                last_end=self.last_end, faulted=self.faulted)

    def _objects(self) -> list:
        """``(label, hypotheses left, end or None)`` of the recognition's objects."""
        r = self.recognition
        if r is None:
            return []
        if hasattr(r, "objects"):
            return [(o.label, len(o.recognition.hypotheses),
                     None if o.finish is None else o.finish.message) for o in r.objects]
        return [("the object", len(r.hypotheses), None)]

    def _on_footprints(self, msg: FootprintArray) -> None:
        self.footprints = msg

    def _on_stopping(self, msg: String) -> None:
        why = f"the cell is stopping: {msg.data}"
        self.get_logger().error(why)
        if self.deadline is not None:
            self.deadline.stop(why)
            self.faulted = True                 # a fault of the cell: a node died
            if self.sensing is not None:
                self.sensing.cancel_goal_async()

    def destroy_node(self):
        self.worker.shutdown(wait=True, cancel_futures=True)
        return super().destroy_node()

    # -- the action --------------------------------------------------------------------------
    def _on_cancel(self, _handle) -> CancelResponse:
        if self.sensing is not None:
            self.sensing.cancel_goal_async()
        return CancelResponse.ACCEPT

    async def _serve(self, handle, what: str, result, start, fill, **steps):
        """One goal of either action: ``start(handle, goal, deadline)`` makes its loop
        (waiting for what it needs), which runs goal by goal into ``result``
        (``_steps``, with ``steps``); ``fill(result, recognition, finish)`` completes the
        result however it ended (``finish`` None after an abort or a cancel). ``what``
        names the action, for /diagnostics."""
        goal = handle.request
        asked = messages.seconds(goal.timeout)
        deadline = Deadline(max(asked, 0.0) or self.defaults["goal_timeout"])
        self.deadline = deadline
        loop, step = None, None
        self.running, self.recognition, self.faulted = what, None, False
        try:
            if asked < 0.0:
                raise GoalEndError(ABORTED, f"bad goal: timeout {asked:g} s is negative (0: "
                                            "the server's goal_timeout)")
            loop = await start(handle, goal, deadline)
            self.recognition = loop.recognition
            step = await self._steps(handle, deadline, loop, result, **steps)
            result.message = step.message
            status = SUCCEEDED if step.recognized else ABORTED
        except GoalEndError as stop:
            status, result.message = stop.status, str(stop)
            self.faulted = self.faulted or stop.cause == SENSING_SILENT   # a node gone
        finally:
            self.gate.release()
            self.sensing = None
            self.running = None
            self.deadline = None
        self.last_end = (status == SUCCEEDED, result.message)
        if loop is not None:
            fill(result, loop.recognition, step)
        result.duration = actions.duration(deadline.elapsed)
        actions.end_goal(handle, status)
        actions.log_end(self.get_logger(), status, result.message)
        return result

    async def _execute(self, handle):
        async def start(handle, goal, deadline):
            prior = await self._prior(handle, goal, deadline)
            return await self._work(handle, deadline, "forming the hypotheses from the "
                                                      "footprint", self._loop, goal, prior)

        def fill(result, runner, finish):
            result.recognized = finish is not None and finish.recognized
            result.hypotheses = hypothesis_msgs(runner)
            result.goals = runner.goals

        return await self._serve(handle, "recognize", Recognize.Result(), start, fill,
                                 feedback=self._feedback)

    async def _steps(self, handle, deadline, loop, result, feedback, named=None,
                     after=None):
        """Run ``loop`` goal by goal until it finishes; its Finish. Each goal's features
        and outcome (``named(recognition)``, the object it was for, before it) go into
        ``result``; ``feedback(handle, recognition, phase, feature, reason)``;
        ``after(recognition)`` after each goal."""
        while True:
            began = time.monotonic()
            step = await self._work(handle, deadline, "choosing the next feature",
                                    loop.next)
            self.decision_times.append(time.monotonic() - began)
            self.decisions += 1
            feedback(handle, loop.recognition, "recognizing")
            if isinstance(step, ac.Finish):
                return step
            who = "" if named is None else f"{named(loop.recognition)}: "
            end, sent_back = await self._sense(handle, deadline, loop.recognition, step,
                                               feedback)
            record = await self._work(handle, deadline, "taking the sensing goal's "
                                                        f"end ({step.text})",
                                      loop.ended, end)
            result.features += sent_back
            result.goal_outcomes.append(who + record.outcome)
            self.faulted = self.faulted or record.status == FATAL
            self.get_logger().info(f"{who}{step.text}: {record.status}; {end.message}")
            if after is not None:
                after(loop.recognition)

    async def _work(self, handle, deadline, doing: str, function, *args):
        """``function(*args)`` off the executor, within the goal's deadline."""
        return await actions.off_executor(self, self.worker, handle, deadline, doing,
                                          function, *args)

    def _settings(self, goal) -> dict:
        """The recognition's settings for ``goal``: its precisions (checked; 0 for the
        defaults) and the node's confidence, miss rate, choice, cost and what the
        precision is judged from."""
        d = self.defaults
        for name in ("position_precision", "angle_precision"):
            value = getattr(goal, name)
            if not np.isfinite(value) or value < 0.0:
                raise GoalEndError(ABORTED, f"bad goal: {name} {value} is not a finite "
                                            "value >= 0")
        return {"confidence": d["confidence"],
                "position_precision": goal.position_precision or d["position_precision"],
                "angle_precision": goal.angle_precision or d["angle_precision"],
                "miss_rate": d["miss_rate"], "choice": d["choice"], "cost": d["cost"],
                "precision_from": d["precision_from"]}

    def _loop(self, goal, prior) -> lp.RecognitionLoop:
        d = self.defaults
        runner = ac.ActiveRecognition(self.recognizer, self.sensable, prior, self.support,
                                      budget=goal.feature_budget or d["feature_budget"],
                                      **self._settings(goal))
        return lp.RecognitionLoop(runner, d["standoff"], d["sense_timeout"])

    async def _prior(self, handle, goal, deadline: Deadline):
        """The goal's footprint, or the latest the vision published (waited for)."""
        msg = goal.prior
        if np.any(np.asarray(msg.covariance) != 0.0):
            where = "the goal's prior"
        else:
            given = half_given(msg)
            if given:           # a prior half given: a client's mistake, not "none"
                raise GoalEndError(ABORTED, f"bad goal: prior.{given} is "
                                            f"{getattr(msg, given)} but prior.covariance "
                                            "is all zero (no prior); give its covariance, or "
                                            "leave the prior empty for the vision's")
            await actions.wait_until(
                self, handle, lambda: self.footprints is not None, deadline,
                f"a footprint on {names.FOOTPRINTS}",
                on_wait=lambda text: self._feedback(handle, None, text))
            seen = self.footprints.footprints
            if len(seen) != 1:
                raise GoalEndError(ABORTED, f"bad goal: the prior is empty and the vision "
                                            f"sees {len(seen)} footprints; give the goal the "
                                            f"one to recognize, or send the scene to "
                                            f"{names.RECOGNIZE_SCENE}")
            msg, where = seen[0], f"the footprint on {names.FOOTPRINTS}"
        try:
            return prior_from_msg(msg)
        except (InputError, ValueError) as error:
            raise GoalEndError(ABORTED, f"bad goal: {where}: {error}") from None

    async def _sense(self, handle, deadline, runner, request: lp.GoalRequest,
                     feedback) -> tuple:
        """One SenseFeature goal for ``request``: how it ended, and the features of its
        result as the sensing server sent them, ``(SensingEnd, [Feature, ...])``."""
        text = request.text
        await actions.wait_until(
            self, handle, self.sense_client.server_is_ready, deadline,
            f"the {names.SENSE_FEATURE} server",
            on_wait=lambda wait: feedback(handle, runner, wait))
        c = request.candidate
        feedback(handle, runner, "sensing", text, c.reason)
        # The sensing goal ends by itself within what is left of this goal's time (its
        # server stops the robot), and is canceled if it does not (a server that does
        # not keep it).
        left = max(deadline.at - time.monotonic(), MIN_SENSING_TIMEOUT)
        msg = goal_msg(c.kind, c.x, c.cov, c.length, request.standoff,
                       timeout=min(request.timeout, left), opening=c.opening, width=c.width)
        answer = await sensing_goal.run(self, self.sense_client, handle, deadline, msg, text,
                                        self._track, self._cancel_all_sensing)
        status, sensed = answer.status, answer.result
        if handle.is_cancel_requested:
            raise GoalEndError(CANCELED, f"canceled while sensing {text}; robot stopped "
                                         f"({sensed.message})")
        if status == GoalStatus.STATUS_CANCELED:
            raise GoalEndError(ABORTED, f"the sensing goal for {text} was canceled by "
                                        f"another client: {sensed.message}")
        try:
            end = sensing_end(sensed, status)
        except (InputError, ValueError) as error:
            raise GoalEndError(ABORTED, f"the sensing server sent a bad feature for {text}: "
                                        f"{error}") from None
        return end, [*sensed.by_products] + ([sensed.feature] if end.feature else [])

    def _cancel_all_sensing(self):
        """Cancel every goal the sensing server runs (a zero goal id, the latest stamp);
        the call's future."""
        return self.sense_cancel.call_async(CancelGoal.Request(
            goal_info=GoalInfo(stamp=TimeMsg(sec=2**31 - 1))))

    def _track(self, sent) -> None:
        """The SenseFeature goal in flight (None: none), which a cancel cancels."""
        self.sensing = sent

    def _feedback(self, handle, runner, phase: str, feature: str = "",
                  reason: str = "") -> None:
        fb = Recognize.Feedback(phase=phase, feature=feature, reason=reason)
        if runner is not None:
            fb.features_sensed = len(runner.features)
            fb.goals = runner.goals
            fb.hypotheses_left = len(runner.hypotheses)
            fb.hypotheses = hypothesis_msgs(runner, SHOWN)
        handle.publish_feedback(fb)

    # -- the scene -------------------------------------------------------------------------
    async def _execute_scene(self, handle):
        async def start(handle, goal, deadline):
            footprints = await self._scene_footprints(handle, goal, deadline)
            loop = await self._work(handle, deadline, "forming the hypotheses from the "
                                                      "footprints", self._scene_loop, goal,
                                    footprints)
            self._publish_objects(loop.recognition)
            return loop

        def fill(result, scene, _finish):
            self._publish_objects(scene)
            for o in scene.objects:
                result.objects.append(ObjectHypothesis() if o.best is None
                                      else hypothesis_msgs(o.recognition, 1)[0])
                result.object_names.append(o.label)
                result.recognized.append(o.recognized)
                result.object_messages.append(o.finish.message if o.finish is not None else
                                              f"not finished: {result.message}")
            result.goals = scene.goals

        return await self._serve(
            handle, "recognize scene", RecognizeScene.Result(), start, fill,
            feedback=self._scene_feedback,
            named=lambda scene: scene.objects[scene.history[-1][0]].label,
            after=self._publish_objects)

    def _scene_loop(self, goal, footprints) -> lp.RecognitionLoop:
        d = self.defaults
        scene = scn.SceneRecognition(
            self.recognizer, self.sensable, footprints, self.support, d["standoff"],
            goal.feature_budget or None, d["feature_budget"],
            resolution=d["vision_resolution"], clearance=d["neighbour_clearance"],
            **self._settings(goal))
        return lp.RecognitionLoop(scene, d["standoff"], d["sense_timeout"])

    async def _scene_footprints(self, handle, goal, deadline: Deadline) -> list:
        """The goal's footprints, or the latest the vision published (waited for)."""
        given = list(goal.footprints)
        where = "footprints"
        if not given:
            await actions.wait_until(
                self, handle, lambda: self.footprints is not None, deadline,
                f"the footprints on {names.FOOTPRINTS}",
                on_wait=lambda text: self._scene_feedback(handle, None, text))
            given, where = list(self.footprints.footprints), f"{names.FOOTPRINTS}"
            if not given:
                raise GoalEndError(ABORTED, f"bad goal: the footprints are empty and the "
                                            f"vision on {names.FOOTPRINTS} sees none")
        if len(given) > scn.MAX_FOOTPRINTS:
            raise GoalEndError(ABORTED, f"bad goal: {where}: {len(given)} footprints, more "
                                        f"than a scene takes ({scn.MAX_FOOTPRINTS})")
        out = []
        for i, msg in enumerate(given):
            try:
                out.append(prior_from_msg(msg))
            except (InputError, ValueError) as error:
                raise GoalEndError(ABORTED, f"bad goal: {where}[{i}]: {error}") from None
        return out

    def _publish_objects(self, scene) -> None:
        self.objects_pub.publish(objects_msg(scene, self.get_clock().now().to_msg()))

    def _scene_feedback(self, handle, scene, phase: str, feature: str = "",
                        reason: str = "") -> None:
        fb = RecognizeScene.Feedback(phase=phase, feature=feature, reason=reason)
        if scene is not None:
            if scene.pending is not None:
                fb.object = scene.objects[scene.pending].label
            fb.goals = scene.goals
            fb.object_names = [o.label for o in scene.objects]
            fb.hypotheses_left = [len(o.recognition.hypotheses) for o in scene.objects]
        handle.publish_feedback(fb)


def main(args=None) -> int:
    """``ros2 run april_recognition recognize_server``: run the node until Ctrl-C."""
    return run(RecognizeServerNode, "recognize_server", args)


if __name__ == "__main__":
    sys.exit(main())
