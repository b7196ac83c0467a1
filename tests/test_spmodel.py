"""SPmodel library: Jacobians, propagated covariances, round trips, exact data, bad input."""

import zlib

import numpy as np
import pytest
from geometry_msgs.msg import PoseWithCovariance

import april_spmodel as sp
from april_description.cell import load_cell
from april_spmodel._testing import (
    differential,
    location_difference,
    mean_nees,
    nees_bounds,
    numeric_differential_jacobian,
    numeric_jacobian,
    random_covariance,
    random_location,
    sample_differentials,
)

# Noise levels of the cell the Monte Carlo tests use, from the cell file:
_CELL = load_cell()
ROBOT_POS_STD = float(_CELL.positioning_std[0])  # m, robot positioning error per axis
ROBOT_ROT_STD = float(_CELL.positioning_std[3])  # rad
RANGE_STD = float(_CELL.sensor("rf").model.nominal_std(0.05))  # m, at the 5 cm standoff
SAMPLES = 10_000
JACOBIAN_TRIALS = 200


@pytest.fixture
def rng(request):
    """A generator seeded from the test's name: each test's draws are its own and fixed."""
    return np.random.default_rng(zlib.crc32(request.node.name.encode()))


def robot_cov():
    return np.diag([ROBOT_POS_STD**2] * 3 + [ROBOT_ROT_STD**2] * 3)


# --- angles, matrices, round trips -----------------------------------------------------------

def test_rotation_convention_is_yaw_pitch_roll():
    psi, theta, phi = 0.3, -0.4, 1.1
    rx = np.array([[1, 0, 0], [0, np.cos(psi), -np.sin(psi)], [0, np.sin(psi), np.cos(psi)]])
    ry = np.array([[np.cos(theta), 0, np.sin(theta)], [0, 1, 0],
                   [-np.sin(theta), 0, np.cos(theta)]])
    rz = np.array([[np.cos(phi), -np.sin(phi), 0], [np.sin(phi), np.cos(phi), 0], [0, 0, 1]])
    np.testing.assert_allclose(sp.angles_to_rotation([psi, theta, phi]), rz @ ry @ rx,
                               atol=1e-15)


def test_oplus_is_the_product_of_transforms(rng):
    x1, x2 = random_location(rng), random_location(rng)
    np.testing.assert_allclose(
        sp.location_to_matrix(sp.oplus(x1, x2)),
        sp.location_to_matrix(x1) @ sp.location_to_matrix(x2), atol=1e-12)


def test_ominus_round_trips(rng):
    for _ in range(100):
        x = random_location(rng)
        np.testing.assert_allclose(sp.oplus(sp.ominus(x), x), np.zeros(6), atol=1e-12)
        np.testing.assert_allclose(sp.oplus(x, sp.ominus(x)), np.zeros(6), atol=1e-12)
        np.testing.assert_allclose(sp.matrix_to_location(sp.location_to_matrix(x)), x,
                                   atol=1e-12)


def test_batch_forms_match_one_at_a_time(rng):
    xs1 = np.array([random_location(rng) for _ in range(50)])
    xs2 = np.array([random_location(rng) for _ in range(50)])
    batch = sp.oplus(xs1, xs2)
    inverse = sp.ominus(xs1)
    j1, j2, jm = sp.j1_oplus(xs1, xs2), sp.j2_oplus(xs1, xs2), sp.j_ominus(xs1)
    assert np.all(np.isfinite([j1, j2, jm]))     # assert_allclose takes NaN equal to NaN
    for i in range(50):
        np.testing.assert_allclose(batch[i], sp.oplus(xs1[i], xs2[i]), atol=1e-14)
        np.testing.assert_allclose(inverse[i], sp.ominus(xs1[i]), atol=1e-14)
        np.testing.assert_allclose(j1[i], sp.j1_oplus(xs1[i], xs2[i]), atol=1e-14)
        np.testing.assert_allclose(j2[i], sp.j2_oplus(xs1[i], xs2[i]), atol=1e-14)
        np.testing.assert_allclose(jm[i], sp.j_ominus(xs1[i]), atol=1e-14)
    # broadcasting one location against many
    np.testing.assert_allclose(sp.oplus(xs1[0], xs2)[3], sp.oplus(xs1[0], xs2[3]), atol=1e-14)


def test_gimbal_lock_keeps_the_rotation():
    x = np.array([0.1, 0.2, 0.3, 0.4, np.pi / 2, 0.5])
    r = sp.angles_to_rotation(x[3:])
    np.testing.assert_allclose(sp.angles_to_rotation(sp.rotation_to_angles(r)), r, atol=1e-12)


def test_angles_round_trip_as_urdf_rpy(rng):
    # URDF's rpy is (psi, theta, phi) of R = Rz(yaw) Ry(pitch) Rx(roll): the same angles.
    for _ in range(100):
        angles = np.array([rng.uniform(-np.pi, np.pi), rng.uniform(-1.5, 1.5),
                           rng.uniform(-np.pi, np.pi)])
        np.testing.assert_allclose(sp.rotation_to_angles(sp.angles_to_rotation(angles)),
                                   angles, atol=1e-12)


@pytest.mark.parametrize("axis", range(3))
def test_exp_map_is_the_rotation_about_each_axis(axis):
    # Rodrigues of angle a about e_x, e_y, e_z is Rx(a), Ry(a), Rz(a): signs and all entries.
    for angle in (-2.5, -0.3, 0.7, 3.0):
        angles = np.zeros(3)
        angles[axis] = angle
        np.testing.assert_allclose(sp.rotation_vector_to_matrix(angle * np.eye(3)[axis]),
                                   sp.angles_to_rotation(angles), atol=1e-15)
    np.testing.assert_array_equal(sp.rotation_vector_to_matrix(np.zeros(3)), np.eye(3))


def test_log_map_is_the_signed_rotation_vector_of_any_angle(rng):
    # w = angle * axis with its sign, from a tiny angle to a half turn (where -w is the
    # same rotation), and exp(log(R)) = R.
    for angle in (1e-12, 1e-7, 0.3, 2.0, np.pi - 1e-7, np.pi - 1e-9):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        r = sp.rotation_vector_to_matrix(angle * axis)
        w = sp.rotation_vector(r)
        np.testing.assert_allclose(w, angle * axis, atol=1e-9 + 1e-7 * angle)
        np.testing.assert_allclose(sp.rotation_vector_to_matrix(w), r, atol=1e-12)
    half = sp.rotation_vector(sp.rotation_vector_to_matrix(np.pi * np.array([0, 0.6, 0.8])))
    assert np.linalg.norm(half) == pytest.approx(np.pi)
    assert abs(half @ [0, 0.6, 0.8]) == pytest.approx(np.pi)
    for _ in range(200):     # random rotations: the log map inverts the exp map
        w = rng.normal(size=3)
        w *= rng.uniform(0.0, np.pi - 1e-3) / np.linalg.norm(w)
        np.testing.assert_allclose(sp.rotation_vector(sp.rotation_vector_to_matrix(w)), w,
                                   atol=1e-9)


def test_pose_with_covariance_round_trip(rng):
    for _ in range(50):
        x = random_location(rng)
        cov = random_covariance(rng, 1e-3, 1e-2)
        position, quaternion, ros_cov = sp.to_pose_with_covariance(x, cov)
        assert np.isclose(np.linalg.norm(quaternion), 1.0) and quaternion[3] >= 0
        msg = PoseWithCovariance()
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = position
        o = msg.pose.orientation
        o.x, o.y, o.z, o.w = quaternion
        msg.covariance = ros_cov.ravel().tolist()
        back_x, back_cov = sp.from_pose_with_covariance(
            [msg.pose.position.x, msg.pose.position.y, msg.pose.position.z],
            [o.x, o.y, o.z, o.w], np.array(msg.covariance))
        np.testing.assert_allclose(location_difference(back_x, x), np.zeros(6), atol=1e-12)
        np.testing.assert_allclose(back_cov, cov, atol=1e-15)


def test_ros_covariance_is_in_the_header_frame_axes(rng):
    """Monte Carlo: perturb by e in the frame, read the world-axes perturbation."""
    x = random_location(rng)
    cov = random_covariance(rng, 1e-3, 1e-3)
    _, _, ros_cov = sp.to_pose_with_covariance(x, cov)
    e = sample_differentials(rng, cov, SAMPLES)
    xs = sp.oplus(x, e)
    r = sp.angles_to_rotation(x[3:])
    dp = xs[:, :3] - x[:3]
    dr = sp.angles_to_rotation(xs[:, 3:]) @ r.T        # exp([dw])
    dw = np.stack([dr[:, 2, 1] - dr[:, 1, 2], dr[:, 0, 2] - dr[:, 2, 0],
                   dr[:, 1, 0] - dr[:, 0, 1]], axis=1) / 2
    sample_cov = np.cov(np.hstack([dp, dw]).T)
    np.testing.assert_allclose(sample_cov, ros_cov, atol=0.05 * np.max(np.abs(ros_cov)))


# --- Jacobians against central differences ---------------------------------------------------

# The Jacobians' errors are gathered and compared entry by entry: a NaN entry fails
# ``NaN < tol``, where ``max(worst, nan)`` would keep ``worst`` and pass. The tolerance:
# central differences with h = 1e-6 err by ~h^2 |f'''| + eps/h ~ 1e-10, far below 1e-6.

def test_oplus_jacobians_against_central_differences(rng):
    errors = []
    for _ in range(JACOBIAN_TRIALS):
        x1, x2 = random_location(rng), random_location(rng)
        if abs(np.cos(sp.oplus(x1, x2)[4])) < 0.1:
            continue  # the composition's own pitch near +-90 deg
        n1 = numeric_jacobian(lambda a, x2=x2: sp.oplus(a, x2), x1)
        n2 = numeric_jacobian(lambda b, x1=x1: sp.oplus(x1, b), x2)
        errors += [np.abs(sp.j1_oplus(x1, x2) - n1), np.abs(sp.j2_oplus(x1, x2) - n2)]
    assert len(errors) > JACOBIAN_TRIALS and np.all(np.array(errors) < 1e-6)


def test_ominus_jacobian_against_central_differences(rng):
    errors = []
    for _ in range(JACOBIAN_TRIALS):
        x = random_location(rng)
        if abs(np.cos(sp.ominus(x)[4])) < 0.1:
            continue  # the inverse's own pitch near +-90 deg
        errors.append(np.abs(sp.j_ominus(x) - numeric_jacobian(sp.ominus, x)))
    assert len(errors) > JACOBIAN_TRIALS // 2 and np.all(np.array(errors) < 1e-6)


def test_differential_jacobian_carries_a_world_differential_to_the_frame(rng):
    """^W e (+) x = x (+) ^F J_W ^W e, to first order: d/d(^W e) at 0 by differences."""
    errors = []
    for _ in range(JACOBIAN_TRIALS):
        x = random_location(rng)
        numeric = numeric_jacobian(lambda ew, x=x: differential(x, sp.oplus(ew, x)), np.zeros(6))
        errors.append(np.abs(sp.differential_jacobian(x) - numeric))
    assert np.all(np.array(errors) < 1e-6)


def test_differential_jacobians_are_each_locations_own(rng):
    """The batched Jacobians are ``differential_jacobian`` of each location, in order."""
    xs = np.array([random_location(rng) for _ in range(7)])
    np.testing.assert_allclose(sp.differential_jacobians(xs),
                               [sp.differential_jacobian(x) for x in xs], atol=1e-12)


def test_move_frame_carries_the_covariance_to_the_moved_frame(rng):
    for _ in range(50):
        x, motion = random_location(rng), random_location(rng)
        cov = random_covariance(rng, 1e-3, 1e-3)
        moved, moved_cov = sp.move_frame(x, cov, motion)
        np.testing.assert_allclose(moved, sp.oplus(x, motion), atol=1e-15)
        g = numeric_differential_jacobian(lambda a, m=motion: sp.oplus(a, m), [x], 0)
        np.testing.assert_allclose(moved_cov, g @ cov @ g.T, atol=1e-10)


