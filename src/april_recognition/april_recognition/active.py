"""Active recognition: one recognition's belief, and the next decision (pure; no rclpy).

From the footprint prior and the features sensed so far (april_recognition.evidence),
the recognizer's hypotheses, weighed by the goals that missed, are the belief: each a
model at a location with its covariance and a probability. ``ActiveRecognition.decide``
says what to do next:

- ``Finish(recognized=True)`` when one hypothesis is left (its probability at least
  ``confidence``) and located as precisely as asked; also when one model is left in two
  places that nothing sensable tells apart (its hypotheses summing to ``confidence``),
  the message saying so;
- ``Sense(candidate)``: the next sensing goal (april_recognition.choice: the one that
  best tells the hypotheses apart, or that best narrows the one left's location);
- ``Finish(recognized=False)`` when the budget is spent, nothing sensable discriminates,
  or no hypothesis is left; and, when the belief takes the vision's footprint for a gross
  error (``DOUBTED``), instead of an answer short of one place or of the precision asked
  judged from the sensed features alone: what they leave free rests on the footprint
  they disagree with (``ActiveRecognition.unlocated``).

A best hypothesis that the goals contradict (``ActiveRecognition.contradicted``: under it,
as many misses as the goals had are less likely than the recognizer's gates leave) is no
answer however probable against the others; an end without an answer says so. An answer
reports the covariance its precision is judged by (``ActiveRecognition.reported``).

The Recognize action server and the ROS-free loop (april_bringup.active) both drive it
through april_recognition.loop.RecognitionLoop. The defaults of its settings, and of the
server's parameters that set them, are one table, ``PARAMETERS``.
"""

from dataclasses import dataclass, replace

import numpy as np

import april_spmodel as sp
from april_description.parameters import Parameter
from april_recognition import choice as ch
from april_recognition import wording
from april_recognition.answers import unmerged
from april_recognition.evidence import (
    Evidence,
    belief,
    log_evidence,
    misses_tail,
    outcome_likelihoods,
    weigh,
)
from april_recognition.location import footprint_centroid, footprint_residuals
from april_recognition.recognizer import Recognizer
from april_recognition.sensable import Candidate, Sensable

#: What a location's precision is judged from (ActiveRecognition's ``precision_from``).
PRECISION_FROM = ("features", "all")
#: The settings of a recognition (ActiveRecognition's, the Recognize server's parameters).
PARAMETERS = {
    "feature_budget": Parameter(6, "Sensing goals a recognition may send", 1, 50),
    "confidence": Parameter(0.99, "Probability at which a model (its hypotheses summed) "
                                  "and a place of it are the one left", 0.5, 0.999999),
    "position_precision": Parameter(0.01, "Largest position standard deviation asked for, "
                                          "m", 1e-4, 0.5),
    "angle_precision": Parameter(0.035, "Largest angle standard deviation asked for, rad",
                                 1e-4, 1.0),
    "miss_rate": Parameter(0.05, "Probability that a goal misses a feature that is where "
                                 "it was predicted", 1e-4, 0.5),
    "choice": Parameter("information", "How the next feature is chosen: information "
                                       "(the one whose outcome tells most about the "
                                       "hypotheses), or the baselines fixed and random",
                        choices=ch.CHOICES),
    "precision_from": Parameter("all", "What the location's precision asked is "
                                            "judged from: features (the sensed features "
                                            "and the support alone; the vision's "
                                            "footprint seeds and gates the hypotheses) or "
                                            "all (the footprint too, unless the belief "
                                            "takes it for a gross error)",
                                choices=PRECISION_FROM),
    "cost": Parameter("goals", "What the information-driven choice spends: goals (one "
                               "each) or time (a goal's sensing time)",
                      choices=tuple(ch.COSTS)),
}
_DEFAULT = {name: p.default for name, p in PARAMETERS.items()}
#: The hypotheses, best first, whose targets are candidates (all are weighed).
CONSIDERED = 6
#: The belief takes the vision's footprint for a gross error when its hypotheses that do
#: (``footprint_left_out``) hold more than this: a location's precision is then judged
#: from the sensed features alone, whatever ``precision_from`` says, and a recognition
#: that ends short of it names the footprint instead of answering.
DOUBTED = 0.5


