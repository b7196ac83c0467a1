"""The data-driven sensing strategies of Fig. 3 and 4, and the goal they run for.

Pure Python (no rclpy, no pybullet). april_sensing.goals's ``check_goal`` makes the
``Goal`` of a SenseFeature goal's fields, or refuses it naming the field. ``strategy`` is
the goal's motions (april_sensing.motions) and estimate (april_spmodel) as one generator
(``sense_plane``, ``sense_edge`` or ``sense_vertex``): it yields a command per sample,
is sent the next observation, and returns the ``Feature`` sensed. april_sensing.runner's
``Sequencer`` runs it and makes the goal's ``Outcome``.

Hypothesis frames (world, m and rad), as the goal gives them:

PLANE
    origin a point of the face, z its outward normal. ``length``: the side of the square
    region around the origin the frontal pair may use (at least the pair's span).
EDGE
    origin at one end of the edge, x along it, z the outward normal of the face the
    sensors follow, y into that face. ``length``: the edge's length; ``width``: the face's
    extent across it (0: unknown, room enough at ``face_inset``).
VERTEX
    origin at the vertex, z the outward normal of a face meeting there, x and y along the
    two edges of that face that meet at the vertex (the face on their positive sides).
    ``length``: how far along each edge to probe; ``width`` as an edge's.

The opening: a goal's ``opening`` (m), or when it gives none the one ``check_goal``
(april_sensing.goals) chooses, the largest (up to the cell's default) whose frontal pair fits with
``pair_margin`` beyond each beam (april_sensing.planning.fitting_opening): across a
plane's region; for an edge or a vertex, across the face at the inset its plane is sensed
at (``face_inset``, or halfway across a face narrower than twice it) and along the edge
within ``end_margin`` of each end. The strategy moves the fingers there first (the motion
"opening"), and its motions are made with the Settings at that opening (the mounts, the
pair's span, C scaled to it: april_sensing.planning.Settings.at_opening).

Sensed features follow april_interfaces/msg/Feature: a plane's frame has z along the
outward normal and its origin in the middle of the first frontal pair; an edge's is eq.
(8)'s, origin at the first sensed point, x towards the second; a vertex's has the world's
axes.
"""

import numpy as np

import april_spmodel as sp
from april_sensing.goals import Feature, Goal, face_inset
from april_sensing.motions import (
    Run,
    cross_edge,
    guarded_approach,
    move_to,
    set_opening,
    settle,
    transfer,
    turn_about_tool_z,
)
from april_sensing.observations import BAD_GOAL, COMPLIANT_FREE, OUT_OF_RANGE, SensingError
from april_sensing.planning import (
    FUSION_GATE,
    Settings,
    location,
    most_reachable,
    rotation,
)
from april_sensing.recovery import leave_joint_limits, leave_singularity
from april_spmodel import chi2

# --------------------------------------------------------------------------------------------
# Sensed frames from observations (eq. 7)
# --------------------------------------------------------------------------------------------

def pair_frame(settings: Settings, window):
    """Fig. 3b: the frame of the frontal pair's two points, in world, from the readings
    of a settled window of observations.

    Each sample's two points are carried to the world with its reported pose and
    averaged; the means are taken back into the last sample's tool frame, where the pair
    frame is built from the devices' errors (the variance of a mean of n independent
    readings, 1/n of theirs) and then carried to the world with the robot's error once:
    both readings, and all samples of a window far shorter than the robot error's
    correlation time, share it. Returns ``(x, cov, points)``.
    """
    last = window[-1]
    world = {name: [] for name in settings.pair}
    variances = {name: [] for name in settings.pair}
    for obs in window:
        for name in settings.pair:
            reading = obs.ranges[name]
            if not reading.valid:
                raise SensingError(OUT_OF_RANGE, f"{name} read {reading.range} when the "
                                   "pair frame was stored")
            beam = sp.oplus(settings.mounts[name], [reading.range, 0, 0, 0, 0, 0])
            world[name].append(sp.oplus(obs.tool, beam)[:3])
            variances[name].append(reading.variance)
    to_tool = sp.location_to_matrix(sp.ominus(last.tool))
    local = []
    for name in settings.pair:
        mean = np.mean(world[name], axis=0)
        in_tool = to_tool[:3, :3] @ mean + to_tool[:3, 3]
        x_point = np.concatenate([in_tool, settings.mounts[name][3:]])
        cov = np.zeros((6, 6))
        cov[0, 0] = np.mean(variances[name]) / len(window)
        local.append((x_point, cov))
    x_in_tool, cov_in_tool = sp.frame_from_point_pair(*local[0], *local[1],
                                                      x_axis_hint=[0.0, 0.0, 1.0])
    x, cov = sp.sensed_frame(last.tool, last.tool_cov, x_in_tool, cov_in_tool)
    points = np.array([np.mean(world[name], axis=0) for name in settings.pair])
    return x, cov, points


