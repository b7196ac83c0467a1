"""Recognition by constraints between sensed features (pure numpy; no rclpy, no pybullet).

For each model of the library an interpretation tree (Grimson & Lozano-Pérez) pairs the
sensed features, in their order, with the model's features or with the null branch (a
spurious feature: another object, a reflection), depth first. A branch is pruned when a
pairing fails a constraint:

- unary: the kinds match; a sensed edge's length is at most the model edge's (the sensed
  length is a lower bound); a sensed plane's support points fit in the model face (their
  largest distance at most the face's);
- binary, between the new pairing and each one already made (april_recognition.models
  lists them): the sensed value and its variance propagated from both features'
  covariances (april_spmodel's constraints), against the model's exact value, passing
  when ``(v_sensed - v_model)^2 / variance`` is inside the chi-square gate of one degree
  of freedom (``gate``, 99 % by default), as the statistical tests of Neira & Tardós.

At most ``max_nulls`` features may go to the null branch. Symmetric interpretations are
searched once: the first pairing takes one feature of each orbit of the model's
symmetries, and complete interpretations equal under a symmetry are merged. Each
complete interpretation is located and verified (april_recognition.location); those
that pass are the hypotheses, ranked by score, with probabilities over them.
"""

import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.stats import chi2

import april_spmodel as sp
from april_description.models import footprint_area_std
from april_recognition.location import PRIOR_STD, Locator, clutter_density
from april_recognition.models import RecognitionModel

