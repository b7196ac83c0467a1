"""The cell simulator stepped directly (pybullet, no ROS): geometry, motion, safety, seeds."""

import dataclasses
import re

import numpy as np
import pybullet
import pytest
import yaml
from sim_tools import (
    CELL_FILE,
    LOOKING_DOWN,
    fingers_round_a_block,
    make_sim,
    quiet_cell_file,
    rotation_about_x,
    scene_file,
    tool_at,
)

import april_spmodel as sp
from april_description import names, puma560
from april_description.config_file import ConfigError
from april_description.models import load_models
from april_sim import simulation as sim_states
from april_sim.vision import footprints_of
from april_sim.world import ROBOT_GROUP, WORLD_GROUP


@pytest.fixture
def sims():
    """Simulations made in a test, closed after it."""
    made = []

    def make(*args, **kwargs):
        made.append(make_sim(*args, **kwargs))
        return made[-1]

    make.made = made
    yield make
    for sim in made:
        sim.close()


def sensor_origin(tool, sim, name):
    return (tool @ sim.cell.sensor(name).mount)[:3, 3]


# --- robot model --------------------------------------------------------------------------------
def test_pybullet_urdf_frames_match_the_dh_product(sims):
    sim = sims()
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = puma560.JOINT_LOWER + rng.uniform(0.05, 0.95, 6) * (puma560.JOINT_UPPER
                                                                 - puma560.JOINT_LOWER)
        sim.world.set_joints(q)
        frames = puma560.link_frames(q)
        for i in range(1, 7):
            # URDF link i is DH frame i-1 turned by q_i; DH frame i follows by the fixed part.
            link = sim.world.link_pose(f"puma_link_{i}") @ puma560.dh_fixed_part(i - 1)
            np.testing.assert_allclose(link, frames[i], atol=1e-6)
        np.testing.assert_allclose(sim.world.link_pose(names.TOOL_FRAME), sim.tool_pose(q),
                                   atol=1e-6)
        for name, sensor in sim.cell.sensors.items():
            np.testing.assert_allclose(sim.world.link_pose(names.sensor_frame(name)),
                                       sim.tool_pose(q) @ sensor.mount, atol=1e-6)


@pytest.mark.parametrize("opening", [0.0, 0.025, 0.08])
def test_pybullet_fingers_and_sensors_follow_the_opening(sims, opening):
    sim = sims()
    sim.world.set_opening(opening)
    tool = sim.world.link_pose(names.TOOL_FRAME)
    for finger in names.FINGERS:
        frame = np.linalg.inv(tool) @ sim.world.link_pose(names.finger_frame(finger))
        np.testing.assert_allclose(frame[:3, 3], [0.0, sim.cell.gripper.finger_offset(
            finger, opening), 0.0], atol=1e-6)
    for name, mount in sim.cell.mounts(opening).items():
        np.testing.assert_allclose(sim.world.link_pose(names.sensor_frame(name)),
                                   tool @ mount, atol=1e-6)


def bullet_cast(world, origins, directions, length):
    """pybullet's rayTestBatch on the table and the objects (not the robot): distances (inf
    for none), the body. Its rays are in collision group 1 (WORLD_GROUP), which the static
    bodies' masks leave out in the world (they collide with the robot only): let them in."""
    for body in world.body_names:
        if body != world.robot:
            pybullet.setCollisionFilterGroupMask(body, -1, WORLD_GROUP,
                                                 WORLD_GROUP | ROBOT_GROUP,
                                                 physicsClientId=world.client)
    hits = []
    for start in range(0, len(origins), 1000):
        hits += pybullet.rayTestBatch(origins[start:start + 1000],
                                      (origins + directions * length)[start:start + 1000],
                                      collisionFilterMask=WORLD_GROUP,
                                      physicsClientId=world.client)
    bodies = np.array([h[0] for h in hits])
    return np.where(bodies >= 0, np.array([h[2] for h in hits]) * length, np.inf), bodies


