"""What the sensing goals of one recognition have said (pure numpy; no rclpy).

A goal's end is evidence of one of four kinds (``failure_kind``, ``Evidence.goal_ended``):

sensed
    the feature asked for, and what the goal sensed on the way (an edge's face): the
    recognizer pairs them with the models' features, and the hypotheses have their
    probability multiplied by the likelihood of a find there under them
    (``found_likelihood``: a hypothesis that gives the goal no chance of its feature
    there, a spot over an L's notch, is all but ruled out by a find);
missed
    the goal ran and did not find its feature where predicted (nothing there, a boundary
    under the pair, or another feature that is not ``usable``): the hypotheses that
    predicted a feature there have their probability multiplied by the miss's
    likelihood under them (``miss_rate``, more where the beams may land off the face:
    ``weigh``); a feature found square to the goal, elsewhere, is taken as sensed;
could not run
    out of reach, a bad goal, a timeout, an obstacle, an estimate that failed: no evidence
    on the object, and the candidate is not tried again;
fatal
    a contact, a silent driver or controller, or a robot stopped again where it stood:
    the recognition stops.

The hypotheses the recognizer gives for the features sensed, weighed by the misses and
the finds (the outcome model the choice of goals predicts with, april_recognition.choice),
become the belief (``belief``): those of one model at one location within their
uncertainty are one answer (``grouped``).
"""

from dataclasses import dataclass, field, replace

import numpy as np

import april_spmodel as sp
from april_recognition.answers import same_place
from april_recognition.predictions import (
    USABLE_ANGLE,
    found_by_many,
    found_chance,
    miss_likelihood,
)
from april_recognition.sensable import Candidate
from april_recognition.sensed import SensedFeature
from april_sensing import observations as ob
from april_spmodel import chi2

SENSED, MISSED, COULD_NOT_RUN, FATAL = "sensed", "missed", "could not run", "fatal"
#: A sensing goal that ended for one of these found nothing where it looked: evidence.
MISSED_CAUSES = (ob.NOT_FOUND, ob.OUT_OF_RANGE)
#: One that could not run for one of these failed on the robot's reach (its joint limits,
#: a singularity), which depends on the tool's place and orientation: goals about as
#: oriented nearby fail alike (april_recognition.choice.REACH_RADIUS).
REACH_CAUSES = (ob.OUT_OF_REACH, ob.ROBOT_STOPPED)
#: One that ended for one of these says the cell cannot go on: recognition stops too (a
#: robot stopped at a joint limit or a singularity is given the next goal: a motion away
#: from it goes on; STOPS_IN_A_ROW).
FATAL_CAUSES = (ob.CONTACT, ob.DRIVER_SILENT, ob.CONTROLLER_SILENT, ob.SENSOR_FAULT)
#: A robot stopped (at a singularity, a joint limit) that the next goal leaves where it is
#: has stopped again at once (before a motion of that goal's own ended): after this many
#: such goals in a row, recognition stops too.
STOPS_IN_A_ROW = 2
#: The likelihood of a find under a hypothesis that gives the goal no chance of its
#: feature there: the goal met another surface (a neighbour, a model's error) that looked
#: like it. The least likelihood a find has (``found_likelihood``).
FOUND_ANYWAY = 0.01
#: Hypotheses of one model whose locations differ by less than this chi-square quantile (6
#: dof, their covariances summed) are one answer.
SAME_ANSWER = 0.99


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


