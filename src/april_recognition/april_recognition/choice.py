"""What to sense next: the candidates and the choice among them (pure numpy; no rclpy).

The candidates are the targets (april_recognition.sensable) of the hypotheses left, each
at the place its hypothesis predicts it, less those already paired in their hypothesis,
ruled out by a goal that failed there, sensed there already, or whose beams would
straddle a boundary of any plausible hypothesis's object (``candidates``).

For a candidate goal, every plausible hypothesis h predicts its outcome
(april_recognition.predictions.found_by_many): the feature its own model has there, a
Gaussian ``N(mu_h, S_h)`` in the bound components (the location's covariance carried to
the feature, plus the sensing noise), seen with probability ``1 - miss_rate`` and missed
otherwise; or nothing there. The outcome's distribution under h is so a mixture of
"nothing" and a Gaussian, and the information-driven choice (``informative``) is the
candidate whose outcome tells most about which hypothesis is true: the mutual
information ``I(H; Z)`` between the hypotheses (their probabilities ``p``) and the outcome,
per the goal's cost (COST: one goal each, or its sensing time). ``I`` is estimated from
the pairwise Bhattacharyya coefficients ``BC_ij`` of the outcomes' distributions
(Kolchinsky & Tracey, 2017),

    I(H; Z) ~ -sum_i p_i ln sum_j p_j BC_ij,
    BC_ij = sqrt(m_i m_j) + sqrt((1 - m_i)(1 - m_j)) exp(-D_B(i, j)),

``m_i`` the probability that h_i's outcome is "nothing" (``miss_rate`` where it predicts a
feature, 1 where not), ``D_B`` the Bhattacharyya distance of the two Gaussians,

    D_B = 1/8 d^T S^-1 d + 1/2 ln(det S / sqrt(det S_i det S_j)),  S = (S_i + S_j) / 2,

``d`` the bound error between the two predicted features. It is exact when each pair is
either told apart for certain or not at all, a lower bound of ``I`` otherwise, and it
counts a goal's failure as evidence as the recognition does (april_recognition.evidence):
a hypothesis that predicts nothing where another predicts a feature is told from it
unless the feature is missed.

With one hypothesis left but its location less precise than asked, ``locating`` takes the
candidate whose observation carries the most information on the location,
``1/2 ln det(I + S R^-1)`` over the bound components (S the predicted feature's
covariance from the location's, R the sensing noise's), per cost. ``baseline`` is the
choice it is measured against: the first candidate in a fixed order, or any at random.
"""

from dataclasses import replace

import numpy as np

import april_spmodel as sp
from april_recognition import wording
from april_recognition.predictions import (
    MATCH_ANGLE,
    found_by_many,
    miss_likelihood,
    noise,
    predicted,
)
from april_recognition.probes import probe_targets
from april_recognition.sensable import Candidate
from april_recognition.straddle import edge_ends, straddle_reasons, unsafe

#: Candidates whose gain is below this many nats are not worth a motion (on the
#: hypotheses, or on the location).
NEGLIGIBLE = 0.02
#: Nor, on the hypotheses, below this share of their entropy where that is less: near
#: the confidence asked, all that is left is a few hundredths of a nat, and a goal that
#: rules out a rival of 0.004 is worth its motion.
NEGLIGIBLE_SHARE = 0.1
#: What a goal of each kind costs, relative to a plane's, by what is counted: goals (one
#: each), or the simulated time the sensing strategies take (docs/sensing.md).
COSTS = {"goals": {sp.PLANE: 1.0, sp.EDGE: 1.0, sp.VERTEX: 1.0},
         "time": {sp.PLANE: 1.0, sp.EDGE: 3.5, sp.VERTEX: 9.0}}
