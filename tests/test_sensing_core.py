"""The sensing core without a simulator: goals, motions on synthetic observations, the
sequencer's checks, the error measures and the inverse kinematics it plans with."""

import inspect
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis.extra.numpy import arrays
from hypothesis.strategies import floats as st_floats

import april_spmodel as sp
from april_description import puma560, robot_states
from april_description.cell import load_cell
from april_description.models import load_models
from april_description.parameters import defaults, describe, markdown
from april_sensing import goals
from april_sensing import motions as mo
from april_sensing import observations as ob
from april_sensing import planning as pl
from april_sensing import recovery as rc
from april_sensing import runner as rn
from april_sensing import strategies as st
from april_sensing.runner import ABORTED, CANCELED, SUCCEEDED, DriverSample, GoalRunner, Sequencer
from april_sim.scene import load_scene

CELL = load_cell()
SETTINGS = pl.Settings.from_cell(CELL)
TOOL_COV = np.diag([1e-6] * 3 + [4e-6] * 3)
DOWN = np.array([0.6, 0.0, 0.31, 0.0, np.pi / 2, 0.0])   # a pose (only its numbers matter)
#: The default scene's start: a goal planned from there reaches the box.
START_JOINTS = load_scene(load_models()).initial_joints
DOCS = Path(__file__).resolve().parents[1] / "docs"


def observation(time, tool=DOWN, reading=0.05, variance=1e-6, **kwargs):
    # Each stamp's readings 1e-9 time m off the asked one: a noisy sensor never repeats a
    # reading bit for bit (five repeats are a stuck sensor: april_sensing.sensor_watch).
    ranges = {n: ob.Reading(reading + 1e-9 * time, variance) for n in CELL.sensors}
    ranges.update(kwargs.pop("ranges", {}))
    return ob.Observation(time=time, tool=np.asarray(tool, dtype=float), tool_cov=TOOL_COV,
                          ranges=ranges, **kwargs)


def goal_fields(**changes):
    x = np.array([0.62, -0.05, 0.26, 0.0, 0.0, 0.3])
    position, quaternion, ros_cov = sp.to_pose_with_covariance(x, np.eye(6) * 1e-4)
    fields = dict(kind=sp.PLANE, position=position, quaternion=quaternion,
                  ros_covariance=ros_cov.ravel(), length=0.0, standoff=0.05,
                  speed_limit=0.0, timeout=0.0)
    fields.update(changes)
    return fields


def test_a_good_goal_is_taken_with_the_servers_defaults():
    goal = goals.check_goal(**goal_fields(), settings=SETTINGS)
    assert goal.kind == sp.PLANE and goal.length == goals.DEFAULT_PLANE_REGION
    np.testing.assert_allclose(goal.hypothesis[:3], [0.62, -0.05, 0.26])
    np.testing.assert_allclose(np.diag(goal.hypothesis_cov), 1e-4, rtol=1e-9)


@pytest.mark.parametrize(("changes", "message"), [
    ({"kind": 7}, "kind 7: unknown (VERTEX=0, EDGE=1, PLANE=2)"),
    ({"standoff": float("nan")}, "standoff is not finite"),
    ({"position": [0.6, float("inf"), 0.2]}, "hypothesis.pose.position is not finite"),
    ({"quaternion": [0.0, 0.0, 0.0, 0.5]}, "norm 0.500000, not a unit quaternion"),
    ({"ros_covariance": -np.eye(6).ravel()}, "hypothesis.covariance: "),
    ({"standoff": 0.35}, "standoff 0.35 m is outside the frontal sensors' range (0.02, 0.3)"),
    ({"standoff": 0.022}, "within the guard distance"),
    ({"length": 0.05, "opening": 0.06},
     "the region must hold the frontal pair, 0.072 m apart at an opening of 0.06 m"),
    ({"length": 0.01}, "the region must hold the frontal pair, 0.012 m apart at an opening "
                       "of 0 m (the opening the server chose)"),
    ({"kind": sp.EDGE, "length": 0.09, "opening": 0.06},
     "an edge needs the edge length, at least 0.112 m"),
    ({"kind": sp.EDGE, "length": 0.05}, "an edge needs the edge length, at least 0.052 m"),
    ({"speed_limit": -1.0}, "speed_limit is -1.0: must be >= 0"),
    ({"opening": 0.09}, "opening 0.09 m is outside the gripper's travel [0, 0.08] m"),
    ({"opening": float("nan")}, "opening is not finite"),
    ({"opening": -0.01}, "opening is -0.01: must be >= 0"),
    ({"kind": sp.EDGE, "length": 0.16, "width": float("inf")}, "width is not finite"),
    ({"quaternion": [1.0, 0.0, 0.0, 0.0]}, "the face normal (frame z) points down"),
])
def test_bad_goals_are_refused_naming_the_field(changes, message):
    with pytest.raises(ob.SensingError) as error:
        goals.check_goal(**goal_fields(**changes), settings=SETTINGS)
    assert error.value.cause == ob.BAD_GOAL
    assert message in str(error.value)


@pytest.mark.parametrize(("changes", "opening"), [
    ({}, 0.06),                                          # the default region, 10 cm
    ({"length": 0.082}, 0.06),                           # 72 mm and 5 mm each side
    ({"length": 0.05}, 0.028),                           # 50 - 2 x 5 - 12 mm
    ({"length": 0.03}, 0.008),                           # a 3 cm face: 20 mm apart
    ({"length": 0.015}, 0.0),                            # fingers together: 12 mm
    ({"length": 0.03, "opening": 0.01}, 0.01),           # the goal's own
    ({"kind": sp.EDGE, "length": 0.16}, 0.06),           # face room unknown: the default
    ({"kind": sp.EDGE, "length": 0.16, "width": 0.2}, 0.06),
    ({"kind": sp.EDGE, "length": 0.16, "width": 0.03}, 0.008),  # sensed 15 mm in
    ({"kind": sp.EDGE, "length": 0.09}, 0.038),          # 90 - 2 x 20 - 12 mm along it
    ({"kind": sp.VERTEX, "length": 0.12, "width": 0.05}, 0.028),
])
def test_the_server_chooses_the_largest_opening_the_face_allows(changes, opening):
    goal = goals.check_goal(**goal_fields(**changes), settings=SETTINGS)
    assert goal.opening == pytest.approx(opening, abs=1e-12)
    assert SETTINGS.at_opening(goal.opening).pair_span == pytest.approx(opening + 0.012)


def test_an_edge_of_a_narrow_face_is_sensed_halfway_across_it():
    assert goals.face_inset(SETTINGS, 0.0) == SETTINGS.face_inset == 0.055
    assert goals.face_inset(SETTINGS, 0.2) == 0.055
    assert goals.face_inset(SETTINGS, 0.03) == 0.015
    assert goals.edge_opening(SETTINGS, 0.16, 0.03) == pytest.approx(0.008)


@pytest.mark.parametrize("opening", [0.0, 0.008, 0.03, 0.08])
def test_the_settings_at_an_opening_follow_the_fingers_and_scale_c2_to_the_span(opening):
    at = SETTINGS.at_opening(opening)
    for name, mount in CELL.mounts(opening).items():
        np.testing.assert_allclose(sp.location_to_matrix(at.mounts[name]), mount, atol=1e-12)
    assert at.pair_span == pytest.approx(opening + 0.012) == pytest.approx(
        at.span_at(opening))
    assert at.opening == opening and at.design_span == pytest.approx(0.072)
    assert SETTINGS.pair_span == pytest.approx(0.072)          # the server's: the default
    gain = at.frontal_compliance(0.05).gain
    np.testing.assert_array_equal(gain[2], [SETTINGS.c1] * 2)
    np.testing.assert_allclose(gain[3], np.array([-1.0, 1.0]) * SETTINGS.c2 * 0.072
                               / (opening + 0.012), rtol=1e-12)
    np.testing.assert_array_equal(SETTINGS.frontal_compliance(0.05).gain,
                                  pl.law.frontal_gain(SETTINGS.c1, SETTINGS.c2))
    with pytest.raises(ValueError, match="outside the gripper's travel"):
        SETTINGS.at_opening(0.1)


