"""Guarded and compliant motions, sample by sample: the pure core of the sensing server.

No rclpy, no pybullet. A sensing strategy (april_sensing.strategies) is a Python generator
that yields one ``Command`` per sample and is sent the next ``Observation``
(april_sensing.observations); the motions here are generators it delegates to with
``yield from``: ``move_to`` (a pose servo, compliant or not), ``transfer`` (up, across,
down), ``guarded_approach``, ``settle``, ``turn_about_tool_z``, ``cross_edge`` and
``set_opening`` (the fingers to an opening, the arm still), sharing one goal's ``Run``
and its checks (the guard distance, ``InvalidReadings``); april_sensing.recovery's get
the robot out of where an earlier goal left it. How they are made, and the poses they
are planned with, are april_sensing.planning's. Whatever runs the loop
(april_sensing.runner) only turns observations into the generator's input and its
commands into a nominal twist and a compliance configuration.

Frames and units: poses are location vectors ``(px, py, pz, psi, theta, phi)`` of the tool
frame R in the world frame (m, rad; april_spmodel), twists are
``(vx, vy, vz, wx, wy, wz)`` in the tool frame (m/s, rad/s), ranges in m (REP 117:
-inf too close, +inf no return, NaN no valid reading).

Terms of the paper (Sagüés & Montano, "Estimating location of features"):

guarded motion
    a motion at a nominal velocity that stops when the sensors show a condition (a surface
    within reach, the sudden change of distance at an edge), with no compliance.
compliant motion
    a motion with the compliance controller holding the frontal pair at the standoff
    (``dXc' = C (d_s - d_c)`` on ``vz`` and ``wx``) while the nominal twist moves the tool
    in the other directions.
standoff
    the distance setpoint ``d_s`` of the compliant motions.
"""

from collections import deque
from dataclasses import dataclass

import numpy as np

from april_sensing.observations import (
    ALL_FREE,
    COMPLIANT_FREE,
    NOT_FOUND,
    OBSTACLE,
    OUT_OF_RANGE,
    ROBOT_STOPPED,
    STOP,
    TIMEOUT,
    Command,
    Compliance,
    Observation,
    SensingError,
)
from april_sensing.planning import Settings, rotation, servo_twist


def describe_reading(value: float) -> str:
    """A range (m, REP 117) in words."""
    return {np.inf: "+inf (no return)", -np.inf: "-inf (too close)"}.get(value, f"{value}")


class Run:
    """The state one sensing goal shares between its motions.

    ``obs`` is the latest observation; ``motions`` the names of the motions made, in
    order; ``features`` the features computed so far, as ``(kind, x, cov, points)``;
    ``facing``, while a face is followed, ``(normal (3,), max_tilt)``: its hypothesized
    outward normal (world) and how far from it the tool's axis may turn (rad).
    """

    def __init__(self, settings: Settings, first: Observation, speed: float = 0.0):
        self.settings = settings
        self.obs = first
        self.motions: list = []
        self.features: list = []
        self.facing = None
        self.speed = min(speed, settings.speed) if speed > 0 else settings.speed

    def command(self, twist, compliance, phase: str, motion: str, opening=None):
        """Yield one command (``opening``: the gripper opening it needs, m, or None) and
        return the observation that answers it."""
        if not self.motions or self.motions[-1] != motion:
            self.motions.append(motion)
        self.obs = yield Command(np.asarray(twist, dtype=float), compliance, phase,
                                 len(self.motions) - 1, opening)
        return self.obs

    # -- checks of every motion -------------------------------------------------------------
    def guard(self, obs: Observation, motion: str, sensors=None, floors=None) -> None:
        """Stop for a sensor nearer than the guard distance (the sensors guard every
        motion, so that nothing is touched). ``floors`` (m, by sensor) lowers the limit of
        a sensor that started the motion inside it: the motion stops when it comes
        nearer than that."""
        for name in sensors or obs.ranges:
            limit = min(self.settings.guard_distance, (floors or {}).get(name, np.inf))
            value = obs.ranges[name].range
            if value == -np.inf or (np.isfinite(value) and value < limit):
                raise SensingError(OBSTACLE, f"{name} read {describe_reading(value)} m, "
                                             f"nearer than the guard distance {limit:g} m, "
                                             f"during the {motion}")
        if self.facing is not None:
            normal, max_tilt = self.facing
            tilt = float(np.arccos(np.clip(-rotation(obs.tool)[:, 2] @ normal, -1.0, 1.0)))
            if tilt > max_tilt:
                raise SensingError(NOT_FOUND, f"the face the compliance follows turned the "
                                              f"tool {np.degrees(tilt):.1f} deg from the "
                                              "hypothesized normal, past the "
                                              f"{np.degrees(max_tilt):.1f} deg the "
                                              f"hypothesis allows, during the {motion} "
                                              "(another surface?)")