#: The cost locating the one place left is ranked by: the sensing time.
COST = COSTS["time"]
#: How the next feature may be chosen (ActiveRecognition's ``choice``): the information-
#: driven choice, and the two baselines it is measured against (docs/benchmarks.md).
CHOICES = ("information", "fixed", "random")
#: Hypotheses at least this probable are weighed for the safety of a goal.
PLAUSIBLE = 1e-3
#: A goal that failed rules out the goals of its kind within this of it (m) and about
#: its direction: the same goal, for any hypothesis.
SAME_PLACE = 0.02
#: A goal the robot could not reach (april_recognition.evidence.REACH_CAUSES) rules out
#: the goals of its kind within this of it (m) and about its direction: the tool would
#: stand about as it would have, at the same joint limit or singularity (a chamfer's
#: spots one after another, on the simulator).
REACH_RADIUS = 0.15
#: Probes are looked for between the best hypothesis and this many of its likeliest
#: rivals (each a few milliseconds of a decision).
PROBE_RIVALS = 3
#: Rates of information per cost within this fraction of the best are a tie, won by the
#: candidate first in the fixed order: the hypotheses' locations are fits to a tolerance,
#: so the choice does not turn on their last digits.
TIE = 1e-3


def first_best(rates) -> int | None:
    """The index of the first of ``rates`` (n,) within TIE of the largest, or None when
    there is none above 0."""
    rates = np.asarray(rates, dtype=float)
    if rates.size == 0 or not rates.max() > 0.0:
        return None
    return int(np.flatnonzero(rates >= rates.max() * (1.0 - TIE))[0])


def _gaussian_coefficients(kind: int, first: list, second: list) -> np.ndarray:
    """``exp(-D_B)`` between each pair ``(first[i], second[i])`` of predicted observations
    ``(x (6,) world, cov (6, 6) Cov(e))`` of one kind, the sensing noise added in the
    bound components, the second's covariance carried into the first's frame: (P,)."""
    b = sp.binding_matrix(kind)
    x1, x2 = np.array([o[0] for o in first]), np.array([o[0] for o in second])
    c1, c2 = np.array([o[1] for o in first]), np.array([o[1] for o in second])
    r1, r2 = sp.angles_to_rotation(x1[:, 3:]), sp.angles_to_rotation(x2[:, 3:])
    d = sp.bound_errors(kind, r1, x1[:, :3], r2, x2[:, :3])                 # (P, k)
    rel_r = np.einsum("pki,pkj->pij", r1, r2)
    rel_p = np.einsum("pki,pk->pi", r1, x2[:, :3] - x1[:, :3])
    skew = np.zeros(rel_p.shape + (3,))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -rel_p[:, 2], rel_p[:, 1], -rel_p[:, 0]
    skew -= np.swapaxes(skew, 1, 2)
    adjoint = np.zeros((len(d), 6, 6))                    # the inverse Jacobian of rel
    adjoint[:, :3, :3] = adjoint[:, 3:, 3:] = rel_r
    adjoint[:, :3, 3:] = skew @ rel_r
    noise_ = noise(kind)
    s1 = b @ c1 @ b.T + noise_
    s2 = b @ adjoint @ c2 @ np.swapaxes(adjoint, 1, 2) @ b.T + noise_
    s = 0.5 * (s1 + s2)
    mahalanobis = np.einsum("pk,pk->p", d, np.linalg.solve(s, d[..., None])[..., 0])
    distance = 0.125 * mahalanobis + 0.5 * (np.linalg.slogdet(s)[1] - 0.5 * (
        np.linalg.slogdet(s1)[1] + np.linalg.slogdet(s2)[1]))
    return np.exp(-distance)


def gaussian_overlaps(kind: int, observations: list) -> np.ndarray:
    """The Bhattacharyya coefficients ``exp(-D_B)`` between predicted observations of one
    kind, each ``(x (6,) world, cov (6, 6) Cov(e))`` with the sensing noise added in the
    bound components: shape (n, n), 1 on the diagonal."""
    n = len(observations)
    out = np.eye(n)
    if n < 2:
        return out
    i, j = np.triu_indices(n, 1)
    out[i, j] = out[j, i] = _gaussian_coefficients(kind, [observations[k] for k in i],
                                                   [observations[k] for k in j])
    return out