def narrow_goal(**changes):
    """A plane goal on a 3 cm face: the fingers to 8 mm first."""
    return goals.check_goal(**goal_fields(length=0.03, **changes), settings=SETTINGS)


def test_the_fingers_go_to_the_goals_opening_first_the_arm_held_still():
    """The motion "opening": zero twists asking for 8 mm until the driver's opening is
    there, then the plane's transfer, with the settings at 8 mm."""
    sequencer = Sequencer(narrow_goal(), SETTINGS)
    assert sequencer.settings.pair_span == pytest.approx(0.020)
    tool = sp.matrix_to_location(puma560.forward_kinematics(START_JOINTS,
                                                            SETTINGS.tool_in_flange))
    commands = [sequencer.start(observation(0.0, tool, opening=0.06, joints=START_JOINTS))]
    openings = 0.06 - 0.0005 * np.arange(1, 200)              # 5 cm/s
    for k, opening in enumerate(openings, start=1):
        commands.append(sequencer.step(observation(0.01 * k, tool, opening=opening,
                                                   joints=START_JOINTS)))
        if commands[-1].opening is None:
            break
    asking = commands[:-1]
    assert all(c.opening == 0.008 and not np.any(c.twist) and c.compliance is None
               for c in asking)
    # within opening_tolerance (0.5 mm) of 8 mm: on to the plane's motions
    assert opening == pytest.approx(0.008 + SETTINGS.opening_tolerance)
    assert sequencer.motions == ("opening", "transfer")
    assert SETTINGS.at_opening(0.06) is SETTINGS


def test_fingers_already_at_the_opening_are_not_moved_and_a_lateral_sensor_guards_them():
    sequencer = Sequencer(narrow_goal(), SETTINGS)
    tool = sp.matrix_to_location(puma560.forward_kinematics(START_JOINTS,
                                                            SETTINGS.tool_in_flange))
    first = sequencer.start(observation(0.0, tool, opening=0.008, joints=START_JOINTS))
    assert first.opening is None and sequencer.motions == ("transfer",)
    sequencer = Sequencer(narrow_goal(), SETTINGS)
    sequencer.start(observation(0.0, tool, opening=0.06, joints=START_JOINTS))
    near = {"re": ob.Reading(0.02, 1e-8)}             # something beside the right finger
    with pytest.raises(ob.SensingError, match="re read 0.02 m, nearer than the guard "
                                              "distance 0.025 m, during the opening") as error:
        sequencer.step(observation(0.01, tool, opening=0.05, joints=START_JOINTS,
                                   ranges=near))
    assert error.value.cause == ob.OBSTACLE
    with pytest.raises(ob.SensingError, match="does not say where its fingers are") as error:
        Sequencer(narrow_goal(), SETTINGS).start(observation(0.0, tool, joints=START_JOINTS))
    assert error.value.cause == ob.ROBOT_STOPPED


def test_a_previous_estimate_must_be_of_the_same_kind_and_fusable():
    """Refused when of another kind or singular where the kind binds; else taken as the
    estimate to fuse with, its location and SPmodel covariance as given."""
    fields = goal_fields()
    previous = (sp.EDGE, fields["position"], fields["quaternion"], np.eye(6).ravel())
    with pytest.raises(ob.SensingError, match="previous.kind 1 differs from kind 2"):
        goals.check_goal(**fields, settings=SETTINGS, previous=previous)
    singular = (sp.PLANE, fields["position"], fields["quaternion"], np.zeros(36))
    with pytest.raises(ob.SensingError, match="singular in the components the plane binds"):
        goals.check_goal(**fields, settings=SETTINGS, previous=singular)
    fine = (sp.PLANE, fields["position"], fields["quaternion"], np.eye(6).ravel() * 1e-6)
    x_previous, cov_previous = goals.check_goal(**fields, settings=SETTINGS,
                                                previous=fine).previous
    np.testing.assert_allclose(x_previous, [0.62, -0.05, 0.26, 0.0, 0.0, 0.3], atol=1e-12)
    np.testing.assert_array_equal(cov_previous, np.eye(6) * 1e-6)


def test_the_settings_defaults_are_the_parameter_tables():
    settings = pl.Settings.from_cell(CELL)
    assert {name: getattr(settings, name) for name in pl.PARAMETERS} == defaults(pl.PARAMETERS)
    changed = pl.Settings.from_cell(CELL, c1=-5.0, goal_timeout=30.0)
    assert (changed.c1, changed.goal_timeout, changed.c2) == (-5.0, 30.0, settings.c2)


def test_the_docs_and_the_servers_docstring_list_the_parameters_from_their_tables():
    """docs/sensing.md's parameter table is the tables rendered, row for row, and the
    node's docstring lists each parameter as ``describe`` renders it."""
    from april_sensing.sensing_node import NODE_PARAMETERS, SERVER_PARAMETERS, SensingServerNode
    assert SERVER_PARAMETERS == {**NODE_PARAMETERS, **pl.PARAMETERS}
    section = (DOCS / "sensing.md").read_text().split("\n## Parameters\n", 1)[1]
    section = section.split("\n## ", 1)[0]
    table = "\n".join(line for line in section.splitlines() if line.startswith("|"))
    assert table == markdown(SERVER_PARAMETERS)
    doc = inspect.getdoc(SensingServerNode)
    assert all(line in doc for line in describe(SERVER_PARAMETERS, indent="").splitlines())
    assert ("crossing_speed (double, 0.0001 to 0.05; default 0.004): Speed of the guarded "
            "motion across an edge, m/s") in doc


def test_servo_twist_points_at_the_target_and_respects_the_speed_limits():
    target = sp.oplus(DOWN, [0.3, 0.0, 0.0, 0.0, 0.0, 0.5])
    twist, distance, angle = pl.servo_twist(DOWN, target, 0.05, 0.4, 2.0)
    np.testing.assert_allclose(twist, [0.05, 0, 0, 0, 0, 0.4], atol=1e-12)
    assert distance == pytest.approx(0.3) and angle == pytest.approx(0.5)
    near = sp.oplus(DOWN, [0.001, -0.002, 0.0, 0.0, 0.0, 0.0])
    twist, _, _ = pl.servo_twist(DOWN, near, 0.05, 0.4, 2.0, free=ob.COMPLIANT_FREE)
    np.testing.assert_allclose(twist, [0.002, -0.004, 0, 0, 0, 0], atol=1e-12)


def test_servo_twist_reports_the_angle_left_about_every_axis():
    """The angle returned is the norm of the whole rotation error, about tool x and y as
    about z; the distance that of the translation."""
    target = sp.oplus(DOWN, [0.0, 0.02, 0.0, 0.3, 0.0, 0.0])
    twist, distance, angle = pl.servo_twist(DOWN, target, 0.05, 0.4, 1.0)
    assert distance == pytest.approx(0.02) and angle == pytest.approx(0.3)
    np.testing.assert_allclose(twist, [0, 0.02, 0, 0.3, 0, 0], atol=1e-12)
    tilted = sp.oplus(DOWN, [0.0, 0.0, 0.0, 0.0, 0.2, 0.0])
    assert pl.servo_twist(DOWN, tilted, 0.05, 0.4, 1.0)[2] == pytest.approx(0.2)


def test_a_sensors_spot_is_along_its_beam_in_the_tool_frame():
    """``spot`` is the mount's origin plus ``distance`` along its beam (the mount's x)."""
    for name, sensor in CELL.sensors.items():
        mount = sensor.mount
        np.testing.assert_allclose(SETTINGS.spot(name, 0.05),
                                   mount[:3, 3] + 0.05 * mount[:3, 0], atol=1e-12)
        np.testing.assert_allclose(SETTINGS.spot(name, 0.0), mount[:3, 3], atol=1e-12)


