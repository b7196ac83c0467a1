"""Trials: the independent runs a study or ``make bench`` sends to workers, installed.

Every function here takes one picklable argument and returns a dict of plain values, so
that a ``concurrent.futures`` executor runs it anywhere: in this process, in a local pool
of spawned processes (``local_pool``), or on a Dask cluster, whose workers, started on
their own (``dask worker tcp://HOST:PORT``), import this module from the installed
workspace and nothing from benchmarks/. The same argument gives the same figures
wherever it runs (the wall times aside).

- ``recognition_trial``: one active recognition of one object (``RecognitionTrial``: a
  scene of one object, a seed, a choice, a model library; on the simulator or on the
  sensing oracle), the row of a study and of the bench's active-recognition table;
  ``scene_trial``: one recognition of a scene of several objects (one belief over them,
  april_recognition.scene), a row per object; ``study_trial`` either, as the scene has
  one object or more;
- ``sensing_trial``: one round of the sensing Monte Carlo (the box's top and one of its
  edges sensed from perturbed hypotheses on the simulator);
- ``cost_case`` and ``rates_case``: one synthetic recognition of the recognition
  benchmark, its time and nodes, or its rates.

A trial's files travel in its argument (a scene as data, a model library as its text):
a worker needs no access to the files of the machine that sent it.
"""

import concurrent.futures
import functools
import hashlib
import multiprocessing
import tempfile
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

import april_spmodel as sp
from april_bringup import offline
from april_bringup.active import (
    OfflineSetup,
    error_in_sigmas,
    match_objects,
    recognize_offline,
    recognize_scene_offline,
)
from april_description import models as models_module
from april_description.cell import load_cell
from april_description.config_file import share_file
from april_description.models import load_models
from april_recognition import active as ac
from april_recognition import evidence as ev
from april_recognition import synthetic as syn
from april_recognition.files import load_query, query_text
from april_recognition.models import compile_library
from april_recognition.recognizer import Recognizer
from april_recognition.sensed import Footprint, Support
from april_sensing.goals import check_goal
from april_sensing.planning import Settings
from april_sensing.runner import Sequencer
from april_sim import scene as scenes
from april_sim import vision
from april_sim.settings import SimConfig
from april_sim.simulation import CellSimulation
from april_spmodel import chi2

#: A recognition is right when the true model is recognized and located within this
#: quantile of chi-square with 6 dof (NEES against the truth or a symmetric copy): 3 sigma.
RIGHT_QUANTILE = 0.997
#: The keys of a recognition trial's row, in order.
ROW_KEYS = ("scene", "seed", "choice", "true_model", "model", "recognized", "right",
            "goals", "features", "sim_time", "wall_time", "nees", "contacts", "halts",
            "halt_causes", "message")
#: A scene's rows have these too: the true object's name, the scene's objects, whether
#: the vision saw it merged with another (one blob), and the scene's goals.
SCENE_ROW_KEYS = ROW_KEYS + ("object", "objects", "merged", "scene_goals")


def local_pool(jobs: int) -> concurrent.futures.ProcessPoolExecutor:
    """A process pool whose workers are spawned, not forked: a fork of a process after
    rclpy's and DDS's threads started (the bench's control table) can inherit a lock one
    of them held and hang (seen: a worker stuck in numpy's eigvalsh)."""
    return concurrent.futures.ProcessPoolExecutor(
        jobs, mp_context=multiprocessing.get_context("spawn"))


# -- one active recognition -------------------------------------------------------------------

@dataclass(frozen=True)
class RecognitionTrial:
    """One recognition to run.

    Attributes
    ----------
    label : str
        The scene's name in the row (the file as the study was given it).
    scene : dict
        An april_sim scene (april_sim.scene's format) with one object, as data.
    seed : int
        The simulator's, the oracle's and the random choice's.
    choice : str
        april_recognition.choice.CHOICES.
    models : str or None
        The model library's text (april_description.models' format); None: the packaged
        models.yaml.
    oracle : bool
        The goals answered by the sensing oracle instead of the simulator
        (april_bringup.active.recognize_offline).
    precision_from : str
        What the location's precision is judged from (april_recognition.active.
        PRECISION_FROM).
    """

    label: str
    scene: dict
    seed: int
    choice: str
    models: str | None = None
    oracle: bool = False
    precision_from: str = ac.PARAMETERS["precision_from"].default


