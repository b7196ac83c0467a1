"""Recognition by constraints between sensed features (pure numpy; no rclpy, no pybullet).

For each model of the library an interpretation tree (Grimson & Lozano-Pérez) pairs the
sensed features, in their order, with the model's features or with the null branch (a
spurious feature: another object, a reflection), depth first. A branch is pruned when a
pairing fails a unary test or a binary test with a pairing already made
(april_recognition.pruning: the kinds, extents, tilts, heights and the footprint; the
constraints between the sensed features against the model's tables, each inside its
chi-square gate, as the statistical tests of Neira & Tardós; all looked up in boolean
tables computed once per query and model), when it leaves more of the later features
without a candidate than null branches are left (forward checking), or, once the
pairings locate the object, when it is not jointly compatible with them (the location
carried down the branch by an SPmodel EKF step per pairing, as in JCBB). The tree pairs
sensed features with the model's classes (coplanar faces, collinear edges: one feature
as far as any constraint or location can tell), and each complete interpretation of
classes stands for those of the features themselves.

At most ``max_nulls`` features may go to the null branch. Symmetric interpretations are
searched once: the first pairing takes one feature of each orbit of the model's
symmetries, and complete interpretations equal under a symmetry are merged. Each
complete interpretation is located, verified and scored (april_recognition.location);
those that pass are the hypotheses, ranked by score, with probabilities over them.
"""

import time
from dataclasses import dataclass, field, replace

import numpy as np

import april_spmodel as sp
from april_description.parameters import Parameter
from april_recognition import answers
from april_recognition import pruning as pr
from april_recognition.location import Locator, log_evidence, spurious
from april_recognition.models import RecognitionModel
from april_sensing.planning import PARAMETERS as SENSING_PARAMETERS
from april_spmodel import chi2

#: The recognition's settings (both recognition nodes' parameters): the library, the
#: Recognizer's gates, the support, and where the sensing's crossings find edges.
PARAMETERS = {
    "models_file": Parameter("", "Object model library; empty: april_description's"),
    "gate": Parameter(0.99, "Confidence of the chi-square gates of the constraints, and "
                            "of the misses' test of an answer",
                      0.5, 0.999999),
    "max_nulls": Parameter(2, "Sensed features that may be spurious (the null branch)",
                           0, 20),
    "footprint_outlier": Parameter(0.01, "Probability that the vision's footprint is "
                                         "grossly wrong, past its covariance: the "
                                         "footprint's null branch (0: always trusted)",
                                   0.0, 0.5),
    "support_height": Parameter(0.20, "World height of the surface objects rest on, m; "
                                      "negative: not known", -1.0, 2.0),
    "crossing_jump": Parameter(SENSING_PARAMETERS["jump_threshold"].default,
                               "The sensing server's jump_threshold, m: a model's edges are "
                               "where its crossings find them (0: where the model has them)",
                               0.0, 0.1),
}
#: An interpretation whose starting guess costs more than this many times the gate of its
#: measurements is not refined (docs/recognition.md, "Location").
GIVE_UP = 100.0
#: A footprint that is a gross error is off by up to this many times its stated
#: deviations (its null branch: the footprint taken with them so many times wider).
OUTLIER_SCALE = 10.0