def test_the_fitting_opening_is_to_the_micrometre():
    """Room for 28.0004 mm of opening gives 28 mm: rounded to the micrometre; past the
    default opening or below the travel it is clipped."""
    assert pl.fitting_opening(SETTINGS, 0.05) == pytest.approx(0.028, abs=1e-12)
    assert pl.fitting_opening(SETTINGS, 0.05 + 4e-7) == 0.028
    assert pl.fitting_opening(SETTINGS, 0.05 + 6e-7) == 0.028001
    assert pl.fitting_opening(SETTINGS, 1.0) == SETTINGS.default_opening
    assert pl.fitting_opening(SETTINGS, 0.001) == SETTINGS.travel[0] == 0.0


def drive(generator, observations):
    """Send observations to a motion until it returns; the commands it gave, its value."""
    commands = [next(generator)]
    for obs in observations:
        try:
            commands.append(generator.send(obs))
        except StopIteration as done:
            return commands, done.value
    raise AssertionError("the motion did not end")


def test_a_guarded_approach_stops_when_both_frontal_sensors_are_in_reach():
    run = mo.Run(SETTINGS, observation(0.0, reading=float("inf")))
    far = [observation(0.01 * k, reading=float("inf")) for k in range(1, 5)]
    near = observation(0.05, ranges={"rf": ob.Reading(0.06, 1e-6),
                                     "lf": ob.Reading(0.062, 1e-6)})
    commands, last = drive(mo.guarded_approach(run, 0.05, 0.1, "approach"), [*far, near])
    assert last is near
    assert all(c.compliance is None and c.twist[2] == SETTINGS.approach_speed
               for c in commands)
    assert run.motions == ["guarded approach"]


def test_a_guarded_approach_that_meets_nothing_ends_not_found():
    run = mo.Run(SETTINGS, observation(0.0, reading=float("inf")))
    moving = (observation(0.01 * k, tool=DOWN + [0, 0, -0.005 * k, 0, 0, 0],
                          reading=float("inf")) for k in range(1, 100))
    with pytest.raises(ob.SensingError) as error:
        drive(mo.guarded_approach(run, 0.05, 0.1, "approach"), moving)
    assert error.value.cause == ob.NOT_FOUND
    assert "no surface within 0.062 m of the frontal sensors" in str(error.value)
    assert "rf +inf (no return)" in str(error.value)


def test_a_guarded_approach_ends_when_a_frontal_sensor_reads_nan_for_invalid_time():
    """A frontal beam that reads NaN (no valid distance) leaves its finger unguarded
    towards the face: the approach ends NOT_FOUND once it has for invalid_time, and a
    shorter spell (a spot passing an edge) does not end it."""
    def reading(t, lf):
        return observation(t, ranges={"rf": ob.Reading(0.12, 1e-6),
                                      "lf": ob.Reading(lf, 1e-6)})
    run = mo.Run(SETTINGS, reading(0.0, 0.12))
    spell = [reading(0.01 * k, float("nan")) for k in range(1, 10)]     # 0.08 s: on
    back = [reading(0.1 + 0.01 * k, 0.12) for k in range(3)]
    steady = [reading(0.2 + 0.01 * k, float("nan")) for k in range(40)]
    sent = []

    def fed():
        for obs in [*spell, *back, *steady]:
            sent.append(obs.time)
            yield obs

    with pytest.raises(ob.SensingError) as error:
        drive(mo.guarded_approach(run, 0.05, 1.0, "approach"), fed())
    assert error.value.cause == ob.NOT_FOUND
    assert sent[-1] == pytest.approx(0.4)      # 0.2 s of the steady NaN, not of the spell
    message = str(error.value)
    assert "lf read no valid distance (NaN) for 0.20 s during the guarded approach" in message
    assert SETTINGS.invalid_time == 0.2


def test_every_motion_stops_for_a_sensor_nearer_than_the_guard_distance():
    run = mo.Run(SETTINGS, observation(0.0, reading=float("inf")))
    close = observation(0.01, reading=float("inf"), ranges={"re": ob.Reading(0.021, 1e-6)})
    with pytest.raises(ob.SensingError) as error:
        drive(mo.guarded_approach(run, 0.05, 0.1, "approach"), [close])
    assert error.value.cause == ob.OBSTACLE
    assert "re read 0.021 m, nearer than the guard distance 0.025 m" in str(error.value)


def test_a_retreat_that_starts_inside_the_guard_distance_moves_off_unless_it_comes_nearer():
    """A motion that stopped at the guard leaves a sensor inside it: the retreat of the
    next goal still moves off (up, in world z), and stops only for a sensor nearer than
    where it started by more than RETREAT_SLACK; others keep the guard distance."""
    stuck = {"re": ob.Reading(0.022, 1e-6)}
    run = mo.Run(SETTINGS, observation(0.0, ranges=stuck))
    assert mo.retreat_floors(run.obs, SETTINGS.guard_distance) == pytest.approx(
        {"re": 0.022 - mo.RETREAT_SLACK})
    target = DOWN + np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0])
    motion = mo.transfer(run, target, "approach", reference_height=DOWN[2])
    noisy = [observation(0.01 * k, ranges={"re": ob.Reading(0.022 - 0.0005 * (k % 2), 1e-6)})
             for k in range(1, 6)]
    commands = [next(motion)] + [motion.send(o) for o in noisy]
    assert run.motions == ["retreat"] and all(c.twist[:3] @ c.twist[:3] > 0 for c in commands)
    for reading, sensor in ((0.022 - mo.RETREAT_SLACK - 0.0005, "re"), (0.024, "rf")):
        run = mo.Run(SETTINGS, observation(0.0, ranges=stuck))
        motion = mo.transfer(run, target, "approach", reference_height=DOWN[2])
        next(motion)
        with pytest.raises(ob.SensingError) as error:
            motion.send(observation(0.01, ranges={**stuck, sensor: ob.Reading(reading, 1e-6)}))
        assert error.value.cause == ob.OBSTACLE and f"{sensor} read" in str(error.value)
        assert "during the retreat" in str(error.value)


