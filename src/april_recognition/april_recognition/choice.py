"""What to sense next: the candidates and the choice among them (pure numpy; no rclpy).

The candidates are the targets (april_recognition.sensable) of the hypotheses left, each
at the place its hypothesis predicts it, less those already paired in their hypothesis,
ruled out by a goal that failed there, sensed there already, or whose beams would
straddle a boundary of any plausible hypothesis's object (``candidates``).

For a candidate, hypothesis h's feature f at its predicted place ``G = x_h (+) g_f``
(world), every hypothesis h' predicts what the sensing strategy would find there
(april_recognition.sensable.found_by), or nothing. Two hypotheses that predict Gaussian
observations ``N(mu, S)`` and ``N(mu', S')`` (the predicted feature's covariance, ``J P
J^T`` from the location's, plus the sensing noise, in the bound components) are told
apart by the observation with a Bayes error at most ``sqrt(p p') exp(-D_B)``, ``D_B``
their Bhattacharyya distance

    D_B = 1/8 d^T S_m^-1 d + 1/2 ln(det S_m / sqrt(det S det S')),  S_m = (S + S') / 2,

``d`` the bound error between the two predicted features; a hypothesis that predicts
nothing there is told apart for certain. The information-driven choice
(``discriminating``) is the candidate that most lowers the union bound on confusing any
two hypotheses,

    E = sum over pairs h < h' of sqrt(p_h p_h') exp(-D_B(h, h')),

from its value before sensing (``D_B = 0``), per unit of the goal's cost (COST). With one
hypothesis left but its location less precise than asked, ``locating`` takes the
candidate whose observation carries the most information on the location,
``1/2 ln det(I + S R^-1)`` over the bound components (S the predicted feature's
covariance from the location's, R the sensing noise's), per cost. ``baseline`` is the
choice it is measured against: the first candidate in a fixed order, or any at random.
"""

import numpy as np

import april_spmodel as sp
from april_recognition import wording
from april_recognition.sensable import (
    MATCH_ANGLE,
    Candidate,
    found_by,
    noise,
    predicted,
    straddling,
)

#: Candidates whose gain is below this are not worth a motion (nats for the location;
#: for discrimination, this fraction of the confusion bound).
NEGLIGIBLE = 0.02
#: What a goal of each kind costs, relative to a plane's (the simulated time the sensing
#: strategies take, docs/sensing.md): candidates are ranked by gain per cost.
COST = {sp.PLANE: 1.0, sp.EDGE: 3.5, sp.VERTEX: 9.0}
#: How the next feature may be chosen (ActiveRecognition's ``choice``): the information-
#: driven choice, and the two baselines it is measured against (docs/benchmarks.md).
CHOICES = ("information", "fixed", "random")
#: Hypotheses at least this probable are weighed for the safety of a goal.
PLAUSIBLE = 1e-3
#: A goal that failed rules out the goals of the same model feature within this of it
#: (m): the same place.
SAME_PLACE = 0.02


def bhattacharyya(kind: int, mine: tuple, theirs: tuple) -> float:
    """The Bhattacharyya distance of two predicted observations ``(x, cov)`` of one kind
    (world x (6,), Cov(e) (6, 6) in its own frame), in the bound components, each with the
    sensing noise added."""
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


def information(kind: int, cov: np.ndarray) -> float:
    """Nats an observation of a feature with predicted Cov(e) ``cov`` (6, 6) carries on
    the location: ``1/2 ln det(I + S R^-1)`` in the bound components."""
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
            oi, oj = observations[i], observations[j]
            if oi is None and oj is None:
                distance = 0.0
            elif oi is None or oj is None:
                distance = np.inf
            else:
                distance = bhattacharyya(target.kind, oi, oj)
            term = float(np.sqrt(probabilities[i] * probabilities[j]) * np.exp(-distance))
            bound += term
            if term > worst_term:
                worst, worst_term = (i, j), term
    return bound, worst


def candidate(h, target, gain: float, why: str) -> Candidate:
    """Hypothesis ``h``'s ``target`` as the candidate to sense, at the place ``h``
    predicts it (world) with that prediction's covariance; its reason names the feature
    and goes on with ``why``."""
    x, cov = predicted(h.x, h.cov, target.frame)
    return Candidate(h.model, target.feature, target.label, target.kind, x, cov,
                     target.length, gain, wording.target_text(h.model, target) + why)


