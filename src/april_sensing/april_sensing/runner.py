"""One sensing goal, sample by sample: the loop the node and the offline harness share.

Pure Python (no rclpy, no pybullet). What the driver said at one stamp goes in (a
``DriverSample``: the tool pose as it reports it, with its ROS covariance, the readings,
the robot's state, the joints); what to do comes out (a ``Step``: the nominal twist for
that stamp, a SetCompliance request when the compliance a motion needs changes, and at
the end how the goal ended). The ROS node (april_sensing.sensing_node) and the ROS-free
loop (april_bringup.offline) both drive a ``GoalRunner``, so what a Monte Carlo measures
offline is what the node does.

The compliance handshake
    A command whose compliance differs from the one in force is not sent: its step asks
    for the new compliance (``Step.request``) and holds the robot still (a zero twist).
    The next sample that comes before ``compliance_answered`` says the controller took it
    waits, and is taken when the answer comes (the latest one, if several came). So the
    compliance acts from the first sample stepped after the request, whatever the
    transport's delays: the controller computed its correction of the requesting sample
    with the compliance in force before. A refused or failed request ends the goal
    (controller silent).

Faults
    A driver sample that is not one (a NaN, a pose covariance that is not symmetric
    positive semi-definite, a quaternion that is not of unit norm) ends the goal as
    ``robot stopped``; the robot's state (april_description.robot_states) becomes the
    observation's fault, which the sequencer turns into ``contact`` or ``robot stopped``.
    Every end asks the shell to stop the robot: a zero nominal twist, and the compliance
    off if it was on or asked for.

Frames and units: the tool pose is the tool frame in ``world`` (m, unit quaternion
``(qx, qy, qz, qw)``), its covariance the ROS one (6x6 over x, y, z and rotations about
world X, Y, Z; m^2, m rad, rad^2); twists in the tool frame (m/s, rad/s); times in s.
"""

from dataclasses import dataclass

import numpy as np

import april_spmodel as sp
from april_description import robot_states
from april_sensing.observations import (
    CONTROLLER_SILENT,
    ESTIMATE_FAILED,
    ROBOT_STOPPED,
    STOP,
    Command,
    Compliance,
    Observation,
    SensingError,
    same_compliance,
)
from april_sensing.strategies import Outcome, Sequencer

SUCCEEDED, ABORTED, CANCELED = "succeeded", "aborted", "canceled"


@dataclass(frozen=True)
class DriverSample:
    """What the robot's driver said at one stamp, as its messages carry it.

    Attributes
    ----------
    stamp : int
        The stamp (ns): the same integer over ROS and offline, so that both see the same
        times to the last bit.
    position : array_like, shape (3,)
        The reported tool origin in world (m).
    quaternion : array_like, shape (4,)
        The reported tool orientation ``(qx, qy, qz, qw)``.
    pose_covariance : array_like, shape (36,) or (6, 6)
        Its ROS covariance, world axes (geometry_msgs/PoseWithCovariance).
    ranges : dict
        ``sensor name -> motions.Reading`` (m, REP 117; variance m^2).
    robot_state : int
        april_description.robot_states (RobotStatus.state).
    robot_detail : str
        RobotStatus.detail.
    joints : ndarray, shape (6,), or None
        Joint positions (rad), None if the driver did not give all six.
    compliance_time : float or None
        Stamp (s) of the compliance controller's latest status, None if none came.
    """

    stamp: int
    position: np.ndarray
    quaternion: np.ndarray
    pose_covariance: np.ndarray
    ranges: dict
    robot_state: int
    robot_detail: str = ""
    joints: np.ndarray | None = None
    compliance_time: float | None = None

    @property
    def time(self) -> float:
        """The stamp in s (correctly rounded)."""
        return self.stamp / 1e9


def observation(sample: DriverSample) -> Observation:
    """The sequencer's view of a driver sample.

    Raises
    ------
    ValueError
        The pose is not one (NaN, not a unit quaternion, a covariance that is not PSD).
    """
    cov = np.asarray(sample.pose_covariance, dtype=float)
    tool, tool_cov = sp.from_pose_with_covariance(sample.position, sample.quaternion,
                                                  cov.reshape(6, 6) if cov.size == 36 else cov)
    return Observation(
        time=sample.time, tool=tool, tool_cov=tool_cov, ranges=dict(sample.ranges),
        robot_fault=robot_states.fault(sample.robot_state, sample.robot_detail),
        contact=sample.robot_state == robot_states.CONTACT,
        compliance_time=sample.compliance_time, joints=sample.joints)


@dataclass(frozen=True)
class Request:
    """A SetCompliance call to make: ``compliance`` None asks for compliance off."""

    compliance: Compliance | None


