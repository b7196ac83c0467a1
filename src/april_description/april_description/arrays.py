"""Checks of the vectors that cross module boundaries (joint positions, twists)."""

import numpy as np


def finite_vector(value, size: int, name: str) -> np.ndarray:
    """``value`` as a float array of shape (size,); another shape, NaN or infinity raise
    ValueError naming ``name``."""
    array = np.asarray(value, dtype=float)
    if array.shape != (size,):
        raise ValueError(f"{name} must have {size} components, got shape {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} has a component that is not finite: {array.tolist()}")
    return array
