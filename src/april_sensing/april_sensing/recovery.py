"""Getting the robot out of where an earlier goal left it: the first motions of every
sensing goal (pure: no rclpy, no pybullet).

A goal that ended with the robot stopped at a singularity (the Jacobian's condition number
past ``max_condition``) or at a joint limit leaves it there for the next, whose motions
would head straight back into the stop. ``leave_singularity`` turns the joints down the
condition's gradient and ``leave_joint_limits`` each joint near its limit towards its
range's middle, both through ``never_down``: never lowering the tool, which stands over
the objects. ``START_MOTIONS`` are these and the fingers' (april_sensing.motions.
set_opening): a goal that stops before a motion of its own ended has not moved the robot
from where it stood (april_recognition.loop.SensingEnd.moved).

Frames and units as april_sensing.motions': joint velocities in rad/s, twists in the tool
frame.
"""

import numpy as np

from april_description import puma560
from april_sensing.motions import OPENING, Run, retreat_floors
from april_sensing.observations import ROBOT_STOPPED, SensingError

#: Joint speed of the motion out of a singularity (rad/s, over the six joints).
LEAVE_SPEED = 0.1
#: Its name.
LEAVING = "motion out of the singularity"
#: Where it ends, as a fraction of ``max_condition``: well clear, so that the next motion
#: (a retreat that keeps the tool's orientation) does not go straight back.
LEAVE_TO = 0.5


def leave_singularity(run: Run, phase: str):
    """Out of a singularity an earlier motion stopped at (the Jacobian's condition number
    past ``max_condition``): the joints turned down the condition's gradient at
    LEAVE_SPEED, those it depends on less turned so as not to lower the tool (world z),
    as the tool twist (tool frame) that makes that joint velocity, guarded, until the
    condition is under LEAVE_TO ``max_condition``. Nothing to do elsewhere, or without the
    joints. After ``settle_timeout`` it ends where it is if that is under
    ``max_condition``, and raises ROBOT_STOPPED if not."""
    s = run.settings
    start = run.obs.time
    limit = s.max_condition                      # to start; once moving, LEAVE_TO of it
    floors = retreat_floors(run.obs, s.guard_distance)
    while run.obs.joints is not None:
        q = np.asarray(run.obs.joints, dtype=float)
        jac, _tool = puma560.jacobian(q, s.tool_in_flange)
        now = float(np.linalg.cond(jac))
        if now <= limit:
            return
        if run.obs.time - start > s.settle_timeout:
            if now <= s.max_condition:
                return                      # not well clear, but where goals are planned
            raise SensingError(ROBOT_STOPPED, f"the Jacobian's condition number is still "
                               f"{now:.1f} after {s.settle_timeout:g} s of motion out of "
                               f"the singularity (planned poses keep it under "
                               f"{s.max_condition:g})")
        grad = np.array([(puma560.condition(q + 1e-5 * e, s.tool_in_flange) - now) / 1e-5
                         for e in np.eye(6)])
        # The joints the condition depends on most keep their turn (the wrist's pitch,
        # at the wrist's singularity); the others keep the tool from coming down.
        kept = np.abs(grad) >= 0.5 * np.abs(grad).max()
        yield from _turn_joints(run, q, -LEAVE_SPEED * grad / max(np.linalg.norm(grad), 1e-12),
                                phase, LEAVING, floors, kept)
        limit = LEAVE_TO * s.max_condition


#: The motion back inside the joint limits.
LEAVING_LIMITS = "motion back inside the joint limits"


def leave_joint_limits(run: Run, phase: str):
    """Back inside the joint limits from one an earlier motion stopped at (a compliant
    rotation that followed a slope turns the wrist): each joint within ``joint_margin`` of
    a limit turned towards its range's middle at LEAVE_SPEED, the others turned so as not
    to lower the tool (world z), as the tool twist that makes that joint velocity, guarded,
    until every joint is twice ``joint_margin`` inside (the retreat that follows keeps the
    tool's orientation, and moves the wrist). Nothing to do elsewhere, or without the
    joints. After ``settle_timeout`` it ends where it is if every joint is ``joint_margin``
    inside, and raises ROBOT_STOPPED if not."""
    s = run.settings
    start = run.obs.time
    margin = s.joint_margin                      # to start; once moving, twice it
    floors = retreat_floors(run.obs, s.guard_distance)
    while run.obs.joints is not None:
        q = np.asarray(run.obs.joints, dtype=float)
        low, high = _near_limits(q, margin)
        if not (low.any() or high.any()):
            return
        if run.obs.time - start > s.settle_timeout:
            low, high = _near_limits(q, s.joint_margin)
            if not (low.any() or high.any()):
                return                      # not twice inside, but where goals are planned
            i = int(np.flatnonzero(low | high)[0])
            raise SensingError(ROBOT_STOPPED, f"{puma560.JOINT_NAMES[i]} is still within "
                               f"{np.degrees(s.joint_margin):g} deg of its limit "
                               f"({np.degrees(q[i]):.1f} deg; limits "
                               f"{puma560.describe_limit(i)}) after {s.settle_timeout:g} s "
                               "of motion back inside")
        yield from _turn_joints(run, q, LEAVE_SPEED * (low.astype(float) - high), phase,
                                LEAVING_LIMITS, floors, kept=low | high)
        margin = 2.0 * s.joint_margin