def test_edge_jacobians_are_the_papers_f51_to_f62():
    p1, p2 = np.array([0.0, 0.0, 0.0]), np.array([1.0, 2.0, 2.0])
    f1, f2 = sp.edge_jacobians(p1, p2)
    # D1 = 5, D2 = 9: f51 = -2/(9 sqrt5), f52 = -4/(9 sqrt5), f53 = sqrt5/9, f61 = 2/5, f62 = -1/5
    s5 = np.sqrt(5.0)
    np.testing.assert_allclose(f1[4, :3], [-2 / (9 * s5), -4 / (9 * s5), s5 / 9], atol=1e-15)
    np.testing.assert_allclose(f1[5, :3], [0.4, -0.2, 0.0], atol=1e-15)
    np.testing.assert_allclose(f2[4:, :3], -f1[4:, :3])
    np.testing.assert_allclose(f1[:3, :3], np.eye(3))
    assert f1.shape == f2.shape == (6, 6)


def test_edge_jacobians_against_central_differences(rng):
    def eq8(p1, p2):
        d = p2 - p1
        return np.array([*p1, 0.0, np.arctan2(p1[2] - p2[2], np.hypot(d[0], d[1])),
                         np.arctan2(d[1], d[0])])

    errors = []
    for _ in range(JACOBIAN_TRIALS):
        p1, p2 = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
        f1, f2 = sp.edge_jacobians(p1, p2)
        errors += [np.abs(f1[:, :3] - numeric_jacobian(lambda a, b=p2: eq8(a, b), p1)),
                   np.abs(f2[:, :3] - numeric_jacobian(lambda b, a=p1: eq8(a, b), p2))]
    assert np.all(np.array(errors) < 1e-6)


def _propagation_matches_differences(construct, inputs, covs, out_index=None):
    """The covariance a construction returns equals G Cov G^T of numeric G's."""
    x_out, cov_out = construct(*[v for pair in zip(inputs, covs, strict=True) for v in pair])

    def location_only(*xs):
        args = [v for pair in zip(xs, covs, strict=True) for v in pair]
        return construct(*args)[0]

    expected = np.zeros((6, 6))
    for i, cov in enumerate(covs):
        g = numeric_differential_jacobian(location_only, inputs, i)
        expected += g @ cov @ g.T
    return cov_out, expected


def test_edge_covariance_against_differences(rng):
    for _ in range(50):
        x1 = random_location(rng)
        x2 = random_location(rng)
        c1, c2 = random_covariance(rng, 1e-3, 1e-3), random_covariance(rng, 1e-3, 1e-3)
        got, expected = _propagation_matches_differences(sp.edge_from_points, [x1, x2], [c1, c2])
        bound = [0, 1, 2, 4, 5]
        np.testing.assert_allclose(got[np.ix_(bound, bound)], expected[np.ix_(bound, bound)],
                                   atol=1e-10)


def test_pair_and_plane_covariances_against_differences(rng):
    hint = np.array([0.0, 0.0, -1.0])
    for _ in range(50):
        xa, xb = random_location(rng), random_location(rng)
        ca, cb = random_covariance(rng, 1e-3, 1e-3), random_covariance(rng, 1e-3, 1e-3)

        def pair(a, c_a, b, c_b):
            return sp.frame_from_point_pair(a, c_a, b, c_b, x_axis_hint=hint)

        got, expected = _propagation_matches_differences(pair, [xa, xb], [ca, cb])
        np.testing.assert_allclose(got, expected, atol=1e-10)
        x1, x2 = random_location(rng), random_location(rng)
        c1, c2 = random_covariance(rng, 1e-3, 1e-2), random_covariance(rng, 1e-3, 1e-2)
        got, expected = _propagation_matches_differences(sp.plane_from_frames, [x1, x2], [c1, c2])
        np.testing.assert_allclose(got, expected, atol=1e-10)


def test_vertex_covariance_against_differences(rng):
    for _ in range(50):
        v = rng.uniform(-1, 1, 3)
        feats = []
        for kind in (sp.EDGE, sp.EDGE, sp.PLANE):
            x = random_location(rng)
            r = sp.angles_to_rotation(x[3:])
            axis = r[:, 0] if kind == sp.EDGE else r[:, 2]
            along = rng.uniform(-0.3, 0.3) if kind == sp.EDGE else 0.0
            x[:3] = v + along * axis
            feats.append((kind, x, random_covariance(rng, 1e-3, 1e-3)))
        x_v, cov_v = sp.vertex_from_features(feats)
        np.testing.assert_allclose(x_v[:3], v, atol=1e-9)

        def vertex(*xs, feats=feats):
            return sp.vertex_from_features(
                [(k, x, c) for (k, _, c), x in zip(feats, xs, strict=True)])[0]

        expected = np.zeros((3, 3))
        xs = [f[1] for f in feats]
        for i, (_, _, c) in enumerate(feats):
            g = numeric_differential_jacobian(vertex, xs, i)[:3]
            expected += g @ c @ g.T
        np.testing.assert_allclose(cov_v[:3, :3], expected, atol=1e-10)


@pytest.mark.parametrize("name", ["angle_between_planes", "angle_between_edges",
                                  "distance_between_parallel_planes",
                                  "distance_between_parallel_edges"])
def test_constraint_variances_against_differences(rng, name):
    func = getattr(sp, name)
    for _ in range(50):
        x1 = random_location(rng)
        x2 = random_location(rng) if "angle" in name else sp.oplus(
            x1, np.array([*rng.uniform(-0.5, 0.5, 3), 0.0, 0.0, 0.0]))
        if "distance" in name:  # nearly parallel
            x2 = sp.oplus(x2, np.array([0, 0, 0, *rng.normal(0, 0.01, 3)]))
        c1, c2 = random_covariance(rng, 1e-3, 1e-3), random_covariance(rng, 1e-3, 1e-3)
        got = func(x1, c1, x2, c2)
        args = (x1, c1, x2, c2)

        def value_by(index, e, args=args):
            moved = list(args)
            moved[index] = sp.oplus(args[index], e)
            return func(*moved).value

        g1 = numeric_jacobian(lambda e, f=value_by: f(0, e), np.zeros(6))
        g2 = numeric_jacobian(lambda e, f=value_by: f(2, e), np.zeros(6))
        assert np.isclose(got.variance, g1 @ c1 @ g1 + g2 @ c2 @ g2, rtol=1e-5, atol=1e-14)


# --- propagated covariances against Monte Carlo -----------------------------------------------

def _assert_consistent(errors, cov, components=None, dof=None):
    dof = dof or (len(components) if components is not None else 6)
    nees = mean_nees(errors, cov, components)
    low, high = nees_bounds(len(errors), dof)
    assert low <= nees <= high, f"mean NEES {nees:.3f} outside [{low:.3f}, {high:.3f}]"
    return nees


def test_oplus_covariance_monte_carlo(rng):
    x1, x2 = random_location(rng), random_location(rng, reach=0.5)
    c1 = random_covariance(rng, ROBOT_POS_STD, ROBOT_ROT_STD)
    c2 = random_covariance(rng, ROBOT_POS_STD, ROBOT_ROT_STD)
    e1 = sample_differentials(rng, c1, SAMPLES)
    e2 = sample_differentials(rng, c2, SAMPLES)
    x3 = sp.oplus(x1, x2)
    samples = sp.oplus(sp.oplus(x1, e1), sp.oplus(x2, e2))
    j = sp.differential_jacobian(x2)
    _assert_consistent(differential(x3, samples), j @ c1 @ j.T + c2)
    # and in location-vector form, with the analytic J1(+), J2(+) (Smith, Self & Cheeseman)
    s1 = random_covariance(rng, ROBOT_POS_STD, ROBOT_ROT_STD)
    s2 = random_covariance(rng, ROBOT_POS_STD, ROBOT_ROT_STD)
    a = sp.oplus(x1 + sample_differentials(rng, s1, SAMPLES),
                 x2 + sample_differentials(rng, s2, SAMPLES))
    j1, j2 = sp.j1_oplus(x1, x2), sp.j2_oplus(x1, x2)
    _assert_consistent(location_difference(a, x3), j1 @ s1 @ j1.T + j2 @ s2 @ j2.T)


def _sensor_mount():
    """RF-like mount: 3 cm to the side of the tool axis, looking along the tool z."""
    return np.array([0.03, 0.0, 0.1, 0.0, -np.pi / 2, 0.0])


def test_sensor_point_monte_carlo(rng):
    x_robot = np.array([0.5, 0.1, 0.4, np.pi, 0.0, 0.3])       # tool pointing down
    mount, d = _sensor_mount(), 0.05
    x_hat, cov = sp.sensor_point(x_robot, robot_cov(), mount, d, RANGE_STD**2)
    e_r = sample_differentials(rng, robot_cov(), SAMPLES)
    noise = rng.normal(0, RANGE_STD, SAMPLES)
    along = np.zeros((SAMPLES, 6))
    along[:, 0] = d - noise
    truth = sp.oplus(sp.oplus(sp.oplus(x_robot, e_r), mount), along)
    _assert_consistent(differential(x_hat, truth), cov)


def test_edge_monte_carlo(rng):
    x_robot = np.array([0.5, 0.1, 0.4, np.pi, 0.0, 0.3])
    p1, c1 = sp.sensor_point(x_robot, robot_cov(), _sensor_mount(), 0.05, RANGE_STD**2)
    x_robot2 = sp.oplus(x_robot, np.array([0.0, 0.12, 0.01, 0, 0, 0]))
    p2, c2 = sp.sensor_point(x_robot2, robot_cov(), _sensor_mount(), 0.05, RANGE_STD**2)
    x_edge, cov_edge = sp.edge_from_points(p1, c1, p2, c2)
    e1 = sample_differentials(rng, c1, SAMPLES)
    e2 = sample_differentials(rng, c2, SAMPLES)
    s1, s2 = sp.oplus(p1, e1), sp.oplus(p2, e2)
    truth = np.array([sp.edge_from_points(a, c1, b, c2)[0] for a, b in zip(s1, s2,
                                                                          strict=True)])
    _assert_consistent(differential(x_edge, truth), cov_edge, components=[0, 1, 2, 4, 5])


def _sensed_plane(x_robot, ranges, mounts, range_var):
    """F1 from two readings at one pose: the pair in R, then eq. (7) once."""
    (xa, ca), (xb, cb) = (sp.sensor_point(np.zeros(6), np.zeros((6, 6)), m, d, range_var)
                          for m, d in zip(mounts, ranges, strict=True))
    x_rf, c_rf = sp.frame_from_point_pair(xa, ca, xb, cb, x_axis_hint=[0.0, 0.0, 1.0])
    return sp.sensed_frame(x_robot, robot_cov(), x_rf, c_rf)


def _ranges_to_plane(x_robot_true, mounts, plane_point, plane_normal):
    ranges = []
    for m in mounts:
        s = sp.oplus(x_robot_true, m)
        origin, beam = s[:3], sp.angles_to_rotation(s[3:])[:, 0]
        ranges.append(float((plane_point - origin) @ plane_normal / (beam @ plane_normal)))
    return ranges


#: Fig. 3's case: the frontal pair's mounts (RF, LF), a tilted face, the two poses (a
#: quarter turn about the tool z between them) after the compliant approach.
FIG3_MOUNTS = [np.array([0.0, -0.03, 0.1, 0.0, -np.pi / 2, 0.0]),
               np.array([0.0, 0.03, 0.1, 0.0, -np.pi / 2, 0.0])]
FIG3_PLANE = np.array([0.5, 0.1, 0.05, 0.05, -0.03, 0.4])


