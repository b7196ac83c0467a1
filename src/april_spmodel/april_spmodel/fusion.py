"""Binding matrices, the SPmodel EKF (Tardós) and the consistency of an estimate.

The binding matrix of a feature kind selects the components of its differential location
the feature determines: a vertex binds ``dpx dpy dpz``; an edge (x along it) ``dpy dpz
dtheta dphi``; a plane (z along its outward normal) ``dpz dpsi dtheta``.
"""

from dataclasses import dataclass

import numpy as np

from april_spmodel.features import BOUND_COMPONENTS, EDGE, KIND_NAMES, PLANE, VERTEX
from april_spmodel.locations import (
    HALF_TURN_Z,
    differential_jacobian,
    differential_jacobians,
    j2_oplus,
    move_frame,
    ominus,
    oplus,
)
from april_spmodel.rotations import angles_to_rotation
from april_spmodel.validation import SINGULAR_COS, check_covariance, check_location


def binding_matrix(kind: int) -> np.ndarray:
    """The self-binding matrix of a feature kind: the rows of I6 it determines.

    Returns
    -------
    ndarray, shape (k, 6)
        k = 3 for a vertex (dpx dpy dpz), 4 for an edge (dpy dpz dtheta dphi), 3 for a
        plane (dpz dpsi dtheta).
    """
    if kind not in BOUND_COMPONENTS:
        raise ValueError(f"unknown feature kind {kind!r} (VERTEX=0, EDGE=1, PLANE=2)")
    return np.eye(6)[list(BOUND_COMPONENTS[kind])]


def symmetric_alternative(kind: int, x) -> np.ndarray:
    """The same feature's frame turned by its symmetry: an edge 180 deg about its z axis."""
    if kind != EDGE:
        raise ValueError(f"a {KIND_NAMES.get(kind, kind)} has no symmetry of its frame here")
    return oplus(check_location(x, "x"), HALF_TURN_Z)


@dataclass(frozen=True)
class Fusion:
    """The outcome of ``ekf_fuse``.

    Attributes
    ----------
    x : ndarray, shape (6,)
        The fused feature location in W.
    cov : ndarray, shape (6, 6)
        Its Cov(e) (bound block updated; free components kept from the previous estimate).
    mahalanobis2 : float
        Squared Mahalanobis distance of the innovation (chi-square with ``dof`` degrees):
        large values say the two are not the same feature.
    dof : int
        Number of bound components.
    """

    x: np.ndarray
    cov: np.ndarray
    mahalanobis2: float
    dof: int