def outcome_overlaps(kind: int, observations: list, miss_rate: float,
                     gauss: np.ndarray | None = None, chances=None) -> np.ndarray:
    """The Bhattacharyya coefficients between the hypotheses' outcome distributions for
    one goal: each hypothesis's predicted observation ``(x, cov)``, or None for nothing
    there; a predicted feature is there with ``chances[k]`` (default 1; the beams on
    the face, april_recognition.predictions.found_by_many) and then missed with
    ``miss_rate``. Shape (H, H). ``gauss``: the Gaussian coefficients of the seen ones
    (``gaussian_overlaps``), if known."""
    h = len(observations)
    seen = [k for k, o in enumerate(observations) if o is not None]
    nothing = np.ones(h)
    there = np.ones(h) if chances is None else np.asarray(chances, dtype=float)
    nothing[seen] = miss_likelihood(there[seen], miss_rate)
    between = np.zeros((h, h))
    between[np.ix_(seen, seen)] = (gaussian_overlaps(kind, [observations[k] for k in seen])
                                   if gauss is None else gauss)
    return (np.sqrt(np.outer(nothing, nothing))
            + np.sqrt(np.outer(1.0 - nothing, 1.0 - nothing)) * between)


def _information(overlap: np.ndarray, p: np.ndarray) -> float:
    return float(max(-p @ np.log(np.clip(overlap @ p, 1e-300, None)), 0.0))


def expected_information(kind: int, observations: list, probabilities,
                         miss_rate: float, chances=None) -> float:
    """The mutual information (nats) between the hypotheses, with ``probabilities``, and
    a goal's outcome, each hypothesis predicting ``observations[k]`` (``(x, cov)`` or
    None) there with ``chances[k]`` (default 1; ``outcome_overlaps``): the
    pairwise-Bhattacharyya estimate of the module docstring."""
    p = np.asarray(probabilities, dtype=float)
    return _information(outcome_overlaps(kind, observations, miss_rate, chances=chances),
                        p / p.sum())


def expected_informations(kinds, observations: list, probabilities,
                          miss_rate: float, chances=None) -> np.ndarray:
    """``expected_information`` of many goals at once (``kinds[c]``, ``observations[c]``,
    the chances that each is there ``chances[c]``, default 1, ``outcome_overlaps``): the
    Gaussian coefficients of every goal's pairs in one batch per kind."""
    p = np.asarray(probabilities, dtype=float)
    p = p / p.sum()
    pairs = {}                     # kind -> (goal, i, j) of every pair of seen outcomes
    for c, (kind, seen) in enumerate(zip(kinds, observations, strict=True)):
        idx = [k for k, o in enumerate(seen) if o is not None]
        for a in range(len(idx)):
            for b in range(a + 1, len(idx)):
                pairs.setdefault(kind, []).append((c, a, b, idx))
    gauss = [np.eye(sum(o is not None for o in seen)) for seen in observations]
    for kind, rows in pairs.items():
        coefficients = _gaussian_coefficients(
            kind, [observations[c][idx[a]] for c, a, _, idx in rows],
            [observations[c][idx[b]] for c, _, b, idx in rows])
        for (c, a, b, _), v in zip(rows, coefficients, strict=True):
            gauss[c][a, b] = gauss[c][b, a] = v
    chances = [None] * len(observations) if chances is None else chances
    return np.array([_information(outcome_overlaps(kind, seen, miss_rate, g, c), p)
                     for kind, seen, g, c in zip(kinds, observations, gauss, chances,
                                                 strict=True)])


def location_information(kind: int, cov: np.ndarray) -> float:
    """Nats an observation of a feature with predicted Cov(e) ``cov`` (6, 6) carries on
    the location: ``1/2 ln det(I + S R^-1)`` in the bound components."""
    b = sp.binding_matrix(kind)
    s = b @ cov @ b.T
    r = noise(kind)
    return 0.5 * float(np.linalg.slogdet(np.eye(len(b)) + s @ np.linalg.inv(r))[1])