def test_the_numpy_ray_cast_agrees_with_pybullets_on_the_objects(sims):
    """6,000 rays (5,400 from outside every body), aimed near the default scene's objects: where
    pybullet's rayTestBatch hits an object the numpy cast hits that object at the same
    distance (1e-9 m); where pybullet sees the table (a box with a collision margin: off
    by up to mm at grazing incidence) the numpy cast does too on 99 %, within 1e-6 m on
    95 %; where pybullet sees nothing so does the numpy cast but for under 1 % (the table's
    edges); each cast's reflectance is its body's."""
    sim = sims()
    world, rng = sim.world, np.random.default_rng(11)
    targets = np.concatenate([obj.pose[:3, 3] + [0, 0, 0.03] + rng.uniform(-0.1, 0.1, (2000, 3))
                              for obj in sim.scene.objects])
    origins = targets + rng.normal(0.0, 0.15, targets.shape)
    outside = np.ones(len(origins), bool)
    for body in np.unique(world.sensed.bodies):
        corners = world.sensed.triangles[world.sensed.bodies == body].reshape(-1, 3)
        outside &= ~np.all((origins > corners.min(axis=0) - 1e-3)
                           & (origins < corners.max(axis=0) + 1e-3), axis=1)
    origins, targets = origins[outside], targets[outside]
    directions = (targets - origins) / np.linalg.norm(targets - origins, axis=1)[:, None]
    dist, cos, reflectance, bodies = world.cast(origins, directions, 0.4)
    expected, expected_bodies = bullet_cast(world, origins, directions, 0.4)
    on_object = (expected_bodies >= 0) & (expected_bodies != world.table)
    assert on_object.sum() > 500
    np.testing.assert_array_equal(bodies[on_object], expected_bodies[on_object])
    np.testing.assert_allclose(dist[on_object], expected[on_object], rtol=0, atol=1e-9)
    on_table = expected_bodies == world.table
    assert on_table.sum() > 500
    agree = bodies[on_table] == world.table
    assert agree.mean() > 0.99
    close = np.abs(dist[on_table][agree] - expected[on_table][agree]) < 1e-6
    assert close.mean() > 0.95
    missed = expected_bodies < 0
    extra = bodies[missed][bodies[missed] >= 0]             # hits pybullet does not see:
    assert np.all(extra == world.table) and len(extra) < 0.01 * missed.sum()   # the box's
    hit = bodies >= 0
    assert np.all((cos[hit] > 0) & (cos[hit] <= 1)) and np.all(cos[~hit] == 0)
    assert reflectance[hit].tolist() == [world.reflectance[b] for b in bodies[hit].tolist()]


# --- ranges against known geometry --------------------------------------------------------------
def test_a_plane_at_a_known_distance_and_tilt(sims, tmp_path):
    sim = sims(quiet_cell_file(tmp_path), scene_file(tmp_path))
    for tilt in np.radians([0.0, 10.0, 20.0, 30.0]):
        tool = tool_at([0.65, 0.0, 0.30], LOOKING_DOWN @ rotation_about_x(tilt))
        readings = sim.read_sensors(tool)
        for name in ("rf", "lf"):
            frame = tool @ sim.cell.sensor(name).mount
            # Distance along the beam (sensor x) to the table top z = 0.20.
            expected = (frame[2, 3] - 0.20) / -frame[2, 0]
            assert readings[name].range == pytest.approx(expected, abs=1e-3), (name, tilt)
        if tilt == 0.0:  # the lateral sensors look level over an empty table: no return
            assert all(readings[n].range == np.inf for n in ("rc", "lc", "re", "le"))


def test_an_edge_under_the_beam(sims, tmp_path):
    """The RF beam swept across the block's +y top edge (at y = 0.03, top at z = 0.25)."""
    block = {"name": "b", "model": "block", "x": 0.65, "y": 0.0, "yaw": 0.0,
             "reflectance": 1.0}
    sim = sims(quiet_cell_file(tmp_path), scene_file(tmp_path, [block]))
    rf_offset = sim.cell.sensor("rf").mount[1, 3]
    ys = np.linspace(0.0, 0.06, 61)
    readings = np.array([
        sim.read_sensors(tool_at([0.65, y - rf_offset, 0.30]))["rf"].range for y in ys])
    on_top, off = ys <= 0.026, ys >= 0.036
    np.testing.assert_allclose(readings[on_top], 0.05, atol=2e-4)    # the top, 5 cm below
    np.testing.assert_allclose(readings[off], 0.10, atol=2e-4)       # the table, 10 cm
    between = readings[~on_top & ~off]
    assert np.all(np.isnan(between) | ((between > 0.05 - 2e-4) & (between < 0.10 + 2e-4)))
    changed = ys[np.abs(readings - 0.05) > 1e-3][0]
    assert 0.027 <= changed <= 0.033    # where the beam's spot (2.6 mm radius) meets the edge


