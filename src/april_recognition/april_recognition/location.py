"""Where an interpretation puts the object: its location, verification and score (numpy).

Given pairings of sensed features with model features, the object's location ``x_WM`` (the
model frame in the world) is the SPmodel estimate that makes each paired sensed feature
agree with where the located model puts its feature, in the components the sensed
feature binds (Tardós's pairing constraint; the iterated, batch form of the SPmodel EKF):

    r_i = B_i e_i,   x_WM (+) x_MF_i = x_WS_i (+) e_i,   Cov(r_i) = B_i Cov(e_Si) B_i^T

(``april_spmodel.bound_error``: e_i is the model feature's frame seen from the sensed one,
its free components matched), with the fixed vision's footprint (x, y, yaw modulo pi of
the footprint) and the support the object rests on (its height, roll and pitch) as more
measurements when given. Gauss-Newton on the object's differential location
``e_M`` (model frame; ``x_WM <- x_WM (+) e_M``) minimises the sum of ``r^T Cov(r)^-1 r``
from every starting guess the pairings allow (april_recognition.guesses); a broad prior
(``PRIOR_STD``) keeps the directions no measurement fixes at the guess. ``Cov(e_M)`` is
the inverse of the information matrix at the optimum.

Verification: every pairing (and the footprint, and the support) within its chi-square
gate at the located pose, and every sensed support point of a plane inside its model
face, within its uncertainty. The score is the log of the evidence for the hypothesis:
the likelihood of the measurements at the located pose, with a spurious feature's
density for each feature left unexplained (``clutter_density``), and the Laplace term
``1/2 log det(2 pi Cov(e_M)) - 1/2 log det(2 pi Cov_prior)`` for the location fitted.
"""

import numpy as np

import april_spmodel as sp
from april_recognition import guesses as gs

#: Standard deviations of the broad prior on the object's location (m, rad).
PRIOR_STD = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0])
ITERATIONS = 10
#: A Gauss-Newton step smaller than this (m and rad together) has converged.
STEP_TOLERANCE = 1e-7


def clutter_density(kind: int, workspace: float) -> float:
    """The density of a spurious feature's bound components, uniform over a workspace of
    side ``workspace`` (m) and every direction: a plane's offset and normal (1/(m sr)), an
    edge's line position and direction (1/(m^2 sr)), a vertex's position (1/m^3)."""
    if kind == sp.PLANE:
        return 1.0 / (workspace * 4.0 * np.pi)
    if kind == sp.EDGE:
        return 1.0 / (workspace**2 * 2.0 * np.pi)
    return 1.0 / workspace**3


def spurious(features, workspace: float) -> float:
    """The log density of ``features`` left unexplained (the null branch), each a spurious
    feature anywhere in the workspace (``clutter_density``)."""
    return float(sum(np.log(clutter_density(f.kind, workspace)) for f in features))


def log_evidence(cost: float, logdets, cov: np.ndarray) -> float:
    """The log evidence of a located interpretation (Laplace): the measurements' log
    likelihood at the located pose, ``-1/2 cost - 1/2 sum log det(2 pi Cov(r_i))``
    (``logdets``, those of the measurements' covariances), and ``1/2 log det(2 pi
    Cov(e_M)) - 1/2 log det(2 pi Cov_prior)`` for the location fitted (``cov`` (6, 6),
    ``PRIOR_STD``). Add ``spurious`` for the features left unexplained."""
    return float(-0.5 * cost - 0.5 * sum(logdets)
                 + 0.5 * np.linalg.slogdet(2 * np.pi * cov)[1]
                 - 0.5 * np.sum(np.log(2 * np.pi * PRIOR_STD**2)))


def footprint_centroid(model) -> np.ndarray:
    """Where a model's footprint has its centroid: the model frame's point (3,) (m) on
    its base (z 0) below the centroid of the outline the vision sees
    (april_description.models.Model.footprint_origin)."""
    origin = model.model.footprint_origin
    return np.array([origin[0], origin[1], 0.0])


