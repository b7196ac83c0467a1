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

def test_oplus_jacobians_against_central_differences(rng):
    worst = 0.0
    for _ in range(JACOBIAN_TRIALS):
        x1, x2 = random_location(rng), random_location(rng)
        if abs(np.cos(sp.oplus(x1, x2)[4])) < 0.1:
            continue  # the composition's own pitch near +-90 deg
        n1 = numeric_jacobian(lambda a, x2=x2: sp.oplus(a, x2), x1)
        n2 = numeric_jacobian(lambda b, x1=x1: sp.oplus(x1, b), x2)
        worst = max(worst, np.max(np.abs(sp.j1_oplus(x1, x2) - n1)),
                    np.max(np.abs(sp.j2_oplus(x1, x2) - n2)))
    assert worst < 1e-6


def test_ominus_jacobian_against_central_differences(rng):
    worst = 0.0
    for _ in range(JACOBIAN_TRIALS):
        x = random_location(rng)
        if abs(np.cos(sp.ominus(x)[4])) < 0.1:
            continue  # the inverse's own pitch near +-90 deg
        worst = max(worst, np.max(np.abs(sp.j_ominus(x) - numeric_jacobian(sp.ominus, x))))
    assert worst < 1e-6


def test_differential_jacobian_carries_a_world_differential_to_the_frame(rng):
    """^W e (+) x = x (+) ^F J_W ^W e, to first order: d/d(^W e) at 0 by differences."""
    worst = 0.0
    for _ in range(JACOBIAN_TRIALS):
        x = random_location(rng)
        numeric = numeric_jacobian(lambda ew, x=x: differential(x, sp.oplus(ew, x)), np.zeros(6))
        worst = max(worst, np.max(np.abs(sp.differential_jacobian(x) - numeric)))
    assert worst < 1e-6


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


def test_edge_jacobians_against_central_differences(rng):
    def eq8(p1, p2):
        d = p2 - p1
        return np.array([*p1, 0.0, np.arctan2(p1[2] - p2[2], np.hypot(d[0], d[1])),
                         np.arctan2(d[1], d[0])])

    worst = 0.0
    for _ in range(JACOBIAN_TRIALS):
        p1, p2 = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
        f1, f2 = sp.edge_jacobians(p1, p2)
        worst = max(worst,
                    np.max(np.abs(f1[:, :3] - numeric_jacobian(lambda a, b=p2: eq8(a, b), p1))),
                    np.max(np.abs(f2[:, :3] - numeric_jacobian(lambda b, a=p1: eq8(a, b), p2))))
    assert worst < 1e-6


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


@pytest.mark.parametrize("paper", [False, True])
def test_plane_from_sensing_monte_carlo(rng, paper):
    """Fig. 3 end to end: two poses, a quarter turn about the tool z between them."""
    mounts = [np.array([0.0, -0.03, 0.1, 0.0, -np.pi / 2, 0.0]),    # RF
              np.array([0.0, 0.03, 0.1, 0.0, -np.pi / 2, 0.0])]     # LF
    plane = np.array([0.5, 0.1, 0.05, 0.05, -0.03, 0.4])             # a tilted face
    plane_point, normal = plane[:3], sp.angles_to_rotation(plane[3:])[:, 2]
    # after the compliant approach both sensors read the standoff: tool z along -normal
    pose1 = sp.oplus(plane, [0.0, 0.0, 0.15, np.pi, 0.0, 0.2])
    pose2 = sp.oplus(pose1, sp.QUARTER_TURN_Z)
    nominal = []
    for pose in (pose1, pose2):
        nominal.append(_sensed_plane(pose, _ranges_to_plane(pose, mounts, plane_point, normal),
                                     mounts, RANGE_STD**2))
    (x1, c1), (x2, c2) = nominal
    x_s, cov_s = sp.plane_from_frames(x1, c1, x2, c2, outward=[0, 0, 1],
                                      paper_covariance=paper)
    np.testing.assert_allclose(sp.angles_to_rotation(x_s[3:])[:, 2], normal, atol=1e-9)
    assert abs((x_s[:3] - plane_point) @ normal) < 1e-9
    errors = []
    for _ in range(2000):
        frames = []
        for pose in (pose1, pose2):
            true_pose = sp.oplus(pose, sample_differentials(rng, robot_cov(), 1)[0])
            ranges = np.array(_ranges_to_plane(true_pose, mounts, plane_point, normal))
            ranges += rng.normal(0, RANGE_STD, 2)
            frames.append(_sensed_plane(pose, ranges, mounts, RANGE_STD**2))
        (y1, d1), (y2, d2) = frames
        est, _ = sp.plane_from_frames(y1, d1, y2, d2, outward=[0, 0, 1])
        # the truth seen from the estimate: bound components (dz, dpsi, dtheta)
        r = sp.angles_to_rotation(est[3:])
        n_est = r[:, 2]
        dz = -(est[:3] - plane_point) @ normal / (n_est @ normal)
        n_local = r.T @ normal
        errors.append([0, 0, dz, -np.arcsin(n_local[1]), np.arcsin(n_local[0]), 0])
    errors = np.array(errors)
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


