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
of a model drawn among the confusable ones, at a random place and yaw (``draw_object``);
``recognize_offline`` runs the demo's recognition on a scene without ROS, with the
servers' defaults, on the simulator or on the sensing oracle, with any model library
(``OfflineSetup``: the library, the recognizer and what can be sensed, made once and
reused over many recognitions); ``error_in_sigmas`` is its answer's error against the
truth.
"""

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

import april_spmodel as sp
from april_bringup import offline
from april_bringup.placements import REGION, draw_object
from april_description.cell import load_cell
from april_recognition import active as ac
from april_recognition import loop as lp
from april_recognition.conversions import prior_from_msg, recognizer_from
from april_recognition.loop import GoalRequest, RecognitionLoop, SensingEnd
from april_recognition.recognizer import PARAMETERS as RECOGNIZER_PARAMETERS
from april_recognition.scene import SceneRecognition
from april_recognition.sensable import Sensable, SensingLimits
from april_recognition.sensed import Support, from_sensing
from april_recognition.synthetic import SceneOracle, SensingOracle
from april_sensing.conversions import goal_from_msg, goal_msg
from april_sensing.observations import SensingError
from april_sensing.planning import Settings
from april_sensing.runner import Sequencer
from april_sensing.sensor_watch import SensorWatch
from april_sim import scene as scenes
from april_sim.settings import SimConfig
from april_sim.simulation import CellSimulation
from april_sim.vision import footprint_of, footprints_of

#: Models the fixed vision cannot tell apart (one footprint: the same height or not, a
#: sloped top, a chamfer) and the frontal pair can sense: the smaller models' faces are
#: too narrow for its beams, 7.2 cm apart (docs/recognition.md, "Active recognition").
CONFUSABLE = ("box", "tall_box", "ramp", "chamfered_box")


@dataclass
class GoalRun:
    """What one sensing goal did on the simulator: the features as sensed
    (april_sensing.goals.Feature), its steps, the simulator's clock when it ended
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

    Its sensors' judge (``watch``, april_sensing.sensor_watch) lives across its goals, as
    the sensing server's does.
    """

    def __init__(self, sim, settings):
        self.sim, self.settings = sim, settings
        self.watch = SensorWatch()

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
        sequencer = Sequencer(goal, self.settings, self.watch)
        run = offline.run_goal(self.sim, sequencer,
                               on_step=lambda step, _s, _t: path.append(
                                   step.tool_true[:3, 3].copy()))
        sensed = () if run.outcome is None else (*run.outcome.by_products,
                                                 run.outcome.feature)
        mine = [from_sensing(f.kind, f.x, f.cov, f.points, name) for f in sensed]
        last, by = (mine[-1], tuple(mine[:-1])) if mine else (None, ())
        motions = tuple(sequencer.run.motions) if sequencer.run else ()
        end = (SensingEnd("", run.outcome.message, last, by, motions) if run.error is None
               else SensingEnd(run.error.cause, str(run.error), last, by, motions))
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
    all from ``seed`` (``draw_object``). The caller writes it and loads it
    (april_sim.scene checks that the object stands wholly on the table)."""
    data = yaml.safe_load(Path(base_file).read_text())
    data["objects"] = [draw_object(seed, models, region)]
    return data


def error_in_sigmas(truth, x, cov, symmetries) -> tuple:
    """An answer's error against the truth: its NEES (chi-square, 6 dof) and the error
    over each standard deviation, ``(nees, (6,))``, for the model frame the answer is
    nearest to among the model's symmetric frames.

    Parameters
    ----------
    truth : numpy.ndarray, shape (6,)
        The true model frame in world (m, rad).
    x : numpy.ndarray, shape (6,)
        The answer's location; ``cov`` (6, 6) its Cov(e).
    symmetries : sequence of numpy.ndarray, shape (4, 4)
        The model's (april_description.models.Model.symmetries), in its own frame.
    """
    t = sp.location_to_matrix(truth)
    best = None
    for s in symmetries:
        e = sp.oplus(sp.ominus(x), sp.matrix_to_location(t @ s))
        nees = float(e @ np.linalg.solve(cov, e))
        if best is None or nees < best[0]:
            best = (nees, e / np.sqrt(np.diag(cov)))
    return best


