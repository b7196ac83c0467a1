"""april_sim's pure core: range model, controller response, resolved rate, scenes, vision."""

import dataclasses
import zlib

import numpy as np
import pytest
from file_tools import edited_copy

from april_description import puma560
from april_description.cell import load_cell
from april_description.config_file import ConfigError, share_file
from april_description.models import load_models
from april_sim import robot_controller as rc
from april_sim.range_model import cone_rays, make_reading
from april_sim.scene import load_scene, polygons_overlap
from april_sim.vision import fold_half_turn, footprint_of

CELL = load_cell()
MODEL = CELL.sensor("rf").model
QUIET = dataclasses.replace(MODEL, noise_std=0.0)
SCENE_FILE = share_file("april_sim", rc.__file__, "config", "scenes", "default.yaml")


@pytest.fixture
def rng(request):
    return np.random.default_rng(zlib.crc32(request.node.name.encode()))


def beam(model, distances, cos=1.0, reflectance=1.0):
    _, weights = cone_rays(model.field_of_view, model.ray_rings)
    n = len(weights)
    return weights, np.broadcast_to(np.asarray(distances, float), (n,)).copy(), \
        np.full(n, cos), np.full(n, reflectance)


# --- range model ------------------------------------------------------------------------------
def test_cone_has_unit_rays_within_half_the_field_of_view():
    directions, weights = cone_rays(np.radians(6), 2)
    assert len(directions) == 1 + 6 + 12
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0)
    angles = np.arccos(directions[:, 0])
    assert angles.max() == pytest.approx(np.radians(3))
    np.testing.assert_allclose(directions.mean(axis=0)[1:], 0.0, atol=1e-12)  # symmetric
    assert weights[0] == 1.0 and weights.min() == pytest.approx(np.exp(-2))


def test_a_plane_at_a_known_distance_reads_that_distance(rng):
    for d in (0.03, 0.1, 0.25):
        assert make_reading(QUIET, *beam(QUIET, d), rng).range == pytest.approx(d)
        noisy = make_reading(MODEL, *beam(MODEL, d), rng)   # reports its nominal variance
        assert noisy.variance == pytest.approx(MODEL.nominal_std(noisy.range) ** 2)


def test_rep_117_too_close_no_return_and_partial_spot(rng):
    assert make_reading(QUIET, *beam(QUIET, 0.01), rng).range == -np.inf
    assert make_reading(QUIET, *beam(QUIET, np.inf), rng).range == np.inf
    assert make_reading(QUIET, *beam(QUIET, 0.35), rng).range == np.inf   # past max_range
    weights, d, cos, refl = beam(QUIET, 0.1)
    d[1:] = np.inf                              # only the axis ray returns: a partial spot
    reading = make_reading(QUIET, weights, d, cos, refl, rng)
    assert np.isnan(reading.range)
    assert reading.returned_fraction < QUIET.partial_return
    d[1:10] = 0.1                               # over half the beam's weight: a reading
    assert make_reading(QUIET, weights, d, cos, refl, rng).range == pytest.approx(0.1)


def test_dark_and_tilted_surfaces_are_seen_less_far(rng):
    # Detection: reflectance cos(incidence) (max_range / d)^2 >= threshold.
    far = 0.2
    assert np.isfinite(make_reading(QUIET, *beam(QUIET, far, reflectance=1.0), rng).range)
    limit = QUIET.max_range * np.sqrt(0.35 / QUIET.detection_threshold)
    assert make_reading(QUIET, *beam(QUIET, limit * 0.98, reflectance=0.35), rng).range \
        == pytest.approx(limit * 0.98)
    assert make_reading(QUIET, *beam(QUIET, limit * 1.02, reflectance=0.35), rng).range \
        == np.inf
    assert make_reading(QUIET, *beam(QUIET, far, cos=0.3), rng).range == np.inf


def test_intensity_bias_reads_darker_surfaces_farther(rng):
    intensity = dataclasses.replace(QUIET, intensity_bias=1.0)
    bright = make_reading(intensity, *beam(intensity, 0.1, reflectance=1.0), rng).range
    dark = make_reading(intensity, *beam(intensity, 0.1, reflectance=0.5), rng).range
    assert bright == pytest.approx(0.1)
    assert dark == pytest.approx(0.1 / np.sqrt(0.5))


def test_noise_has_the_modelled_spread_growing_with_distance_and_darkness(rng):
    for d, refl in ((0.05, 1.0), (0.15, 1.0), (0.05, 0.5)):
        samples = np.array([make_reading(MODEL, *beam(MODEL, d, reflectance=refl), rng).range
                            for _ in range(4000)])
        expected = MODEL.nominal_std(d) / np.sqrt(refl)
        assert samples.mean() == pytest.approx(d, abs=4 * expected / np.sqrt(4000))
        assert samples.std() == pytest.approx(expected, rel=0.06)


