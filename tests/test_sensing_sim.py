"""The sensing strategies end to end on the simulated cell, without ROS (april_bringup.offline:
the simulator, the compliance law and the sequencer in one loop, with the synchronous
mode's timing). The ROS shell is tested in test_sensing_node.py."""

import numpy as np
import pytest
import yaml
from sim_tools import fingers_round_a_block, make_sim, models_with_bar, scene_file

import april_spmodel as sp
from april_bringup import offline
from april_description import puma560
from april_description.cell import load_cell
from april_description.config_file import share_file
from april_description.models import load_models
from april_sensing import goals
from april_sensing import observations as ob
from april_sensing import planning as pl
from april_sensing import recovery as rc
from april_sensing.runner import Sequencer
from april_sim import scene as scenes
from april_sim.scene import load_scene
from april_sim.simulation import CONTACT, IDLE
from april_spmodel._testing import assert_within_3_sigma

CELL = load_cell()
LIBRARY = load_models()
SCENE = load_scene(LIBRARY)
SETTINGS = pl.Settings.from_cell(CELL)
OFF_POSITION, OFF_ANGLE = 0.01, np.radians(3.0)   # how far off the hypotheses are
#: Settings within their ranges that make a long goal's motions brisker (fewer steps), for
#: the tests whose point is not the default speeds.
BRISK = dict(speed=0.1, angular_speed=0.8, approach_speed=0.04, crossing_speed=0.008)


def goal_for(kind, hypothesis, length=0.0, standoff=0.05, previous=None, **fields):
    position, quaternion, ros_cov = sp.to_pose_with_covariance(
        hypothesis, np.diag([OFF_POSITION**2] * 3 + [OFF_ANGLE**2] * 3))
    values = dict(speed_limit=0.0, timeout=0.0)
    values.update(fields)
    return goals.check_goal(kind, position, quaternion, ros_cov.ravel(), length, standoff,
                            settings=SETTINGS, previous=previous, **values)


def sense(goal, seed=1, sim=None, **settings):
    sim = sim or make_sim(seed=seed)
    try:
        return offline.run_goal(sim, Sequencer(goal, pl.Settings.from_cell(CELL,
                                                                             **settings)))
    finally:
        sim.close()


@pytest.fixture(scope="module")
def box_top():
    """The box's top sensed once from a hypothesis off the truth (seed 1), for the tests
    that need one such goal: ``(truth, run)``."""
    truth = scenes.true_face(SCENE, LIBRARY, "box_1", "face_1")
    return truth, sense(goal_for(sp.PLANE, scenes.perturbed(truth, OFF_POSITION, OFF_ANGLE)))


def test_the_box_top_is_sensed_within_3_sigma_without_contact(box_top):
    truth, run = box_top
    assert run.error is None and run.contacts == 0
    plane = run.outcome.feature
    assert plane.kind == sp.PLANE and plane.points.shape == (4, 2, 3)[:0] + (4, 3)
    assert_within_3_sigma(sp.PLANE, plane, truth)
    assert sp.angles_to_rotation(plane.x[3:])[2, 2] > 0.99          # outward: up
    assert run.outcome.motions == ("transfer", "descent", "guarded approach",
                                   "compliant approach", "compliant rotation")


def test_an_edge_of_the_box_top_is_sensed_within_3_sigma_with_its_plane():
    truth = scenes.true_edge(SCENE, LIBRARY, "box_1", 4, 5, "face_1")
    run = sense(goal_for(sp.EDGE, scenes.perturbed(truth, OFF_POSITION, OFF_ANGLE),
                         length=0.16), seed=2)
    assert run.error is None and run.contacts == 0
    edge = run.outcome.feature
    assert_within_3_sigma(sp.EDGE, edge, truth)
    # x from the first point towards the second, as the hypothesis runs
    assert sp.angles_to_rotation(edge.x[3:])[:, 0] @ sp.angles_to_rotation(truth[3:])[:, 0] > 0.99
    (plane,) = run.outcome.by_products
    assert_within_3_sigma(sp.PLANE, plane, scenes.true_face(SCENE, LIBRARY, "box_1", "face_1"))
    crossings = [m for m in run.outcome.motions if m.startswith("guarded motion across")]
    assert len(crossings) == 2