@dataclass
class Evidence:
    """The features sensed and the goals that failed, goal by goal.

    Attributes
    ----------
    features : list of SensedFeature
        In the order sensed.
    goals : int
        Sensing goals that ran (those that could not run are not counted).
    misses : list of april_recognition.sensable.Candidate
        The goals that found nothing where their feature was predicted.
    found : list of april_recognition.sensable.Candidate
        The goals that sensed their feature as planned.
    ruled_out : list of april_recognition.sensable.Candidate
        The goals not to try again (missed, could not run, or found square elsewhere).
    unreachable : list of april_recognition.sensable.Candidate
        The goals that could not run for the robot's reach (REACH_CAUSES).
    stops_in_a_row : int
        Goals in a row that ended with the robot stopped (ROBOT_STOPPED) where it stood;
        one that stopped it after a motion of its own (``moved``) counts as the first.
    """

    features: list = field(default_factory=list)
    goals: int = 0
    misses: list = field(default_factory=list)
    found: list = field(default_factory=list)
    ruled_out: list = field(default_factory=list)
    unreachable: list = field(default_factory=list)
    stops_in_a_row: int = 0

    def sensed(self, features, goal: Candidate | None = None) -> None:
        """A goal that sensed ``features`` (its feature and its by-products). With
        ``goal``: the features are not the one hypothesized but lie square to it
        (``usable``), and the goal is not tried again."""
        self.goals += 1
        self.features += [f for f in features if isinstance(f, SensedFeature)]
        if goal is not None:
            self.ruled_out.append(goal)

    def given(self, features) -> None:
        """Features a goal of another object's recognition sensed on this one (a scene's
        evidence shared, april_recognition.scene): no goal of this recognition."""
        self.features += [f for f in features if isinstance(f, SensedFeature)]

    def elsewhere(self, goal: Candidate) -> None:
        """A goal that ran and sensed another object's features only (they went to its
        recognition): counted, no evidence on this object, not tried again."""
        self.goals += 1
        self.ruled_out.append(goal)

    def found_elsewhere(self, goal: Candidate) -> None:
        """Another recognition's goal that sensed its feature as planned, a feature this
        one takes (a blob's ways, april_recognition.scene): the find weighs this
        recognition's hypotheses as its own would; not counted as its goal."""
        self.found.append(goal)

    def missed_elsewhere(self, goal: Candidate) -> None:
        """Another recognition's goal that found nothing where this one's hypotheses may
        predict a feature (a blob's ways, april_recognition.scene): the miss weighs them
        as this recognition's own would, not counted as its goal; not tried again."""
        self.misses.append(goal)
        self.ruled_out.append(goal)

    def missed(self, goal: Candidate, features=()) -> None:
        """A goal that ran and did not find its feature where predicted; ``features``:
        what it sensed as planned on the way (an edge's face)."""
        self.goals += 1
        self.misses.append(goal)
        self.ruled_out.append(goal)
        self.features += [f for f in features if isinstance(f, SensedFeature)]

    def could_not_run(self, goal: Candidate, cause: str = "") -> None:
        """A goal refused or out of reach: no evidence on the object; not tried again,
        nor, when ``cause`` is one of REACH_CAUSES, goals about as oriented near it."""
        self.ruled_out.append(goal)
        if cause in REACH_CAUSES:
            self.unreachable.append(goal)

    def goal_ended(self, goal: Candidate, cause: str | None, by_products=(),
                   feature=None, moved: bool = False) -> str:
        """Take the end of a sensing goal as evidence.

        Parameters
        ----------
        goal : april_recognition.sensable.Candidate
            The goal's candidate.
        cause : str or None
            None when the goal succeeded; else its failure's cause
            (april_sensing.observations; the SenseFeature result's ``cause``).
        by_products : sequence of SensedFeature
            What the goal sensed on the way (an edge's face).
        feature : SensedFeature or None
            What it sensed last: the feature asked for when it succeeded; for a goal
            that failed, what it found instead, if anything.
        moved : bool
            Whether a motion of its own had ended (april_recognition.loop.SensingEnd.
            moved): a robot stopped after it is stopped anew, not again where it stood.

        Returns
        -------
        str
            SENSED, or the failure's kind (MISSED, COULD_NOT_RUN, FATAL): a found
            feature not the one hypothesized is taken when it is ``usable`` (still
            MISSED then, since the goal did not find its feature).
        """
        everything = [*by_products, *([feature] if feature is not None else [])]
        if cause != ob.ROBOT_STOPPED:
            self.stops_in_a_row = 0
        else:
            self.stops_in_a_row = 1 if moved else self.stops_in_a_row + 1
        if cause is None:
            self.sensed(everything)
            if feature is not None:
                self.found.append(goal)
            return SENSED
        kind = failure_kind(cause)
        if self.stops_in_a_row >= STOPS_IN_A_ROW:
            return FATAL              # stopped again where it stood: it cannot get out
        if kind == MISSED and feature is not None and usable(goal.kind, feature.x, goal.x):
            self.sensed(everything, goal=goal)                # found square, elsewhere
        elif kind == MISSED:
            self.missed(goal, by_products)
        elif kind == COULD_NOT_RUN:
            self.could_not_run(goal, cause)
        return kind


