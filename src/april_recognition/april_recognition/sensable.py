"""What a sensing goal can look for (pure numpy; no rclpy).

The targets of a model (april_recognition.models) that the sensing strategies can sense:
spots on a face with room for the frontal pair's quarter turn, the convex edges a
crossing finds (april_recognition.models.findable, where it finds them) with their face
(``targets``, ``SensingLimits``), made once for a library (``Sensable``). A
``Candidate`` is one of them at the place a hypothesis predicts it in the world.
april_recognition.predictions says what a goal there would find on each hypothesis, and
april_recognition.choice chooses among them.
"""

from dataclasses import dataclass, field

import numpy as np

import april_spmodel as sp
from april_recognition.models import findable, into_face, upper_face
from april_sensing.goals import edge_opening, face_inset
from april_sensing.planning import fitting_opening

#: A face whose outward normal, in the model frame, is tilted further from up than this
#: (its z below; 60 deg) is not a target: the gripper, which points down over the table
#: within the PUMA's joint limits (benchmarks/reachability.py), cannot face it (the side
#: faces of the look-alikes were out of reach, goal after goal, on the simulator).
STEEPEST_NORMAL_Z = 0.5
#: Goal spots spread over each face.
SPOTS = 5
#: The least opening a goal asks of the fingers (m): theirs may close to 0, which in a
#: goal means "the server chooses".
NARROWEST_OPENING = 0.001


@dataclass(frozen=True)
class SensingLimits:
    """What the sensing strategies need of a feature (m), and how far they look for it.

    Attributes
    ----------
    pair_span : float
        Distance between the frontal pair's beams at the gripper's default opening: a
        plane's spot needs half of it (and a margin) of face all round, for the quarter
        turn. With ``settings``, the fingers close for a narrower face, the sensing server
        choosing the opening a goal's region allows (``plane_span``, ``edge_span``).
    end_margin : float
        An edge's points are sensed this far from its ends.
    face_inset : float
        An edge's face is sensed this far in from the edge.
    reach : float
        How far from the hypothesized spot, along its normal, a guarded approach finds a
        face, and how far from the hypothesized line a crossing finds an edge.
    plane_region : float
        The largest region side a plane goal asks for.
    margin : float
        Room kept from a face's boundary beyond what the beams need.
    step : float
        Surfaces under the pair's circle further apart than this along the approach are
        a step the fingers could come down on (the sensing's ``off_surface``).
    settings : april_sensing.planning.Settings or None
        The sensing server's, whose choice of opening the spans follow; None: the fingers
        at ``pair_span`` always.
    """

    pair_span: float = 0.072
    end_margin: float = 0.02
    face_inset: float = 0.055
    reach: float = 0.05
    plane_region: float = 0.10
    margin: float = 0.005
    step: float = 0.02
    settings: object = field(default=None, repr=False, compare=False)

    @classmethod
    def from_settings(cls, settings, **values) -> "SensingLimits":
        """The limits of april_sensing.planning.Settings (the sensing server's): its
        margins, and its choice of the fingers' opening."""
        return cls(pair_span=settings.pair_span, end_margin=settings.end_margin,
                   face_inset=settings.face_inset,
                   reach=settings.search + settings.crossing_start,
                   step=settings.off_surface, margin=settings.pair_margin,
                   settings=settings, **values)

    @property
    def narrowest_span(self) -> float:
        """The frontal pair's span with the fingers as closed as a goal asks (m): their
        travel's least, and at least NARROWEST_OPENING apart (a goal's opening of 0 lets
        the server choose)."""
        s = self.settings
        return (self.pair_span if s is None
                else s.span_at(max(s.travel[0], NARROWEST_OPENING)))

    def plane_span(self, region: float) -> float:
        """The span (m) a plane goal of region side ``region`` (m) is sensed with: the
        opening the server chooses (april_sensing.planning.fitting_opening)."""
        s = self.settings
        return self.pair_span if s is None else s.span_at(fitting_opening(s, region))

    def edge_span(self, length: float, width: float) -> float:
        """The span (m) an edge goal of ``length`` whose face is ``width`` across (m) is
        sensed with (april_sensing.goals.edge_opening)."""
        s = self.settings
        return self.pair_span if s is None else s.span_at(edge_opening(s, length, width))

    def edge_inset(self, width: float) -> float:
        """How far in from the edge its face is sensed (m)
        (april_sensing.goals.face_inset)."""
        return self.face_inset if self.settings is None else face_inset(self.settings, width)

    def opening_for(self, span: float) -> float:
        """The fingers' opening (m) that puts the frontal pair ``span`` apart, to the
        micrometre, within the travel."""
        s = self.settings
        if s is None:
            raise ValueError("the fingers cannot move without the sensing's settings")
        lo, hi = s.travel
        return float(np.clip(np.round(s.default_opening + span
                                      - s.span_at(s.default_opening), 6), lo, hi))

    def tilt(self, span: float) -> float:
        """The largest angle (rad) between a goal's normal and a face the strategies sense
        there with a pair ``span`` apart: beyond it one frontal beam reads the standoff
        while the other reads past ``step`` from it, and the goal fails (not on one
        face)."""
        return float(np.arctan2(self.step, span))