def test_a_vertex_is_located_from_its_two_edges_and_face():
    truth = scenes.true_vertex(SCENE, LIBRARY, "box_1", 4, 5, 7, "face_1")
    run = sense(goal_for(sp.VERTEX, scenes.perturbed(truth, OFF_POSITION, OFF_ANGLE),
                         length=0.12), seed=3, **BRISK)
    assert run.error is None and run.contacts == 0
    vertex = run.outcome.feature
    assert_within_3_sigma(sp.VERTEX, vertex, np.concatenate([truth[:3], np.zeros(3)]))
    assert [f.kind for f in run.outcome.by_products] == [sp.PLANE, sp.EDGE, sp.EDGE]
    assert len(vertex.points) == 4


def test_a_second_observation_is_fused_with_the_previous(box_top):
    truth, first_run = box_top
    first = first_run.outcome.feature
    position, quaternion, _ = sp.to_pose_with_covariance(first.x, first.cov)
    previous = (sp.PLANE, position, quaternion, first.cov.ravel())
    run = sense(goal_for(sp.PLANE, truth, previous=previous), seed=5)
    assert run.error is None and "fused with the previous estimate" in run.outcome.message
    b = sp.binding_matrix(sp.PLANE)
    fused, observed = run.outcome.feature, run.outcome.observed
    assert np.all(np.diag(b @ fused.cov @ b.T) < np.diag(b @ observed.cov @ b.T))
    assert_within_3_sigma(sp.PLANE, fused, truth)


def test_a_wrong_previous_is_refused_and_the_observation_returned_unfused(box_top):
    truth, first_run = box_top
    first = first_run.outcome.feature
    wrong = sp.oplus(first.x, [0.0, 0.0, 0.03, 0.0, 0.0, 0.0])     # 3 cm higher
    position, quaternion, _ = sp.to_pose_with_covariance(wrong, first.cov)
    run = sense(goal_for(sp.PLANE, truth,
                         previous=(sp.PLANE, position, quaternion, first.cov.ravel())), seed=6)
    assert run.error.cause == ob.INCONSISTENT and "returned unfused" in str(run.error)
    assert run.outcome.feature is run.outcome.observed      # nothing lost


def test_a_plane_where_there_is_none_is_not_found():
    empty_spot = np.array([0.72, -0.25, 0.30, 0.0, 0.0, 0.0])   # 10 cm over the table
    run = sense(goal_for(sp.PLANE, empty_spot), seed=7)
    assert run.error.cause == ob.NOT_FOUND and "no surface within" in str(run.error)
    assert run.contacts == 0


def test_a_face_smaller_than_hypothesized_is_not_found():
    """The box top hypothesized 5 mm from its -x end: one beam reaches the face, the other
    misses it."""
    top = scenes.true_face(SCENE, LIBRARY, "box_1", "face_1")
    run = sense(goal_for(sp.PLANE, sp.oplus(top, [-0.075, 0.0, 0.0, 0.0, 0.0, 0.0])), seed=8)
    assert run.error.cause == ob.NOT_FOUND and "not on one face" in str(run.error)
    assert run.contacts == 0


def test_a_standoff_the_surface_cannot_be_seen_at_is_out_of_range(tmp_path):
    """The default table is dark: seen up to about 0.18 m. The guarded approach finds it
    there, and holding a 0.19 m standoff takes the beams out of their range."""
    table = np.array([0.72, -0.25, 0.20, 0.0, 0.0, 0.0])
    run = sense(goal_for(sp.PLANE, table, standoff=0.19), seed=9)
    assert run.error.cause == ob.OUT_OF_RANGE and "+inf (no return)" in str(run.error)


