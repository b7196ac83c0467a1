"""Planning a sensing goal's motions: the settings they are made with, the pose servo,
and the tool poses the robot reaches (pure: no rclpy, no pybullet).

``Settings`` is how the motions are made: from the cell file (sensor mounts, ranges and
fields of view, the gripper on the flange and its opening) and from the sensing server's
parameters, whose one table, ``PARAMETERS``, gives each one's default, range and meaning:
``Settings`` takes its defaults from it, the server declares it, its docstring and
docs/sensing.md list it. A goal's motions are made with the Settings at its opening
(``at_opening``: the sensor mounts, the pair's span and the compliance's C follow the
fingers); ``fitting_opening`` is the largest opening whose frontal pair a face's room
takes. ``servo_twist`` is the pose servo every motion of april_sensing.motions steps
with; ``reachability`` and ``most_reachable`` choose among candidate tool orientations by
inverse kinematics from the current joints, before anything moves.

Frames and units: poses are location vectors ``(px, py, pz, psi, theta, phi)`` of the tool
frame R in the world frame (m, rad; april_spmodel), twists are
``(vx, vy, vz, wx, wy, wz)`` in the tool frame (m/s, rad/s).
"""

from dataclasses import dataclass, field, replace

import numpy as np

import april_spmodel as sp
from april_control import compliance as law
from april_description import puma560
from april_description.parameters import Parameter
from april_sensing.observations import ALL_FREE, OUT_OF_REACH, Compliance, SensingError

#: A sensed feature further than this quantile of chi-square from the hypothesis, or from
#: the previous estimate it is to be fused with, is not the same feature
#: (april_sensing.runner); nor is a face the compliance turns the tool to further from the
#: hypothesized normal than the hypothesis allows at it (april_sensing.strategies.
#: followed_tilt).
FUSION_GATE = 0.999
#: Poses between two of a goal's planned poses (and from where the tool is to the first)
#: that ``reachability`` checks as well, at least: the motions turn the wrist on the way,
#: and one whose two ends are clear of a singularity may pass through it. More where the
#: tool turns further, at most PATH_TURN_STEP (rad) apart.
PATH_SAMPLES = 4
PATH_TURN_STEP = np.pi / 8

#: The sensing server's parameters that configure ``Settings`` (same names): the default,
#: range and meaning of each. The server (april_sensing.sensing_node) declares them
#: read-only with these descriptors, beside its own NODE_PARAMETERS.
PARAMETERS = {
    "c1": Parameter(-8.0, "Frontal pair gain on vz, (m/s)/m (negative is stable in this "
                          "cell: docs/control.md)", -100.0, 100.0),
    "c2": Parameter(-100.0, "Frontal pair gain on wx, (rad/s)/m (negative is stable in "
                            "this cell: docs/control.md)", -2000.0, 2000.0),
    "speed": Parameter(0.05, "Largest tool speed of the motions, m/s (a goal's speed_limit "
                             "lowers all linear speeds)", 1e-3, 0.25),
    "angular_speed": Parameter(0.4, "Largest tool turn rate, rad/s", 1e-3, 2.0),
    "approach_speed": Parameter(0.02, "Speed of the guarded approach, m/s", 1e-3, 0.1),
    "crossing_speed": Parameter(0.004, "Speed of the guarded motion across an edge, m/s",
                                1e-4, 0.05),
    "clearance": Parameter(0.04, "The guarded approach starts this far from the face beyond "
                                 "standoff and search, m", 0.0, 0.3),
    "transfer_height": Parameter(0.12, "Transfers pass this high over the feature, m", 0.0,
                                 0.5),
    "search": Parameter(0.03, "How far past the hypothesis to look, at least (or three of "
                              "its standard deviations), m", 0.0, 0.3),
    "guard_distance": Parameter(0.025, "A sensor reading nearer stops the motion, m", 0.0,
                                0.3),
    "settle_tolerance": Parameter(0.001, "Mean standoff error that counts as settled, m",
                                  1e-5, 0.05),
    "settle_time": Parameter(0.2, "Settled for this long before storing a frame; its "
                                  "readings are averaged, s", 0.01, 5.0),
    "settle_timeout": Parameter(8.0, "Longest wait to settle, s", 0.1, 60.0),
    "end_margin": Parameter(0.02, "Edge points at least this far from the hypothesized "
                                  "ends, m", 0.0, 0.2),
    "face_inset": Parameter(0.055, "An edge's face is sensed this far in from the edge "
                                   "(halfway across a face narrower than twice it), m",
                            0.0, 0.3),
    "pair_margin": Parameter(0.005, "Room kept beyond each beam of the frontal pair when the "
                                    "server chooses a goal's opening (a plane's region "
                                    "holds the span and twice this), m", 0.0, 0.05),
    "crossing_start": Parameter(0.02, "Guarded crossings start this far in from the "
                                      "hypothesized edge, m", 0.0, 0.2),
    "jump_threshold": Parameter(0.005, "Smallest change of distance that marks an edge, m",
                                1e-4, 0.1),
    "controller_timeout": Parameter(0.5, "No compliance status for this long, while a "
                                         "motion needs compliance, aborts the goal, s of "
                                         "sim time", 0.01, 10.0),
    "goal_timeout": Parameter(180.0, "Longest a goal may take unless it gives its own "
                                     "timeout, s of sim time (and of wall time waiting for "
                                     "the controller and the driver before it starts)", 1.0,
                              3600.0),
}


