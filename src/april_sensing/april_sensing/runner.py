"""One sensing goal, sample by sample: the loop the node and the offline harness share, in
its two halves.

Pure Python (no rclpy, no pybullet).

``Sequencer``
    Runs the goal's strategy (april_sensing.strategies.strategy) over observations: an
    ``Observation`` in, the next ``Command`` out, until the feature is sensed. It checks
    every observation for a contact, a stopped robot, a failed sensor
    (april_sensing.sensor_watch), the goal's timeout and a silent compliance controller,
    gates the sensed feature against the hypothesis, fuses it with a previous estimate by
    the EKF, and makes the ``Outcome``; a gate that fails raises a ``FusionError``, which
    keeps the feature.
``GoalRunner``
    Drives a Sequencer over what the driver said at one stamp (a ``DriverSample``: the
    tool pose as it reports it, with its ROS covariance, the readings, the robot's state,
    the joints); what to do comes out (a ``Step``: the nominal twist for that stamp, a
    SetCompliance request when the compliance a motion needs changes, and at the end how
    the goal ended). The ROS node (april_sensing.sensing_node) and the ROS-free loop
    (april_bringup.offline) both drive a ``GoalRunner``, so what a Monte Carlo measures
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

The gripper handshake
    The same for a command that needs an opening other than the one last asked
    (``Command.opening``): its step asks the driver for it (``Step.gripper``, a
    SetGripper call) with a zero twist, and the next sample waits for
    ``gripper_answered``. The fingers then move while the strategy's "opening" motion
    holds the robot still and watches the driver's opening. A refusal (a finger would
    touch something) ends the goal as ``obstacle``, the robot not moved.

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
from april_sensing.goals import Feature, Goal, Outcome
from april_sensing.motions import Run
from april_sensing.observations import (
    CONTACT,
    CONTROLLER_SILENT,
    ESTIMATE_FAILED,
    INCONSISTENT,
    NOT_FOUND,
    OBSTACLE,
    ROBOT_STOPPED,
    SENSOR_FAULT,
    STOP,
    TIMEOUT,
    Command,
    Compliance,
    Observation,
    SensingError,
    same_compliance,
)
from april_sensing.planning import FUSION_GATE, Settings
from april_sensing.recovery import LEAVING, LEAVING_LIMITS
from april_sensing.sensor_watch import SensorWatch
from april_sensing.strategies import strategy
from april_spmodel import chi2

#: How a goal ends (the words of april_ros.actions' statuses).
SUCCEEDED, ABORTED, CANCELED = "succeeded", "aborted", "canceled"


# -- the sequencer: one goal's strategy, an observation in, a command out ------------------

class Sequencer:
    """One goal, sample by sample.

    ``start(obs)`` gives the first command; each ``step(obs)`` the next, until it returns
    an ``Outcome``. It raises ``SensingError`` for a contact, a robot that stopped, a goal
    past its timeout, a silent compliance controller, and whatever the motions find.

    Parameters
    ----------
    goal : Goal
    settings : Settings
        The server's; the goal's motions are made with them at the goal's opening
        (``Settings.at_opening``), which ``settings`` then is.
    watch : april_sensing.sensor_watch.SensorWatch, optional
        The sensors' judge, kept across goals by whoever runs them (a sensor fails over
        several goals); a new one when not given.
    """

    def __init__(self, goal: Goal, settings: Settings, watch: SensorWatch | None = None):
        if goal.opening is not None:
            settings = settings.at_opening(goal.opening)
        self.goal, self.settings = goal, settings
        self.watch = SensorWatch() if watch is None else watch
        self.run = None
        self.generator = None
        self.command: Command | None = None
        self.start_time = None
        self.compliance_since = None

    @property
    def timeout(self) -> float:
        return self.goal.timeout or self.settings.goal_timeout

    @property
    def motions(self) -> tuple:
        return tuple(self.run.motions) if self.run else ()

    def start(self, obs: Observation) -> Command:
        self.start_time = obs.time
        self.run = Run(self.settings, obs, self.goal.speed_limit)
        self.generator = strategy(self.run, self.goal)
        self._check(obs, starting=True)
        self.command = next(self.generator)
        return self.command

    def step(self, obs: Observation):
        """The next command, or the ``Outcome`` when the feature is sensed."""
        self._check(obs)
        try:
            self.command = self.generator.send(obs)
        except StopIteration as done:
            return self._finish(done.value)
        return self.command

    def compliance_applied(self, obs: Observation) -> None:
        """Tell the sequencer the controller took the current command's compliance."""
        self.compliance_since = obs.time

    def _check(self, obs: Observation, starting: bool = False) -> None:
        if obs.contact:
            raise SensingError(CONTACT, obs.robot_fault or "the robot touched something")
        # A robot an earlier goal left stopped at a singularity or a joint limit reports
        # it until the motion out of it (leave_singularity, leave_joint_limits) moves it:
        # not this goal's fault.
        leaving = bool(self.run and self.run.motions[-1:] in ([LEAVING], [LEAVING_LIMITS]))
        if obs.robot_fault and not starting and not leaving:
            raise SensingError(ROBOT_STOPPED, obs.robot_fault)
        failed = self.watch.update(obs.time, obs.tool[:3], obs.ranges)
        if failed:
            raise SensingError(SENSOR_FAULT, failed)
        elapsed = obs.time - self.start_time
        if elapsed > self.timeout:
            raise SensingError(TIMEOUT, f"the goal took longer than {self.timeout:g} s")
        command = self.command
        if command is not None and command.compliance is not None:
            since = self.compliance_since if self.compliance_since is not None else obs.time
            last = obs.compliance_time
            limit = self.settings.controller_timeout
            if obs.time - since > limit and (last is None or obs.time - last > limit):
                age = "none came" if last is None else f"the last is {obs.time - last:.2f} s old"
                raise SensingError(CONTROLLER_SILENT, "no compliance status for "
                                   f"{limit:g} s while the motion needs compliance ({age})")

    def _finish(self, observed: Feature) -> Outcome:
        by_products = tuple(f for f in self.run.features if f is not observed)
        goal = self.goal
        self._check_hypothesis(observed, by_products)
        if goal.previous is None:
            return Outcome(observed, by_products, self.motions,
                           f"{sp.KIND_NAMES[goal.kind]} sensed with {len(self.motions)} motions")
        x_prev, cov_prev = goal.previous
        try:
            fusion = sp.ekf_fuse(goal.kind, x_prev, cov_prev, observed.x, observed.cov)
        except ValueError as error:
            raise FusionError(observed, by_products, self.motions, str(error)) from None
        gate = chi2.ppf(FUSION_GATE, fusion.dof)
        if fusion.mahalanobis2 > gate:
            raise FusionError(observed, by_products, self.motions,
                              f"squared Mahalanobis distance {fusion.mahalanobis2:.1f} "
                              f"over the {FUSION_GATE:.1%} gate {gate:.1f} "
                              f"({fusion.dof} dof); the observation is returned unfused")
        fused = Feature(goal.kind, fusion.x, fusion.cov, observed.points)
        return Outcome(fused, by_products, self.motions,
                       f"{sp.KIND_NAMES[goal.kind]} sensed with {len(self.motions)} motions and "
                       f"fused with the previous estimate (squared Mahalanobis distance "
                       f"{fusion.mahalanobis2:.2f}, {fusion.dof} dof)", observed)

    def _check_hypothesis(self, observed: Feature, by_products) -> None:
        """NOT_FOUND when the sensed feature is not the hypothesized one: its bound
        components farther from the hypothesis than the gate allows, given both
        covariances (skipped when the goal gave no covariance for them)."""
        goal, kind = self.goal, self.goal.kind
        d2 = float(sp.hypothesis_distances(
            kind, np.asarray(goal.hypothesis)[None], np.asarray(goal.hypothesis_cov)[None],
            np.asarray(observed.x)[None], np.asarray(observed.cov)[None])[0])
        gate = chi2.ppf(FUSION_GATE, len(sp.BOUND_COMPONENTS[kind]))
        if d2 > gate:
            raise FusionError(observed, by_products, self.motions,
                              f"the {sp.KIND_NAMES[kind]} sensed is not the one hypothesized: "
                              f"squared Mahalanobis distance {d2:.1f} over the "
                              f"{FUSION_GATE:.1%} gate {gate:.1f} (another surface?); the "
                              "sensed feature is returned", cause=NOT_FOUND)