_SETUPS: dict = {}


def setup_of(models: str | None) -> OfflineSetup:
    """The OfflineSetup of a library's text (None: the packaged one), made once per
    process and kept."""
    key = None if models is None else hashlib.sha256(models.encode()).hexdigest()
    if key not in _SETUPS:
        if models is None:
            _SETUPS[key] = OfflineSetup.load()
        else:
            with tempfile.TemporaryDirectory() as folder:
                path = Path(folder) / "models.yaml"
                path.write_text(models)
                _SETUPS[key] = OfflineSetup.load(path)
    return _SETUPS[key]


def recognition_trial(trial: RecognitionTrial) -> dict:
    """Run one recognition; its row (ROW_KEYS).

    ``true_model`` is the scene's object's model, ``model`` the top hypothesis's at the
    end (None when none is left); ``right`` when it is recognized, is the true model and
    is located within 3 sigma (``nees``, 6 dof, against the truth or a symmetric copy,
    under RIGHT_QUANTILE of chi-square; ``nees`` None when the top is another model);
    ``goals`` the sensing goals sent, ``features`` the features sensed; ``sim_time`` the
    cell's clock (0 on the oracle) and ``wall_time`` (s); ``contacts`` the robot's,
    ``halts`` the goals that ended the recognition (a contact, a silent driver, a robot
    that could not get out of a stop), ``halt_causes`` their messages; ``message`` the
    recognition's last word.
    """
    setup = setup_of(trial.models)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "scene.yaml"
        path.write_text(yaml.safe_dump(trial.scene))
        run, runner, scene = recognize_offline(
            path, trial.seed, choice=trial.choice, oracle=trial.oracle, setup=setup,
            settings={"precision_from": trial.precision_from})
    truth = scene.objects[0]
    best = runner.best
    recognized = bool(run.finish.recognized)
    nees, right = _right(setup, truth, runner, recognized)
    return {"scene": trial.label, "seed": trial.seed, "choice": trial.choice,
            "true_model": truth.model, "model": None if best is None else best.model,
            "recognized": recognized, "right": right,
            "goals": len(run.goals), "features": len(runner.features),
            "sim_time": float(run.sim_time), "wall_time": float(run.wall_time),
            "nees": None if nees is None else float(nees),
            "contacts": int(sum(g.contacts for g in run.runs)),
            "halts": int(sum(g.status == ev.FATAL for g in run.goals)),
            "halt_causes": _halt_causes(run), "message": run.finish.message}


def _halt_causes(run) -> list:
    """The messages of the goals of ``run`` that ended the recognition (FATAL)."""
    return [g.message for g in run.goals if g.status == ev.FATAL]


def _right(setup, truth, recognition, recognized: bool) -> tuple:
    """``(nees, right)`` of the answer of ``recognition`` (an ActiveRecognition or None:
    its best hypothesis as it reports it, ``answer``) for the true scene object
    ``truth``."""
    nees = None
    best = None if recognition is None else recognition.answer
    if best is not None and best.model == truth.model:
        symmetries = setup.recognizer.models[best.model].model.symmetries
        nees, _ = error_in_sigmas(sp.matrix_to_location(truth.pose), best.x, best.cov,
                                  symmetries)
    return nees, bool(recognized and nees is not None
                      and nees < chi2.ppf(RIGHT_QUANTILE, 6))


