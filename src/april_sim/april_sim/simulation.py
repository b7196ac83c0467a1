"""One control period of the APRIL cell at a time, without ROS.

``CellSimulation`` ties the pure parts (robot_controller, range_model, vision) to the
pybullet world. The ROS node (sim_node) only feeds it commands and publishes what a step
returns; benchmarks and tests can drive it directly.

Order of a step ``k`` (period ``T``, time ``t_k = k T``):

1. the commands held at ``t_k`` (each zero once older than the timeout; the nominal
   twist too once the corrections, which came, went stale: a compliance controller
   corrects every sample, and a motion it corrected does not go on without it) are
   summed, ``Xc' = Xs' + dXc'``, and pass the controller's response (delay, lag);
2. resolved-rate control moves the joints over one period, and the fingers move towards
   the opening last accepted (``set_gripper``) at the gripper's speed, their sensors with
   them;
3. contacts are checked (the fingers' too): any stops the robot (latched until ``reset``);
4. the sensors read the world at the new configuration; the tool pose is reported with
   the robot positioning error; time advances to ``t_{k+1}``.

A correction computed from the ranges of step ``k`` and received before step ``k+1`` enters
the delay line at ``k+1`` and first moves the robot at step ``k+1+delay``: with the default
delay of 3 samples, the ranges first show it 4 samples after those it was computed from,
the 4-sample delay of the plant the paper identified (Table 1).
"""

from dataclasses import dataclass, field, replace

import numpy as np

import april_spmodel as sp
from april_description import puma560, robot_states
from april_sim import robot_controller as rc
from april_sim.range_model import cone_rays, make_readings
from april_sim.scene import object_pose
from april_sim.settings import SimConfig
from april_sim.vision import footprints_of
from april_sim.world import PyBulletWorld

# The robot states, from the cell's one list of them (april_description.robot_states).
IDLE, MOVING, SLOWED, SINGULARITY, JOINT_LIMIT, CONTACT, BAD_COMMAND = (
    robot_states.IDLE, robot_states.MOVING, robot_states.SLOWED, robot_states.SINGULARITY,
    robot_states.JOINT_LIMIT, robot_states.CONTACT, robot_states.BAD_COMMAND)
_MOTION_STATES = {rc.MOVING: MOVING, rc.SLOWED: SLOWED, rc.SINGULARITY: SINGULARITY,
                  rc.JOINT_LIMIT: JOINT_LIMIT}


@dataclass
class StepResult:
    """What one step produced. Poses are (4, 4) in world (m); twists (6,) in tool axes;
    ``time`` in s and ``stamp`` the same in integer ns (what the node stamps with)."""

    time: float
    stamp: int
    step: int
    q: np.ndarray
    qdot: np.ndarray
    ranges: dict
    tool_true: np.ndarray
    tool_reported: np.ndarray
    commanded: np.ndarray
    applied: np.ndarray
    state: int
    detail: str
    condition: float
    velocity_scale: float
    contacts: list = field(default_factory=list)
    opening: float = np.nan
    opening_velocity: float = 0.0


#: The fingers' path to an opening is probed for contacts at least this often (m of
#: opening): well under a finger's thickness, and under any part of an object.
FINGER_PROBE_STEP = 0.001