def sensed_there(features, kind: int, place: np.ndarray) -> bool:
    """Whether a feature of ``kind`` was sensed where ``place`` (a goal frame, world)
    puts one: within SAME_PLACE (m) and MATCH_ANGLE in the components it binds."""
    b = np.array(sp.BOUND_COMPONENTS[kind])
    for f in features:
        if f.kind != kind:
            continue
        e = np.abs(sp.bound_error(kind, place, f.x))
        lengths, angles = e[b < 3], e[b >= 3]
        if (lengths.max(initial=0.0) < SAME_PLACE
                and angles.max(initial=0.0) < MATCH_ANGLE):
            return True
    return False


def candidates(sensable, hypotheses, probabilities, evidence, considered: int) -> list:
    """``(k, Target)`` for the ``considered`` best hypotheses' targets not paired in their
    hypothesis, not ruled out (april_recognition.evidence: a goal of that model feature
    failed within SAME_PLACE), not sensed there already, and whose beams straddle no
    plausible hypothesis's boundary; in a fixed order (hypotheses best first, each model's
    targets in their order)."""
    pending = []
    for k, h in enumerate(hypotheses[:considered]):
        paired = set(h.pairings)
        for target in sensable.targets[h.model]:
            if target.feature in paired:
                continue
            place = sp.oplus(h.x, target.frame)
            if any(r.model == h.model and r.label == target.label
                   and np.linalg.norm(r.x[:3] - place[:3]) < SAME_PLACE
                   for r in evidence.ruled_out):
                continue
            if sensed_there(evidence.features, target.kind, place):
                continue
            pending.append((k, target, place))
    if not pending:
        return []
    kinds = [t.kind for _, t, _ in pending]
    lengths = [t.length for _, t, _ in pending]
    places = np.array([place for _, _, place in pending])
    blocked = np.zeros(len(pending), dtype=bool)
    for h, p in zip(hypotheses, probabilities, strict=True):
        if p >= PLAUSIBLE:
            blocked |= straddling(sensable.models[h.model], h, kinds, places, lengths,
                                  sensable.limits)
    return [(k, t) for (k, t, _), b in zip(pending, blocked, strict=True) if not b]


def discriminating(sensable, hypotheses, probabilities, found) -> Candidate | None:
    """Of the candidates ``found`` (``candidates``), the one that most lowers the bound on
    confusing the hypotheses per cost, or None when none lowers it by a worthwhile
    fraction."""
    before = confusion(probabilities)
    best, best_after, worst, best_rate = None, before, None, 0.0
    for k, target in found:
        after, pair = discrimination(sensable.models, hypotheses, probabilities,
                                     (k, target), sensable.limits)
        if before - after < NEGLIGIBLE * before:
            continue
        rate = (before - after) / COST[target.kind]
        if rate > best_rate:
            best, best_after, worst, best_rate = (k, target), after, pair, rate
    if best is None:
        return None
    k, target = best
    why = wording.discriminating_reason(hypotheses, probabilities, k, before, best_after,
                                        worst)
    return candidate(hypotheses[k], target, before - best_after, why)


def baseline(hypotheses, probabilities, found, choice: str, rng) -> Candidate | None:
    """The next candidate by the ``fixed`` (the first of ``found``) or the ``random`` choice
    (any, drawn with ``rng``), or None when there is none."""
    if not found:
        return None
    k, target = (found[0] if choice == "fixed"
                 else found[int(rng.integers(len(found)))])
    return candidate(hypotheses[k], target, 0.0,
                     wording.baseline_reason(probabilities[k], choice))


def locating(hypothesis, found, precision_text: str) -> Candidate | None:
    """Of the candidates ``found`` on the best hypothesis (``k == 0``), the one that
    carries the most information on its location per cost, or None when none carries a
    worthwhile amount."""
    best, best_rate, best_gain = None, NEGLIGIBLE / COST[sp.PLANE], 0.0
    for k, target in found:
        if k != 0:
            continue
        gain = information(target.kind,
                           predicted(hypothesis.x, hypothesis.cov, target.frame)[1])
        if gain / COST[target.kind] > best_rate:
            best, best_rate, best_gain = target, gain / COST[target.kind], gain
    if best is None:
        return None
    return candidate(hypothesis, best, best_gain,
                     wording.locating_reason(best_gain, precision_text))
