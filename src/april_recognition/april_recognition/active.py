"""What to sense next, and when to stop: active recognition (pure numpy; no rclpy).

From the hypotheses left (april_recognition.recognizer), each a model at a location with
its covariance and a probability, the next sensing goal is the model feature whose
observation best separates them. For a candidate, hypothesis h's feature f at its
predicted place ``G = x_h (+) g_f`` (world), every hypothesis h' predicts what the
sensing strategy would find there: the feature of its own model that a guarded approach
to G meets (a face of about G's normal that G's point projects into, within reach along
it; an edge of about G's direction near G's line, where a crossing finds it:
april_recognition.models.crossing_offset), or nothing. Two hypotheses that
predict Gaussian observations ``N(mu, S)`` and ``N(mu', S')`` (the predicted feature's
covariance, ``J P J^T`` from the location's, plus the sensing noise, in the bound
components) are told apart by the observation with a Bayes error at most
``sqrt(p p') exp(-D_B)``, ``D_B`` their Bhattacharyya distance

    D_B = 1/8 d^T S_m^-1 d + 1/2 ln(det S_m / sqrt(det S det S')),  S_m = (S + S') / 2,

``d`` the bound error between the two predicted features; a hypothesis that predicts
nothing there is told apart for certain. The candidate chosen is the one that most lowers
the union bound on confusing any two hypotheses,

    E = sum over pairs h < h' of sqrt(p_h p_h') exp(-D_B(h, h')),

from its value before sensing (``D_B = 0``). With one hypothesis left (its probability at
least ``confidence``) but its location less precise than asked, the candidate is the one
whose observation carries the most information on the location, ``1/2 ln det(I + S R^-1)``
over the bound components (S the predicted feature's covariance from the location's, R
the sensing noise's). One model left in two places that nothing sensable tells apart (its
hypotheses summing to ``confidence``) is recognized, the message saying so.

A sensing goal that ends without the feature (not found where predicted) is evidence: the
hypotheses that predicted a feature there have their probability multiplied by
``miss_rate``; one that could not run (out of reach, a bad goal) rules the candidate out.
``ActiveRecognition`` holds one recognition's state; the Recognize action server and the
ROS-free loop (april_bringup.active) both drive it. What a goal can look for and what it
would find there, the targets and the predictions, are april_recognition.sensable.
"""

from dataclasses import dataclass, field

import numpy as np
from scipy.stats import chi2

import april_spmodel as sp
from april_recognition.recognizer import Recognizer
from april_recognition.sensable import (
    MATCH_ANGLE,
    SensingLimits,
    found_by,
    noise,
    predicted,
    straddles,
    targets,
)
from april_recognition.sensed import SensedFeature
from april_sensing import observations as ob

#: Candidates whose gain is below this are not worth a motion (nats for the location;
#: for discrimination, this fraction of the confusion bound).
NEGLIGIBLE = 0.02
#: What a goal of each kind costs, relative to a plane's (the simulated time the sensing
#: strategies take: about 10 s for a plane, 35 s for an edge, which senses its face too;
#: docs/sensing.md): candidates are ranked by gain per cost.
COST = {sp.PLANE: 1.0, sp.EDGE: 3.5, sp.VERTEX: 9.0}
#: How the next feature may be chosen (ActiveRecognition's ``choice``): the information-
#: driven choice, and the two baselines it is measured against (docs/benchmarks.md).
CHOICES = ("information", "fixed", "random")
#: A feature found elsewhere than hypothesized is taken when its direction is within this
#: of the goal's (rad).
USABLE_ANGLE = np.radians(5.0)
#: Hypotheses of one model whose locations differ by less than this chi-square quantile (6
#: dof, their covariances summed) are one answer.
SAME_ANSWER = 0.99
#: Hypotheses at least this probable are weighed for the safety of a goal.
PLAUSIBLE = 1e-3
#: A goal that failed rules out the goals of the same model feature within this of it
#: (m): the same place.
SAME_PLACE = 0.02