def _near_limits(q: np.ndarray, margin: float) -> tuple:
    """Which joints ``q`` (rad) are within ``margin`` (rad) of their lower limit, and
    which of their upper: ``(low (6,), high (6,))`` bool."""
    return q - puma560.JOINT_LOWER < margin, puma560.JOINT_UPPER - q < margin


def _turn_joints(run: Run, q: np.ndarray, dq: np.ndarray, phase: str, motion: str,
                 floors: dict, kept=None):
    """One guarded command that turns the joints at ``dq`` (rad/s), less any part that
    would lower the tool (``never_down``): the tool twist (tool frame) that makes that
    joint velocity. The guard from where the motion started (``floors``: it starts where
    the goal before ended, at its standoff over a face, perhaps inside the guard
    distance)."""
    jac, tool = puma560.jacobian(q, run.settings.tool_in_flange)
    dq = never_down(jac, dq, kept)
    v = jac @ dq                                       # base frame: linear, angular
    r = tool[:3, :3]
    obs = yield from run.command(np.concatenate([r.T @ v[:3], r.T @ v[3:]]), None, phase,
                                 motion)
    run.guard(obs, motion, floors=floors)
    return obs


#: The joints free to keep the tool from coming down do it only if they move it in z at
#: least this share as much as all the joints can (squared norms of the Jacobian's z row):
#: less, and their turn would have to be fast.
FREE_SHARE = 0.1


def never_down(jac: np.ndarray, dq: np.ndarray, kept=None) -> np.ndarray:
    """The joint velocity ``dq`` (rad/s, (6,)) less any part that would lower the tool
    (world z; ``jac`` the Jacobian (6, 6), base frame): the least change of the joints not
    ``kept`` ((6,) bool; none by default) that takes it off the Jacobian's z row, or of
    every joint when those move the tool in z less than FREE_SHARE as much as all can (so
    that each correction is at most ``|dq| / sqrt(FREE_SHARE)``); a kept joint that would
    then turn back stands still, and the others make up for it; standing still when no
    such joints are left. Never down: the tool stands over the objects, and a finger
    beside a face (no beam on it) would come down on it."""
    z = jac[2]
    dq = np.asarray(dq, dtype=float)
    if z @ dq >= 0.0:
        return dq
    reach = FREE_SHARE * float(z @ z)
    held = np.zeros(6, dtype=bool) if kept is None else np.asarray(kept, dtype=bool)
    allowed = ~held
    if float(z[allowed] @ z[allowed]) < reach:
        allowed = np.ones(6, dtype=bool)
    out = dq.copy()
    for _ in range(7):
        lowering = float(z @ out)
        if lowering >= -1e-12 * float(np.linalg.norm(dq)):
            break
        c = np.where(allowed, z, 0.0)
        if not float(c @ c) > 0.0 or float(c @ c) < reach:
            return np.zeros(6)           # nothing turns that way without lowering the tool
        out = out - lowering / float(c @ c) * c
        back = held & (out * dq < 0.0)
        if not back.any():
            break
        out[back] = 0.0
        allowed &= ~back
    # Off the z row to rounding (a projection leaves it at about -1e-18 rad/s).
    return out if z @ out >= -1e-12 * float(np.linalg.norm(dq)) else np.zeros(6)


#: The motions a goal starts with that get the robot out of where the goal before left
#: it (a singularity, a joint limit) and set the fingers: a goal that stops before one of
#: its own motions ends has not moved the robot from where it stood.
START_MOTIONS = (LEAVING, LEAVING_LIMITS, OPENING)