#: Unary tests counted per sensed feature for the Bonferroni correction (kind and extent,
#: tilt, height and the footprint's yaw or distance: at most four apply).
UNARY_TESTS = 4
#: An interpretation whose starting guess costs more than this many times the gate of its
#: measurements is not refined (docs/recognition.md, "Location").
GIVE_UP = 100.0
#: The parallelism tolerance (rad) of a sensed distance between features taken as parallel.
SENSED_PARALLEL = np.radians(30.0)
#: Model values this close (rad or m) to 0 or pi are those values: a 2-dof test there.
EXACT = 1e-6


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
    """

    model: str
    x: np.ndarray = field(repr=False)
    cov: np.ndarray = field(repr=False)
    pairings: tuple
    score: float
    probability: float = 0.0
    mahalanobis2: float = 0.0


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
        Confidence of the chi-square gates (0.99: a true pairing fails one test in 100).
    max_nulls : int
        Sensed features that may be left unexplained (spurious).
    workspace : float
        Side of the region a spurious feature may be anywhere in (m), for the score.
    max_hypotheses : int
        Hypotheses kept, best first.
    """

    def __init__(self, models: dict, gate: float = 0.99, max_nulls: int = 2,
                 workspace: float = 1.0, max_hypotheses: int = 20):
        if not 0.0 < gate < 1.0:
            raise ValueError(f"gate must be in (0, 1), got {gate}")
        if max_nulls < 0:
            raise ValueError(f"max_nulls must be >= 0, got {max_nulls}")
        self.models = dict(models)
        self.gate, self.max_nulls, self.workspace = gate, int(max_nulls), workspace
        self.max_hypotheses = max_hypotheses
        self.gates = {k: float(chi2.ppf(gate, k)) for k in range(1, 7)}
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
        pairs_sensed = _sensed_pairs(sensed)
        q1 = self.test_quantile(sensed, pairs_sensed)
        for name in names:
            model = self.models[name]
            size_term = self.size_evidence(model, footprint)
            if size_term is None:           # the footprint's size is not this model's
                continue
            locator = Locator(model, sensed, footprint, support)
            if not sensed:
                found += [replace(h, score=h.score + size_term)
                          for h in self._prior_hypotheses(model, locator)]
                continue
            interpretations, expanded = self.search(model, sensed, pairs_sensed, locator, q1)
            nodes += expanded
            verified, mine = [], []
            # Most pairings first; one that a verified interpretation explains more of
            # is dominated (a feature called spurious that the model explains) and skipped.
            for pairing, pose in sorted(interpretations,
                                        key=lambda p: -sum(a is not None for a in p[0])):
                if any(_within(pairing, other) for other in verified):
                    continue
                hyps = self._hypotheses(model, sensed, pairing, locator, pose)
                if hyps:
                    verified.append(pairing)
                for hyp in hyps:
                    _keep(mine, replace(hyp, score=hyp.score + size_term), model,
                          locator.support is not None)
            if not verified and len(sensed) <= self.max_nulls:
                # Every feature to the null branch: the object where the prior alone puts
                # it, each feature scored as clutter (a spurious or biased feature must
                # not kill the hypotheses the prior holds).
                clutter = sum(np.log(clutter_density(f.kind, self.workspace))
                              for f in sensed)
                mine += [replace(h, pairings=(None,) * len(sensed),
                                 score=h.score + size_term + clutter)
                         for h in self._prior_hypotheses(model, locator)]
            found += mine
        found.sort(key=lambda h: -h.score)
        found = found[:self.max_hypotheses]
        if found:
            scores = np.array([h.score for h in found])
            weights = np.exp(scores - scores.max())
            probabilities = weights / weights.sum()
            found = [Hypothesis(h.model, h.x, h.cov, h.pairings, h.score, float(p),
                                h.mahalanobis2) for h, p in zip(found, probabilities,
                                                                strict=True)]
        return Result(tuple(found), nodes, time.perf_counter() - start)

    def size_evidence(self, model: RecognitionModel, footprint) -> float | None:
        """The log likelihood of the footprint's measured size (length, width and, when
        measured, area) for the model's base (``Model.footprint_size``,
        ``footprint_area``), or None when it fails its chi-square gate (``gate``, a degree
        of freedom each); 0 without a measured size."""
        if footprint is None or footprint.size is None:
            return 0.0
        m = model.model
        values = list(np.asarray(footprint.size) - m.footprint_size)
        stds = [footprint.size_std] * 2
        if footprint.area > 0.0:
            values.append(footprint.area - m.footprint_area)
            stds.append(footprint_area_std(m.footprint_size, footprint.size_std))
        d = np.array(values) / np.array(stds)
        d2 = float(d @ d)
        if d2 > self.gates[len(d)]:
            return None
        return -0.5 * d2 - float(np.sum(np.log(np.sqrt(2 * np.pi) * np.array(stds))))

    def test_quantile(self, sensed, pairs_sensed) -> float:
        """The chi-square quantile (1 dof) each unary and pairwise test of a query is made
        at: ``1 - (1 - gate) / M`` for its M tests (Bonferroni), so that a true
        interpretation passes every one with probability at least ``gate``."""
        tests = sum(len(v) for v in pairs_sensed.values()) + UNARY_TESTS * len(sensed)
        return float(chi2.ppf(1.0 - (1.0 - self.gate) / max(tests, 1), 1))

    # -- the tree ---------------------------------------------------------------------------
    def search(self, model: RecognitionModel, sensed, pairs_sensed, locator, q1=None) -> tuple:
        """Complete interpretations of ``sensed`` by ``model``, merged under symmetry, each
        with the object's location the search carried to it (or None), and the nodes
        expanded: ``([(pairing, (r, t) or None), ...], nodes)``, a pairing a tuple of model
        feature indices or None, one per sensed feature."""
        n = len(sensed)
        footprint, support = locator.footprint, locator.support
        q1 = self.test_quantile(sensed, pairs_sensed) if q1 is None else q1
        unary = [self._unary(model, f, q1) & self._prior_unary(model, f, footprint, support, q1)
                 for f in sensed]
        compat = {}
        for (i, k), values in pairs_sensed.items():
            compat[i, k] = self._binary(model, sensed[i], sensed[k], values)
        upright = support is not None
        roots = self._root_states(model, locator)
        # Without a located start, the first pairing takes one feature of each orbit of the
        # symmetries; a located start has broken them already.
        orbit_start = None if roots[0] is not None else {
            int(j) for j in (model.upright_orbits if upright else model.orbits)}
        leaves, seen = [], set()
        nodes = 0
        assignment = []

        def grow(k: int, nulls: int, any_paired: bool, state, root_index: int):
            nonlocal nodes
            nodes += 1
            if k == n:
                if any_paired:
                    # One pairing from two located starts (the footprint's yaw and its half
                    # turn, on a model without that symmetry) is two places of the object.
                    key = (root_index, model.canonical(tuple(assignment), upright))
                    if key not in seen:
                        seen.add(key)
                        leaves.append((tuple(assignment), None if state is None
                                       else state[:2]))
                return
            candidates = unary[k]
            for i, a in enumerate(assignment):
                if a is not None:
                    candidates = candidates & (compat[i, k][a] <= q1)
            chosen = np.flatnonzero(candidates)
            if not any_paired and orbit_start is not None:
                chosen = [a for a in chosen if int(a) in orbit_start]
            children = self._joint(locator, k, chosen, state) if state is not None else \
                [(int(a), None) for a in chosen]
            for a, child in children:
                assignment.append(a)
                if child is None and state is None:
                    child = self._located(locator, assignment)
                    if child is False:              # located, and not jointly compatible
                        assignment.pop()
                        continue
                grow(k + 1, nulls, True, child, root_index)
                assignment.pop()
            if nulls < self.max_nulls:
                assignment.append(None)
                grow(k + 1, nulls + 1, any_paired, state, root_index)
                assignment.pop()

        for root_index, root in enumerate(roots):
            grow(0, 0, False, root, root_index)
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
            if any(_same_under(model, x, other, True) for other in poses):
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
        res = locator.pairing_residuals(kind, idx, cand, r, t)            # (n, d)
        jac = locator.pairing_jacobian(kind, idx, cand, r, t)             # (n, d, 6)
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

    def _unary(self, model: RecognitionModel, f, q1: float) -> np.ndarray:
        """Which model features ``f`` may be (bool, one per model feature)."""
        ok = np.zeros(len(model.features), dtype=bool)
        idx = model.by_kind[f.kind]
        if f.kind == sp.EDGE and f.length > 0:
            std = _length_std(f)
            ok[idx] = f.length - model.lengths <= np.sqrt(q1) * std
        elif f.kind == sp.PLANE and len(f.support_points) > 1:
            pts = f.support_points
            extent = float(np.max(np.linalg.norm(pts[:, None] - pts[None], axis=2)))
            std = np.sqrt(2.0 * max(f.cov[2, 2], 1e-12))
            ok[idx] = extent - model.diameters <= np.sqrt(q1) * std
        else:
            ok[idx] = True
        return ok

    def _prior_unary(self, model: RecognitionModel, f, footprint, support,
                     q1: float) -> np.ndarray:
        """Which model features ``f`` may be, given that the object rests on its base on the
        support (tilts and heights) and stands where the footprint says (the yaw, modulo
        pi, of horizontal normals and edges, and distances from the footprint's centre)."""
        ok = np.ones(len(model.features), dtype=bool)
        if support is None:
            return ok
        idx = model.by_kind[f.kind]
        g = q1
        tilt2, height2 = support.tilt_std**2, support.height_std**2
        r = sp.angles_to_rotation(f.x[3:])
        o = f.x[:3]
        m_origin = model.origin[f.kind]
        test = np.ones(len(idx), dtype=bool)
        if f.kind in (sp.PLANE, sp.EDGE):
            axis = r[:, 2] if f.kind == sp.PLANE else r[:, 0]
            m_axis = model.axis[f.kind]
            lines = f.kind == sp.EDGE
            tilt = np.arccos(np.clip(abs(axis[2]) if lines else axis[2], -1, 1))
            m_tilt = np.arccos(np.clip(np.abs(m_axis[:, 2]) if lines else m_axis[:, 2], -1, 1))
            ang_var = 0.5 * (f.cov[3, 3] + f.cov[4, 4]) if f.kind == sp.PLANE else \
                0.5 * (f.cov[4, 4] + f.cov[5, 5])
            # Square to the support (a tilt of 0), the tilt is the norm of a 2-D error:
            # its test has two degrees of freedom, at the same confidence.
            g_tilt = np.where(m_tilt < EXACT, float(chi2.isf(chi2.sf(g, 1), 2)), g)
            test &= (tilt - m_tilt) ** 2 <= g_tilt * (ang_var + tilt2)
            level = np.abs(m_axis[:, 2]) > 1 - 1e-9 if f.kind == sp.PLANE else \
                np.abs(m_axis[:, 2]) < 1e-9          # a horizontal face or edge
            pos_var = f.cov[2, 2] if f.kind == sp.PLANE else 0.5 * (f.cov[1, 1] + f.cov[2, 2])
            dz = (o[2] - support.height - m_origin[:, 2]) ** 2
            test &= ~level | (dz <= g * (pos_var + height2))
            if footprint is not None:
                test &= self._footprint_test(model, f, axis, m_axis, footprint, ang_var,
                                             pos_var, q1)
        else:
            var = float((r @ f.cov[:3, :3] @ r.T)[2, 2])
            test &= (o[2] - support.height - m_origin[:, 2]) ** 2 <= g * (var + height2)
            if footprint is not None:
                c, fm = np.array([footprint.x, footprint.y]), model.model.footprint_origin
                d_s = np.linalg.norm(o[:2] - c)
                d_m = np.linalg.norm(m_origin[:, :2] - fm, axis=1)
                var_xy = float(np.max(np.linalg.eigvalsh((r @ f.cov[:3, :3] @ r.T)[:2, :2])))
                test &= (d_s - d_m) ** 2 <= g * (var_xy + np.max(footprint.cov[:2, :2]))
        ok[idx] = test
        return ok

    def _footprint_test(self, model, f, axis, m_axis, footprint, ang_var, pos_var, q1):
        """For horizontal normals and edges: their yaw against the footprint's (modulo pi);
        for vertical faces, horizontal edges and vertical edges: their distance from the
        footprint's centre."""
        g = q1
        c, fm = np.array([footprint.x, footprint.y]), model.model.footprint_origin
        yaw_var, xy_var = footprint.cov[2, 2], float(np.max(footprint.cov[:2, :2]))
        m_origin = model.origin[f.kind]
        flat = np.abs(m_axis[:, 2]) < 1e-9               # horizontal normal or edge
        test = np.ones(len(m_axis), dtype=bool)
        if np.hypot(axis[0], axis[1]) > 0.5:
            yaw = np.arctan2(axis[1], axis[0]) - footprint.yaw
            m_yaw = np.arctan2(m_axis[:, 1], m_axis[:, 0])
            d_yaw = (yaw - m_yaw + np.pi / 2) % np.pi - np.pi / 2
            test &= ~flat | (d_yaw**2 <= g * (ang_var + yaw_var))
            u = axis[:2] / np.hypot(axis[0], axis[1])
            m_u = m_axis[:, :2] / np.maximum(np.hypot(m_axis[:, 0], m_axis[:, 1]), 1e-12)[:, None]
            if f.kind == sp.PLANE:                       # signed distance of the centre
                d_s = u @ (c - f.x[:2])
                d_m = np.einsum("pa,pa->p", m_u, fm - m_origin[:, :2])
            else:                                        # distance of the centre from a line
                d_s = abs(u[0] * (c - f.x[:2])[1] - u[1] * (c - f.x[:2])[0])
                w = fm - m_origin[:, :2]
                d_m = np.abs(m_u[:, 0] * w[:, 1] - m_u[:, 1] * w[:, 0])
            # A yaw error turns the footprint's offset too: its part across the normal.
            lever2 = float(np.sum((c - f.x[:2]) ** 2)) * (ang_var + yaw_var)
            test &= ~flat | ((d_s - d_m) ** 2 <= g * (pos_var + xy_var + lever2))
        elif f.kind == sp.EDGE:                          # a vertical edge
            vertical = np.abs(m_axis[:, 2]) > 1 - 1e-9
            d_s = np.linalg.norm(f.x[:2] - c)
            d_m = np.linalg.norm(m_origin[:, :2] - fm, axis=1)
            test &= ~vertical | ((d_s - d_m) ** 2 <= g * (pos_var + xy_var))
        return test

    def _binary(self, model: RecognitionModel, a, b, values: dict) -> np.ndarray:
        """The largest squared Mahalanobis distance over the constraints between sensed a
        and b, for model features p (for a) and q (for b): an (n, n) array, inf where the
        kinds do not match or a constraint that applies could not be computed."""
        n = len(model.features)
        out = np.full((n, n), np.inf)
        key, swap = _kind_key(a.kind, b.kind)
        worst = 0.0
        for name, (model_values, applies) in model.pairs[key].items():
            measured = values.get(name)
            if measured is None:           # not computable: only model pairs it skips pass
                worst = np.maximum(worst, np.where(applies, np.inf, 0.0))
            else:
                v, var, at = measured
                d2 = (v - model_values) ** 2 / var
                for value, d2_there in at.items():   # 2-dof tests, as 1-dof equivalents
                    d2 = np.where(np.abs(model_values - value) < EXACT, d2_there, d2)
                worst = np.maximum(worst, np.where(applies, d2, 0.0))
        rows, cols = model.by_kind[key[0]], model.by_kind[key[1]]
        ra, cb = (cols, rows) if swap else (rows, cols)
        out[np.ix_(ra, cb)] = worst.T if swap else worst
        return out

    # -- one interpretation -----------------------------------------------------------------
    def _hypotheses(self, model, sensed, pairing, locator, pose=None) -> list:
        """The verified hypotheses of one interpretation: one per location it allows (from
        the location the search carried, ``pose`` (r, t), when it did); recognize merges
        those that are one answer."""
        pairs = [(i, a) for i, a in enumerate(pairing) if a is not None]
        dof = sum(len(sp.BOUND_COMPONENTS[sensed[i].kind]) for i, _ in pairs)
        # A right interpretation's starting guess (directions aligned, positions fitted)
        # is near its optimum: one far past every gate is not refined.
        out = []
        for located in locator.locate(pairs, give_up=GIVE_UP * chi2.ppf(self.gate, dof + 6),
                                      start=pose):
            hyp = self._verified(model, sensed, pairing, pairs, locator, located)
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
        score = (-0.5 * cost - 0.5 * sum(prob["logdets"])
                 + sum(np.log(clutter_density(sensed[i].kind, self.workspace)) for i in nulls)
                 + 0.5 * float(np.linalg.slogdet(2 * np.pi * cov)[1])
                 - 0.5 * float(np.sum(np.log(2 * np.pi * PRIOR_STD**2))))
        names = tuple(None if a is None else model.features[a].name for a in pairing)
        return Hypothesis(model.name, x, cov, names, float(score), 0.0, total)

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
            if any(_same_under(model, x, h.x, locator.support is not None) for h in out):
                continue
            cov = np.linalg.inv(info)
            score = (-0.5 * cost - 0.5 * sum(prob["logdets"])
                     + 0.5 * float(np.linalg.slogdet(2 * np.pi * cov)[1])
                     - 0.5 * float(np.sum(np.log(2 * np.pi * PRIOR_STD**2))))
            out.append(Hypothesis(model.name, x, 0.5 * (cov + cov.T), (), float(score)))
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
            if any(face.outside_distance(p) > k * std for p in local):
                return False
        return True


