"""A scene's recognition: every object the vision sees, one belief, one goal at a time
(pure; no rclpy).

The fixed vision gives one footprint per object (or per blob of objects closer than its
resolution). ``SceneRecognition`` keeps one april_recognition.active.ActiveRecognition
per footprint, and over them:

- **The next goal across all objects.** Each object left proposes its next goal (its
  own choice: april_recognition.choice); the scene sends the one worth most per cost
  (its information on the hypotheses, in nats, over COSTS[cost] of its kind), the goals
  that tell hypotheses apart before those that only narrow a location. The fixed
  baseline takes the first object left, the random one any.
- **Every goal planned against every neighbour.** An object's goals are kept only if
  every motion of the gripper, with its clearance, stays out of every plausible
  hypothesis of every other object that may stand beside the goal's own hypothesis (not
  in its place: april_recognition.solids.Solid.compatible), and its beams off them
  (april_recognition.clearance, from where the tool is: the last goal's standoff
  point); a footprint no model fits is an obstacle of the tallest model's height.
- **Evidence shared.** A sensed feature goes to the object that explains it best: the
  one with a plausible hypothesis whose own feature at that place is within the
  recognizer's gate of it, nearest in Mahalanobis distance; one no object explains stays
  with the goal's object (its null branch may take it). A goal that sensed only another
  object's features is counted, and is no evidence on its own object.
- **One budget**: the scene's goals together; when it is spent, every object left ends
  with the budget's Finish (ActiveRecognition.spent: recognized when one model is left
  that the goals do not contradict, unless its footprint is doubted and the features fix
  no place). An object with nothing left to sense waits while the others sense (their
  hypotheses narrow, the tool moves, and what it may sense with them), and ends when
  none has a goal left.
- **A blob of two objects.** A footprint no model fits is taken for two objects pushed
  together, in one of the ways two base outlines of the library's explain it
  (april_recognition.splits, the MAX_WAYS best fits), each way two recognitions that
  share the blob's evidence (april_recognition.blobs.Blob); the likeliest way's two are
  the blob's objects, which choose goals as any object does, and give way to another's
  when the evidence turns.

An object whose footprint no model fits, alone or as two, ends "no model fits footprint
N"; one whose goals all could not run for the robot's reach ends "could not run: out of
reach";
a goal that ends fatally (a contact, a silent driver or controller) ends every object
left, and the scene. It is driven as one recognition is, by
april_recognition.loop.RecognitionLoop (``decide`` and ``goal_ended``), by the
RecognizeScene action server and by the ROS-free loop alike.
"""

from dataclasses import dataclass

import numpy as np

from april_description.parameters import Parameter
from april_recognition import active as ac
from april_recognition import choice as ch
from april_recognition import clearance as cl
from april_recognition import solids as so
from april_recognition.blobs import NO_MODEL_FITS, Blob
from april_recognition.evidence import COULD_NOT_RUN, FATAL, SENSED, nearest_explaining
from april_recognition.splits import footprint_classes, splits

#: The most footprints a scene takes: the vision sees a few objects (a blob counted
#: once), and each footprint costs its hypotheses and ways; a goal with more is refused.
MAX_FOOTPRINTS = 16

#: The ways a blob is tried as two objects, the best fits (april_recognition.splits).
MAX_WAYS = 8
#: The vision's resolution (m) by default: objects closer are one blob (april_sim.vision).
RESOLUTION = 0.01
#: The settings of a scene's recognition beside each object's (the RecognizeScene
#: action's, on the Recognize server).
PARAMETERS = {
    "vision_resolution": Parameter(RESOLUTION, "The fixed vision's resolution, m: objects "
                                               "closer than it are one footprint (the "
                                               "simulator's vision.resolution)", 0.0, 0.1),
    "neighbour_clearance": Parameter(cl.CLEARANCE, "Kept between the gripper and every "
                                                   "other object's plausible hypotheses, m",
                                     0.0, 0.1),
}
#: What an object none of whose goals the robot could reach ends with.
OUT_OF_REACH = "could not run: out of reach"
#: How a goal ended that sensed only another object's features (a GoalRecord's status).
ELSEWHERE = "sensed another object"