def test_a_goal_past_its_timeout_stops():
    truth = scenes.true_face(SCENE, LIBRARY, "box_1", "face_1")
    run = sense(goal_for(sp.PLANE, truth, timeout=3.0), seed=10)
    assert run.error.cause == ob.TIMEOUT and "longer than 3 s" in str(run.error)
    assert run.sim_time < 3.2


def test_a_robot_in_contact_aborts_the_goal_with_the_contact(tmp_path):
    sim = make_sim(seed=11)
    for _ in range(900):                     # drive the tool down onto the box
        sim.command("nominal", [0.0, 0.0, 0.05, 0.0, 0.0, 0.0])
        if sim.step().state == CONTACT:
            break
    truth = scenes.true_face(SCENE, LIBRARY, "box_1", "face_1")
    run = sense(goal_for(sp.PLANE, truth), sim=sim)
    assert run.error.cause == ob.CONTACT and "touched box_1" in str(run.error)


def test_another_surface_in_front_of_the_hypothesis_is_not_the_feature(tmp_path):
    """The table hypothesized under a box: the sequence senses the box top, 6 cm above,
    and says it is not the plane hypothesized (returning it: nothing is lost)."""
    box = {"name": "b", "model": "box", "x": 0.65, "y": -0.05, "yaw": 0.0}
    sim = make_sim(scene_path=scene_file(tmp_path, [box]), seed=12)
    table = np.array([0.65, -0.05, 0.20, 0.0, 0.0, 0.0])
    run = sense(goal_for(sp.PLANE, table), sim=sim)
    assert run.error.cause == ob.NOT_FOUND and "not the one hypothesized" in str(run.error)
    assert run.outcome.feature.x[2] == pytest.approx(0.26, abs=0.005)
    assert run.contacts == 0


def test_a_hypothesis_out_of_reach_fails_before_moving():
    run = sense(goal_for(sp.PLANE, np.array([1.25, 0.0, 0.20, 0.0, 0.0, 0.0])), seed=13)
    assert run.error.cause == ob.OUT_OF_REACH and run.steps == 1


def test_a_speed_limit_slows_the_motions(box_top):
    """The box's top at 8 mm/s instead of 5 cm/s: the goal takes over 2 s longer."""
    truth, fast = box_top
    slow = sense(goal_for(sp.PLANE, truth, speed_limit=0.008), seed=14)
    assert fast.error is None and slow.error is None
    assert slow.sim_time > fast.sim_time + 2.0


def test_a_goal_that_starts_near_a_wrist_singularity_first_moves_out_of_it(tmp_path):
    """The robot where an earlier goal stopped it, the wrist -5 deg from straight (the
    Jacobian's condition number about 54, the hard stop 60): the goal moves the joints
    down the condition's gradient until it is well under max_condition, then senses the top
    as from anywhere else; without that motion the first one would head into the stop."""
    data = yaml.safe_load(share_file("april_sim", scenes.__file__, "config", "scenes",
                                     "default.yaml").read_text())
    joints = SCENE.initial_joints.copy()
    joints[4] = np.radians(-5.0)
    data["robot"]["initial_joints"] = joints.tolist()
    path = tmp_path / "near_singular.yaml"
    path.write_text(yaml.safe_dump(data))
    sim = make_sim(scene_path=path, seed=3)
    assert puma560.condition(sim.q, SETTINGS.tool_in_flange) > 2 * SETTINGS.max_condition
    seen, heights = [], []
    truth = scenes.true_face(SCENE, LIBRARY, "box_1", "face_1")
    goal = goal_for(sp.PLANE, scenes.perturbed(truth, OFF_POSITION, OFF_ANGLE))
    sequencer = Sequencer(goal, SETTINGS)

    def on_step(step, _sample, _twist):
        seen.append(puma560.condition(sim.q, SETTINGS.tool_in_flange))
        if sequencer.command is not None and sequencer.command.phase == "start":
            heights.append(step.tool_true[2, 3])

    try:
        run = offline.run_goal(sim, sequencer, on_step=on_step)
    finally:
        sim.close()
    assert run.error is None and run.contacts == 0
    assert run.outcome.motions[0] == rc.LEAVING
    # Out of the singularity without coming down (the servo's lag and the robot's noise
    # aside: 1 mm).
    assert len(heights) > 10 and min(heights) > heights[0] - 1e-3
    assert_within_3_sigma(sp.PLANE, run.outcome.feature, truth)
    assert max(seen) < 60.0                                 # never at the hard stop


