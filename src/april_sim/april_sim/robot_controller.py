"""The PUMA controller stand-in: command intake, servo response, resolved-rate motion.

Pure numpy (no rclpy, no pybullet). Each control period the simulator:

1. takes the nominal twist ``Xs'`` and the correction ``dXc'`` (tool frame), each counted as
   zero once older than the command timeout (``CommandHold``), and sums them,
   ``Xc' = Xs' + dXc'`` (eq. 1 of the paper);
2. passes the sum through the controller's response, a transport delay of whole samples and
   a first-order lag (``ServoResponse``): the plant the compliance loop sees;
3. turns the twist into joint velocities by resolved-rate control with damped least squares
   on the Jacobian, within joint velocity, acceleration and position limits, slowing and
   stopping as the Jacobian's condition number rises towards a singularity, as MoveIt
   Servo does (``ResolvedRate``).

Twists are ``(vx, vy, vz, wx, wy, wz)`` of the tool origin in the tool frame's axes (m/s,
rad/s), as geometry_msgs/Twist in frame ``tool``.
"""

from dataclasses import dataclass

import numpy as np

import april_spmodel as sp
from april_description import puma560
from april_description.arrays import finite_vector

ZERO_TWIST = np.zeros(6)
#: Below this (m/s, rad/s), a decaying lag output with no command behind it is zero.
SETTLED = 1e-7


def check_twist(twist, name: str = "twist") -> np.ndarray:
    """A twist as an array of shape (6,); NaN, infinity or another shape raise ValueError."""
    return finite_vector(twist, 6, name)


class CommandHold:
    """The latest command of one source and when it came, counted as zero once stale.

    Parameters
    ----------
    timeout : float
        Age (s) past which the command is taken as zero.
    """

    def __init__(self, timeout: float):
        self.timeout = timeout
        self.twist = ZERO_TWIST
        self.stamp = -np.inf

    def set(self, twist, now: float) -> None:
        """Take a new command received at ``now`` (s)."""
        self.twist = check_twist(twist)
        self.stamp = now

    def value(self, now: float) -> np.ndarray:
        """The command at ``now`` (s): zero if it is older than the timeout, or never came."""
        return self.twist if self.fresh(now) else ZERO_TWIST

    def fresh(self, now: float) -> bool:
        return now - self.stamp <= self.timeout + 1e-9

    def clear(self) -> None:
        self.twist, self.stamp = ZERO_TWIST, -np.inf


class ServoResponse:
    """Transport delay of whole samples followed by a first-order lag.

    ``out[k] = p out[k-1] + (1 - p) in[k - delay]`` with ``p = exp(-period / lag)``.

    Parameters
    ----------
    delay_samples : int
        Control periods between a command entering and it starting to act (>= 0).
    lag : float
        Time constant of the lag (s); 0 for none.
    period : float
        Control period (s).
    """

    def __init__(self, delay_samples: int, lag: float, period: float):
        if delay_samples < 0:
            raise ValueError(f"delay_samples must be >= 0, got {delay_samples}")
        self.delay_samples = int(delay_samples)
        self.pole = float(np.exp(-period / lag)) if lag > 0 else 0.0
        self.reset()

    def reset(self) -> None:
        """Forget every command in the line: the robot's motion stops at once."""
        self.line = [ZERO_TWIST] * self.delay_samples
        self.output = ZERO_TWIST

    def step(self, twist) -> np.ndarray:
        """Push one period's command; returns the twist that acts in this period, (6,)."""
        self.line.append(check_twist(twist))
        delayed = self.line.pop(0)
        self.output = self.pole * self.output + (1.0 - self.pole) * delayed
        if not np.any(delayed) and np.all(np.abs(self.output) < SETTLED):
            self.output = ZERO_TWIST  # the lag has settled: the robot is at rest
        return self.output