def scene_trial(trial: RecognitionTrial) -> list:
    """Run one recognition of a scene of several objects (april_bringup.active.
    recognize_scene_offline); a row per true object (SCENE_ROW_KEYS), matched with the
    scene's answers by ``match_objects``.

    ``model``, ``recognized``, ``right``, ``nees`` and ``message`` are its answer's (as
    ``recognition_trial``'s; None and False without one); ``goals`` the goals sent for
    its answer, ``features`` those its answer's recognition holds; ``merged`` whether
    the vision saw it in one blob with another; ``scene_goals``, ``sim_time``,
    ``wall_time``, ``contacts`` and ``halts`` the scene's.
    """
    setup = setup_of(trial.models)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "scene.yaml"
        path.write_text(yaml.safe_dump(trial.scene))
        run, recognition, scene = recognize_scene_offline(
            path, trial.seed, choice=trial.choice, setup=setup, oracle=trial.oracle,
            settings={"precision_from": trial.precision_from})
    answers = [o.best.x[:2] if o.best is not None else np.array([o.footprint.x,
                                                                 o.footprint.y])
               for o in recognition.objects]
    matched = match_objects(scene.objects, answers)
    outlines = [o.footprint(setup.library) for o in scene.objects]
    merged = {i for group in vision.blobs(outlines, scene.vision.resolution)
              if len(group) > 1 for i in group}
    sent = [i for i, _ in recognition.history]
    rows = []
    for i, (truth, j) in enumerate(zip(scene.objects, matched, strict=True)):
        obj = None if j is None else recognition.objects[j]
        best = None if obj is None else obj.best
        recognized = obj is not None and obj.recognized
        nees, right = _right(setup, truth, None if obj is None else obj.recognition,
                             recognized)
        rows.append({
            "scene": trial.label, "seed": trial.seed, "choice": trial.choice,
            "true_model": truth.model, "model": None if best is None else best.model,
            "recognized": recognized, "right": right,
            "goals": 0 if obj is None else sent.count(obj.index),
            "features": 0 if obj is None else len(obj.recognition.features),
            "sim_time": float(run.sim_time), "wall_time": float(run.wall_time),
            "nees": None if nees is None else float(nees),
            "contacts": int(sum(g.contacts for g in run.runs)),
            "halts": int(sum(g.status == ev.FATAL for g in run.goals)),
            "halt_causes": _halt_causes(run),
            "message": ("no answer matched it" if obj is None
                        else f"{obj.label}: not finished ({run.finish.message})"
                        if obj.finish is None else f"{obj.label}: {obj.finish.message}"),
            "object": truth.name, "objects": len(scene.objects), "merged": i in merged,
            "scene_goals": len(run.goals)})
    return rows


def study_trial(trial: RecognitionTrial) -> list:
    """A study's rows for one trial: ``[recognition_trial]`` for a scene of one object,
    ``scene_trial`` for more."""
    if len(trial.scene.get("objects", ())) > 1:
        return scene_trial(trial)
    return [recognition_trial(trial)]


# -- one round of the sensing Monte Carlo -----------------------------------------------------

#: The features each round senses: kind and length (m).
SENSED = {"plane": (sp.PLANE, 0.0), "edge": (sp.EDGE, 0.16)}


def box_scene(folder: Path, x: float, y: float, yaw: float) -> Path:
    """A scene file in ``folder``: the default table and start, the box at ``x, y``
    (m) and ``yaw`` (rad)."""
    default = scenes.load_scene(load_models())
    data = {"table": {"centre": [0.65, 0.0], "size": [0.5, 0.7], "height": 0.20,
                      "reflectance": 0.35},
            "robot": {"initial_joints": default.initial_joints.tolist()},
            "objects": [{"name": "box_1", "model": "box", "x": x, "y": y, "yaw": yaw}]}
    path = folder / f"box_{x:.4f}_{y:.4f}_{yaw:.4f}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _truth_of(name: str, scene, library) -> np.ndarray:
    if name == "plane":
        return scenes.true_face(scene, library, "box_1", "face_1")
    return scenes.true_edge(scene, library, "box_1", 4, 5, "face_1")