def test_an_internal_sensor_sees_a_wall_between_the_fingers(sims, tmp_path):
    """A block between the fingers: RC reads the distance across to the block's side."""
    block = {"name": "b", "model": "block", "x": 0.65, "y": 0.0, "yaw": np.pi / 2,
             "reflectance": 1.0}       # 6 cm along world x (0.62 to 0.68), 10 cm along y
    cell = quiet_cell_file(tmp_path)
    data = yaml.safe_load(cell.read_text())
    data["gripper"]["opening"] = 0.12  # the 6 cm block fits between the fingers
    cell.write_text(yaml.safe_dump(data))
    sim = sims(cell, scene_file(tmp_path, [block]))
    # Tool turned a quarter about its z: the fingers close along world x, across the
    # block's 6 cm width, 5 mm off its middle, fingertips 2 cm below its top (z 0.23).
    quarter = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    tool = tool_at([0.65 + 0.005, 0.0, 0.23], LOOKING_DOWN @ quarter)
    frame = tool @ sim.cell.sensor("rc").mount
    assert abs(frame[0, 0]) == pytest.approx(1.0)           # RC looks along world x
    wall_x = 0.65 - 0.03 if frame[0, 0] > 0 else 0.65 + 0.03   # the side facing it
    expected = (wall_x - frame[0, 3]) / frame[0, 0]
    assert 0.02 < expected < 0.04                            # the finger is outside
    assert sim.read_sensors(tool)["rc"].range == pytest.approx(expected, abs=5e-4)


# --- the fingers --------------------------------------------------------------------------------
def test_the_fingers_move_at_their_speed_and_the_beams_are_cast_from_where_they_are(sims,
                                                                                    tmp_path):
    """Closing from 6 cm to nothing, 0.5 mm of opening a step (5 cm/s): RF, 4.5 cm from
    the block's +y top edge at the start, leaves the top (5 cm below it) for the table
    (10 cm) when its finger has carried it past the edge (and its spot, 5 mm wide there)."""
    block = {"name": "b", "model": "block", "x": 0.65, "y": 0.0, "yaw": 0.0,
             "reflectance": 1.0}
    sim = sims(quiet_cell_file(tmp_path), scene_file(tmp_path, [block]))
    tool = tool_at([0.65, 0.045, 0.30])
    g = sim.cell.gripper
    assert sim.set_gripper(0.0) == ""
    openings, readings = [sim.opening], [sim.read_sensors(tool)["rf"].range]
    for _ in range(130):
        step = sim.step()
        openings.append(step.opening)
        readings.append(sim.read_sensors(tool)["rf"].range)
    openings, readings = np.array(openings), np.array(readings)
    np.testing.assert_allclose(-np.diff(openings)[:120], g.opening_speed * 0.01, rtol=1e-9)
    assert openings[120] == 0.0 == openings[-1] and step.opening_velocity == 0.0
    rf_y = 0.045 + np.array([g.finger_centre_y("right", o) for o in openings])  # RF's world y
    np.testing.assert_allclose(readings[rf_y < 0.027], 0.05, atol=2e-4)
    np.testing.assert_allclose(readings[rf_y > 0.036], 0.10, atol=2e-4)
    assert step.state == sim_states.IDLE and sim.contact_count == 0


def round_a_block(sims, tmp_path, opening):
    """sim_tools.fingers_round_a_block, closed after the test."""
    sim, _ = fingers_round_a_block(tmp_path, opening)
    sims.made.append(sim)
    return sim