def tool_facing(normal, y_hint, origin) -> np.ndarray:
    """A tool pose (world) looking along ``-normal`` with its y axis as near ``y_hint`` as
    orthogonality allows, origin at ``origin``."""
    z = -np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    y = np.asarray(y_hint, dtype=float) - (np.asarray(y_hint) @ z) * z
    y /= np.linalg.norm(y)
    return location(np.column_stack([np.cross(y, z), y, z]), origin)


def pose_for_spot(settings: Settings, orientation, sensor: str, distance: float, spot):
    """The tool pose with ``orientation`` (a location's angles are used) putting
    ``sensor``'s beam, ``distance`` along it, at ``spot`` (world, m)."""
    r = rotation(orientation)
    return location(r, np.asarray(spot) - r @ settings.spot(sensor, distance))


# --------------------------------------------------------------------------------------------
# The strategies
# --------------------------------------------------------------------------------------------

def _search_distance(settings: Settings, goal: Goal, axis: int) -> float:
    """How far past the hypothesis to look along one of its axes: three of its standard
    deviations there, and at least ``settings.search``."""
    return max(settings.search, 3.0 * float(np.sqrt(goal.hypothesis_cov[axis, axis])))


#: Tool yaws tried for the first pair of a plane (rad, about the face normal).
PLANE_YAWS = np.radians(np.arange(0.0, 360.0, 15.0))


def _turned(x, angle: float) -> np.ndarray:
    """A tool pose turned by ``angle`` about its own z axis."""
    return sp.oplus(x, [0.0, 0.0, 0.0, 0.0, 0.0, angle])


def sense_plane(run: Run, goal: Goal, face):
    """Fig. 3 at the face point ``face`` (a location, z the outward normal): transfer
    above it, guarded approach, compliant approach (F1), a quarter turn about the tool z
    (F2), the plane. The first pair's direction is the one, among ``PLANE_YAWS`` about
    the normal from the face's x axis, that keeps the joints farthest from their limits
    through the turn. Returns the plane Feature."""
    s = run.settings
    r_face = rotation(face)
    normal = r_face[:, 2]
    spot = face[:3]
    height = goal.standoff + s.clearance + _search_distance(s, goal, 2)
    candidates = []
    for yaw in PLANE_YAWS:
        hint = np.cos(yaw) * r_face[:, 0] + np.sin(yaw) * r_face[:, 1]
        above = location(rotation(tool_facing(normal, hint, spot)), spot + normal * height)
        at = above.copy()
        at[:3] = spot + normal * goal.standoff
        # The quarter turn sampled every 1/8 turn: the wrist can pass its singularity
        # between two samples a quarter apart.
        candidates.append([above, at, *(_turned(at, k * np.pi / 8) for k in (1, 2, 3, 4))])
    above = candidates[most_reachable(s, run.obs.joints, candidates, "plane",
                                      run.obs.tool)][0]
    yield from transfer(run, above, "approach", face[2])
    travel = s.clearance + 2 * _search_distance(s, goal, 2)
    yield from guarded_approach(run, goal.standoff, travel, "approach")
    compliance = s.frontal_compliance(goal.standoff)
    run.facing = followed_tilt(goal, normal)
    first = yield from settle(run, compliance, "align", "compliant approach",
                              hold=run.obs.tool)
    x1, c1, points1 = pair_frame(s, first)
    yield from turn_about_tool_z(run, np.pi / 2, compliance, "rotate")
    second = yield from settle(run, compliance, "align", "compliant rotation",
                               hold=run.obs.tool)
    run.facing = None
    x2, c2, points2 = pair_frame(s, second)
    outward = -rotation(first[-1].tool)[:, 2]
    x, cov = sp.plane_from_frames(x1, c1, x2, c2, outward=outward)
    plane = Feature(sp.PLANE, x, cov, np.vstack([points1, points2]))
    run.features.append(plane)
    return plane


#: The least turn of the tool from a face's hypothesized normal that the compliance may
#: make to follow the face it meets (rad): its own transients and the sensing noise.
FOLLOWED_TILT = np.radians(10.0)