def crossing_observations(edge_at: float, spike_at=None, noise=0.0, seed=0):
    """The rf reading over a guarded crossing at 1 mm per sample: the face (5 cm) until
    ``edge_at`` mm, then the table (11 cm); a single spike at ``spike_at``."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(1, 200):
        tool = DOWN + [0.001 * k, 0, 0, 0, 0, 0]
        d = 0.05 if k < edge_at else 0.11
        if k == spike_at:
            d = 0.058
        out.append(observation(0.01 * k, tool=tool, reading=d + rng.normal(0.0, noise)))
    return out


def test_a_crossing_stores_the_last_point_on_the_face_and_ignores_one_spike():
    run = mo.Run(SETTINGS, observation(0.0))
    motion = mo.cross_edge(run, "rf", [1.0, 0.0, 0.0], 0.15, "cross edge", "crossing")
    commands, crossing = drive(motion, crossing_observations(edge_at=60, spike_at=30))
    assert crossing.on_face.time == pytest.approx(0.59)   # the last sample before the edge
    assert crossing.off_face.time == pytest.approx(0.01 * (60 + SETTINGS.jump_samples - 1))
    assert crossing.face_distance == pytest.approx(0.05, abs=2e-4)   # the spike is averaged
    assert crossing.travelled == pytest.approx(0.059)
    assert all(c.compliance is None for c in commands)
    np.testing.assert_allclose(commands[-1].twist[:3], [SETTINGS.crossing_speed, 0, 0])


def test_a_crossing_that_starts_off_the_face_or_finds_no_edge_is_not_found():
    run = mo.Run(SETTINGS, observation(0.0, reading=float("inf")))
    motion = mo.cross_edge(run, "rf", [1.0, 0.0, 0.0], 0.05, "cross edge", "crossing")
    with pytest.raises(ob.SensingError, match="rf read \\+inf .* at the start of the crossing"):
        drive(motion, [])
    run = mo.Run(SETTINGS, observation(0.0))
    motion = mo.cross_edge(run, "rf", [1.0, 0.0, 0.0], 0.05, "cross edge", "crossing")
    with pytest.raises(ob.SensingError) as error:
        drive(motion, crossing_observations(edge_at=1000))
    assert error.value.cause == ob.NOT_FOUND and "saw no edge in 0.05" in str(error.value)


def test_a_compliant_motion_ends_when_a_beam_leaves_the_surface_or_its_range():
    compliance = SETTINGS.frontal_compliance(0.05)
    for reading, cause in ((0.09, ob.NOT_FOUND), (float("inf"), ob.OUT_OF_RANGE)):
        run = mo.Run(SETTINGS, observation(0.0))
        off = [observation(0.01 * k, ranges={"lf": ob.Reading(reading, 1e-6)})
               for k in range(1, 40)]
        with pytest.raises(ob.SensingError) as error:
            drive(mo.settle(run, compliance, "align", "compliant approach"), off)
        assert error.value.cause == cause and "lf read" in str(error.value)


def test_settling_waits_for_the_standoff_and_returns_the_window():
    compliance = SETTINGS.frontal_compliance(0.05)
    run = mo.Run(SETTINGS, observation(0.0, reading=0.056))
    approaching = [observation(0.01 * k, reading=0.05 + 0.006 * np.exp(-k / 10))
                   for k in range(1, 200)]
    commands, window = drive(mo.settle(run, compliance, "align", "compliant approach"),
                             approaching)
    assert all(c.compliance is compliance for c in commands)
    means = np.mean([o.ranges["rf"].range for o in window])
    assert abs(means - 0.05) <= SETTINGS.settle_tolerance
    assert window[-1].time - window[0].time >= SETTINGS.settle_time - 1e-9


def test_the_sequencer_stops_for_contact_a_stopped_robot_a_timeout_and_a_silent_controller():
    goal = goals.check_goal(**goal_fields(timeout=5.0), settings=SETTINGS)
    cases = [
        (observation(0.02, contact=True, robot_fault="contact: finger touched box_1"),
         ob.CONTACT, "finger touched box_1"),
        (observation(0.02, robot_fault="puma_joint_5 would pass its limit"),
         ob.ROBOT_STOPPED, "joint_5"),
        (observation(6.0), ob.TIMEOUT, "longer than 5 s"),
    ]
    for obs, cause, text in cases:
        sequencer = Sequencer(goal, SETTINGS)
        sequencer.start(observation(0.0, reading=float("inf")))
        with pytest.raises(ob.SensingError) as error:
            sequencer.step(obs)
        assert error.value.cause == cause and text in str(error.value)
    sequencer = Sequencer(goal, SETTINGS)
    sequencer.start(observation(0.0))
    sequencer.step(observation(0.1, compliance_time=0.1))
    # as if the motion now needed compliance, and the controller took it at t = 0
    sequencer.command = ob.Command(ob.STOP, SETTINGS.frontal_compliance(0.05), "align", 0)
    sequencer.compliance_applied(observation(0.0))
    with pytest.raises(ob.SensingError) as error:
        sequencer.step(observation(0.7, compliance_time=0.1))
    assert error.value.cause == ob.CONTROLLER_SILENT
    assert "the last is 0.60 s old" in str(error.value)


def test_a_pose_out_of_reach_is_refused_before_any_motion():
    far = goal_fields(position=[1.3, 0.0, 0.3])
    sequencer = Sequencer(goals.check_goal(**far, settings=SETTINGS), SETTINGS)
    start = np.radians([8.91, 35.93, -172.03, 0.0, -43.90, 8.91])
    with pytest.raises(ob.SensingError) as error:
        sequencer.start(observation(0.0, joints=start))
    assert error.value.cause == ob.OUT_OF_REACH


@pytest.mark.parametrize("kind", [sp.VERTEX, sp.EDGE, sp.PLANE])
def test_bound_error_is_the_bound_part_of_a_small_differential_location(kind):
    rng = np.random.default_rng(kind)
    b = sp.binding_matrix(kind)
    free = np.eye(6) - b.T @ b
    for _ in range(20):
        x = np.concatenate([rng.uniform(-1, 1, 3), rng.uniform(-1.2, 1.2, 3)])
        e = rng.normal(0.0, 1e-4, 6)
        truth = sp.oplus(sp.oplus(x, e), free @ rng.normal(0.0, 0.3, 6) * [1, 1, 1, 0, 0, 0])
        if kind == sp.PLANE:       # a plane's frame may also turn about its normal
            truth = sp.oplus(truth, [0, 0, 0, 0, 0, rng.uniform(-3, 3)])
        np.testing.assert_allclose(sp.bound_error(kind, x, truth), b @ e, atol=2e-7)
    cov = np.eye(6) * 1e-8
    assert sp.nees(kind, x, cov, sp.oplus(x, np.full(6, 1e-4))) == pytest.approx(len(b),
                                                                             rel=1e-3)


def test_inverse_kinematics_reaches_a_pose_and_reports_its_margin():
    q0 = np.radians([8.91, 35.93, -172.03, 0.0, -43.90, 8.91])
    tool = CELL.gripper.tool_in_flange
    target = puma560.forward_kinematics(q0 + np.radians([5, -4, 6, 10, 8, -20]), tool)
    q, converged = puma560.inverse_kinematics(target, q0, tool)
    assert converged
    np.testing.assert_allclose(puma560.forward_kinematics(q, tool), target, atol=1e-6)
    assert puma560.limit_margin(q) == pytest.approx(
        np.min(np.minimum(q - puma560.JOINT_LOWER, puma560.JOINT_UPPER - q)))
    unreachable = target.copy()
    unreachable[:3, 3] = [2.0, 0.0, 0.5]
    assert not puma560.inverse_kinematics(unreachable, q0, tool)[1]


@pytest.mark.parametrize("turn", [170.0, -170.0])
def test_inverse_kinematics_turns_the_tool_the_shortest_way(turn):
    """A turn of 170 deg about the tool axis, on the flange joint 6: the joints turn by
    170 deg the way a pose servo would, not 190 deg the other way."""
    tool = CELL.gripper.tool_in_flange
    start = puma560.forward_kinematics(START_JOINTS, tool)
    target = start.copy()
    target[:3, :3] = start[:3, :3] @ sp.rotation_vector_to_matrix([0, 0, np.radians(turn)])
    q, converged = puma560.inverse_kinematics(target, START_JOINTS, tool)
    assert converged
    assert np.degrees(q[5] - START_JOINTS[5]) == pytest.approx(turn, abs=1e-3)


def test_a_pose_the_plans_inverse_kinematics_does_not_reach_in_100_iterations_is_out_of_reach():
    """Behind the robot (joint 1 turned by 169 deg): the inverse kinematics reaches it in
    167 iterations, past the 100 a plan gives it, so the plan calls it out of reach."""
    behind = np.array([-0.4334, 0.1644, 0.9712, 2.8422, 0.0589, -1.3682])
    target, tool = sp.location_to_matrix(behind), SETTINGS.tool_in_flange
    q, converged = puma560.inverse_kinematics(target, START_JOINTS, tool, iterations=200,
                                              tolerance=1e-5)
    assert converged and puma560.condition(q, tool) < SETTINGS.max_condition
    assert not puma560.inverse_kinematics(target, START_JOINTS, tool, iterations=100,
                                          tolerance=1e-5)[1]
    assert pl.reachability(SETTINGS, START_JOINTS, [behind]) == -np.inf


def test_a_plan_whose_way_passes_the_wrist_singularity_is_out_of_reach(monkeypatch):
    """Joint 5 at +20 deg where the tool is, and -20 deg at the planned pose: both ends are
    well conditioned (under max_condition), and the inverse kinematics reaches the pose
    from the joints; but the tool turned from one to the other passes joint 5 at 0, the
    wrist's singularity: the plan is out of reach. Without the poses on the way
    (PATH_SAMPLES 0, PATH_TURN_STEP inf) it was not. ``between`` leaves the ends out and
    goes halfway at the middle, in position and in turn."""
    tool = CELL.gripper.tool_in_flange
    here, there = np.array(START_JOINTS, dtype=float), np.array(START_JOINTS, dtype=float)
    here[4], there[4] = np.radians(20.0), np.radians(-20.0)
    assert max(puma560.condition(q, tool) for q in (here, there)) < SETTINGS.max_condition
    a, b = (sp.matrix_to_location(puma560.forward_kinematics(q, tool)) for q in (here, there))
    assert pl.reachability(SETTINGS, there, [b]) > SETTINGS.joint_margin
    assert pl.reachability(SETTINGS, here, [b], tool=a) == -np.inf
    # For the singularity on the way, not the inverse kinematics: the middle's condition.
    halfway = np.array(START_JOINTS, dtype=float)
    halfway[4] = 0.0
    assert puma560.condition(halfway, tool) > SETTINGS.max_condition
    q, converged = puma560.inverse_kinematics(sp.location_to_matrix(pl.between(a, b, 1)[0]),
                                              here, tool, iterations=100, tolerance=1e-5)
    assert converged and puma560.condition(q, tool) > SETTINGS.max_condition
    monkeypatch.setattr(pl, "PATH_SAMPLES", 0)
    monkeypatch.setattr(pl, "PATH_TURN_STEP", np.inf)
    assert pl.reachability(SETTINGS, here, [b], tool=a) > SETTINGS.joint_margin
    monkeypatch.undo()
    middle = pl.between(a, b, 3)
    assert len(middle) == 3
    np.testing.assert_allclose(middle[1][:3], (a[:3] + b[:3]) / 2, atol=1e-12)
    assert pl.turn_angle(a, middle[1]) == pytest.approx(pl.turn_angle(a, b) / 2, rel=1e-9)
    assert pl.turn_angle(middle[1], b) == pytest.approx(pl.turn_angle(a, b) / 2, rel=1e-9)


def test_a_plan_with_a_turn_past_max_turn_is_out_of_reach():
    tool_pose = sp.matrix_to_location(puma560.forward_kinematics(START_JOINTS,
                                                                  CELL.gripper.tool_in_flange))
    near = sp.oplus(tool_pose, [0, 0, 0, 0, 0, np.radians(140.0)])
    far = sp.oplus(tool_pose, [0, 0, 0, 0, 0, np.radians(160.0)])
    assert SETTINGS.max_turn == pytest.approx(np.radians(150.0))
    assert pl.reachability(SETTINGS, START_JOINTS, [far]) > SETTINGS.joint_margin
    assert pl.reachability(SETTINGS, START_JOINTS, [far], tool=tool_pose) == -np.inf
    assert pl.reachability(SETTINGS, START_JOINTS, [near], tool=tool_pose) > 0
    assert pl.reachability(SETTINGS, START_JOINTS, [near, far], tool=tool_pose) > 0
    assert pl.most_reachable(SETTINGS, START_JOINTS, [[far], [near]], "plane", tool_pose) == 1
    with pytest.raises(ob.SensingError, match="turns of at most 150 deg"):
        pl.most_reachable(SETTINGS, START_JOINTS, [[far]], "plane", tool_pose)
    assert pl.turn_angle(tool_pose, far) == pytest.approx(np.radians(160.0))


def test_edge_points_keep_from_the_ends_as_the_hypothesis_requires():
    sure = goals.check_goal(**goal_fields(kind=sp.EDGE, length=0.16,
                                       ros_covariance=np.eye(6).ravel() * 1e-6),
                            settings=SETTINGS)
    assert st.end_margin(SETTINGS, sure) == SETTINGS.end_margin          # 3 mm < 2 cm
    unsure = goals.check_goal(**goal_fields(kind=sp.EDGE, length=0.16), settings=SETTINGS)
    assert st.end_margin(SETTINGS, unsure) == pytest.approx(0.03)        # 3 x 1 cm
    short = goals.check_goal(**goal_fields(kind=sp.EDGE, length=0.12), settings=SETTINGS)
    assert st.end_margin(SETTINGS, short) == pytest.approx(0.5 * (0.12 - SETTINGS.pair_span))


def test_goal_and_feature_messages_round_trip_through_the_conversions():
    from april_ros import messages
    from april_sensing import conversions
    x = np.array([0.62, -0.05, 0.26, 0.01, -0.02, 0.3])
    cov = np.diag([1e-6, 2e-6, 3e-6, 4e-6, 5e-6, 6e-6])
    goal = conversions.goal_msg(sp.PLANE, x, cov, 0.1, 0.06, 0.02, 30.0, opening=0.03)
    feature = goals.Feature(sp.PLANE, x, cov, np.zeros((4, 3)))
    goal.has_previous = True
    goal.previous = messages.feature_msg(feature, 7, goal.timeout)
    checked = conversions.goal_from_msg(goal, SETTINGS)
    np.testing.assert_allclose(checked.hypothesis, x, atol=1e-12)
    np.testing.assert_allclose(checked.hypothesis_cov, cov, atol=1e-15)
    assert (checked.length, checked.standoff, checked.speed_limit, checked.timeout) == (
        0.1, 0.06, 0.02, 30.0)
    assert (checked.opening, checked.width) == (0.03, 0.0)
    edge = conversions.goal_from_msg(conversions.goal_msg(sp.EDGE, x, cov, 0.16, width=0.03),
                                     SETTINGS)
    assert edge.width == 0.03 and edge.opening == pytest.approx(0.008)
    np.testing.assert_allclose(checked.previous[0], x, atol=1e-12)
    np.testing.assert_allclose(checked.previous[1], cov, atol=1e-15)
    kind, x_back, cov_back = messages.feature_from_msg(goal.previous)
    assert kind == sp.PLANE and goal.previous.id == 7 and len(goal.previous.support_points) == 4
    np.testing.assert_allclose(x_back, x, atol=1e-12)


# --- the sequencer's end: the hypothesis gate and the fusion ---------------------------------

HYPOTHESIS = np.array([0.62, -0.05, 0.26, 0.0, 0.0, 0.3])
HYPOTHESIS_COV = np.eye(6) * 1e-4
SENSED_COV = np.eye(6) * 1e-6
SENSED_POINTS = np.zeros((4, 3))


def sensed(offset=(0.0,) * 6):
    """A plane sensed at the hypothesis moved by ``offset`` (a differential location)."""
    return goals.Feature(sp.PLANE, sp.oplus(HYPOTHESIS, offset), SENSED_COV, SENSED_POINTS)


def sensing_sequencer(observed, others=(), hypothesis_cov=HYPOTHESIS_COV, previous=None,
                      motions=("guarded approach",)):
    """A Sequencer on a plane goal at HYPOTHESIS whose strategy, at the next step, returns
    ``observed`` (``others`` sensed on the way): the strategy stands in for the motions,
    the sequencer's own end (gates, fusion, outcome) is what runs."""
    goal = goals.Goal(sp.PLANE, HYPOTHESIS, hypothesis_cov, 0.1, 0.05, previous=previous)
    sequencer = Sequencer(goal, SETTINGS)
    sequencer.start_time, sequencer.command = 0.0, MOVE
    sequencer.run = mo.Run(SETTINGS, observation(0.0))
    sequencer.run.motions.extend(motions)
    sequencer.run.features.extend([*others, observed])

    def strategy():
        yield MOVE
        return observed

    sequencer.generator = strategy()
    next(sequencer.generator)
    return sequencer