@pytest.fixture(scope="module")
def fig3_errors():
    """1000 draws of Fig. 3's plane, end to end (the robot's positioning error at each
    pose, the readings' noise): the truth seen from each estimate in its bound components
    (dz, dpsi, dtheta), made once for the tests of both covariances."""
    rng = np.random.default_rng(zlib.crc32(b"fig3"))
    plane_point, normal = FIG3_PLANE[:3], sp.angles_to_rotation(FIG3_PLANE[3:])[:, 2]
    pose1 = sp.oplus(FIG3_PLANE, [0.0, 0.0, 0.15, np.pi, 0.0, 0.2])
    pose2 = sp.oplus(pose1, sp.QUARTER_TURN_Z)
    errors = []
    for _ in range(1000):
        frames = []
        for pose in (pose1, pose2):
            true_pose = sp.oplus(pose, sample_differentials(rng, robot_cov(), 1)[0])
            ranges = np.array(_ranges_to_plane(true_pose, FIG3_MOUNTS, plane_point, normal))
            ranges += rng.normal(0, RANGE_STD, 2)
            frames.append(_sensed_plane(pose, ranges, FIG3_MOUNTS, RANGE_STD**2))
        (y1, d1), (y2, d2) = frames
        est, _ = sp.plane_from_frames(y1, d1, y2, d2, outward=[0, 0, 1])
        r = sp.angles_to_rotation(est[3:])
        n_est = r[:, 2]
        dz = -(est[:3] - plane_point) @ normal / (n_est @ normal)
        n_local = r.T @ normal
        errors.append([0, 0, dz, -np.arcsin(n_local[1]), np.arcsin(n_local[0]), 0])
    return (pose1, pose2), np.array(errors)


@pytest.mark.parametrize("paper", [False, True])
def test_plane_from_sensing_monte_carlo(fig3_errors, paper):
    """Fig. 3 end to end: two poses, a quarter turn about the tool z between them. The
    covariance of the plane estimate is consistent with the errors of 1000 draws (mean
    NEES within its chi-square bounds); the paper's form is not."""
    (pose1, pose2), errors = fig3_errors
    plane_point, normal = FIG3_PLANE[:3], sp.angles_to_rotation(FIG3_PLANE[3:])[:, 2]
    nominal = []
    for pose in (pose1, pose2):
        nominal.append(_sensed_plane(pose, _ranges_to_plane(pose, FIG3_MOUNTS, plane_point,
                                                            normal),
                                     FIG3_MOUNTS, RANGE_STD**2))
    (x1, c1), (x2, c2) = nominal
    x_s, cov_s = sp.plane_from_frames(x1, c1, x2, c2, outward=[0, 0, 1],
                                      paper_covariance=paper)
    np.testing.assert_allclose(sp.angles_to_rotation(x_s[3:])[:, 2], normal, atol=1e-9)
    assert abs((x_s[:3] - plane_point) @ normal) < 1e-9
    low, high = nees_bounds(len(errors), 3)
    nees = mean_nees(errors, cov_s, [2, 3, 4])
    if paper:
        assert not low <= nees <= high, "the paper's form was expected to be inconsistent"
    else:
        assert low <= nees <= high, f"mean NEES {nees:.3f} outside [{low:.3f}, {high:.3f}]"


def test_plane_from_frames_monte_carlo(rng):
    x1 = np.array([0.5, 0.1, 0.05, 0.0, np.pi / 2 - 0.3, 0.2])
    x2 = sp.oplus(sp.oplus(x1, np.array([0, 0, 0, 0.3, 0, 0])), [0, 0, 0, 0, 0, 1.4])
    c1 = random_covariance(rng, ROBOT_POS_STD, ROBOT_ROT_STD)
    c2 = random_covariance(rng, ROBOT_POS_STD, ROBOT_ROT_STD)
    x_s, cov_s = sp.plane_from_frames(x1, c1, x2, c2)
    s1 = sp.oplus(x1, sample_differentials(rng, c1, SAMPLES))
    s2 = sp.oplus(x2, sample_differentials(rng, c2, SAMPLES))
    x12 = sp.oplus(sp.ominus(s1), s2)
    truth = sp.oplus(sp.oplus(s1, sp.QUARTER_TURN_Z), x12)
    truth[:, :3] = s1[:, :3]                  # origin at F1's
    _assert_consistent(differential(x_s, truth), cov_s)


def test_vertex_monte_carlo(rng):
    v = np.array([0.4, 0.2, 0.1])
    e1 = np.array([*v, 0.0, 0.0, 0.0])                            # along world x
    e2 = np.array([*(v - [0, 0.05, 0]), 0.0, 0.0, np.pi / 2])     # along world y
    plane = np.array([*(v + [0.03, 0.02, 0]), 0.0, 0.0, 0.0])     # z up
    feats = [(sp.EDGE, e1, random_covariance(rng, 1e-3, 3e-3)),
             (sp.EDGE, e2, random_covariance(rng, 1e-3, 3e-3)),
             (sp.PLANE, plane, random_covariance(rng, 1e-3, 3e-3))]
    x_v, cov_v = sp.vertex_from_features(feats)
    np.testing.assert_allclose(x_v[:3], v, atol=1e-12)
    errs = []
    draws = [sp.oplus(x, sample_differentials(rng, c, SAMPLES)) for _, x, c in feats]
    for i in range(SAMPLES):
        est, _ = sp.vertex_from_features(
            [(k, d[i], c) for (k, _, c), d in zip(feats, draws, strict=True)])
        errs.append(est[:3] - x_v[:3])
    errs = np.hstack([np.array(errs), np.zeros((SAMPLES, 3))])
    _assert_consistent(errs, cov_v, components=[0, 1, 2])


def test_ekf_fusion_is_consistent_and_shrinks(rng):
    truth = np.array([0.5, 0.1, 0.05, 0.02, -0.01, 0.7])               # a plane
    c_prev = random_covariance(rng, 2e-3, 5e-3)
    c_obs = random_covariance(rng, 1e-3, 2e-3)
    b = sp.binding_matrix(sp.PLANE)
    errors, covs = [], []
    for _ in range(2000):
        x_prev = sp.oplus(truth, sample_differentials(rng, c_prev, 1)[0])
        x_obs = sp.oplus(truth, sample_differentials(rng, c_obs, 1)[0])
        # free components of the observation are arbitrary: slide it within the plane
        x_obs = sp.oplus(x_obs, np.array([0.01, -0.02, 0, 0, 0, 0.4]))
        fused = sp.ekf_fuse(sp.PLANE, x_prev, c_prev, x_obs, c_obs)
        covs.append(b @ fused.cov @ b.T)
        e = differential(fused.x, truth)
        # truth seen in the fused frame, bound components
        errors.append(b @ e)
    mean_cov = np.mean(covs, axis=0)
    assert np.all(np.diag(mean_cov) < np.diag(b @ c_prev @ b.T))
    assert np.all(np.diag(mean_cov) < np.diag(b @ c_obs @ b.T))
    nees = np.mean([e @ np.linalg.inv(c) @ e for e, c in zip(errors, covs, strict=True)])
    low, high = nees_bounds(len(errors), 3)
    assert low <= nees <= high, f"mean NEES {nees:.3f} outside [{low:.3f}, {high:.3f}]"


def test_ekf_mahalanobis_flags_a_different_feature(rng):
    x = np.array([0.5, 0.1, 0.05, 0.0, 0.0, 0.0])
    c = np.diag([1e-6] * 3 + [1e-5] * 3)
    same = sp.ekf_fuse(sp.PLANE, x, c, sp.oplus(x, [0.02, 0.03, 1e-4, 0, 0, 0.5]), c)
    other = sp.ekf_fuse(sp.PLANE, x, c, sp.oplus(x, [0, 0, 0.02, 0, 0, 0]), c)
    assert same.mahalanobis2 < 11.3 < other.mahalanobis2     # chi2(3) at 99%


def test_ekf_turns_an_edge_observed_the_other_way(rng):
    x = np.array([0.5, 0.1, 0.05, 0.0, 0.1, 0.3])
    c = np.diag([1e-6] * 3 + [1e-5] * 3)
    flipped = sp.symmetric_alternative(sp.EDGE, sp.oplus(x, [0.05, 0, 0, 0, 0, 0]))
    fused = sp.ekf_fuse(sp.EDGE, x, c, flipped, c)
    assert fused.mahalanobis2 < 1e-9
    np.testing.assert_allclose(fused.x[4:], x[4:], atol=1e-9)


@pytest.mark.parametrize("name", ["edge_length", "angle_between_planes",
                                  "distance_between_parallel_planes"])
def test_constraint_variances_monte_carlo(rng, name):
    func = getattr(sp, name)
    x1 = np.array([0.5, 0.1, 0.05, 0.02, -0.01, 0.7])
    if name == "edge_length":
        x2 = sp.oplus(x1, [0.12, 0, 0, 0, 0, 0])
    elif name == "angle_between_planes":
        x2 = sp.oplus(x1, [0.05, 0, -0.05, 0, np.pi / 2, 0])
    else:
        x2 = sp.oplus(x1, [0.03, 0.02, 0.08, 0.0, 0.0, 1.0])
    c1, c2 = random_covariance(rng, 1e-3, 2e-3), random_covariance(rng, 1e-3, 2e-3)
    nominal = func(x1, c1, x2, c2)
    s1 = sp.oplus(x1, sample_differentials(rng, c1, SAMPLES))
    s2 = sp.oplus(x2, sample_differentials(rng, c2, SAMPLES))
    values = np.array([func(a, c1, b, c2).value for a, b in zip(s1, s2, strict=True)])
    nees = np.mean((values - nominal.value) ** 2) / nominal.variance
    low, high = nees_bounds(SAMPLES, 1)
    assert low <= nees <= high, f"mean NEES {nees:.3f} outside [{low:.3f}, {high:.3f}]"


def test_partial_edge_is_a_lower_bound():
    x1, x2 = np.zeros(6), np.array([0.1, 0, 0, 0, 0, 0])
    c = np.eye(6) * 1e-6
    assert not sp.edge_length(x1, c, x2, c).lower_bound
    partial = sp.edge_length(x1, c, x2, c, whole_edge=False)
    assert partial.lower_bound and np.isclose(partial.value, 0.1)


def test_first_order_breaks_down_as_rotational_noise_grows(rng):
    """Consistent at the cell's noise, not at tens of degrees (docs/spmodel.md)."""
    x_robot = np.array([0.5, 0.1, 0.4, np.pi, 0.0, 0.3])
    reach = np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])        # a lever of 0.5 m

    def nees_at(rot_std):
        c = np.diag([ROBOT_POS_STD**2] * 3 + [rot_std**2] * 3)
        x_hat, cov = sp.sensed_frame(x_robot, c, reach, np.zeros((6, 6)))
        e = sample_differentials(rng, c, SAMPLES)
        truth = sp.oplus(sp.oplus(x_robot, e), reach)
        return mean_nees(differential(x_hat, truth), cov)

    low, high = nees_bounds(SAMPLES, 6)
    assert low <= nees_at(ROBOT_ROT_STD) <= high
    assert not low <= nees_at(0.3) <= high


# --- exact data ----------------------------------------------------------------------------

def test_edge_from_exact_points_is_the_true_frame():
    p1, direction = np.array([0.3, -0.2, 0.1]), np.array([1.0, 2.0, -0.5])
    direction /= np.linalg.norm(direction)
    p2 = p1 + 0.15 * direction
    c = np.eye(6) * 1e-8
    x_e, cov = sp.edge_from_points(np.r_[p1, 0, 0, 0], c, np.r_[p2, 0, 0, 0], c)
    np.testing.assert_allclose(x_e[:3], p1, atol=1e-15)
    assert x_e[3] == 0.0
    np.testing.assert_allclose(sp.angles_to_rotation(x_e[3:])[:, 0], direction, atol=1e-12)
    assert np.allclose(cov, cov.T) and np.all(np.linalg.eigvalsh(cov) > -1e-20)


