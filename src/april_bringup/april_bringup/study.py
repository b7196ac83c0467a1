"""``study``: many recognitions, without ROS, and their figures per choice.

Run: ``ros2 run april_bringup study --models FILE --scene FILE [FILE ...] --seeds A:B
--choice information|fixed|random [--choice ...] [--precision-from features|all]
[--oracle] [--jobs N | --scheduler tcp://HOST:PORT] [--json]`` (here: ``april run
april_bringup study ...``).

For each scene, seed and choice, one active recognition of the scene's one object
(april_bringup.active.recognize_offline: the loop the Recognize server drives, with the
servers' defaults), or of all its objects when it has several (recognize_scene_offline:
one belief over the scene, what the RecognizeScene server does), the recognizer, the
choice and the simulator all on the model library ``--models``; ``--precision-from``
sets what the precision asked is judged from (april_recognition.active's
``precision_from``). A scene is an april_sim
scene (april_sim.scene's format). Its objects are either given (``objects:``: the seed
then draws the simulator's noise and the random choice only) or drawn per seed
(``draw:`` instead of ``objects:``: a model of ``draw.models``, all the library's if
omitted, at an x, y uniform in ``draw.x`` and ``draw.y`` and a yaw uniform in
``draw.yaw``, as april_bringup.active.one_object_scene draws the demo's: these models,
random placements; with ``draw.count`` more than 1, that many, each beside one before it,
april_bringup.placements.draw_scene). Each choice runs on the same
placements, and the same seed gives the same placement and noise to each.

Output: a table, or with ``--json`` one JSON object per line and recognition
(april_bringup.trials.ROW_KEYS; for a scene of several objects one per true object,
SCENE_ROW_KEYS, with the scene's goals in ``scene_goals``) and then one per choice with
``"summary": true``: the means of goals and of simulated time with their 95 % Student-t
intervals, the right rate with its 95 % Wilson score interval, the contacts; for scenes
of several, the scenes, the mean of the scene goals and the right rate of the objects
the vision saw merged. A bad scene or models file is one
line naming the file and the field (exit 1).
"""

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
from scipy import stats

from april_bringup.placements import load_study_scene
from april_description import models as models_module
from april_description.config_file import ConfigError, share_file
from april_description.models import load_models
from april_recognition.active import PARAMETERS as RECOGNITION_PARAMETERS
from april_recognition.active import PRECISION_FROM
from april_recognition.choice import CHOICES
from april_sim import scene as scenes

PROGRAM = "study"
#: What the help says after the options.
EPILOG = """\
A scene gives its objects (objects:) or, instead, draws them per seed:

  draw:
    models: [box_8, step]       # among these models of --models (all if omitted)
    x: [0.56, 0.68]             # world x range of the model frame, m
    y: [-0.10, 0.10]            # world y range, m
    yaw: [deg(-180), deg(180)]  # yaw range
    count: 3                    # objects (1 if omitted), each next one beside one
    gap: [0.03, 0.06]           #   before it, this far (m),
    touching: 0.33              #   the first two touching in this share of scenes

The same seed draws the same placement and noise for every choice. Each row's right:
the true model recognized and located within 3 sigma (NEES, 6 dof, under the 0.997
quantile, against the truth or a symmetric copy). Summaries: means with 95 % Student-t
intervals, rates with 95 % Wilson score intervals."""
#: The confidence of the summaries' intervals.
CONFIDENCE = 0.95


# -- the command line ---------------------------------------------------------------------

def parse_seeds(text: str) -> range:
    """``A:B`` as the seeds A, A + 1, ..., B - 1 (B excluded, as in a Python slice), or
    ``N`` as the one seed N; seeds are integers >= 0.

    Raises
    ------
    argparse.ArgumentTypeError
        Saying what is wrong with ``text``.
    """
    parts = text.split(":")
    try:
        numbers = [int(p) for p in parts]
    except ValueError:
        numbers = None
    if numbers is None or len(numbers) not in (1, 2):
        raise argparse.ArgumentTypeError(
            f"{text!r} is not A:B (seeds A to B - 1) or N (integers)")
    first, end = (numbers[0], numbers[0] + 1) if len(numbers) == 1 else numbers
    if first < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: seeds are >= 0")
    if end <= first:
        raise argparse.ArgumentTypeError(f"{text!r}: B must be greater than A (A:B runs "
                                         "the seeds A to B - 1)")
    return range(first, end)