@pytest.mark.parametrize(("call", "message"), [
    (lambda: sp.oplus(np.zeros(5), GOOD_X), r"x1 must have shape \(\.\.\., 6\)"),
    (lambda: sp.oplus(GOOD_X, [0, 0, np.nan, 0, 0, 0]), "x2 has a NaN"),
    (lambda: sp.edge_from_points(GOOD_X, np.eye(5), GOOD_X, GOOD_C), r"cov1 must have shape"),
    (lambda: sp.edge_from_points(GOOD_X, np.diag([1, -1, 1, 1, 1, 1.0]), [1, 0, 0, 0, 0, 0],
                                 GOOD_C), "cov1 is not positive semi-definite"),
    (lambda: sp.edge_from_points(GOOD_X, GOOD_C + np.triu(np.ones((6, 6)), 1) * 1e-3,
                                 [1, 0, 0, 0, 0, 0], GOOD_C), "cov1 is not symmetric"),
    (lambda: sp.j2_oplus(GOOD_X, [0, 0, 0, 0, np.pi / 2, 0]), "x2 has a pitch of"),
    (lambda: sp.j_ominus([0, 0, 0, 0, -np.pi / 2, 0]), "pitch of"),
    (lambda: sp.edge_from_points(GOOD_X, GOOD_C, GOOD_X, GOOD_C), "points of the edge coincide"),
    (lambda: sp.edge_from_points(GOOD_X, GOOD_C, [0, 0, 1, 0, 0, 0], GOOD_C), "vertical"),
    (lambda: sp.frame_from_point_pair(GOOD_X, GOOD_C, GOOD_X, GOOD_C), "coincide"),
    (lambda: sp.plane_from_frames(GOOD_X, GOOD_C, [1, 0, 0, 0, 0, 0], GOOD_C),
     "z axes of F1 and F2 are parallel"),
    (lambda: sp.distance_between_parallel_planes(GOOD_X, GOOD_C, [0, 0, 1, 0.5, 0, 0],
                                                 GOOD_C), "planes are not parallel"),
    (lambda: sp.distance_between_parallel_edges(GOOD_X, GOOD_C, [0, 1, 0, 0, 0, 0.5],
                                                GOOD_C), "edges are not parallel"),
    (lambda: sp.distance_between_parallel_edges(GOOD_X, GOOD_C, [1, 0, 0, 0, 0, 0],
                                                GOOD_C), "one line"),
    (lambda: sp.sensor_point(GOOD_X, GOOD_C, GOOD_X, -0.01, 1e-6), "distance must be > 0"),
    (lambda: sp.sensor_point(GOOD_X, GOOD_C, GOOD_X, np.nan, 1e-6), "distance is nan"),
    (lambda: sp.sensor_point(GOOD_X, GOOD_C, GOOD_X, 0.05, -1.0), "distance_var must be"),
    (lambda: sp.from_pose_with_covariance([0, 0, 0], [0, 0, 0, 2.0], np.eye(6)),
     "not a unit quaternion"),
    (lambda: sp.binding_matrix(7), "unknown feature kind 7"),
    (lambda: sp.vertex_from_features([(sp.EDGE, GOOD_X, GOOD_C)]), "at least two"),
    (lambda: sp.vertex_from_features([(sp.EDGE, GOOD_X, GOOD_C), (sp.EDGE, GOOD_X, GOOD_C)]),
     "do not meet in a single point"),
    (lambda: sp.vertex_from_features([(sp.VERTEX, GOOD_X, GOOD_C), (sp.EDGE, GOOD_X, GOOD_C)]),
     "not a vertex"),
    (lambda: sp.ekf_fuse(sp.PLANE, GOOD_X, GOOD_C, [0, 0, 0, np.pi, 0, 0], GOOD_C),
     "face opposite ways"),
])
def test_bad_input_is_refused_with_a_message(call, message):
    with pytest.raises(ValueError, match=message):
        call()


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