def match_objects(truths, answers) -> list:
    """For each true object (april_sim.scene.SceneObject), the index of the answer it is
    matched with, or None: greedily, the nearest pair first (between the true model
    frame's x, y and each of ``answers``, (2,) world m: the answer's best hypothesis's,
    or its footprint's without one), each answer once."""
    pairs = sorted((float(np.hypot(*(t.pose[:2, 3] - a))), i, j)
                   for i, t in enumerate(truths) for j, a in enumerate(answers))
    out, taken = [None] * len(truths), set()
    for _, i, j in pairs:
        if out[i] is None and j not in taken:
            out[i] = j
            taken.add(j)
    return out


@dataclass
class OfflineSetup:
    """What every offline recognition with one model library shares, made once: the
    library (the simulator builds its objects from it), the cell, the sensing server's
    settings, the recognizer with the recognition nodes' defaults and what can be sensed
    of its models.

    Parameters
    ----------
    library : april_description.models.ModelLibrary
    cell : april_description.cell.Cell
    settings : april_sensing.planning.Settings
    recognizer : april_recognition.recognizer.Recognizer
    sensable : april_recognition.sensable.Sensable
    """

    library: object
    cell: object
    settings: Settings
    recognizer: object
    sensable: Sensable

    @classmethod
    def load(cls, models_file=None) -> "OfflineSetup":
        """The setup of the library ``models_file`` (april_description's models.yaml if
        None); a bad file raises april_description.config_file.ConfigError naming it."""
        cell = load_cell()
        settings = Settings.from_cell(cell)
        parameters = {name: p.default for name, p in RECOGNIZER_PARAMETERS.items()}
        parameters["models_file"] = "" if models_file is None else str(models_file)
        library, recognizer, _ = recognizer_from(parameters)
        sensable = Sensable(recognizer.models, SensingLimits.from_settings(settings))
        return cls(library, cell, settings, recognizer, sensable)


def recognize_offline(scene_file, seed: int, on_goal=None, choice: str = "information",
                      models_file=None, oracle: bool = False, setup=None,
                      cell=None, settings=None) -> tuple:
    """The demo's recognition of the one object of ``scene_file``, without ROS.

    The vision's footprint is the prior, the table the support; the recognizer, the
    sensing and the runner have the servers' defaults; the next feature is chosen by
    ``choice``.

    Parameters
    ----------
    scene_file : str or pathlib.Path
        An april_sim scene of one object, of a model of the library.
    seed : int
        The simulator's (its sensors' noise, the robot's positioning error, the vision's
        noise), the oracle's and the random choice's.
    on_goal : callable, optional
        ``on_goal(record, goal_run)`` after each goal (``run_recognition``).
    choice : str
        april_recognition.active.CHOICES.
    models_file : str or pathlib.Path, optional
        The model library of the recognizer, the choice and the simulator (april_
        description's models.yaml if None); ignored when ``setup`` is given.
    oracle : bool
        Answer the goals on the true object with april_recognition.synthetic's
        SensingOracle instead of running them on the simulator: the footprint is the one
        the simulator's vision would give first (the same draw), the sensed features
        those the oracle predicts, no time passes on the cell's clock and nothing
        touches; a fast stand-in for comparing choices, not for the cell's figures.
    setup : OfflineSetup, optional
        Made once for many recognitions with one library (``OfflineSetup.load``).
    cell : callable, optional
        ``cell(sim) -> what the recognition runs on`` in place of the CellSimulation
        ``sim`` (its ``step``, ``command``, ``footprints``, ...): a stand-in that puts a
        fault into it (benchmarks/faults.py).
    settings : dict, optional
        Keyword arguments of the ActiveRecognition other than ``choice`` and ``seed``
        (``precision_from``, ``confidence``, ``budget``, ...); the defaults otherwise.

    Returns
    -------
    tuple
        ``(RecognitionRun, ActiveRecognition, april_sim.scene.Scene)``.

    Raises
    ------
    ValueError
        The vision sees other than one footprint; april_description.config_file.
        ConfigError for a bad scene or models file.
    """
    setup = OfflineSetup.load(models_file) if setup is None else setup
    scene = scenes.load_scene(setup.library, scene_file)
    support = Support(float(scene.table.height))
    server = {name: p.default for name, p in lp.PARAMETERS.items()}

    def recognize(footprints, sensing):
        runner = ac.ActiveRecognition(setup.recognizer, setup.sensable,
                                      prior_from_msg(footprints[0]), support,
                                      choice=choice, seed=seed, **(settings or {}))
        loop = RecognitionLoop(runner, server["standoff"], server["sense_timeout"])
        return run_recognition(loop, sensing, on_goal=on_goal), runner, scene

    if len(scene.objects) != 1:
        raise ValueError(f"{scene_file}: the vision sees {len(scene.objects)} footprints, "
                         "not one")
    if oracle:
        # A CellSimulation seeded so draws its vision's noise from the third stream.
        streams = np.random.SeedSequence(seed).spawn(4)
        obj = scene.objects[0]
        seen = [footprint_of(0, obj, setup.library, scene.vision,
                             np.random.default_rng(streams[2]))]
        sensing = OracleSensing(SensingOracle(
            setup.recognizer.models[obj.model], sp.matrix_to_location(obj.pose),
            setup.sensable.limits, np.random.default_rng(streams[3])))
        return recognize(seen, sensing)
    sim = CellSimulation(setup.cell, setup.library, scene, SimConfig(seed=seed))
    try:
        used = sim if cell is None else cell(sim)
        return recognize(used.footprints(), SimulatedSensing(used, setup.settings))
    finally:
        sim.close()


