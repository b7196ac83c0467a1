"""Where first-order propagation stops being consistent as rotational noise grows.

For the two propagations the cell relies on, the mean NEES of 10,000 Monte Carlo draws
against the 95% chi-square bounds, for robot rotational noise from 1 mrad to 0.5 rad:
- eq. (7), a sensed point 0.15 m ahead of the tool (sensor 0.1 m, range 0.05 m);
- an edge from two such points 0.12 m apart (eqs. 8-11).

Run: python benchmarks/consistency_sweep.py   (the table of docs/spmodel.md)
"""

import numpy as np
from scipy import stats

import april_spmodel as sp

SAMPLES = 10_000
POS_STD, RANGE_STD = 1e-3, 1e-3
MOUNT = np.array([0.0, -0.03, 0.1, 0.0, -np.pi / 2, 0.0])
POSE = np.array([0.5, 0.1, 0.4, np.pi, 0.0, 0.3])


def bounds(dof):
    low, high = stats.chi2.ppf([0.025, 0.975], SAMPLES * dof)
    return low / SAMPLES, high / SAMPLES


def nees(errors, cov, idx):
    e = errors[:, idx]
    return float(np.mean(np.einsum("ni,ij,nj->n", e, np.linalg.inv(cov[np.ix_(idx, idx)]), e)))


def draws(rng, cov, n):
    w, v = np.linalg.eigh(cov)
    return rng.normal(size=(n, 6)) @ (v * np.sqrt(np.clip(w, 0, None))).T


def point_nees(rng, rot_std):
    c = np.diag([POS_STD**2] * 3 + [rot_std**2] * 3)
    x, cov = sp.sensor_point(POSE, c, MOUNT, 0.05, RANGE_STD**2)
    along = np.zeros((SAMPLES, 6))
    along[:, 0] = 0.05 - rng.normal(0, RANGE_STD, SAMPLES)
    truth = sp.oplus(sp.oplus(sp.oplus(POSE, draws(rng, c, SAMPLES)), MOUNT), along)
    return nees(sp.oplus(sp.ominus(x), truth), cov, range(6))


def edge_nees(rng, rot_std):
    c = np.diag([POS_STD**2] * 3 + [rot_std**2] * 3)
    p1, c1 = sp.sensor_point(POSE, c, MOUNT, 0.05, RANGE_STD**2)
    p2, c2 = sp.sensor_point(sp.oplus(POSE, [0, 0.12, 0, 0, 0, 0]), c, MOUNT, 0.05,
                             RANGE_STD**2)
    x, cov = sp.edge_from_points(p1, c1, p2, c2)
    s1, s2 = sp.oplus(p1, draws(rng, c1, SAMPLES)), sp.oplus(p2, draws(rng, c2, SAMPLES))
    truth = np.array([sp.edge_from_points(a, c1, b, c2)[0] for a, b in zip(s1, s2,
                                                                          strict=True)])
    return nees(sp.oplus(sp.ominus(x), truth), cov, [0, 1, 2, 4, 5])


def main():
    rng = np.random.default_rng(7)
    lo6, hi6 = bounds(6)
    lo5, hi5 = bounds(5)
    print(f"| rotational std (rad) | point NEES (6 dof, [{lo6:.3f}, {hi6:.3f}]) "
          f"| edge NEES (5 dof, [{lo5:.3f}, {hi5:.3f}]) |")
    print("|---|---|---|")
    for rot in (0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5):
        p, e = point_nees(rng, rot), edge_nees(rng, rot)
        mark = lambda v, lo, hi: f"{v:.3f}" + ("" if lo <= v <= hi else " (out)")  # noqa: E731
        print(f"| {rot:g} | {mark(p, lo6, hi6)} | {mark(e, lo5, hi5)} |")


if __name__ == "__main__":
    main()
