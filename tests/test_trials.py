"""The trials a study and `make bench` send to workers (april_bringup.trials): installed,
so that a Dask worker started on its own runs them, and giving the same figures there as
in this process."""

import concurrent.futures
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from april_bringup import study, trials
from april_bringup.placements import draw_object
from april_cli import rosenv
from april_description import models as models_module
from april_description.config_file import share_file
from april_ros.processes import end_processes
from april_sim import scene as scenes

LOOKALIKES = Path(share_file("april_description", models_module.__file__, "config",
                             "lookalikes.yaml")).read_text()
BASE = yaml.safe_load(Path(share_file("april_sim", scenes.__file__, "config", "scenes",
                                      "default.yaml")).read_text())
#: How long the cluster is given to come up, and the trials to come back (s).
START_WAIT, RESULT_WAIT = 30.0, 40.0


def oracle_trial(seed: int, model: str, choice: str) -> trials.RecognitionTrial:
    """A recognition on the sensing oracle (about a second): ``model`` of the look-alike
    library drawn at a place of ``seed``."""
    return trials.RecognitionTrial("lookalikes", {**BASE, "objects": [
        draw_object(seed, [model])]}, seed, choice, LOOKALIKES, oracle=True)


def without_wall_time(row: dict) -> dict:
    return {k: v for k, v in row.items() if k != "wall_time"}


def test_an_oracle_trial_gives_its_row_and_the_same_row_again():
    """One oracle recognition of the tall look-alike box: every key of the row, the true
    model and the answer, no time on the cell's clock; the same trial run again, the
    same figures (the oracle, the vision and the choice all seeded)."""
    trial = oracle_trial(3, "box_8", "information")
    row = trials.recognition_trial(trial)
    assert tuple(row) == trials.ROW_KEYS
    assert (row["scene"], row["seed"], row["choice"], row["true_model"]) == (
        "lookalikes", 3, "information", "box_8")
    assert row["sim_time"] == 0.0 and row["contacts"] == 0 and row["goals"] >= 1
    assert row["right"] == (row["recognized"] and row["model"] == "box_8"
                            and row["nees"] < 19.8)
    assert without_wall_time(trials.recognition_trial(trial)) == without_wall_time(row)


def _wait_for_file(path: Path, process: subprocess.Popen, seconds: float) -> dict:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if process.poll() is not None:
            pytest.fail(f"the Dask scheduler ended with {process.returncode} before it "
                        "wrote its address")
        if path.exists() and path.stat().st_size:
            try:
                return json.loads(path.read_text())
            except json.JSONDecodeError:
                pass                            # still being written
        time.sleep(0.1)
    pytest.fail(f"the Dask scheduler wrote no address in {seconds:g} s")


