"""The recognition without ROS on the simulated cell (april_bringup.active: the loop the
Recognize server drives, each goal run on the simulator as the sensing server runs it):
the README's seed recognized and located within 3 sigma of the simulator's truth, and a
chamfer's edge sensed where a crossing finds it. The demo's ten seeds and the
information-driven choice against its baselines over many placements are make bench's
(benchmarks/bench.py, the active-recognition table)."""

import numpy as np
import pytest
import yaml
from scipy.stats import chi2

import april_spmodel as sp
from april_bringup.active import (
    SimulatedSensing,
    error_in_sigmas,
    one_object_scene,
    recognize_offline,
)
from april_description.cell import load_cell
from april_description.config_file import share_file
from april_description.models import load_models
from april_recognition import choice as ch
from april_recognition import evidence as ev
from april_recognition import loop as lp
from april_recognition.models import compile_library
from april_recognition.predictions import found_by
from april_recognition.recognizer import Hypothesis
from april_recognition.sensable import Sensable, SensingLimits
from april_sensing.planning import Settings
from april_sim import scene as scenes
from april_sim.settings import SimConfig
from april_sim.simulation import CellSimulation

BASE = share_file("april_sim", scenes.__file__, "config", "scenes", "default.yaml")
LIBRARY = load_models()
SETTINGS = Settings.from_cell(load_cell())
MODELS = compile_library(LIBRARY, SETTINGS.jump_threshold)
LIMITS = SensingLimits.from_settings(SETTINGS)


def test_the_readmes_seed_is_recognized_offline_within_3_sigma(tmp_path):
    """Seed 1, a tall box: recognized in at most two goals, each taken as the evidence its
    end says, located within the 99.7 % gate of the truth, without a contact."""
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(one_object_scene(BASE, 1)))
    run, runner, scene = recognize_offline(path, 1)
    truth = scene.objects[0]
    assert truth.model == "tall_box"
    assert run.finish.recognized, run.finish.message
    assert 1 <= len(run.goals) <= 2 and len(run.runs) == len(run.goals)
    for record in run.goals:
        assert record.status == (ev.SENSED if not record.end.cause
                                 else ev.failure_kind(record.end.cause))
        assert record.outcome.startswith(f"{sp.KIND_NAMES[record.candidate.kind]} ")
    assert all(g.contacts == 0 and g.steps > 0 for g in run.runs)
    assert all(g.tool_path.shape == (g.steps, 3) for g in run.runs)
    assert 0.0 < run.sim_time <= run.runs[-1].sim_time
    best = runner.best
    nees, _ = error_in_sigmas(sp.matrix_to_location(truth.pose), best.x, best.cov,
                              MODELS[best.model].model.symmetries)
    assert best.model == "tall_box" and nees < chi2.ppf(0.997, 6)


def test_a_chamfers_edge_is_sensed_where_a_crossing_finds_it(tmp_path):
    """The chamfered box's edge between its top and the chamfer (135 deg): crossing it
    from the top, the range jumps only once the chamfer has fallen by the jump threshold,
    5 mm out; the edge is sensed there (the recognition model's edge), within 3 sigma, its
    face with it, without a contact."""
    pose = np.array([0.62, -0.02, 0.20, 0.0, 0.0, 0.3])
    data = yaml.safe_load(BASE.read_text())
    data["objects"] = [{"name": "chamfered_box_1", "model": "chamfered_box",
                        "x": float(pose[0]), "y": float(pose[1]), "yaw": float(pose[5])}]
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(data))
    model = MODELS["chamfered_box"]
    target = next(t for t in Sensable(MODELS, LIMITS).targets["chamfered_box"]
                  if t.feature == "edge_6_7")
    prior = Hypothesis("chamfered_box", pose, np.diag([0.004**2] * 3 + [0.02**2] * 3),
                       (), 0.0)
    candidate = ch.candidate(prior, target, 0.0, "")
    request = lp.GoalRequest(candidate, 0.05, 120.0)
    sim = CellSimulation(load_cell(), LIBRARY, scenes.load_scene(LIBRARY, path),
                         SimConfig(seed=2))
    try:
        end, run = SimulatedSensing(sim, SETTINGS)(request, "goal 1")
    finally:
        sim.close()
    assert end.cause == "", end.message
    assert run.contacts == 0 and [f.kind for f in run.features] == [sp.PLANE, sp.EDGE]
    truth = Hypothesis("chamfered_box", pose, np.zeros((6, 6)), (), 0.0)
    crossed, _ = found_by(model, truth, sp.EDGE, candidate.x, candidate.length, LIMITS)
    e = sp.bound_error(sp.EDGE, crossed, end.feature.x)
    b = sp.binding_matrix(sp.EDGE)
    assert float(e @ np.linalg.solve(b @ end.feature.cov @ b.T, e)) < chi2.ppf(0.997, 4)
    # Where the model has the edge is 5 mm across from where a crossing finds it: more
    # than the gate above allows (the sensed edge's standard deviation across is about
    # 1 mm), so an edge sensed at the model's place would have failed it.
    edge = next(e for e in model.model.edges if e.name == "edge_6_7")
    as_modelled = sp.oplus(pose, sp.matrix_to_location(edge.frame))
    offset = sp.bound_error(sp.EDGE, crossed, as_modelled)
    assert np.hypot(offset[0], offset[1]) == pytest.approx(0.005, abs=5e-4)
    assert float(offset @ np.linalg.solve(b @ end.feature.cov @ b.T, offset)) > chi2.ppf(
        0.997, 4)
    assert ev.usable(sp.EDGE, end.feature.x, candidate.x)


def test_the_oracle_recognizes_a_look_alike_from_the_footprint_the_simulator_gives(tmp_path):
    """recognize_offline on the sensing oracle with the look-alike library: it starts
    from the footprint a simulator of the same seed gives first (the same draw of the
    vision's noise), no time passes on the cell's clock, nothing touches; the ridge is
    recognized and located within 3 sigma."""
    from april_bringup.active import OfflineSetup
    from april_description import models as models_module

    setup = OfflineSetup.load(share_file("april_description", models_module.__file__,
                                         "config", "lookalikes.yaml"))
    assert set(setup.recognizer.models) == set(setup.library.names()) >= {"step", "ridge"}
    data = yaml.safe_load(BASE.read_text())
    data["objects"] = [{"name": "ridge_1", "model": "ridge", "x": 0.6, "y": -0.03,
                        "yaw": 0.4}]
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(data))
    run, runner, scene = recognize_offline(path, 5, oracle=True, setup=setup)
    sim = CellSimulation(setup.cell, setup.library, scene, SimConfig(seed=5))
    try:
        seen = sim.footprints()[0]
    finally:
        sim.close()
    assert (runner.footprint.x, runner.footprint.y, runner.footprint.yaw) == (
        seen.x, seen.y, seen.yaw)
    assert run.sim_time == 0.0 and all(r.contacts == 0 and r.steps == 0 for r in run.runs)
    assert run.finish.recognized, run.finish.message
    best = runner.best
    nees, _ = error_in_sigmas(sp.matrix_to_location(scene.objects[0].pose), best.x,
                              best.cov, setup.recognizer.models["ridge"].model.symmetries)
    assert best.model == "ridge" and nees < chi2.ppf(0.997, 6)