def _same_under(model, x1, x2, upright: bool, tolerance: float = 1e-6) -> bool:
    """Whether two locations of a model are one physical pose: equal up to one of its
    symmetries (those that keep it on its base, with ``upright``)."""
    t1, t2 = sp.location_to_matrix(x1), sp.location_to_matrix(x2)
    for s, up in zip(model.model.symmetries, model.upright, strict=True):
        if (up or not upright) and np.allclose(t1 @ s, t2, atol=tolerance):
            return True
    return False


def _keep(hypotheses: list, hyp: Hypothesis, model, upright: bool) -> None:
    """Adds ``hyp`` to one model's ``hypotheses`` unless one of them puts the model where
    it does (another pairing of the same answer: two collinear edges, say, that a sensed
    edge may be either of); of the two, the better scored stays."""
    for k, other in enumerate(hypotheses):
        if _same_under(model, hyp.x, other.x, upright):
            if hyp.score > other.score:
                hypotheses[k] = hyp
            return
    hypotheses.append(hyp)


def _within(pairing: tuple, other: tuple) -> bool:
    """Whether ``other`` makes every pairing ``pairing`` makes, and more."""
    return pairing != other and all(a is None or a == b for a, b in zip(pairing, other,
                                                                        strict=True))


def _kind_key(ka: int, kb: int) -> tuple:
    """The model's pair-table key for kinds (ka, kb), and whether it is (kb, ka)."""
    order = {sp.PLANE: 0, sp.EDGE: 1, sp.VERTEX: 2}
    if ka == kb:
        return (ka, kb), False
    # Tables are edge-plane, vertex-plane, vertex-edge: the later kind first.
    if order[ka] > order[kb]:
        return (ka, kb), False
    return (kb, ka), True