@dataclass(frozen=True)
class Ending:
    """How a goal ended.

    Attributes
    ----------
    status : str
        SUCCEEDED, ABORTED or CANCELED.
    cause : str
        Why an abort ended it (one of april_sensing.motions' causes), ``"canceled"``, or
        ``""`` for a success.
    detail : str
        What happened, in words.
    outcome : strategies.Outcome or None
        The feature (a sensed feature that failed a gate is kept here too).
    disable_compliance : bool
        Whether the shell is to switch the compliance off (it was on, or asked for).
    """

    status: str
    cause: str
    detail: str
    outcome: Outcome | None = None
    disable_compliance: bool = False

    @property
    def message(self) -> str:
        """The result's message: ``"<cause>: <detail>"`` (the detail alone for a success)."""
        return f"{self.cause}: {self.detail}" if self.cause else self.detail


@dataclass(frozen=True)
class Step:
    """What to do for one sample.

    Attributes
    ----------
    stamp : int or None
        The sample this answers (ns): publish the twist with this stamp; None for an end
        that no sample caused (a cancel, a watchdog).
    twist : ndarray, shape (6,), or None
        The nominal twist (tool frame; m/s, rad/s); None: nothing to send yet.
    request : Request or None
        A SetCompliance call to make now.
    command : motions.Command or None
        The command the twist comes from (phase and motion, for feedback).
    ending : Ending or None
        The goal ended: stop the robot (a zero nominal twist, the compliance off if
        ``ending.disable_compliance``) and report.
    """

    stamp: int | None
    twist: np.ndarray | None = None
    request: Request | None = None
    command: Command | None = None
    ending: Ending | None = None


class GoalRunner:
    """Runs one goal's Sequencer over driver samples, with the compliance handshake.

    Parameters
    ----------
    sequencer : strategies.Sequencer
        Not started.
    """

    def __init__(self, sequencer: Sequencer):
        self.sequencer = sequencer
        self.applied: Compliance | None = None      # the compliance in force; None: off
        self.asking = False                          # a request is in flight
        self.asked: Compliance | None = None         # what it asks for
        self.deferred: DriverSample | None = None    # a sample that came meanwhile
        self.just_applied = False
        self.ending: Ending | None = None
        self.samples = 0

    @property
    def waiting(self) -> bool:
        """Whether a SetCompliance answer is awaited."""
        return self.asking

    def on_sample(self, sample: DriverSample) -> Step:
        """One driver sample; the step to take for it."""
        if self.ending is not None:
            return Step(sample.stamp, ending=self.ending)
        if self.asking:
            self.deferred = sample
            return Step(sample.stamp)
        self.samples += 1
        try:
            obs = observation(sample)
        except ValueError as error:
            return self._end(sample.stamp, ABORTED, ROBOT_STOPPED, "the driver sent a bad "
                             f"observation ({error}); robot stopped")
        try:
            if self.just_applied:
                self.sequencer.compliance_applied(obs)
                self.just_applied = False
            if self.sequencer.command is None:
                result = self.sequencer.start(obs)
            else:
                result = self.sequencer.step(obs)
        except SensingError as error:       # a FusionError keeps the feature it sensed
            return self._end(sample.stamp, ABORTED, error.cause, error.detail,
                             getattr(error, "outcome", None))
        except ValueError as error:          # the estimate could not be computed
            return self._end(sample.stamp, ABORTED, ESTIMATE_FAILED, str(error))
        if isinstance(result, Outcome):
            return self._end(sample.stamp, SUCCEEDED, "", result.message, result)
        if not same_compliance(result.compliance, self.applied):
            self.asking, self.asked = True, result.compliance
            return Step(sample.stamp, twist=STOP, request=Request(result.compliance),
                        command=result)
        return Step(sample.stamp, twist=result.twist, command=result)

    def compliance_answered(self, success: bool, message: str = "") -> list:
        """The controller's answer to the request in flight; the steps it releases (that
        of the sample that waited for it, if one did)."""
        if not self.asking or self.ending is not None:
            return []
        deferred = self.deferred
        if not success:
            why = message or "no answer"
            stamp = None if deferred is None else deferred.stamp
            return [self._end(stamp, ABORTED, CONTROLLER_SILENT, f"SetCompliance failed: {why}")]
        self.asking, self.deferred = False, None
        self.applied, self.just_applied = self.asked, True
        return [] if deferred is None else [self.on_sample(deferred)]

    def cancel(self) -> Ending:
        """End the goal at the client's request."""
        return self._end(None, CANCELED, "canceled", "robot stopped").ending

    def abort(self, cause: str, detail: str) -> Ending:
        """End the goal for a fault the shell saw (a silent driver, an unanswered call)."""
        return self._end(None, ABORTED, cause, detail).ending

    def _end(self, stamp, status: str, cause: str, detail: str, outcome=None) -> Step:
        if self.ending is None:
            asking = self.asking and self.asked is not None
            self.ending = Ending(status, cause, detail, outcome,
                                 disable_compliance=self.applied is not None or asking)
            self.asking, self.deferred = False, None
        return Step(stamp, ending=self.ending)