def test_fingers_that_would_close_on_an_object_are_refused_and_nothing_moves(sims, tmp_path):
    """The right finger's inner face 2.5 cm from the block's side: closing to 4 cm would
    touch it at 7 cm, and is refused before anything moves (the fingers' path probed every
    millimetre); 8 cm is clear."""
    sim = round_a_block(sims, tmp_path, 0.12)
    q = sim.q.copy()
    problem = sim.set_gripper(0.04)
    # (pybullet's collision margin makes it a millimetre early: the side of caution)
    assert re.match(r"refused opening 0.04 m: gripper_right_finger would touch b at an "
                    r"opening of 0.07[01]0 m \(from 0.1200 m.*\); gripper not moved$", problem)
    for _ in range(20):
        step = sim.step()
        assert step.state == sim_states.IDLE and step.opening == 0.12 and not step.contacts
    np.testing.assert_array_equal(sim.q, q)
    assert sim.contact_count == 0 and not sim.faulted
    assert sim.set_gripper(0.08) == ""              # still clear of the block
    for _ in range(100):
        assert sim.step().state == sim_states.IDLE
    assert sim.opening == 0.08 and sim.contact_count == 0


def test_a_finger_that_touches_while_the_arm_moves_is_a_contact(sims, tmp_path):
    """The fingers 1 cm from the block's sides; the arm moved along the opening (tool y):
    the right finger meets the block, and the robot stops as for any contact; the gripper
    is refused until the reset."""
    sim = round_a_block(sims, tmp_path, 0.08)
    for _ in range(300):
        sim.command("nominal", [0.0, 0.02, 0.0, 0.0, 0.0, 0.0])
        step = sim.step()
        if step.state == sim_states.CONTACT:
            break
    assert step.state == sim_states.CONTACT and sim.contact_count == 1
    assert step.detail.startswith("contact: gripper_right_finger touched b")
    assert "stopped after a contact" in sim.set_gripper(0.06)
    sim.reset()
    assert sim.opening == sim.opening_target == 0.12 and not sim.faulted


# --- motion -------------------------------------------------------------------------------------
def test_a_constant_twist_is_integrated_after_the_controller_delay(sims, tmp_path):
    sim = sims(quiet_cell_file(tmp_path), delay_samples=3, lag=0.015)
    start = sim.tool_pose()
    twist = np.array([0.0, 0.01, 0.02, 0.0, 0.0, 0.0])
    applied = []
    for _ in range(100):
        sim.command("nominal", twist)
        step = sim.step()
        applied.append(step.applied.copy())
    applied = np.array(applied)
    assert np.all(applied[:3] == 0.0) and applied[3, 2] > 0.0   # 3 samples of delay
    moved = start[:3, :3].T @ (sim.tool_pose()[:3, 3] - start[:3, 3])
    # to the first-order error of integrating joint velocities over 2 cm
    np.testing.assert_allclose(moved, applied[:, :3].sum(axis=0) * sim.config.period,
                               atol=1e-4)
    np.testing.assert_allclose(moved, twist[:3] * (1.0 - 0.03 - 0.015), atol=3e-4)
    assert step.state == sim_states.MOVING


def test_the_robot_halts_when_the_command_is_older_than_the_timeout(sims, tmp_path):
    sim = sims(quiet_cell_file(tmp_path))
    sim.command("nominal", [0.0, 0.0, 0.02, 0.0, 0.0, 0.0])
    steps = [sim.step() for _ in range(40)]
    moving = [s.state for s in steps[:10]]
    assert sim_states.MOVING in moving
    last = steps[-1]
    assert last.state == sim_states.IDLE
    assert "nominal twist older than 0.1 s: halted" in last.detail
    np.testing.assert_allclose(last.qdot, 0.0, atol=1e-6)
    np.testing.assert_allclose(steps[-1].tool_true, steps[-5].tool_true, atol=1e-7)


def test_joint_limits_hold_under_a_command_that_pushes_past_them(sims, tmp_path):
    sim = sims(quiet_cell_file(tmp_path))
    states, worst = [], np.inf
    for _ in range(600):
        sim.command("nominal", [0.0, 0.0, 0.0, 0.0, 0.0, 2.0])
        step = sim.step()
        states.append(step.state)
        worst = min(worst, puma560.limit_margin(step.q))
    assert sim_states.JOINT_LIMIT in states
    # With the gripper on the flange a turn about the tool z is joint 6 alone: it stops.
    assert states[-1] == sim_states.JOINT_LIMIT
    assert "puma_joint_6 would pass its limit" in step.detail
    assert "-266 to 266 deg" in step.detail
    # It stopped short of the limit by the controller's margin of 1 deg, and within one
    # step of it (2 rad/s for 0.01 s at most).
    assert np.radians(1.0) <= worst < np.radians(1.0) + 2.0 * 0.01
    np.testing.assert_array_equal(step.qdot, np.zeros(6))