def ekf_fuse(kind: int, x_prev, cov_prev, x_obs, cov_obs) -> Fusion:
    """Fuse a new observation of a feature with a previous estimate (EKF, SPmodel).

    The pairing says the two frames agree in the bound components:
    ``B x_PO = 0`` with ``x_PO = (-) x_prev (+) x_obs``. Linearized about the estimates,
    ``x_PO ~ x_PO_hat + J2(+){x_PO_hat, 0} (e_obs - ^O J_P e_prev)``; the state is the
    bound part ``p = B e_prev`` of the previous estimate's differential location. An edge
    observed in the opposite direction is turned by its symmetry first.

    Parameters
    ----------
    kind : int
        VERTEX, EDGE or PLANE.
    x_prev, x_obs : array_like, shape (6,)
        The previous estimate and the new observation, in W.
    cov_prev, cov_obs : array_like, shape (6, 6)
        Their Cov(e). The previous estimate's bound block must be positive definite.

    Returns
    -------
    Fusion
    """
    b = binding_matrix(kind)
    x_prev, x_obs = check_location(x_prev, "x_prev"), check_location(x_obs, "x_obs")
    cov_prev = check_covariance(cov_prev, "cov_prev")
    cov_obs = check_covariance(cov_obs, "cov_obs")
    if kind == EDGE:
        if angles_to_rotation(x_prev[3:])[:, 0] @ angles_to_rotation(x_obs[3:])[:, 0] < 0:
            x_obs, cov_obs = move_frame(x_obs, cov_obs, HALF_TURN_Z)
    elif kind == PLANE:
        if angles_to_rotation(x_prev[3:])[:, 2] @ angles_to_rotation(x_obs[3:])[:, 2] < 0:
            raise ValueError("the planes face opposite ways: they are not the same plane")
    x_po = oplus(ominus(x_prev), x_obs)
    if abs(np.cos(x_po[4])) < SINGULAR_COS:
        raise ValueError("the observation is turned 90 deg from the previous estimate: "
                         "not the same feature")
    j2 = j2_oplus(x_po, np.zeros(6))
    p_cov = b @ cov_prev @ b.T
    h = -b @ j2 @ differential_jacobian(x_po) @ b.T
    g = b @ j2
    s = h @ p_cov @ h.T + g @ cov_obs @ g.T
    innovation = -(b @ x_po)
    try:
        s_inv = np.linalg.inv(s)
    except np.linalg.LinAlgError:
        raise ValueError("the innovation covariance is singular: both estimates are "
                         "exact in a bound component") from None
    gain = p_cov @ h.T @ s_inv
    p_hat = gain @ innovation
    p_cov_new = (np.eye(len(b)) - gain @ h) @ p_cov
    x_new = oplus(x_prev, b.T @ p_hat)
    free = np.eye(6) - b.T @ b
    cov_new = b.T @ (0.5 * (p_cov_new + p_cov_new.T)) @ b + free @ cov_prev @ free
    return Fusion(x_new, cov_new, float(innovation @ s_inv @ innovation), len(b))


def bound_error(kind: int, x_est, x_true) -> np.ndarray:
    """The error of an estimate in the components its feature binds.

    ``x_true = x_est (+) e`` for the true frame taken, along the feature's degrees of
    freedom, nearest the estimate: the foot of the estimate's origin on the true plane or
    line, and the orientation whose free rotation matches the estimate's. To first order,
    ``B e`` for that frame.

    Parameters
    ----------
    kind : int
        VERTEX, EDGE or PLANE.
    x_est : array_like, shape (6,)
        The estimate in W (m, rad).
    x_true : array_like, shape (6,)
        Any frame of the true feature in W, in the conventions of ``kind``: origin at the
        vertex, or on the edge's line with x along it (either way), or on the plane with z
        along its outward normal.

    Returns
    -------
    ndarray, shape (k,)
        ``B e`` in the estimate's frame (m, rad): dpx dpy dpz for a vertex, dpy dpz dtheta
        dphi for an edge, dpz dpsi dtheta for a plane.
    """
    x_est, x_true = check_location(x_est, "x_est"), check_location(x_true, "x_true")
    return bound_errors(kind, angles_to_rotation(x_est[3:]), x_est[:3],
                        angles_to_rotation(x_true[3:]), x_true[:3])


def bound_errors(kind: int, r_est, p_est, r_true, p_true) -> np.ndarray:
    """``bound_error`` of many pairs at once, from their rotations and origins.

    Parameters
    ----------
    kind : int
        VERTEX, EDGE or PLANE.
    r_est, r_true : array_like, shape (..., 3, 3)
        The estimates' and the true frames' orientations in W.
    p_est, p_true : array_like, shape (..., 3)
        Their origins in W (m).

    Returns
    -------
    ndarray, shape (..., k)
        ``B e`` of each pair, in its estimate's frame (m, rad).
    """
    r_est, r_true = np.asarray(r_est, dtype=float), np.asarray(r_true, dtype=float)
    offset = np.einsum("...ji,...j->...i", r_est,
                       np.asarray(p_true, dtype=float) - np.asarray(p_est, dtype=float))
    e = np.zeros(offset.shape[:-1] + (6,))
    if kind == VERTEX:
        e[..., :3] = offset
    elif kind == EDGE:
        u = np.einsum("...ji,...j->...i", r_est, r_true[..., :, 0])
        u = np.where(u[..., :1] >= 0, u, -u)           # an edge's direction is either way
        e[..., 4] = np.arctan2(-u[..., 2], np.hypot(u[..., 0], u[..., 1]))
        e[..., 5] = np.arctan2(u[..., 1], u[..., 0])
        along = np.einsum("...i,...i->...", offset, u) / np.einsum("...i,...i->...", u, u)
        e[..., :3] = offset - along[..., None] * u     # the true line's nearest point
    else:
        n = np.einsum("...ji,...j->...i", r_est, r_true[..., :, 2])
        e[..., 3] = np.arctan2(-n[..., 1], np.hypot(n[..., 0], n[..., 2]))
        e[..., 4] = np.arctan2(n[..., 0], n[..., 2])
        e[..., 2] = np.einsum("...i,...i->...", offset, n) / n[..., 2]
    return e[..., list(BOUND_COMPONENTS[kind])]


