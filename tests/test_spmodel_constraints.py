"""The constraints recognition adds to the SPmodel library: an edge against a plane, a
point against a plane, a line and another point; values by hand, variances against
central differences and Monte Carlo."""

import inspect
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
    with pytest.raises(ValueError, match=r"^the two points coincide: their distance has no "
                                         r"direction$"):
        sp.distance_between_points(UP, EXACT, UP, EXACT)
    with pytest.raises(ValueError, match=r"^the point lies on the line: its distance has no "
                                         r"direction$"):
        sp.distance_from_line(UP, EXACT, UP, EXACT)
    with pytest.raises(ValueError, match=r"^the two points of the edge coincide$"):
        sp.edge_length(UP, EXACT, UP, EXACT)
    along = sp.oplus(UP, [0.1, 0.0, 0.0, 0.0, 0.0, 0.0])      # on UP's x axis, as an edge
    with pytest.raises(ValueError, match=r"^the edges lie on one line: their distance is 0$"):
        sp.distance_between_parallel_edges(UP, EXACT, along, EXACT)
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


#: Every constraint between two features, each taking (x, cov, x, cov) first.
CONSTRAINTS = ["edge_length", "angle_between_planes", "angle_between_edges",
               "distance_between_parallel_planes", "distance_between_parallel_edges",
               "angle_between_edge_and_plane", "distance_from_plane", "distance_between_points",
               "distance_from_line", "misalignment_between_planes", "misalignment_between_edges",
               "misalignment_between_edge_and_normal", "offset_from_line"]


@pytest.mark.parametrize("name", CONSTRAINTS)
@pytest.mark.parametrize("position", range(4))
def test_bad_input_is_refused_naming_the_argument(name, position):
    """A NaN location or a covariance that is not PSD is refused by a message that begins
    with the argument's own name in the signature."""
    func = getattr(sp, name)
    argument = list(inspect.signature(func).parameters)[position]
    args = [UP, EXACT, sp.oplus(UP, [0.1, 0.05, 0.02, 0.0, 0.0, 0.0]), EXACT]
    if position % 2 == 0:
        args[position], problem = np.full(6, np.nan), "has a NaN"
    else:
        args[position], problem = -EXACT, "is not positive semi-definite"
    with pytest.raises(ValueError, match=f"^{argument} {problem}"):
        func(*args)


def test_angles_and_lengths_by_hand():
    """An edge's angle comes from its x axis alone (its roll does not count) and is folded
    into [0, pi/2]; a plane's is not folded (0..pi); an edge's length is that of the
    segment between its points, wherever they are."""
    e1 = np.array([0.1, 0.2, 0.3, 0.7, 0.0, 0.0])                 # along x, rolled
    e2 = np.array([0.4, -0.1, 0.2, -1.1, 0.0, 0.3])               # turned 0.3 rad in yaw
    assert sp.angle_between_edges(e1, EXACT, e2, EXACT).value == pytest.approx(0.3)
    wide = np.array([0.4, -0.1, 0.2, 0.5, 0.0, 2.5])              # 2.5 rad: pi - 2.5 as lines
    assert sp.angle_between_edges(e1, EXACT, wide, EXACT).value == pytest.approx(np.pi - 2.5)
    p1 = np.array([0.1, 0.2, 0.3, 0.0, 0.0, 0.0])                 # normal up
    p2 = np.array([0.0, 0.0, 0.0, 2.5, 0.0, 0.9])                 # normal tilted 2.5 rad
    assert sp.angle_between_planes(p1, EXACT, p2, EXACT).value == pytest.approx(2.5)
    a, b = np.array([0.3, 0.2, 0.1, 0, 0, 0]), np.array([0.3, 0.5, 0.5, 1.0, 0.5, 0])
    whole = sp.edge_length(a, EXACT, b, EXACT)
    assert whole.value == pytest.approx(0.5) and not whole.lower_bound


@pytest.mark.parametrize("name", ["angle_between_planes", "angle_between_edges"])
@pytest.mark.parametrize("turn", [0.0, np.pi])
def test_parallel_angle_variance_is_the_mean_square_of_the_small_rotation(name, turn):
    """At an angle of 0 (or pi) the angle is the norm of the 2-D small rotation between
    the axes: its variance is that vector's mean square, the sum of both features' variances
    of the two turns across their axes (in their own frames: a plane's about x and y, an
    edge's about y and z), whatever the frames' common orientation."""
    axis = 2 if name == "angle_between_planes" else 0
    across = [i for i in (3, 4, 5) if i != 3 + axis]
    x1 = np.array([0.1, 0.2, 0.3, 0.3, -0.2, 1.1])
    x2 = sp.oplus(x1, [0.05, 0.02, -0.01, 0.0, 0.0, 0.0])
    if turn:                                          # the other way: an opposite normal
        x2 = sp.oplus(x2, [0, 0, 0, np.pi, 0, 0] if axis == 2 else [0, 0, 0, 0, 0, np.pi])
    c1 = np.diag([1e-6, 2e-6, 3e-6, 1e-5, 2e-5, 3e-5])
    c2 = np.diag([4e-6, 5e-6, 6e-6, 4e-5, 5e-5, 6e-5])
    got = getattr(sp, name)(x1, c1, x2, c2)
    expected = sum(c1[i, i] + c2[i, i] for i in across)
    lines = name == "angle_between_edges"
    assert got.value == pytest.approx(0.0 if lines else turn, abs=1e-7)
    assert got.variance == pytest.approx(expected, rel=1e-9)


