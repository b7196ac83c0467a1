"""SPmodel speed (pytest-benchmark; run with `make benchmark`, not part of `make test`)."""

import numpy as np

import april_spmodel as sp

RNG = np.random.default_rng(3)
X1 = np.array([0.5, 0.1, 0.4, 0.2, -0.3, 0.3])
X2 = np.array([0.03, -0.02, 0.1, 0.1, 0.2, -0.4])
MOUNT = np.array([0.0, -0.03, 0.1, 0.0, -np.pi / 2, 0.0])
COV = np.diag([1e-6] * 3 + [4e-6] * 3)
BATCH1 = RNG.normal(size=(10_000, 6)) * 0.3
BATCH2 = RNG.normal(size=(10_000, 6)) * 0.3


def test_oplus_with_both_jacobians(benchmark):
    benchmark(lambda: (sp.oplus(X1, X2), sp.j1_oplus(X1, X2), sp.j2_oplus(X1, X2)))


def test_oplus_batch_10k(benchmark):
    benchmark(sp.oplus, BATCH1, BATCH2)


def test_oplus_with_jacobians_batch_10k(benchmark):
    benchmark(lambda: (sp.oplus(BATCH1, BATCH2), sp.j1_oplus(BATCH1, BATCH2),
                       sp.j2_oplus(BATCH1, BATCH2)))


def test_whole_edge_estimate(benchmark):
    """Two sensed points (eq. 7) and the edge (eqs. 8-11)."""
    x_other = sp.oplus(X1, [0.0, 0.12, 0.0, 0.0, 0.0, 0.0])

    def edge():
        p1, c1 = sp.sensor_point(X1, COV, MOUNT, 0.05, 1e-6)
        p2, c2 = sp.sensor_point(x_other, COV, MOUNT, 0.05, 1e-6)
        return sp.edge_from_points(p1, c1, p2, c2)

    benchmark(edge)


def test_whole_plane_estimate(benchmark):
    """Four sensed points, two pair frames (eq. 7 once each) and the plane (eqs. 12-14)."""
    lf = MOUNT + [0.0, 0.06, 0.0, 0.0, 0.0, 0.0]
    pose2 = sp.oplus(X1, sp.QUARTER_TURN_Z)

    def plane():
        frames = []
        for pose in (X1, pose2):
            a = sp.sensor_point(np.zeros(6), np.zeros((6, 6)), MOUNT, 0.05, 1e-6)
            b = sp.sensor_point(np.zeros(6), np.zeros((6, 6)), lf, 0.051, 1e-6)
            frames.append(sp.sensed_frame(pose, COV, *sp.frame_from_point_pair(
                *a, *b, x_axis_hint=[0, 0, 1])))
        return sp.plane_from_frames(*frames[0], *frames[1])

    benchmark(plane)