def _length_std(f) -> float:
    """Standard deviation (m) of a sensed edge's length, from its position's across the
    edge: its two points are as uncertain along it."""
    return float(np.sqrt(2.0 * max(0.5 * (f.cov[1, 1] + f.cov[2, 2]), 1e-12)))


def _sensed_pairs(sensed) -> dict:
    """``(i, k) -> {constraint: (value, variance)}`` for every pair i < k of sensed
    features, in the order of april_recognition.models' tables (the later kind first)."""
    out = {}
    for k in range(len(sensed)):
        for i in range(k):
            a, b = sensed[i], sensed[k]
            key, swap = _kind_key(a.kind, b.kind)
            first, second = (b, a) if swap else (a, b)
            out[i, k] = _values(key, first, second)
    return out


def _one_dof(d2: float) -> float:
    """The 1-dof squared distance as likely as ``d2`` is with 2 dof (its equivalent against
    the 1-dof gates)."""
    return float(chi2.isf(chi2.sf(d2, 2), 1))


def _values(key: tuple, a, b) -> dict:
    """``constraint -> (value, variance, {model value: 1-dof equivalent d2})``: the sensed
    value, and the model values at which the test has two degrees of freedom (an angle of
    0 or pi, a vertex on a line: the sensed value is the norm of a 2-D error there) with
    the 2-dof test's squared distance as its 1-dof equivalent."""
    values = {}

    def put(name, fn, *args, at=None):
        try:
            c = fn(*args)
            there = {v: _one_dof(test(*args[:4])) for v, test in (at or {}).items()}
        except ValueError:
            return
        values[name] = (c.value, c.variance, there)

    def antiparallel(*args):
        return sp.misalignment_between_planes(*args, antiparallel=True)

    kinds = key
    if kinds == (sp.PLANE, sp.PLANE):
        put("angle", sp.angle_between_planes, a.x, a.cov, b.x, b.cov,
            at={0.0: sp.misalignment_between_planes, np.pi: antiparallel})
        put("distance", sp.distance_between_parallel_planes, a.x, a.cov, b.x, b.cov,
            SENSED_PARALLEL)
    elif kinds == (sp.EDGE, sp.EDGE):
        put("angle", sp.angle_between_edges, a.x, a.cov, b.x, b.cov,
            at={0.0: sp.misalignment_between_edges})
        put("distance", sp.distance_between_parallel_edges, a.x, a.cov, b.x, b.cov,
            SENSED_PARALLEL)
    elif kinds == (sp.EDGE, sp.PLANE):
        put("angle", sp.angle_between_edge_and_plane, a.x, a.cov, b.x, b.cov,
            at={0.0: sp.misalignment_between_edge_and_normal})
        put("signed distance", sp.distance_from_plane, b.x, b.cov, a.x, a.cov)
    elif kinds == (sp.VERTEX, sp.PLANE):
        put("signed distance", sp.distance_from_plane, b.x, b.cov, a.x, a.cov)
    elif kinds == (sp.VERTEX, sp.EDGE):
        put("distance", sp.distance_from_line, b.x, b.cov, a.x, a.cov,
            at={0.0: sp.offset_from_line})
    else:
        put("distance", sp.distance_between_points, a.x, a.cov, b.x, b.cov)
    return values