@dataclass(frozen=True)
class Target:
    """A model feature a sensing goal can be made for, in the model frame.

    ``frame`` (6,) is the goal's hypothesis frame in the model frame (m, rad), in the
    conventions of april_sensing.strategies (a plane: origin a spot on the face with room
    for the frontal pair, z the outward normal; an edge: origin at one end, x along it, z
    the normal of the face the sensors follow, y into that face); ``length`` the goal's
    (a plane's region side, an edge's length, m); ``width`` an edge's face across it (m,
    0 for a plane); ``span`` the frontal pair's span the goal is sensed with (m: the
    opening the sensing server chooses for it, or ``opening`` when the goal says); ``inset``
    how far in from the edge its face is sensed (m, 0 for a plane); ``opening`` the
    fingers' opening the goal asks for (m; 0: the server chooses).
    """

    feature: str
    kind: int
    frame: np.ndarray = field(repr=False)
    length: float
    spot: int = 0
    width: float = 0.0
    span: float = 0.072
    inset: float = 0.0
    opening: float = 0.0

    @property
    def label(self) -> str:
        """``face_1`` or, for a face's other spots, ``face_1 (spot 2)``."""
        return self.feature if self.spot == 0 else f"{self.feature} (spot {self.spot})"


@dataclass(frozen=True)
class Candidate:
    """One sensing goal: a hypothesis's target at its predicted place in the world.

    ``x`` (6,) the goal frame in world (m, rad) and ``cov`` (6, 6) its Cov(e) from the
    hypothesis's location; ``gain`` what it is worth (april_recognition.choice); ``reason``
    says why, in words; ``label`` the feature and its spot; ``width``, ``span``,
    ``inset`` and ``opening`` its target's (Target).
    """

    model: str
    feature: str
    label: str
    kind: int
    x: np.ndarray = field(repr=False)
    cov: np.ndarray = field(repr=False)
    length: float
    gain: float
    reason: str
    width: float = 0.0
    span: float = 0.072
    inset: float = 0.0
    opening: float = 0.0


def face_grid(face, step: float) -> np.ndarray:
    """Points of ``face``'s plane on a grid of ``step`` (m) over its polygon's bounding
    box, model frame, shape (n, 3)."""
    r, o = face.frame[:3, :3], face.frame[:3, 3]
    ring = face.local_xy(face.polygon)
    lo, hi = ring.min(axis=0), ring.max(axis=0)
    u, v = np.meshgrid(np.arange(lo[0], hi[0] + step / 2, step),
                       np.arange(lo[1], hi[1] + step / 2, step), indexing="ij")
    return o + r[:, 0] * u.reshape(-1, 1) + r[:, 1] * v.reshape(-1, 1)


def spot_frame(face, point) -> np.ndarray:
    """A plane goal's frame (6,) in the model frame at ``point`` (3,) of ``face``: the
    face's axes, z its outward normal."""
    return _frame(face.frame[:3, :3], point)


def _frame(axes: np.ndarray, origin) -> np.ndarray:
    """The location vector (6,) of a frame with ``axes`` (3, 3, columns x, y, z) and
    ``origin`` (3,), model frame."""
    return np.concatenate([np.asarray(origin, dtype=float), sp.rotation_to_angles(axes)])


def spots(face, room: float, count: int = SPOTS, step: float = 0.005) -> list:
    """Up to ``count`` points of the face (model frame) with at least ``room`` (m) of face
    all round, spread over it: the roomiest first, then each the farthest from those
    chosen (on a grid of ``step`` m); each with its room, ``[(point (3,), room), ...]``."""
    grid = face_grid(face, step)
    rooms = face.room(grid)
    ok = np.flatnonzero(rooms >= room)
    if not len(ok):
        return []
    points = grid[ok]
    chosen = [int(np.argmax(rooms[ok]))]
    while len(chosen) < count:
        far = np.min(np.linalg.norm(points[:, None] - points[chosen][None], axis=2), axis=1)
        k = int(np.argmax(far))
        if far[k] < 2 * step:
            break
        chosen.append(k)
    return [(points[k], float(rooms[ok][k])) for k in chosen]