def move_to(run: Run, target, phase: str, motion: str, compliance=None,
            free=ALL_FREE, guarded=True, floors=None):
    """A motion to a tool pose (world), compliant or not; returns the last observation.

    With ``compliance``, only the ``free`` components are servoed (the controller holds
    the others) and the frontal readings must stay valid. ``floors``: see ``Run.guard``.
    """
    s = run.settings
    invalid = InvalidReadings(s, motion, compliance)
    obs = run.obs
    while True:
        twist, distance, angle = servo_twist(obs.tool, target, run.speed, s.angular_speed,
                                             s.servo_gain, free)
        if distance < s.position_tolerance and angle < s.angle_tolerance:
            return obs
        obs = yield from run.command(twist, compliance, phase, motion)
        if guarded:
            run.guard(obs, motion, floors=floors)
        if compliance is not None:
            invalid.check(obs, compliance.sensors)


#: Samples in a row a selected sensor may read past the surface (farther than
#: ``off_surface`` beyond its setpoint) before a compliant motion ends: beyond the noise of
#: a far, dark surface (seen: single readings 2 cm long at 0.19 m), well within the
#: 0.2 s of ``invalid_time``.
FALLEN_SAMPLES = 3


class InvalidReadings:
    """Ends a compliant motion when a selected sensor, for ``invalid_time``, reads no
    distance (OUT_OF_RANGE) or one nearer than ``off_surface`` to its setpoint; and
    after FALLEN_SAMPLES samples in a row when one reads farther than ``off_surface`` past
    it (NOT_FOUND: the beam has left the surface, which is not the face hypothesized). A
    beam off the face's end is no noise, and the compliance would follow it down: seen,
    a pair moving along a block's top, one beam over an L block's notch, turned a finger
    down onto the top in the 0.2 s of ``invalid_time``."""

    def __init__(self, settings: Settings, motion: str, compliance=None):
        self.settings, self.motion, self.since = settings, motion, {}
        self.fallen = {}                  # samples in a row past the surface, by sensor
        self.setpoints = {} if compliance is None else dict(
            zip(compliance.sensors, compliance.setpoints, strict=True))

    def check(self, obs: Observation, sensors) -> None:
        for name in sensors:
            reading = obs.ranges[name]
            lo, hi = self.settings.ranges[name]
            setpoint = self.setpoints.get(name)
            in_range = reading.valid and lo <= reading.range <= hi
            on_surface = setpoint is None or (
                in_range and abs(reading.range - setpoint) <= self.settings.off_surface)
            if in_range and on_surface:
                self.since.pop(name, None)
                self.fallen.pop(name, None)
                continue
            start = self.since.setdefault(name, obs.time)
            past = (in_range and setpoint is not None
                    and reading.range > setpoint + self.settings.off_surface)
            self.fallen[name] = self.fallen.get(name, 0) + 1 if past else 0
            fallen = self.fallen[name] >= FALLEN_SAMPLES
            if obs.time - start < self.settings.invalid_time and not fallen:
                continue
            if not in_range:
                raise SensingError(OUT_OF_RANGE, f"{name} read "
                                   f"{describe_reading(reading.range)} for "
                                   f"{obs.time - start:.2f} s during the {self.motion}: the "
                                   "surface is not within its range")
            raise SensingError(NOT_FOUND, f"{name} read {reading.range:.3f} m, more than "
                               f"{self.settings.off_surface:g} m from the standoff "
                               f"{setpoint:g} m, for {obs.time - start:.2f} s during the "
                               f"{self.motion}: its beam left the surface (the face is not "
                               "where hypothesized, or smaller)")


