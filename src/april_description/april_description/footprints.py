"""What the fixed 2D vision measures of a footprint, as geometry (pure numpy): a
polygon's area, centroid and second moments of area (``area_moments``: the simulator's
vision measures a union of base outlines with them, and recognition's splits of a blob
predict them), and the standard deviation of an area from its measured length and width
(``footprint_area_std``). Units: m, m^2, m^4.
"""

import numpy as np


def footprint_area_std(size, size_std: float) -> float:
    """The standard deviation of a footprint's area (m^2) when its length and width,
    ``size`` (2,) (m), are measured each with the standard deviation ``size_std`` (m):
    to first order, that of their product."""
    return float(size_std * np.hypot(size[0], size[1]))


def area_moments(outline) -> tuple:
    """Area (m^2), centroid (2,) and second moments about the centroid (2, 2) (m^4) of a
    simple polygon ``outline`` (n, 2), either orientation (Green's theorem)."""
    xy = np.asarray(outline, dtype=float)
    x, y = xy[:, 0], xy[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = cross.sum() / 2.0
    cx = ((x + xn) * cross).sum() / (6.0 * area)
    cy = ((y + yn) * cross).sum() / (6.0 * area)
    ixx = ((x**2 + x * xn + xn**2) * cross).sum() / 12.0
    iyy = ((y**2 + y * yn + yn**2) * cross).sum() / 12.0
    ixy = ((x * yn + 2 * x * y + 2 * xn * yn + xn * y) * cross).sum() / 24.0
    about = np.array([[ixx, ixy], [ixy, iyy]]) - area * np.outer([cx, cy], [cx, cy])
    sign = np.sign(area)
    return abs(area), np.array([cx, cy]), sign * about
