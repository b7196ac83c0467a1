"""The constraints recognition adds to the SPmodel library: an edge against a plane, a
point against a plane, a line and another point; values by hand, variances against
central differences and Monte Carlo."""

import zlib

import numpy as np
import pytest

import april_spmodel as sp
from april_spmodel._testing import (
    nees_bounds,
    numeric_jacobian,
    random_covariance,
    random_location,
    sample_differentials,
)

SAMPLES = 10_000


@pytest.fixture
def rng(request):
    return np.random.default_rng(zlib.crc32(request.node.name.encode()))


UP = np.array([0.0, 0.0, 0.3, 0.0, 0.0, 0.4])          # a plane at z = 0.3, normal up
EXACT = np.diag([1e-6, 1e-6, 1e-6, 1e-5, 1e-5, 1e-5])


def test_values_by_hand():
    above = np.array([0.1, -0.2, 0.35, 0.3, 0.2, 0.1])
    assert sp.distance_from_plane(UP, EXACT, above, EXACT).value == pytest.approx(0.05)
    below = np.array([0.1, -0.2, 0.22, 0.0, 0.0, 0.0])
    assert sp.distance_from_plane(UP, EXACT, below, EXACT).value == pytest.approx(-0.08)
    along_x = np.array([0.0, 0.0, 0.3, 0.0, 0.0, 0.0])
    assert sp.angle_between_edge_and_plane(along_x, EXACT, UP, EXACT).value == \
        pytest.approx(np.pi / 2)
    vertical = np.array([0.0, 0.0, 0.3, 0.0, -np.pi / 2 + 1e-3, 0.0])
    assert sp.angle_between_edge_and_plane(vertical, EXACT, UP, EXACT).value == \
        pytest.approx(1e-3, abs=1e-9)
    flipped = np.array([0.0, 0.0, 0.3, 0.0, np.pi / 2 - 1e-3, 0.0])   # the other way
    assert sp.angle_between_edge_and_plane(flipped, EXACT, UP, EXACT).value == \
        pytest.approx(1e-3, abs=1e-9)
    assert sp.distance_between_points(np.zeros(6), EXACT, np.r_[0.3, 0.4, 0, 0, 0, 0.5],
                                      EXACT).value == pytest.approx(0.5)
    line = np.array([0.1, 0.2, 0.3, 0.0, 0.0, np.pi / 2])             # along world y
    point = np.array([0.4, 7.0, -0.1, 0.0, 0.0, 0.0])
    assert sp.distance_from_line(line, EXACT, point, EXACT).value == pytest.approx(0.5)


@pytest.mark.parametrize("name", ["angle_between_edge_and_plane", "distance_from_plane",
                                  "distance_between_points", "distance_from_line"])
def test_variances_against_differences(rng, name):
    func = getattr(sp, name)
    for _ in range(50):
        x1, x2 = random_location(rng), random_location(rng)
        c1, c2 = random_covariance(rng, 1e-3, 1e-3), random_covariance(rng, 1e-3, 1e-3)
        got = func(x1, c1, x2, c2)
        args = (x1, c1, x2, c2)

        def value_by(index, e, args=args):
            moved = list(args)
            moved[index] = sp.oplus(args[index], e)
            return func(*moved).value

        g1 = numeric_jacobian(lambda e, f=value_by: f(0, e), np.zeros(6))
        g2 = numeric_jacobian(lambda e, f=value_by: f(2, e), np.zeros(6))
        assert np.all(np.isfinite([got.value, got.variance]))
        assert got.variance == pytest.approx(g1 @ c1 @ g1 + g2 @ c2 @ g2, rel=1e-5, abs=1e-14)


@pytest.mark.parametrize("name", ["angle_between_edge_and_plane", "distance_from_plane",
                                  "distance_between_points", "distance_from_line"])
def test_variances_monte_carlo(rng, name):
    func = getattr(sp, name)
    x1 = np.array([0.5, 0.1, 0.05, 0.02, -0.01, 0.7])
    x2 = sp.oplus(x1, [0.03, 0.02, 0.08, 0.3, 0.4, 1.0])
    c1, c2 = random_covariance(rng, 1e-3, 2e-3), random_covariance(rng, 1e-3, 2e-3)
    nominal = func(x1, c1, x2, c2)
    s1 = sp.oplus(x1, sample_differentials(rng, c1, SAMPLES))
    s2 = sp.oplus(x2, sample_differentials(rng, c2, SAMPLES))
    values = np.array([func(a, c1, b, c2).value for a, b in zip(s1, s2, strict=True)])
    nees = np.mean((values - nominal.value) ** 2) / nominal.variance
    low, high = nees_bounds(SAMPLES, 1)
    assert low <= nees <= high, f"mean NEES {nees:.3f} outside [{low:.3f}, {high:.3f}]"