def _jobs(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of processes >= 1")
    return value


def parse(argv) -> argparse.Namespace:
    """The study's arguments (argparse: a bad one exits 2 with a line saying which)."""
    parser = argparse.ArgumentParser(
        prog=PROGRAM, description=__doc__.splitlines()[0].replace("``", ""),
        formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG)
    parser.add_argument("--models", required=True,
                        help="a model library: a file, or the name of one of "
                             "april_description's (models, lookalikes)")
    parser.add_argument("--scene", nargs="+", required=True, metavar="FILE",
                        help="scenes, their objects given or drawn (draw:); a name is "
                             "one of april_bringup's study scenes (any_object, "
                             "confusable, three_objects) or april_sim's")
    parser.add_argument("--seeds", type=parse_seeds, required=True, metavar="A:B",
                        help="the seeds A to B - 1, or N alone")
    parser.add_argument("--choice", action="append", choices=CHOICES, required=True,
                        help="how the next feature is chosen; several times: each on the "
                             "same placements")
    parser.add_argument("--precision-from", choices=PRECISION_FROM,
                        default=RECOGNITION_PARAMETERS["precision_from"].default,
                        help="what the location's precision asked is judged from: the "
                             "sensed features alone, or all (the vision's footprint too; "
                             "the default)")
    parser.add_argument("--oracle", action="store_true",
                        help="answer each goal on the true object (april_recognition."
                             "synthetic's sensing oracle) instead of running it on the "
                             "simulator: a fast mode for comparing choices (seconds a "
                             "recognition; no cell time passes, nothing touches), not the "
                             "cell's figures")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--jobs", type=_jobs, default=1, metavar="N",
                       help="run the recognitions on N local processes (spawned)")
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="run them on this Dask cluster (its workers import "
                            "april_bringup.trials from their own install)")
    parser.add_argument("--json", action="store_true",
                        help="one JSON object per line and recognition, then one summary "
                             "per choice")
    options = parser.parse_args(argv)
    options.choice = list(dict.fromkeys(options.choice))       # each once, in order
    return options


# -- files by name ---------------------------------------------------------------------------

def _named(text: str) -> bool:
    return "/" not in text and not text.endswith((".yaml", ".yml"))


def resolve_scene(name: str) -> Path:
    """A ``--scene``: a file, or a name: april_bringup's study scene of that name
    (config/scenes), else april_sim's packaged scene."""
    if not _named(name):
        return Path(name)
    mine = share_file("april_bringup", __file__, "config", "scenes", f"{name}.yaml")
    return mine if mine.exists() else Path(scenes.scene_path(name))


def resolve_models(name: str) -> Path:
    """A ``--models``: a file, or the name of one of april_description's libraries
    (config/NAME.yaml)."""
    if not _named(name):
        return Path(name)
    return share_file("april_description", models_module.__file__, "config", f"{name}.yaml")


# -- the figures ------------------------------------------------------------------------------

def mean_interval(values, confidence: float = CONFIDENCE) -> dict:
    """The mean of ``values`` and its Student-t interval at ``confidence``:
    ``{"mean", "low", "high", "n"}`` (the bounds None under two values, everything None
    without any)."""
    v = np.asarray([x for x in values if x is not None], dtype=float)
    n = len(v)
    if not n:
        return {"mean": None, "low": None, "high": None, "n": 0}
    mean = float(v.mean())
    if n < 2:
        return {"mean": mean, "low": None, "high": None, "n": 1}
    half = float(stats.t.ppf(0.5 + confidence / 2, n - 1) * v.std(ddof=1) / math.sqrt(n))
    return {"mean": mean, "low": mean - half, "high": mean + half, "n": n}


def wilson_interval(successes: int, n: int, confidence: float = CONFIDENCE) -> dict:
    """A rate and its Wilson score interval at ``confidence``: ``{"rate", "low", "high",
    "n"}`` (None without trials)."""
    if n == 0:
        return {"rate": None, "low": None, "high": None, "n": 0}
    z = float(stats.norm.ppf(0.5 + confidence / 2))
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return {"rate": p, "low": low, "high": high, "n": n}


def summarize(rows, choice: str) -> dict:
    """The summary of the rows of ``choice``: how many, the means of ``goals``,
    ``sim_time`` and ``wall_time`` with their t intervals, the ``right`` and
    ``recognized`` rates with their Wilson intervals, the contacts summed; with rows of
    scenes of several objects, the scenes, the mean of their goals and the right rate
    of the objects seen merged, a scene's times and contacts counted once."""
    mine = [r for r in rows if r["choice"] == choice]
    n = len(mine)
    # A scene's rows (one per object) share its times and contacts: those count once.
    runs = list({(r["scene"], r["seed"]): r for r in mine if "scene_goals" in r}.values())
    runs += [r for r in mine if "scene_goals" not in r]
    merged = [r for r in mine if r.get("merged")]
    several = {} if len(runs) == n else {
        "scenes": sum("scene_goals" in r for r in runs),
        "scene_goals": mean_interval(r["scene_goals"] for r in runs if "scene_goals" in r),
        "merged_right": wilson_interval(sum(bool(r["right"]) for r in merged),
                                        len(merged))}
    return {"summary": True, "choice": choice, "n": n, **several,
            "goals": mean_interval(r["goals"] for r in mine),
            "sim_time": mean_interval(r["sim_time"] for r in runs),
            "wall_time": mean_interval(r["wall_time"] for r in runs),
            "right": wilson_interval(sum(bool(r["right"]) for r in mine), n),
            "recognized": wilson_interval(sum(bool(r["recognized"]) for r in mine), n),
            "contacts": int(sum(r["contacts"] for r in runs)),
            "intervals": f"{CONFIDENCE:.0%}: Student t for the means, Wilson score for "
                         "the rates"}