def face_width(face, start: np.ndarray, into: np.ndarray, step: float = 0.001) -> float:
    """How far (m) a face extends from ``start`` (3,) along ``into`` (3,, unit), both in the
    model frame: the first point along it outside the face's polygon, to ``step``."""
    along = np.arange(step, 0.5, step)
    inside = face.room(start + along[:, None] * into) >= 0.0
    return float(along[np.argmin(inside)] - step if not inside.all() else along[-1])


def targets(model, limits: SensingLimits) -> tuple:
    """The model's features the strategies can sense, resting on its base: its faces (not
    the base, not facing down) with room for the frontal pair at its narrowest (and a
    margin) all round, each sensed at the opening its region allows; and its convex edges
    but those of its base (a crossing there would go down onto the support), long enough
    for the pair the goal chooses within ``end_margin`` of each end, along a face the
    sensors can follow (the upper one) wide enough for that pair at the face's inset."""
    m = model.model
    base = m.base_face
    half = limits.narrowest_span / 2 + limits.margin
    out = []
    for f in m.faces:
        if f is base or f.normal[2] < STEEPEST_NORMAL_Z:
            continue
        for k, (spot, room) in enumerate(spots(f, half)):
            frame = spot_frame(f, spot)
            region = float(min(limits.plane_region, 2 * room))
            out.append(Target(f.name, sp.PLANE, frame, region, k,
                              span=limits.plane_span(region)))
    for e in m.edges:
        if not findable(e) or base.name in e.faces:     # a crossing down onto the support
            continue
        followed = upper_face(m, e)
        if followed.normal[2] < STEEPEST_NORMAL_Z:
            continue
        # Where the crossing finds it (the recognizer's edge, moved out by its offset),
        # from the end the face lies to the left of, seen from above.
        crossed = sp.location_to_matrix(model.features[model.index[e.name]].x)[:3, 3]
        x, y, z = e.direction, into_face(m, e), followed.normal
        a = crossed
        if np.cross(z, x) @ y < 0:                       # the face is on the other side
            a, x = crossed + e.length * x, -x
        stretch = _edge_stretch(followed, a, x, y, float(e.length), limits)
        if stretch is None:
            continue
        a, length, width, span, inset = stretch
        frame = _frame(np.column_stack([x, y, z]), a)
        out.append(Target(e.name, sp.EDGE, frame, length, width=width, span=span,
                          inset=inset))
    return tuple(out)


def _edge_stretch(followed, a, x, y, length: float, limits, step: float = 0.01):
    """The stretch of an edge (from ``a`` (3,) along ``x`` (3,), ``length`` m, its face
    ``followed`` along ``y``; model frame) a crossing can sense: the whole edge if its
    face has room for the pair at the face's inset in its middle, else the longest stretch
    from either end (shorter by ``step``) that has, down to the pair's span and two end
    margins (an L block's edge, whose middle is where its face narrows).
    ``(start (3,), length, width, span, inset)``, or None."""
    shortest = limits.narrowest_span + 2 * limits.end_margin
    stretches = [(0.0, length)] + [
        (offset, along) for along in np.arange(length - step, shortest - 1e-9, -step)
        for offset in (0.0, length - along)]
    for offset, along in stretches:
        start = a + x * offset
        mid = start + x * along / 2
        # A stretch's face as wide as its narrowest, at its middle and its end margins.
        width = face_width(followed, mid, y) if along == length else min(
            face_width(followed, start + x * e, y)
            for e in (limits.end_margin, along / 2, along - limits.end_margin))
        span = limits.edge_span(float(along), width)
        inset = limits.edge_inset(width)
        if (along >= span + 2 * limits.end_margin
                and followed.room(mid + inset * y) >= span / 2 + limits.margin - 1e-9):
            return start, float(along), width, span, inset
    return None


class Sensable:
    """What the sensing strategies can sense of every model of a library, made once with
    the library and the sensing limits (a model's targets depend on it alone).

    Parameters
    ----------
    models : dict
        ``name -> RecognitionModel`` (april_recognition.models.compile_library).
    limits : SensingLimits

    Attributes
    ----------
    targets : dict
        ``name -> tuple of Target`` (``targets``), in their fixed order.
    """

    def __init__(self, models: dict, limits: SensingLimits):
        self.models, self.limits = dict(models), limits
        self.targets = {name: targets(m, limits) for name, m in self.models.items()}