def predictions(sensable, hypotheses, weighed, found) -> list:
    """For each candidate ``found[c] = (k, Target)``: the goal at hypothesis k's
    prediction ``(x, cov)``, every weighed hypothesis's predicted observation there
    (k's own: the goal's; None for nothing) and the chances that each is there
    (april_recognition.predictions.found_by_many; k's own: 1 where its own prediction
    finds nothing), ``[(goal, [obs per weighed], chances (W,)), ...]``. A feature off the
    goal's gate is predicted as sensed all the same: the sensing refuses it as not the
    one hypothesized but returns it, and the evidence takes it (``evidence.usable``)."""
    goals = [None] * len(found)
    for k in {k for k, _ in found}:
        rows = [c for c, (i, _) in enumerate(found) if i == k]
        xs, covs = sp.move_frames(hypotheses[k].x, hypotheses[k].cov,
                                  np.array([found[c][1].frame for c in rows]))
        for c, x, cov in zip(rows, xs, covs, strict=True):
            goals[c] = (x, cov)
    out = [(goal, [None] * len(weighed), np.zeros(len(weighed))) for goal in goals]
    for kind in {t.kind for _, t in found}:
        rows = [c for c, (_, t) in enumerate(found) if t.kind == kind]
        places = np.array([goals[c][0] for c in rows])
        lengths = [found[c][1].length for c in rows]
        spans = [found[c][1].span for c in rows]
        insets = [found[c][1].inset for c in rows]
        for w, i in enumerate(weighed):
            h = hypotheses[i]
            seen, chance = found_by_many(sensable.models[h.model], h, kind, places, lengths,
                                         sensable.limits, spans, insets, chances=True)
            for c, o, q in zip(rows, seen, chance, strict=True):
                own = found[c][0] == i
                out[c][1][w] = out[c][0] if own else o
                out[c][2][w] = (q if o is not None else 1.0) if own else q
    return out


def candidate(h, target, gain: float, why: str) -> Candidate:
    """Hypothesis ``h``'s ``target`` as the candidate to sense, at the place ``h``
    predicts it (world) with that prediction's covariance; its reason names the feature
    and goes on with ``why``."""
    x, cov = predicted(h.x, h.cov, target.frame)
    return Candidate(h.model, target.feature, target.label, target.kind, x, cov,
                     target.length, gain, wording.target_text(h.model, target) + why,
                     target.width, target.span, target.inset, target.opening)


def same_goal(kind_a: int, a: np.ndarray, kind_b: int, b: np.ndarray,
              radius: float = SAME_PLACE) -> bool:
    """Whether two goals (frames ``a``, ``b`` (6,) in world) are one: the same kind, within
    ``radius`` (m) and MATCH_ANGLE of each other (a plane's normal; an edge's line, either
    way), whichever hypothesis each was for: the second would end as the first did."""
    if kind_a != kind_b or np.linalg.norm(np.asarray(a[:3]) - b[:3]) >= radius:
        return False
    axis = 2 if kind_a == sp.PLANE else 0
    ra, rb = sp.angles_to_rotation(np.asarray(a[3:])), sp.angles_to_rotation(b[3:])
    cosine = float(ra[:, axis] @ rb[:, axis])
    return (cosine if kind_a == sp.PLANE else abs(cosine)) >= np.cos(MATCH_ANGLE)


def sensed_there(features, kind: int, place: np.ndarray) -> bool:
    """Whether a feature of ``kind`` was sensed where ``place`` (a goal frame, world)
    puts one: within SAME_PLACE (m) and MATCH_ANGLE in the components it binds, and, a
    plane, sensed within SAME_PLACE of the spot (elsewhere on a face, a plane goal may
    find that the face is not there)."""
    b = np.array(sp.BOUND_COMPONENTS[kind])
    for f in features:
        if f.kind != kind:
            continue
        if kind == sp.PLANE and np.linalg.norm(np.asarray(f.x[:3]) - place[:3]) >= SAME_PLACE:
            continue
        e = np.abs(sp.bound_error(kind, place, f.x))
        lengths, angles = e[b < 3], e[b >= 3]
        if (lengths.max(initial=0.0) < SAME_PLACE
                and angles.max(initial=0.0) < MATCH_ANGLE):
            return True
    return False