@dataclass(frozen=True)
class Settings:
    """How the motions are made (m, m/s, rad, rad/s, s).

    From the cell file (``from_cell``): ``mounts`` (sensor -> ``^R x_S``, shape (6,)) at
    ``opening`` (m), ``ranges`` (sensor -> (min, max), m), ``fields_of_view`` (sensor ->
    rad), ``tool_in_flange`` ((4, 4), m), ``design_span`` (the frontal pair's span at the
    cell's default opening, m: the one the gains ``c1``, ``c2`` and their stability are
    for) and ``cell`` (the april_description Cell, for the mounts at another opening).
    ``at_opening`` makes the Settings of another opening: a goal's.

    The sensing server's parameters: the fields named in ``PARAMETERS``, their defaults
    from it (its descriptions give each one's meaning and unit).

    Fixed here, not parameters:

    pair
        The frontal sensors the compliant motions hold at the standoff.
    servo_gain
        Proportional gain of the pose servo (1/s). The robot's answer to a twist comes
        four control periods late through a 15 ms lag (april_sim's robot controller); a
        proportional servo on that loop settles without overshoot up to about 6/s, and
        this one is 5/s (a time constant of 0.2 s; at 2/s, the tails of the turns and
        short moves took most of a plane goal: docs/sensing.md).
    invalid_time
        How long a compliant motion tolerates a frontal reading that is not a distance, or
        off the surface, before it ends (s).
    off_surface
        A frontal reading this far from the standoff has left the surface (m).
    edge_lateral_std
        Standard deviation of an edge point across the beam (m), from the Monte Carlo of
        docs/sensing.md.
    jump_samples
        Changed readings in a row that make an edge.
    position_tolerance, angle_tolerance
        When a pose servo has arrived (m, rad).
    max_condition
        Largest Jacobian condition number a planned pose may have.
    joint_margin
        Smallest distance a planned pose may keep from a joint limit (rad).
    max_turn
        Largest turn a plan may ask of the tool between two poses (rad): a pose servo
        turns by the shortest way, which is ambiguous near a half turn.
    opening_tolerance
        When the fingers have reached the opening asked for (m).
    """

    mounts: dict
    ranges: dict
    fields_of_view: dict
    tool_in_flange: np.ndarray
    pair: tuple = ("rf", "lf")
    c1: float = PARAMETERS["c1"].default
    c2: float = PARAMETERS["c2"].default
    speed: float = PARAMETERS["speed"].default
    angular_speed: float = PARAMETERS["angular_speed"].default
    approach_speed: float = PARAMETERS["approach_speed"].default
    crossing_speed: float = PARAMETERS["crossing_speed"].default
    servo_gain: float = 5.0
    clearance: float = PARAMETERS["clearance"].default
    transfer_height: float = PARAMETERS["transfer_height"].default
    search: float = PARAMETERS["search"].default
    guard_distance: float = PARAMETERS["guard_distance"].default
    settle_tolerance: float = PARAMETERS["settle_tolerance"].default
    settle_time: float = PARAMETERS["settle_time"].default
    settle_timeout: float = PARAMETERS["settle_timeout"].default
    invalid_time: float = 0.2
    edge_lateral_std: float = 0.0005
    off_surface: float = 0.02
    jump_threshold: float = PARAMETERS["jump_threshold"].default
    jump_samples: int = 3
    end_margin: float = PARAMETERS["end_margin"].default
    face_inset: float = PARAMETERS["face_inset"].default
    crossing_start: float = PARAMETERS["crossing_start"].default
    controller_timeout: float = PARAMETERS["controller_timeout"].default
    position_tolerance: float = 0.001
    angle_tolerance: float = 0.003
    goal_timeout: float = PARAMETERS["goal_timeout"].default
    max_condition: float = 25.0
    joint_margin: float = np.radians(5.0)
    max_turn: float = np.radians(150.0)
    pair_margin: float = PARAMETERS["pair_margin"].default
    opening_tolerance: float = 0.0005
    opening: float | None = None
    design_span: float | None = None
    cell: object = field(default=None, repr=False, compare=False)

    @classmethod
    def from_cell(cls, cell, **values):
        """Settings for an april_description Cell at its default opening, with ``values``
        overriding defaults."""
        return cls(
            mounts={n: sp.matrix_to_location(s.mount) for n, s in cell.sensors.items()},
            ranges={n: (s.model.min_range, s.model.max_range)
                    for n, s in cell.sensors.items()},
            fields_of_view={n: s.model.field_of_view for n, s in cell.sensors.items()},
            tool_in_flange=cell.gripper.tool_in_flange, opening=cell.gripper.opening,
            design_span=cell.gripper.pair_span(), cell=cell, **values)

    def at_opening(self, opening: float) -> "Settings":
        """These settings with the gripper at ``opening`` (m): the sensor mounts there (and
        so ``pair_span`` and ``frontal_compliance``). Raises ValueError for an opening
        outside the cell's travel, or without a cell (another than ``opening``)."""
        if opening == self.opening:
            return self
        if self.cell is None:
            raise ValueError(f"Settings without a cell cannot move the fingers to {opening} m")
        opening = self.cell.gripper.check_opening(opening)
        return replace(self, opening=opening, mounts={
            n: sp.matrix_to_location(m) for n, m in self.cell.mounts(opening).items()})

    @property
    def travel(self) -> tuple:
        """``(min, max)`` of the opening (m): the cell's, or this opening alone without."""
        return self.cell.gripper.travel if self.cell is not None else (self.opening,) * 2

    @property
    def default_opening(self) -> float | None:
        """The cell's default opening (m), the one ``design_span`` is for."""
        return self.cell.gripper.opening if self.cell is not None else self.opening

    @property
    def pair_span(self) -> float:
        """Distance between the frontal pair's beams (m), at these settings' opening (the
        cell's default for the server's own Settings)."""
        a, b = (self.mounts[s][:3] for s in self.pair)
        return float(np.linalg.norm(a - b))

    def span_at(self, opening: float) -> float:
        """The frontal pair's span at ``opening`` (m): the opening plus a finger's
        thickness."""
        return self.pair_span + float(opening) - (self.opening or 0.0)

    def frontal_compliance(self, standoff: float) -> Compliance:
        """The paper's C for the frontal pair (april_control.compliance.frontal_gain),
        ``c2`` scaled from ``design_span`` to the pair's span: the loop's gain in angle
        is the one the gains were designed for, at any opening."""
        span = {} if self.design_span is None else {"span": self.pair_span,
                                                    "design_span": self.design_span}
        return Compliance(tuple(self.pair), law.frontal_gain(self.c1, self.c2, **span),
                          (float(standoff), float(standoff)))

    def spot(self, sensor: str, distance: float) -> np.ndarray:
        """Where a sensor's beam is ``distance`` away, in the tool frame (m), shape (3,)."""
        return sp.oplus(self.mounts[sensor], [distance, 0, 0, 0, 0, 0])[:3]


