"""The interpretation tree's pruning tests: which model features a sensed feature may be
(pure numpy; no rclpy).

Unary tests, per sensed feature and model feature (``unary``, ``prior_unary``):

- the kinds match; a sensed edge's length is at most the model edge's (the sensed length
  is a lower bound); a sensed plane's support points fit in the model face (their
  largest distance at most the face's);
- with the support the object rests on: tilts and heights; with the footprint: the yaw,
  modulo pi, of horizontal normals and edges, and distances from the footprint's centre
  (``footprint_test``).

Binary tests, between every two sensed features and every pair of model features of
their kinds (``binary``, one numpy expression per pair of kinds for all of a query's
pairs): the sensed value of each constraint between them (april_spmodel's
constraints, ``pair_values``), with its variance propagated from both covariances,
against the model's exact value (april_recognition.models' tables), passing when
``(v_sensed - v_model)^2 / variance`` is inside the chi-square gate of one degree of
freedom, as the statistical tests of Neira & Tardós. Every test of a query is made at
the quantile ``query_quantile`` (Bonferroni over its tests). ``tables`` gives the
interpretation tree both as boolean arrays, once per query and model. The footprint's
measured size weighs as evidence (``size_evidence``: its log likelihood part of the
score), and rules a model out only far past it.
"""

from functools import lru_cache

import numpy as np

import april_spmodel as sp
from april_description.footprints import footprint_area_std
from april_recognition.models import RecognitionModel
from april_spmodel import chi2

#: Unary tests counted per sensed feature for the Bonferroni correction (kind and extent,
#: tilt, height and the footprint's yaw or distance: at most four apply).
UNARY_TESTS = 4
#: The parallelism tolerance (rad) of a sensed distance between features taken as parallel.
SENSED_PARALLEL = np.radians(30.0)
#: Model values this close (rad or m) to 0 or pi are those values: a 2-dof test there.
EXACT = 1e-6


@lru_cache(maxsize=256)
def chi2_gate(confidence: float, dof: int) -> float:
    """The chi-square quantile of ``dof`` degrees of freedom at ``confidence``."""
    return float(chi2.ppf(confidence, dof))


#: The footprint's measured size rules a model out only past this chi-square quantile
#: (a degree of freedom per measurement): nearer, it weighs as evidence (its likelihood
#: in the score), since a 99 % gate would lose the true model once in a hundred
#: footprints (a 3.5-sigma length, look-alike seed 22 of the study) for nothing, where
#: every model shares the base.
SIZE_QUANTILE = 1.0 - 1e-6


def size_evidence(model: RecognitionModel, footprint) -> float | None:
    """The log likelihood of the footprint's measured size (length, width and, when
    measured, area) for the model's base (``Model.footprint_size``,
    ``footprint_area``), or None past SIZE_QUANTILE; 0 without a measured size."""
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
    if d2 > chi2_gate(SIZE_QUANTILE, len(d)):
        return None
    return -0.5 * d2 - float(np.sum(np.log(np.sqrt(2 * np.pi) * np.array(stds))))


def footprint_evidence(model: RecognitionModel, footprint) -> float | None:
    """The log likelihood of the footprint for the model: its size's (``size_evidence``;
    None past SIZE_QUANTILE), and the prior share of each of its poses. The vision's yaw
    is the footprint's axis, a half turn either way, so a model's prior is split
    between the two poses, each ``log 1/2``, unless a half turn maps the model onto
    itself (``RecognitionModel.half_turn``): then both are one pose, its whole prior.
    Without this, a box would start at half a chamfered box's belief (one pose against
    two), where the models are equally likely; 0 without a footprint."""
    size = size_evidence(model, footprint)
    if size is None or footprint is None or model.half_turn:
        return size
    return size - float(np.log(2.0))


def query_quantile(gate: float, sensed, pairs_sensed) -> float:
    """The chi-square quantile (1 dof) each unary and pairwise test of a query is made
    at: ``1 - (1 - gate) / M`` for its M tests (Bonferroni), so that a true
    interpretation passes every one with probability at least ``gate``."""
    tests = sum(len(v) for v in pairs_sensed.values()) + UNARY_TESTS * len(sensed)
    return float(chi2.ppf(1.0 - (1.0 - gate) / max(tests, 1), 1))


def unary(model: RecognitionModel, f, q1: float) -> np.ndarray:
    """Which model features ``f`` may be (bool, one per model feature)."""
    ok = np.zeros(len(model.features), dtype=bool)
    idx = model.by_kind[f.kind]
    if f.kind == sp.EDGE and f.length > 0:
        std = length_std(f)
        ok[idx] = f.length - model.lengths <= np.sqrt(q1) * std
    elif f.kind == sp.PLANE and len(f.support_points) > 1:
        pts = f.support_points
        extent = float(np.max(np.linalg.norm(pts[:, None] - pts[None], axis=2)))
        std = np.sqrt(2.0 * max(f.cov[2, 2], 1e-12))
        ok[idx] = extent - model.diameters <= np.sqrt(q1) * std
    else:
        ok[idx] = True
    return ok