# Outcomes of a resolved-rate step.
MOVING = "moving"
SLOWED = "slowed_near_singularity"
SINGULARITY = "stopped_at_singularity"
#: Below this velocity scale near a singularity the motion stops (SINGULARITY).
MIN_VELOCITY_SCALE = 0.02
JOINT_LIMIT = "stopped_at_joint_limit"


@dataclass
class MotionLimits:
    """Limits and tuning of the resolved-rate controller.

    Attributes
    ----------
    max_joint_velocity : numpy.ndarray, shape (6,)
        rad/s per joint.
    max_joint_acceleration : numpy.ndarray, shape (6,)
        rad/s^2 per joint.
    limit_margin : float
        The robot stops this far (rad) inside a joint's position limit.
    damping : float
        Damping of the least-squares inverse (lambda; units of the Jacobian's entries).
    lower_singularity_threshold, hard_stop_singularity_threshold : float
        Condition numbers of the Jacobian where slowing starts and where motion towards the
        singularity stops (MoveIt Servo's parameters of the same names).
    """

    max_joint_velocity: np.ndarray
    max_joint_acceleration: np.ndarray
    limit_margin: float = np.radians(1.0)
    damping: float = 0.02
    lower_singularity_threshold: float = 30.0
    hard_stop_singularity_threshold: float = 60.0


@dataclass
class MotionStep:
    """One resolved-rate step: the new joint state and how it went."""

    q: np.ndarray
    qdot: np.ndarray
    outcome: str
    condition: float
    scale: float
    detail: str = ""


class ResolvedRate:
    """Resolved-rate control of the PUMA 560 with damped least squares.

    Parameters
    ----------
    limits : MotionLimits
    period : float
        Control period (s).
    tool_in_flange : numpy.ndarray, shape (4, 4)
        The tool frame in the flange frame.
    """

    def __init__(self, limits: MotionLimits, period: float, tool_in_flange: np.ndarray):
        self.limits = limits
        self.period = period
        self.tool_in_flange = np.asarray(tool_in_flange)

    def joint_velocity(self, q, twist_tool) -> tuple:
        """Damped least-squares joint velocity for a tool twist, and the Jacobian's condition.

        Parameters
        ----------
        q : numpy.ndarray, shape (6,)
            Joint positions (rad).
        twist_tool : numpy.ndarray, shape (6,)
            Twist of the tool origin in tool axes (m/s, rad/s).

        Returns
        -------
        qdot : numpy.ndarray, shape (6,)
            rad/s.
        condition : float
            Condition number of the geometric Jacobian at ``q``.
        """
        jac, tool = puma560.jacobian(q, self.tool_in_flange)
        rot = tool[:3, :3]
        twist_base = (rot @ np.reshape(twist_tool, (2, 3)).T).T.ravel()
        # J^T (J J^T + lambda^2 I)^-1 = V diag(s / (s^2 + lambda^2)) U^T, and the condition
        # number s_max / s_min, from one SVD.
        u, s, vt = np.linalg.svd(jac)
        qdot = vt.T @ (s / (s * s + self.limits.damping**2) * (u.T @ twist_base))
        return qdot, float(s[0] / s[-1]) if s[-1] > 0 else np.inf

    def condition(self, q) -> float:
        """The Jacobian's condition number at ``q`` (rad), as ``joint_velocity`` gives it."""
        return self.joint_velocity(q, ZERO_TWIST)[1]

    def step(self, q, qdot_previous, twist_tool) -> MotionStep:
        """Move one period towards ``twist_tool`` from ``q``.

        Parameters
        ----------
        q, qdot_previous : numpy.ndarray, shape (6,)
            Joint positions (rad) and the velocities of the last period (rad/s).
        twist_tool : numpy.ndarray, shape (6,)
            The twist to make (tool frame; m/s, rad/s).

        Returns
        -------
        MotionStep
            Positions and velocities after the period. At a joint limit or a singularity the
            robot stops (velocity zero) and ``outcome`` says why; commands that move it
            away are followed again.
        """
        lim, dt = self.limits, self.period
        q = puma560.check_joints(q)
        twist_tool = check_twist(twist_tool)
        qdot, cond = self.joint_velocity(q, twist_tool)
        outcome, scale, detail = MOVING, 1.0, ""
        if cond > lim.lower_singularity_threshold and np.any(qdot):
            towards = self.condition(q + qdot * dt) > cond
            if towards:
                span = lim.hard_stop_singularity_threshold - lim.lower_singularity_threshold
                scale = float(np.clip((lim.hard_stop_singularity_threshold - cond) / span,
                                      0.0, 1.0))
                # The scale and the way left to the hard stop shrink together, so the
                # threshold itself is only reached in the limit: stop just short of it.
                if scale < MIN_VELOCITY_SCALE:
                    scale = 0.0
                outcome = SLOWED if scale > 0 else SINGULARITY
                if scale == 0:
                    detail = (f"Jacobian condition number {cond:.1f} reached the hard stop "
                              f"{lim.hard_stop_singularity_threshold:g}")
                qdot = qdot * scale
        over = np.abs(qdot) / lim.max_joint_velocity
        if over.max() > 1.0:
            qdot = qdot / over.max()
        change = qdot - qdot_previous
        reach = np.abs(change) / (lim.max_joint_acceleration * dt)
        if reach.max() > 1.0:
            qdot = qdot_previous + change / reach.max()
        q_next = q + qdot * dt
        # A joint stops short of a limit it moves towards; moving away is allowed.
        past = np.flatnonzero(
            ((q_next > puma560.JOINT_UPPER - lim.limit_margin) & (qdot > 0))
            | ((q_next < puma560.JOINT_LOWER + lim.limit_margin) & (qdot < 0)))
        if past.size:
            i = int(past[0])
            return MotionStep(q, np.zeros(6), JOINT_LIMIT, cond, 0.0,
                              f"{puma560.JOINT_NAMES[i]} would pass its limit "
                              f"({np.degrees(q_next[i]):.1f} deg; limits "
                              f"{puma560.describe_limit(i)})")
        if outcome == SINGULARITY:
            return MotionStep(q, np.zeros(6), outcome, cond, 0.0, detail)
        return MotionStep(q_next, qdot, outcome, cond, scale, detail)