def fitting_opening(settings: Settings, room: float, margin: float | None = None) -> float:
    """The largest opening (m) whose frontal pair fits across ``room`` (m) with ``margin``
    (m; ``pair_margin`` if None) beyond each beam (span + 2 margin <= room), at most the
    cell's default opening and at least the travel's least (which may not fit: the caller
    checks), to the micrometre."""
    lo, hi = settings.travel
    margin = settings.pair_margin if margin is None else margin
    best = settings.default_opening + (room - 2.0 * margin
                                       - settings.span_at(settings.default_opening))
    return float(np.clip(np.round(best, 6), lo, min(hi, settings.default_opening)))


def rotation(x) -> np.ndarray:
    """The rotation matrix (3, 3) of a location vector."""
    return sp.angles_to_rotation(np.asarray(x, dtype=float)[3:])


def location(r: np.ndarray, p) -> np.ndarray:
    """The location vector of a frame with axes ``r`` (3, 3) and origin ``p`` (3,)."""
    return np.concatenate([np.asarray(p, dtype=float), sp.rotation_to_angles(r)])


def servo_twist(tool, target, speed: float, angular_speed: float, gain: float,
                free=ALL_FREE):
    """The tool-frame twist that takes ``tool`` towards ``target`` (both in world).

    Proportional in the tool frame (``gain``, 1/s), the linear and angular parts each
    limited in norm to ``speed`` (m/s) and ``angular_speed`` (rad/s). ``free`` (shape (6,),
    0 or 1) masks the components a compliance controller is holding.

    Returns
    -------
    twist : ndarray, shape (6,)
    distance, angle : float
        The remaining error over the free components (m, rad).
    """
    relative = sp.oplus(sp.ominus(tool), target)
    error = np.concatenate([relative[:3], sp.rotation_vector(rotation(relative))]) * free
    twist = gain * error
    for part, limit in ((slice(0, 3), speed), (slice(3, 6), angular_speed)):
        norm = float(np.linalg.norm(twist[part]))
        if norm > limit:
            twist[part] *= limit / norm
    return twist, float(np.linalg.norm(error[:3])), float(np.linalg.norm(error[3:]))