def test_farther_points_give_a_smaller_edge_uncertainty():
    c = np.diag([1e-6] * 3 + [0] * 3)
    stds = []
    for length in (0.02, 0.05, 0.2):
        _, cov = sp.edge_from_points(np.zeros(6), c, np.array([length, 0, 0, 0, 0, 0]), c)
        stds.append(np.sqrt(cov[5, 5]))
    assert stds[0] > stds[1] > stds[2]


# --- bad input -----------------------------------------------------------------------------

GOOD_X, GOOD_C = np.zeros(6), np.eye(6) * 1e-6


PITCH_90 = "has a pitch of +-90 deg, where the yaw-pitch-roll angles are singular"
NOT_PARALLEL = "are not parallel (28.65 deg apart, tolerance 5.00 deg)"    # 0.5 rad apart


def _refused(call, message):
    """``call()`` raises ValueError with exactly ``message`` (not merely containing it)."""
    with pytest.raises(ValueError) as info:
        call()
    assert str(info.value) == message


@pytest.mark.parametrize(("call", "message"), [
    (lambda: sp.oplus(np.zeros(5), GOOD_X), "x1 must have shape (..., 6), got (5,)"),
    (lambda: sp.oplus(GOOD_X, [0, 0, np.nan, 0, 0, 0]),
     "x2 has a NaN or infinite value: [ 0.  0. nan  0.  0.  0.]"),
    (lambda: sp.edge_from_points(GOOD_X, np.eye(5), GOOD_X, GOOD_C),
     "cov1 must have shape (6, 6), got (5, 5)"),
    (lambda: sp.edge_from_points(GOOD_X, np.diag([1, -1, 1, 1, 1, 1.0]), [1, 0, 0, 0, 0, 0],
                                 GOOD_C), "cov1 is not positive semi-definite (smallest "
                                          "eigenvalue -1)"),
    (lambda: sp.edge_from_points(GOOD_X, GOOD_C + np.triu(np.ones((6, 6)), 1) * 1e-3,
                                 [1, 0, 0, 0, 0, 0], GOOD_C),
     "cov1 is not symmetric (largest |C - C^T| = 0.001)"),
    (lambda: sp.j2_oplus(GOOD_X, [0, 0, 0, 0, np.pi / 2, 0]), f"x2 {PITCH_90}"),
    (lambda: sp.j_ominus([0, 0, 0, 0, -np.pi / 2, 0]), f"x {PITCH_90}"),
    (lambda: sp.edge_from_points(GOOD_X, GOOD_C, GOOD_X, GOOD_C),
     "the two points of the edge coincide"),
    (lambda: sp.edge_from_points(GOOD_X, GOOD_C, [0, 0, 1, 0, 0, 0], GOOD_C),
     "the edge is vertical: its pitch is +-90 deg, where the angles of eq. (8) are singular"),
    (lambda: sp.frame_from_point_pair(GOOD_X, GOOD_C, GOOD_X, GOOD_C),
     "the two points of the pair coincide"),
    (lambda: sp.frame_from_point_pair(GOOD_X, GOOD_C, [0, 0, 1, 0, 0, 0], GOOD_C,
                                      x_axis_hint=[0.0, 0.0, -2.0]),
     "the x axis hint is parallel to the line between the points"),
    (lambda: sp.plane_from_frames(GOOD_X, GOOD_C, [1, 0, 0, 0, 0, 0], GOOD_C),
     "the z axes of F1 and F2 are parallel: they do not span a plane"),
    (lambda: sp.distance_between_parallel_planes(GOOD_X, GOOD_C, [0, 0, 1, 0.5, 0, 0],
                                                 GOOD_C), f"the planes {NOT_PARALLEL}"),
    (lambda: sp.distance_between_parallel_edges(GOOD_X, GOOD_C, [0, 1, 0, 0, 0, 0.5],
                                                GOOD_C), f"the edges {NOT_PARALLEL}"),
    (lambda: sp.distance_between_parallel_edges(GOOD_X, GOOD_C, [1, 0, 0, 0, 0, 0],
                                                GOOD_C), "the edges lie on one line: their "
                                                         "distance is 0"),
    (lambda: sp.edge_length(GOOD_X, GOOD_C, GOOD_X, GOOD_C),
     "the two points of the edge coincide"),
    (lambda: sp.sensor_point(GOOD_X, GOOD_C, GOOD_X, -0.01, 1e-6),
     "distance must be > 0, got -0.01"),
    (lambda: sp.sensor_point(GOOD_X, GOOD_C, GOOD_X, 0.0, 1e-6), "distance must be > 0, got 0.0"),
    (lambda: sp.sensor_point(GOOD_X, GOOD_C, GOOD_X, np.nan, 1e-6),
     "distance is nan, not a finite number"),
    (lambda: sp.sensor_point(GOOD_X, GOOD_C, GOOD_X, 0.05, -1.0),
     "distance_var must be >= 0, got -1.0"),
    (lambda: sp.sensor_point(GOOD_X, GOOD_C, GOOD_X, 0.05, np.inf),
     "distance_var is inf, not a finite number"),
    (lambda: sp.sensor_point(GOOD_X, GOOD_C, GOOD_X, 0.05, 1e-6, lateral_var=-1e-9),
     "lateral_var must be >= 0, got -1e-09"),
    (lambda: sp.sensor_point(GOOD_X, GOOD_C, GOOD_X, 0.05, 1e-6, lateral_var=-np.inf),
     "lateral_var is -inf, not a finite number"),
    (lambda: sp.from_pose_with_covariance([0, 0, 0], [0, 0, 0, 2.0], np.eye(6)),
     "quaternion [0. 0. 0. 2.] is not a unit quaternion (norm 2)"),
    (lambda: sp.binding_matrix(7), "unknown feature kind 7 (VERTEX=0, EDGE=1, PLANE=2)"),
    (lambda: sp.symmetric_alternative(sp.PLANE, GOOD_X),
     "a plane has no symmetry of its frame here"),
    (lambda: sp.symmetric_alternative(7, GOOD_X), "a 7 has no symmetry of its frame here"),
    (lambda: sp.vertex_from_features([(sp.EDGE, GOOD_X, GOOD_C)]),
     "a vertex needs at least two features, got 1"),
    (lambda: sp.vertex_from_features([(sp.EDGE, GOOD_X, GOOD_C), (sp.EDGE, GOOD_X, GOOD_C)]),
     "the features do not meet in a single point (they are parallel)"),
    (lambda: sp.vertex_from_features([(sp.VERTEX, GOOD_X, GOOD_C), (sp.EDGE, GOOD_X, GOOD_C)]),
     "feature 0: a vertex is computed from edges and planes, not a vertex"),
    (lambda: sp.vertex_from_features([(sp.EDGE, GOOD_X, GOOD_C), (7, GOOD_X, GOOD_C)]),
     "feature 1: a vertex is computed from edges and planes, not a 7"),
    (lambda: sp.vertex_from_features([(sp.EDGE, GOOD_X, GOOD_C), (sp.PLANE, GOOD_X)]),
     "feature 1 must be (kind, x, cov)"),
    (lambda: sp.ekf_fuse(sp.PLANE, GOOD_X, GOOD_C, [0, 0, 0, np.pi, 0, 0], GOOD_C),
     "the planes face opposite ways: they are not the same plane"),
    (lambda: sp.ekf_fuse(sp.VERTEX, GOOD_X, GOOD_C, [0, 0, 0, 0, np.pi / 2, 0], GOOD_C),
     "the observation is turned 90 deg from the previous estimate: not the same feature"),
    (lambda: sp.ekf_fuse(sp.PLANE, GOOD_X, np.zeros((6, 6)), GOOD_X, np.zeros((6, 6))),
     "the innovation covariance is singular: both estimates are exact in a bound component"),
    (lambda: sp.nees(sp.EDGE, GOOD_X, np.diag([1e-6, 1e-6, 0, 1e-6, 1e-6, 1e-6]), GOOD_X),
     "the bound block of cov_est is singular"),
])
def test_bad_input_is_refused_with_a_message(call, message):
    _refused(call, message)