def test_a_contact_stops_the_robot_and_is_counted_until_reset(sims):
    sim = sims()
    start = sim.q.copy()
    results = []
    for _ in range(500):     # down (tool z) onto the box under the tool, 5 cm/s
        sim.command("nominal", [0.0, 0.0, 0.05, 0.0, 0.0, 0.0])
        results.append(sim.step())
        if results[-1].state == sim_states.CONTACT:
            break
    hit = results[-1]
    assert hit.state == sim_states.CONTACT and sim.contact_count == 1
    assert "touched box_1" in hit.detail
    # The only contacts pybullet made are the robot's: the objects resting on the table
    # are not checked against it (static bodies collide with the robot only).
    touching = pybullet.getContactPoints(physicsClientId=sim.world.client)
    assert touching and all(sim.world.robot in (p[1], p[2]) for p in touching)
    assert hit.contacts and hit.contacts[0].distance <= 0.0
    frozen = sim.q.copy()
    for _ in range(20):      # commands are ignored while stopped
        sim.command("nominal", [0.0, 0.0, 0.05, 0.0, 0.0, 0.0])
        later = sim.step()
    np.testing.assert_array_equal(sim.q, frozen)
    assert later.state == sim_states.CONTACT and sim.contact_count == 1
    sim.reset()
    np.testing.assert_array_equal(sim.q, start)
    assert sim.step().state == sim_states.IDLE


def test_a_bad_command_stops_the_robot_and_says_what_was_wrong(sims, tmp_path):
    sim = sims(quiet_cell_file(tmp_path))
    for _ in range(10):
        sim.command("nominal", [0.0, 0.0, 0.02, 0.0, 0.0, 0.0])
        sim.step()
    problem = sim.command("correction", [0.0, np.nan, 0.0, 0.0, 0.0, 0.0])
    assert "refused correction twist" in problem and "not finite" in problem
    step = sim.step()
    assert step.state == sim_states.BAD_COMMAND and "robot stopped" in step.detail
    np.testing.assert_array_equal(step.qdot, np.zeros(6))
    np.testing.assert_array_equal(step.applied, np.zeros(6))


def test_the_reported_tool_pose_carries_the_positioning_error(sims, tmp_path):
    """reported = true (+) e, e ~ N(0, diag(positioning_std^2)) in the tool frame: with a
    correlation time of 0 each step draws afresh, so the sample's mean and spread of every
    component match the cell file's within 4.5 standard errors of N draws."""
    data = yaml.safe_load(CELL_FILE.read_text())
    data["robot"]["positioning_correlation_time"] = 0.0
    cell = tmp_path / "cell.yaml"
    cell.write_text(yaml.safe_dump(data))
    sim = sims(cell)
    draws = 400
    errors = []
    for _ in range(draws):
        step = sim.step()
        delta = np.linalg.inv(step.tool_true) @ step.tool_reported
        errors.append(np.concatenate([delta[:3, 3], sp.rotation_vector(delta[:3, :3])]))
    errors = np.array(errors)
    std = sim.cell.positioning_std
    assert np.all(np.abs(errors.mean(axis=0)) < 4.5 * std / np.sqrt(draws))
    # The sample std of N normal draws: relative standard error 1 / sqrt(2 (N - 1)).
    np.testing.assert_allclose(errors.std(axis=0, ddof=1) / std, 1.0,
                               atol=4.5 / np.sqrt(2 * (draws - 1)))
    # Independent from step to step: the lag-1 correlation is 0 within 4.5 / sqrt(N).
    lag1 = [np.corrcoef(errors[1:, i], errors[:-1, i])[0, 1] for i in range(6)]
    assert np.all(np.abs(lag1) < 4.5 / np.sqrt(draws))


# --- reproducibility ----------------------------------------------------------------------------
def _run(sim, steps=150):
    out = []
    for k in range(steps):
        sim.command("nominal", [0.0, 0.01 * np.sin(k / 20), 0.01, 0.0, 0.0, 0.02])
        step = sim.step()
        out.append([step.ranges[n].range for n in sim.cell.sensors] + list(step.q)
                   + list(step.tool_reported[:3, 3]))
    return np.array(out)


