"""The Recognize action: sense, over ROS, the features that tell the hypotheses apart.

Run: ``ros2 run april_recognition recognize_server`` (here: ``april run april_recognition
recognize_server``). The choice of what to sense and when to stop is
april_recognition.active.ActiveRecognition, the runner the offline loop
(april_bringup.active) drives too; this node only carries its decisions to the sensing
server as SenseFeature goals and their results back.
"""

import concurrent.futures
import sys
import time

import numpy as np
from action_msgs.msg import GoalStatus
from builtin_interfaces.msg import Duration
from rclpy.action import ActionClient, ActionServer, CancelResponse, GoalResponse
from rclpy.node import Node

import april_spmodel as sp
from april_description import names
from april_description.cell import load_cell
from april_interfaces.action import Recognize, SenseFeature
from april_interfaces.msg import FootprintArray
from april_recognition import active as ac
from april_recognition.conversions import (
    RECOGNIZER_PARAMETERS,
    hypothesis_msg,
    prior_from_msg,
    recognizer_from,
    sensed_from_msg,
)
from april_recognition.sensable import SensingLimits
from april_recognition.sensed import InputError
from april_ros import messages, waits
from april_ros import parameters as params
from april_ros.run_node import run
from april_sensing.conversions import goal_msg
from april_sensing.planning import Settings

#: How often a waiting goal looks again (s, wall).
POLL = 0.05
#: How often the goal looks whether the recognizer's work is done (s, wall).
WORK_POLL = 0.01
#: Hypotheses the feedback carries, best first.
SHOWN = 4


class GoalEndError(Exception):
    """A recognition that cannot go on: ``status`` ("aborted" or "canceled"), why."""

    def __init__(self, status: str, message: str):
        super().__init__(message)
        self.status = status


def feature_text(candidate: ac.Candidate) -> str:
    """``plane face_1 of box``: a candidate in words."""
    return f"{sp.KIND_NAMES[candidate.kind]} {candidate.label} of {candidate.model}"


def hypothesis_msgs(runner: ac.ActiveRecognition, count: int | None = None) -> list:
    """The runner's hypotheses, best first, as messages carrying its probabilities (the
    recognizer's, weighed by the goals that missed and merged per answer)."""
    ids = list(range(1, len(runner.features) + 1))
    out = []
    for h, p in zip(runner.hypotheses[:count], runner.probabilities[:count], strict=True):
        msg = hypothesis_msg(h, ids)
        msg.probability = float(p)
        out.append(msg)
    return out


def _duration(seconds: float) -> Duration:
    return messages.time_from_nanoseconds(int(round(max(seconds, 0.0) * 1e9)))