@dataclass(frozen=True)
class Candidate:
    """One sensing goal: a hypothesis's target at its predicted place in the world.

    ``x`` (6,) the goal frame in world (m, rad) and ``cov`` (6, 6) its Cov(e) from the
    hypothesis's location; ``gain`` what it is worth (the fall of the confusion bound, or
    nats of location information); ``reason`` says why, in words; ``label`` the feature
    and its spot.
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



def _bhattacharyya(kind: int, mine: tuple, theirs: tuple) -> float:
    """The Bhattacharyya distance of two predicted observations ``(x, cov)`` of one kind,
    in the bound components, each with the sensing noise added."""
    x1, c1 = mine
    x2, c2 = theirs
    b = sp.binding_matrix(kind)
    d = sp.bound_error(kind, x1, x2)
    # The second's covariance carried into the first's frame.
    rel = sp.oplus(sp.ominus(x1), x2)
    j = np.linalg.inv(sp.differential_jacobian(rel))
    s1 = b @ c1 @ b.T + noise(kind)
    s2 = b @ (j @ c2 @ j.T) @ b.T + noise(kind)
    s = 0.5 * (s1 + s2)
    mahalanobis = float(d @ np.linalg.solve(s, d))
    _, ld = np.linalg.slogdet(s)
    _, ld1 = np.linalg.slogdet(s1)
    _, ld2 = np.linalg.slogdet(s2)
    return 0.125 * mahalanobis + 0.5 * (ld - 0.5 * (ld1 + ld2))


def _information(kind: int, cov: np.ndarray) -> float:
    """Nats an observation of a feature with predicted Cov(e) ``cov`` carries on the
    location: ``1/2 ln det(I + S R^-1)`` in the bound components."""
    b = sp.binding_matrix(kind)
    s = b @ cov @ b.T
    r = noise(kind)
    return 0.5 * float(np.linalg.slogdet(np.eye(len(b)) + s @ np.linalg.inv(r))[1])


def confusion(probabilities) -> float:
    """The union bound on confusing two of the hypotheses before sensing: the sum over
    pairs of ``sqrt(p p')``."""
    p = np.sqrt(np.asarray(probabilities, dtype=float))
    return float(0.5 * (p.sum() ** 2 - (p**2).sum()))


def discrimination(models, hypotheses, probabilities, target_of, limits) -> tuple:
    """The confusion bound after sensing hypothesis ``target_of = (k, Target)``'s
    target, and the hypothesis pair it separates least: ``(bound, worst pair)``."""
    k, target = target_of
    mine = hypotheses[k]
    goal = predicted(mine.x, mine.cov, target.frame)
    observations = [goal if i == k else found_by(models[h.model], h, target.kind, goal[0],
                                                  target.length, limits)
                    for i, h in enumerate(hypotheses)]
    bound, worst, worst_term = 0.0, None, -1.0
    for i in range(len(hypotheses)):
        for j in range(i):
            pi, pj = probabilities[i], probabilities[j]
            oi, oj = observations[i], observations[j]
            if oi is None and oj is None:
                distance = 0.0
            elif oi is None or oj is None:
                distance = np.inf
            else:
                distance = _bhattacharyya(target.kind, oi, oj)
            term = float(np.sqrt(pi * pj) * np.exp(-distance))
            bound += term
            if term > worst_term:
                worst, worst_term = (i, j), term
    return bound, worst


def _grouped(hypotheses: list, probabilities: np.ndarray) -> tuple:
    """Hypotheses of one model at one location within their uncertainty (interpretations
    that differ in a feature left spurious) as one: the most probable stands for them,
    with their summed probability. Best first, as given."""
    kept, mass = [], []
    gate = float(chi2.ppf(SAME_ANSWER, 6))
    for h, p in zip(hypotheses, probabilities, strict=True):
        for k, other in enumerate(kept):
            if other.model != h.model:
                continue
            e = sp.oplus(sp.ominus(other.x), h.x)
            if float(e @ np.linalg.solve(other.cov + h.cov, e)) < gate:
                mass[k] += p
                break
        else:
            kept.append(h)
            mass.append(p)
    return tuple(kept), np.array(mass)


# -- what a failed goal says --------------------------------------------------------------
#: A sensing goal that ended for one of these found nothing where it looked: evidence.
MISSED_CAUSES = (ob.NOT_FOUND, ob.OUT_OF_RANGE)
#: One that ended for one of these says the cell cannot go on: recognition stops too (a
#: robot stopped at a joint limit or a singularity is given the next goal: a motion away
#: from it goes on; STOPS_IN_A_ROW).
FATAL_CAUSES = (ob.CONTACT, ob.DRIVER_SILENT, ob.CONTROLLER_SILENT)
SENSED, MISSED, COULD_NOT_RUN, FATAL = "sensed", "missed", "could not run", "fatal"
#: A robot stopped (at a singularity, a joint limit) that the next goal leaves where it is
#: has stopped again at once: after this many such goals in a row, recognition stops too.
STOPS_IN_A_ROW = 2


def failure_kind(cause: str) -> str:
    """What a sensing goal's failure (its cause, april_sensing.observations) means for
    recognition: MISSED (evidence on the object), FATAL (stop) or COULD_NOT_RUN (out of
    reach, a bad goal, a timeout, an obstacle, an estimate that failed: try another)."""
    if cause in MISSED_CAUSES:
        return MISSED
    if cause in FATAL_CAUSES:
        return FATAL
    return COULD_NOT_RUN


def usable(kind: int, sensed_x, goal_x) -> bool:
    """Whether a feature sensed by a goal that found it elsewhere than hypothesized is
    still an estimate to take: its direction within USABLE_ANGLE of the goal's (a plane's
    normal; an edge's line, either way), so that the motions met it as planned (a face
    higher than hypothesized, an edge a chamfer's width in from the box's); a face met at
    a slant gives a biased estimate."""
    a = sp.angles_to_rotation(np.asarray(sensed_x, dtype=float)[3:])
    b = sp.angles_to_rotation(np.asarray(goal_x, dtype=float)[3:])
    if kind == sp.PLANE:
        return bool(a[:, 2] @ b[:, 2] >= np.cos(USABLE_ANGLE))
    if kind == sp.EDGE:
        return bool(abs(a[:, 0] @ b[:, 0]) >= np.cos(USABLE_ANGLE))
    return False


def cause_of(message: str) -> str:
    """The cause a sensing goal's message starts with (its first words, before ':')."""
    head = message.split(":", 1)[0].strip()
    known = (ob.NOT_FOUND, ob.OUT_OF_REACH, ob.OUT_OF_RANGE, ob.TIMEOUT, ob.CONTACT,
             ob.ROBOT_STOPPED, ob.OBSTACLE, ob.DRIVER_SILENT, ob.CONTROLLER_SILENT,
             ob.BAD_GOAL, ob.INCONSISTENT, ob.ESTIMATE_FAILED)
    return head if head in known else ""


# -- one recognition ------------------------------------------------------------------------
@dataclass(frozen=True)
class Sense:
    """Decision: sense this candidate next."""

    candidate: Candidate


@dataclass(frozen=True)
class Finish:
    """Decision: stop. ``recognized`` when one model is left (its hypotheses' probabilities
    summing to at least ``confidence``); ``message`` says which stop it is, whether one
    place of it is left (its hypothesis at least ``confidence``), and whether the
    location is as precise as asked."""

    recognized: bool
    message: str


RECOGNIZED, BUDGET_SPENT, NOTHING_DISCRIMINATES, NO_HYPOTHESIS = (
    "recognized", "feature budget spent", "no sensable feature discriminates",
    "no hypothesis")


def _candidate(h, target, gain: float, why: str) -> Candidate:
    """Hypothesis ``h``'s ``target`` as the candidate to sense, at the place ``h``
    predicts it (world) with that prediction's covariance; its reason names the feature
    and goes on with ``why``."""
    x, cov = predicted(h.x, h.cov, target.frame)
    reason = f"{sp.KIND_NAMES[target.kind]} {target.label} of {h.model}{why}"
    return Candidate(h.model, target.feature, target.label, target.kind, x, cov,
                     target.length, gain, reason)


class ActiveRecognition:
    """One recognition: the features sensed, the goals that failed, the next decision.

    Parameters
    ----------
    recognizer : Recognizer
    limits : SensingLimits
    footprint : april_recognition.sensed.Footprint or None
    support : april_recognition.sensed.Support or None
    budget : int
        The largest number of sensing goals.
    confidence : float
        A model whose hypotheses' probabilities sum to at least this is the one left; a
        hypothesis with at least this, its one place.
    position_precision, angle_precision : float
        The largest position (m) and angle (rad) standard deviation of the location asked
        for.
    miss_rate : float
        The probability that a goal misses a feature that is where it was predicted.
    considered : int
        The hypotheses, best first, whose targets are candidates (all are weighed).
    choice : str
        How the next feature is chosen while models or places are still confused:
        ``information`` (the one that most lowers the bound on confusing them for its
        cost), or, the baselines it is measured against, ``fixed`` (the first candidate
        in a fixed order: the hypotheses best first, each model's targets in their
        order) and ``random`` (any candidate, uniformly). Locating the one place left is
        information-driven for all three.
    seed : int
        Of the ``random`` choice.
    """

    def __init__(self, recognizer: Recognizer, limits: SensingLimits, footprint=None,
                 support=None, budget: int = 6, confidence: float = 0.99,
                 position_precision: float = 0.01, angle_precision: float = 0.035,
                 miss_rate: float = 0.05, considered: int = 6, choice: str = "information",
                 seed: int = 0):
        if budget < 0:
            raise ValueError(f"budget must be >= 0, got {budget}")
        if choice not in CHOICES:
            raise ValueError(f"choice must be one of {', '.join(CHOICES)}, got {choice!r}")
        if not 0.0 < confidence < 1.0:
            raise ValueError(f"confidence must be in (0, 1), got {confidence}")
        self.recognizer, self.limits = recognizer, limits
        self.footprint, self.support = footprint, support
        self.budget, self.confidence = int(budget), confidence
        self.position_precision, self.angle_precision = position_precision, angle_precision
        self.miss_rate, self.considered = miss_rate, considered
        self.choice, self._rng = choice, np.random.default_rng(seed)
        self.features: list = []
        self.goals = 0
        self.misses: list = []          # (kind, goal x, length) of goals that found nothing
        self.ruled_out: list = []       # (model, feature, goal x) of goals that failed
        self.stops_in_a_row = 0         # goals in a row the robot stopped in (ROBOT_STOPPED)
        self._targets = {name: targets(m, limits) for name, m in recognizer.models.items()}
        self.result = None
        self.hypotheses: tuple = ()
        self.probabilities = np.zeros(0)
        self.history: list = []         # per decision: (hypotheses, probabilities, decision)
        self._recognize()

    # -- evidence ----------------------------------------------------------------------------
    def sensed(self, features, candidate: Candidate | None = None) -> None:
        """The features a goal sensed (april_recognition.sensed.SensedFeature; an edge's
        face too). With ``candidate``: the goal ended with a feature that is not the one
        hypothesized but lies square to it (``usable``): evidence as it is, and the
        candidate is not tried again."""
        self.goals += 1
        self.features += [f for f in features if isinstance(f, SensedFeature)]
        if candidate is not None:
            self.ruled_out.append((candidate.model, candidate.label, candidate.x))
        self._recognize()

    def missed(self, candidate: Candidate, features=()) -> None:
        """A goal that ran and did not find its feature where predicted (nothing there, a
        boundary under the pair, or a feature not the one hypothesized and not ``usable``):
        the hypotheses that predicted one there lose ``miss_rate`` of their weight.
        ``features``: what the goal sensed as planned on the way (an edge's face)."""
        self.goals += 1
        self.misses.append((candidate.kind, candidate.x, candidate.length))
        self.ruled_out.append((candidate.model, candidate.label, candidate.x))
        self.features += [f for f in features if isinstance(f, SensedFeature)]
        self._recognize()

    def goal_ended(self, candidate: Candidate, cause: str | None, by_products=(),
                   feature=None) -> str:
        """Take the end of the sensing goal sent for ``candidate`` as evidence: the one
        mapping the Recognize server and the offline loop share.

        Parameters
        ----------
        candidate : Candidate
        cause : str or None
            None when the goal succeeded; else its failure's cause
            (april_sensing.observations, see ``cause_of``).
        by_products : sequence of SensedFeature
            What the goal sensed on the way (an edge's face).
        feature : SensedFeature or None
            What it sensed last: the feature asked for when it succeeded; for a goal
            that failed, what it found instead, if anything.

        Returns
        -------
        str
            ``"sensed"``, or the failure's kind (MISSED, COULD_NOT_RUN, FATAL): a found
            feature not the one hypothesized is taken when it is ``usable`` (still
            ``MISSED`` then, since the goal did not find its feature).
        """
        everything = [*by_products, *([feature] if feature is not None else [])]
        self.stops_in_a_row = self.stops_in_a_row + 1 if cause == ob.ROBOT_STOPPED else 0
        if cause is None:
            self.sensed(everything)
            return SENSED
        kind = failure_kind(cause)
        if self.stops_in_a_row >= STOPS_IN_A_ROW:
            return FATAL              # stopped again where it stood: it cannot get out
        if kind == MISSED and feature is not None and usable(candidate.kind, feature.x,
                                                             candidate.x):
            self.sensed(everything, candidate=candidate)      # found square, elsewhere
        elif kind == MISSED:
            self.missed(candidate, by_products)
        elif kind == COULD_NOT_RUN:
            self.could_not_run(candidate)
        return kind

    def could_not_run(self, candidate: Candidate) -> None:
        """A goal refused or out of reach: no evidence on the object; not tried again."""
        self.ruled_out.append((candidate.model, candidate.label, candidate.x))

    def _recognize(self) -> None:
        self.result = self.recognizer.recognize(self.features, self.footprint, self.support)
        hyps = self.result.hypotheses
        p = np.array([h.probability for h in hyps])
        for kind, x, length in self.misses:
            for i, h in enumerate(hyps):
                if found_by(self.recognizer.models[h.model], h, kind, x, length,
                             self.limits) is not None:
                    p[i] *= self.miss_rate
        if len(p):
            p = p / p.sum()
            order = np.argsort(-p, kind="stable")
            hyps, p = _grouped([hyps[i] for i in order], p[order])
        self.hypotheses, self.probabilities = tuple(hyps), p

    # -- the decision ------------------------------------------------------------------------
    @property
    def best(self):
        return self.hypotheses[0] if self.hypotheses else None

    def precise(self, hyp) -> bool:
        """Whether a hypothesis's location is as precise as asked."""
        std = np.sqrt(np.clip(np.diag(hyp.cov), 0.0, None))
        return bool(std[:3].max() <= self.position_precision
                    and std[3:].max() <= self.angle_precision)

    def decide(self):
        """The next decision: ``Sense(candidate)`` or ``Finish(recognized, message)``."""
        decision = self._decide()
        self.history.append((self.hypotheses, self.probabilities.copy(), decision))
        return decision

    def _decide(self):
        if not self.hypotheses:
            return Finish(False, f"{NO_HYPOTHESIS}: no model of the library fits the "
                                 f"{len(self.features)} features sensed")
        best, p = self.best, float(self.probabilities[0])
        mine = np.array([h.model == best.model for h in self.hypotheses])
        model_p = float(self.probabilities[mine].sum())
        placed = p >= self.confidence                 # one place of one model left
        alone = model_p >= self.confidence            # one model left, in one place or more
        named = f"{best.model}, probability {p:.3f}, {self._precision_text(best)}"
        if placed and self.precise(best):
            return Finish(True, f"{RECOGNIZED}: {named}")
        if self.goals >= self.budget:
            if alone:
                return Finish(True, f"{RECOGNIZED}: {self._named(best, p, model_p)}; the "
                                    f"{BUDGET_SPENT} ({self.budget} goals) before the "
                                    f"{'precision' if placed else 'one place'} asked")
            return Finish(False, f"{BUDGET_SPENT} ({self.budget} goals): {self._state()}")
        candidate = (self.locating() if placed else self.discriminating()
                     if self.choice == "information" else self.baseline())
        if candidate is None:
            if placed:
                return Finish(True, f"{RECOGNIZED}: {named}; no sensable feature narrows "
                                    "the location further")
            if alone:
                return Finish(True, f"{RECOGNIZED}: {self._named(best, p, model_p)}; no "
                                    "sensable feature tells its places apart")
            return Finish(False, f"{NOTHING_DISCRIMINATES}: {self._state()}")
        return Sense(candidate)

    def _named(self, best, p: float, model_p: float) -> str:
        """The best hypothesis named with its model's probability over its places."""
        places = sum(h.model == best.model for h in self.hypotheses)
        return (f"{best.model}, probability {model_p:.3f} over {places} places, the "
                f"likeliest {p:.3f} ({self._precision_text(best)})")

    def candidates(self):
        """``(k, Target)`` for the considered hypotheses' targets not ruled out nor
        already paired in their hypothesis."""
        out = []
        weighed = [(self.recognizer.models[h.model], h) for h, p in
                   zip(self.hypotheses, self.probabilities, strict=True) if p >= PLAUSIBLE]
        for k, h in enumerate(self.hypotheses[:self.considered]):
            paired = set(h.pairings)
            for target in self._targets[h.model]:
                if target.feature in paired:
                    continue
                place = sp.oplus(h.x, target.frame)
                if any(model == h.model and feature == target.label
                       and np.linalg.norm(x[:3] - place[:3]) < SAME_PLACE
                       for model, feature, x in self.ruled_out):
                    continue
                if self._sensed_there(target.kind, place):
                    continue
                if any(straddles(m, other, target.kind, place, target.length, self.limits)
                       for m, other in weighed):
                    continue
                out.append((k, target))
        return out

    def _sensed_there(self, kind: int, place: np.ndarray) -> bool:
        """Whether a feature of ``kind`` was sensed where ``place`` (a goal frame, world)
        puts one: within SAME_PLACE (m) and MATCH_ANGLE in the components it binds."""
        for f in self.features:
            if f.kind != kind:
                continue
            e = sp.bound_error(kind, place, f.x)
            b = list(sp.BOUND_COMPONENTS[kind])
            lengths = [abs(v) for i, v in zip(b, e, strict=True) if i < 3]
            angles = [abs(v) for i, v in zip(b, e, strict=True) if i >= 3]
            if max(lengths, default=0.0) < SAME_PLACE and max(angles, default=0.0) < MATCH_ANGLE:
                return True
        return False

    def discriminating(self):
        """The candidate that most lowers the bound on confusing the hypotheses, or None
        when none lowers it by a worthwhile fraction."""
        hyps, p = self.hypotheses, self.probabilities
        before = confusion(p)
        best, best_after, worst, best_rate = None, before, None, 0.0
        for k, target in self.candidates():
            after, pair = discrimination(self.recognizer.models, hyps, p, (k, target),
                                         self.limits)
            if before - after < NEGLIGIBLE * before:
                continue
            rate = (before - after) / COST[target.kind]
            if rate > best_rate:
                best, best_after, worst, best_rate = (k, target), after, pair, rate
        if best is None:
            return None
        k, target = best
        others = [f"{hyps[i].model} ({p[i]:.2f})" for i in range(1, min(len(hyps), 4))]
        reason = (f" (probability {p[k]:.2f}) tells apart the {len(hyps)} hypotheses best "
                  f"for its cost: "
                  f"the bound on confusing them falls from {before:.3f} to "
                  f"{best_after:.3f}; the best's rivals {', '.join(others) or 'none'}")
        if worst is not None and best_after > 0:
            reason += f"; least told apart: {hyps[worst[0]].model} and {hyps[worst[1]].model}"
        return _candidate(hyps[k], target, before - best_after, reason)

    def baseline(self):
        """The next candidate by the ``fixed`` or the ``random`` choice, or None when
        there is none."""
        found = self.candidates()
        if not found:
            return None
        k, target = (found[0] if self.choice == "fixed"
                     else found[int(self._rng.integers(len(found)))])
        return _candidate(self.hypotheses[k], target, 0.0,
                          f" (probability {self.probabilities[k]:.2f}): the {self.choice} "
                          "choice")

    def locating(self):
        """The best hypothesis's candidate that carries the most information on its
        location, or None when none carries a worthwhile amount."""
        h = self.best
        best, best_gain = None, NEGLIGIBLE
        for k, target in self.candidates():
            if k != 0:
                continue
            gain = _information(target.kind, predicted(h.x, h.cov, target.frame)[1])
            if gain / COST[target.kind] > best_gain / COST[best.kind if best else sp.PLANE]:
                best, best_gain = target, gain
        if best is None:
            return None
        return _candidate(h, best, best_gain,
                          f", the one hypothesis left: it narrows the location most "
                          f"({best_gain:.2f} nats); now {self._precision_text(h)}")

    def _precision_text(self, hyp) -> str:
        std = np.sqrt(np.clip(np.diag(hyp.cov), 0.0, None))
        return (f"location std {1e3 * std[:3].max():.1f} mm, "
                f"{np.degrees(std[3:].max()):.2f} deg (asked {1e3 * self.position_precision:.1f}"
                f" mm, {np.degrees(self.angle_precision):.2f} deg)")

    def _state(self) -> str:
        """The hypotheses left, in words (there is one at least: ``_decide`` said so)."""
        shown = ", ".join(f"{h.model} {p:.2f}" for h, p in
                          zip(self.hypotheses[:4], self.probabilities[:4], strict=True))
        return f"{len(self.hypotheses)} hypotheses left ({shown})"