def test_a_feature_sensed_at_its_hypothesis_is_the_outcome_the_others_its_by_products():
    """Within the gate: the outcome is the sensed feature itself, the other features of
    the run (not it) the by-products, the run's motions, and a message counting them."""
    observed, face = sensed([0.001, 0.0, 0.0005, 0.0, 0.0, 0.0]), sensed()
    outcome = sensing_sequencer(observed, others=(face,)).step(observation(0.1))
    assert isinstance(outcome, goals.Outcome) and outcome.feature is observed
    assert len(outcome.by_products) == 1 and outcome.by_products[0] is face
    assert outcome.motions == ("guarded approach",)
    assert outcome.message == "plane sensed with 1 motions"


def test_a_feature_sensed_off_its_hypothesis_is_not_found_and_kept_unfused():
    """5 cm along the normal with 1 cm and 1 mm of standard deviation: far past the 99.9 %
    gate of chi-square with 3 dof (16.3); cause NOT_FOUND, the feature in the outcome."""
    observed, face = sensed([0.0, 0.0, 0.05, 0.0, 0.0, 0.0]), sensed()
    sequencer = sensing_sequencer(observed, others=(face,))
    with pytest.raises(rn.FusionError) as error:
        sequencer.step(observation(0.1))
    assert error.value.cause == ob.NOT_FOUND
    assert ("the plane sensed is not the one hypothesized: squared Mahalanobis distance "
            "24.8 over the 99.9% gate 16.3 (another surface?)") in str(error.value)
    kept = error.value.outcome
    assert kept.feature is observed and kept.observed is observed
    assert len(kept.by_products) == 1 and kept.by_products[0] is face
    assert kept.motions == ("guarded approach",)