def chances(models: dict, hypotheses, goals, limits, spot: bool = False,
            as_hypothesized: bool = False) -> np.ndarray:
    """Each hypothesis's chance of each goal's feature where the goal looks
    (april_recognition.predictions.found_chance: 0 where it predicts none, 1 where the
    goal surely meets one), with ``spot`` that of a plane goal's spot itself on the face
    rather than the whole circle its beams sweep, with ``as_hypothesized`` that of its
    finding the feature as the one it hypothesized (within the sensing's gate against the
    goal's covariance); shape (len(goals), len(hypotheses))."""
    return np.array([[found_chance(models[h.model], h, g.kind, g.x, g.length, limits,
                                   0.0 if spot and g.kind == sp.PLANE else g.span, g.inset,
                                   g.cov if as_hypothesized else None)
                      for h in hypotheses] for g in goals],
                    dtype=float).reshape(len(goals), len(hypotheses))


def miss_likelihoods(models: dict, hypotheses, misses, limits, miss_rate: float):
    """Per hypothesis, the likelihood of the goals that missed under it: the product, over
    them, of ``miss_likelihood`` of its ``chances`` of a feature there; shape (n,)."""
    return np.prod(miss_likelihood(chances(models, hypotheses, misses, limits), miss_rate),
                   axis=0)


def found_likelihood(chance, miss_rate: float):
    """The probability that a goal finds its feature under a hypothesis that gives it
    ``chance`` (scalar or array) of it there: there and not missed, at least FOUND_ANYWAY.
    The chooser's outcome model (april_recognition.choice), with that floor."""
    return np.maximum((1.0 - miss_rate) * np.asarray(chance, dtype=float), FOUND_ANYWAY)


def outcome_likelihoods(models: dict, hypotheses, evidence: "Evidence", limits,
                        miss_rate: float) -> np.ndarray:
    """Per hypothesis, the likelihood of the goals' outcomes under it: the misses'
    (``miss_likelihoods``) times the finds' (the product of ``found_likelihood`` of its
    chance of each found feature where its goal looked); shape (n,). The recognizer's
    score is the likelihood of what was sensed given that it was found; this adds that of
    finding it at all where the goals looked, and of finding nothing where they missed. A
    plane's find is weighed by the chance of its spot on the face, not of the whole
    circle of its beams (``chances``' ``spot``): beams a little past a face's boundary
    onto a chamfer or a low step still sense it as the face, so that a hypothesis a few
    millimetres off would otherwise lose to a rival for the find its own face made (a
    chamfered box's top found 4 mm from its chamfer, read as a plain box, p 1.000). A find
    is the goal's feature found as it hypothesized (``chances``' ``as_hypothesized``): a
    hypothesis whose feature there lies off the goal's gate predicts it refused, not
    found. A miss is not gated: a goal whose feature lies off its gate still senses it
    (refused and taken as sensed elsewhere, ``Evidence.goal_ended``), and misses no more
    often (in the simulator, 0 of 40 goals of the box on the tall box and back missed)."""
    found = chances(models, hypotheses, evidence.found, limits, spot=True,
                    as_hypothesized=True)
    return (miss_likelihoods(models, hypotheses, evidence.misses, limits, miss_rate)
            * np.prod(found_likelihood(found, miss_rate), axis=0))


def at_least(probabilities: np.ndarray, count: int) -> np.ndarray:
    """The probability of at least ``count`` of independent events, each of its own
    probability: ``probabilities`` (m, n), m events per column, a Poisson binomial's
    upper tail per column; shape (n,)."""
    p = np.asarray(probabilities, dtype=float)
    dist = np.zeros((p.shape[0] + 1, p.shape[1]))
    dist[0] = 1.0
    for row in p:                                  # the distribution of the events so far
        dist[1:] = dist[1:] * (1.0 - row) + dist[:-1] * row
        dist[0] = dist[0] * (1.0 - row)
    return np.clip(dist[count:].sum(axis=0), 0.0, 1.0)


def misses_tail(models: dict, hypotheses, evidence: "Evidence", limits,
                miss_rate: float) -> np.ndarray:
    """Per hypothesis, the probability under it of at least as many misses as the goals
    had: each goal that ran on the object (found or missed) misses with ``1 -
    found_likelihood`` of its chance of a feature where it looked (the beams' whole
    circle, as a miss is weighed: ``chances``), independently (``at_least``); shape (n,).
    A hypothesis with a small tail predicted features where the goals found none more
    often than its misses' rate explains: the goals contradict it."""
    goals = [*evidence.found, *evidence.misses]
    found = found_likelihood(chances(models, hypotheses, goals, limits), miss_rate)
    return at_least(1.0 - found.reshape(len(goals), len(hypotheses)),
                    len(evidence.misses))