def prior_unary(model: RecognitionModel, f, footprint, support, q1: float) -> np.ndarray:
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
            test &= footprint_test(model, f, axis, m_axis, footprint, ang_var,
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

def footprint_test(model, f, axis, m_axis, footprint, ang_var, pos_var, q1):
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

def binary(model: RecognitionModel, sensed, pairs_sensed: dict) -> np.ndarray:
    """The largest squared Mahalanobis distance over the constraints between every two
    sensed features, for every two model features, computed with numpy once per query
    and model (one expression per pair of kinds, over all the query's pairs of them).

    Parameters
    ----------
    model : RecognitionModel
        Its pair tables (``RecognitionModel.pairs``) give the model's exact values.
    sensed : sequence of april_recognition.sensed.SensedFeature
        The n sensed features.
    pairs_sensed : dict
        ``sensed_pairs(sensed)``: the sensed values of the constraints, with variances.

    Returns
    -------
    numpy.ndarray, shape (n, m, n, m)
        ``d2[i, a, k, b]`` (1-dof equivalent, dimensionless), for sensed i paired with
        model feature a and sensed k with model feature b, m the model's features:
        symmetric (``d2[i, a, k, b] == d2[k, b, i, a]``); inf where a kind does not
        match, where a constraint that applies could not be computed, and for i == k.
    """
    n, m = len(sensed), len(model.features)
    out = np.full((n, m, n, m), np.inf)
    groups: dict = {}
    for (i, k), values in pairs_sensed.items():
        key, swap = kind_key(sensed[i].kind, sensed[k].kind)
        first, second = (k, i) if swap else (i, k)       # of kinds key[0] and key[1]
        groups.setdefault(key, []).append((first, second, values))
    for key, items in groups.items():
        worst = _worst(model, key, [values for *_, values in items])     # (P, rows, cols)
        first = np.array([f for f, _, _ in items])[:, None, None]
        second = np.array([s for _, s, _ in items])[:, None, None]
        rows, cols = model.by_kind[key[0]], model.by_kind[key[1]]
        out[first, rows[None, :, None], second, cols[None, None, :]] = worst
        out[second, cols[None, :, None], first, rows[None, None, :]] = worst.transpose(0, 2, 1)
    return out


def _worst(model: RecognitionModel, key: tuple, measured: list) -> np.ndarray:
    """The largest squared distance over the constraints of the pair table ``key``, for P
    pairs of sensed features (``measured``, each ``pair_values``' dict): shape (P, rows,
    cols), over the model's features of the kinds ``key``; inf where a constraint that
    applies could not be computed (a pair of model features it skips passes it)."""
    worst = np.zeros((len(measured), len(model.by_kind[key[0]]), len(model.by_kind[key[1]])))
    for name, (model_values, applies) in model.pairs[key].items():
        present = np.array([name in values for values in measured])
        v = np.array([values[name][0] if name in values else 0.0 for values in measured])
        var = np.array([values[name][1] if name in values else 1.0 for values in measured])
        d2 = (v[:, None, None] - model_values) ** 2 / var[:, None, None]
        at = next((values[name][2] for values in measured if name in values), {})
        for value in at:                        # 2-dof tests, as 1-dof equivalents
            there = np.array([values[name][2][value] if name in values else 0.0
                              for values in measured])
            # A misalignment whose linearization fails (an edge at a right angle to the
            # normal, within rounding) is a test not computed.
            there = np.where(np.isnan(there), np.inf, there)
            d2 = np.where(np.abs(model_values - value) < EXACT, there[:, None, None], d2)
        d2 = np.where(present[:, None, None], d2, np.inf)
        worst = np.maximum(worst, np.where(applies, d2, 0.0))
    return worst


def tables(model: RecognitionModel, sensed, pairs_sensed: dict, q1: float, footprint=None,
           support=None) -> tuple:
    """The interpretation tree's tables for one model and one query: which model feature
    each sensed feature may be, and which two pairings may go together.

    Parameters
    ----------
    model : RecognitionModel
    sensed : sequence of april_recognition.sensed.SensedFeature
        The n sensed features (world frame).
    pairs_sensed : dict
        ``sensed_pairs(sensed)``.
    q1 : float
        The query's quantile (``query_quantile``).
    footprint, support : optional
        april_recognition.sensed.Footprint and Support, for ``prior_unary``.

    Returns
    -------
    allowed : numpy.ndarray of bool, shape (n, m)
        ``allowed[k, a]``: sensed feature k passes its unary tests as model feature a
        (``unary`` and ``prior_unary``).
    compatible : numpy.ndarray of bool, shape (n, m, n, m)
        ``compatible[i, a, k, b]``: the pairings (i, a) and (k, b) pass every binary test
        between sensed i and k (``binary`` within ``q1``); False for i == k.
    """
    n, m = len(sensed), len(model.features)
    allowed = np.array([unary(model, f, q1) & prior_unary(model, f, footprint, support, q1)
                        for f in sensed], dtype=bool).reshape(n, m)
    return allowed, binary(model, sensed, pairs_sensed) <= q1


def kind_key(ka: int, kb: int) -> tuple:
    """The model's pair-table key for kinds (ka, kb), and whether it is (kb, ka)."""
    order = {sp.PLANE: 0, sp.EDGE: 1, sp.VERTEX: 2}
    if ka == kb:
        return (ka, kb), False
    # Tables are edge-plane, vertex-plane, vertex-edge: the later kind first.
    if order[ka] > order[kb]:
        return (ka, kb), False
    return (kb, ka), True


def length_std(f) -> float:
    """Standard deviation (m) of a sensed edge's length, from its position's across the
    edge: its two points are as uncertain along it."""
    return float(np.sqrt(2.0 * max(0.5 * (f.cov[1, 1] + f.cov[2, 2]), 1e-12)))


def sensed_pairs(sensed) -> dict:
    """``(i, k) -> {constraint: (value, variance)}`` for every pair i < k of sensed
    features, in the order of april_recognition.models' tables (the later kind first)."""
    out = {}
    for k in range(len(sensed)):
        for i in range(k):
            a, b = sensed[i], sensed[k]
            key, swap = kind_key(a.kind, b.kind)
            first, second = (b, a) if swap else (a, b)
            out[i, k] = pair_values(key, first, second)
    return out


def one_dof(d2: float) -> float:
    """The 1-dof squared distance as likely as ``d2`` is with 2 dof (its equivalent against
    the 1-dof gates)."""
    return float(chi2.isf(chi2.sf(d2, 2), 1))


def pair_values(key: tuple, a, b) -> dict:
    """``constraint -> (value, variance, {model value: 1-dof equivalent d2})``: the sensed
    value, and the model values at which the test has two degrees of freedom (an angle of
    0 or pi, a vertex on a line: the sensed value is the norm of a 2-D error there) with
    the 2-dof test's squared distance as its 1-dof equivalent."""
    values = {}

    def put(name, fn, *args, at=None):
        try:
            c = fn(*args)
            there = {v: one_dof(test(*args[:4])) for v, test in (at or {}).items()}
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


def class_tables(classes, allowed, compatible) -> tuple:
    """The tree's tables over a model's classes: a class passes where one of its features
    does.

    Parameters
    ----------
    classes : numpy.ndarray of int, shape (m,)
        ``RecognitionModel.classes``.
    allowed, compatible : numpy.ndarray of bool, shapes (n, m) and (n, m, n, m)
        ``tables``.

    Returns
    -------
    reps : numpy.ndarray of int, shape (C,)
        Each class's first feature, ascending.
    members : dict or None
        ``first feature -> numpy.ndarray``: each class's features, ascending; None when
        every class has one feature.
    tables : tuple
        ``(allowed, compatible)`` over the classes, shapes (n, C) and (n, C, n, C); the
        features' own when every class has one feature.
    """
    reps = np.flatnonzero(classes == np.arange(len(classes)))
    if len(reps) == len(classes):
        return reps, None, (allowed, compatible)
    position = np.searchsorted(reps, classes)
    members = {int(a): np.flatnonzero(position == c) for c, a in enumerate(reps)}
    order = np.argsort(position, kind="stable")
    starts = np.searchsorted(position[order], np.arange(len(reps)))
    by_class = np.logical_or.reduceat(allowed[:, order], starts, axis=1)
    pairs = np.logical_or.reduceat(compatible[:, order][:, :, :, order], starts, axis=1)
    return reps, members, (by_class, np.logical_or.reduceat(pairs, starts, axis=3))


def class_members(assignment, members, allowed, compatible, orbit_start) -> list:
    """The interpretations of the features that a complete interpretation of classes
    (``assignment``: per sensed feature a class's first feature, or None) stands for:
    each sensed feature one of its class's features (``members``, as ``class_tables``
    gives them) that passes its own unary tests and the binary ones with the others
    (``tables``' ``allowed``, ``compatible``), the first pairing one of
    ``orbit_start`` (bool (m,)) when given; in index order."""
    out, chosen = [], []

    def pick(k: int, first: bool):
        if k == len(assignment):
            out.append(tuple(chosen))
            return
        if assignment[k] is None:
            chosen.append(None)
            pick(k + 1, first)
            chosen.pop()
            return
        for a in members[assignment[k]]:
            if not allowed[k, a] or (first and orbit_start is not None
                                     and not orbit_start[a]):
                continue
            if all(b is None or compatible[i, b, k, a] for i, b in enumerate(chosen)):
                chosen.append(int(a))
                pick(k + 1, False)
                chosen.pop()

    pick(0, True)
    return out