def guarded_approach(run: Run, standoff: float, max_travel: float, phase: str,
                     motion: str = "guarded approach"):
    """Along the tool z until both frontal sensors read within reach of the standoff.

    Stops when both read at most ``standoff + 0.25 standoff``; raises NOT_FOUND after
    ``max_travel`` (m) with no surface, when one beam reaches the standoff while the
    other reads a distance farther than ``off_surface`` past it (not on one face), or
    when one reads no valid distance (NaN, REP 117) for ``invalid_time``: its finger
    then goes unguarded towards the face (seen: a finger whose sensor failed came down
    onto a wedge's slope while the other beam still read it far).
    """
    s = run.settings
    speed = min(run.speed, s.approach_speed)
    start = run.obs.tool[:3].copy()
    reach = 1.25 * standoff
    obs = run.obs
    blind = {}                              # when each pair sensor began to read NaN
    while True:
        near = [obs.ranges[n].range for n in s.pair]
        if all(np.isfinite(d) and d <= reach for d in near):
            return obs
        for name, d in zip(s.pair, near, strict=True):
            if not np.isnan(d):
                blind.pop(name, None)
            elif obs.time - blind.setdefault(name, obs.time) >= s.invalid_time:
                raise SensingError(NOT_FOUND, f"{name} read no valid distance (NaN) for "
                                   f"{obs.time - blind[name]:.2f} s during the {motion}: "
                                   "its finger cannot be guarded towards the face (its "
                                   "spot on an edge, or the sensor failing)")
        close = [n for n, d in zip(s.pair, near, strict=True) if np.isfinite(d)
                 and d <= standoff]
        far = [n for n, d in zip(s.pair, near, strict=True) if np.isfinite(d)
               and d > standoff + s.off_surface]
        if close and far:
            raise SensingError(NOT_FOUND, f"{close[0]} reads the standoff and {far[0]} "
                               f"{obs.ranges[far[0]].range:.3f} m: the beams are not on one "
                               "face (the face is not where hypothesized, or smaller than "
                               "the pair's span)")
        travelled = float(np.linalg.norm(obs.tool[:3] - start))
        if travelled > max_travel:
            seen = ", ".join(f"{n} {describe_reading(d)}" for n, d in zip(s.pair, near,
                                                                         strict=True))
            raise SensingError(NOT_FOUND, f"no surface within {reach:.3f} m of the frontal "
                               f"sensors after {travelled:.3f} m of guarded approach "
                               f"(readings {seen})")
        obs = yield from run.command([0.0, 0.0, speed, 0.0, 0.0, 0.0], None, phase, motion)
        run.guard(obs, motion)


def settle(run: Run, compliance: Compliance, phase: str, motion: str, hold=None,
           free=COMPLIANT_FREE):
    """Hold still under compliance until the frontal pair is at the standoff.

    Settled when, over the last ``settle_time``, every selected reading is valid, the
    mean error of each is within ``settle_tolerance`` and the tool moved less than
    ``position_tolerance``. ``hold`` (a tool pose in world) is servoed in the ``free``
    components meanwhile. Returns the settled window of observations (a list, the last
    one latest).
    """
    s = run.settings
    invalid = InvalidReadings(s, motion, compliance)
    window: deque = deque()
    start = run.obs.time
    obs = run.obs
    while True:
        window.append(obs)
        while window and obs.time - window[0].time > s.settle_time:
            window.popleft()
        if obs.time - window[0].time >= s.settle_time - 1e-9 and _settled(window, compliance,
                                                                          s):
            return list(window)
        if obs.time - start > s.settle_timeout:
            means = ", ".join(
                f"{n} {np.mean([o.ranges[n].range for o in window]):.4f} m"
                for n in compliance.sensors)
            raise SensingError(TIMEOUT, f"the compliance did not settle the frontal pair at "
                               f"{compliance.setpoints[0]:g} m within {s.settle_timeout:g} s "
                               f"({motion}; mean readings over the last {s.settle_time:g} s: "
                               f"{means}; with the simulator, its synchronous mode closes "
                               "the loop without transport delays, lockstep does not)")
        twist = STOP
        if hold is not None:
            twist, _, _ = servo_twist(obs.tool, hold, run.speed, s.angular_speed,
                                      s.servo_gain, free)
        obs = yield from run.command(twist, compliance, phase, motion)
        run.guard(obs, motion)
        invalid.check(obs, compliance.sensors)