@dataclass
class SceneObject:
    """One object of the scene and its recognition.

    Attributes
    ----------
    index : int
        Its place among the scene's objects.
    number : int
        Its footprint's, from 1 (the order the footprints were given in).
    footprint : april_recognition.sensed.Footprint
        Its own: the vision's, or, one of a blob's two (``part`` 1 or 2 of it), its
        likeliest way's.
    recognition : april_recognition.active.ActiveRecognition
    finish : april_recognition.active.Finish or None
        How its recognition ended (None: not yet).
    part : int
        0 for an object a footprint is; 1 or 2 for one of two in one blob.
    """

    index: int
    number: int
    footprint: object
    recognition: ac.ActiveRecognition
    finish: ac.Finish | None = None
    part: int = 0

    @property
    def label(self) -> str:
        """``footprint 2``, or ``footprint 3, part 1 of 2``."""
        return (f"footprint {self.number}" if not self.part
                else f"footprint {self.number}, part {self.part} of 2")

    @property
    def best(self):
        """Its best hypothesis (april_recognition.recognizer.Hypothesis) or None."""
        return self.recognition.best

    @property
    def recognized(self) -> bool:
        return self.finish is not None and self.finish.recognized


class SceneRecognition:
    """The recognition of every object of a scene (module docstring).

    Parameters
    ----------
    recognizer : april_recognition.recognizer.Recognizer
    sensable : april_recognition.sensable.Sensable
    footprints : sequence of april_recognition.sensed.Footprint
        One per object (or blob) the vision sees.
    support : april_recognition.sensed.Support or None
    standoff : float
        The sensing goals' standoff (m): where the gripper will stand.
    budget : int, optional
        The scene's sensing goals, all objects together (default: ``object_budget`` for
        each object, a blob's two counted).
    object_budget : int
        The default budget's share of each object.
    envelope : april_recognition.clearance.Envelope, optional
        The gripper's (default: of the cell of ``sensable.limits.settings``, with
        ``clearance``).
    resolution : float
        The vision's (m): objects closer than it are one footprint.
    clearance : float
        Kept between the gripper and a neighbour (m; april_recognition.clearance).
    seed : int
        Of the random choice (object ``i``'s own: ``seed + i``).
    **settings
        ActiveRecognition's (confidence, precisions, miss_rate, considered, choice,
        cost), for every object.

    Raises
    ------
    ValueError
        No footprint, or a setting out of its range, naming it.
    """

    def __init__(self, recognizer, sensable, footprints, support, standoff: float,
                 budget: int | None = None, object_budget: int = ac.PARAMETERS[
                     "feature_budget"].default, envelope=None, seed: int = 0,
                 resolution: float = PARAMETERS["vision_resolution"].default,
                 clearance: float = PARAMETERS["neighbour_clearance"].default, **settings):
        if not footprints:
            raise ValueError("a scene needs at least one footprint")
        if envelope is None:
            cell = getattr(sensable.limits.settings, "cell", None)
            if cell is None:
                raise ValueError("the gripper's envelope is needed: no cell in the limits")
            envelope = cl.Envelope.of(cell.gripper, clearance)
        self.recognizer, self.sensable, self.support = recognizer, sensable, support
        self.standoff, self.envelope = float(standoff), envelope
        self.budget = None if budget is None else int(budget)
        self.choice = settings.get("choice", ac.PARAMETERS["choice"].default)
        self.cost = settings.get("cost", ac.PARAMETERS["cost"].default)
        self.seed, self.settings = seed, settings
        self._rng = np.random.default_rng(seed)
        self.objects: list = []
        self.blobs: list = []
        classes = footprint_classes([m.model for m in recognizer.models.values()])
        for i, footprint in enumerate(footprints):
            obj = self._add(i + 1, footprint)
            if obj.recognition.hypotheses:
                continue
            ways = splits(footprint, classes, resolution)[:MAX_WAYS]
            if not ways:
                obj.finish = ac.Finish(False, f"{NO_MODEL_FITS} {i + 1}")
                continue
            second = self._add(i + 1, ways[0].footprints[1], part=2)
            obj.part = 1
            pairs = [(self._recognition(obj.index, w.footprints[0]),
                      self._recognition(second.index, w.footprints[1])) for w in ways]
            blob = Blob(i + 1, ways, pairs, (obj, second))
            self.blobs.append(blob)
            blob.lead(0)
        if self.budget is None:             # the objects there is something to recognize of
            self.budget = int(object_budget) * max(len(self.left), 1)
        for o in self.objects:
            o.recognition.budget = self.budget
        for blob in self.blobs:
            for pair in blob.pairs:
                for r in pair:
                    r.budget = self.budget
        self.previous = None              # where the tool is (world, m), after a goal
        self.pending = None               # the object of the goal in flight
        self.features: list = []          # every feature sensed, in order
        self.history: list = []           # per goal sent: (object index, candidate)
        self.goals = 0                    # the sensing goals that ran
        self._stops = 0                   # goals in a row that ended with the robot stopped
        self._solids = None

    def _recognition(self, index: int, footprint) -> ac.ActiveRecognition:
        recognition = ac.ActiveRecognition(self.recognizer, self.sensable, footprint,
                                           self.support, budget=self.budget or 0,
                                           seed=self.seed + index, **self.settings)
        recognition.clear = self._clear_for(index)
        return recognition

    def _add(self, number: int, footprint, part: int = 0) -> SceneObject:
        index = len(self.objects)
        obj = SceneObject(index, number, footprint, self._recognition(index, footprint),
                          part=part)
        self.objects.append(obj)
        return obj

    # -- what the scene is ---------------------------------------------------------------------
    @property
    def left(self) -> list:
        """The objects whose recognition has not ended."""
        return [o for o in self.objects if o.finish is None]

    def summary(self) -> str:
        """``2 of 3 objects recognized: footprint 1: ...; footprint 2: ...``."""
        done = sum(o.recognized for o in self.objects)
        parts = [f"{o.label}: "
                 + (o.finish.message if o.finish is not None else "not finished")
                 for o in self.objects]
        return (f"{done} of {len(self.objects)} object{'s' * (len(self.objects) != 1)} "
                f"recognized: " + "; ".join(parts))

    # -- the neighbours ------------------------------------------------------------------------
    def _obstacles(self) -> list:
        """Per object, the solids (april_recognition.solids.Solid) of its plausible
        hypotheses (a blob's object: of every way at least PLAUSIBLE, its recognition
        there), or of its footprint for one no model fits."""
        if self._solids is None:
            tallest = max(m.model.height for m in self.recognizer.models.values())
            table = 0.0 if self.support is None else float(self.support.height)
            ways = {part.index: [pair[k] for pair, q in zip(b.pairs, b.posteriors(),
                                                           strict=True) if q >= ch.PLAUSIBLE]
                    for b in self.blobs for k, part in enumerate(b.parts)}
            self._solids = []
            for o in self.objects:
                solids = [so.Solid.of(self.recognizer.models[h.model].model, h)
                          for r in ways.get(o.index, [o.recognition])
                          for h, p in zip(r.hypotheses, r.probabilities, strict=True)
                          if p >= ch.PLAUSIBLE]
                self._solids.append(solids or [so.footprint_solid(o.footprint,
                                                                  table + tallest)])
        return self._solids

    def _clear_for(self, i: int):
        """Object ``i``'s ``clear``: its goals clear of every other object's plausible
        hypotheses that may stand beside the goal's own (Solid.compatible)."""
        def clear(targets_, places, owners):
            solids = [s for j, mine in enumerate(self._obstacles()) if j != i for s in mine]
            keep = np.ones(len(targets_), dtype=bool)
            if not solids:
                return keep
            models = self.recognizer.models
            for h in {id(h): h for h in owners}.values():
                rows = np.array([k for k, o in enumerate(owners) if o is h])
                own = so.Solid.of(models[h.model].model, h)
                beside = [s for s in solids if own.compatible(s)]
                keep[rows] = cl.clear_goals([targets_[k] for k in rows], places[rows],
                                            self.standoff, self.envelope,
                                            self.sensable.limits, beside, self.previous)
            return keep
        return clear

    # -- the decision --------------------------------------------------------------------------
    def decide(self):
        """The next decision: ``Sense(candidate)`` (for ``self.pending``'s object) or the
        scene's ``Finish`` (recognized when every object is)."""
        self._solids = None
        self._follow()
        if self.left and self.goals >= self.budget:
            for o in self.left:
                o.finish = self._worded(o, o.recognition.spent(
                    f"the scene's {self.budget} goals"))
        proposals, waiting = [], []
        for o in self.left:
            decision = o.recognition.decide()
            if not isinstance(decision, ac.Finish):
                proposals.append((o, decision))
            elif decision.stuck:
                # Nothing it may sense helps now: the others' goals may yet (their
                # hypotheses narrow, the tool moves); it ends when none has a goal left.
                waiting.append((o, decision))
            else:
                o.finish = self._worded(o, decision)
        if not proposals:
            for o, decision in waiting:
                o.finish = self._worded(o, decision)
            return ac.Finish(all(o.recognized for o in self.objects), self.summary())
        chosen = self._choose(proposals)
        for o, _ in proposals:        # the decisions not taken are not the objects' own
            if o is not chosen[0]:
                o.recognition.history.pop()
        for o, _ in waiting:
            o.recognition.history.pop()
        self.pending = chosen[0].index
        self.history.append((chosen[0].index, chosen[1].candidate))
        return chosen[1]

    def _follow(self) -> None:
        """Each blob's likeliest way leads (Blob.follow); the obstacles made again when
        one changed."""
        for blob in self.blobs:
            if blob.follow():
                self._solids = None

    def _share(self, candidate, missed: bool, unrun: str | None, given: dict,
               mine: int, found=None) -> None:
        """A goal's end for every blob's recognitions but the one it was for
        (Blob.share)."""
        for blob in self.blobs:
            blob.share(candidate, missed, unrun, given, mine, found, self._owner)

    def _choose(self, proposals: list) -> tuple:
        if self.choice == "fixed":
            return proposals[0]
        if self.choice == "random":
            return proposals[int(self._rng.integers(len(proposals)))]
        costs = ch.COSTS[self.cost]

        def worth(row):
            o, decision = row
            c = decision.candidate
            r = o.recognition
            locating = (float(r.probabilities[0]) >= r.confidence
                        and not r.contradicted())           # its one place left
            return (not locating, c.gain / costs[c.kind])
        return max(proposals, key=worth)

    def _worded(self, o: SceneObject, finish: ac.Finish) -> ac.Finish:
        """An object's Finish, said as the scene's: out of reach when every goal it sent
        could not run for the robot's reach."""
        e = o.recognition.evidence
        if (not finish.recognized and e.goals == 0 and e.unreachable
                and len(e.unreachable) == len(e.ruled_out)):
            return ac.Finish(False, f"{OUT_OF_REACH} ({len(e.unreachable)} goals on "
                                    f"{o.label}; {finish.message})")
        return finish

    # -- the evidence --------------------------------------------------------------------------
    def goal_ended(self, candidate, cause: str | None, by_products=(), feature=None,
                   moved: bool = False) -> str:
        """Take the end of the goal in flight as evidence: each feature it sensed to the
        object that explains it best (``owner``; an object that had ended takes it up
        again), the rest to the goal's object (april_recognition.evidence.Evidence.
        goal_ended); a miss, or a goal that could not run, to a blob's every
        recognition; returns the end's kind. Stops in a row are the scene's: two goals
        in a row that end with the robot stopped where it stood (not ``moved``),
        whichever objects they were for, are fatal."""
        if self.pending is None:
            raise RuntimeError("no goal in flight")
        mine_index, self.pending = self.pending, None
        mine = self.objects[mine_index]
        sensed = [*by_products, *([feature] if feature is not None else [])]
        self.features += sensed
        owners = [self.owner(f, mine_index) for f in sensed]
        given = {}
        for f, j in zip(sensed, owners, strict=True):
            given.setdefault(j, []).append(f)
        kept_by = tuple(f for f, j in zip(by_products, owners[:len(by_products)],
                                          strict=True) if j == mine_index)
        kept = feature if feature is not None and owners[-1] == mine_index else None
        evidence = mine.recognition.evidence
        misses = len(evidence.misses)
        evidence.stops_in_a_row = self._stops
        if sensed and not kept_by and kept is None and cause is None:
            mine.recognition.elsewhere(candidate)        # all of it was a neighbour's
            kind = ELSEWHERE
            evidence.stops_in_a_row = 0
        else:
            kind = mine.recognition.goal_ended(candidate, cause, kept_by, kept, moved)
        self._stops = evidence.stops_in_a_row
        for j, features in given.items():
            if j == mine_index:
                continue
            other = self.objects[j]
            other.recognition.given(features)
            if other.finish is not None and self.goals < self.budget and kind != FATAL:
                other.finish = None          # its evidence changed: it decides again
        missed = len(evidence.misses) > misses
        if self.blobs:
            self._share(candidate, missed, cause if kind == COULD_NOT_RUN else None, given,
                        mine_index, kept if kind == SENSED else None)
        if kind not in (COULD_NOT_RUN, FATAL):
            self.goals += 1
            self.previous = cl.standoff_point(candidate, self.standoff,
                                           self.sensable.limits.end_margin)
        if kind == FATAL:
            for o in self.left:
                o.finish = ac.Finish(False, f"the cell stopped ({cause}) before {o.label} "
                                            "was recognized")
        return kind

    def owner(self, feature, default: int) -> int:
        """The object that explains a sensed feature best (``_owner`` over every
        object's recognition); ``default`` when none does better."""
        return self._owner(feature, [(o.index, o.recognition) for o in self.objects],
                           default)

    def _owner(self, feature, among, default: int) -> int:
        """evidence.nearest_explaining among ``among`` (``(key, ActiveRecognition)``)
        with this scene's models, limits, gate and PLAUSIBLE."""
        return nearest_explaining(feature, [(k, r.hypotheses, r.probabilities) for k, r in among],
                                  default, self.recognizer.models, self.sensable.limits,
                                  self.recognizer.gate, ch.PLAUSIBLE)
