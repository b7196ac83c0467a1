"""One recognition, goal by goal: the loop the Recognize server and the offline loop share.

Pure Python (no rclpy). ``RecognitionLoop.next`` asks the recognition
(april_recognition.active.ActiveRecognition) for its next decision and gives either the
sensing goal to send (a ``GoalRequest``) or the ``Finish``; ``ended`` takes how that goal
ended (a ``SensingEnd``: the SenseFeature result's cause, message and features) as
evidence, keeps its record, and after a fatal end (a contact, a silent driver or
controller, a robot that cannot get out of a stop) finishes the recognition. The
Recognize action server (april_recognition.recognize_server) carries the requests to the
sensing server over ROS; the ROS-free loop (april_bringup.active.run_recognition) runs
them on the simulator; so that what a study measures offline is what the server does.
"""

from dataclasses import dataclass

from april_description.parameters import Parameter
from april_recognition import wording
from april_recognition.active import ActiveRecognition, Finish
from april_recognition.evidence import FATAL
from april_recognition.sensable import Candidate
from april_sensing.recovery import START_MOTIONS

#: The settings of the sensing goals a recognition sends (the Recognize server's
#: parameters).
PARAMETERS = {
    "standoff": Parameter(0.05, "Standoff of the sensing goals, m", 0.03, 0.09),
    "sense_timeout": Parameter(120.0, "Timeout of each sensing goal, s (the sensing "
                                      "server's clock: simulated with the simulator)",
                               1.0, 3600.0),
}

@dataclass(frozen=True)
class GoalRequest:
    """The sensing goal to send next: for ``candidate`` (its kind, its frame ``x`` in world
    (m, rad) with its Cov(e), its length), at ``standoff`` (m), within ``timeout`` (s, the
    sensing server's clock)."""

    candidate: Candidate
    standoff: float
    timeout: float

    @property
    def text(self) -> str:
        """``plane face_1 of box``."""
        return wording.feature_text(self.candidate)


@dataclass(frozen=True)
class SensingEnd:
    """How a sensing goal ended, as its result says.

    Attributes
    ----------
    cause : str
        Empty when it succeeded; else its failure's cause (april_sensing.observations).
    message : str
        What happened, in words.
    feature : april_recognition.sensed.SensedFeature or None
        What it sensed last: the feature asked for, or what a failed goal found instead.
    by_products : tuple of SensedFeature
        What it sensed on the way (an edge's face).
    motions : tuple of str
        The motions it ran (april_sensing.motions' names), the last the one it ended in.
    """

    cause: str
    message: str
    feature: object = None
    by_products: tuple = ()
    motions: tuple = ()

    @property
    def moved(self) -> bool:
        """Whether it ended after a motion of its own: one other than those that get the
        robot out of where the goal before left it and set the fingers
        (april_sensing.recovery.START_MOTIONS) had ended."""
        return any(m not in START_MOTIONS for m in self.motions[:-1])


@dataclass(frozen=True)
class GoalRecord:
    """One sensing goal of a recognition: its candidate, how it ended as evidence
    (april_recognition.evidence: sensed, missed, could not run, fatal), the end itself."""

    candidate: Candidate
    status: str
    end: SensingEnd

    @property
    def message(self) -> str:
        return self.end.message

    @property
    def outcome(self) -> str:
        """``plane face_1 of box: sensed``, with the message when it failed."""
        text = f"{wording.feature_text(self.candidate)}: {self.status}"
        return text if not self.end.cause else f"{text} ({self.end.message})"


class RecognitionLoop:
    """Runs one ActiveRecognition goal by goal.

    Parameters
    ----------
    recognition : ActiveRecognition
    standoff : float
        The sensing goals' standoff (m).
    sense_timeout : float
        Each sensing goal's timeout (s, the sensing server's clock).
    """

    def __init__(self, recognition: ActiveRecognition, standoff: float,
                 sense_timeout: float):
        self.recognition = recognition
        self.standoff, self.sense_timeout = float(standoff), float(sense_timeout)
        self.records: list = []
        self.finish: Finish | None = None
        self.pending: GoalRequest | None = None

    def next(self):
        """The next sensing goal to send (``GoalRequest``), or the ``Finish``."""
        if self.finish is not None:
            return self.finish
        if self.pending is not None:
            raise RuntimeError("the goal in flight has not ended")
        decision = self.recognition.decide()
        if isinstance(decision, Finish):
            self.finish = decision
            return decision
        self.pending = GoalRequest(decision.candidate, self.standoff, self.sense_timeout)
        return self.pending

    def ended(self, end: SensingEnd) -> GoalRecord:
        """The goal in flight ended so: its evidence taken, its record kept."""
        if self.pending is None:
            raise RuntimeError("no goal in flight")
        candidate, self.pending = self.pending.candidate, None
        status = self.recognition.goal_ended(candidate, end.cause or None, end.by_products,
                                             end.feature, end.moved)
        record = GoalRecord(candidate, status, end)
        self.records.append(record)
        if status == FATAL:
            self.finish = Finish(False, f"the cell stopped: {end.message}")
        return record