def followed_tilt(goal: Goal, normal) -> tuple | None:
    """How far the compliance may turn the tool from the hypothesized ``normal`` (world,
    unit) of the face a plane goal follows: ``(normal, max_tilt)`` for Run.facing, the
    bound the hypothesis's uncertainty in the normal's tilt gives at the FUSION_GATE (2
    dof: the larger axis of its covariance in the turns about the face's x and y; the turn
    about the normal tilts nothing), at least FOLLOWED_TILT; None (no bound) when the goal
    gave no covariance. A face turned further is not the one hypothesized: the plane the
    goal would sense there fails the hypothesis's gate anyway, and following it turns the
    fingers down beside it (seen: a finger onto a wedge's ridge, at the quarter turn over
    a slope hypothesized a quarter turn off)."""
    cov = np.asarray(goal.hypothesis_cov, dtype=float)
    if not np.any(cov):
        return None
    tilt_var = float(np.max(np.linalg.eigvalsh(cov[3:5, 3:5])))
    bound = float(np.sqrt(chi2.ppf(FUSION_GATE, 2) * max(tilt_var, 0.0)))
    return np.asarray(normal, dtype=float), max(bound, FOLLOWED_TILT)


def end_margin(s: Settings, goal: Goal) -> float:
    """How far from each hypothesized end of an edge its points are taken (m): as near the
    ends as the hypothesis allows (three of its position standard deviations along the
    edge, at least ``end_margin``), and no nearer to each other than the pair's span."""
    sigma = float(np.sqrt(max(goal.hypothesis_cov[0, 0], goal.hypothesis_cov[1, 1])))
    return min(max(s.end_margin, 3.0 * sigma), 0.5 * (goal.length - s.pair_span))


def _edge_plan(s: Settings, goal: Goal, edge, plane, r_tool, start: float):
    """For one tool orientation: per end, the watched sensor and the tool pose that puts
    its beam on the face ``start`` in from the edge, near that end; and how far inside
    the face the other sensor then is (m; negative: off the face, past the far side of a
    face whose width the goal gives too)."""
    r_edge = rotation(edge)
    normal = rotation(plane.x)[:, 2]
    plans, inside = [], np.inf
    margin = end_margin(s, goal)
    for along in (margin, goal.length - margin):
        target = sp.oplus(edge, [along, start, 0.0, 0.0, 0.0, 0.0])[:3]
        target = target - ((target - plane.x[:3]) @ normal) * normal    # onto the plane
        best = None
        for watched in s.pair:
            other = next(n for n in s.pair if n != watched)
            offset = r_tool @ (s.spot(other, goal.standoff) - s.spot(watched, goal.standoff))
            a, c = offset @ r_edge[:, 0] + along, offset @ r_edge[:, 1] + start
            margin = min(a, goal.length - a, c - start + 1e-3,
                         goal.width - c if goal.width > 0 else np.inf)
            if best is None or margin > best[0]:
                best = (margin, watched)
        inside = min(inside, best[0])
        pose = pose_for_spot(s, location(r_tool, np.zeros(3)), best[1], goal.standoff,
                             target)
        plans.append((best[1], pose))
    return plans, inside