def sensing_trial(index: int) -> dict:
    """Round ``index`` of the sensing Monte Carlo: the box at a random pose on the
    default table; its top (a plane) and its -y top edge, each sensed by a goal from a
    hypothesis 1 cm and 3 deg off the truth on a simulator of a new seed, in the
    synchronous mode's timing without ROS (april_bringup.offline). Per feature: wall and
    simulated time, contacts, and the estimate's bound error, its predicted standard
    deviations and its NEES against the truth (or the error that ended the goal)."""
    rng = np.random.default_rng(1000 + index)
    cell, library = load_cell(), load_models()
    settings = Settings.from_cell(cell)
    x, y = rng.uniform(0.58, 0.68), rng.uniform(-0.10, 0.0)
    yaw = rng.uniform(np.radians(-20), np.radians(60))
    out = {"index": index, "box": [x, y, yaw]}
    with tempfile.TemporaryDirectory() as folder:
        scene = scenes.load_scene(library, box_scene(Path(folder), x, y, yaw))
        for name, (kind, length) in SENSED.items():
            sim = CellSimulation(cell, library, scene,
                                 SimConfig(seed=int(rng.integers(2**31))))
            truth = _truth_of(name, scene, library)
            hypothesis = scenes.perturbed(truth, 0.01, np.radians(3.0), rng)
            position, quaternion, ros_cov = sp.to_pose_with_covariance(
                hypothesis, np.diag([0.01**2] * 3 + [np.radians(3.0)**2] * 3))
            goal = check_goal(kind, position, quaternion, ros_cov.ravel(), length, 0.05,
                              0.0, 0.0, settings)
            start = time.perf_counter()
            run = offline.run_goal(sim, Sequencer(goal, settings))
            wall = time.perf_counter() - start
            sim.close()
            row = {"wall": wall, "sim_time": run.sim_time, "contacts": run.contacts}
            if run.error is not None:
                row["error"] = str(run.error)
            else:
                f = run.outcome.feature
                b = sp.binding_matrix(kind)
                row["bound_error"] = sp.bound_error(kind, f.x, truth).tolist()
                row["bound_std"] = np.sqrt(np.diag(b @ f.cov @ b.T)).tolist()
                row["nees"] = sp.nees(kind, f.x, f.cov, truth)
            out[name] = row
    return out


# -- the recognition benchmark's synthetic cases ----------------------------------------------

#: The table of the synthetic cases.
TABLE = Support(0.20)
_RECOGNIZERS: dict = {}


def library_file(size: int, folder: Path) -> Path:
    """A model library of ``size`` models written in ``folder``: models.yaml and
    generated variants of its shapes (each scaled by a random factor of 0.7 to 1.4 along
    each axis, drawn from ``size``)."""
    source = share_file("april_description", models_module.__file__, "config",
                        "models.yaml")
    data = yaml.safe_load(Path(source).read_text())
    base = dict(data["models"])
    rng = np.random.default_rng(size)
    names = list(base)
    k = 0
    while len(data["models"]) < size:
        name = names[k % len(names)]
        scale = rng.uniform(0.7, 1.4, 3)
        model = dict(base[name])
        model["vertices"] = [[float(v[0] * scale[0]), float(v[1] * scale[1]),
                              float(v[2] * scale[2])] for v in base[name]["vertices"]]
        model["description"] = f"{name} scaled by {np.round(scale, 3).tolist()}"
        data["models"][f"{name}_v{k}"] = model
        k += 1
    path = folder / f"models_{size}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def recognizer(size: int) -> Recognizer:
    """The recognizer of a ``size``-model library (``library_file``), made once per
    process."""
    if size not in _RECOGNIZERS:
        with tempfile.TemporaryDirectory() as folder:
            library = load_models(library_file(size, Path(folder)))
        _RECOGNIZERS[size] = Recognizer(compile_library(library))
    return _RECOGNIZERS[size]


@functools.cache
def library_recognizer() -> Recognizer:
    """The recognizer of models.yaml itself (``recognizer`` at its size), made once per
    process."""
    return recognizer(len(load_models().models))


def footprint_of(model, pose, rng) -> Footprint:
    """The fixed vision's footprint of a RecognitionModel at ``pose`` (6,): its place
    and its yaw modulo a half turn, with synthetic.FOOTPRINT_COV's noise."""
    return syn.measured_footprint(model, pose, rng)


def sensable_features(model, rng) -> list:
    """The model's features but those on its base, faces first, each kind shuffled."""
    base = model.model.base_face
    on_base = set(base.vertices)
    faces = [f.name for f in model.model.faces if f is not base]
    edges = [e.name for e in model.model.edges if not {e.a, e.b} <= on_base]
    corners = [v.name for v in model.model.corners if v.index not in on_base]
    return [n for group in (faces, edges, corners) for n in rng.permutation(group)]