def test_a_hypothesis_without_covariance_is_not_gated():
    """A goal that gave no covariance (zeros) takes a feature however far it is."""
    observed = sensed([0.0, 0.0, 0.05, 0.0, 0.0, 0.0])
    outcome = sensing_sequencer(observed, hypothesis_cov=np.zeros((6, 6))).step(
        observation(0.1))
    assert outcome.feature is observed


def test_the_hypothesis_gate_refuses_only_a_distance_past_it(monkeypatch):
    """The gate is strict: a feature exactly at the hypothesis (distance 0) passes even a
    gate of 0, and fails one just below 0."""
    monkeypatch.setattr(rn, "chi2", type("Gate", (), {"ppf": staticmethod(lambda p, d: 0.0)}))
    observed = sensed()
    assert sensing_sequencer(observed).step(observation(0.1)).feature is observed
    monkeypatch.setattr(rn, "chi2", type("Gate", (), {"ppf": staticmethod(lambda p, d: -1e-300)}))
    with pytest.raises(rn.FusionError, match="gate -0.0"):
        sensing_sequencer(observed).step(observation(0.1))


def test_a_feature_with_a_previous_estimate_is_the_ekf_fusion_of_both():
    """The outcome's feature is ``ekf_fuse`` of the previous estimate and the sensed
    feature (location and covariance), with the sensed points; ``observed`` is the
    feature as sensed, the message names the fusion."""
    observed = sensed([0.0, 0.0, 0.001, 0.0, 0.0, 0.0])
    previous = (HYPOTHESIS, np.eye(6) * 4e-6)
    fusion = sp.ekf_fuse(sp.PLANE, *previous, observed.x, observed.cov)
    outcome = sensing_sequencer(observed, previous=previous).step(observation(0.1))
    assert outcome.observed is observed and outcome.feature.points is SENSED_POINTS
    np.testing.assert_allclose(outcome.feature.x, fusion.x, atol=1e-15)
    np.testing.assert_allclose(outcome.feature.cov, fusion.cov, atol=1e-18)
    assert outcome.feature.x[2] == pytest.approx(0.26 + 0.001 * 4 / 5)   # weights 4 : 1
    assert outcome.message == ("plane sensed with 1 motions and fused with the previous "
                               f"estimate (squared Mahalanobis distance "
                               f"{fusion.mahalanobis2:.2f}, 3 dof)")


def test_a_feature_inconsistent_with_the_previous_estimate_is_returned_unfused():
    """1 cm from a previous estimate of 1 mm: INCONSISTENT, the sensed feature kept with
    the run's motions."""
    observed = sensed([0.0, 0.0, 0.01, 0.0, 0.0, 0.0])
    previous = (HYPOTHESIS, SENSED_COV)
    sequencer = sensing_sequencer(observed, previous=previous)
    with pytest.raises(rn.FusionError) as error:
        sequencer.step(observation(0.1))
    assert error.value.cause == ob.INCONSISTENT
    assert "squared Mahalanobis distance 50.0 over the 99.9% gate 16.3 (3 dof)" in str(
        error.value)
    assert error.value.outcome.feature is observed
    assert error.value.outcome.motions == ("guarded approach",)


@settings(max_examples=300, deadline=None)
@given(jac=arrays(np.float64, (6, 6), elements=st_floats(-1.0, 1.0,
                                                         allow_subnormal=False)),
       dq=arrays(np.float64, 6, elements=st_floats(-0.2, 0.2, allow_subnormal=False)),
       kept=arrays(np.bool_, 6))
def test_a_joint_motion_out_of_a_stop_never_lowers_the_tool(jac, dq, kept):
    """``never_down``, for any Jacobian, joint velocity and joints kept: the tool's world
    z velocity is not negative, the joint velocity no more than its corrections allow
    (each at most ``|dq| / sqrt(FREE_SHARE)``, one per kept joint that would turn back and
    one more), no kept joint turns back, and a velocity that lowers nothing is left as it
    is."""
    for keep in (None, kept):
        out = rc.never_down(jac, dq, keep)
        assert jac[2] @ out >= -1e-9
        corrections = 1 + (0 if keep is None else int(keep.sum()))
        assert np.linalg.norm(out) <= np.linalg.norm(dq) * (
            1 + corrections / np.sqrt(rc.FREE_SHARE)) + 1e-12
        if keep is not None:
            assert np.all(out[keep] * dq[keep] >= 0.0)
        if jac[2] @ dq >= 0.0:
            np.testing.assert_array_equal(out, dq)


def test_the_motion_out_of_a_stop_lifts_with_the_free_joints_not_faster():
    """The case that could make the joints spin: the tool straight down, the shoulder
    and the elbow kept (both at a limit) and turned so as to lower the tool; the other
    joints do not move it in z, and turning the two the other way would turn them back:
    the robot stands still rather than turn anything fast or lower the tool."""
    q = np.radians([9.0, 36.0, -172.0, 0.0, -44.0, 9.0])
    jac, _ = puma560.jacobian(q, SETTINGS.tool_in_flange)
    kept = np.array([False, True, True, False, False, False])
    dq = np.zeros(6)
    dq[1:3] = -0.1 * np.sign(jac[2, 1:3])             # both turned so as to lower it
    assert jac[2] @ dq < 0.0
    np.testing.assert_allclose(rc.never_down(jac, dq, kept), 0.0, atol=1e-12)
    # Kept alone, the elbow is taken off the z row by the shoulder's turn, which the
    # shoulder's share of the z row keeps slow.
    alone = np.array([False, False, True, False, False, False])
    out = rc.never_down(jac, dq, alone)
    assert out[2] == dq[2] and jac[2] @ out == pytest.approx(0.0, abs=1e-12)
    assert np.max(np.abs(out)) <= 0.1 / np.sqrt(rc.FREE_SHARE)


def test_a_face_followed_past_the_hypothesis_bound_ends_the_goal_not_found():
    """While a plane goal's compliance follows a face (Run.facing), a tool turned further
    from the hypothesized normal than its bound ends the goal, not found, naming the turn
    and the bound; within it the guard lets it go on. The bound is the larger axis of the
    hypothesis's uncertainty in the normal's tilt at the FUSION_GATE (2 dof), at least
    FOLLOWED_TILT (whatever the uncertainty in the turn about the normal); a goal that
    gave no covariance has none."""
    up = np.array([0.0, 0.0, 1.0])

    def tilted(degrees):
        """The tool pointing down at a top, turned ``degrees`` about world x."""
        a = np.radians(degrees)
        turn = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
        t = np.eye(4)
        t[:3, :3] = turn @ np.diag([1.0, -1.0, -1.0])
        t[:3, 3] = [0.62, -0.05, 0.31]
        return sp.matrix_to_location(t)

    def goal_with(tilt_std, yaw_std=0.1745, position_var=1e-4):     # yaw: 10 deg
        x = np.array([0.62, -0.05, 0.26, 0.0, 0.0, 0.3])
        cov = np.diag([position_var] * 3 + [tilt_std**2, (tilt_std / 2) ** 2, yaw_std**2])
        position, quaternion, ros_cov = sp.to_pose_with_covariance(x, cov)
        return goals.check_goal(**goal_fields(position=position, quaternion=quaternion,
                                           ros_covariance=ros_cov.ravel()), settings=SETTINGS)

    # The bound is the tilt's larger axis at the gate; the yaw's 10 deg tilts nothing.
    wide = goal_with(np.radians(3.0))
    bound = float(np.sqrt(sp.chi2.ppf(pl.FUSION_GATE, 2))) * np.radians(3.0)
    normal, max_tilt = st.followed_tilt(wide, up)
    np.testing.assert_array_equal(normal, up)
    assert max_tilt == pytest.approx(bound, rel=1e-6) and bound > st.FOLLOWED_TILT
    assert st.followed_tilt(goal_with(np.radians(0.5)), up)[1] == st.FOLLOWED_TILT
    assert st.followed_tilt(goal_with(0.0, 0.0), up)[1] == st.FOLLOWED_TILT
    assert st.followed_tilt(goal_with(0.0, 0.0, 0.0), up) is None
    run = mo.Run(SETTINGS, observation(0.0, tool=tilted(0.0)))
    run.facing = (up, max_tilt)
    run.guard(observation(0.1, tool=tilted(np.degrees(bound) - 0.3)), "compliant rotation")
    with pytest.raises(ob.SensingError) as error:
        run.guard(observation(0.2, tool=tilted(np.degrees(bound) + 0.3)), "compliant rotation")
    assert error.value.cause == ob.NOT_FOUND
    assert (f"turned the tool {np.degrees(bound) + 0.3:.1f} deg from the hypothesized normal, "
            f"past the {np.degrees(bound):.1f} deg the hypothesis allows, during the "
            "compliant rotation") in str(error.value)
    run.facing = None
    run.guard(observation(0.3, tool=tilted(30.0)), "retreat")