def candidates(sensable, hypotheses, probabilities, evidence, considered: int,
               clear=None) -> list:
    """``(k, Target)`` for the ``considered`` best hypotheses' targets not paired in their
    hypothesis, not ruled out (april_recognition.evidence: a goal that failed there,
    ``same_goal``, for this hypothesis or another; one the robot could not reach, within
    REACH_RADIUS), not sensed there already, and whose beams straddle no plausible
    hypothesis's boundary, at their own span or with the fingers closed (the target then
    carries that opening); with the probes between the best and each rival
    (``_probes``); in a fixed order (hypotheses best first, each model's targets in their
    order, a face already paired after the rest, the probes last). ``clear``, if given,
    ``clear(targets, places, owners) -> (n,) bool`` (``owners`` each goal's hypothesis),
    keeps the goals whose motions are clear of the neighbouring objects
    (april_recognition.clearance, on a scene of several)."""
    pending = []
    probes = _probes(sensable, hypotheses, probabilities, considered, evidence)
    for k, h in enumerate(hypotheses[:considered]):
        paired = set(h.pairings)
        # A paired face's other spots come after the rest: where another hypothesis has
        # no face there (an L block's notch, its mirror's top), one tells them apart; and
        # last, the probes (april_recognition.probes), made for that.
        mine = sorted(sensable.targets[h.model],
                      key=lambda t: (t.feature in paired, t.kind != sp.PLANE))
        mine = [t for t in mine if t.kind == sp.PLANE or t.feature not in paired]
        mine += probes.get(k, [])
        if not mine:
            continue
        places = sp.oplus(np.broadcast_to(h.x, (len(mine), 6)),
                          np.array([t.frame for t in mine]))
        for target, place in zip(mine, places, strict=True):
            if any(same_goal(r.kind, r.x, target.kind, place) for r in evidence.ruled_out):
                continue
            if any(same_goal(r.kind, r.x, target.kind, place, REACH_RADIUS)
                   for r in evidence.unreachable):
                continue
            if sensed_there(evidence.features, target.kind, place):
                continue
            pending.append((k, target, place))
    if clear is not None and pending:
        keep = clear([t for _, t, _ in pending], np.array([place for _, _, place in pending]),
                     [hypotheses[k] for k, _, _ in pending])
        pending = [row for row, k in zip(pending, keep, strict=True) if k]
    if not pending:
        return []
    places = np.array([place for _, _, place in pending])
    targets_ = [t for _, t, _ in pending]
    owners = np.array([k for k, _, _ in pending])
    blocked = _straddling(sensable, hypotheses, probabilities, targets_, places, owners)
    # A goal the pair straddles at its own span may not at the narrowest: the fingers
    # closed, said in the goal (its ``opening``).
    narrow = sensable.limits.narrowest_span
    again = [i for i in np.flatnonzero(blocked) if targets_[i].span > narrow]
    if again:
        closed = [replace(targets_[i], span=narrow, opening=sensable.limits.opening_for(narrow))
                  for i in again]
        still = _straddling(sensable, hypotheses, probabilities, closed, places[again],
                            owners[again])
        for i, t, b in zip(again, closed, still, strict=True):
            if not b:
                targets_[i], blocked[i] = t, False
    return [(k, t) for (k, _, _), t, b in zip(pending, targets_, blocked, strict=True)
            if not b]


def _probes(sensable, hypotheses, probabilities, considered: int, evidence) -> dict:
    """``k -> [Target]``: the probes (april_recognition.probes.probe_targets) between the
    best hypothesis and each plausible rival among the ``considered`` best and the
    PROBE_RIVALS likeliest, both ways,
    safe on every plausible hypothesis, away (SAME_PLACE) from the planes sensed and the
    goals ruled out, one per face and hypothesis."""
    out = {}
    plausible = [h for h, p in zip(hypotheses, probabilities, strict=True) if p >= PLAUSIBLE]
    avoid = np.array([f.x[:3] for f in evidence.features if f.kind == sp.PLANE]
                     + [r.x[:3] for r in evidence.ruled_out]).reshape(-1, 3)
    for j in range(1, min(considered, PROBE_RIVALS + 1, len(hypotheses))):
        if probabilities[j] < PLAUSIBLE:
            continue
        for k, other in ((0, j), (j, 0)):
            for t in probe_targets(sensable, hypotheses[k], hypotheses[other], plausible,
                                   avoid, SAME_PLACE):
                mine = out.setdefault(k, [])
                if all(t.feature != u.feature for u in mine):
                    mine.append(t)
    return out