def footprint_residuals(origin, footprint, r, t) -> np.ndarray:
    """Where the object at (r (3, 3), t (3,) m: the model frame in the world) puts its
    footprint's centroid ``origin`` (3,) (model frame, m) and yaw, less the vision's
    ``footprint``: x, y (m, world) and yaw (rad, modulo pi), shape (3,)."""
    c = r @ np.asarray(origin, dtype=float) + t
    return np.array([c[0] - footprint.x, c[1] - footprint.y,
                     float(_wrap_half_turn(gs.yaw_of(r) - footprint.yaw))])


def _mv(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``a_p v_p`` for stacks of matrices (n, 3, 3) and vectors (n, 3): shape (n, 3)."""
    return (a @ v[:, :, None])[:, :, 0]


def _vm(v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """``v_p^T a_p`` for stacks of vectors (n, 3) and matrices (n, 3, k): shape (n, k)."""
    return (v[:, None, :] @ a)[:, 0]


def _exp(w: np.ndarray) -> np.ndarray:
    return sp.rotation_vector_to_matrix(w)


def _wrap_half_turn(a):
    return (np.asarray(a) + np.pi / 2) % np.pi - np.pi / 2


class Locator:
    """Locates, verifies and scores interpretations for one model and one set of sensed
    features (the arrays are built once per query).

    Parameters
    ----------
    model : april_recognition.models.RecognitionModel
    sensed : sequence of april_recognition.sensed.SensedFeature
    footprint : april_recognition.sensed.Footprint, optional
    support : april_recognition.sensed.Support, optional
    """

    def __init__(self, model, sensed, footprint=None, support=None):
        self.model, self.sensed = model, list(sensed)
        self.footprint, self.support = footprint, support
        self.kinds = np.array([f.kind for f in self.sensed], dtype=int)
        self.rs = np.array([sp.angles_to_rotation(f.x[3:]) for f in self.sensed]).reshape(
            -1, 3, 3)
        self.os = np.array([f.x[:3] for f in self.sensed]).reshape(-1, 3)
        self.noise = []
        for f in self.sensed:
            b = sp.binding_matrix(f.kind)
            s = b @ f.cov @ b.T
            self.noise.append((s, np.linalg.inv(s), float(np.linalg.slogdet(2 * np.pi * s)[1])))
        frames = [sp.angles_to_rotation(mf.x[3:]) for mf in model.features]
        self.m_axis = np.array([r[:, 2] if mf.kind == sp.PLANE else r[:, 0]
                                for r, mf in zip(frames, model.features, strict=True)])
        self.m_origin = np.array([mf.x[:3] for mf in model.features])
        # Their cross-product matrices, (m, 3, 3), for the Jacobians' rotation parts.
        self.m_axis_skew, self.m_origin_skew = sp.skew(self.m_axis), sp.skew(self.m_origin)
        self.m_footprint = footprint_centroid(model)

    def problem(self, pairs) -> dict:
        """The pairings sorted by kind, as index arrays, with their information matrix."""
        pairs = sorted(pairs, key=lambda p: (-self.sensed[p[0]].kind, p[0]))
        prob = {"pairs": pairs}
        for kind in (sp.PLANE, sp.EDGE, sp.VERTEX):
            chosen = [(i, j) for i, j in pairs if self.sensed[i].kind == kind]
            prob[kind] = (np.array([i for i, _ in chosen], dtype=int),
                          np.array([j for _, j in chosen], dtype=int))
        prob["weights"], prob["logdets"] = self.weights(pairs)
        return prob

    # -- residuals --------------------------------------------------------------------------
    def pairing_residuals(self, kind: int, i, j, r, t) -> np.ndarray:
        """The bound residuals of pairings of sensed features ``i`` (indices, all of
        ``kind``) with model features ``j``, the object at (r, t): shape (n, dof)."""
        rs = self.rs[i]
        if kind == sp.PLANE:
            n = np.einsum("pab,pa->pb", rs, self.m_axis[j] @ r.T)
            w = np.einsum("pab,pa->pb", rs, self.m_origin[j] @ r.T + t - self.os[i])
            return np.stack([np.einsum("pa,pa->p", w, n) / n[:, 2],
                             np.arctan2(-n[:, 1], np.hypot(n[:, 0], n[:, 2])),
                             np.arctan2(n[:, 0], n[:, 2])], axis=1)
        if kind == sp.EDGE:
            u = np.einsum("pab,pa->pb", rs, self.m_axis[j] @ r.T)
            u = np.where(u[:, :1] >= 0, u, -u)
            line = np.einsum("pab,pa->pb", rs, self.m_origin[j] @ r.T + t - self.os[i])
            perp = line - np.einsum("pa,pa->p", line, u)[:, None] * u
            return np.stack([perp[:, 1], perp[:, 2],
                             np.arctan2(-u[:, 2], np.hypot(u[:, 0], u[:, 1])),
                             np.arctan2(u[:, 1], u[:, 0])], axis=1)
        return np.einsum("pab,pa->pb", rs, self.m_origin[j] @ r.T + t - self.os[i])

    def residuals(self, prob, r, t) -> np.ndarray:
        """The bound residuals of every pairing (planes, edges, vertices, in the order of
        ``prob["pairs"]``), then the footprint's and the support's."""
        out = []
        for kind in (sp.PLANE, sp.EDGE, sp.VERTEX):
            i, j = prob[kind]
            if len(i):
                out.append(self.pairing_residuals(kind, i, j, r, t).ravel())
        return np.concatenate(out + [self._prior_residuals(r, t)])

    def _prior_residuals(self, r, t) -> np.ndarray:
        """The footprint's residuals (x, y m, yaw rad modulo pi) and the support's (height
        m, roll and pitch rad), those given, the object at (r, t): shape (0,), (3,) or (6,)."""
        out = []
        if self.footprint is not None:
            out += list(footprint_residuals(self.m_footprint, self.footprint, r, t))
        if self.support is not None:
            out += [t[2] - self.support.height, np.arctan2(r[2, 1], r[2, 2]),
                    np.arcsin(np.clip(-r[2, 0], -1.0, 1.0))]
        return np.array(out, dtype=float)

    def weights(self, pairs) -> tuple:
        """The block-diagonal information matrix of the residuals and the log det terms,
        for ``pairs`` sorted as ``problem`` sorts them."""
        blocks, logdets = [], []
        for i, _ in pairs:
            _s, w, logdet = self.noise[i]
            blocks.append(w)
            logdets.append(logdet)
        if self.footprint is not None:
            blocks.append(np.linalg.inv(self.footprint.cov))
            logdets.append(float(np.linalg.slogdet(2 * np.pi * self.footprint.cov)[1]))
        if self.support is not None:
            s = np.diag([self.support.height_std**2] + [self.support.tilt_std**2] * 2)
            blocks.append(np.linalg.inv(s))
            logdets.append(float(np.linalg.slogdet(2 * np.pi * s)[1]))
        size = sum(len(b) for b in blocks)
        w = np.zeros((size, size))
        k = 0
        for b in blocks:
            w[k:k + len(b), k:k + len(b)] = b
            k += len(b)
        return w, logdets

    def numeric_jacobian(self, prob, r, t, h: float = 1e-7) -> np.ndarray:
        """Central differences of ``residuals`` by the object's differential location (for
        testing ``jacobian``)."""
        cols = []
        wrapped = None
        if self.footprint is not None:                   # its yaw residual wraps modulo pi
            wrapped = -(3 if self.support is None else 6) + 2
        for k in range(6):
            e = np.zeros(6)
            e[k] = h
            plus = self.residuals(prob, r @ _exp(e[3:]), t + r @ e[:3])
            e[k] = -h
            minus = self.residuals(prob, r @ _exp(e[3:]), t + r @ e[:3])
            d = plus - minus
            if wrapped is not None:
                d[wrapped] = _wrap_half_turn(d[wrapped])
            cols.append(d / (2 * h))
        return np.stack(cols, axis=1)

    def pairing_jacobian(self, kind: int, i, j, r, t) -> np.ndarray:
        """d pairing_residuals / d e_M, analytic: ``x_WM (+) e_M`` moves the object by
        ``R dp`` and turns it to ``R exp([dtheta])``; shape (n, dof, 6)."""
        return self.pairing_linearized(kind, i, j, r, t)[1]

    def pairing_linearized(self, kind: int, i, j, r, t) -> tuple:
        """``pairing_residuals`` (n, dof) and ``pairing_jacobian`` (n, dof, 6) together,
        from the terms they share: the pairings of sensed features ``i`` (indices, all of
        ``kind``) with model features ``j``, the object at (r, t) (model frame in world:
        rotation (3, 3), translation (3,) m)."""
        rt = np.swapaxes(self.rs[i], 1, 2)                       # Rs^T, (n, 3, 3)
        m = rt @ r                                               # Rs^T R
        p = _mv(rt, self.m_origin[j] @ r.T + t - self.os[i])     # the model point, sensed
        turn_origin = -(m @ self.m_origin_skew[j])               # d p / d dtheta
        jac = np.zeros((len(i), len(sp.BOUND_COMPONENTS[kind]), 6))
        if kind == sp.PLANE:
            n = _mv(m, self.m_axis[j])                           # the model normal, sensed
            turn = -(m @ self.m_axis_skew[j])                    # d n / d dtheta
            nz = n[:, 2]
            wn = np.sum(p * n, axis=1)
            h = np.hypot(n[:, 0], n[:, 2])
            res = np.stack([wn / nz, np.arctan2(-n[:, 1], h), np.arctan2(n[:, 0], n[:, 2])], 1)
            jac[:, 0, :3] = _vm(n, m) / nz[:, None]
            jac[:, 0, 3:] = ((_vm(n, turn_origin) + _vm(p, turn)) / nz[:, None]
                             - (wn / nz**2)[:, None] * turn[:, 2])
            nn = np.sum(n * n, axis=1)
            g_psi = np.stack([n[:, 1] * n[:, 0] / h, -h, n[:, 1] * n[:, 2] / h], 1) / nn[:, None]
            g_theta = np.stack([n[:, 2], np.zeros(len(i)), -n[:, 0]], 1) / (h**2)[:, None]
            jac[:, 1, 3:] = _vm(g_psi, turn)
            jac[:, 2, 3:] = _vm(g_theta, turn)
            return res, jac
        if kind == sp.EDGE:
            u = _mv(m, self.m_axis[j])                           # the model line, sensed
            s = np.where(u[:, 0] >= 0, 1.0, -1.0)                # the way it is taken
            u = u * s[:, None]
            turn = -s[:, None, None] * (m @ self.m_axis_skew[j])  # d u / d dtheta
            lu = np.sum(p * u, axis=1)
            perp = p - lu[:, None] * u
            g = np.hypot(u[:, 0], u[:, 1])
            res = np.stack([perp[:, 1], perp[:, 2], np.arctan2(-u[:, 2], g),
                            np.arctan2(u[:, 1], u[:, 0])], axis=1)
            # perp = (I - u u^T) p: its derivative (I - u u^T) dp - (u p^T + (p . u) I) du.
            d_move = m - u[:, :, None] * _vm(u, m)[:, None, :]
            d_turn = (turn_origin - u[:, :, None] * _vm(u, turn_origin)[:, None, :]
                      - u[:, :, None] * _vm(p, turn)[:, None, :] - lu[:, None, None] * turn)
            jac[:, :2, :3], jac[:, :2, 3:] = d_move[:, 1:], d_turn[:, 1:]
            uu = np.sum(u * u, axis=1)
            g_theta = np.stack([u[:, 2] * u[:, 0] / g, u[:, 2] * u[:, 1] / g, -g], 1) / uu[:, None]
            g_phi = np.stack([-u[:, 1], u[:, 0], np.zeros(len(i))], 1) / (g**2)[:, None]
            jac[:, 2, 3:] = _vm(g_theta, turn)
            jac[:, 3, 3:] = _vm(g_phi, turn)
            return res, jac
        jac[:, :, :3], jac[:, :, 3:] = m, turn_origin
        return p, jac

    def jacobian(self, prob, r, t) -> np.ndarray:
        """d residuals / d e_M, shape (len(residuals), 6)."""
        return self.linearized(prob, r, t)[1]

    def linearized(self, prob, r, t) -> tuple:
        """``residuals`` and ``jacobian`` together: shapes (k,) and (k, 6)."""
        res, blocks = [], []
        for kind in (sp.PLANE, sp.EDGE, sp.VERTEX):
            i, j = prob[kind]
            if len(i):
                rk, jk = self.pairing_linearized(kind, i, j, r, t)
                res.append(rk.ravel())
                blocks.append(jk.reshape(-1, 6))
        if self.footprint is not None:
            blocks.append(self.footprint_jacobian(r))
        if self.support is not None:
            den = r[2, 1] ** 2 + r[2, 2] ** 2
            c = np.sqrt(max(1.0 - r[2, 0] ** 2, 1e-12))
            blocks.append(np.array([
                [*r[2], 0.0, 0.0, 0.0],
                [0.0, 0.0, 0.0, 1.0, -r[2, 1] * r[2, 0] / den, -r[2, 2] * r[2, 0] / den],
                [0.0, 0.0, 0.0, 0.0, r[2, 2] / c, -r[2, 1] / c]]))
        return (np.concatenate(res + [self._prior_residuals(r, t)]),
                np.vstack(blocks) if blocks else np.zeros((0, 6)))

    def footprint_jacobian(self, r) -> np.ndarray:
        """d (footprint residuals: x, y m, yaw rad) / d e_M, the object turned by ``r``
        (3, 3): shape (3, 6)."""
        jc = np.concatenate([r, -r @ sp.skew(self.m_footprint)], axis=1)[:2]
        den = r[0, 0] ** 2 + r[1, 0] ** 2
        yaw = np.array([0.0, 0.0, 0.0, 0.0, (r[1, 0] * r[0, 2] - r[0, 0] * r[1, 2]) / den,
                        (r[0, 0] * r[1, 1] - r[1, 0] * r[0, 1]) / den])
        return np.vstack([jc, yaw])

    def sensed_covariance(self, x: np.ndarray, cov: np.ndarray) -> np.ndarray:
        """``Cov(e_M)`` (6, 6) of a location ``x`` (6,) fitted with the footprint, its
        covariance ``cov`` (6, 6), as the sensed features and the support alone fix it:
        the footprint's information taken out (what no feature fixes left to the broad
        prior, ``PRIOR_STD``). ``cov`` itself without a footprint."""
        if self.footprint is None:
            return cov
        j = self.footprint_jacobian(sp.angles_to_rotation(x[3:]))
        info = np.linalg.inv(cov) - j.T @ np.linalg.solve(self.footprint.cov, j)
        out = np.linalg.inv(info)
        return 0.5 * (out + out.T)

    def refine(self, prob, r, t, iterations: int = ITERATIONS):
        """Gauss-Newton from (r, t); returns (r, t, cost, information), the cost inf when
        the iteration diverged: a wrong interpretation's guess can turn a model face square
        to the sensed plane it is paired with, where the plane's offset residual (along
        the sensed normal) grows without bound and the normal equations become singular
        (on the way, or at the end: the information singular to working precision)."""
        w = prob["weights"]
        prior = np.diag(1.0 / PRIOR_STD**2)
        for _ in range(iterations):
            res, jac = self.linearized(prob, r, t)
            info = jac.T @ w @ jac + prior
            try:
                step = -np.linalg.solve(info, jac.T @ w @ res)
            except np.linalg.LinAlgError:
                return r, t, np.inf, info
            r, t = r @ _exp(step[3:]), t + r @ step[:3]
            if np.linalg.norm(step) < STEP_TOLERANCE:
                break
        res, jac = self.linearized(prob, r, t)
        info = jac.T @ w @ jac + prior
        if not np.linalg.cond(info) < 1.0 / np.finfo(float).eps:
            return r, t, np.inf, info
        return r, t, float(res @ w @ res), info

    # -- starting guesses -------------------------------------------------------------------
    def guesses(self, pairs) -> list:
        """Candidate (rotation, translation) starting points for the pairings."""
        signed, unsigned = [], []
        for i, j in pairs:
            kind = self.sensed[i].kind
            if kind == sp.PLANE:
                signed.append((self.m_axis[j], self.rs[i][:, 2]))
            elif kind == sp.EDGE:
                unsigned.append((self.m_axis[j], self.rs[i][:, 0]))
        verts = [(self.m_origin[j], self.os[i]) for i, j in pairs
                 if self.sensed[i].kind == sp.VERTEX]
        for (ma, sa), (mb, sb) in zip(verts, verts[1:], strict=False):
            d_m, d_s = mb - ma, sb - sa
            if np.linalg.norm(d_m) > 1e-6 and np.linalg.norm(d_s) > 1e-6:
                signed.append((d_m / np.linalg.norm(d_m), d_s / np.linalg.norm(d_s)))
        if self.support is not None:
            signed.append((np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0])))
        rotations = gs.rotations(signed, unsigned)
        if not rotations:            # fixed at most up to a turn about one direction
            directions = signed + unsigned
            align = gs.align(*directions[0]) if directions else np.eye(3)
            axis = directions[0][1] if directions else np.array([0.0, 0.0, 1.0])
            yaws = [None] if self.footprint is None else [self.footprint.yaw,
                                                          self.footprint.yaw + np.pi]
            rotations = [gs.turned_to_yaw(align, axis, yaw) for yaw in yaws]
        return [(r, self._translation(pairs, r)) for r in rotations]

    def _translation(self, pairs, r) -> np.ndarray:
        rows, rhs = [], []
        for i, j in pairs:
            kind = self.sensed[i].kind
            p = self.os[i] - r @ self.m_origin[j]
            if kind == sp.PLANE:
                n = self.rs[i][:, 2]
                rows.append(n[None])
                rhs.append([n @ p])
            elif kind == sp.EDGE:
                u = self.rs[i][:, 0]
                q = np.eye(3) - np.outer(u, u)
                rows.append(q)
                rhs.append(q @ p)
            else:
                rows.append(np.eye(3))
                rhs.append(p)
        if self.footprint is not None:
            c = r @ self.m_footprint
            rows.append(np.eye(3)[:2])
            rhs.append([self.footprint.x - c[0], self.footprint.y - c[1]])
        if self.support is not None:
            rows.append(np.eye(3)[2:])
            rhs.append([self.support.height])
        centre = self.os[[i for i, _ in pairs]].mean(axis=0) if pairs else np.zeros(3)
        rows.append(1e-3 * np.eye(3))                    # weakly at the features' centre
        rhs.append(1e-3 * centre)
        a, b = np.vstack(rows), np.concatenate([np.ravel(x) for x in rhs])
        return np.linalg.lstsq(a, b, rcond=None)[0]

    # -- the whole of one interpretation ----------------------------------------------------
    def locate(self, pairs, give_up: float = np.inf, start=None) -> list:
        """The locations the starting guesses converge to: more than one when the pairings
        leave a choice (a face alone, with the footprint's yaw and its half turn).

        A guess whose cost passes ``give_up`` is not refined; of guesses whose costs differ
        by more than four times, only the better. ``start`` (r, t), a location already
        found (by the interpretation tree), is refined alone. Returns a list of ``(x_WM (6,),
        Cov(e_M) (6, 6), residuals, cost, problem)``, best first; empty when nothing
        converged.
        """
        prob = self.problem(pairs)
        w = prob["weights"]
        starts = []
        guesses = [start] if start is not None else self.guesses(prob["pairs"])
        for r0, t0 in guesses:
            res = self.residuals(prob, r0, t0)
            cost = float(res @ w @ res)
            if cost <= give_up:
                starts.append((cost, r0, t0))
        starts.sort(key=lambda s: s[0])
        starts = [s for s in starts if s[0] <= 4.0 * starts[0][0] + 1e-9]
        out = []
        for _cost, r0, t0 in starts:
            r, t, cost, info = self.refine(prob, r0, t0)
            if not np.isfinite(cost):
                continue
            x = np.concatenate([t, sp.rotation_to_angles(r)])
            if any(np.allclose(x, other[0], atol=1e-6) for other in out):
                continue
            cov = np.linalg.inv(info)
            out.append((x, 0.5 * (cov + cov.T), self.residuals(prob, r, t), cost, prob))
        return sorted(out, key=lambda o: o[3])