class FusionError(SensingError):
    """A sensed feature that fails a gate: against the hypothesis (cause NOT_FOUND: it is
    not the feature hypothesized) or against the previous estimate (cause INCONSISTENT:
    they are not the same feature). The feature is kept, unfused, in ``outcome``."""

    def __init__(self, observed: Feature, by_products, motions, message: str,
                 cause: str = INCONSISTENT):
        super().__init__(cause, message)
        self.outcome = Outcome(observed, tuple(by_products), tuple(motions),
                               f"{cause}: {message}", observed)


# -- the runner: a driver sample in, a step out --------------------------------------------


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
        ``sensor name -> observations.Reading`` (m, REP 117; variance m^2).
    robot_state : int
        april_description.robot_states (RobotStatus.state).
    robot_detail : str
        RobotStatus.detail.
    joints : ndarray, shape (6,), or None
        Joint positions (rad), None if the driver did not give all six.
    compliance_time : float or None
        Stamp (s) of the compliance controller's latest status, None if none came.
    opening : float or None
        The gripper's opening (m, DriverState.gripper_opening), None if not given.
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
    opening: float | None = None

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
        compliance_time=sample.compliance_time, joints=sample.joints,
        opening=None if sample.opening is None else float(sample.opening))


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
        Why an abort ended it (one of april_sensing.observations' causes), ``"canceled"``, or
        ``""`` for a success.
    detail : str
        What happened, in words.
    outcome : april_sensing.goals.Outcome or None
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
    gripper : float or None
        A SetGripper call to make now: the opening (m).
    command : observations.Command or None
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
    gripper: float | None = None


#: What a GoalRunner waits for the answer of.
COMPLIANCE_CALL, GRIPPER_CALL = "SetCompliance", "SetGripper"


class GoalRunner:
    """Runs one goal's Sequencer over driver samples, with the compliance handshake.

    Parameters
    ----------
    sequencer : Sequencer
        Not started.
    """

    def __init__(self, sequencer: Sequencer):
        self.sequencer = sequencer
        self.applied: Compliance | None = None      # the compliance in force; None: off
        self.asking = False                          # a request is in flight
        self.asking_for = COMPLIANCE_CALL            # which call it is
        self.asked: Compliance | None = None         # what a SetCompliance asks for
        self.opening: float | None = None            # the opening last accepted
        self.asked_opening: float | None = None      # what a SetGripper asks for
        self.deferred: DriverSample | None = None    # a sample that came meanwhile
        self.just_applied = False
        self.ending: Ending | None = None
        self.samples = 0

    @property
    def waiting(self) -> bool:
        """Whether an answer (SetCompliance or SetGripper: ``asking_for``) is awaited."""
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
            self.asking, self.asking_for, self.asked = True, COMPLIANCE_CALL, result.compliance
            return Step(sample.stamp, twist=STOP, request=Request(result.compliance),
                        command=result)
        if result.opening is not None and result.opening != self.opening:
            self.asking, self.asking_for = True, GRIPPER_CALL
            self.asked_opening = float(result.opening)
            return Step(sample.stamp, twist=STOP, gripper=self.asked_opening, command=result)
        return Step(sample.stamp, twist=result.twist, command=result)

    def compliance_answered(self, success: bool, message: str = "") -> list:
        """The controller's answer to the request in flight; the steps it releases (that
        of the sample that waited for it, if one did)."""
        if not self.asking or self.asking_for != COMPLIANCE_CALL or self.ending is not None:
            return []
        deferred = self.deferred
        if not success:
            why = message or "no answer"
            stamp = None if deferred is None else deferred.stamp
            return [self._end(stamp, ABORTED, CONTROLLER_SILENT, f"SetCompliance failed: {why}")]
        self.asking, self.deferred = False, None
        self.applied, self.just_applied = self.asked, True
        return [] if deferred is None else [self.on_sample(deferred)]

    def gripper_answered(self, success: bool, message: str = "") -> list:
        """The driver's answer to the SetGripper call in flight; the steps it releases
        (that of the sample that waited for it, if one did). A refusal ends the goal:
        OBSTACLE (the driver refuses an opening its fingers would touch something on the
        way to), the fingers where they were."""
        if not self.asking or self.asking_for != GRIPPER_CALL or self.ending is not None:
            return []
        deferred = self.deferred
        if not success:
            stamp = None if deferred is None else deferred.stamp
            return [self._end(stamp, ABORTED, OBSTACLE, "the gripper did not take the "
                              f"opening {self.asked_opening:g} m: {message or 'refused'}")]
        self.asking, self.deferred = False, None
        self.opening = self.asked_opening
        return [] if deferred is None else [self.on_sample(deferred)]

    def cancel(self) -> Ending:
        """End the goal at the client's request."""
        return self._end(None, CANCELED, "canceled", "robot stopped").ending

    def abort(self, cause: str, detail: str) -> Ending:
        """End the goal for a fault the shell saw (a silent driver, an unanswered call)."""
        return self._end(None, ABORTED, cause, detail).ending

    def _end(self, stamp, status: str, cause: str, detail: str, outcome=None) -> Step:
        if self.ending is None:
            asking = self.asking and self.asking_for == COMPLIANCE_CALL and (
                self.asked is not None)
            self.ending = Ending(status, cause, detail, outcome,
                                 disable_compliance=self.applied is not None or asking)
            self.asking, self.deferred = False, None
        return Step(stamp, ending=self.ending)
