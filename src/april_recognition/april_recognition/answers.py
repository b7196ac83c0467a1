"""Hypotheses that are one answer (pure numpy): the recognizer's bookkeeping of the
hypotheses it finds, and the belief's (april_recognition.evidence.grouped).

Each hypothesis has ``x`` (6,), the model frame in the world (m, rad), and ``cov`` (6, 6),
Cov(e) of its differential location in its own frame (april_recognition.recognizer.
Hypothesis).
"""

from dataclasses import replace

import numpy as np

import april_spmodel as sp


def same_place(a, b, gate: float) -> bool:
    """Whether two hypotheses of one model put it at one place: the differential location
    between them inside ``gate`` (a squared Mahalanobis distance, 6 dof) of their
    covariances summed."""
    e = sp.oplus(sp.ominus(a.x), b.x)
    return float(e @ np.linalg.solve(a.cov + b.cov, e)) <= gate


def same_under(model, x1, x2, upright: bool, tolerance: float = 1e-6) -> bool:
    """Whether two locations of a model are one physical pose: equal up to one of its
    symmetries (those that keep it on its base, with ``upright``)."""
    t1, t2 = sp.location_to_matrix(x1), sp.location_to_matrix(x2)
    for s, up in zip(model.model.symmetries, model.upright, strict=True):
        if (up or not upright) and np.allclose(t1 @ s, t2, atol=tolerance):
            return True
    return False


def keep(hypotheses: list, hyp, model, upright: bool) -> None:
    """Adds ``hyp`` to one model's ``hypotheses`` unless one of them puts the model where
    it does (another pairing of the same answer: two collinear edges, say, that a sensed
    edge may be either of); of the two, the better scored stays."""
    for k, other in enumerate(hypotheses):
        if same_under(model, hyp.x, other.x, upright):
            if hyp.score > other.score:
                hypotheses[k] = hyp
            return
    hypotheses.append(hyp)


def merge(hypotheses: list, hyp, gate: float) -> None:
    """Adds ``hyp``, of the footprint's null branch, to one model's ``hypotheses`` unless
    one of them puts the model at its place (their difference inside ``gate``, the
    6-dof chi-square, of their covariances summed): then the two are one answer, the
    better scored standing for both with their evidence summed (the branches of one
    mixture: log(exp(a) + exp(b))), the branches kept in its ``branches``, each with its
    own score (they predict the features not yet sensed differently: ``unmerged``)."""
    for k, other in enumerate(hypotheses):
        if same_place(other, hyp, gate):
            parts = (*(other.branches or (other,)), hyp)
            better = max(parts, key=lambda h: h.score)
            hypotheses[k] = replace(better, branches=parts, score=float(
                np.logaddexp.reduce([h.score for h in parts])))
            return
    hypotheses.append(hyp)


def unmerged(hypotheses) -> tuple:
    """The hypotheses with each one that ``merge`` made split into its branches, in its
    place: each branch with its share of the merged one's ``probability`` (its own
    evidence over theirs) and no ``branches``; and per branch, the index of the
    hypothesis it came from, ``(branches, parents)``. A goal's outcome weighs each branch
    by what it predicts (april_recognition.evidence.outcome_likelihoods): a footprint off
    predicts a feature where the trusted branch does, but with the wider uncertainty of
    its null branch, which the misses of goals aimed from the trusted one then favour;
    april_recognition.evidence.belief folds them back by their parents."""
    out, parents = [], []
    for k, h in enumerate(hypotheses):
        if not h.branches:
            out.append(h)
            parents.append(k)
            continue
        scores = np.array([b.score for b in h.branches])
        shares = np.exp(scores - np.logaddexp.reduce(scores))
        out += [replace(b, probability=float(h.probability * share), branches=())
                for b, share in zip(h.branches, shares, strict=True)]
        parents += [k] * len(h.branches)
    return out, parents


def within(pairing: tuple, other: tuple) -> bool:
    """Whether ``other`` makes every pairing ``pairing`` makes, and more."""
    return pairing != other and all(a is None or a == b for a, b in zip(pairing, other,
                                                                        strict=True))