# --- controller response ------------------------------------------------------------------------
def test_command_hold_counts_a_stale_command_as_zero():
    hold = rc.CommandHold(timeout=0.1)
    np.testing.assert_array_equal(hold.value(0.0), np.zeros(6))
    hold.set([0, 0, 0.01, 0, 0, 0], now=1.0)
    assert hold.value(1.1)[2] == 0.01
    np.testing.assert_array_equal(hold.value(1.11), np.zeros(6))
    with pytest.raises(ValueError, match="not finite"):
        hold.set([0, 0, np.nan, 0, 0, 0], now=2.0)
    with pytest.raises(ValueError, match="6 components"):
        hold.set([0, 0, 1], now=2.0)


def test_servo_response_delays_by_whole_samples_and_lags_first_order():
    servo = rc.ServoResponse(delay_samples=3, lag=0.0, period=0.01)
    step = np.array([1.0, 0, 0, 0, 0, 0])
    out = [servo.step(step)[0] for _ in range(6)]
    assert out == [0.0, 0.0, 0.0, 1.0, 1.0, 1.0]
    lagged = rc.ServoResponse(delay_samples=0, lag=0.05, period=0.01)
    out = np.array([lagged.step(step)[0] for _ in range(5)])
    np.testing.assert_allclose(out[-1], 1 - np.exp(-5 * 0.01 / 0.05))  # 63 % at one tau
    lagged.reset()
    assert lagged.step(np.zeros(6))[0] == 0.0


# --- resolved rate ------------------------------------------------------------------------------
def resolved_rate(**changes):
    limits = rc.MotionLimits(max_joint_velocity=np.full(6, 2.0),
                             max_joint_acceleration=np.full(6, 1e3), **changes)
    return rc.ResolvedRate(limits, 0.01, CELL.gripper.tool_in_flange)


START = load_scene(load_models(), SCENE_FILE).initial_joints


def test_a_constant_twist_moves_the_tool_along_it_in_the_tool_frame():
    motion = resolved_rate()
    q, qdot = START.copy(), np.zeros(6)
    before = puma560.forward_kinematics(q, motion.tool_in_flange)
    twist = np.array([0.01, -0.02, 0.03, 0.0, 0.0, 0.05])
    for _ in range(100):  # 1 s
        step = motion.step(q, qdot, twist)
        q, qdot = step.q, step.qdot
        assert step.outcome == rc.MOVING
    after = puma560.forward_kinematics(q, motion.tool_in_flange)
    # In the start frame the path is a helix: the chord after 1 s at w = 0.05 rad/s about z
    # is the integral of Rz(w t) v. The damped least squares (lambda 0.02) and the Euler
    # steps leave the robot within 0.1 mm of it, and within 0.1 mrad of the turn.
    w, vx, vy, vz = twist[5], *twist[:3]
    s, c = np.sin(w), np.cos(w)
    helix = [(vx * s - vy * (1 - c)) / w, (vx * (1 - c) + vy * s) / w, vz]
    moved = before[:3, :3].T @ (after[:3, 3] - before[:3, 3])
    np.testing.assert_allclose(moved, helix, atol=1e-4)
    turned = np.arctan2(after[:3, 0] @ before[:3, 1], after[:3, 0] @ before[:3, 0])
    assert turned == pytest.approx(0.05, abs=1e-4)


def test_joint_velocity_and_acceleration_limits_hold():
    limits = rc.MotionLimits(max_joint_velocity=np.full(6, 0.2),
                             max_joint_acceleration=np.full(6, 1.0))
    motion = rc.ResolvedRate(limits, 0.01, CELL.gripper.tool_in_flange)
    q, qdot = START.copy(), np.zeros(6)
    for _ in range(50):
        step = motion.step(q, qdot, [0.3, 0, 0, 0, 0, 0])
        assert np.all(np.abs(step.qdot) <= 0.2 + 1e-12)
        assert np.all(np.abs(step.qdot - qdot) <= 1.0 * 0.01 + 1e-12)
        q, qdot = step.q, step.qdot


def test_a_joint_stops_at_its_limit_and_may_move_back():
    motion = resolved_rate()
    q = START.copy()
    q[5] = puma560.JOINT_LIMITS[5] - np.radians(1.05)   # just inside the 1 deg margin
    # Turning about the tool z is mostly joint 6.
    step = motion.step(q, np.zeros(6), [0, 0, 0, 0, 0, 2.0])
    direction = np.sign(motion.joint_velocity(q, np.array([0, 0, 0, 0, 0, 2.0]))[0][5])
    if direction < 0:  # the wrist's sign convention: push the other way
        step = motion.step(q, np.zeros(6), [0, 0, 0, 0, 0, -2.0])
    assert step.outcome == rc.JOINT_LIMIT
    assert "puma_joint_6 would pass its limit" in step.detail
    np.testing.assert_array_equal(step.q, q)
    np.testing.assert_array_equal(step.qdot, np.zeros(6))
    back = motion.step(q, np.zeros(6), [0, 0, 0, 0, 0, -2.0 * direction])
    assert back.outcome == rc.MOVING and abs(back.q[5]) < abs(q[5])