@dataclass(frozen=True)
class Hypothesis:
    """One answer: a model at a location, and which sensed feature is which of its features.

    Attributes
    ----------
    model : str
    x : numpy.ndarray, shape (6,)
        The model frame in world (m, rad).
    cov : numpy.ndarray, shape (6, 6)
        Cov(e) of the model frame's differential location, in its own frame.
    pairings : tuple
        Per sensed feature, the model feature's name, or None (the null branch).
    score : float
        Log evidence (higher is better; natural log; comparable between hypotheses of one
        query).
    probability : float
        Its share of the evidence over the query's hypotheses (equal model priors).
    mahalanobis2 : float
        Sum of the pairings' squared Mahalanobis distances at the located pose.
    sensed_cov : numpy.ndarray, shape (6, 6), optional
        Cov(e) as the sensed features and the support alone fix the location, the
        footprint left out (``Locator.sensed_covariance``); None: ``cov``.
    footprint_left_out : bool
        Whether the hypothesis takes the vision's footprint for a gross error (its null
        branch): located with the footprint's deviations ``OUTLIER_SCALE`` times wider.
    branches : tuple of Hypothesis
        When the footprint trusted and left out put the model at one place, the one
        answer's branches, each with its own score (april_recognition.answers.merge);
        this one is the better scored of them, its score their evidence summed. Empty
        otherwise.
    """

    model: str
    x: np.ndarray = field(repr=False)
    cov: np.ndarray = field(repr=False)
    pairings: tuple
    score: float
    probability: float = 0.0
    mahalanobis2: float = 0.0
    sensed_cov: np.ndarray | None = field(default=None, repr=False)
    footprint_left_out: bool = False
    branches: tuple = field(default=(), repr=False)

    @property
    def features_cov(self) -> np.ndarray:
        """Cov(e) (6, 6) from the sensed features and the support alone."""
        return self.cov if self.sensed_cov is None else self.sensed_cov


@dataclass(frozen=True)
class Result:
    """A query's hypotheses (best first), the tree nodes expanded, the time it took (s)."""

    hypotheses: tuple
    nodes_expanded: int
    seconds: float

    @property
    def best(self):
        return self.hypotheses[0] if self.hypotheses else None