def _settled(window, compliance: Compliance, s: Settings) -> bool:
    for name, setpoint in zip(compliance.sensors, compliance.setpoints, strict=True):
        values = np.array([o.ranges[name].range for o in window])
        if not np.all(np.isfinite(values)):
            return False
        if abs(float(np.mean(values)) - setpoint) > s.settle_tolerance:
            return False
    moved = np.linalg.norm(window[-1].tool[:3] - window[0].tool[:3])
    return bool(moved < s.position_tolerance)


def turn_about_tool_z(run: Run, angle: float, compliance: Compliance, phase: str,
                      motion: str = "compliant rotation"):
    """Rotate the tool by ``angle`` (rad) about its own z axis under compliance.

    The turn is measured from the reported poses: the angle of the start pose's x axis
    to the current one about the tool z.
    """
    s = run.settings
    invalid = InvalidReadings(s, motion, compliance)
    r0 = rotation(run.obs.tool)
    obs = run.obs
    while True:
        r_rel = r0.T @ rotation(obs.tool)
        remaining = angle - float(np.arctan2(r_rel[1, 0], r_rel[0, 0]))
        if abs(remaining) < 0.1 * s.angle_tolerance:
            return obs
        rate = float(np.clip(s.servo_gain * remaining, -s.angular_speed, s.angular_speed))
        obs = yield from run.command([0.0, 0.0, 0.0, 0.0, 0.0, rate], compliance, phase,
                                     motion)
        run.guard(obs, motion)
        invalid.check(obs, compliance.sensors)


@dataclass(frozen=True)
class Crossing:
    """Where a guarded motion across an edge found it.

    Attributes
    ----------
    on_face : Observation
        The last observation whose watched reading was still on the face.
    off_face : Observation
        The one that completed the change.
    face_distance : float
        The mean watched reading while the whole beam was on the face (m): the distance
        to the face at the edge, which the last readings before the change, pulled by the
        part of the beam already past it, do not give.
    face_variance : float
        Its variance (m^2): the readings' over their number.
    travelled : float
        From the start of the motion to ``on_face`` (m).
    """

    on_face: Observation
    off_face: Observation
    face_distance: float
    face_variance: float
    travelled: float


def cross_edge(run: Run, sensor: str, direction, max_travel: float, phase: str,
               motion: str):
    """A guarded motion along ``direction`` (unit, tool frame), compliance off, watching
    ``sensor`` for the sudden change of distance at an edge.

    The reference is the mean reading of the first samples of the motion; readings that
    are not distances, or differ from the reference by more than ``jump_threshold`` and
    four of their standard deviations, for ``jump_samples`` samples in a row are the
    change (one noisy reading is not). The on-face observation is the last before them
    whose reading was within two standard deviations of the reference (the readings just
    before the change are already pulled by the part of the beam past the edge).
    """
    s = run.settings
    speed = min(run.speed, s.crossing_speed)
    twist = np.zeros(6)
    twist[:3] = speed * np.asarray(direction, dtype=float)
    start = run.obs.tool[:3].copy()
    history: deque = deque(maxlen=400)
    reference = []
    run_length = 0
    obs = run.obs
    while True:
        reading = obs.ranges[sensor]
        if len(reference) < 10:
            if not reading.valid:
                raise SensingError(NOT_FOUND, f"{sensor} read "
                                   f"{describe_reading(reading.range)} at the start of the "
                                   f"{motion}: it is not over the face (the edge is nearer "
                                   "than hypothesized)")
            reference.append(reading.range)
            history.append(obs)
        else:
            ref = float(np.mean(reference))
            std = float(np.sqrt(max(reading.variance, 0.0)))
            jump = max(s.jump_threshold, 4.0 * std)
            changed = not reading.valid or abs(reading.range - ref) > jump
            run_length = run_length + 1 if changed else 0
            history.append(obs)
            if run_length >= s.jump_samples:
                return _crossing(s, sensor, list(history), run_length, ref, start)
        travelled = float(np.linalg.norm(obs.tool[:3] - start))
        if travelled > max_travel:
            raise SensingError(NOT_FOUND, f"{sensor} saw no edge in {travelled:.3f} m of "
                               f"the {motion} (reading {reading.range:.4f} m throughout)")
        obs = yield from run.command(twist, None, phase, motion)
        run.guard(obs, motion, [n for n in obs.ranges if n != sensor])