def hypothesis_distances(kind: int, hyps, hyp_covs, xs, covs) -> np.ndarray:
    """How far features are from the hypotheses they were sensed for: the squared
    Mahalanobis distance of each one's bound components from its hypothesis's
    (``bound_errors``, in the feature's frame), given both covariances (the hypothesis's
    carried to the feature by ``differential_jacobians``); 0 where the hypothesis's
    covariance is singular in the bound components (a hypothesis given without one:
    nothing to test against).

    The sensing's test of the hypothesis (april_sensing.runner) and the recognition's
    prediction of it (april_recognition.predictions) are both this.

    Parameters
    ----------
    kind : int
        VERTEX, EDGE or PLANE.
    hyps : array_like, shape (n, 6)
        The hypothesized features in W (m, rad).
    hyp_covs : array_like, shape (n, 6, 6)
        Their Cov(e), each in its own frame.
    xs : array_like, shape (n, 6)
        The features sensed (or predicted) in W (m, rad).
    covs : array_like, shape (n, 6, 6)
        Their Cov(e), each in its own frame.

    Returns
    -------
    ndarray, shape (n,)
    """
    b = binding_matrix(kind)
    hyps = check_location(hyps, "hyps", batch=True).reshape(-1, 6)
    xs = check_location(xs, "xs", batch=True).reshape(-1, 6)
    j = differential_jacobians(oplus(ominus(hyps), xs))      # hypothesis's frame to feature's
    carried = b @ j @ np.asarray(hyp_covs, dtype=float) @ np.swapaxes(j, 1, 2) @ b.T
    defined = np.linalg.matrix_rank(carried, tol=1e-15) >= len(b)
    error = bound_errors(kind, angles_to_rotation(xs[:, 3:]), xs[:, :3],
                         angles_to_rotation(hyps[:, 3:]), hyps[:, :3])      # (n, k)
    s = carried + b @ np.asarray(covs, dtype=float) @ b.T
    s[~defined] = np.eye(len(b))
    d2 = np.einsum("ni,ni->n", error, np.linalg.solve(s, error[..., None])[..., 0])
    return np.where(defined, d2, 0.0)


def nees(kind: int, x_est, cov_est, x_true) -> float:
    """Normalised estimation error squared over the bound components.

    ``e_B^T (B Cov(e) B^T)^-1 e_B`` with ``e_B = bound_error(kind, x_est, x_true)``:
    chi-square with as many degrees of freedom as the kind binds (3, 4, 3) when the
    estimate is consistent.

    Parameters
    ----------
    kind : int
    x_est : array_like, shape (6,)
    cov_est : array_like, shape (6, 6)
        Cov(e) of the estimate; its bound block must be positive definite.
    x_true : array_like, shape (6,)

    Returns
    -------
    float
    """
    b = binding_matrix(kind)
    cov_b = b @ check_covariance(cov_est, "cov_est") @ b.T
    e_b = bound_error(kind, x_est, x_true)
    try:
        return float(e_b @ np.linalg.solve(cov_b, e_b))
    except np.linalg.LinAlgError:
        raise ValueError("the bound block of cov_est is singular") from None
