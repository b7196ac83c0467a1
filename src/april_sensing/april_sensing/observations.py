"""What a sensing sequence sees and what it asks for, sample by sample (pure Python).

An ``Observation`` is what the robot and its sensors said at one sample; a ``Command`` is
what the sequence asks for until the next (a nominal twist and the compliance the motion
needs); a ``SensingError`` is why a goal ends without a feature, its ``cause`` one of the
constants below, the first words of the goal's message.

Frames and units: the tool pose is a location vector ``(px, py, pz, psi, theta, phi)`` of
the tool frame R in the world (m, rad; april_spmodel), twists are ``(vx, vy, vz, wx, wy,
wz)`` in the tool frame (m/s, rad/s), ranges in m (REP 117: -inf too close, +inf no
return, NaN no valid reading).
"""

from dataclasses import dataclass, field

import numpy as np

#: Why a sensing goal ended without a feature; the first words of its message.
NOT_FOUND = "feature not found"
OUT_OF_REACH = "out of reach"
OUT_OF_RANGE = "sensor out of range"
TIMEOUT = "timeout"
CONTACT = "contact"
ROBOT_STOPPED = "robot stopped"
OBSTACLE = "obstacle"
DRIVER_SILENT = "driver silent"
CONTROLLER_SILENT = "controller silent"
SENSOR_FAULT = "sensor fault"
#: Not a sensing goal's own end: its client's when the server went silent mid-goal.
SENSING_SILENT = "sensing server silent"
BAD_GOAL = "bad goal"
INCONSISTENT = "inconsistent with the previous estimate"
ESTIMATE_FAILED = "estimate failed"


class SensingError(Exception):
    """A sensing goal cannot go on. ``cause`` is one of the constants above; ``detail``
    names what was wrong. The robot is to be stopped (nominal zero, compliance off)."""

    def __init__(self, cause: str, detail: str):
        super().__init__(f"{cause}: {detail}")
        self.cause = cause
        self.detail = detail


@dataclass(frozen=True)
class Reading:
    """One proximity reading: range (m, REP 117) and its variance (m^2)."""

    range: float
    variance: float

    @property
    def valid(self) -> bool:
        return bool(np.isfinite(self.range))


@dataclass(frozen=True)
class Observation:
    """What the robot and its sensors said at one sample.

    Attributes
    ----------
    time : float
        The sample's stamp (s).
    tool : ndarray, shape (6,)
        ``^W x_R``: the tool frame in the world as the robot reports it (m, rad).
    tool_cov : ndarray, shape (6, 6)
        ``Cov(^R e_r)``: the robot's positioning error, in the tool frame.
    ranges : dict
        ``sensor name -> Reading``.
    robot_fault : str
        Empty while the robot can move; else why it stopped (RobotStatus detail).
    contact : bool
        The robot touched something.
    compliance_time : float or None
        Stamp (s) of the compliance controller's latest status, None if none came.
    joints : ndarray, shape (6,), or None
        The joint positions (rad), to choose reachable tool orientations; None if unknown.
    opening : float or None
        The gripper's opening (m, between the fingers' inner faces); None if the driver
        does not say, taken as the cell's default (fingers that do not move).
    """

    time: float
    tool: np.ndarray
    tool_cov: np.ndarray
    ranges: dict
    robot_fault: str = ""
    contact: bool = False
    compliance_time: float | None = None
    joints: np.ndarray | None = None
    opening: float | None = None


@dataclass(frozen=True)
class Compliance:
    """A configuration for the compliance controller (april_interfaces/srv/SetCompliance).

    Attributes
    ----------
    sensors : tuple of str
    gain : ndarray, shape (6, len(sensors))
        C, rows vx vy vz wx wy wz of the tool frame; (m/s)/m, (rad/s)/m.
    setpoints : tuple of float
        d_s per sensor (m).
    """

    sensors: tuple
    gain: np.ndarray = field(repr=False, compare=False)
    setpoints: tuple


def same_compliance(a, b) -> bool:
    """Whether two compliance requests (a ``Compliance`` or None for off) are the same,
    so that the controller need not be asked again."""
    if a is None or b is None:
        return a is b
    return (a.sensors == b.sensors and a.setpoints == b.setpoints
            and np.array_equal(a.gain, b.gain))


@dataclass(frozen=True)
class Command:
    """What to do until the next sample.

    Attributes
    ----------
    twist : ndarray, shape (6,)
        The nominal twist Xs' (tool frame; m/s, rad/s).
    compliance : Compliance or None
        The compliance the motion needs, None for compliance off.
    phase : str
        The phase of the sequence (feedback), e.g. ``"approach"``, ``"rotate"``.
    motion : int
        Index of the current motion in ``Run.motions``.
    opening : float or None
        The gripper opening the motion needs (m; asked of the driver, april_interfaces
        SetGripper, when it differs from the last asked), None for whatever it is.
    """

    twist: np.ndarray
    compliance: Compliance | None
    phase: str
    motion: int
    opening: float | None = None


STOP = np.zeros(6)
#: The tool-frame components a compliant motion leaves to the nominal twist: the frontal
#: pair's compliance acts on vz and wx.
COMPLIANT_FREE = np.array([1.0, 1.0, 0.0, 0.0, 1.0, 1.0])
ALL_FREE = np.ones(6)