class PositioningError:
    """The robot positioning error: a first-order Gauss-Markov differential location.

    ``e[k+1] = a e[k] + sqrt(1 - a^2) std n[k]`` with ``a = exp(-period / correlation_time)``
    and ``n[k] ~ N(0, I)``: stationary with standard deviations ``std``.

    Parameters
    ----------
    std : numpy.ndarray, shape (6,)
        Standard deviations (tool frame; m, m, m, rad, rad, rad).
    correlation_time : float
        s; 0 for a fresh error every period.
    period : float
        s.
    rng : numpy.random.Generator
    """

    def __init__(self, std, correlation_time: float, period: float, rng):
        self.std = np.asarray(std, dtype=float)
        self.a = float(np.exp(-period / correlation_time)) if correlation_time > 0 else 0.0
        self.rng = rng
        self.error = self.std * rng.standard_normal(6)

    def step(self) -> np.ndarray:
        """Advance one period; returns the error (6,)."""
        fresh = self.std * self.rng.standard_normal(6)
        self.error = self.a * self.error + np.sqrt(1.0 - self.a**2) * fresh
        return self.error


def perturb(pose: np.ndarray, error: np.ndarray) -> np.ndarray:
    """``pose`` composed with a small differential location (its own axes), (4, 4).

    ``error`` (6,): translation (m) and rotation vector (rad). To first order this is the
    SPmodel's ``x (+) e`` with ``e = error``.
    """
    t = np.eye(4)
    t[:3, :3] = sp.rotation_vector_to_matrix(error[3:])
    t[:3, 3] = error[:3]
    return pose @ t