@pytest.mark.parametrize("scale", [1e-12, 1e-8, 1.0, 1e6])
def test_covariance_checks_are_relative_to_the_matrix_at_any_scale(scale):
    good = scale * np.diag([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    np.testing.assert_array_equal(sp.check_covariance(good), good)
    negative = good.copy()
    negative[2, 2] = -0.09 * scale                  # 1e-8 m^2 entries, a -9e-10 variance
    with pytest.raises(ValueError, match="not positive semi-definite"):
        sp.check_covariance(negative)
    skewed = good.copy()
    skewed[0, 1] = 1e-6 * scale                     # asymmetric by 1e-6 of the largest
    with pytest.raises(ValueError, match="not symmetric"):
        sp.check_covariance(skewed)
    rounding = good.copy()
    rounding[0, 1] = rounding[1, 0] = 0.0
    rounding[3, 3] = -1e-12 * scale                 # rounding, far inside the tolerance
    sp.check_covariance(rounding)


def test_the_zero_covariance_is_positive_semi_definite():
    np.testing.assert_array_equal(sp.check_covariance(np.zeros((6, 6))), np.zeros((6, 6)))
    with pytest.raises(ValueError, match="not positive semi-definite"):
        sp.check_covariance(np.diag([0.0, 0, 0, 0, 0, -1e-300]))


# Each argument refused by its own name: (function, leading arguments, its checked arguments).
_GOOD_ARGS = {
    "x": GOOD_X, "x1": GOOD_X, "x2": [0.1, 0.02, 0, 0, 0.3, 0], "x_a": GOOD_X,
    "x_b": [0, 0, 0.1, 0, 0, 0], "x_robot": GOOD_X, "x_in_robot": GOOD_X, "x_mount": GOOD_X,
    "x_prev": GOOD_X, "x_obs": GOOD_X, "x_est": GOOD_X, "x_true": GOOD_X,
    "position": np.zeros(3), "quaternion": [0, 0, 0, 1.0], "x_axis_hint": [1.0, 0, 0],
    "outward": [0, 0, 1.0], "distance": 0.05, "distance_var": 1e-6,
}
_SIGNATURES = {
    "location_to_matrix": ((), ["x"]), "oplus": ((), ["x1", "x2"]), "ominus": ((), ["x"]),
    "j1_oplus": ((), ["x1", "x2"]), "j2_oplus": ((), ["x1", "x2"]), "j_ominus": ((), ["x"]),
    "differential_jacobian": ((), ["x"]), "to_pose_with_covariance": ((), ["x", "cov"]),
    "from_pose_with_covariance": ((), ["position", "quaternion", "ros_covariance"]),
    "sensed_frame": ((), ["x_robot", "cov_robot", "x_in_robot", "cov_in_robot"]),
    "sensor_point": ((), ["x_robot", "cov_robot", "x_mount", "distance", "distance_var"]),
    "edge_from_points": ((), ["x1", "cov1", "x2", "cov2"]),
    "frame_from_point_pair": ((), ["x_a", "cov_a", "x_b", "cov_b", "x_axis_hint"]),
    "plane_from_frames": ((), ["x1", "cov1", "x2", "cov2", "outward"]),
    "symmetric_alternative": ((sp.EDGE,), ["x"]),
    "ekf_fuse": ((sp.VERTEX,), ["x_prev", "cov_prev", "x_obs", "cov_obs"]),
    "bound_error": ((sp.PLANE,), ["x_est", "x_true"]),
    "nees": ((sp.VERTEX,), ["x_est", "cov_est", "x_true"]),
    **{name: ((), ["x1", "cov1", "x2", "cov2"]) for name in (
        "edge_length", "angle_between_planes", "angle_between_edges",
        "distance_between_parallel_planes", "distance_between_parallel_edges")},
}
_BATCH = {"location_to_matrix", "oplus", "ominus", "j1_oplus", "j2_oplus", "j_ominus"}


@pytest.mark.parametrize(("name", "arg"), [
    (n, a) for n, (_, args) in _SIGNATURES.items() for a in args
    if a not in ("distance", "distance_var")])
def test_a_wrong_shape_is_refused_naming_the_argument(name, arg):
    leading, args = _SIGNATURES[name]
    values = [_GOOD_ARGS.get(a, GOOD_C) for a in args]
    wrong = np.zeros((5, 5)) if arg.startswith("cov") or arg == "ros_covariance" else np.zeros(2)
    values[args.index(arg)] = wrong
    if arg.startswith("cov") or arg == "ros_covariance":
        expected = "(6, 6)"
    elif arg in ("position", "x_axis_hint", "outward"):
        expected = "(3,)"
    elif arg == "quaternion":
        expected = "(4,)"
    else:
        expected = "(..., 6)" if name in _BATCH else "(6,)"
    _refused(lambda: getattr(sp, name)(*leading, *values),
             f"{arg} must have shape {expected}, got {wrong.shape}")


# --- the checks themselves: defaults, forms, limits ------------------------------------------

def test_check_array_returns_floats_and_names_the_expected_shape():
    checked = sp.check_array([1, 2, 3], (3,), "v")
    assert checked.dtype == np.float64 and checked.tolist() == [1.0, 2.0, 3.0]
    assert sp.check_location([0, 0, 0, 0, 0, 1]).dtype == np.float64
    _refused(lambda: sp.check_array(np.zeros((2, 3)), (3,), "v"),       # batch is off by default
             "v must have shape (3,), got (2, 3)")
    _refused(lambda: sp.check_array(np.zeros((2, 3)), (4, 3), "m", batch=True),
             "m must have shape (..., 4, 3), got (2, 3)")
    assert sp.check_array(np.zeros((5, 4, 3)), (4, 3), "m", batch=True).shape == (5, 4, 3)
    _refused(lambda: sp.check_array([1.0, np.inf], (2,), "v"),
             "v has a NaN or infinite value: [ 1. inf]")


def test_check_location_and_check_covariance_defaults():
    _refused(lambda: sp.check_location(np.zeros(5)), "location must have shape (6,), got (5,)")
    _refused(lambda: sp.check_location(np.zeros((2, 6))),
             "location must have shape (6,), got (2, 6)")
    assert sp.check_location(np.zeros((2, 6)), batch=True).shape == (2, 6)
    _refused(lambda: sp.check_covariance(np.eye(5)),
             "covariance must have shape (6, 6), got (5, 5)")
    # a 1 x 1 matrix is still checked (not taken for the empty one); the empty one passes
    _refused(lambda: sp.check_covariance([[-1.0]], size=1),
             "covariance is not positive semi-definite (smallest eigenvalue -1)")
    assert sp.check_covariance([[4.0]], size=1).tolist() == [[4.0]]
    assert sp.check_covariance(np.zeros((0, 0)), size=0).shape == (0, 0)


def test_covariance_tolerances_hold_exactly_at_their_limit():
    # tolerance = 1e-9 * max|C| = 1e-9 with a largest entry of 1 (products exact here)
    at_limit = np.eye(6)
    at_limit[0, 1] = 1e-9                       # |C - C^T| exactly the tolerance: accepted
    np.testing.assert_array_equal(sp.check_covariance(at_limit)[0, 1], 0.5e-9)
    negative = np.diag([1.0, 1, 1, 1, 1, -1e-9])    # eigenvalue exactly -tolerance: accepted
    assert sp.check_covariance(negative)[5, 5] == -1e-9
    over = np.diag([1.0, 1, 1, 1, 1, -np.nextafter(1e-9, 1.0)])
    _refused(lambda: sp.check_covariance(over, "c"),
             "c is not positive semi-definite (smallest eigenvalue -1e-09)")


def test_a_pitch_exactly_at_the_singular_threshold_is_accepted(monkeypatch):
    """|cos(pitch)| below SINGULAR_COS is singular; at it, not. The threshold is moved to the
    |cos| of a chosen pitch (no float pitch has |cos| exactly 1e-6)."""
    import april_spmodel.validation as validation
    x = np.array([0.0, 0, 0, 0, 1.2, 0])
    monkeypatch.setattr(validation, "SINGULAR_COS", abs(float(np.cos(x[4]))))
    validation.check_not_singular(x, "x")                          # exactly at: accepted
    monkeypatch.setattr(validation, "SINGULAR_COS", np.nextafter(abs(np.cos(x[4])), 1.0))
    _refused(lambda: validation.check_not_singular(x, "x"), f"x {PITCH_90}")
    _refused(lambda: validation.check_not_singular(np.stack([GOOD_X, x]), "xs"), f"xs {PITCH_90}")


# --- rotations: every branch of the quaternion, the lock's limit ----------------------------

@pytest.mark.parametrize("axis", [[1.0, 0.2, -0.1], [0.1, -1.0, 0.2], [-0.2, 0.1, 1.0],
                                  [-1.0, 0.3, 0.2], [0.3, 0.4, 0.5], [1e-6, 1.0, 0.0],
                                  [1.0, 1e-6, 1.0]])
@pytest.mark.parametrize("angle", [0.4, 2.9, -2.9])
def test_quaternion_of_each_branch_is_the_half_angle_form(axis, angle):
    # (sin(a/2) u, cos(a/2)) with qw >= 0; a turn of 2.9 rad has a negative trace, so the
    # largest diagonal entry picks the branch (x, y or z by the axis's largest component).
    # With a component of 1e-6 only that branch is precise: another one divides by 4e-6.
    u = np.array(axis) / np.linalg.norm(axis)
    r = sp.rotation_vector_to_matrix(angle * u)
    q = sp.rotation_to_quaternion(r)
    expected = np.r_[np.sin(angle / 2) * u, np.cos(angle / 2)]
    np.testing.assert_allclose(q, expected, atol=1e-14)   # roundings of entries <= 1
    np.testing.assert_allclose(sp.quaternion_to_rotation(q), r, atol=1e-14)


@pytest.mark.parametrize("axis", range(3))
def test_quaternion_of_a_half_turn_about_each_axis(axis):
    r = sp.rotation_vector_to_matrix(np.pi * np.eye(3)[axis])
    q = sp.rotation_to_quaternion(r)
    # qw = 0: q and -q are the same half turn; either is a unit quaternion of it
    np.testing.assert_allclose(np.abs(q), np.r_[np.eye(3)[axis], 0.0], atol=1e-15)


def test_quaternion_of_a_drifted_matrix_is_unit():
    """A rotation matrix a little off orthonormal (1e-6) still gives a unit quaternion."""
    r = sp.angles_to_rotation([0.3, -0.2, 0.5]) * (1.0 + 1e-6)
    for m in (r, sp.rotation_vector_to_matrix([2.8, 0.3, 0.1]) * (1.0 + 1e-6)):
        assert abs(np.linalg.norm(sp.rotation_to_quaternion(m)) - 1.0) < 1e-15  # 4 ulp


def test_rotation_forms_are_float_for_integer_input():
    np.testing.assert_array_equal(sp.quaternion_to_rotation([1, 0, 0, 0]), np.diag([1, -1, -1]))
    assert sp.quaternion_to_rotation([0, 0, 0, 1]).dtype == np.float64


def test_exp_map_of_its_smallest_turn():
    """|w| = 1e-12 is still a turn (below it, the identity): sin(1e-12) is 1e-12 in float."""
    r = sp.rotation_vector_to_matrix([1e-12, 0, 0])
    assert r[2, 1] == 1e-12 and r[1, 2] == -1e-12
    np.testing.assert_array_equal(sp.rotation_vector_to_matrix([np.nextafter(1e-12, 0), 0, 0]),
                                  np.eye(3))


def test_rotation_to_angles_locks_only_below_its_limit():
    """|cos(pitch)| = hypot(r00, r10) exactly 1e-12 is not locked: psi is read from the
    matrix; just below it, psi is set to 0 and phi carries the rotation."""
    psi, theta = 0.3, np.pi / 2 - 1e-12
    r = sp.angles_to_rotation([psi, theta, 0.0])
    r[0, 0], r[1, 0] = 1e-12, 0.0          # cos(theta) to the last bit (off by < 1e-16)
    np.testing.assert_allclose(sp.rotation_to_angles(r), [psi, theta, 0.0], atol=1e-9)
    r[0, 0] = np.nextafter(1e-12, 0.0)
    np.testing.assert_allclose(sp.rotation_to_angles(r), [0.0, theta, -psi], atol=1e-9)


def test_a_stack_of_rotations_reads_as_each_rotation_alone(rng):
    """The batch forms (here (2, 4, ...)) of angles_to_rotation and rotation_to_angles
    give each element what the one-rotation form gives it: random rotations, one locked
    at pitch 90 deg and the two sides of the lock's limit (psi read, psi 0)."""
    angles = np.column_stack([rng.uniform(-np.pi, np.pi, 8), rng.uniform(-1.5, 1.5, 8),
                              rng.uniform(-np.pi, np.pi, 8)])
    angles[1] = [0.4, np.pi / 2, 0.5]
    rotations = sp.angles_to_rotation(angles.reshape(2, 4, 3))
    assert rotations.shape == (2, 4, 3, 3)
    np.testing.assert_allclose(rotations.reshape(8, 3, 3),
                               [sp.angles_to_rotation(a) for a in angles], atol=1e-15)
    at_limit = sp.angles_to_rotation([0.3, np.pi / 2 - 1e-12, 0.0])
    at_limit[0, 0], at_limit[1, 0] = 1e-12, 0.0
    past_limit = at_limit.copy()
    past_limit[0, 0] = np.nextafter(1e-12, 0.0)
    stack = rotations.reshape(8, 3, 3).copy()
    stack[2], stack[3] = at_limit, past_limit
    read = sp.rotation_to_angles(stack.reshape(2, 4, 3, 3))
    assert read.shape == (2, 4, 3)
    one_by_one = np.array([sp.rotation_to_angles(r) for r in stack])
    np.testing.assert_allclose(read.reshape(8, 3), one_by_one, atol=1e-15)
    np.testing.assert_allclose(one_by_one[2], [0.3, np.pi / 2 - 1e-12, 0.0], atol=1e-9)
    np.testing.assert_allclose(one_by_one[3], [0.0, np.pi / 2 - 1e-12, -0.3], atol=1e-9)
    assert one_by_one[1][0] == 0.0                          # locked: psi 0, phi carries it
    np.testing.assert_allclose(sp.angles_to_rotation(one_by_one[1]), stack[1], atol=1e-12)


# --- locations: which input's singularity each Jacobian refuses -----------------------------

PITCHED = np.array([0.0, 0, 0, 0, np.pi / 2, 0])         # x axis along -z: singular angles


def test_each_jacobian_refuses_the_singular_input_it_differentiates():
    roll_quarter = np.array([0.0, 0, 0, np.pi / 2, 0, 0])   # turns -z to +y: (+) is level
    yaw_quarter = np.array([0.0, 0, 0, 0, 0, np.pi / 2])    # PITCHED (+) it: x axis along y
    # a singular x2 does not matter to d/dx1, nor a singular x1 to d/dx2
    assert np.all(np.isfinite(sp.j1_oplus(roll_quarter, PITCHED)))
    _refused(lambda: sp.j2_oplus(roll_quarter, PITCHED), f"x2 {PITCH_90}")
    assert np.all(np.isfinite(sp.j2_oplus(PITCHED, yaw_quarter)))
    _refused(lambda: sp.j1_oplus(PITCHED, yaw_quarter), f"x1 {PITCH_90}")
    # neither input singular, the composition is
    half = np.array([0.0, 0, 0, 0, np.pi / 4, 0])
    for jacobian in (sp.j1_oplus, sp.j2_oplus):
        _refused(lambda j=jacobian: j(half, half), f"x1 (+) x2 {PITCH_90}")
    # x level, its inverse singular: R = Rz(90) Rx(90) has r02 = 1
    level = np.array([0.0, 0, 0, np.pi / 2, 0, np.pi / 2])
    _refused(lambda: sp.j_ominus(level), f"(-) x {PITCH_90}")
    _refused(lambda: sp.j_ominus(np.stack([GOOD_X, PITCHED])), f"x {PITCH_90}")


def test_jacobians_of_the_identity_are_exact():
    """At x1 = x2 = 0: J1 = J2 = I and J(-) = -I (all first-order maps are the identity)."""
    np.testing.assert_array_equal(sp.j1_oplus(GOOD_X, GOOD_X), np.eye(6))
    np.testing.assert_array_equal(sp.j2_oplus(GOOD_X, GOOD_X), np.eye(6))
    np.testing.assert_array_equal(sp.j_ominus(GOOD_X), -np.eye(6))
    np.testing.assert_array_equal(sp.differential_jacobian(GOOD_X), np.eye(6))
    # a translation p as x2: J1's rotation columns are -[R1 p]x E(0) = -[p]x; and J(-)'s
    p = np.array([0.1, -0.2, 0.3])
    np.testing.assert_array_equal(sp.j1_oplus(GOOD_X, np.r_[p, 0, 0, 0])[:3, 3:], -sp.skew(p))
    np.testing.assert_allclose(sp.j_ominus(np.r_[p, 0, 0, 0])[:3, 3:], -sp.skew(p), atol=1e-17)


def test_location_matrix_forms_of_a_stack():
    xs = np.array([[0.1, 0.2, 0.3, 0.4, -0.5, 0.6], [-1.0, 0.5, 2.0, -0.1, 0.2, 3.0]])
    t = sp.location_to_matrix(xs)
    assert t.shape == (2, 4, 4)
    np.testing.assert_array_equal(t[:, 3], [[0, 0, 0, 1.0]] * 2)
    np.testing.assert_array_equal(t[:, :3, 3], xs[:, :3])
    np.testing.assert_allclose(sp.matrix_to_location(t), xs, atol=1e-15)
    np.testing.assert_array_equal(sp.point_position_jacobian([1, 2, 3, 0, 0, 0]),
                                  np.eye(3, 6))


# --- poses and the sensor model: exact cases -------------------------------------------------

def test_pose_of_a_quarter_turn_is_exact():
    """A quarter turn about z, cov of dp along x: in the header frame it lies along y."""
    x = np.array([1.0, 2.0, 3.0, 0.0, 0.0, np.pi / 2])
    cov = np.diag([4e-6, 1e-6, 0, 9e-6, 0, 0])
    position, quaternion, ros_cov = sp.to_pose_with_covariance(x, cov)
    np.testing.assert_array_equal(position, [1, 2, 3])
    np.testing.assert_allclose(quaternion, [0, 0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-16)
    # entries <= 9e-6 through matrices off by ~1e-16: 1e-20
    np.testing.assert_allclose(ros_cov, np.diag([1e-6, 4e-6, 0, 0, 9e-6, 0]), atol=1e-20)
    back_x, back_cov = sp.from_pose_with_covariance(position, quaternion, ros_cov)
    np.testing.assert_allclose(back_x, x, atol=1e-15)
    np.testing.assert_allclose(back_cov, cov, atol=1e-20)


def test_a_nearly_unit_quaternion_is_normalized():
    """Within 1e-3 of unit norm the quaternion is divided by its norm: the same pose."""
    q = sp.rotation_to_quaternion(sp.angles_to_rotation([0.3, -0.2, 0.5]))
    x, cov = sp.from_pose_with_covariance(np.zeros(3), q, np.diag([1e-6] * 3 + [1e-4] * 3))
    for scale in (1.0009, 0.9991):
        x_s, cov_s = sp.from_pose_with_covariance(np.zeros(3), q * scale,
                                                  np.diag([1e-6] * 3 + [1e-4] * 3))
        np.testing.assert_allclose(x_s, x, atol=1e-15)
        np.testing.assert_allclose(cov_s, cov, atol=1e-19)
    _refused(lambda: sp.from_pose_with_covariance(np.zeros(3), [0, 0, 0, 1.0011], np.eye(6)),
             "quaternion [0.     0.     0.     1.0011] is not a unit quaternion (norm 1.0011)")


def test_sensor_point_of_an_exact_robot_is_the_device_error():
    """Robot and mount at the origin, exact robot: the point on the beam (x) at d, with the
    range variance along x and the lateral one across; no rotation error."""
    d, var_d, var_l = 0.05, 4e-6, 1e-6
    x, cov = sp.sensor_point(GOOD_X, np.zeros((6, 6)), GOOD_X, d, var_d, lateral_var=var_l)
    np.testing.assert_array_equal(x, [d, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(cov, np.diag([var_d, var_l, var_l, 0, 0, 0]), atol=1e-22)
    # the robot turned by a small angle about z moves the point by d * angle along y
    rho = 1e-4
    _, cov = sp.sensor_point(GOOD_X, np.diag([0, 0, 0, 0, 0, rho]), GOOD_X, d, 0.0)
    np.testing.assert_allclose(cov, _with_cross([0, d**2 * rho, 0, 0, 0, rho], (1, 5, d * rho)),
                               atol=1e-22)


def test_sensed_frame_adds_the_measurement_error_in_the_frame():
    x_robot = np.array([0.5, 0.1, 0.4, np.pi, 0.0, 0.3])
    x_in = np.array([0.0, 0.0, 0.2, 0.1, 0.0, 0.0])
    c_m = np.diag([1e-6, 2e-6, 3e-6, 4e-6, 5e-6, 6e-6])
    x, cov = sp.sensed_frame(x_robot, np.zeros((6, 6)), x_in, c_m)
    np.testing.assert_allclose(x, sp.oplus(x_robot, x_in), atol=1e-15)
    np.testing.assert_array_equal(cov, c_m)          # an exact robot adds nothing
    # the robot's dz, in F (turned 0.1 rad about x): along (0, sin 0.1, cos 0.1)
    _, cov = sp.sensed_frame(x_robot, np.diag([0, 0, 1e-6, 0, 0, 0]), x_in, np.zeros((6, 6)))
    np.testing.assert_allclose(cov[1:3, 1:3], 1e-6 * np.array(
        [[np.sin(0.1) ** 2, np.sin(0.1) * np.cos(0.1)],
         [np.sin(0.1) * np.cos(0.1), np.cos(0.1) ** 2]]), atol=1e-20)


# --- features: exact cases and limits --------------------------------------------------------

def test_edge_along_x_has_the_exact_covariance_of_eqs_8_to_11():
    """Points 0 and (L, 0, 0), each with isotropic position variance s2: the edge frame is W;
    dpy, dpz follow the first point, dtheta = (dz1 - dz2) / L and dphi = (dy2 - dy1) / L."""
    length, s2 = 0.2, 1e-6
    c = np.diag([s2] * 3 + [1e-2] * 3)            # the points' orientations do not enter
    x_e, cov = sp.edge_from_points(GOOD_X, c, [length, 0, 0, 0.3, 0.2, 0.1], c)
    np.testing.assert_array_equal(x_e, np.zeros(6))
    expected = np.diag([s2, s2, s2, 0.0, 2 * s2 / length**2, 2 * s2 / length**2])
    expected[2, 4] = expected[4, 2] = s2 / length
    expected[1, 5] = expected[5, 1] = -s2 / length
    np.testing.assert_allclose(cov, expected, atol=1e-20)     # entries ~1e-5, exact inputs


def test_edge_limits_of_coincident_and_vertical_points():
    # |p2 - p1|^2 = (1e-9)^2 is exactly 1e-18, the limit: accepted; one ulp closer, refused
    assert np.all(np.isfinite(sp.edge_from_points(GOOD_X, GOOD_C, [1e-9, 0, 0, 0, 0, 0],
                                                  GOOD_C)[1]))
    _refused(lambda: sp.edge_jacobians(np.zeros(3), [np.nextafter(1e-9, 0), 0, 0]),
             "the two points of the edge coincide")
    # a horizontal extent d1 exactly 1e-12 of d2 = d1 + 1 (found by search; 1e-12 * d2 is
    # the float d1 here): accepted; a little taller, refused as vertical
    top = np.array([5e-07, 8.66025403785016e-07, 1.0])
    f1, _ = sp.edge_jacobians(np.zeros(3), top)
    assert np.all(np.isfinite(f1))
    _refused(lambda: sp.edge_jacobians(np.zeros(3), top + [0, 0, 1e-9]),
             "the edge is vertical: its pitch is +-90 deg, where the angles of eq. (8) are "
             "singular")


def test_pair_frame_with_the_beams_as_hint_is_exact():
    """Points 0 and (0, 0, L) with beams along x and y: z up, x along the beams' mean (45 deg
    about z); origin halfway; each point's isotropic s2 gives s2 / 2 at the origin and
    2 s2 / L^2 for the two tilts; the turn about z is fixed by the (exact) hint."""
    length, s2 = 0.1, 1e-6
    c = np.diag([s2] * 3 + [1e-2] * 3)
    x_a, x_b = np.zeros(6), np.array([0, 0, length, 0, 0, np.pi / 2])
    x_f, cov = sp.frame_from_point_pair(x_a, c, x_b, c)
    np.testing.assert_allclose(x_f, [0, 0, length / 2, 0, 0, np.pi / 4], atol=1e-15)
    np.testing.assert_allclose(cov, np.diag([s2 / 2] * 3 + [2 * s2 / length**2] * 2 + [0]),
                               atol=1e-20)
    # swapping the beams leaves their mean; a beam along the line (a's turned to z) adds
    # nothing across it: x along b's beam (y)
    np.testing.assert_allclose(sp.frame_from_point_pair(
        np.r_[0, 0, 0, 0, 0, np.pi / 2], c, np.r_[0, 0, length, 0, 0, 0], c)[0], x_f,
        atol=1e-15)
    x_g, _ = sp.frame_from_point_pair(np.r_[0, 0, 0, 0, -np.pi / 2, 0], c, x_b, c)
    np.testing.assert_allclose(sp.angles_to_rotation(x_g[3:])[:, 0], [0, 1, 0], atol=1e-15)


def test_pair_limits_of_coincident_points_and_a_parallel_hint():
    c = GOOD_C
    # exactly 1e-9 apart is still a pair (length < 1e-9 is refused)
    assert np.all(np.isfinite(sp.frame_from_point_pair(GOOD_X, c, [0, 0, 1e-9, 0, 0, 0], c,
                                                       x_axis_hint=[1.0, 0, 0])[0]))
    _refused(lambda: sp.frame_from_point_pair(GOOD_X, c, [0, 0, np.nextafter(1e-9, 0), 0, 0, 0],
                                              c, x_axis_hint=[1.0, 0, 0]),
             "the two points of the pair coincide")
    # the hint's part across the line, |h_perp| = 1e-6 exactly here, against
    # 1e-6 max(1, |hint|): at the limit accepted, below refused; a long hint scales it
    line = [0, 0, 1.0, 0, 0, 0]
    parallel = "the x axis hint is parallel to the line between the points"
    x_f, _ = sp.frame_from_point_pair(GOOD_X, c, line, c, x_axis_hint=[1e-6, 0, 0.5])
    np.testing.assert_allclose(sp.angles_to_rotation(x_f[3:])[:, 0], [1, 0, 0], atol=1e-15)
    _refused(lambda: sp.frame_from_point_pair(GOOD_X, c, line, c,
                                              x_axis_hint=[np.nextafter(1e-6, 0), 0, 0.5]),
             parallel)
    _refused(lambda: sp.frame_from_point_pair(GOOD_X, c, line, c, x_axis_hint=[1.5e-6, 0, 2.0]),
             parallel)
    sp.frame_from_point_pair(GOOD_X, c, line, c, x_axis_hint=[2.5e-6, 0, 2.0])


def _two_crossing_frames():
    x1 = np.array([0.5, 0.1, 0.05, 0.1, -0.2, 0.3])
    x2 = sp.oplus(x1, [0.01, 0.02, 0, 1.2, 0.1, 0.4])     # z turned 1.2 rad about F1's x
    return x1, x2


def test_plane_paper_covariance_is_eq_14():
    """paper_covariance: Cov(^S e) = ^F2 J_F1 Cov(^F1 e) ^F2 J_F1^T + Cov(^F2 e), with
    ^F2 J_F1 the differential Jacobian of ^F1 x_F2 = (-) x1 (+) x2."""
    rng = np.random.default_rng(3)
    x1, x2 = _two_crossing_frames()
    c1, c2 = random_covariance(rng, 1e-3, 1e-2), random_covariance(rng, 1e-3, 1e-2)
    x_s, cov = sp.plane_from_frames(x1, c1, x2, c2, paper_covariance=True)
    j = sp.differential_jacobian(sp.oplus(sp.ominus(x1), x2))
    np.testing.assert_allclose(cov, j @ c1 @ j.T + c2, atol=1e-17)
    np.testing.assert_array_equal(x_s, sp.plane_from_frames(x1, c1, x2, c2)[0])


def test_plane_is_turned_to_the_outward_side_exactly():
    rng = np.random.default_rng(4)
    x1, x2 = _two_crossing_frames()
    c1, c2 = random_covariance(rng, 1e-3, 1e-2), random_covariance(rng, 1e-3, 1e-2)
    x_s, cov = sp.plane_from_frames(x1, c1, x2, c2)
    normal = sp.angles_to_rotation(x_s[3:])[:, 2]
    kept = sp.plane_from_frames(x1, c1, x2, c2, outward=0.5 * normal)
    np.testing.assert_array_equal(kept[0], x_s)
    np.testing.assert_array_equal(kept[1], cov)
    turned = sp.plane_from_frames(x1, c1, x2, c2, outward=-0.01 * normal)
    expected = sp.move_frame(x_s, cov, sp.HALF_TURN_X)
    np.testing.assert_allclose(turned[0], expected[0], atol=1e-15)
    np.testing.assert_allclose(turned[1], expected[1], atol=1e-18)
    np.testing.assert_allclose(sp.angles_to_rotation(turned[0][3:])[:, 2], -normal, atol=1e-15)
    np.testing.assert_array_equal(turned[0][:3], x1[:3])      # the origin is F1's


def test_plane_limit_of_parallel_z_axes():
    """|z1 x z2| = sin(theta) for z1 = W's z and z2 tilted by theta about y: exactly 1e-3
    (theta found by search: its sin is the float 1e-3) spans a plane; below, refused."""
    theta = np.arcsin(1e-3)
    while np.sin(theta) != 1e-3:             # a few ulps from arcsin at most
        theta = np.nextafter(theta, 1.0 if np.sin(theta) < 1e-3 else 0.0)
    x_s, _ = sp.plane_from_frames(GOOD_X, GOOD_C, [0, 0, 0, 0, theta, 0], GOOD_C)
    assert np.all(np.isfinite(x_s))
    _refused(lambda: sp.plane_from_frames(GOOD_X, GOOD_C, [0, 0, 0, 0, np.nextafter(theta, 0), 0],
                                          GOOD_C),
             "the z axes of F1 and F2 are parallel: they do not span a plane")


def _with_cross(diagonal, *pairs):
    """A diagonal covariance with the given (i, j, value) cross terms."""
    c = np.diag(diagonal)
    for i, j, value in pairs:
        c[i, j] = c[j, i] = value
    return c


def test_vertex_of_two_edges_and_a_plane_is_exact():
    """Edges along W's x and y and a plane z up, meeting at v, each origin off v along the
    feature (levers s1, s2, t): A = diag(1, 1, 3). x comes from edge 2 only, -dpy2 + s2 dphi2
    (its y is W's -x; a turn about z at the lever); y from edge 1, dpy1 - s1 dphi1; z is the
    mean of dpz1 + s1 dtheta1, dpz2 + s2 dtheta2 and dz3 + t dtheta3 (tilts at the levers).
    The cross terms of each position and its tilt check the signs. The free components
    (dpx, dpsi of an edge; dpx, dpy, dphi of the plane) are large and must not count."""
    v = np.array([0.4, 0.2, 0.1])
    s1, s2, t, free = 0.2, 0.3, 0.1, 1e-2
    c1 = _with_cross([free, 1e-6, 2e-6, free, 3e-6, 4e-6], (1, 5, 1e-6), (2, 4, 1.5e-6))
    c2 = _with_cross([free, 5e-6, 6e-6, free, 7e-6, 8e-6], (1, 5, 3e-6), (2, 4, -2e-6))
    c3 = _with_cross([free, free, 9e-6, 2e-5, 1e-5, free], (2, 4, 5e-6))
    e1 = (sp.EDGE, np.r_[v + [s1, 0, 0], 0, 0, 0], c1)
    e2 = (sp.EDGE, np.r_[v + [0, s2, 0], 0, 0, np.pi / 2], c2)
    plane = (sp.PLANE, np.r_[v + [t, 0, 0], 0, 0, 0], c3)
    x_v, cov = sp.vertex_from_features([e1, e2, plane])
    np.testing.assert_allclose(x_v, np.r_[v, 0, 0, 0], atol=1e-15)

    def lever(c, position, tilt, arm):     # Var(position + arm * tilt)
        return c[position, position] + arm**2 * c[tilt, tilt] + 2 * arm * c[position, tilt]

    z_edges = lever(c1, 2, 4, s1) + lever(c2, 2, 4, s2)
    expected = np.zeros((6, 6))
    expected[:3, :3] = np.diag([lever(c2, 1, 5, -s2), lever(c1, 1, 5, -s1),
                                (z_edges + lever(c3, 2, 4, t)) / 9])
    # entries ~1e-5; edge 2's axes carry cos(pi/2) ~ 6e-17, times the free 1e-2 ~ 1e-18
    np.testing.assert_allclose(cov, expected, atol=1e-17)
    # two edges alone: z is their mean
    _, cov2 = sp.vertex_from_features([e1, e2])
    assert cov2[2, 2] == pytest.approx(z_edges / 4, rel=1e-9)


def test_vertex_names_the_feature_of_a_bad_input():
    edge = (sp.EDGE, GOOD_X, GOOD_C)
    _refused(lambda: sp.vertex_from_features([edge, (sp.PLANE, np.zeros(5), GOOD_C)]),
             "feature 1 location must have shape (6,), got (5,)")
    _refused(lambda: sp.vertex_from_features([(sp.EDGE, GOOD_X, np.eye(5)), edge]),
             "feature 0 covariance must have shape (6, 6), got (5, 5)")


# --- fusion: bound errors, NEES, what the EKF keeps ------------------------------------------

X_EST = np.array([0.5, 0.1, 0.05, 0.3, -0.2, 0.4])


def test_bound_error_of_a_vertex_is_its_offset_in_the_estimate_axes():
    x_est = np.array([1.0, 2.0, 3.0, 0.0, 0.0, np.pi / 2])      # x along W's y
    x_true = np.array([1.0, 2.1, 2.95, 0.7, 0.1, -0.3])          # orientation is free
    np.testing.assert_allclose(sp.bound_error(sp.VERTEX, x_est, x_true), [0.1, 0.0, -0.05],
                               atol=1e-15)


@pytest.mark.parametrize("reverse", [False, True])
def test_bound_error_of_an_edge_is_the_line_in_the_estimate_frame(reverse):
    """The true line through (0, 0.2, 0.3) of the estimate's frame, along (cos b cos a,
    cos b sin a, -sin b): dtheta = b, dphi = a, and (dpy, dpz) of the line's point nearest
    the origin; either way along the line, and anywhere on it."""
    a, b, point = 0.1, -0.05, np.array([0.0, 0.2, 0.3])
    u = np.array([np.cos(b) * np.cos(a), np.cos(b) * np.sin(a), -np.sin(b)])
    nearest = point - (point @ u) * u
    truth = sp.oplus(X_EST, np.r_[point + 0.7 * u, 0.4, b, a])   # roll 0.4: free
    if reverse:
        truth = sp.oplus(truth, sp.HALF_TURN_Z)
    np.testing.assert_allclose(sp.bound_error(sp.EDGE, X_EST, truth),
                               [nearest[1], nearest[2], b, a], atol=1e-14)


def test_bound_error_of_a_plane_is_its_distance_along_z_and_tilts():
    psi, theta = 0.2, -0.1
    local = np.array([0.2, 0.1, 0.1, psi, theta, 0.0])
    # slid within the plane and turned about its normal: the same plane
    truth = sp.oplus(sp.oplus(X_EST, local), [0.3, -0.2, 0, 0, 0, 0.9])
    error = sp.bound_error(sp.PLANE, X_EST, truth)
    np.testing.assert_allclose(error[1:], [psi, theta], atol=1e-14)
    # dpz puts the estimate's origin moved along its z on the true plane
    normal = sp.angles_to_rotation(local[3:])[:, 2]
    assert abs((error[0] * np.array([0, 0, 1.0]) - local[:3]) @ normal) < 1e-15


def test_nees_is_the_bound_error_over_the_bound_variances():
    x_true = sp.oplus(X_EST, [0.02, -0.01, 0.03, 0, 0, 0])
    cov = np.diag([4e-4, 1e-4, 9e-4, 0.0, 0.0, 0.0])          # only the bound block counts
    assert sp.nees(sp.VERTEX, X_EST, cov, x_true) == pytest.approx(3.0, rel=1e-12)
    cov = np.diag([0.0, 1e-4, 1.0, 0.0, 1.0, 1.0])            # dpy of 0.01 over 1e-2 std
    assert sp.nees(sp.EDGE, X_EST, cov, sp.oplus(X_EST, [0.5, 0.01, 0, 0.3, 0, 0])) == \
        pytest.approx(1.0, rel=1e-12)


def test_ekf_keeps_the_free_components_and_reports_the_dof():
    rng = np.random.default_rng(5)
    c_prev, c_obs = random_covariance(rng, 2e-3, 5e-3), random_covariance(rng, 1e-3, 2e-3)
    for kind, free in ((sp.PLANE, [0, 1, 5]), (sp.EDGE, [0, 3]), (sp.VERTEX, [3, 4, 5])):
        bound = [i for i in range(6) if i not in free]
        x_obs = sp.oplus(X_EST, [0.001, -0.002, 0.001, 0.002, -0.001, 0.003])
        fused = sp.ekf_fuse(kind, X_EST, c_prev, x_obs, c_obs)
        assert fused.dof == len(bound)
        np.testing.assert_array_equal(fused.cov[np.ix_(free, free)], c_prev[np.ix_(free, free)])
        np.testing.assert_array_equal(fused.cov[np.ix_(free, bound)], 0.0)
        # the bound block shrinks below the previous one (the update adds information)
        assert np.all(np.linalg.eigvalsh(c_prev[np.ix_(bound, bound)]
                                         - fused.cov[np.ix_(bound, bound)]) > 0)


def test_ekf_of_equal_estimates_is_their_weighted_mean():
    """A vertex seen twice with equal diagonal covariances: the mean, half the variance,
    and a Mahalanobis distance of d^2 / (2 var) per bound component."""
    var = 1e-6
    c = np.diag([var] * 3 + [1e-4] * 3)
    x_obs = sp.oplus(X_EST, [0.002, 0, -0.001, 0, 0, 0])
    fused = sp.ekf_fuse(sp.VERTEX, X_EST, c, x_obs, c)
    np.testing.assert_allclose(sp.bound_error(sp.VERTEX, X_EST, fused.x), [0.001, 0, -0.0005],
                               atol=1e-15)
    np.testing.assert_allclose(np.diag(fused.cov)[:3], [var / 2] * 3, rtol=1e-12)
    assert fused.mahalanobis2 == pytest.approx((0.002**2 + 0.001**2) / (2 * var), rel=1e-12)


def test_ekf_turns_an_edge_only_when_it_points_the_other_way():
    """Just under 90 deg the observation is fused as observed (the estimate turns towards
    +90 deg), just over it turned by the edge's symmetry first (towards -90 deg)."""
    c = np.diag([1e-6] * 3 + [1e-5] * 3)
    for offset, sign in ((-1e-3, 1.0), (1e-3, -1.0)):
        fused = sp.ekf_fuse(sp.EDGE, GOOD_X, c, [0, 0, 0, 0, 0, np.pi / 2 + offset], c)
        assert np.sign(fused.x[5]) == sign and abs(fused.x[5]) > 0.5


def test_ekf_refuses_a_quarter_turn_at_its_limit(monkeypatch):
    """|cos| of the relative pitch below SINGULAR_COS is refused; at it, fused (the limit
    set to a chosen pitch's |cos|: no float pitch has |cos| exactly 1e-6)."""
    import april_spmodel.fusion as fusion
    x_obs = np.array([0.0, 0, 0, 0, 1.2, 0])
    c = np.diag([1e-6] * 3 + [1e-5] * 3)
    monkeypatch.setattr(fusion, "SINGULAR_COS", abs(float(np.cos(1.2))))
    assert np.isfinite(fusion.ekf_fuse(sp.VERTEX, GOOD_X, c, x_obs, c).mahalanobis2)
    monkeypatch.setattr(fusion, "SINGULAR_COS", np.nextafter(abs(np.cos(1.2)), 1.0))
    _refused(lambda: fusion.ekf_fuse(sp.VERTEX, GOOD_X, c, x_obs, c),
             "the observation is turned 90 deg from the previous estimate: not the same feature")


# --- constraints: exact values, the parallel forms, limits -----------------------------------

def test_constraint_values_are_exact_for_known_features():
    c = np.diag([1e-6] * 3 + [1e-4] * 3)
    obtuse = np.array([0.1, 0.2, 0.3, 2.0, 0, 0])              # normal turned 2 rad about x
    assert sp.angle_between_planes(GOOD_X, c, obtuse, c).value == pytest.approx(2.0, rel=1e-12)
    # edges have no direction: 2 rad between the lines is pi - 2; 0.5 rad stays 0.5
    for yaw, angle in ((2.0, np.pi - 2.0), (0.5, 0.5), (-2.5, np.pi - 2.5)):
        edge = np.array([0.0, 0.0, 0.1, 0.0, 0.0, yaw])
        assert sp.angle_between_edges(GOOD_X, c, edge, c).value == pytest.approx(angle,
                                                                                 rel=1e-12)
    # plane 2 behind plane 1: the distance is still positive
    behind = np.array([0.3, -0.2, -0.04, 0.01, 0, 0])
    assert sp.distance_between_parallel_planes(GOOD_X, c, behind, c).value == \
        pytest.approx(0.04, rel=1e-12)
    # an edge 0.05 m off along y and 0.02 m along z: sqrt(0.05^2 + 0.02^2), wherever along x
    other = np.array([0.7, 0.05, -0.02, 0.0, 0.0, np.pi])     # the other way along x
    assert sp.distance_between_parallel_edges(GOOD_X, c, other, c).value == \
        pytest.approx(np.hypot(0.05, 0.02), rel=1e-12)


def test_angle_between_parallel_features_has_the_variance_of_both_tilts():
    """At zero angle the angle is the norm of the 2-D tilt between the axes: its first-order
    variance sums the variances of the rotations across the axis, of both features (for
    a plane, dpsi and dtheta; for an edge, dtheta and dphi); the turn about the axis does
    not count."""
    c1 = np.diag([1.0, 1.0, 1.0, 1e-6, 2e-6, 3e-6])
    c2 = np.diag([1.0, 1.0, 1.0, 4e-6, 5e-6, 6e-6])
    same = np.array([0.1, 0.2, 0.3, 0, 0, 0])
    planes = sp.angle_between_planes(GOOD_X, c1, same, c2)
    assert planes.value == 0.0
    assert planes.variance == pytest.approx(1e-6 + 2e-6 + 4e-6 + 5e-6, rel=1e-12)
    edges = sp.angle_between_edges(GOOD_X, c1, same, c2)
    assert edges.value == 0.0
    assert edges.variance == pytest.approx(2e-6 + 3e-6 + 5e-6 + 6e-6, rel=1e-12)
    # antiparallel edges are the same line: angle 0, the same variance
    flipped = sp.angle_between_edges(GOOD_X, c1, sp.oplus(same, sp.HALF_TURN_Z), c2)
    assert flipped.value == pytest.approx(0.0, abs=1e-15)
    assert flipped.variance == pytest.approx(edges.variance, rel=1e-12)


def test_angle_switches_to_the_parallel_form_at_its_limit():
    """|u1 x u2| = sin(theta) above 1e-6 is the general form, d(angle) by the tilt in the
    plane of the axes only; at 1e-6 exactly (theta found by search: its sin is the float
    1e-6) the parallel form, which counts the tilts across it too."""
    theta = np.arcsin(1e-6)
    while np.sin(theta) != 1e-6:             # a few ulps from arcsin at most
        theta = np.nextafter(theta, 1.0 if np.sin(theta) < 1e-6 else 0.0)
    c = np.diag([0, 0, 0, 1e-6, 2e-6, 0])     # dpsi (across the plane of tilt), dtheta
    tilted = np.array([0, 0, 0, 0, theta, 0])
    parallel = sp.angle_between_planes(GOOD_X, c, tilted, c)
    assert parallel.variance == pytest.approx(2 * 3e-6, rel=1e-9)      # dpsi and dtheta
    tilted[4] = np.nextafter(theta, 1.0)
    general = sp.angle_between_planes(GOOD_X, c, tilted, c)
    assert general.variance == pytest.approx(2 * 2e-6, rel=1e-9)       # dtheta of both


def test_distance_limits_of_parallelism_and_of_one_line():
    c = GOOD_C
    theta = 0.05
    tilted = np.array([0, 0, 0.1, 0, theta, 0])
    # the tolerance exactly the angle the normals are found apart: accepted; an ulp less:
    # refused (5 deg itself is no float angle of a float pair)
    apart = float(np.arccos(np.cos(theta)))
    sp.distance_between_parallel_planes(GOOD_X, c, tilted, c, tolerance=apart)
    _refused(lambda: sp.distance_between_parallel_planes(GOOD_X, c, tilted, c,
                                                         tolerance=np.nextafter(apart, 0)),
             "the planes are not parallel (2.86 deg apart, tolerance 2.86 deg)")
    edge = np.array([0.3, 0.1, 0.0, 0, 0, theta])
    sp.distance_between_parallel_edges(GOOD_X, c, edge, c, tolerance=apart)
    _refused(lambda: sp.distance_between_parallel_edges(GOOD_X, c, edge, c,
                                                        tolerance=np.nextafter(apart, 0)),
             "the edges are not parallel (2.86 deg apart, tolerance 2.86 deg)")
    # exactly 1e-9 m apart is two lines; one ulp closer, one
    near = sp.distance_between_parallel_edges(GOOD_X, c, [0.5, 1e-9, 0, 0, 0, 0], c)
    assert near.value == 1e-9
    _refused(lambda: sp.distance_between_parallel_edges(
        GOOD_X, c, [0.5, np.nextafter(1e-9, 0), 0, 0, 0, 0], c),
        "the edges lie on one line: their distance is 0")
    # and an edge 1e-9 m long is an edge
    assert sp.edge_length(GOOD_X, c, [1e-9, 0, 0, 0, 0, 0], c).value == 1e-9
    _refused(lambda: sp.edge_length(GOOD_X, c, [np.nextafter(1e-9, 0), 0, 0, 0, 0, 0], c),
             "the two points of the edge coincide")


def test_constraint_std_is_the_root_of_the_variance():
    length = sp.edge_length(GOOD_X, np.diag([1e-6, 0, 0, 0, 0, 0]), [0.1, 0, 0, 0, 0, 0],
                            np.diag([3e-6, 0, 0, 0, 0, 0]))
    assert length.variance == pytest.approx(4e-6, rel=1e-12)
    assert length.std == pytest.approx(2e-3, rel=1e-12)


def test_jacobians_broadcast_one_location_against_a_stack():
    xs = np.array([[0.1, 0.2, 0.3, 0.4, -0.5, 0.6], [-1.0, 0.5, 2.0, -0.1, 0.2, 3.0]])
    one = np.array([0.3, -0.1, 0.2, 0.5, 0.1, -0.7])
    for jacobian in (sp.j1_oplus, sp.j2_oplus):
        for a, b in ((xs, one), (one, xs)):
            stacked = jacobian(a, b)
            assert stacked.shape == (2, 6, 6)
            for i in range(2):
                single = jacobian(np.broadcast_to(a, (2, 6))[i], np.broadcast_to(b, (2, 6))[i])
                np.testing.assert_allclose(stacked[i], single, atol=1e-14)   # as batch test


def test_the_gates_chi_square_is_scipy_stats(rng):
    """april_spmodel.chi2 (scipy.special, light to import) gives scipy.stats.chi2's
    quantiles and tail, and the quantile inverts the tail."""
    from scipy import stats

    from april_spmodel import chi2

    for dof in (1, 2, 3, 4, 6, 40, 399):
        for p in (0.5, 0.9, 0.99, 0.999, 1.0 - 1e-6):
            assert chi2.ppf(p, dof) == pytest.approx(stats.chi2.ppf(p, dof), rel=1e-12)
            assert chi2.isf(1.0 - p, dof) == pytest.approx(stats.chi2.isf(1.0 - p, dof),
                                                           rel=1e-10)
        x = rng.uniform(0.1, 3.0 * dof)
        assert chi2.sf(x, dof) == pytest.approx(stats.chi2.sf(x, dof), rel=1e-12)
        assert chi2.sf(chi2.ppf(0.95, dof), dof) == pytest.approx(0.05, rel=1e-9)


def test_bound_errors_of_many_pairs_are_each_pairs_bound_error(rng):
    """The batched bound error equals the single one pair by pair, for every kind."""
    x_est = rng.normal(size=(50, 6)) * [0.3, 0.3, 0.3, 1.0, 1.0, 1.0]
    x_true = sp.oplus(x_est, rng.normal(size=(50, 6)) * [0.01, 0.01, 0.01, 0.1, 0.1, 0.1])
    for kind in (sp.VERTEX, sp.EDGE, sp.PLANE):
        many = sp.bound_errors(kind, sp.angles_to_rotation(x_est[:, 3:]), x_est[:, :3],
                               sp.angles_to_rotation(x_true[:, 3:]), x_true[:, :3])
        assert many.shape == (50, len(sp.BOUND_COMPONENTS[kind]))
        for k in range(50):
            np.testing.assert_allclose(many[k], sp.bound_error(kind, x_est[k], x_true[k]),
                                       rtol=0, atol=1e-12)


def test_moving_a_frame_by_many_motions_is_moving_it_by_each(rng):
    """move_frames equals move_frame motion by motion."""
    x = rng.normal(size=6)
    cov = random_covariance(rng, 0.01, 0.05)
    motions = rng.normal(size=(20, 6)) * [0.1, 0.1, 0.1, 1.0, 1.0, 1.0]
    xs, covs = sp.move_frames(x, cov, motions)
    assert xs.shape == (20, 6) and covs.shape == (20, 6, 6)
    for k in range(20):
        one_x, one_cov = sp.move_frame(x, cov, motions[k])
        np.testing.assert_allclose(xs[k], one_x, atol=1e-12)
        np.testing.assert_allclose(covs[k], one_cov, atol=1e-14)
