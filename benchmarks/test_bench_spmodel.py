"""SPmodel speed (pytest-benchmark; run with `make benchmark`, not part of `make test`).

Each benchmark checks what it timed against a reference computed another way (the 4x4
transforms' product, central differences, the sensed points themselves), so that a
broken function fails it rather than being timed.
"""

import numpy as np

import april_spmodel as sp

RNG = np.random.default_rng(3)
X1 = np.array([0.5, 0.1, 0.4, 0.2, -0.3, 0.3])
X2 = np.array([0.03, -0.02, 0.1, 0.1, 0.2, -0.4])
MOUNT = np.array([0.0, -0.03, 0.1, 0.0, -np.pi / 2, 0.0])
COV = np.diag([1e-6] * 3 + [4e-6] * 3)
BATCH1 = RNG.normal(size=(10_000, 6)) * 0.3
BATCH2 = RNG.normal(size=(10_000, 6)) * 0.3
#: Every 500th row of the batches, checked against the references one at a time.
ROWS = slice(None, None, 500)


def composed(x1, x2) -> np.ndarray:
    """``x1 (+) x2`` as the product of the two 4x4 transforms, read back as a location."""
    return sp.matrix_to_location(sp.location_to_matrix(x1) @ sp.location_to_matrix(x2))


def numeric_jacobians(x1, x2, step: float = 1e-6) -> tuple:
    """The Jacobians of ``x1 (+) x2`` with respect to x1 and to x2, by central
    differences, each (6, 6)."""
    def jacobian(f, x):
        columns = []
        for i in range(6):
            dx = np.zeros(6)
            dx[i] = step
            columns.append((f(x + dx) - f(x - dx)) / (2 * step))
        return np.stack(columns, axis=1)

    return (jacobian(lambda x: sp.oplus(x, x2), x1), jacobian(lambda x: sp.oplus(x1, x), x2))


def assert_covariance(cov) -> None:
    """A (6, 6) covariance: symmetric and positive semi-definite."""
    assert cov.shape == (6, 6)
    np.testing.assert_allclose(cov, cov.T, rtol=0, atol=1e-15)
    assert np.linalg.eigvalsh(cov).min() > -1e-15


def test_oplus_with_both_jacobians(benchmark):
    x, j1, j2 = benchmark(lambda: (sp.oplus(X1, X2), sp.j1_oplus(X1, X2),
                                   sp.j2_oplus(X1, X2)))
    np.testing.assert_allclose(x, composed(X1, X2), rtol=0, atol=1e-12)
    n1, n2 = numeric_jacobians(X1, X2)
    np.testing.assert_allclose(j1, n1, rtol=0, atol=1e-7)
    np.testing.assert_allclose(j2, n2, rtol=0, atol=1e-7)


def test_oplus_batch_10k(benchmark):
    x = benchmark(sp.oplus, BATCH1, BATCH2)
    assert x.shape == (10_000, 6)
    np.testing.assert_allclose(sp.location_to_matrix(x),
                               sp.location_to_matrix(BATCH1) @ sp.location_to_matrix(BATCH2),
                               rtol=0, atol=1e-12)


def test_oplus_with_jacobians_batch_10k(benchmark):
    x, j1, j2 = benchmark(lambda: (sp.oplus(BATCH1, BATCH2), sp.j1_oplus(BATCH1, BATCH2),
                                   sp.j2_oplus(BATCH1, BATCH2)))
    assert x.shape == (10_000, 6) and j1.shape == j2.shape == (10_000, 6, 6)
    for a, b, xi, j1i, j2i in zip(BATCH1[ROWS], BATCH2[ROWS], x[ROWS], j1[ROWS], j2[ROWS],
                                  strict=True):
        np.testing.assert_allclose(xi, composed(a, b), rtol=0, atol=1e-12)
        n1, n2 = numeric_jacobians(a, b)
        np.testing.assert_allclose(j1i, n1, rtol=0, atol=1e-6)
        np.testing.assert_allclose(j2i, n2, rtol=0, atol=1e-6)


def test_whole_edge_estimate(benchmark):
    """Two sensed points (eq. 7) and the edge (eqs. 8-11): the edge starts at the first
    point and its x axis points at the second, its covariance a covariance."""
    x_other = sp.oplus(X1, [0.0, 0.12, 0.0, 0.0, 0.0, 0.0])

    def edge():
        p1, c1 = sp.sensor_point(X1, COV, MOUNT, 0.05, 1e-6)
        p2, c2 = sp.sensor_point(x_other, COV, MOUNT, 0.05, 1e-6)
        return p1, p2, sp.edge_from_points(p1, c1, p2, c2)

    p1, p2, (x_edge, cov_edge) = benchmark(edge)
    along = p2[:3] - p1[:3]
    np.testing.assert_allclose(x_edge[:3], p1[:3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(sp.location_to_matrix(x_edge)[:3, 0],
                               along / np.linalg.norm(along), rtol=0, atol=1e-12)
    assert_covariance(cov_edge)


def test_whole_plane_estimate(benchmark):
    """Four sensed points, two pair frames (eq. 7 once each) and the plane (eqs. 12-14):
    the plane's origin is the first pair's middle point, and its normal is the line
    through the second pair's points turned a quarter turn about the first pair's line."""
    lf = MOUNT + [0.0, 0.06, 0.0, 0.0, 0.0, 0.0]
    pose2 = sp.oplus(X1, sp.QUARTER_TURN_Z)
    ranges = (0.05, 0.051)

    def plane():
        frames, pairs = [], []
        for pose in (X1, pose2):
            a = sp.sensor_point(np.zeros(6), np.zeros((6, 6)), MOUNT, ranges[0], 1e-6)
            b = sp.sensor_point(np.zeros(6), np.zeros((6, 6)), lf, ranges[1], 1e-6)
            frames.append(sp.sensed_frame(pose, COV, *sp.frame_from_point_pair(
                *a, *b, x_axis_hint=[0, 0, 1])))
            pairs.append((sp.oplus(pose, a[0])[:3], sp.oplus(pose, b[0])[:3]))
        return pairs, sp.plane_from_frames(*frames[0], *frames[1])

    pairs, (x_plane, cov_plane) = benchmark(plane)
    np.testing.assert_allclose(x_plane[:3], (pairs[0][0] + pairs[0][1]) / 2, rtol=0,
                               atol=1e-12)
    z1, z2 = ((b - a) / np.linalg.norm(b - a) for a, b in pairs)
    turned = np.cross(z1, z2) + z1 * (z1 @ z2)           # z2 a quarter turn about z1
    np.testing.assert_allclose(sp.location_to_matrix(x_plane)[:3, 2], turned, rtol=0,
                               atol=1e-12)
    assert_covariance(cov_plane)