def test_a_robot_fault_is_not_the_goals_while_it_leaves_a_singularity():
    """The fault an earlier goal left is ignored during the motion out of the singularity
    or back inside the joint limits, and stops the goal (robot stopped) in any other
    motion."""
    faulty = observation(0.1, robot_fault="singular: puma_joint_5 near 0")
    for motion in (rc.LEAVING, rc.LEAVING_LIMITS):
        leaving = sensing_sequencer(sensed(), motions=(motion,))
        assert isinstance(leaving.step(faulty), goals.Outcome)
    other = sensing_sequencer(sensed(), motions=("transfer",))
    with pytest.raises(ob.SensingError) as error:
        other.step(faulty)
    assert error.value.cause == ob.ROBOT_STOPPED and "puma_joint_5" in str(error.value)


# --- the goal runner ------------------------------------------------------------------------

class ScriptedSequencer:
    """A stand-in for runner.Sequencer: answers each observation with the next of its
    commands (or raises, or returns, what the script says), and records what it saw."""

    def __init__(self, *script):
        self.script = list(script)
        self.command = None
        self.seen, self.applied_at = [], []
        self.motions = ()

    def start(self, obs):
        return self.step(obs)

    def compliance_applied(self, obs):
        self.applied_at.append(obs.time)

    def step(self, obs):
        self.seen.append(obs)
        item = self.script.pop(0)
        if isinstance(item, Exception):
            raise item
        self.command = item
        return item


def sample(stamp_ns, state=robot_states.MOVING, detail="", position=(0.6, 0.0, 0.31)):
    _, q, ros_cov = sp.to_pose_with_covariance(DOWN, TOOL_COV)
    return DriverSample(stamp=stamp_ns, position=np.array(position), quaternion=q,
                        pose_covariance=ros_cov.ravel(),
                        ranges={n: ob.Reading(0.05, 1e-6) for n in CELL.sensors},
                        robot_state=state, robot_detail=detail,
                        joints=START_JOINTS.copy())


COMPLIANT = SETTINGS.frontal_compliance(0.05)
MOVE = ob.Command(np.array([0.0, 0.0, 0.01, 0, 0, 0]), None, "approach", 0)
HOLD = ob.Command(np.array([0.001, 0.0, 0.0, 0, 0, 0]), COMPLIANT, "align", 1)


def test_the_runner_turns_driver_samples_into_the_sequencers_observations():
    sequencer = ScriptedSequencer(MOVE)
    step = GoalRunner(sequencer).on_sample(sample(12_340_000_000))
    np.testing.assert_array_equal(step.twist, MOVE.twist)
    assert step.stamp == 12_340_000_000 and step.request is None and step.command is MOVE
    (obs,) = sequencer.seen
    assert obs.time == 12.34 and obs.robot_fault == "" and not obs.contact
    np.testing.assert_allclose(obs.tool, [0.6, 0.0, 0.31, 0.0, np.pi / 2, 0.0], atol=1e-12)
    np.testing.assert_allclose(obs.tool_cov, TOOL_COV, atol=1e-18)


def test_a_new_compliance_holds_the_robot_until_the_controller_takes_it():
    sequencer = ScriptedSequencer(MOVE, HOLD, HOLD)
    runner = GoalRunner(sequencer)
    runner.on_sample(sample(10))
    asking = runner.on_sample(sample(20))       # HOLD needs the frontal compliance
    np.testing.assert_array_equal(asking.twist, ob.STOP)
    assert asking.request.compliance is COMPLIANT and runner.waiting
    waiting = runner.on_sample(sample(30))      # it waits for the answer
    assert waiting.twist is None and waiting.request is None and len(sequencer.seen) == 2
    (released,) = runner.compliance_answered(True, "ok")
    assert released.stamp == 30 and released.request is None and not runner.waiting
    np.testing.assert_array_equal(released.twist, HOLD.twist)
    assert sequencer.seen[-1].time == 30e-9 and sequencer.applied_at == [30e-9]


OPEN = ob.Command(np.zeros(6), None, "opening", 0, opening=0.008)


def test_a_new_opening_holds_the_robot_until_the_driver_takes_it_and_is_asked_once():
    sequencer = ScriptedSequencer(OPEN, OPEN, OPEN, MOVE)
    runner = GoalRunner(sequencer)
    asking = runner.on_sample(sample(10))
    assert asking.gripper == 0.008 and asking.request is None and runner.waiting
    np.testing.assert_array_equal(asking.twist, ob.STOP)
    assert runner.compliance_answered(True) == [] and runner.waiting   # not its call
    waiting = runner.on_sample(sample(20))
    assert waiting.twist is None and waiting.gripper is None
    (released,) = runner.gripper_answered(True, "opening 0.06 -> 0.008 m")
    assert released.stamp == 20 and released.gripper is None and not runner.waiting
    later = runner.on_sample(sample(30))                    # the same opening: asked once
    assert later.gripper is None
    np.testing.assert_array_equal(later.twist, ob.STOP)
    assert runner.on_sample(sample(40)).command is MOVE


def test_a_refused_opening_ends_the_goal_as_an_obstacle():
    runner = GoalRunner(ScriptedSequencer(OPEN))
    runner.on_sample(sample(10))
    (end,) = runner.gripper_answered(False, "refused opening 0.008 m: gripper_right_finger "
                                            "would touch box_1 ...; gripper not moved")
    assert end.ending.status == ABORTED and end.ending.cause == ob.OBSTACLE
    assert end.ending.message.startswith("obstacle: the gripper did not take the opening "
                                         "0.008 m: refused opening 0.008 m: gripper_right")
    assert not end.ending.disable_compliance                # it was never on


def test_no_answer_releases_nothing_when_no_sample_waited():
    """An answer that comes before the next sample releases no step, a second one (no
    request in flight) neither; the next sample, needing the compliance now in force,
    asks for nothing and moves."""
    runner = GoalRunner(ScriptedSequencer(HOLD, HOLD))
    asking = runner.on_sample(sample(10))
    assert asking.request.compliance is COMPLIANT
    np.testing.assert_array_equal(asking.twist, ob.STOP)
    assert runner.compliance_answered(True) == [] and not runner.waiting
    assert runner.compliance_answered(True) == []         # no request in flight
    step = runner.on_sample(sample(20))                    # the same compliance: no request
    assert step.request is None and step.stamp == 20
    np.testing.assert_array_equal(step.twist, HOLD.twist)


def test_a_refused_compliance_ends_the_goal_and_switches_it_off():
    runner = GoalRunner(ScriptedSequencer(HOLD))
    runner.on_sample(sample(10))
    (end,) = runner.compliance_answered(False, "gain_matrix[0] is nan")
    assert end.ending.status == ABORTED and end.ending.cause == ob.CONTROLLER_SILENT
    assert end.ending.message == ("controller silent: SetCompliance failed: "
                                  "gain_matrix[0] is nan")
    assert end.ending.disable_compliance                   # it was asked for
    again = runner.on_sample(sample(20))
    assert again.ending is end.ending and again.twist is None