def sense_edge(run: Run, goal: Goal, edge, plane=None):
    """Fig. 4 for the edge hypothesis ``edge`` (x along it, z the face's outward normal,
    y into the face): the face's plane (unless given); then, near each end, a compliant
    motion onto the face, a guarded motion across the edge watching the frontal sensor
    that crosses it first, and back. The frontal pair lies along or across the edge, as
    the joint limits allow best. Returns the edge Feature."""
    s = run.settings
    r_edge = rotation(edge)
    length = goal.length
    inset = face_inset(s, goal.width)
    if plane is None:
        face = location(r_edge, sp.oplus(edge, [length / 2, inset, 0, 0, 0, 0])[:3])
        plane = yield from sense_plane(run, goal, face)
    normal = rotation(plane.x)[:, 2]
    inward = r_edge[:, 1] - (r_edge[:, 1] @ normal) * normal
    inward /= np.linalg.norm(inward)
    compliance = s.frontal_compliance(goal.standoff)
    # Start the crossings this far into the face from the hypothesized edge: more when the
    # hypothesis is less certain across the edge than the default search allows for.
    start = min(s.crossing_start + _search_distance(s, goal, 1) - s.search, inset)
    options = []
    for hint in (r_edge[:, 0], -r_edge[:, 0], inward, -inward):
        r_tool = rotation(tool_facing(normal, hint, np.zeros(3)))
        plans, inside = _edge_plan(s, goal, edge, plane, r_tool, start)
        if inside > 0:
            options.append((r_tool, plans))
    if not options:
        raise SensingError(BAD_GOAL, f"the edge, {length} m, is too short for the frontal "
                           f"pair ({s.pair_span:.3f} m apart) to stay on the face")
    chosen = most_reachable(s, run.obs.joints, [[p for _, p in plans] for _, plans in options],
                            "edge", run.obs.tool)
    r_tool, plans = options[chosen]
    across = -(r_tool.T @ inward)
    across[2] = 0.0
    across /= np.linalg.norm(across)
    points = []
    # Turn to the pair's orientation over the middle of the face region (where the plane
    # was sensed), before moving along the face: turning on the way would sweep a beam
    # over an edge.
    centre = plane.x[:3] + normal * goal.standoff
    yield from move_to(run, location(rotation(run.obs.tool), centre), "move along the face",
                       "compliant motion over the face", compliance, COMPLIANT_FREE)
    yield from move_to(run, location(r_tool, run.obs.tool[:3]), "move along the face",
                       "compliant turn over the face", compliance, COMPLIANT_FREE)
    for end, (sensor, pose) in enumerate(plans, start=1):
        yield from move_to(run, pose, "move along the face", f"compliant motion to end {end}",
                           compliance, COMPLIANT_FREE)
        window = yield from settle(run, compliance, "move along the face",
                                   f"compliant motion to end {end}", hold=pose)
        crossing = yield from cross_edge(run, sensor, across,
                                         start + 2 * _search_distance(s, goal, 1),
                                         "cross edge", f"guarded motion across the edge "
                                                       f"({sensor}, end {end})")
        points.append(sp.sensor_point(crossing.on_face.tool, crossing.on_face.tool_cov,
                                      s.mounts[sensor], crossing.face_distance,
                                      crossing.face_variance, s.edge_lateral_std**2))
        yield from move_to(run, window[-1].tool, "cross edge", f"back onto the face (end {end})")
    x, cov = sp.edge_from_points(*points[0], *points[1])
    feature = Feature(sp.EDGE, x, cov, np.array([p[0][:3] for p in points]))
    run.features.append(feature)
    return feature


def sense_vertex(run: Run, goal: Goal):
    """A vertex from sensed edges: the face's plane, the edge along the hypothesis x and
    the one along its y, and their least-squares meeting point (with the plane)."""
    s = run.settings
    v = goal.hypothesis
    r_v = rotation(v)
    inset = face_inset(s, goal.width)
    face = location(r_v, sp.oplus(v, [inset, inset, 0, 0, 0, 0])[:3])
    plane = yield from sense_plane(run, goal, face)
    edge_a = yield from sense_edge(run, goal, v, plane)
    # The second edge: from its far end towards the vertex, z the same normal, y into
    # the face (the hypothesis x).
    r_b = np.column_stack([-r_v[:, 1], r_v[:, 0], r_v[:, 2]])
    edge_b = yield from sense_edge(run, goal, location(r_b, v[:3] + goal.length * r_v[:, 1]),
                                   plane)
    x, cov = sp.vertex_from_features([(sp.EDGE, edge_a.x, edge_a.cov),
                                      (sp.EDGE, edge_b.x, edge_b.cov),
                                      (sp.PLANE, plane.x, plane.cov)])
    return Feature(sp.VERTEX, x, cov, np.vstack([edge_a.points, edge_b.points]))


def strategy(run: Run, goal: Goal):
    """The whole goal's motions and estimate: the feature as sensed (the runner's
    Sequencer fuses it with a previous estimate, if the goal gave one). A robot an earlier
    goal left at a singularity, or at a joint limit, is first moved out of it; then the
    fingers go to the goal's opening, if they are not there."""
    yield from leave_singularity(run, "start")
    yield from leave_joint_limits(run, "start")
    if goal.opening is not None:
        yield from set_opening(run, goal.opening, "opening")
    if goal.kind == sp.PLANE:
        feature = yield from sense_plane(run, goal, goal.hypothesis)
    elif goal.kind == sp.EDGE:
        feature = yield from sense_edge(run, goal, goal.hypothesis)
    else:
        feature = yield from sense_vertex(run, goal)
    return feature