def test_degenerate_geometry_is_refused_naming_it():
    with pytest.raises(ValueError, match="the two points coincide"):
        sp.distance_between_points(UP, EXACT, UP, EXACT)
    with pytest.raises(ValueError, match="the point lies on the line"):
        sp.distance_from_line(UP, EXACT, UP, EXACT)
    with pytest.raises(ValueError, match="cov_plane is not positive semi-definite"):
        sp.distance_from_plane(UP, -EXACT, UP, EXACT)
    with pytest.raises(ValueError, match="x_edge has a NaN"):
        sp.angle_between_edge_and_plane(np.full(6, np.nan), EXACT, UP, EXACT)


def _parallel_cases():
    """Pairs of frames in the geometry each misalignment test is for, with its function:
    (function, x1, x2, keyword arguments)."""
    plane = np.array([0.5, 0.1, 0.05, 0.02, -0.01, 0.7])
    edge = np.array([0.4, -0.1, 0.3, 0.3, 0.1, -0.6])
    return {
        "parallel planes": (sp.misalignment_between_planes, plane,
                            sp.oplus(plane, [0.05, -0.03, 0.04, 0.0, 0.0, 1.2]), {}),
        "antiparallel planes": (sp.misalignment_between_planes, plane,
                                sp.oplus(plane, [0.02, 0.06, 0.03, np.pi, 0.0, 0.4]),
                                {"antiparallel": True}),
        "parallel edges": (sp.misalignment_between_edges, edge,
                           sp.oplus(edge, [0.07, 0.02, -0.03, 0.9, 0.0, np.pi]), {}),
        "an edge along a normal": (lambda e, ce, p, cp: sp.misalignment_between_edge_and_normal(
            e, ce, p, cp), sp.oplus(plane, [0.01, 0.02, 0.0, 0.3, -np.pi / 2, 0.0]), plane,
            {}),
        "a vertex on a line": (sp.offset_from_line, edge,
                               sp.oplus(edge, [0.08, 0.0, 0.0, 0.0, 0.0, 0.0]), {}),
    }


@pytest.mark.parametrize("case", sorted(_parallel_cases()))
def test_misalignments_are_chi_square_of_two_dof(rng, case):
    """Where the features truly are parallel (or the vertex on the line), the squared
    Mahalanobis distance of sensed draws has the mean of a chi-square of 2 dof, within the
    bounds of the sample size; 1 dof (the angle's own test) would fall below them."""
    func, x1, x2, kwargs = _parallel_cases()[case]
    c1, c2 = random_covariance(rng, 1e-3, 2e-3), random_covariance(rng, 1e-3, 2e-3)
    samples = 4000
    s1 = sp.oplus(x1, sample_differentials(rng, c1, samples))
    s2 = sp.oplus(x2, sample_differentials(rng, c2, samples))
    d2 = np.array([func(a, c1, b, c2, **kwargs) for a, b in zip(s1, s2, strict=True)])
    low, high = nees_bounds(samples, 2)
    assert low <= d2.mean() <= high, f"mean {d2.mean():.3f} outside [{low:.3f}, {high:.3f}]"
    # The geometry itself gives 0: the statistic is the error's, not an offset's.
    assert func(x1, c1, x2, c2, **kwargs) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("case", sorted(_parallel_cases()))
def test_misalignments_grow_with_the_error(rng, case):
    """A turn (or, for the vertex, a shift across the line) of ten standard deviations
    is far outside the 2-dof gate; of one, inside."""
    func, x1, x2, kwargs = _parallel_cases()[case]
    std = 1e-3
    cov = np.diag([std**2] * 6)
    shift = [0, 0, 0, 0, 1, 0] if func is not sp.offset_from_line else [0, 0, 1, 0, 0, 0]
    # cov2 is near zero, so the distance is the turn's over the first feature's variance.
    tiny = np.diag([1e-12] * 6)
    far = func(x1, cov, sp.oplus(x2, 10 * std * np.array(shift, float)), tiny, **kwargs)
    near = func(x1, cov, sp.oplus(x2, std * np.array(shift, float)), tiny, **kwargs)
    assert far == pytest.approx(100.0, rel=0.05)
    assert near == pytest.approx(1.0, rel=0.05)