@pytest.mark.parametrize(("state", "detail", "cause"), [
    (robot_states.CONTACT, "contact: left finger touched box_1", ob.CONTACT),
    (robot_states.JOINT_LIMIT, "puma_joint_5 would pass its limit", ob.ROBOT_STOPPED),
])
def test_the_robots_faults_end_the_goal_with_their_cause(state, detail, cause):
    goal = goals.check_goal(**goal_fields(), settings=SETTINGS)
    runner = GoalRunner(Sequencer(goal, SETTINGS))
    runner.on_sample(sample(10))
    end = runner.on_sample(sample(20, state=state, detail=detail)).ending
    assert end.status == ABORTED and end.cause == cause and detail in end.message
    assert not end.disable_compliance                       # it was never on


def test_a_bad_driver_sample_ends_the_goal_naming_it():
    runner = GoalRunner(ScriptedSequencer(MOVE))
    end = runner.on_sample(sample(10, position=(0.6, float("nan"), 0.3))).ending
    assert end.status == ABORTED and end.cause == ob.ROBOT_STOPPED
    assert "the driver sent a bad observation (position has a NaN" in end.message


def test_sensing_errors_outcomes_and_failed_estimates_end_the_goal():
    outcome = goals.Outcome(None, (), ("guarded approach",), "plane sensed with 1 motions")
    end = GoalRunner(ScriptedSequencer(outcome)).on_sample(sample(10)).ending
    assert end.status == SUCCEEDED and end.message == outcome.message and end.cause == ""
    assert end.outcome is outcome
    error = ob.SensingError(ob.NOT_FOUND, "no surface")
    end = GoalRunner(ScriptedSequencer(error)).on_sample(sample(10)).ending
    assert (end.status, end.message) == (ABORTED, "feature not found: no surface")
    end = GoalRunner(ScriptedSequencer(ValueError("points coincide"))).on_sample(
        sample(10)).ending
    assert end.message == "estimate failed: points coincide"


def test_the_runners_ends_are_the_action_statuses_the_server_ends_goals_with():
    from april_ros import actions
    from april_sensing import runner
    assert (runner.SUCCEEDED, runner.ABORTED, runner.CANCELED) == (
        actions.SUCCEEDED, actions.ABORTED, actions.CANCELED)


def test_cancel_and_the_shells_faults_end_the_goal_and_switch_the_compliance_off():
    runner = GoalRunner(ScriptedSequencer(HOLD, HOLD))
    runner.on_sample(sample(10))
    runner.compliance_answered(True)
    end = runner.cancel()
    assert (end.status, end.message) == (CANCELED, "canceled: robot stopped")
    assert end.disable_compliance
    assert runner.abort(ob.DRIVER_SILENT, "no sample") is end     # the first end stays
    other = GoalRunner(ScriptedSequencer(MOVE))
    end = other.abort(ob.DRIVER_SILENT, "no sample for 2 s")
    assert end.message == "driver silent: no sample for 2 s" and not end.disable_compliance


def test_the_observation_carries_the_joints_and_the_opening_the_driver_gave():
    sequencer = ScriptedSequencer(MOVE)
    given = DriverSample(**{**sample(10).__dict__, "opening": np.float32(0.03)})
    GoalRunner(sequencer).on_sample(given)
    (obs,) = sequencer.seen
    np.testing.assert_array_equal(obs.joints, START_JOINTS)
    assert type(obs.opening) is float and obs.opening == pytest.approx(0.03)


@pytest.mark.parametrize("size", [35, 37])
def test_a_pose_covariance_of_the_wrong_size_is_a_bad_observation_naming_it(size):
    """Neither 36 values nor 6 x 6: the covariance check names the field and the shape."""
    bad = DriverSample(**{**sample(10).__dict__, "pose_covariance": np.zeros(size)})
    end = GoalRunner(ScriptedSequencer(MOVE)).on_sample(bad).ending
    assert end.cause == ob.ROBOT_STOPPED
    assert f"ros_covariance must have shape (6, 6), got ({size},)" in end.message


def test_a_fusion_error_ends_the_goal_with_the_feature_it_kept():
    feature = goals.Feature(sp.PLANE, HYPOTHESIS, SENSED_COV, SENSED_POINTS)
    error = rn.FusionError(feature, (), ("guarded approach",), "far", cause=ob.NOT_FOUND)
    end = GoalRunner(ScriptedSequencer(error)).on_sample(sample(10)).ending
    assert (end.status, end.cause) == (ABORTED, ob.NOT_FOUND)
    assert end.outcome is error.outcome and end.outcome.feature is feature


def test_a_refused_compliance_ends_the_goal_at_the_sample_that_waited_for_it():
    """The end answers the sample that waited (its stamp); with none waiting, no sample."""
    runner = GoalRunner(ScriptedSequencer(HOLD))
    runner.on_sample(sample(10))
    runner.on_sample(sample(20))                           # waits for the answer
    (end,) = runner.compliance_answered(False)
    assert end.stamp == 20 and end.ending.message == ("controller silent: SetCompliance "
                                                      "failed: no answer")
    runner = GoalRunner(ScriptedSequencer(HOLD))
    runner.on_sample(sample(10))
    (end,) = runner.compliance_answered(False)
    assert end.stamp is None and end.ending.status == ABORTED


def test_the_sense_commands_help_names_its_arguments(capsys):
    """``sense --help`` prints its usage (a tuple metavar on a positional once crashed
    argparse's help) and exits 0; the origin's three values parse as x, y, z."""
    from april_sensing import sense_cli

    with pytest.raises(SystemExit) as done:
        sense_cli.parse(["--help"])
    assert done.value.code == 0
    usage = capsys.readouterr().out
    assert "{vertex,edge,plane} x y z" in usage.replace("\n", " ").replace("  ", " ")
    args = sense_cli.parse(["plane", "0.6", "-0.05", "0.26"])
    assert (args.kind, args.x, args.y, args.z) == ("plane", 0.6, -0.05, 0.26)
    narrow = sense_cli.make_goal(sense_cli.parse(["edge", "0.6", "-0.05", "0.26", "--length",
                                                  "0.16", "--width", "0.03", "--opening",
                                                  "0.01"]))
    assert (narrow.length, narrow.width, narrow.opening) == (0.16, 0.03, 0.01)


def test_a_beam_past_the_surface_ends_the_compliant_motion_after_a_few_samples():
    """A selected sensor reading farther than off_surface past its setpoint ends the
    motion after FALLEN_SAMPLES samples in a row (the compliance would follow the beam
    down off the face's end), long before invalid_time; a single long reading (noise)
    does not, nor does a reading that far nearer (that waits invalid_time)."""
    compliance = SETTINGS.frontal_compliance(0.05)
    past = 0.05 + SETTINGS.off_surface + 0.005
    check = mo.InvalidReadings(SETTINGS, "compliant motion to end 1", compliance)
    check.check(observation(0.00, ranges={"rf": ob.Reading(past, 1e-6)}), ("rf", "lf"))
    check.check(observation(0.01, reading=0.05), ("rf", "lf"))            # back on it
    for k in range(mo.FALLEN_SAMPLES - 1):
        check.check(observation(0.02 + 0.01 * k, ranges={"rf": ob.Reading(past, 1e-6)}),
                    ("rf", "lf"))
    with pytest.raises(ob.SensingError) as error:
        check.check(observation(0.1, ranges={"rf": ob.Reading(past, 1e-6)}), ("rf", "lf"))
    assert error.value.cause == ob.NOT_FOUND and "its beam left the surface" in str(
        error.value)
    near = mo.InvalidReadings(SETTINGS, "compliant motion to end 1", compliance)
    nearer = 0.05 - SETTINGS.off_surface - 0.005
    for k in range(10):                       # 0.1 s < invalid_time: goes on
        near.check(observation(0.01 * k, ranges={"rf": ob.Reading(nearer, 1e-6)}),
                   ("rf", "lf"))
    assert SETTINGS.invalid_time > 0.1
