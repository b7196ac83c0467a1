"""Helpers of the SPmodel tests: random locations, numeric Jacobians, NEES and its bounds.

For the tests of this library and of the packages above it (as pytransform3d keeps
``_testing`` beside its rotations); it needs scipy.stats, which the library does not (its
gates take april_spmodel.chi2).
"""

import numpy as np
from scipy import stats

from april_spmodel.fusion import binding_matrix, bound_error, nees
from april_spmodel.locations import ominus, oplus


def random_location(rng, max_pitch_deg: float = 80.0, reach: float = 1.0) -> np.ndarray:
    """A location with |pitch| <= max_pitch_deg, position in a cube of side 2 reach (m)."""
    return np.concatenate([
        rng.uniform(-reach, reach, 3),
        rng.uniform(-np.pi, np.pi, 1),
        np.deg2rad(rng.uniform(-max_pitch_deg, max_pitch_deg, 1)),
        rng.uniform(-np.pi, np.pi, 1),
    ])


def random_covariance(rng, pos_std: float, rot_std: float) -> np.ndarray:
    """A full-rank Cov(e) with position stds near pos_std (m) and angle stds near rot_std."""
    a = rng.normal(size=(6, 6)) * 0.3
    a[:3] *= pos_std
    a[3:] *= rot_std
    cov = a @ a.T + np.diag([pos_std**2] * 3 + [rot_std**2] * 3)
    return 0.5 * (cov + cov.T)


def numeric_jacobian(f, x, h: float = 1e-6) -> np.ndarray:
    """Central differences of f (R^n -> R^m) at x."""
    x = np.asarray(x, float)
    cols = []
    for i in range(x.size):
        dx = np.zeros_like(x)
        dx[i] = h
        cols.append((np.asarray(f(x + dx)) - np.asarray(f(x - dx))) / (2 * h))
    return np.stack(cols, axis=-1)


def angle_wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def location_difference(a, b) -> np.ndarray:
    """a - b for location vectors, angles wrapped."""
    d = np.asarray(a, float) - np.asarray(b, float)
    d[..., 3:] = angle_wrap(d[..., 3:])
    return d


def differential(x_hat, x) -> np.ndarray:
    """The differential location e with x = x_hat (+) e, (..., 6)."""
    return oplus(ominus(x_hat), x)


def numeric_differential_jacobian(f, xs, index: int, h: float = 1e-6) -> np.ndarray:
    """d e_out / d e_in of f(*xs) by the differential location of xs[index]."""
    base = f(*xs)

    def g(e):
        args = list(xs)
        args[index] = oplus(xs[index], e)
        return differential(base, f(*args))

    return numeric_jacobian(g, np.zeros(6), h)


def mean_nees(errors, cov, components=None) -> float:
    """Mean over samples of e^T Cov^-1 e, over the given components of e."""
    errors = np.asarray(errors, float)
    if components is not None:
        idx = list(components)
        errors = errors[:, idx]
        cov = np.asarray(cov)[np.ix_(idx, idx)]
    inv = np.linalg.inv(cov)
    return float(np.mean(np.einsum("ni,ij,nj->n", errors, inv, errors)))


def nees_bounds(samples: int, dof: int, confidence: float = 0.95):
    """The two-sided chi-square bounds of the mean NEES of ``samples`` draws."""
    tail = (1 - confidence) / 2
    low, high = stats.chi2.ppf([tail, 1 - tail], samples * dof)
    return low / samples, high / samples


def sample_differentials(rng, cov, samples: int) -> np.ndarray:
    """Draws of e ~ N(0, cov), shape (samples, 6); cov may be singular."""
    w, v = np.linalg.eigh(cov)
    root = v * np.sqrt(np.clip(w, 0, None))
    return rng.normal(size=(samples, len(w))) @ root.T


def assert_within_3_sigma(kind: int, feature, truth) -> None:
    """A sensed feature (``x`` (6,), ``cov`` (6, 6)) has its bound components within 3 of
    their standard deviations of the true frame ``truth`` (6,), and its NEES inside the
    99.7 % chi-square bound."""
    b = binding_matrix(kind)
    error = bound_error(kind, feature.x, truth)
    std = np.sqrt(np.diag(b @ feature.cov @ b.T))
    assert np.all(np.abs(error) <= 3.0 * std), (error, std)
    assert nees(kind, feature.x, feature.cov, truth) < stats.chi2.ppf(0.997, len(b))