@pytest.mark.slow
@pytest.mark.timeout(150)
def test_trials_on_a_dask_scheduler_and_worker_of_their_own_give_the_figures_of_this_process(
        tmp_path, capsys):
    """`dask scheduler` and `dask worker` started as processes of their own on loopback
    (a free port, no dashboard, the project's DDS environment), in a folder that is not
    the checkout: the worker cannot import benchmarks/, and runs the installed trials.
    Oracle recognitions and recognizer cases through the cluster give the figures they
    give here, and so does a study sent there (--scheduler). Every wait is bounded (a
    worker that never comes fails the test), and the test ends the two processes it
    started, by their ids."""
    from distributed import Client

    dask = shutil.which("dask") or str(Path(sys.executable).parent / "dask")
    env = dict(os.environ)
    rosenv.apply(env)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    file = tmp_path / "scheduler.json"
    started = {}
    try:
        started["scheduler"] = subprocess.Popen(
            [dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(file)], cwd=tmp_path, env=env,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        address = _wait_for_file(file, started["scheduler"], START_WAIT)["address"]
        assert address.startswith("tcp://127.0.0.1:")
        started["worker"] = subprocess.Popen(
            [dask, "worker", address, "--host", "127.0.0.1", "--nworkers", "1",
             "--nthreads", "1", "--no-dashboard", "--death-timeout", f"{START_WAIT:.0f}s"],
            cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        work = [oracle_trial(2, "ramp_y", "random")]   # the seeded draw, in another process
        local = [trials.recognition_trial(t) for t in work]
        local_cases = [trials.rates_case(1)]
        with Client(address, timeout=START_WAIT) as client:
            client.wait_for_workers(1, timeout=START_WAIT)
            assert set(client.run(lambda: importlib.util.find_spec(
                "recognition_benchmark") is None).values()) == {True}
            executor = client.get_executor()
            remote = list(executor.map(trials.recognition_trial, work, timeout=RESULT_WAIT))
            remote_cases = list(executor.map(trials.rates_case, [1], timeout=RESULT_WAIT))
        study_argv = ["--models", "lookalikes", "--scene", "any_object", "--seeds", "3",
                      "--choice", "fixed", "--oracle", "--json"]
        assert study.main([*study_argv, "--scheduler", address]) == 0
        on_cluster = capsys.readouterr().out
    except concurrent.futures.TimeoutError:
        pytest.fail(f"the trials did not come back from the cluster in {RESULT_WAIT:g} s")
    finally:
        # The worker first, alone: ended with its scheduler, it waits for the scheduler's
        # comms to time out (8 s measured) before it exits.
        killed = [k for name in ("worker", "scheduler") if name in started
                  for k in end_processes({name: started[name]})]
    assert not killed, f"ignored SIGTERM: {[name for name, _ in killed]}"
    assert [without_wall_time(r) for r in remote] == [without_wall_time(r) for r in local]
    assert [(r["choice"], r["true_model"]) for r in remote] == [("random", "ramp_y")]
    assert remote_cases == local_cases
    assert study.main(study_argv) == 0
    here = capsys.readouterr().out
    rows = [[without_wall_time(json.loads(line)) for line in out.splitlines()]
            for out in (on_cluster, here)]
    assert len(rows[0]) == 2 and rows[0][0] == rows[1][0]    # the row; the summary's times


def test_an_answer_is_right_by_the_covariance_it_reports():
    """The box 3 cm along y from where its answer puts it, a direction its sensed
    features leave free (their covariance loose along y and in yaw, the footprint's
    tight): judged from all, the answer claims 0.1 mm there and is wrong; judged from
    the features, it claims 0.5 m and is right; a wrong model, or no answer, is never
    right, and an answer not recognized is not right."""
    from dataclasses import replace
    from types import SimpleNamespace

    import numpy as np

    import april_spmodel as sp
    from april_recognition import active as ac
    from april_recognition.recognizer import Hypothesis

    setup = trials.setup_of(None)
    pose = np.array([0.62, -0.05, 0.20, 0.0, 0.0, 0.35])
    loose = np.diag([1e-8, 0.5**2, 1e-8, 1e-8, 1e-8, 0.3**2])
    hyp = Hypothesis("box", pose, np.eye(6) * 1e-8, (), 0.0, sensed_cov=loose)
    truth = SimpleNamespace(model="box", pose=sp.location_to_matrix(
        sp.oplus(pose, [0.0, 0.03, 0.0, 0.0, 0.0, 0.0])))

    def judged(precision_from, model="box"):
        runner = ac.ActiveRecognition(setup.recognizer, setup.sensable, None, None,
                                      precision_from=precision_from)
        runner.hypotheses = (replace(hyp, model=model),)
        runner.probabilities = np.array([1.0])
        return runner

    nees, right = trials._right(setup, truth, judged("all"), True)
    assert not right and nees == pytest.approx(0.03**2 / 1e-8, rel=1e-3)
    nees, right = trials._right(setup, truth, judged("features"), True)
    assert right and nees == pytest.approx(0.03**2 / 0.5**2, rel=1e-3)
    assert not trials._right(setup, truth, judged("features"), False)[1]
    assert trials._right(setup, truth, judged("features", "tall_box"), True) == (None, False)
    assert trials._right(setup, truth, None, True) == (None, False)