def test_motion_slows_then_stops_towards_the_stretched_arm_singularity():
    motion = resolved_rate()
    q, qdot = START.copy(), np.zeros(6)
    outcomes, conditions = [], []
    for _ in range(3000):  # reach out along world x (tool -x) until the arm is stretched
        step = motion.step(q, qdot, [-0.2, 0, 0, 0, 0, 0])
        outcomes.append(step.outcome)
        conditions.append(step.condition)
        q, qdot = step.q, step.qdot
        if step.outcome == rc.SINGULARITY:
            break
    assert rc.SLOWED in outcomes
    assert outcomes[-1] == rc.SINGULARITY
    assert "hard stop" in motion.step(q, qdot, [-0.2, 0, 0, 0, 0, 0]).detail
    lim = motion.limits
    span = lim.hard_stop_singularity_threshold - lim.lower_singularity_threshold
    assert conditions[-1] >= lim.hard_stop_singularity_threshold - rc.MIN_VELOCITY_SCALE * span
    away = motion.step(q, np.zeros(6), [0.2, 0, 0, 0, 0, 0])   # back out: allowed
    assert away.outcome in (rc.MOVING, rc.SLOWED) and np.any(away.qdot)


def test_positioning_error_is_stationary_with_the_configured_spread(rng):
    std = np.array([1e-3, 1e-3, 1e-3, 2e-3, 2e-3, 2e-3])
    error = rc.PositioningError(std, correlation_time=0.05, period=0.01, rng=rng)
    draws = np.array([error.step() for _ in range(20000)])
    np.testing.assert_allclose(draws.std(axis=0), std, rtol=0.06)
    lag1 = np.mean(draws[1:, 0] * draws[:-1, 0]) / draws[:, 0].var()
    assert lag1 == pytest.approx(np.exp(-0.01 / 0.05), abs=0.03)


def test_perturb_composes_a_small_differential_location_in_the_frames_own_axes():
    pose = puma560.forward_kinematics(START, CELL.gripper.tool_in_flange)
    moved = rc.perturb(pose, np.array([0.0, 0.0, 0.01, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(moved[:3, 3], pose[:3, 3] + 0.01 * pose[:3, 2])
    turned = rc.perturb(pose, np.array([0, 0, 0, 0, 0, 0.1]))
    np.testing.assert_allclose(turned[:3, 0] @ pose[:3, 1], np.sin(0.1))


# --- scenes and vision --------------------------------------------------------------------------
def test_the_default_scene_loads_with_its_objects_on_the_table():
    library = load_models()
    scene = load_scene(library, SCENE_FILE)
    assert len(scene.objects) == 3
    for obj in scene.objects:
        assert scene.table.contains(obj.footprint(library))
        assert obj.pose[2, 3] == scene.table.height


@pytest.mark.parametrize(("old", "new", "message"), [
    ("model: box,", "model: cube,", r"objects\[0\].model: unknown value 'cube'"),
    ("x: 0.62, y: -0.05", "x: 0.92, y: -0.05", r"objects\[0\]: .*not wholly on the table"),
    ("x: 0.72, y: 0.16", "x: 0.63, y: -0.04", r"objects\[1\]: the object overlaps 'box_1'"),
    ("deg(-39.42)", "deg(-120)", "initial_joints: joint 5 at -120.0 deg is past its limit"),
    ("name: wedge_1", "name: box_1", r"objects\[1\].name: a second object"),
    ("  height: 0.20", "  hieght: 0.20", r"table.height: missing"),
    ("yaw: deg(20)", "yaw: twenty", r"objects\[0\].yaw: expected a number"),
])
def test_bad_scene_files_are_refused_naming_the_file_and_problem(tmp_path, old, new, message):
    path = edited_copy(SCENE_FILE, tmp_path, old, new)
    with pytest.raises(ConfigError, match=message) as error:
        load_scene(load_models(), path)
    assert str(error.value).startswith(str(path))


def test_polygon_overlap_sees_crossing_and_containment():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    assert polygons_overlap(square, square + 0.5)
    assert polygons_overlap(square, square * 0.2 + 0.4)      # one inside the other
    assert not polygons_overlap(square, square + [1.5, 0])


def test_footprints_carry_centroid_and_folded_yaw_with_noise(rng):
    library = load_models()
    scene = load_scene(library, SCENE_FILE)
    obj = scene.objects[2]                                  # the L block: centroid offset
    prints = [footprint_of(0, obj, library, scene.vision, rng) for _ in range(2000)]
    xy = np.array([[f.x, f.y] for f in prints])
    centre = obj.pose[:2, :2] @ library[obj.model].footprint_origin + obj.pose[:2, 3]
    np.testing.assert_allclose(xy.mean(axis=0), centre, atol=4e-4)
    np.testing.assert_allclose(xy.std(axis=0), scene.vision.position_std, rtol=0.08)
    yaws = np.array([f.yaw for f in prints])
    assert np.all((yaws > -np.pi / 2) & (yaws <= np.pi / 2))
    assert np.mean(yaws) == pytest.approx(fold_half_turn(obj.yaw), abs=3e-3)
    assert fold_half_turn(np.radians(170)) == pytest.approx(np.radians(-10))
    assert fold_half_turn(np.pi / 2) == pytest.approx(np.pi / 2)
    assert fold_half_turn(-np.pi / 2) == pytest.approx(np.pi / 2)