class RecognizeServerNode(Node):
    """Recognizes and locates one object, choosing and sensing features until one
    hypothesis is left (Sagues & Montano's active sensing; docs/recognition.md).

    Parameters (read-only; ``ros2 param describe`` explains each)
        models_file (string): the model library; empty for april_description's.
        cell_file (string): the cell (the frontal pair's span, the sensing margins);
            empty for the packaged one.
        gate (double, 0-1), max_nulls (integer), support_height (double, m),
            crossing_jump (double, m): the recognizer's, as recognition_node's.
        feature_budget (integer): sensing goals a recognition may send (a goal's own
            budget, when it gives one, replaces it).
        confidence (double, 0-1): a model whose hypotheses are this probable together is
            the one left; a hypothesis this probable, its one place.
        position_precision (double, m), angle_precision (double, rad): the location
            standard deviations asked for (a goal's own, when it gives them).
        standoff (double, m): the sensing goals' standoff.
        sense_timeout (double, s): each sensing goal's timeout (the sensing server's
            time: simulated with the simulator).
        goal_timeout (double, s, wall): the longest a recognition may take, waiting for
            its footprint and the sensing server included (a goal's own timeout replaces
            it).

    Subscribed topics
        /april/vision/footprints (april_interfaces/FootprintArray): the latest is the
            prior of a goal that leaves its own empty (it must hold one footprint).

    Action clients
        /april/sense_feature (april_interfaces/action/SenseFeature): one goal per
            feature chosen, with the hypothesis's predicted location and covariance.

    Actions
        /april/recognize (april_interfaces/action/Recognize): one goal at a time. The
            result succeeds when one hypothesis is left and aborts otherwise, its message
            saying which stop it was (feature budget spent, no sensable feature
            discriminates, no hypothesis) or what failed. Feedback each step: the
            phase, the feature chosen and why, the hypotheses left. A sensing goal that
            finds nothing or cannot run is evidence and the next best feature is tried;
            one that stops the cell (contact, a silent driver or controller) ends the
            recognition. Cancel cancels the sensing goal, which stops the robot.
    """

    def __init__(self, **kwargs):
        super().__init__(names.RECOGNIZE_NODE, **kwargs)
        p = params.declare(self, {
            **RECOGNIZER_PARAMETERS,
            "cell_file": ("", params.plain(params.STRING, "Cell description (sensor "
                                                          "mounts); empty: the packaged "
                                                          "one")),
            "feature_budget": (6, params.integer(1, 50, "Sensing goals a recognition may "
                                                        "send")),
            "confidence": (0.99, params.double(0.5, 0.999999, "Probability at which a "
                                                              "model (its hypotheses "
                                                              "summed) and a place of it "
                                                              "are the one left")),
            "position_precision": (0.01, params.double(1e-4, 0.5, "Largest position "
                                                                  "standard deviation asked "
                                                                  "for, m")),
            "angle_precision": (0.035, params.double(1e-4, 1.0, "Largest angle standard "
                                                                "deviation asked for, rad")),
            "standoff": (0.05, params.double(0.03, 0.09, "Standoff of the sensing goals, "
                                                         "m")),
            "sense_timeout": (120.0, params.double(1.0, 3600.0, "Timeout of each sensing "
                                                                "goal, s")),
            "goal_timeout": (600.0, params.double(1.0, 36000.0, "Longest a recognition may "
                                                                "take, s of wall time")),
        })
        _, self.recognizer, self.support = recognizer_from(p)
        settings = Settings.from_cell(load_cell(p["cell_file"] or None))
        self.limits = SensingLimits.from_settings(settings)
        self.defaults = p
        self.footprints: FootprintArray | None = None
        self.busy = False
        self.sensing = None              # the SenseFeature goal handle in flight
        # The recognizer's work (a second or two) runs beside the executor, so that the
        # nodes sharing it (the cell's one process) keep their pace meanwhile.
        self.worker = concurrent.futures.ThreadPoolExecutor(1, "recognizer")
        self.create_subscription(FootprintArray, names.FOOTPRINTS, self._on_footprints, 10)
        self.sense_client = ActionClient(self, SenseFeature, names.SENSE_FEATURE)
        self.action = ActionServer(self, Recognize, names.RECOGNIZE,
                                   execute_callback=self._execute,
                                   goal_callback=self._on_goal,
                                   cancel_callback=self._on_cancel)

    def _on_footprints(self, msg: FootprintArray) -> None:
        self.footprints = msg

    # -- the action --------------------------------------------------------------------------
    def _on_goal(self, _goal) -> GoalResponse:
        if self.busy:
            self.get_logger().warning("goal rejected: a recognition is running (one at a "
                                      "time; cancel it first)")
            return GoalResponse.REJECT
        self.busy = True
        return GoalResponse.ACCEPT

    def _on_cancel(self, _handle) -> CancelResponse:
        if self.sensing is not None:
            self.sensing.cancel_goal_async()
        return CancelResponse.ACCEPT

    async def _execute(self, handle):
        started = time.monotonic()
        result = Recognize.Result()
        runner = None
        try:
            goal = handle.request
            timeout = messages.seconds(goal.timeout) or self.defaults["goal_timeout"]
            deadline = started + timeout
            prior = await self._prior(handle, goal, deadline, timeout)
            runner = await self._work(self._runner, goal, prior)
            while True:
                decision = await self._work(runner.decide)
                self._feedback(handle, runner, "recognizing")
                if isinstance(decision, ac.Finish):
                    break
                await self._sense(handle, runner, decision.candidate, deadline, timeout,
                                  result)
            result.recognized = decision.recognized
            result.message = decision.message
            status = "succeeded" if decision.recognized else "aborted"
        except GoalEndError as stop:
            status, result.message = stop.status, str(stop)
        finally:
            self.busy = False
            self.sensing = None
        if runner is not None:
            result.hypotheses = hypothesis_msgs(runner)
            result.goals = runner.goals
        result.duration = _duration(time.monotonic() - started)
        {"succeeded": handle.succeed, "canceled": handle.canceled,
         "aborted": handle.abort}[status]()
        if status == "succeeded":       # one call site per severity (rclpy requires it)
            self.get_logger().info(result.message)
        else:
            self.get_logger().warning(result.message)
        return result

    async def _work(self, function, *args):
        """``function(*args)`` on the worker thread, the executor free meanwhile."""
        job = self.worker.submit(function, *args)
        while not job.done():
            await waits.sleep(self, WORK_POLL)
        return job.result()

    def destroy_node(self):
        self.worker.shutdown(wait=True, cancel_futures=True)
        return super().destroy_node()

    def _runner(self, goal, prior) -> ac.ActiveRecognition:
        d = self.defaults
        for name in ("position_precision", "angle_precision"):
            value = getattr(goal, name)
            if not np.isfinite(value) or value < 0.0:
                raise GoalEndError("aborted", f"bad goal: {name} {value} is not a finite "
                                              "value >= 0")
        return ac.ActiveRecognition(
            self.recognizer, self.limits, prior, self.support,
            budget=goal.feature_budget or d["feature_budget"], confidence=d["confidence"],
            position_precision=goal.position_precision or d["position_precision"],
            angle_precision=goal.angle_precision or d["angle_precision"])

    async def _prior(self, handle, goal, deadline: float, timeout: float):
        """The goal's footprint, or the latest the vision published (waited for)."""
        msg = goal.prior
        if np.any(np.asarray(msg.covariance) != 0.0):
            where = "the goal's prior"
        else:
            told = False
            while self.footprints is None:
                if not told:
                    told = True
                    self._feedback(handle, None, f"waiting for {names.FOOTPRINTS}")
                await self._tick(handle, deadline, f"no footprint on {names.FOOTPRINTS} "
                                                   f"within {timeout:g} s")
            seen = self.footprints.footprints
            if len(seen) != 1:
                raise GoalEndError("aborted", f"bad goal: the prior is empty and the vision sees "
                                      f"{len(seen)} footprints; give the goal the one to "
                                      "recognize")
            msg, where = seen[0], f"the footprint on {names.FOOTPRINTS}"
        try:
            return prior_from_msg(msg)
        except (InputError, ValueError) as error:
            raise GoalEndError("aborted", f"bad goal: {where}: {error}") from None

    async def _tick(self, handle, deadline: float, late: str) -> None:
        """Yield for POLL s; GoalEndError on a cancel or past the deadline."""
        if handle.is_cancel_requested:
            raise GoalEndError("canceled", "canceled; robot stopped")
        if time.monotonic() >= deadline:
            raise GoalEndError("aborted", f"timeout: {late}")
        await waits.sleep(self, POLL)

    async def _sense(self, handle, runner, candidate, deadline, timeout, result) -> None:
        """One SenseFeature goal for ``candidate``; its end given to the runner."""
        text = feature_text(candidate)
        told = False
        while not self.sense_client.server_is_ready():
            if not told:
                told = True
                self._feedback(handle, runner, f"waiting for {names.SENSE_FEATURE}")
            await self._tick(handle, deadline, f"no {names.SENSE_FEATURE} server within "
                                               f"{timeout:g} s")
        self._feedback(handle, runner, "sensing", text, candidate.reason)
        msg = goal_msg(candidate.kind, candidate.x, candidate.cov, candidate.length,
                       self.defaults["standoff"], timeout=self.defaults["sense_timeout"])
        sent = await self.sense_client.send_goal_async(msg)
        if not sent.accepted:
            raise GoalEndError("aborted", f"the sensing server rejected the goal for {text} (it "
                                  "runs another goal)")
        self.sensing = sent
        if handle.is_cancel_requested:         # canceled while the goal was being sent
            sent.cancel_goal_async()
        answer = await sent.get_result_async()
        self.sensing = None
        status, sensed = answer.status, answer.result
        if handle.is_cancel_requested:
            raise GoalEndError("canceled", f"canceled while sensing {text}; robot stopped "
                                   f"({sensed.message})")
        if status == GoalStatus.STATUS_CANCELED:
            raise GoalEndError("aborted", f"the sensing goal for {text} was canceled by another "
                                  f"client: {sensed.message}")
        by, main = [], None
        try:
            by = [sensed_from_msg(f) for f in sensed.by_products]
            main = sensed_from_msg(sensed.feature) if sensed.feature.id > 0 else None
        except (InputError, ValueError) as error:
            raise GoalEndError("aborted", f"the sensing server sent a bad feature for {text}: "
                                  f"{error}") from None
        cause = None if status == GoalStatus.STATUS_SUCCEEDED else ac.cause_of(sensed.message)
        ended = await self._work(runner.goal_ended, candidate, cause, by, main)
        result.features += [*sensed.by_products] + ([sensed.feature] if main else [])
        result.goal_outcomes.append(f"{text}: {ended}" + ("" if cause is None else
                                                           f" ({sensed.message})"))
        self.get_logger().info(f"{text}: {ended}; {sensed.message}")
        if ended == ac.FATAL:
            raise GoalEndError("aborted", f"the cell stopped: {sensed.message}")

    def _feedback(self, handle, runner, phase: str, feature: str = "",
                  reason: str = "") -> None:
        fb = Recognize.Feedback(phase=phase, feature=feature, reason=reason)
        if runner is not None:
            fb.features_sensed = len(runner.features)
            fb.goals = runner.goals
            fb.hypotheses_left = len(runner.hypotheses)
            fb.hypotheses = hypothesis_msgs(runner, SHOWN)
        handle.publish_feedback(fb)


def main(args=None) -> int:
    """``ros2 run april_recognition recognize_server``: run the node until Ctrl-C."""
    return run(RecognizeServerNode, "recognize_server", args)


if __name__ == "__main__":
    sys.exit(main())
