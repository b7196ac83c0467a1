"""Active recognition against the simulated cell without ROS: the whole loop in one.

``run_recognition`` drives the loop the Recognize action server drives over ROS
(april_recognition.loop.RecognitionLoop), each goal it asks for run by a sensing of its
own instead of the sensing server: ``SimulatedSensing`` makes it into the SenseFeature
goal the server would send (the same message, checked by the same conversion) and runs
it on a CellSimulation (april_bringup.offline.run_goal); ``OracleSensing`` answers it on
the true object without a simulator (april_recognition.synthetic.SensingOracle). Its end
(cause, message, features) goes back to the loop, until the loop finishes. For tests,
the demo's figures and Monte-Carlo studies of recognition.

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
from april_recognition import loop as lp
from april_recognition.conversions import prior_from_msg, recognizer_from
from april_recognition.loop import GoalRequest, RecognitionLoop, SensingEnd
from april_recognition.recognizer import PARAMETERS as RECOGNIZER_PARAMETERS
from april_recognition.sensable import Sensable, SensingLimits
from april_recognition.sensed import from_sensing
from april_sensing.conversions import goal_from_msg, goal_msg
from april_sensing.observations import SensingError
from april_sensing.planning import Settings
from april_sensing.runner import Sequencer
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
class GoalRun:
    """What one sensing goal did on the simulator: the features as sensed
    (april_sensing.strategies.Feature), its steps, the simulator's clock when it ended
    (s), the tool's true path (n, 3) in world (m), and the robot's contacts (goal:
    none)."""

    features: tuple = ()
    steps: int = 0
    sim_time: float = 0.0
    tool_path: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)), repr=False)
    contacts: int = 0


@dataclass
class RecognitionRun:
    """What ``run_recognition`` saw: the final decision, each goal's record
    (april_recognition.loop.GoalRecord) and run on the simulator (``GoalRun``, the same
    order), the times."""

    finish: ac.Finish
    goals: list
    runs: list
    sim_time: float
    wall_time: float


class SimulatedSensing:
    """Sensing goals run on a CellSimulation as the sensing server would run them: the
    same SenseFeature message, checked by the same conversion, the goal's runner closed
    over the simulator (april_bringup.offline.run_goal).

    Parameters
    ----------
    sim : april_sim.simulation.CellSimulation
    settings : april_sensing.planning.Settings
        The sensing server's.
    """

    def __init__(self, sim, settings):
        self.sim, self.settings = sim, settings

    @property
    def time(self) -> float:
        """The simulator's clock (s)."""
        return self.sim.time

    def __call__(self, request: GoalRequest, name: str) -> tuple:
        """Run the goal of ``request``; its features are named ``name``:
        ``(SensingEnd, GoalRun)``."""
        c = request.candidate
        msg = goal_msg(c.kind, c.x, c.cov, c.length, request.standoff,
                       timeout=request.timeout, opening=c.opening, width=c.width)
        try:
            goal = goal_from_msg(msg, self.settings)
        except SensingError as error:
            return (SensingEnd(error.cause, f"goal rejected, robot not moved: {error}"),
                    GoalRun())
        path = []
        run = offline.run_goal(self.sim, Sequencer(goal, self.settings),
                               on_step=lambda step, _s, _t: path.append(
                                   step.tool_true[:3, 3].copy()))
        sensed = () if run.outcome is None else (*run.outcome.by_products,
                                                 run.outcome.feature)
        mine = [from_sensing(f.kind, f.x, f.cov, f.points, name) for f in sensed]
        last, by = (mine[-1], tuple(mine[:-1])) if mine else (None, ())
        end = (SensingEnd("", run.outcome.message, last, by) if run.error is None
               else SensingEnd(run.error.cause, str(run.error), last, by))
        return end, GoalRun(sensed, run.steps, run.sim_time, np.array(path).reshape(-1, 3),
                            run.contacts)


class OracleSensing:
    """Sensing goals answered by an april_recognition.synthetic.SensingOracle (the true
    object, no simulator): what ``SimulatedSensing`` gives, in no time."""

    time = 0.0

    def __init__(self, oracle):
        self.oracle = oracle

    def __call__(self, request: GoalRequest, name: str) -> tuple:
        return self.oracle(request), GoalRun()


def run_recognition(loop: RecognitionLoop, sensing, on_goal=None) -> RecognitionRun:
    """Run one recognition until its loop finishes, each goal by ``sensing``.

    Parameters
    ----------
    loop : april_recognition.loop.RecognitionLoop
        Of an ActiveRecognition made with the footprint the vision gives and the table as
        the support.
    sensing : SimulatedSensing or OracleSensing
        ``sensing(request, name) -> (SensingEnd, GoalRun)``, with its clock ``time``
        (s).
    on_goal : callable, optional
        ``on_goal(record, goal_run)`` after each goal.
    """
    started, sim_start = time.perf_counter(), sensing.time
    runs = []
    while not isinstance(step := loop.next(), ac.Finish):
        end, goal_run = sensing(step, f"goal {len(runs) + 1}")
        record = loop.ended(end)
        runs.append(goal_run)
        if on_goal is not None:
            on_goal(record, goal_run)
    return RecognitionRun(step, list(loop.records), runs, sensing.time - sim_start,
                          time.perf_counter() - started)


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
    parameters = {name: p.default for name, p in RECOGNIZER_PARAMETERS.items()}
    parameters["support_height"] = float(scene.table.height)
    _, recognizer, support = recognizer_from(parameters)
    sensable = Sensable(recognizer.models, SensingLimits.from_settings(settings))
    server = {name: p.default for name, p in lp.PARAMETERS.items()}
    sim = CellSimulation(cell, library, scene, SimConfig(seed=seed))
    try:
        seen = sim.footprints()
        if len(seen) != 1:
            raise ValueError(f"{scene_file}: the vision sees {len(seen)} footprints, not one")
        runner = ac.ActiveRecognition(recognizer, sensable, prior_from_msg(seen[0]), support,
                                      choice=choice, seed=seed)
        loop = RecognitionLoop(runner, server["standoff"], server["sense_timeout"])
        return (run_recognition(loop, SimulatedSensing(sim, settings), on_goal=on_goal),
                runner, scene)
    finally:
        sim.close()