def test_the_same_seed_gives_the_same_run(sims):
    first, second = _run(sims(seed=11)), _run(sims(seed=11))
    np.testing.assert_array_equal(first, second)
    other = _run(sims(seed=12))
    assert not np.array_equal(first, other)


def test_the_vision_sees_a_still_scene_the_same_in_every_image_and_a_moved_one_anew(sims):
    """The vision's error is drawn once for each placement (a fixed camera's error over a
    still scene is its calibration's, not each frame's): every image after the first
    gives the same footprints, the first draw of the vision's stream (as the offline
    loop takes it), whatever the steps between; an object placed anew draws anew."""
    sim = sims(seed=11)
    first = sim.footprints()
    for _ in range(30):
        sim.step()
    again = sim.footprints()
    assert [(f.x, f.y, f.yaw, f.length, f.middle) for f in again] == [
        (f.x, f.y, f.yaw, f.length, f.middle) for f in first]
    again[0].covariance[0, 0] = 1.0                  # a copy: the next image is unchanged
    assert sim.footprints()[0].covariance[0, 0] == first[0].covariance[0, 0]
    draw = footprints_of(sim.scene.objects, sim.library, sim.scene.vision,
                         np.random.default_rng(np.random.SeedSequence(11).spawn(3)[2]))
    assert [(f.x, f.y) for f in draw] == [(f.x, f.y) for f in first]
    moved = sim.scene.objects[0].pose.copy()
    moved[0, 3] += 0.01
    sim.scene = dataclasses.replace(sim.scene, objects=(dataclasses.replace(
        sim.scene.objects[0], pose=moved), *sim.scene.objects[1:]))
    anew = sim.footprints()[0]
    assert anew.x != first[0].x and abs(anew.x - first[0].x - 0.01) < 5 * np.sqrt(
        anew.covariance[0, 0])


# --- bad files ----------------------------------------------------------------------------------
def test_a_scene_that_puts_the_robot_in_contact_is_refused(tmp_path):
    with pytest.raises(ValueError, match="the robot starts in contact: .* touches table"):
        make_sim(scene_path=scene_file(tmp_path, table_height=0.45))
    assert not pybullet.isConnected(0) or pybullet.getConnectionInfo(0)["isConnected"] == 0


def test_a_bad_scene_file_is_refused_naming_it(tmp_path):
    path = tmp_path / "scene.yaml"
    path.write_text("table: {centre: [0.65, 0.0], size: [0.5, 0.7], height: 0.2}\n"
                    "robot: {initial_joints: [0, 0, 0, 0, 0, 0]}\n"
                    "objects:\n  - {name: a, model: sphere, x: 0.6, y: 0.0}\n")
    known = ", ".join(sorted(load_models().names()))
    with pytest.raises(ConfigError, match=rf"{path}: objects\[0\].model: unknown value "
                                          rf"'sphere' \(known: {known}\)"):
        make_sim(scene_path=path)


def test_a_render_shows_the_table_and_the_objects_where_the_camera_looks(sims):
    """From 1.5 m over the table, looking down, the image is the size asked and a large
    part of it is table (its brown, shaded: red > green > blue) with the objects' blue on
    it; looking up from the table, into the empty sky, neither."""
    sim = sims()

    def shares(image):
        rgb = image.reshape(-1, 3).astype(int)
        brown = (rgb[:, 0] > rgb[:, 1] + 10) & (rgb[:, 1] > rgb[:, 2] + 10)
        blue = (rgb[:, 2] > rgb[:, 0] + 40)
        return brown.mean(), blue.mean()

    down = sim.world.render([0.65, 0.0, 1.5], [0.65, 0.0, 0.0], width=160, height=120)
    assert down.shape == (120, 160, 3) and down.dtype == np.uint8
    brown, blue = shares(down)
    assert brown > 0.1 and blue > 0.01        # the table is about a fifth of the view
    up = sim.world.render([0.65, 0.0, 0.5], [0.65, 0.0, 3.0], width=160, height=120)
    assert shares(up) == (0.0, 0.0)