class CellSimulation:
    """The cell, stepped one control period at a time.

    Parameters
    ----------
    cell : april_description.cell.Cell
    library : april_description.models.ModelLibrary
    scene : april_sim.scene.Scene
    config : april_sim.settings.SimConfig
    gui : bool
        Show pybullet's window.
    """

    def __init__(self, cell, library, scene, config: SimConfig, gui: bool = False):
        if config.period <= 0:
            raise ValueError(f"period must be > 0 s, got {config.period}")
        self.cell, self.library, self.scene, self.config = cell, library, scene, config
        self.tool_in_flange = cell.gripper.tool_in_flange
        self.world = PyBulletWorld(cell, library, scene, gui=gui)
        self.motion = rc.ResolvedRate(
            rc.MotionLimits(
                max_joint_velocity=np.asarray(config.max_joint_velocity, dtype=float),
                max_joint_acceleration=np.asarray(config.max_joint_acceleration, dtype=float),
                damping=config.damping,
                lower_singularity_threshold=config.lower_singularity_threshold,
                hard_stop_singularity_threshold=config.hard_stop_singularity_threshold,
            ),
            config.period, self.tool_in_flange)
        self.servo = rc.ServoResponse(config.delay_samples, config.lag, config.period)
        self.nominal = rc.CommandHold(config.command_timeout)
        self.correction = rc.CommandHold(config.command_timeout)
        streams = np.random.SeedSequence(config.seed).spawn(3)
        self.range_rng, positioning_rng, self.vision_rng = (np.random.default_rng(s)
                                                            for s in streams)
        self.positioning = rc.PositioningError(cell.positioning_std,
                                               cell.positioning_correlation_time,
                                               config.period, positioning_rng)
        self.rays = {name: cone_rays(s.model.field_of_view, s.model.ray_rings)
                     for name, s in cell.sensors.items()}
        self.opening = self.opening_target = cell.gripper.opening
        self._place_sensors(self.opening)
        # Consecutive sensors of one range model (so one ray pattern), read at once:
        # (model, weights, names, first ray, end ray); one run in the packaged cell.
        self._beam_runs = []
        start = 0
        for name, sensor in cell.sensors.items():
            end = start + len(self.rays[name][0])
            if self._beam_runs and self._beam_runs[-1][0] == sensor.model:
                model, weights, run, first, _ = self._beam_runs[-1]
                self._beam_runs[-1] = (model, weights, (*run, name), first, end)
            else:
                self._beam_runs.append((sensor.model, self.rays[name][1], (name,), start, end))
            start = end
        # Rays are traced a little past the longest max_range; the range model cuts each.
        self.ray_length = max(s.model.max_range for s in cell.sensors.values()) * 1.01
        self.period_ns = int(round(config.period * 1e9))
        self.step_count = 0
        self.contact_count = 0
        self._vision_every = max(1, round(1.0 / (scene.vision.rate * config.period)))
        self._seen_placement, self._seen = None, []
        self.reset()
        touching = self.world.contacts()
        if touching:
            contact = touching[0]
            self.close()
            raise ValueError(f"the robot starts in contact: {contact.link} touches "
                             f"{contact.other} (scene {scene.file}, robot.initial_joints)")

    # -- commands ----------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time (s) of the state the last step left."""
        return self.step_count * self.config.period

    @property
    def stamp(self) -> int:
        """The same time in integer nanoseconds: the stamp of what the step reports."""
        return self.step_count * self.period_ns

    def command(self, source: str, twist) -> str:
        """Take a twist command from ``"nominal"`` or ``"correction"`` (tool frame).

        Returns ``""``, or why the command was refused: then the robot stops at once and
        both sources' commands are dropped.
        """
        hold = self.nominal if source == "nominal" else self.correction
        try:
            hold.set(twist, self.time)
        except ValueError as error:
            return self.refuse(f"refused {source} twist: {error}")
        return ""

    def refuse(self, reason: str) -> str:
        """Stop the robot at once for a bad command: drop both commands, empty the
        controller's delay line; the next status is BAD_COMMAND with ``reason``."""
        self.nominal.clear()
        self.correction.clear()
        self.servo.reset()
        self._qdot = np.zeros(6)
        self.opening_target = self.opening
        self._event = (BAD_COMMAND, f"{reason}; robot stopped")
        return self._event[1]

    def set_gripper(self, opening) -> str:
        """Ask for the fingers at ``opening`` (m, between their inner faces); they move
        there from the next step at the gripper's speed (``cell.gripper.opening_speed``).

        Returns ``""``, or why it was refused: an opening that is not finite or is outside
        the travel, a robot stopped by a contact, or a finger that would touch something
        on the way from where it is, the arm where it stands (probed every
        FINGER_PROBE_STEP). A refusal moves nothing: the fingers keep going where they
        were going.
        """
        try:
            value = self.cell.gripper.check_opening(opening, "opening")
        except (TypeError, ValueError) as error:
            return f"refused: {error}; gripper not moved"
        if self.faulted:
            return (f"refused opening {value:g} m: the robot is stopped after a contact "
                    "(reset first); gripper not moved")
        touching = self.world.finger_contacts(self.opening, value, FINGER_PROBE_STEP)
        if touching:
            at, contact = touching[0]
            return (f"refused opening {value:g} m: {contact.link} would touch "
                    f"{contact.other} at an opening of {at:.4f} m (from {self.opening:.4f} "
                    "m, the arm where it is); gripper not moved")
        self.opening_target = value
        return ""

    def _place_sensors(self, opening: float) -> None:
        """Put the fingers, and the sensors' rays with them, at ``opening`` (m)."""
        self.opening = float(opening)
        self.world.set_opening(self.opening)
        # Every sensor's rays in one array, in its mount's frame turned to the tool's, and
        # each ray's mount origin (tool frame): one product a step turns them to the world.
        mounts = self.cell.mounts(self.opening)
        self._tool_rays = np.concatenate([self.rays[n][0] @ m[:3, :3].T
                                          for n, m in mounts.items()])
        self._tool_origins = np.concatenate([np.repeat(m[None, :3, 3], len(self.rays[n][0]),
                                                       axis=0)
                                             for n, m in mounts.items()])

    def _move_fingers(self) -> float:
        """One period of the fingers towards the target opening; the opening's rate
        (m/s)."""
        gap = self.opening_target - self.opening
        if gap == 0.0:
            return 0.0
        most = self.cell.gripper.opening_speed * self.config.period
        before = self.opening
        self._place_sensors(self.opening_target if abs(gap) <= most
                            else self.opening + np.copysign(most, gap))
        return (self.opening - before) / self.config.period

    def reset(self) -> None:
        """Back to the scene's start: joints, the default opening, commands, controller;
        clears a contact stop."""
        self.q = self.scene.initial_joints.copy()
        self._qdot = np.zeros(6)
        self.world.set_joints(self.q)
        self.opening_target = self.cell.gripper.opening
        self._place_sensors(self.opening_target)
        self.nominal.clear()
        self.correction.clear()
        self.servo.reset()
        self.faulted = ""
        self._event = None

    # -- stepping ----------------------------------------------------------------------------
    def tool_pose(self, q=None) -> np.ndarray:
        """The true tool frame in world (4, 4) at ``q`` (the current joints by default)."""
        return puma560.forward_kinematics(self.q if q is None else q, self.tool_in_flange)

    def step(self) -> StepResult:
        """Advance one control period."""
        now = self.time
        nominal, correction = self.nominal.value(now), self.correction.value(now)
        dropped = (np.isfinite(self.correction.stamp) and not self.correction.fresh(now)
                   and bool(np.any(nominal)))
        if dropped:
            # A controller corrected this motion and went silent: the motion stops with
            # its correction (a controller corrects every sample, zero while disabled).
            nominal = rc.ZERO_TWIST
        commanded = nominal + correction
        state, detail, cond, scale, contacts = IDLE, "", np.nan, 0.0, []
        opening_rate = 0.0
        if self.faulted:
            applied = rc.ZERO_TWIST
            state, detail = CONTACT, self.faulted
            self._qdot = np.zeros(6)
        else:
            applied = self.servo.step(commanded)
            motion = self.motion.step(self.q, self._qdot, applied)
            self.q, self._qdot = motion.q, motion.qdot
            cond, scale = motion.condition, motion.scale
            state = _MOTION_STATES[motion.outcome]
            detail = motion.detail
            if state == MOVING and not np.any(self._qdot):
                state = IDLE
            self.world.set_joints(self.q)
            opening_rate = self._move_fingers()
            contacts = self.world.contacts()
            if contacts:
                first = contacts[0]
                self.contact_count += 1
                self.faulted = (f"contact: {first.link} touched {first.other} at "
                                f"({first.position[0]:.3f}, {first.position[1]:.3f}, "
                                f"{first.position[2]:.3f}) m; stopped until reset")
                state, detail = CONTACT, self.faulted
                self._qdot = np.zeros(6)
                self.opening_target = self.opening
                self.servo.reset()
                self.nominal.clear()
                self.correction.clear()
        if self._event is not None and state != CONTACT:
            state, detail = self._event
        self._event = None
        if dropped and state != CONTACT:
            state, detail = BAD_COMMAND, (f"correction older than "
                                          f"{self.config.command_timeout:g} s: the nominal "
                                          "twist dropped, robot stopped (the compliance "
                                          "controller is silent)")
        if state == IDLE and not detail:
            stale = [name for name, hold in (("nominal", self.nominal),
                                             ("correction", self.correction))
                     if np.isfinite(hold.stamp) and not hold.fresh(now)]
            if stale:
                detail = (f"{' and '.join(stale)} twist older than "
                          f"{self.config.command_timeout:g} s: halted")
        self.step_count += 1
        tool = self.tool_pose()
        return StepResult(
            time=self.time, stamp=self.stamp, step=self.step_count, q=self.q.copy(),
            qdot=self._qdot.copy(),
            ranges=self.read_sensors(tool), tool_true=tool,
            tool_reported=rc.perturb(tool, self.positioning.step()),
            commanded=commanded, applied=applied, state=state, detail=detail,
            condition=cond, velocity_scale=scale, contacts=contacts, opening=self.opening,
            opening_velocity=opening_rate)

    def reported_pose(self, result: StepResult) -> tuple:
        """The reported tool pose of a step as the driver publishes it.

        Returns
        -------
        position : ndarray, shape (3,)
            The tool origin in world (m).
        quaternion : ndarray, shape (4,)
            ``(qx, qy, qz, qw)``.
        ros_covariance : ndarray, shape (6, 6)
            The cell's positioning error in the ROS form (world axes; m^2, m rad, rad^2).
        """
        t = result.tool_reported
        # The cell's covariance was checked when the cell was loaded: not again each step.
        return (t[:3, 3].copy(), sp.rotation_to_quaternion(t[:3, :3]),
                sp.covariance_to_ros(t[:3, :3], self.cell.positioning_covariance))

    def read_sensors(self, tool: np.ndarray) -> dict:
        """All six readings at the tool pose ``tool`` (world, (4, 4))."""
        r, p = tool[:3, :3], tool[:3, 3]
        distances, cosines, reflectance, _ = self.world.cast(
            self._tool_origins @ r.T + p, self._tool_rays @ r.T, self.ray_length)
        readings = {}
        for model, weights, run, first, end in self._beam_runs:
            rows = (len(run), -1)
            readings.update(zip(run, make_readings(
                model, weights, distances[first:end].reshape(rows),
                cosines[first:end].reshape(rows), reflectance[first:end].reshape(rows),
                self.range_rng), strict=True))
        return readings

    def footprints_due(self) -> bool:
        """Whether the vision takes an image at the step just made."""
        return self.step_count % self._vision_every == 0

    def footprints(self) -> list:
        """Noisy footprints of every blob, as the fixed 2D vision reports them (objects
        closer than its resolution merged into one: april_sim.vision.footprints_of).

        The vision's error is drawn once for each placement of the objects: a fixed camera
        sees a still scene the same way in every image (its error is its calibration's and
        its segmentation's, not independent in each frame). So a goal sees the same
        footprints whichever image it takes, the same as the offline loop's (the first
        draw of the vision's stream), and an object placed anew (or another vision) is seen
        anew. Each call gives copies: what a caller changes is not the next image."""
        placement = (self.scene.vision, tuple((o.name, o.model, o.pose.tobytes())
                                              for o in self.scene.objects))
        if placement != self._seen_placement:
            self._seen_placement = placement
            self._seen = footprints_of(self.scene.objects, self.library, self.scene.vision,
                                       self.vision_rng)
        return [replace(f, covariance=f.covariance.copy()) for f in self._seen]

    def forget_corrections(self) -> None:
        """No compliance controller is left: the nominal twist alone moves the robot
        again (a motion is dropped while corrections that came are stale)."""
        self.correction.clear()

    def move_object(self, name: str, x: float, y: float, yaw: float) -> None:
        """Put the object ``name`` at ``x, y`` (world, m) and ``yaw`` (rad), upright on the
        table: someone moved it. Its body, its surface for the sensors and the vision's
        footprints follow (the vision sees it anew)."""
        objects = list(self.scene.objects)
        i = next((k for k, o in enumerate(objects) if o.name == name), None)
        if i is None:
            raise ValueError(f"no object {name!r} in the scene")
        pose = object_pose(float(x), float(y), float(yaw), float(self.scene.table.height))
        objects[i] = replace(objects[i], x=float(x), y=float(y), yaw=float(yaw), pose=pose)
        self.scene = replace(self.scene, objects=type(self.scene.objects)(objects))
        self.world.move_object(name, pose)

    def close(self) -> None:
        self.world.close()