def turn_angle(a, b) -> float:
    """The angle (rad) of the rotation between the orientations of two locations."""
    return float(np.linalg.norm(sp.rotation_vector(rotation(a).T @ rotation(b))))


def reachability(settings: Settings, joints, poses, tool=None) -> float:
    """How well the robot reaches a sequence of tool poses (world) from ``joints``.

    Inverse kinematics from ``joints`` to each pose in turn, each from the previous
    solution, as the motions would go. Returns the smallest joint-limit margin (rad) over
    the poses, or -inf if a pose is not reached, or the Jacobian's condition number
    passes ``max_condition`` (near a singularity the robot slows and stops), there or at
    one of the poses on the way to it from the one before (from ``tool``, when given, to
    the first; PATH_SAMPLES of them at least, and at most PATH_TURN_STEP apart in turn):
    the position moved straight and the orientation turned about one axis (``between``),
    as the servo turns it (the margin is the planned poses' only). With ``tool`` (the reported pose
    the motions start from), also -inf if a turn from one pose to the next passes
    ``max_turn``: the servo turns by the shortest way from the reported (noisy) pose, the
    plan from the joints, and near a half turn the two could turn opposite ways.
    """
    q = np.asarray(joints, dtype=float)
    path = list(poses) if tool is None else [tool, *poses]
    if tool is not None:
        if any(turn_angle(a, b) > settings.max_turn for a, b in zip(path, path[1:], strict=False)):
            return -np.inf
    worst = np.inf
    for k, pose in enumerate(poses):
        before = k + len(path) - len(poses) - 1          # the pose before it on the path
        on_the_way = () if before < 0 else between(path[before], pose, max(
            PATH_SAMPLES, int(np.ceil(turn_angle(path[before], pose) / PATH_TURN_STEP))))
        for p in (*on_the_way, pose):
            q, converged = puma560.inverse_kinematics(sp.location_to_matrix(p), q,
                                                      settings.tool_in_flange,
                                                      iterations=100, tolerance=1e-5)
            if not converged:
                return -np.inf
            if puma560.condition(q, settings.tool_in_flange) > settings.max_condition:
                return -np.inf
        worst = min(worst, puma560.limit_margin(q))
    return float(worst)


def between(a, b, n: int) -> list:
    """``n`` locations (6,) evenly between the locations ``a`` and ``b`` (world, m and
    rad), ends left out: the position moved straight, the orientation turned about the
    one axis from ``a``'s to ``b``'s."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    r_a = rotation(a)
    w = sp.rotation_vector(r_a.T @ rotation(b))
    out = []
    for s in np.arange(1, n + 1) / (n + 1):
        out.append(location(r_a @ sp.rotation_vector_to_matrix(s * w),
                            a[:3] + s * (b[:3] - a[:3])))
    return out


def most_reachable(settings: Settings, joints, candidates, what: str, tool=None):
    """The index of the candidate (a sequence of tool poses) best within the joint
    limits (``reachability``, with ``tool`` the pose the motions start from); raises
    OUT_OF_REACH if none keeps ``joint_margin``. Without ``joints`` (not known) the first
    candidate."""
    if joints is None:
        return 0
    margins = [reachability(settings, joints, poses, tool) for poses in candidates]
    best = int(np.argmax(margins))
    if margins[best] < settings.joint_margin:
        raise SensingError(OUT_OF_REACH, f"no tool orientation for the {what} keeps the "
                           f"joints {np.degrees(settings.joint_margin):g} deg inside their "
                           f"limits and the Jacobian's condition number under "
                           f"{settings.max_condition:g}, with turns of at most "
                           f"{np.degrees(settings.max_turn):g} deg")
    return best