def _number(value, digits: int) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def _interval(d: dict, key: str, digits: int) -> str:
    if d[key] is None:
        return "—"
    if d["low"] is None:
        return _number(d[key], digits)
    return (f"{_number(d[key], digits)} [{_number(d['low'], digits)}, "
            f"{_number(d['high'], digits)}]")


ROW_COLUMNS = (("scene", "scene", "<"), ("seed", "seed", ">"), ("choice", "choice", "<"),
               ("true_model", "true model", "<"), ("model", "answer", "<"),
               ("right", "right", "<"), ("goals", "goals", ">"),
               ("features", "features", ">"), ("sim_time", "sim s", ">"),
               ("wall_time", "wall s", ">"), ("nees", "NEES", ">"),
               ("contacts", "contacts", ">"))


def _cell(key: str, value) -> str:
    if key in ("sim_time", "wall_time"):
        return _number(value, 1)
    if key == "nees":
        return _number(value, 2)
    if key == "right":
        return "yes" if value else "no"
    return "—" if value is None else str(value)


def table(rows, summaries) -> str:
    """The rows and the summaries as a person reads them: one line a recognition, then
    one a choice."""
    head = [title for _, title, _ in ROW_COLUMNS]
    body = [[_cell(key, r[key]) for key, _, _ in ROW_COLUMNS] for r in rows]
    widths = [max(len(c) for c in column) for column in zip(head, *body, strict=True)]

    def line(cells, aligns):
        return "  ".join(f"{c:{a}{w}}" for c, w, a in zip(cells, widths, aligns,
                                                          strict=True)).rstrip()

    aligns = [a for _, _, a in ROW_COLUMNS]
    out = [line(head, aligns), *(line(b, aligns) for b in body), ""]
    s_head = ["choice", "n", "goals mean [95 % t]", "sim s mean [95 % t]",
              "right rate [95 % Wilson]", "contacts"]
    s_body = [[s["choice"], str(s["n"]), _interval(s["goals"], "mean", 2),
               _interval(s["sim_time"], "mean", 1), _interval(s["right"], "rate", 3),
               str(s["contacts"])] for s in summaries]
    widths = [max(len(c) for c in column) for column in zip(s_head, *s_body, strict=True)]
    s_aligns = ["<", ">", ">", ">", ">", ">"]
    out += [line(s_head, s_aligns), *(line(b, s_aligns) for b in s_body)]
    for s in summaries:
        if "scenes" in s:
            out.append(f"{s['choice']}: {s['scenes']} scenes, scene goals "
                       f"{_interval(s['scene_goals'], 'mean', 2)}, objects merged in a "
                       f"blob right {_interval(s['merged_right'], 'rate', 3)} "
                       f"(of {s['merged_right']['n']})")
    return "\n".join(out)


# -- running ----------------------------------------------------------------------------------

def executor_of(jobs: int, scheduler: str | None):
    """``(map, close)``: how the trials run (in this process, on ``jobs`` spawned
    processes, or on the Dask cluster at ``scheduler``) and what ends it."""
    from april_bringup import trials

    if scheduler:
        from distributed import Client

        client = Client(scheduler, timeout=30)
        executor = client.get_executor()

        def close():
            executor.shutdown()
            client.close()

        return executor.map, close
    if jobs > 1:
        pool = trials.local_pool(jobs)
        return pool.map, pool.shutdown
    return map, lambda: None


def main(args=None) -> int:
    """``ros2 run april_bringup study``."""
    options = parse(sys.argv[1:] if args is None else list(args))
    models_file = resolve_models(options.models)
    try:
        library = load_models(models_file)
        study_scenes = [load_study_scene(resolve_scene(name), library, options.seeds, name)
                        for name in options.scene]
    except ConfigError as error:
        print(f"{PROGRAM}: error: {error}", file=sys.stderr)
        return 1
    from april_bringup import trials

    text = Path(models_file).read_text()
    work = [trials.RecognitionTrial(s.label, s.placement(seed), seed, choice, text,
                                    options.oracle, options.precision_from)
            for s in study_scenes for seed in options.seeds for choice in options.choice]
    try:
        run, close = executor_of(options.jobs, options.scheduler)
    except OSError as error:
        print(f"{PROGRAM}: error: cannot reach the Dask scheduler {options.scheduler}: "
              f"{error}", file=sys.stderr)
        return 1
    rows, done = [], 0
    try:
        for trial_rows in run(trials.study_trial, work):
            done += 1
            for row in trial_rows:
                rows.append(row)
                if options.json:
                    print(json.dumps(row), flush=True)
    except KeyboardInterrupt:
        print(f"{PROGRAM}: interrupted after {done} of {len(work)} recognitions",
              file=sys.stderr)
        return 130
    finally:
        close()
    summaries = [summarize(rows, choice) for choice in options.choice]
    if options.json:
        for s in summaries:
            print(json.dumps(s))
    else:
        print(table(rows, summaries))
    return 0


if __name__ == "__main__":
    sys.exit(main())