class Recognizer:
    """Recognizes objects of a model library from sensed features.

    Parameters
    ----------
    models : dict
        ``name -> RecognitionModel`` (april_recognition.models.compile_library).
    gate : float
        Confidence of the chi-square gates (0.99: a true pairing fails one test in 100);
        also the active recognition's test of an answer by its goals' misses
        (april_recognition.active.ActiveRecognition.contradicted).
    max_nulls : int
        Sensed features that may be left unexplained (spurious).
    workspace : float
        Side of the region a spurious feature may be anywhere in (m), for the score.
    max_hypotheses : int
        Hypotheses kept, best first.
    footprint_outlier : float
        Prior probability that the vision's footprint is a gross error (off past its
        covariance: a calibration lost, a part of the object unseen): its null branch.
        With features sensed, each model is also searched with the footprint's deviations
        ``OUTLIER_SCALE`` times wider (the hypotheses marked ``footprint_left_out``, their
        scores with ``log footprint_outlier``, the others' with ``log (1 -
        footprint_outlier)``); a place both searches find is one hypothesis, the better
        scored of the two with their evidence summed, both kept in its ``branches``
        (april_recognition.answers.merge); 0: the footprint is always trusted.
    """

    def __init__(self, models: dict, gate: float = PARAMETERS["gate"].default,
                 max_nulls: int = PARAMETERS["max_nulls"].default,
                 workspace: float = 1.0, max_hypotheses: int = 20,
                 footprint_outlier: float = PARAMETERS["footprint_outlier"].default):
        if not 0.0 < gate < 1.0:
            raise ValueError(f"gate must be in (0, 1), got {gate}")
        if max_nulls < 0:
            raise ValueError(f"max_nulls must be >= 0, got {max_nulls}")
        if not 0.0 <= footprint_outlier < 1.0:
            raise ValueError(f"footprint_outlier must be in [0, 1), got {footprint_outlier}")
        self.models = dict(models)
        self.gate, self.max_nulls, self.workspace = gate, int(max_nulls), workspace
        self.max_hypotheses = max_hypotheses
        self.footprint_outlier = float(footprint_outlier)
        #: The gate of d degrees of freedom (inf for none: nothing to test).
        self.thresholds = np.array([np.inf] + [float(chi2.ppf(gate, d))
                                               for d in range(1, 400)])

    # -- the query --------------------------------------------------------------------------
    def recognize(self, sensed, footprint=None, support=None, models=None) -> Result:
        """Hypotheses for the sensed features (april_recognition.sensed.SensedFeature), with
        the footprint prior and the support when given; over ``models`` (names) or all."""
        start = time.perf_counter()
        sensed = list(sensed)
        names = self.models if models is None else models
        nodes, found = 0, []
        pairs_sensed = pr.sensed_pairs(sensed)
        q1 = pr.query_quantile(self.gate, sensed, pairs_sensed)
        # The footprint's null branch: searched when features may locate the object.
        outlier = self.footprint_outlier if footprint is not None and sensed else 0.0
        trusted = np.log1p(-outlier)
        rough = None if outlier == 0.0 else replace(
            footprint, cov=footprint.cov * OUTLIER_SCALE**2,
            size_std=footprint.size_std * OUTLIER_SCALE)
        for name in names:
            model = self.models[name]
            size_term = pr.footprint_evidence(model, footprint)
            mine = []
            if size_term is not None:       # None: the footprint's size is not this model's
                hyps, expanded = self._model_hypotheses(
                    model, sensed, pairs_sensed, q1, Locator(model, sensed, footprint,
                                                             support))
                mine = [replace(h, score=h.score + size_term + trusted) for h in hyps]
                nodes += expanded
            size_term = pr.footprint_evidence(model, rough)
            if outlier > 0.0 and size_term is not None:
                hyps, expanded = self._model_hypotheses(
                    model, sensed, pairs_sensed, q1, Locator(model, sensed, rough, support))
                for h in hyps:
                    left_out = replace(h, score=h.score + size_term + np.log(outlier),
                                       footprint_left_out=True)
                    answers.merge(mine, left_out, self.thresholds[6])
                nodes += expanded
            found += mine
        found.sort(key=lambda h: -h.score)
        found = found[:self.max_hypotheses]
        if found:
            scores = np.array([h.score for h in found])
            weights = np.exp(scores - scores.max())
            probabilities = weights / weights.sum()
            found = [replace(h, probability=float(p))
                     for h, p in zip(found, probabilities, strict=True)]
        return Result(tuple(found), nodes, time.perf_counter() - start)

    def _model_hypotheses(self, model, sensed, pairs_sensed, q1, locator) -> tuple:
        """One model's verified hypotheses for the sensed features, with the locator's
        footprint and support, and the tree nodes expanded: ``(hypotheses, nodes)``."""
        if not sensed:
            return self._prior_hypotheses(model, locator), 0
        interpretations, expanded = self.search(model, sensed, pairs_sensed, locator, q1)
        verified, mine, located = [], [], {}
        # Most pairings first; one that a verified interpretation explains more of is
        # dominated (a feature called spurious that the model explains) and skipped.
        for pairing, pose in sorted(interpretations,
                                    key=lambda p: -sum(a is not None for a in p[0])):
            if any(answers.within(pairing, other) for other in verified):
                continue
            hyps = self._hypotheses(model, sensed, pairing, locator, pose, located)
            if hyps:
                verified.append(pairing)
            for hyp in hyps:
                answers.keep(mine, hyp, model, locator.support is not None)
        if not verified and len(sensed) <= self.max_nulls:
            # Every feature to the null branch: the object where the prior alone puts it,
            # each feature scored as clutter (a spurious or biased feature must not kill
            # the hypotheses the prior holds).
            clutter = spurious(sensed, self.workspace)
            mine += [replace(h, pairings=(None,) * len(sensed), score=h.score + clutter)
                     for h in self._prior_hypotheses(model, locator)]
        return mine, expanded

    # -- the tree ---------------------------------------------------------------------------
    def search(self, model: RecognitionModel, sensed, pairs_sensed, locator, q1=None) -> tuple:
        """Complete interpretations of ``sensed`` by ``model``, merged under symmetry, each
        with the object's location the search carried to it (or None), and the nodes
        expanded: ``([(pairing, (r, t) or None), ...], nodes)``, a pairing a tuple of model
        feature indices or None, one per sensed feature, in the tree's depth-first order.

        The tests are looked up in ``pruning.tables`` (computed here, once). The tree
        pairs sensed features with the model's classes (``RecognitionModel.classes``: one
        plane, one line), which no constraint and no location tells apart: each class's
        branch is grown, and its location carried, once, and a complete interpretation
        of classes stands for those of its features that pass their own tables
        (``pruning.class_members``), which share its location. Each node carries, for
        every sensed feature below it, the classes it may still be (its unary tests and the binary
        ones with every pairing made above, ANDed in as each pairing is made); a child
        that would leave more of them without a candidate than null branches are left
        has no complete interpretation below it and is not grown (forward checking: the
        same leaves, fewer nodes)."""
        n = len(sensed)
        footprint, support = locator.footprint, locator.support
        q1 = pr.query_quantile(self.gate, sensed, pairs_sensed) if q1 is None else q1
        allowed, compatible = pr.tables(model, sensed, pairs_sensed, q1, footprint, support)
        upright = support is not None
        roots = self._root_states(model, locator)
        # Without a located start, the first pairing takes one feature of each orbit of the
        # symmetries; a located start has broken them already.
        orbits = model.upright_orbits if upright else model.orbits
        orbit_start = None if roots[0] is not None else \
            orbits == np.arange(len(model.features))
        reps, members, (class_allowed, class_compatible) = pr.class_tables(
            model.classes, allowed, compatible)
        alone = members is None                      # every class one feature
        class_orbit_start = orbit_start if orbit_start is None or alone else \
            np.array([orbit_start[members[a]].any() for a in reps])
        found = []                                 # (root, pairing, pose)
        nodes = 0
        assignment = []

        def grow(k: int, nulls: int, any_paired: bool, state, root_index: int, masks):
            # masks (n - k, classes): the candidates of sensed features k, k + 1, ...
            nonlocal nodes
            nodes += 1
            if k == n:
                if any_paired:
                    pose = None if state is None else state[:2]
                    found.extend((root_index, p, pose) for p in (
                        [tuple(assignment)] if alone else pr.class_members(
                            assignment, members, allowed, compatible, orbit_start)))
                return
            candidates = masks[0]
            if not any_paired and class_orbit_start is not None:
                candidates = candidates & class_orbit_start
            chosen = np.flatnonzero(candidates)
            below = masks[None, 1:] & class_compatible[k, chosen, k + 1:]  # (c, n - k - 1, C)
            open_ = (~below.any(axis=2)).sum(axis=1) <= self.max_nulls - nulls
            chosen, below = chosen[open_], below[open_]
            rows = {int(reps[c]): row for c, row in zip(chosen, below, strict=True)}
            children = self._joint(locator, k, reps[chosen], state) if state is not None \
                else [(int(reps[c]), None) for c in chosen]
            for a, child in children:                  # a: the class's first feature
                assignment.append(a)
                if child is None and state is None:
                    child = self._located(locator, assignment)
                    if child is False:              # located, and not jointly compatible
                        assignment.pop()
                        continue
                grow(k + 1, nulls, True, child, root_index, rows[a])
                assignment.pop()
            if nulls < self.max_nulls and \
                    (~masks[1:].any(axis=1)).sum() <= self.max_nulls - nulls - 1:
                assignment.append(None)
                grow(k + 1, nulls + 1, any_paired, state, root_index, masks[1:])
                assignment.pop()

        for root_index, root in enumerate(roots):
            grow(0, 0, False, root, root_index, class_allowed)
        # In the order of a tree of the features themselves (each level's features by
        # index, the null branch last), of which the first of interpretations equal under
        # a symmetry stands for them all; one pairing from two located starts (the
        # footprint's yaw and its half turn, on a model without that symmetry) is two
        # places of the object.
        last = len(model.features)
        found.sort(key=lambda f: (f[0], tuple(last if a is None else a for a in f[1])))
        leaves, seen = [], set()
        for root_index, pairing, pose in found:
            key = (root_index, model.canonical(pairing, upright))
            if key not in seen:
                seen.add(key)
                leaves.append((pairing, pose))
        return leaves, nodes

    # -- joint compatibility (Neira & Tardós) ----------------------------------------------
    def _root_states(self, model, locator) -> list:
        """The located starts of the search: where the footprint and the support put the
        model (its yaw and the half turn, merged when a symmetry makes them one), as
        ``(r, t, P, D2, dof)``; ``[None]`` without both."""
        if locator.footprint is None or locator.support is None:
            return [None]
        prob = locator.problem([])
        states, poses = [], []
        for r0, t0 in locator.guesses([]):
            r, t, _cost, info = locator.refine(prob, r0, t0)
            x = np.concatenate([t, sp.rotation_to_angles(r)])
            if any(answers.same_under(model, x, other, True) for other in poses):
                continue
            poses.append(x)
            states.append((r, t, np.linalg.inv(info), 0.0, 0))
        return states

    def _joint(self, locator, k: int, candidates, state) -> list:
        """The candidates for sensed feature k jointly compatible with the pairings made so
        far: the predicted residual of each, from the running location (r, t, P), with
        ``S = R_k + J P J^T``, its squared Mahalanobis distance added to the running one,
        inside the gate of their degrees of freedom. Each with the location updated by it
        (an SPmodel EKF step): ``[(candidate, (r, t, P, D2, dof)), ...]``."""
        if len(candidates) == 0:
            return []
        r, t, p, d2_sum, dof_sum = state
        kind = locator.sensed[k].kind
        idx = np.full(len(candidates), k)
        cand = np.asarray(candidates, dtype=int)
        res, jac = locator.pairing_linearized(kind, idx, cand, r, t)      # (n, d), (n, d, 6)
        noise = locator.noise[k][0]
        s = noise[None] + jac @ p @ np.swapaxes(jac, 1, 2)
        sol = np.linalg.solve(s, res[..., None])[..., 0]
        d2 = np.einsum("pa,pa->p", res, sol)
        dof = dof_sum + res.shape[1]
        passing = d2_sum + d2 <= self.thresholds[min(dof, len(self.thresholds) - 1)]
        out = []
        for m in np.flatnonzero(passing):
            gain = p @ jac[m].T @ np.linalg.inv(s[m])                    # (6, d)
            step = -gain @ res[m]
            p_new = (np.eye(6) - gain @ jac[m]) @ p
            out.append((int(cand[m]), (r @ sp.rotation_vector_to_matrix(step[3:]),
                                       t + r @ step[:3], 0.5 * (p_new + p_new.T),
                                       d2_sum + float(d2[m]), dof)))
        return out

    def _located(self, locator, assignment):
        """Without a located start: once the pairings made fix the object's location
        (to 5 cm and 0.1 rad, one location only), the state that carries it; False when
        they are not jointly compatible there; None while they do not fix it."""
        pairs = [(i, a) for i, a in enumerate(assignment) if a is not None]
        if len(pairs) < 3:
            return None
        located = locator.locate(pairs)
        if len(located) != 1:
            return None if located else False
        x, cov, residuals, cost, _prob = located[0]
        std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        if std[:3].max() > 0.05 or std[3:].max() > 0.1:
            return None
        dof = len(residuals) - 6
        if dof > 0 and cost > self.thresholds[min(dof, len(self.thresholds) - 1)]:
            return False
        return (sp.angles_to_rotation(x[3:]), x[:3].copy(), cov, cost, max(dof, 0))

    # -- one interpretation -----------------------------------------------------------------
    def _hypotheses(self, model, sensed, pairing, locator, pose=None, located=None) -> list:
        """The verified hypotheses of one interpretation: one per location it allows (from
        the location the search carried, ``pose`` (r, t), when it did); recognize merges
        those that are one answer.

        ``located``, a dict, keeps the locations found from a start by the
        interpretation's classes (``RecognitionModel.classes``): one that differs from an
        interpretation located already only by coplanar faces or collinear edges, from
        the same start, is the same problem (the search's start fixes the location to 5
        cm and 0.1 rad), and is only verified at its location. Without a start the
        guesses, and what they leave of the location to the broad prior, are the
        features' own: each such interpretation is located."""
        pairs = [(i, a) for i, a in enumerate(pairing) if a is not None]
        key = None if pose is None else (
            tuple(None if a is None else int(model.classes[a]) for a in pairing),
            pose[0].tobytes(), pose[1].tobytes())
        located = {} if located is None or key is None else located
        if key not in located:
            dof = sum(len(sp.BOUND_COMPONENTS[sensed[i].kind]) for i, _ in pairs)
            # A right interpretation's starting guess (directions aligned, positions
            # fitted) is near its optimum: one far past every gate is not refined.
            located[key] = locator.locate(
                pairs, give_up=GIVE_UP * chi2.ppf(self.gate, dof + 6), start=pose)
        out = []
        for location in located[key]:
            hyp = self._verified(model, sensed, pairing, pairs, locator, location)
            if hyp is not None:
                out.append(hyp)
        return out

    def _verified(self, model, sensed, pairing, pairs, locator, located):
        """A Hypothesis if every pairing, the footprint, the support and the support points
        pass at the located pose, else None."""
        x, cov, residuals, cost, prob = located
        # Joint compatibility of the whole interpretation at its location: the pairings',
        # the footprint's and the support's squared Mahalanobis distances, summed, inside
        # the gate of their degrees of freedom less the six the location took.
        dof = len(residuals) - 6
        if dof > 0 and cost > self.thresholds[min(dof, len(self.thresholds) - 1)]:
            return None
        k, total = 0, 0.0
        for i, _a in prob["pairs"]:
            size = len(sp.BOUND_COMPONENTS[sensed[i].kind])
            r = residuals[k:k + size]
            total += float(r @ locator.noise[i][1] @ r)
            k += size
        if not self._support_points_fit(model, sensed, pairs, x, cov):
            return None
        nulls = [i for i, a in enumerate(pairing) if a is None]
        score = (log_evidence(cost, prob["logdets"], cov)
                 + spurious([sensed[i] for i in nulls], self.workspace))
        names = tuple(None if a is None else model.features[a].name for a in pairing)
        return Hypothesis(model.name, x, cov, names, float(score), 0.0, total,
                          locator.sensed_covariance(x, cov))

    def _prior_hypotheses(self, model, locator) -> list:
        """With no feature sensed, where the prior alone puts the model: one hypothesis per
        starting guess (the footprint's yaw and its half turn), merged when a symmetry
        that keeps the model on its base makes them one."""
        if locator.footprint is None:
            return []
        out = []
        prob = locator.problem([])
        for r0, t0 in locator.guesses([]):
            r, t, cost, info = locator.refine(prob, r0, t0)
            x = np.concatenate([t, sp.rotation_to_angles(r)])
            if any(answers.same_under(model, x, h.x, locator.support is not None) for h in out):
                continue
            cov = np.linalg.inv(info)
            score = log_evidence(cost, prob["logdets"], cov)
            cov = 0.5 * (cov + cov.T)
            out.append(Hypothesis(model.name, x, cov, (), float(score),
                                  sensed_cov=locator.sensed_covariance(x, cov)))
        return out

    def _support_points_fit(self, model, sensed, pairs, x, cov) -> bool:
        """Every plane's support points, in the located model frame, on their face within
        their uncertainty (each of the N points at 1 - (1 - gate) / N)."""
        planes = [(i, a) for i, a in pairs if sensed[i].kind == sp.PLANE
                  and len(sensed[i].support_points)]
        count = sum(len(sensed[i].support_points) for i, _ in planes)
        if not count:
            return True
        t = sp.location_to_matrix(x)
        location_std = float(np.sqrt(np.max(np.linalg.eigvalsh(cov[:3, :3]))))
        k = float(np.sqrt(chi2.ppf(1.0 - (1.0 - self.gate) / count, 1)))
        for i, a in planes:
            f = sensed[i]
            face = model.features[a].face
            local = (f.support_points - t[:3, 3]) @ t[:3, :3]
            std = float(np.sqrt(np.max(np.linalg.eigvalsh(f.cov[:3, :3])))) + location_std
            if np.any(face.outside_distance(local) > k * std):
                return False
        return True