def recognize_scene_offline(scene_file, seed: int, on_goal=None, choice: str = "information",
                            models_file=None, setup=None, budget: int | None = None,
                            oracle: bool = False, settings=None) -> tuple:
    """The recognition of every object of ``scene_file`` (one belief over the scene:
    april_recognition.scene.SceneRecognition), without ROS, on the simulator: what the
    RecognizeScene server does with the servers' defaults.

    Parameters
    ----------
    scene_file : str or pathlib.Path
        An april_sim scene, of models of the library.
    seed : int
        The simulator's and the random choice's.
    on_goal : callable, optional
        ``on_goal(record, goal_run)`` after each goal (``run_recognition``).
    choice : str
        april_recognition.active.CHOICES.
    models_file : str or pathlib.Path, optional
        As ``recognize_offline``'s; ignored when ``setup`` is given.
    setup : OfflineSetup, optional
    budget : int, optional
        The scene's sensing goals (default: the RecognizeScene server's, the feature
        budget's default for each object, a blob's two counted).
    oracle : bool
        Answer the goals on the true objects with april_recognition.synthetic's
        SceneOracle instead of the simulator (the footprints the simulator's vision
        would give first, the same draws; no time passes, nothing touches), as
        ``recognize_offline``'s.
    settings : dict, optional
        Each object's recognition settings other than the defaults, as
        ``recognize_offline``'s.

    Returns
    -------
    tuple
        ``(RecognitionRun, SceneRecognition, april_sim.scene.Scene)``.

    Raises
    ------
    ValueError
        The vision sees no footprint; april_description.config_file.ConfigError for a
        bad scene or models file.
    """
    setup = OfflineSetup.load(models_file) if setup is None else setup
    scene = scenes.load_scene(setup.library, scene_file)
    support = Support(float(scene.table.height))
    server = {name: p.default for name, p in lp.PARAMETERS.items()}

    def recognize(footprints, sensing):
        if not footprints:
            raise ValueError(f"{scene_file}: the vision sees no footprint")
        recognition = SceneRecognition(setup.recognizer, setup.sensable,
                                       [prior_from_msg(f) for f in footprints], support,
                                       server["standoff"], budget, choice=choice, seed=seed,
                                       resolution=scene.vision.resolution,
                                       **(settings or {}))
        loop = RecognitionLoop(recognition, server["standoff"], server["sense_timeout"])
        return run_recognition(loop, sensing, on_goal=on_goal), recognition, scene

    if oracle:
        # As a CellSimulation seeded so draws its vision's noise, from the third stream.
        streams = np.random.SeedSequence(seed).spawn(4)
        seen = footprints_of(scene.objects, setup.library, scene.vision,
                             np.random.default_rng(streams[2]))
        rngs = [np.random.default_rng(s) for s in streams[3].spawn(len(scene.objects))]
        return recognize(seen, OracleSensing(SceneOracle([
            SensingOracle(setup.recognizer.models[o.model], sp.matrix_to_location(o.pose),
                          setup.sensable.limits, rng)
            for o, rng in zip(scene.objects, rngs, strict=True)])))
    sim = CellSimulation(setup.cell, setup.library, scene, SimConfig(seed=seed))
    try:
        return recognize(sim.footprints(), SimulatedSensing(sim, setup.settings))
    finally:
        sim.close()