def test_a_goal_that_starts_at_a_joint_limit_first_turns_back_inside(tmp_path):
    """The robot where an earlier goal's compliant rotation stopped it, the wrist's pitch
    (puma_joint_5) 1.5 deg from its limit: the goal turns that joint back towards the
    middle of its range until it is twice joint_margin inside, without coming down, then
    senses the top as from anywhere else. (Without it, a retreat that keeps the tool's
    orientation can push the joint on into the limit: seen after a compliant rotation
    onto the wedge's slope in the scenes study, where the next goal stopped there too.)"""
    data = yaml.safe_load(share_file("april_sim", scenes.__file__, "config", "scenes",
                                     "default.yaml").read_text())
    joints = SCENE.initial_joints.copy()
    joints[4] = puma560.JOINT_LOWER[4] + np.radians(1.5)
    data["robot"]["initial_joints"] = joints.tolist()
    path = tmp_path / "at_a_limit.yaml"
    path.write_text(yaml.safe_dump(data))
    sim = make_sim(scene_path=path, seed=3)
    heights, pitch = [], []
    truth = scenes.true_face(SCENE, LIBRARY, "box_1", "face_1")
    goal = goal_for(sp.PLANE, scenes.perturbed(truth, OFF_POSITION, OFF_ANGLE))
    sequencer = Sequencer(goal, SETTINGS)

    def on_step(step, _sample, _twist):
        c = sequencer.command
        if c is not None and sequencer.motions[c.motion] == rc.LEAVING_LIMITS:
            heights.append(step.tool_true[2, 3])
            pitch.append(sim.q[4])

    try:
        run = offline.run_goal(sim, sequencer, on_step=on_step)
    finally:
        sim.close()
    assert run.error is None and run.contacts == 0
    assert rc.LEAVING_LIMITS in run.outcome.motions
    assert run.outcome.motions.index(rc.LEAVING_LIMITS) < run.outcome.motions.index(
        "retreat" if "retreat" in run.outcome.motions else "transfer")
    # Turned towards the middle: back past twice the margin, never further out.
    assert pitch[-1] - puma560.JOINT_LOWER[4] >= 2 * SETTINGS.joint_margin - np.radians(0.5)
    assert min(pitch) >= pitch[0] - np.radians(0.1)
    assert len(heights) > 10 and min(heights) > heights[0] - 1e-3       # never down
    assert_within_3_sigma(sp.PLANE, run.outcome.feature, truth)


# --- faces narrower than the default pair: the fingers narrowed ----------------------------
#: A bar 3 cm wide (sim_tools.BAR) on the table, turned 17 deg.
BAR_SCENE = [{"name": "bar_1", "model": "bar", "x": 0.62, "y": -0.05, "yaw": 0.3}]
NEAR_POSITION, NEAR_ANGLE = 0.001, np.radians(1.0)   # a hypothesis that keeps to 3 cm


def on_the_bar(tmp_path, seed):
    """The simulation with the bar, its library and scene: ``(sim, library, scene)``."""
    models = models_with_bar(tmp_path)
    sim = make_sim(scene_path=scene_file(tmp_path, BAR_SCENE), models_path=models, seed=seed)
    return sim, sim.library, sim.scene


def near_goal(kind, truth, **fields):
    position, quaternion, ros_cov = sp.to_pose_with_covariance(
        scenes.perturbed(truth, NEAR_POSITION, NEAR_ANGLE),
        np.diag([NEAR_POSITION**2] * 3 + [NEAR_ANGLE**2] * 3))
    return goals.check_goal(kind, position, quaternion, ros_cov.ravel(), standoff=0.05,
                            speed_limit=0.0, timeout=0.0, settings=SETTINGS, **fields)