def cost_case(args) -> dict:
    """One case of the recognition's cost: ``(size, features, spurious, seed)`` and
    optionally a fifth, whether the fixed vision's footprint is given (True unless said):
    a random model of the ``size``-model library at a random pose, ``features -
    spurious`` of its features sensed and ``spurious`` planes of no model; the time the
    recognition took (s, this process), the nodes it expanded, whether the true model is
    the top."""
    size, features, spurious, seed, *more = args
    with_footprint = more[0] if more else True
    rec = recognizer(size)
    rng = np.random.default_rng(seed)
    name = rng.choice(sorted(rec.models))
    model = rec.models[name]
    pose = syn.random_resting_pose(rng)
    chosen = sensable_features(model, rng)[:features - spurious]
    sensed = [syn.observe(model, n, pose, rng) for n in chosen]
    for _ in range(spurious):
        sensed.insert(int(rng.integers(len(sensed) + 1)), syn.spurious_plane(rng, pose[:3]))
    footprint = footprint_of(model, pose, rng) if with_footprint else None
    start = time.perf_counter()
    result = rec.recognize(sensed, footprint, TABLE)
    return {"size": size, "features": features, "spurious": spurious,
            "footprint": bool(with_footprint),
            "seconds": time.perf_counter() - start, "nodes": result.nodes_expanded,
            "top": bool(result.best is not None and result.best.model == name)}


def held_out_trial(args) -> dict:
    """One held-out case ``(model name, seed)`` of models.yaml
    (april_recognition.synthetic.held_out_case; a spurious plane in it for an odd seed)
    through the ``recognize`` command's code path: the query written to a file, read
    with april_recognition.files.load_query and recognized on the table. The time
    reading and recognizing took (s, this process), the nodes expanded, whether the
    true model is the top and located within 3 sigma."""
    name, seed = args
    rec = library_recognizer()
    model = rec.models[name]
    rng = np.random.default_rng([seed, zlib.crc32(name.encode())])
    spurious = seed % 2 == 1
    sensed, pose = syn.held_out_case(model, rng, TABLE, spurious=spurious)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "query.yaml"
        path.write_text(query_text(sensed))
        start = time.perf_counter()
        features, prior = load_query(path)
        result = rec.recognize(features, prior, TABLE)
        seconds = time.perf_counter() - start
    top = result.best is not None and result.best.model == name
    return {"model": name, "seed": seed, "spurious": spurious, "features": len(sensed),
            "seconds": seconds, "nodes": result.nodes_expanded, "top": bool(top),
            "within_3_sigma": bool(top and location_nees(model, result.best, pose)
                                   < chi2.ppf(RIGHT_QUANTILE, 6))}


def location_nees(model, hyp, pose) -> float:
    """The NEES (6 dof) of ``hyp``'s location against ``pose``, the smallest over the
    model's upright symmetries."""
    best = np.inf
    for s, up in zip(model.model.symmetries, model.upright, strict=True):
        if not up:
            continue
        truth = sp.matrix_to_location(sp.location_to_matrix(pose) @ s)
        e = sp.oplus(sp.ominus(hyp.x), truth)
        best = min(best, float(e @ np.linalg.solve(hyp.cov, e)))
    return best


def rates_case(seed: int) -> dict:
    """One case of the recognition's rates: a random model of models.yaml at a random
    pose on the table (its height and tilt drawn from the table's errors), 1 to all of
    its faces but the base sensed, a spurious plane in 30 % of the cases; whether the
    true model is the top, survives, and the NEES of its hypotheses."""
    rec = recognizer(9)
    rng = np.random.default_rng(10_000 + seed)
    name = rng.choice(sorted(rec.models))
    model = rec.models[name]
    pose = syn.random_resting_pose(rng, support=TABLE)      # the table's error drawn too
    faces = [f.name for f in model.model.faces if f is not model.model.base_face]
    count = int(rng.integers(1, len(faces) + 1))
    sensed = [syn.observe(model, n, pose, rng) for n in rng.permutation(faces)[:count]]
    spurious = int(rng.random() < 0.3)
    if spurious:
        sensed.insert(int(rng.integers(len(sensed) + 1)), syn.spurious_plane(rng, pose[:3]))
    result = rec.recognize(sensed, footprint_of(model, pose, rng), TABLE)
    mine = [h for h in result.hypotheses if h.model == name]
    nees = location_nees(model, mine[0], pose) if mine else None
    return {"model": name, "faces": count, "all_faces": count == len(faces),
            "spurious": spurious,
            "top": bool(result.best is not None and result.best.model == name),
            "survives": bool(mine), "nees": nees,
            "top_nees": location_nees(model, result.best, pose)
            if result.best is not None and result.best.model == name else None,
            "nearest_nees": min(location_nees(model, h, pose) for h in mine)
            if mine else None}