def _straddling(sensable, hypotheses, probabilities, targets_, places,
                owners) -> np.ndarray:
    """Which goals straddle a boundary of a plausible hypothesis's object
    (april_recognition.straddle.unsafe on straddle_reasons): a step under the
    fingers, on any; the beams on two faces or the fingers' circle partly past the
    object, on the goal's own hypothesis (``owners[i]``, its index); on any other, the
    fingers' circle partly past it unless the beams' circle is all on one face there
    (the approach then stops on it, the fingers beside it over lower ground), or the
    beams on two faces with one past it; the same, but for two faces under the beams (a
    bias of the crossing, not a hazard), where an edge goal moves along its face to its
    crossings (``edge_ends``). Were such another hypothesis true, the goal may still
    find nothing, the beams landing partly off its face (``found_by_many``'s chances)."""
    blocked = np.zeros(len(targets_), dtype=bool)
    ends, end_targets, end_of = edge_ends(targets_, places, sensable.limits)
    for j, (h, p) in enumerate(zip(hypotheses, probabilities, strict=True)):
        if p >= PLAUSIBLE:
            model = sensable.models[h.model]
            blocked |= unsafe(straddle_reasons(model, h, targets_, places, sensable.limits),
                              owners == j)
            if len(ends):               # where an edge goal moves along its face
                bad = unsafe(straddle_reasons(model, h, end_targets, ends, sensable.limits),
                             owners[end_of] == j, two_faces=False)
                blocked[end_of[bad]] = True
    return blocked


def informative(sensable, hypotheses, probabilities, found, miss_rate: float,
                cost: str = "goals") -> Candidate | None:
    """Of the candidates ``found`` (``candidates``), the one whose outcome carries the most
    information on the hypotheses (``expected_information``, over those at least
    PLAUSIBLE) per its cost (COSTS[cost]), or None when none carries NEGLIGIBLE nats, or
    NEGLIGIBLE_SHARE of the hypotheses' entropy where that is less."""
    p = np.asarray(probabilities, dtype=float)
    weighed = [i for i in range(len(hypotheses)) if p[i] >= PLAUSIBLE]
    if len(weighed) < 2 or not found:
        return None
    costs = COSTS[cost]
    predicted_ = predictions(sensable, hypotheses, weighed, found)
    gains = expected_informations([t.kind for _, t in found], [o for _, o, _ in predicted_],
                                  p[weighed], miss_rate, [q for _, _, q in predicted_])
    gains = np.asarray(gains, dtype=float)
    floor = min(NEGLIGIBLE, NEGLIGIBLE_SHARE * entropy(p[weighed]))
    rates = np.where(gains >= floor,
                     gains / np.array([costs[t.kind] for _, t in found]), 0.0)
    i = first_best(rates)
    if i is None:
        return None
    k, target = found[i]
    why = wording.informative_reason(hypotheses, probabilities, k, float(gains[i]),
                                     entropy(p[weighed]))
    return candidate(hypotheses[k], target, float(gains[i]), why)


def entropy(probabilities) -> float:
    """The entropy (nats) of the hypotheses' probabilities (normalized)."""
    p = np.asarray(probabilities, dtype=float)
    p = p[p > 0] / p.sum()
    return float(-p @ np.log(p))


def baseline(hypotheses, probabilities, found, choice: str, rng) -> Candidate | None:
    """The next candidate by the ``fixed`` (the first of ``found``) or the ``random`` choice
    (any, drawn with ``rng``), or None when there is none."""
    if not found:
        return None
    k, target = (found[0] if choice == "fixed"
                 else found[int(rng.integers(len(found)))])
    return candidate(hypotheses[k], target, 0.0,
                     wording.baseline_reason(probabilities[k], choice))


def locating(hypothesis, cov, found, precision_text: str) -> Candidate | None:
    """Of the candidates ``found`` on the best hypothesis (``k == 0``), the one that
    carries the most information on its location per cost, its location's uncertainty
    ``cov`` (6, 6; the one its precision is judged by), or None when none carries a
    worthwhile amount."""
    mine = [target for k, target in found if k == 0]
    gains = np.array([location_information(
        t.kind, predicted(hypothesis.x, cov, t.frame)[1]) for t in mine])
    rates = [g / COST[t.kind] if g / COST[t.kind] > NEGLIGIBLE / COST[sp.PLANE] else 0.0
             for t, g in zip(mine, gains, strict=True)]
    i = first_best(rates)
    if i is None:
        return None
    return candidate(hypothesis, mine[i], float(gains[i]),
                     wording.locating_reason(float(gains[i]), precision_text))