def _crossing(s: Settings, sensor: str, history: list, run_length: int, ref: float,
              start) -> Crossing:
    """The Crossing of a detected change (``history`` ends with the changed samples)."""
    before = history[:-run_length]
    on_face = before[-1]
    for earlier in reversed(before):
        r = earlier.ranges[sensor]
        if abs(r.range - ref) <= 2.0 * np.sqrt(max(r.variance, 1e-12)):
            on_face = earlier
            break
    # The whole beam was on the face a spot diameter before.
    spot = 2.0 * ref * np.tan(0.5 * s.fields_of_view[sensor])
    whole = [o for o in before
             if np.linalg.norm(o.tool[:3] - on_face.tool[:3]) >= spot] or before[:1]
    values = np.array([o.ranges[sensor].range for o in whole])
    variances = np.array([o.ranges[sensor].variance for o in whole])
    return Crossing(on_face, history[-1], float(values.mean()),
                    float(variances.mean() / len(values)),
                    float(np.linalg.norm(on_face.tool[:3] - start)))


#: How much nearer than where it started a sensor inside the guard distance may read
#: during a retreat before the retreat stops (m): well past the readings' noise (0.25 mm
#: standard deviation at 2.5 cm, square to a white face: april_description's cell.yaml).
RETREAT_SLACK = 0.002
#: The motion that moves the fingers.
OPENING = "opening"


def set_opening(run: Run, opening: float, phase: str):
    """The fingers to ``opening`` (m), the arm held still and every sensor guarding (a
    lateral sensor that comes nearer than the guard distance as its finger moves stops
    it; one that starts inside it, from where it starts: ``retreat_floors``). Nothing to
    do when they are there (within ``opening_tolerance``; a driver that does not say is
    taken at the cell's default opening, and cannot be moved from it: ROBOT_STOPPED).
    Each command asks for the opening: the runner asks the driver once
    (april_interfaces SetGripper), and a refusal ends the goal; the goal's timeout bounds
    the wait."""
    s = run.settings

    def there(obs) -> bool:
        now = s.default_opening if obs.opening is None else obs.opening
        return abs(now - opening) <= s.opening_tolerance

    if there(run.obs):
        return run.obs
    if run.obs.opening is None:
        raise SensingError(ROBOT_STOPPED, f"the goal needs the gripper at {opening:g} m and "
                           "the driver does not say where its fingers are (taken at the "
                           f"cell's {s.default_opening:g} m)")
    floors = retreat_floors(run.obs, s.guard_distance)
    while True:
        obs = yield from run.command(STOP, None, phase, OPENING, opening=opening)
        run.guard(obs, OPENING, floors=floors)
        if there(obs):
            return obs


def retreat_floors(obs: Observation, guard_distance: float) -> dict:
    """The guard of a retreat that starts with sensors inside the guard distance (left
    there by the motion before, which stopped at it): each such sensor's reading less
    RETREAT_SLACK (m, by sensor). The retreat moves away; it still stops for a sensor
    that comes nearer than where it started (beyond the readings' noise)."""
    return {name: reading.range - RETREAT_SLACK for name, reading in obs.ranges.items()
            if np.isfinite(reading.range) and reading.range < guard_distance}


def transfer(run: Run, target, phase: str, reference_height: float):
    """Get to ``target`` (a tool pose in world) from wherever the tool is, guarded: up to
    a safe height first (``transfer_height`` above ``reference_height``, or the current
    height if higher), across above the target, then down to it. A retreat that starts
    inside the guard distance is guarded from where it starts (``retreat_floors``)."""
    s = run.settings
    here = run.obs.tool
    height = max(here[2], target[2], reference_height + s.transfer_height)
    if here[2] < height - s.position_tolerance:
        up = here.copy()
        up[2] = height
        yield from move_to(run, up, phase, "retreat",
                           floors=retreat_floors(run.obs, s.guard_distance))
    above = np.array(target, dtype=float)
    above[2] = height
    yield from move_to(run, above, phase, "transfer")
    return (yield from move_to(run, target, phase, "descent"))