def weigh(hypotheses, likelihoods) -> np.ndarray:
    """The hypotheses' probabilities after the goals' outcomes: each multiplied by their
    ``likelihoods`` under it (``outcome_likelihoods``), and the whole normalized."""
    p = np.array([h.probability for h in hypotheses], dtype=float) * likelihoods
    return p / p.sum() if len(p) else p


def log_evidence(hypotheses, likelihoods) -> float:
    """``log sum_h exp(score_h) L_h``: the log evidence of a query (the recognizer's
    hypotheses, their scores its log evidence) with the goals' outcomes, ``L_h`` their
    likelihood under each (``outcome_likelihoods``); -inf without a hypothesis."""
    if not len(hypotheses):
        return -np.inf
    scores = (np.array([h.score for h in hypotheses], dtype=float)
              + np.log(np.maximum(likelihoods, 1e-300)))
    top = scores.max()
    return float(top + np.log(np.exp(scores - top).sum()))


def grouped(hypotheses: list, probabilities: np.ndarray) -> tuple:
    """Hypotheses of one model at one location within their uncertainty (interpretations
    that differ in a feature left spurious) as one: the most probable stands for them,
    with their summed probability. Best first, as given."""
    kept, mass = [], []
    gate = float(chi2.ppf(SAME_ANSWER, 6))
    for h, p in zip(hypotheses, probabilities, strict=True):
        for k, other in enumerate(kept):
            if other.model == h.model and same_place(other, h, gate):
                mass[k] += p
                break
        else:
            kept.append(h)
            mass.append(p)
    return tuple(kept), np.array(mass)


def belief(hypotheses, weights, parents=None) -> tuple:
    """The hypotheses with their ``weights`` (``weigh``), best first, one per answer:
    ``(hypotheses, probabilities)``. With ``parents`` (per hypothesis, the index of the
    one it is a branch of: april_recognition.answers.unmerged), the branches of one
    parent are first one answer, whichever weighs most standing for them with their
    weight summed and the parent's score (their evidence summed); then the hypotheses of
    one model at one place are (``grouped``)."""
    weights = np.asarray(weights, dtype=float)
    if not len(weights):
        return (), weights
    if parents is not None:
        groups = {}
        for h, w, k in zip(hypotheses, weights, parents, strict=True):
            groups.setdefault(k, []).append((h, w))
        hypotheses, weights = [], []
        for members in groups.values():
            h = max(members, key=lambda m: m[1])[0]           # the first of the heaviest
            if len(members) > 1:
                h = replace(h, score=float(np.logaddexp.reduce([m.score for m, _ in members])))
            hypotheses.append(h)
            weights.append(sum(w for _, w in members))
        weights = np.array(weights)
    order = np.argsort(-weights, kind="stable")
    return grouped([hypotheses[i] for i in order], weights[order])


def nearest_explaining(feature, among, default, models: dict, limits, gate: float,
                       plausible: float):
    """Which of ``among`` (``(key, hypotheses, probabilities)``, a recognition's belief
    each) explains a sensed feature best: the key of the one with a hypothesis at least
    ``plausible`` whose own feature at the sensed one's place (predictions.found_by_many)
    is nearest it, in Mahalanobis distance over the components the kind binds, within
    the ``gate`` (a chi-square confidence); ``default`` when none is (or it is as near).
    A scene's evidence shared (april_recognition.scene)."""
    kind = feature.kind
    b = sp.binding_matrix(kind)
    bound = chi2.ppf(gate, b.shape[0])
    nearest = {}
    for key, hypotheses, probabilities in among:
        nearest[key] = np.inf
        for h, p in zip(hypotheses, probabilities, strict=True):
            if p < plausible:
                continue
            seen = found_by_many(models[h.model], h, kind, np.asarray(feature.x)[None],
                                 [0.0], limits, [0.0], None)[0]
            if seen is None:
                continue
            d = sp.bound_error(kind, feature.x, seen[0])
            s = b @ (np.asarray(feature.cov) + seen[1]) @ b.T
            nearest[key] = min(nearest[key], float(d @ np.linalg.solve(s, d)))
    best = min(nearest, key=nearest.get)
    if not nearest[best] <= bound or nearest.get(default, np.inf) <= nearest[best]:
        return default
    return best
