"""Active recognition against the simulated cell without ROS: the whole loop in one.

``run_recognition`` does what the Recognize action server does over ROS, on a
CellSimulation: it asks april_recognition.active.ActiveRecognition for the next decision,
makes the SenseFeature goal the server would send (the same message, checked by the same
conversion), runs it with april_bringup.offline.run_goal, gives the runner the features or
the failure, and goes on until the runner says stop. For tests, the demo's figures and
Monte-Carlo studies of recognition.

``one_object_scene`` writes the demo's scene: the default table and start with one object
of a model drawn among the confusable ones, at a random place and yaw; ``recognize_offline``
runs the demo's recognition on a scene without ROS, with the servers' defaults.
"""

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from april_bringup import offline
from april_description.cell import load_cell
from april_description.models import load_models
from april_recognition import active as ac
from april_recognition.conversions import (
    RECOGNIZER_PARAMETERS,
    prior_from_msg,
    recognizer_from,
)
from april_recognition.sensable import SensingLimits
from april_recognition.sensed import from_sensing
from april_sensing.conversions import goal_from_msg, goal_msg
from april_sensing.motions import Settings
from april_sensing.observations import SensingError
from april_sensing.strategies import Sequencer
from april_sim import scene as scenes
from april_sim.settings import SimConfig
from april_sim.simulation import CellSimulation

#: Models the fixed vision cannot tell apart (one footprint: the same height or not, a
#: sloped top, a chamfer) and the frontal pair can sense: the smaller models' faces are
#: too narrow for its beams, 7.2 cm apart (docs/recognition.md, "Active recognition").
CONFUSABLE = ("box", "tall_box", "ramp", "chamfered_box")
#: Where the demo's object stands (world x, y, m): within the tool's comfortable reach.
REGION = ((0.56, 0.68), (-0.10, 0.10))


@dataclass
class GoalRecord:
    """One sensing goal of a recognition: the candidate, how it ended, what it gave."""

    candidate: ac.Candidate
    status: str                      # "sensed", or a failure kind of april_recognition.active
    message: str
    features: tuple = ()             # april_sensing.strategies.Feature, as sensed
    steps: int = 0
    sim_time: float = 0.0
    tool_path: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)), repr=False)
    contacts: int = 0                # the robot's contacts during the goal (goal: none)


@dataclass
class RecognitionRun:
    """What ``run_recognition`` saw: the final decision, the goals, the times."""

    finish: ac.Finish
    goals: list
    sim_time: float
    wall_time: float


def run_recognition(sim, runner: ac.ActiveRecognition, settings, standoff: float = 0.05,
                    on_goal=None) -> RecognitionRun:
    """Run one recognition on a CellSimulation until the runner finishes.

    Parameters
    ----------
    sim : april_sim.simulation.CellSimulation
    runner : april_recognition.active.ActiveRecognition
        Made with the footprint the vision gives and the table as the support.
    settings : april_sensing.motions.Settings
        The sensing server's.
    standoff : float
        The goals' standoff (m).
    on_goal : callable, optional
        ``on_goal(record)`` after each goal.
    """
    started, sim_start = time.perf_counter(), sim.time
    records = []
    while True:
        decision = runner.decide()
        if isinstance(decision, ac.Finish):
            return RecognitionRun(decision, records, sim.time - sim_start,
                                  time.perf_counter() - started)
        c = decision.candidate
        msg = goal_msg(c.kind, c.x, c.cov, c.length, standoff)
        try:
            goal = goal_from_msg(msg, settings)
        except SensingError as error:
            runner.could_not_run(c)
            record = GoalRecord(c, ac.COULD_NOT_RUN, str(error))
        else:
            path = []
            run = offline.run_goal(sim, Sequencer(goal, settings),
                                   on_step=lambda step, _s, _t, path=path: path.append(
                                       step.tool_true[:3, 3].copy()))
            tool_path = np.array(path).reshape(-1, 3)
            name = f"goal {len(records) + 1}"
            sensed = () if run.outcome is None else (*run.outcome.by_products,
                                                     run.outcome.feature)
            mine = [from_sensing(f.kind, f.x, f.cov, f.points, name) for f in sensed]
            cause = None if run.error is None else run.error.cause
            status = runner.goal_ended(c, cause, mine[:-1], mine[-1] if mine else None)
            message = run.outcome.message if run.error is None else str(run.error)
            record = GoalRecord(c, status, message, sensed, run.steps, run.sim_time,
                                tool_path, run.contacts)
            if status == ac.FATAL:
                records.append(record)
                if on_goal is not None:
                    on_goal(record)
                return RecognitionRun(ac.Finish(False, f"the cell stopped: {run.error}"),
                                      records, sim.time - sim_start,
                                      time.perf_counter() - started)
        records.append(record)
        if on_goal is not None:
            on_goal(record)


def one_object_scene(base_file, seed: int, models=CONFUSABLE, region=REGION) -> dict:
    """The data of a scene file: ``base_file``'s table, start and vision, with one object
    of a model drawn from ``models`` at a random x, y in ``region`` (m) and a random yaw,
    all from ``seed``. The caller writes it and loads it (april_sim.scene checks that the
    object stands wholly on the table)."""
    data = yaml.safe_load(Path(base_file).read_text())
    rng = np.random.default_rng(seed)
    model = str(rng.choice(list(models)))
    (x0, x1), (y0, y1) = region
    data["objects"] = [{"name": f"{model}_1", "model": model,
                        "x": round(float(rng.uniform(x0, x1)), 4),
                        "y": round(float(rng.uniform(y0, y1)), 4),
                        "yaw": round(float(rng.uniform(-np.pi, np.pi)), 4)}]
    return data


def recognize_offline(scene_file, seed: int, on_goal=None,
                      choice: str = "information") -> tuple:
    """The demo's recognition of the one object of ``scene_file`` on a CellSimulation with
    ``seed``, without ROS: the vision's footprint as the prior, the table as the support,
    the recognizer, the sensing and the runner with the servers' defaults, the next
    feature chosen by ``choice`` (april_recognition.active.CHOICES; the random one seeded
    with ``seed``). Returns ``(RecognitionRun, ActiveRecognition, Scene)``."""
    library, cell = load_models(), load_cell()
    scene = scenes.load_scene(library, scene_file)
    settings = Settings.from_cell(cell)
    parameters = {name: default for name, (default, _) in RECOGNIZER_PARAMETERS.items()}
    parameters["support_height"] = float(scene.table.height)
    _, recognizer, support = recognizer_from(parameters)
    sim = CellSimulation(cell, library, scene, SimConfig(seed=seed))
    try:
        seen = sim.footprints()
        if len(seen) != 1:
            raise ValueError(f"{scene_file}: the vision sees {len(seen)} footprints, not one")
        runner = ac.ActiveRecognition(recognizer, SensingLimits.from_settings(settings),
                                      prior_from_msg(seen[0]), support, choice=choice,
                                      seed=seed)
        return run_recognition(sim, runner, settings, on_goal=on_goal), runner, scene
    finally:
        sim.close()
