"""The checks every SPmodel function makes of its input, with messages that name it.

Bad input (a wrong shape, NaN or infinity, a covariance that is not symmetric positive
semi-definite, a pitch of +-90 deg where a Jacobian of the angles is needed) raises
``ValueError`` naming the argument and what is wrong with it.
"""

import numpy as np

#: |cos(pitch)| below which the angles are taken as singular.
SINGULAR_COS = 1e-6
#: Tolerance of the symmetry and positive semi-definiteness checks, relative to the
#: matrix's largest entry (so that it holds at every scale: m^2 and rad^2 alike).
COVARIANCE_TOLERANCE = 1e-9


def check_array(value, shape_tail: tuple, name: str, batch: bool = False) -> np.ndarray:
    """``value`` as a finite float array of shape ``shape_tail`` (or ``(..., *shape_tail)``
    with ``batch``).

    Raises
    ------
    ValueError
        If the shape is wrong or a value is NaN or infinite, naming ``name``.
    """
    arr = np.asarray(value, dtype=float)
    if batch:
        ok = arr.ndim >= len(shape_tail) and arr.shape[arr.ndim - len(shape_tail):] == shape_tail
        expected = "(..., " + ", ".join(map(str, shape_tail)) + ")"
    else:
        ok = arr.shape == shape_tail
        expected = str(shape_tail)
    if not ok:
        raise ValueError(f"{name} must have shape {expected}, got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} has a NaN or infinite value: {arr}")
    return arr


def check_location(x, name: str = "location", batch: bool = False) -> np.ndarray:
    """``x`` as a float array of shape (6,) (or (..., 6) with ``batch``), finite.

    Raises
    ------
    ValueError
        If the shape is wrong or a value is NaN or infinite.
    """
    return check_array(x, (6,), name, batch)


def check_covariance(cov, name: str = "covariance", size: int = 6) -> np.ndarray:
    """``cov`` as a symmetric positive semi-definite float array of shape (size, size).

    The tolerance is relative: an asymmetry or a negative eigenvalue larger than
    ``COVARIANCE_TOLERANCE`` times the largest entry's magnitude is refused, so a matrix
    of 1e-8 m^2 entries with a variance of -9e-10 m^2 is refused as one of 1 m^2 entries
    would be; the zero matrix passes.

    Returns
    -------
    ndarray, shape (size, size)
        The matrix made exactly symmetric, ``(C + C^T) / 2``.

    Raises
    ------
    ValueError
        If the shape is wrong, a value is NaN or infinite, or the matrix is not symmetric
        or not positive semi-definite.
    """
    c = check_array(cov, (size, size), name)
    if c.size == 0:
        return c
    tolerance = COVARIANCE_TOLERANCE * float(np.abs(c).max())
    asym = float(np.abs(c - c.T).max())
    if asym > tolerance:
        raise ValueError(f"{name} is not symmetric (largest |C - C^T| = {asym:.3g})")
    symmetric = 0.5 * (c + c.T)
    lowest = float(np.linalg.eigvalsh(symmetric)[0])       # eigvalsh sorts them ascending
    if lowest < -tolerance:
        raise ValueError(
            f"{name} is not positive semi-definite (smallest eigenvalue {lowest:.3g})"
        )
    return symmetric


def check_not_singular(x: np.ndarray, name: str) -> None:
    """Refuse locations ``x`` (..., 6) with a pitch of +-90 deg (ValueError naming
    ``name``), where the Jacobians of the yaw-pitch-roll angles do not exist."""
    if np.any(np.abs(np.cos(x[..., 4])) < SINGULAR_COS):
        raise ValueError(
            f"{name} has a pitch of +-90 deg, where the yaw-pitch-roll angles are singular"
        )