def _small_vector(name, x1, x2, kwargs):
    """The 3-vector whose 2-D Mahalanobis distance across the first axis each statistic is:
    the small rotation between the axes, or the vertex's offset across the line."""
    first = sp.angles_to_rotation(x1[3:])[:, 0 if name != "misalignment_between_planes" else 2]
    second = sp.angles_to_rotation(x2[3:])[:, 2 if "plane" in name or "normal" in name else 0]
    if name == "offset_from_line":
        w = x2[:3] - x1[:3]
        return first, w - (first @ w) * first
    return first, np.cross(first, -second if kwargs.get("antiparallel") else second)


@pytest.mark.parametrize(("name", "kwargs"), [
    ("misalignment_between_planes", {}), ("misalignment_between_planes", {"antiparallel": True}),
    ("misalignment_between_edges", {}), ("misalignment_between_edge_and_normal", {}),
    ("offset_from_line", {})])
def test_misalignment_covariances_against_differences(rng, name, kwargs):
    """Each 2-dof statistic is v^T C^-1 v of its small vector v taken across the first
    feature's axis, C propagated to first order from both features' full covariances: it
    is recomputed here with a central-difference Jacobian of v."""
    func = getattr(sp, name)
    for _ in range(20):
        x1, x2 = random_location(rng), random_location(rng)
        c1, c2 = random_covariance(rng, 1e-3, 1e-3), random_covariance(rng, 1e-3, 1e-3)
        axis, v = _small_vector(name, x1, x2, kwargs)
        basis = np.linalg.svd(axis[None])[2][1:]                      # (2, 3) across axis

        def across(e1, e2, x1=x1, x2=x2, basis=basis):
            return basis @ _small_vector(name, sp.oplus(x1, e1), sp.oplus(x2, e2), kwargs)[1]

        g1 = numeric_jacobian(lambda e, f=across: f(e, np.zeros(6)), np.zeros(6))
        g2 = numeric_jacobian(lambda e, f=across: f(np.zeros(6), e), np.zeros(6))
        cov = g1 @ c1 @ g1.T + g2 @ c2 @ g2.T
        expected = float(basis @ v @ np.linalg.solve(cov, basis @ v))
        assert func(x1, c1, x2, c2, **kwargs) == pytest.approx(expected, rel=1e-5)


def test_a_first_feature_along_a_world_axis_is_measured_across_it():
    """The plane across the first axis is found also when that axis is a world axis: an
    edge along world x, a turn (or a vertex's shift) of ten standard deviations across it."""
    std = 1e-3
    cov, tiny = np.diag([std**2] * 6), np.diag([1e-12] * 6)
    edge = np.array([0.4, -0.1, 0.3, 0.0, 0.0, 0.0])
    turned = sp.oplus(edge, [0.05, 0.0, 0.0, 0.0, 0.0, 10 * std])
    assert sp.misalignment_between_edges(edge, cov, turned, tiny) == pytest.approx(100, rel=0.01)
    vertex = sp.oplus(edge, [0.0, 10 * std, 0.0, 0.0, 0.0, 0.0])      # across, at the origin
    assert sp.offset_from_line(edge, cov, vertex, tiny) == pytest.approx(100, rel=0.01)


@pytest.mark.parametrize("name", ["distance_between_parallel_planes",
                                  "distance_between_parallel_edges"])
def test_the_parallel_tolerance_is_the_largest_angle_allowed(name):
    """Exactly parallel features pass a tolerance of 0 (the tolerance is the largest angle
    still taken as parallel); features 0.01 rad apart do not."""
    x1 = np.array([0.1, 0.2, 0.3, 0.0, 0.0, 0.0])
    x2 = np.array([0.2, 0.4, 0.5, 0.0, 0.0, 0.0])
    func = getattr(sp, name)
    assert func(x1, EXACT, x2, EXACT, tolerance=0.0).value > 0
    tilted = np.array([0.2, 0.4, 0.5, 0.0, 0.01, 0.0])
    with pytest.raises(ValueError, match="not parallel"):
        func(x1, EXACT, tilted, EXACT, tolerance=0.0)