def test_a_plane_on_a_3_cm_face_is_sensed_with_the_fingers_narrowed(tmp_path):
    """The bar's top, 3 cm wide: the pair at the default opening (72 mm) would not fit; the
    server chooses 8 mm (a 20 mm span, 5 mm kept beyond each beam), moves the fingers
    there first, and senses the plane with the mounts and C of that span."""
    sim, library, scene = on_the_bar(tmp_path, seed=5)
    truth = scenes.true_face(scene, library, "bar_1", "face_1")
    goal = near_goal(sp.PLANE, truth, length=0.03)
    assert goal.opening == pytest.approx(0.008)
    sequencer = Sequencer(goal, SETTINGS)
    try:
        run = offline.run_goal(sim, sequencer)
        assert sim.opening == pytest.approx(0.008)
    finally:
        sim.close()
    assert run.error is None and run.contacts == 0
    assert run.outcome.motions == ("opening", "transfer", "descent", "guarded approach",
                                   "compliant approach", "compliant rotation")
    assert sequencer.settings.pair_span == pytest.approx(0.020)
    assert_within_3_sigma(sp.PLANE, run.outcome.feature, truth)


def test_an_edge_along_a_3_cm_face_is_crossed_with_the_fingers_narrowed(tmp_path):
    """The bar's -y top edge, its face (the top) 3 cm wide: the plane sensed 15 mm in, the
    pair along the edge, both crossings."""
    sim, library, scene = on_the_bar(tmp_path, seed=3)
    truth = scenes.true_edge(scene, library, "bar_1", 4, 5, "face_1")
    goal = near_goal(sp.EDGE, truth, length=0.16, width=0.03)
    assert goal.opening == pytest.approx(0.008)
    try:
        run = offline.run_goal(sim, Sequencer(goal, SETTINGS))
    finally:
        sim.close()
    assert run.error is None and run.contacts == 0
    assert_within_3_sigma(sp.EDGE, run.outcome.feature, truth)
    (plane,) = run.outcome.by_products
    assert_within_3_sigma(sp.PLANE, plane, scenes.true_face(scene, library, "bar_1", "face_1"))
    assert run.outcome.motions[0] == "opening"
    assert len([m for m in run.outcome.motions if m.startswith("guarded motion across")]) == 2


def test_fingers_that_would_close_on_an_object_end_the_goal_before_anything_moves(tmp_path):
    """The fingers round a block (1.2 cm open, the block 6 cm): a goal asking for 4 cm would
    close them on it. The simulator refuses the opening, the goal ends as an obstacle,
    nothing moved and nothing touched."""
    sim, cell = fingers_round_a_block(tmp_path, 0.12, seed=4)
    settings = pl.Settings.from_cell(load_cell(cell))
    top = np.array([0.65, 0.0, 0.25, 0.0, 0.0, 0.0])
    position, quaternion, ros_cov = sp.to_pose_with_covariance(top, np.eye(6) * 1e-6)
    goal = goals.check_goal(sp.PLANE, position, quaternion, ros_cov.ravel(), 0.0, 0.05, 0.0, 0.0,
                            settings=settings, opening=0.04)
    q = sim.q.copy()
    seen = []
    try:
        run = offline.run_goal(sim, Sequencer(goal, settings),
                               on_step=lambda step, sample, twist: seen.append(step))
        assert sim.opening == 0.12 and not sim.faulted
        np.testing.assert_allclose(sim.q, q, atol=1e-12)
    finally:
        sim.close()
    assert run.error.cause == ob.OBSTACLE and run.contacts == 0
    assert "the gripper did not take the opening 0.04 m: refused opening 0.04 m: " \
           "gripper_right_finger would touch b" in str(run.error)
    assert all(s.state == IDLE and not s.contacts for s in seen)
