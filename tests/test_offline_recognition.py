"""The demo's recognition without ROS (april_bringup.active.recognize_offline, the loop
the Recognize server drives, on the simulated cell): the seeds whose objects it once got
wrong, each recognized and located within 3 sigma of the simulator's truth."""

import numpy as np
import yaml
from scipy.stats import chi2

import april_spmodel as sp
from april_bringup.active import one_object_scene, recognize_offline
from april_bringup.demo import error_in_sigmas
from april_description.config_file import share_file
from april_description.models import load_models
from april_recognition import evidence as ev
from april_recognition.models import compile_library
from april_sim import scene as scenes

BASE = share_file("april_sim", scenes.__file__, "config", "scenes", "default.yaml")
MODELS = compile_library(load_models())


def recognized(tmp_path, seed: int) -> tuple:
    """The run, the runner, the true object, and the answer's NEES against the truth."""
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(one_object_scene(BASE, seed)))
    run, runner, scene = recognize_offline(path, seed)
    truth = scene.objects[0]
    best = runner.best
    nees, _ = error_in_sigmas(sp.matrix_to_location(truth.pose), best.x, best.cov,
                              MODELS[best.model].model.symmetries)
    return run, runner, truth, nees


def test_a_chamfered_box_is_told_from_the_box_by_the_edge_its_chamfer_moves(tmp_path):
    """Seed 0: the top fits the box and the chamfered box alike; crossing the box's edge
    on the chamfer's side finds the chamfer's edge 1.5 cm in (where a crossing finds it),
    which only the chamfered box explains."""
    run, runner, truth, nees = recognized(tmp_path, 0)
    assert truth.model == "chamfered_box"
    assert run.finish.recognized, run.finish.message
    assert runner.best.model == "chamfered_box" and nees < chi2.ppf(0.997, 6)
    assert any(r.candidate.kind == sp.EDGE for r in run.goals)
    assert len(run.runs) == len(run.goals)
    assert all(g.contacts == 0 and g.steps > 0 for g in run.runs)    # each goal's own count
    assert "box" not in {h.model for h, p in zip(runner.hypotheses, runner.probabilities,
                                                 strict=True) if p > 0.01}


def test_a_robot_left_at_a_singularity_is_moved_out_and_the_ramp_recognized(tmp_path):
    """Seed 8: a plane goal on the ramp's slope, turned the other way than hypothesized,
    stops the robot at its wrist singularity; the next goal moves it out and senses the
    slope, which tells the ramp's two places apart."""
    run, runner, truth, nees = recognized(tmp_path, 8)
    assert truth.model == "ramp"
    stopped = [k for k, r in enumerate(run.goals) if "robot stopped" in r.message]
    assert stopped and any(r.status == ev.SENSED for r in run.goals[stopped[0] + 1:])
    assert run.finish.recognized, run.finish.message
    assert runner.best.model == "ramp" and nees < chi2.ppf(0.997, 6)
    assert float(runner.probabilities[0]) >= 0.99                    # one place left
    assert np.isfinite(run.sim_time) and run.sim_time > 0.0