@dataclass(frozen=True)
class Sense:
    """Decision: sense this candidate next."""

    candidate: Candidate


@dataclass(frozen=True)
class Finish:
    """Decision: stop. ``recognized`` when one model is left (its hypotheses' probabilities
    summing to at least ``confidence``) and the goals do not contradict the best
    (ActiveRecognition.contradicted), unless the footprint is doubted and the sensed
    features fix no place of it as precisely as asked (ActiveRecognition.unlocated);
    ``message`` says which stop it is, whether one place of it is left (its hypothesis
    at least ``confidence``), and whether the location is as precise as asked; ``stuck``
    when it stops because nothing it may sense now would help (a scene's object then
    waits: april_recognition.scene)."""

    recognized: bool
    message: str
    stuck: bool = False


class ActiveRecognition:
    """One recognition: the evidence, the belief it gives, the next decision.

    Parameters
    ----------
    recognizer : Recognizer
    sensable : april_recognition.sensable.Sensable
        What can be sensed of the recognizer's models (made once with the library).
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
        ``information`` (april_recognition.choice.informative), or, the baselines it is
        measured against, ``fixed`` (the first candidate in a fixed order: the hypotheses
        best first, each model's targets in their order) and ``random`` (any candidate,
        uniformly). Locating the one place left is information-driven for all three.
    seed : int
        Of the ``random`` choice.
    cost : str
        What the information-driven choice spends (april_recognition.choice.COSTS):
        ``goals`` (one each) or ``time`` (a goal's sensing time).
    precision_from : str
        What the location's precision asked is judged from (PRECISION_FROM): ``all``,
        the hypothesis's covariance (the footprint's information in it), or
        ``features``, its ``sensed_cov`` (the sensed features' and the support's alone:
        the recognition senses until they fix the location, and its text says so). The
        belief that takes the footprint for a gross error (``doubted``) judges by the
        ``sensed_cov`` whatever this says.

    Raises
    ------
    ValueError
        A setting out of its range, naming it.
    """

    def __init__(self, recognizer: Recognizer, sensable: Sensable, footprint=None,
                 support=None, budget: int = _DEFAULT["feature_budget"],
                 confidence: float = _DEFAULT["confidence"],
                 position_precision: float = _DEFAULT["position_precision"],
                 angle_precision: float = _DEFAULT["angle_precision"],
                 miss_rate: float = _DEFAULT["miss_rate"], considered: int = CONSIDERED,
                 choice: str = _DEFAULT["choice"], seed: int = 0,
                 cost: str = _DEFAULT["cost"],
                 precision_from: str = _DEFAULT["precision_from"]):
        if budget < 0:
            raise ValueError(f"budget must be >= 0, got {budget}")
        if choice not in ch.CHOICES:
            raise ValueError(f"choice must be one of {', '.join(ch.CHOICES)}, got "
                             f"{choice!r}")
        if not 0.0 < confidence < 1.0:
            raise ValueError(f"confidence must be in (0, 1), got {confidence}")
        if precision_from not in PRECISION_FROM:
            raise ValueError(f"precision_from must be one of {', '.join(PRECISION_FROM)}, "
                             f"got {precision_from!r}")
        if cost not in ch.COSTS:
            raise ValueError(f"cost must be one of {', '.join(ch.COSTS)}, got {cost!r}")
        self.recognizer, self.sensable = recognizer, sensable
        self.footprint, self.support = footprint, support
        self.budget, self.confidence = int(budget), confidence
        self.position_precision, self.angle_precision = position_precision, angle_precision
        self.miss_rate, self.considered = miss_rate, considered
        self.choice, self._rng = choice, np.random.default_rng(seed)
        self.cost, self.precision_from = cost, precision_from
        self.evidence = Evidence()
        self.result = None
        self.hypotheses: tuple = ()
        self.probabilities = np.zeros(0)
        self.history: list = []         # per decision: (hypotheses, probabilities, decision)
        #: ``clear(targets, places, owners) -> (n,) bool``: the goals clear of the
        #: neighbouring objects (set by a scene's recognition, april_recognition.scene;
        #: None alone).
        self.clear = None
        self._recognize()

    @property
    def features(self) -> list:
        """The features sensed, in order (april_recognition.sensed.SensedFeature)."""
        return self.evidence.features

    @property
    def goals(self) -> int:
        """The sensing goals that ran."""
        return self.evidence.goals

    # -- evidence ----------------------------------------------------------------------------
    def goal_ended(self, candidate: Candidate, cause: str | None, by_products=(),
                   feature=None, moved: bool = False) -> str:
        """Take the end of the sensing goal sent for ``candidate`` as evidence
        (april_recognition.evidence.Evidence.goal_ended) and the belief after it; returns
        the end's kind (SENSED, MISSED, COULD_NOT_RUN, FATAL)."""
        goals = self.evidence.goals
        kind = self.evidence.goal_ended(candidate, cause, by_products, feature, moved)
        if self.evidence.goals != goals:
            self._recognize()
        return kind

    def sensed(self, features, candidate: Candidate | None = None) -> None:
        """A goal sensed ``features`` (Evidence.sensed)."""
        self.evidence.sensed(features, candidate)
        self._recognize()

    def given(self, features) -> None:
        """Features another object's goal sensed on this one (Evidence.given)."""
        self.evidence.given(features)
        self._recognize()

    def elsewhere(self, candidate: Candidate) -> None:
        """A goal that sensed only another object's features (Evidence.elsewhere)."""
        self.evidence.elsewhere(candidate)

    def missed(self, candidate: Candidate, features=()) -> None:
        """A goal found nothing where its feature was predicted (Evidence.missed)."""
        self.evidence.missed(candidate, features)
        self._recognize()

    def could_not_run(self, candidate: Candidate, cause: str = "") -> None:
        """A goal refused or out of reach, for ``cause`` (Evidence.could_not_run)."""
        self.evidence.could_not_run(candidate, cause)

    def _recognize(self) -> None:
        self.result = self.recognizer.recognize(self.evidence.features, self.footprint,
                                                self.support)
        # A place the footprint trusted and left out both give is weighed branch by
        # branch: they predict the goals' outcomes differently.
        hypotheses, parents = unmerged(self.result.hypotheses)
        likelihoods = outcome_likelihoods(self.recognizer.models, hypotheses, self.evidence,
                                          self.sensable.limits, self.miss_rate)
        weights = weigh(hypotheses, likelihoods)
        self.hypotheses, self.probabilities = belief(hypotheses, weights, parents)
        #: The probability that the vision's footprint is a gross error: the belief's
        #: share of the hypotheses that take it for one (``footprint_left_out``), those
        #: grouped under another included.
        self.footprint_doubt = float(sum(
            w for h, w in zip(hypotheses, weights, strict=True) if h.footprint_left_out))
        #: The log evidence of the footprint and the features under this recognition's
        #: models (april_recognition.evidence.log_evidence: its hypotheses' scores
        #: weighed by the goals' outcomes, outcome_likelihoods); -inf without a
        #: hypothesis. Comparable between recognitions of the same features (a blob's
        #: ways, april_recognition.scene).
        self.log_evidence = log_evidence(hypotheses, likelihoods)

    # -- the decision ------------------------------------------------------------------------
    @property
    def best(self):
        return self.hypotheses[0] if self.hypotheses else None

    def tail(self, model: bool = False) -> float:
        """The probability, under the best hypothesis (``model``: under its model, its
        places weighed by their probabilities), of at least as many misses as the goals
        had (april_recognition.evidence.misses_tail); 1 without a hypothesis."""
        if not self.hypotheses:
            return 1.0
        members = [k for k, h in enumerate(self.hypotheses)
                   if h.model == self.best.model] if model else [0]
        tails = misses_tail(self.recognizer.models, [self.hypotheses[k] for k in members],
                            self.evidence, self.sensable.limits, self.miss_rate)
        weights = self.probabilities[members]
        return float(tails @ weights / weights.sum()) if weights.sum() > 0 else float(
            tails.mean())

    def contradicted(self, model: bool = False) -> bool:
        """Whether the goals contradict the best hypothesis (``model``: its model over its
        places): under it, as many misses as they had are less probable than the
        recognizer's gates leave (``tail`` under 1 - ``gate``). Such a hypothesis is no
        answer (of one place; of the model), however probable the belief holds it."""
        return self._contradicts(self.tail(model))

    def _contradicts(self, tail: float) -> bool:
        """Whether a misses' tail is under the recognizer's gates' level, 1 - ``gate``."""
        return tail < 1.0 - self.recognizer.gate

    @property
    def doubted(self) -> bool:
        """Whether the belief takes the vision's footprint for a gross error (DOUBTED)."""
        return self.footprint_doubt > DOUBTED

    @property
    def by_features(self) -> bool:
        """Whether precision is judged from the sensed features and the support alone:
        asked (``precision_from`` features), or the footprint ``doubted``."""
        return self.precision_from == "features" or self.doubted

    def judged_cov(self, hyp) -> np.ndarray:
        """The covariance (6, 6) a hypothesis's precision is judged by: its sensed
        features' and the support's alone (``by_features``), or its own."""
        return hyp.features_cov if self.by_features else hyp.cov

    def reported(self, hyp):
        """A hypothesis as the recognition reports it: with the covariance its precision
        is judged by (``judged_cov``), so that an answer judged by its sensed features
        claims no more of its location than they fix."""
        return replace(hyp, cov=self.judged_cov(hyp))

    @property
    def answer(self):
        """The best hypothesis as reported (``reported``), or None."""
        return None if self.best is None else self.reported(self.best)

    def precise(self, hyp) -> bool:
        """Whether a hypothesis's location is as precise as asked."""
        std = np.sqrt(np.clip(np.diag(self.judged_cov(hyp)), 0.0, None))
        return bool(std[:3].max() <= self.position_precision
                    and std[3:].max() <= self.angle_precision)

    def precision_text(self, hyp) -> str:
        return wording.precision_text(self.judged_cov(hyp), self.position_precision,
                                      self.angle_precision, self.by_features)

    def candidates(self) -> list:
        """``(k, Target)``: what may be sensed next (april_recognition.choice.candidates)."""
        return ch.candidates(self.sensable, self.hypotheses, self.probabilities,
                             self.evidence, self.considered, self.clear)

    def decide(self):
        """The next decision: ``Sense(candidate)`` or ``Finish(recognized, message)``."""
        decision = self._decide()
        self.history.append((self.hypotheses, self.probabilities.copy(), decision))
        return decision

    def _standing(self) -> tuple:
        """``(best, p, model_p, placed, alone, precision, tail)`` of the belief now:
        ``placed``, its best hypothesis at ``confidence``, ``alone``, its model, neither
        contradicted by the goals (``contradicted``); ``tail``, the lesser of the two
        misses' tails (``tail``), each computed once here."""
        best, p = self.best, float(self.probabilities[0])
        mine = np.array([h.model == best.model for h in self.hypotheses])
        model_p = float(self.probabilities[mine].sum())
        tail, model_tail = self.tail(), self.tail(model=True)
        placed = p >= self.confidence and not self._contradicts(tail)
        alone = model_p >= self.confidence and not self._contradicts(model_tail)
        return (best, p, model_p, placed, alone,
                self.precision_text(best) + self.footprint_text(best), min(tail, model_tail))

    def footprint_text(self, hyp) -> str:
        """For a hypothesis that takes the vision's footprint for a gross error, where
        the footprint is from where the hypothesis puts the object; else empty."""
        if not hyp.footprint_left_out or self.footprint is None:
            return ""
        origin = footprint_centroid(self.recognizer.models[hyp.model])
        off = footprint_residuals(origin, self.footprint, sp.angles_to_rotation(hyp.x[3:]),
                                  hyp.x[:3])
        return wording.footprint_left_out(float(np.hypot(off[0], off[1])), float(off[2]))

    def spent(self, budget: str) -> Finish:
        """The Finish of a recognition whose budget (``budget``, in words: ``6 goals``) is
        spent now: recognized when one model is left, in one place or more, that the
        goals do not contradict (not when the footprint is doubted and the features fix
        none: ``unlocated``)."""
        if not self.hypotheses:
            return Finish(False, wording.no_hypothesis(len(self.features)))
        best, p, model_p, placed, alone, precision, tail = self._standing()
        if placed and self.precise(best):
            return Finish(True, f"{wording.RECOGNIZED}: {wording.named(best, p, precision)}")
        if alone:
            over_places = wording.named_over_places(self.hypotheses, best, p, model_p,
                                                    precision)
            return self.unlocated(over_places, tail) or Finish(
                True, f"{wording.RECOGNIZED}: {over_places}; the {wording.BUDGET_SPENT} "
                      f"({budget}) before the {'precision' if placed else 'one place'} "
                      "asked")
        return Finish(False, f"{wording.BUDGET_SPENT} ({budget}): "
                             f"{wording.state(self.hypotheses, self.probabilities)}"
                             f"{self.doubt_text(tail)}")

    def doubt_text(self, tail: float) -> str:
        """For a recognition that ends without an answer: that the vision's footprint
        disagrees with the sensed features, when the belief takes it for a gross error
        (``doubted``); that the goals contradict the best hypothesis, or its model, when
        ``tail`` (the lesser of their misses' tails, ``_standing``) is under the gates'
        level (``contradicted``); else empty."""
        text = wording.footprint_doubted(self.footprint_doubt) if self.doubted else ""
        if self.hypotheses and self._contradicts(tail):
            misses = len(self.evidence.misses)
            text += wording.contradicted(
                self.best.model, misses, misses + len(self.evidence.found), tail,
                self.footprint is not None and not self.best.footprint_left_out)
        return text

    def unlocated(self, answer: str, tail: float, stuck: bool = False) -> Finish | None:
        """The Finish of a recognition that would give ``answer`` (its model and places,
        in words) short of one place or of the precision asked while the footprint is
        ``doubted``: not recognized, for what the features leave free (the place among
        the model's, the location along a free direction) is then the footprint's, which
        they disagree with (``stuck`` as the answer would have been; ``tail`` as
        ``doubt_text`` takes it); None when the footprint is not doubted."""
        if not self.doubted:
            return None
        return Finish(False, f"{wording.NOT_LOCATED}: {answer}; the sensed features alone "
                             f"do not fix its location{self.doubt_text(tail)}", stuck=stuck)

    def _decide(self):
        if not self.hypotheses:
            return Finish(False, wording.no_hypothesis(len(self.features)))
        if self.goals >= self.budget:         # spent() answers a precise place first too
            return self.spent(f"{self.budget} goals")
        # placed: one place of one model left; alone: one model left, in one place or more
        # (neither contradicted by the goals)
        best, p, model_p, placed, alone, precision, tail = self._standing()
        named = wording.named(best, p, precision)
        over_places = wording.named_over_places(self.hypotheses, best, p, model_p, precision)
        if placed and self.precise(best):
            return Finish(True, f"{wording.RECOGNIZED}: {named}")
        found = self.candidates()
        if placed:
            candidate = ch.locating(best, self.judged_cov(best), found, precision)
        elif self.choice == "information":
            candidate = ch.informative(self.sensable, self.hypotheses, self.probabilities,
                                       found, self.miss_rate, self.cost)
        else:
            candidate = ch.baseline(self.hypotheses, self.probabilities, found, self.choice,
                                    self._rng)
        if candidate is not None:
            return Sense(candidate)
        if placed:
            return self.unlocated(named, tail, stuck=True) or Finish(
                True, f"{wording.RECOGNIZED}: {named}; no sensable feature narrows the "
                      "location further", stuck=True)
        if alone:
            return self.unlocated(over_places, tail, stuck=True) or Finish(
                True, f"{wording.RECOGNIZED}: {over_places}; no sensable feature tells its "
                      "places apart", stuck=True)
        stop = wording.CONTRADICTED if self._contradicts(tail) else wording.NOTHING_DISCRIMINATES
        return Finish(False, f"{stop}: {wording.state(self.hypotheses, self.probabilities)}"
                             f"{self.doubt_text(tail)}", stuck=True)
