"""How long active recognition takes to decide, against the library's size and the
hypotheses left (wall time, one core; april_recognition.active).

    python benchmarks/decision_benchmark.py [--sizes 9 25 50 100] [--heights 4 10 20]
        [--placements 10] [--json FILE]

For each library, over ``placements`` recognitions of a random model of it at a random
place and yaw on the table, each answered by the sensing oracle (the true object, no
simulator: april_recognition.synthetic.SensingOracle): the time to form the hypotheses
from the footprint (``ActiveRecognition(...)``), of the first decision, and of each later
one (the goal's end taken as evidence, then the decision), with the hypotheses left when
it was taken. ``--sizes``: models.yaml and generated
variants of its shapes, each scaled along each axis (recognition_benchmark.library_file:
their footprints differ, so the footprint leaves few); ``--heights``: libraries of
look-alikes on one footprint, the box's base at that many heights (all share the
footprint: every one is a hypothesis, two places each). A library's sensable targets are
made once with it (april_recognition.sensable.Sensable), as the Recognize server does at
start; that time is reported too.
"""

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from april_description import models as models_module
from april_description.config_file import share_file
from april_description.models import load_models
from april_recognition import active as ac
from april_recognition import loop as lp
from april_recognition import synthetic as syn
from april_recognition.models import compile_library
from april_recognition.recognizer import Recognizer
from april_recognition.sensable import Sensable, SensingLimits
from april_recognition.sensed import Support

sys.path.insert(0, str(Path(__file__).resolve().parent))
from recognition_benchmark import library_file  # noqa: E402

TABLE = Support(0.20)
#: Where the objects stand (world x, y, m): the demo's region.
REGION = ((0.56, 0.68), (-0.10, 0.10))


def heights_file(count: int, folder: Path) -> Path:
    """A library of ``count`` boxes on the box's base (16 x 12 cm), 3 to 12 cm high."""
    source = share_file("april_description", models_module.__file__, "config", "models.yaml")
    data = yaml.safe_load(Path(source).read_text())
    box = data["models"]["box"]
    top = max(v[2] for v in box["vertices"])
    out = {}
    for k, h in enumerate(np.linspace(0.03, 0.12, count)):
        model = dict(box)
        model["vertices"] = [[v[0], v[1], float(h) if v[2] == top else v[2]]
                             for v in box["vertices"]]
        model["description"] = f"the box's base, {100 * h:.1f} cm high"
        out[f"box_{k}"] = model
    data["models"] = out
    path = folder / f"heights_{count}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def library_case(name: str, path: Path, placements: int, seed: int) -> dict:
    """The decision times of ``placements`` oracle-answered recognitions on one library."""
    library = load_models(path)
    models = compile_library(library)
    recognizer = Recognizer(models)
    started = time.perf_counter()
    sensable = Sensable(models, SensingLimits())
    made = time.perf_counter() - started
    rng = np.random.default_rng(seed)
    first, later, forming = [], [], []
    for _ in range(placements):
        true = models[str(rng.choice(sorted(models)))]
        pose = syn.random_resting_pose(rng, *REGION, support=TABLE)
        t0 = time.perf_counter()
        fp = syn.measured_footprint(true, pose, rng, size_std=syn.SIZE_STD)
        runner = ac.ActiveRecognition(recognizer, sensable, fp, TABLE)
        forming.append(time.perf_counter() - t0)
        loop = lp.RecognitionLoop(runner, 0.05, 120.0)
        oracle = syn.SensingOracle(true, pose, sensable.limits, rng)
        left = len(runner.hypotheses)
        t0 = time.perf_counter()
        step = loop.next()
        first.append((left, time.perf_counter() - t0))
        while not isinstance(step, ac.Finish):
            end = oracle(step)
            t0 = time.perf_counter()
            loop.ended(end)                    # the evidence taken, then the next decision
            left = len(runner.hypotheses)
            step = loop.next()
            later.append((left, time.perf_counter() - t0))
    return {"library": name, "models": len(models), "sensable_s": made,
            "forming_s": _stats(forming),
            "first_decision_s": _stats([t for _, t in first]),
            "first_with_forming_s": _stats([f + t for f, (_, t) in zip(forming, first,
                                                                       strict=True)]),
            "later_decision_s": _stats([t for _, t in later]),
            "hypotheses_left": _stats([n for n, _ in first + later]),
            "by_hypotheses": _by_hypotheses(first + later)}


def _stats(values) -> dict:
    v = np.asarray(values, dtype=float)
    if not len(v):
        return {"n": 0, "median": None, "max": None}
    return {"n": int(len(v)), "median": float(np.median(v)), "max": float(v.max())}


def _by_hypotheses(rows) -> list:
    """Median decision time per band of hypotheses left."""
    out = []
    for low, high in ((1, 2), (3, 5), (6, 10), (11, 20), (21, 10**6)):
        mine = [t for n, t in rows if low <= n <= high]
        if mine:
            out.append({"hypotheses": f"{low}-{high}" if high < 10**6 else f"{low}+",
                        "n": len(mine), "median_s": float(np.median(mine))})
    return out


def run(sizes, heights, placements: int) -> list:
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for size in sizes:
            rows.append(library_case(f"{size} models", library_file(size, Path(folder)),
                                     placements, size))
        for count in heights:
            rows.append(library_case(f"{count} look-alikes", heights_file(count,
                                                                          Path(folder)),
                                     placements, 1000 + count))
    return rows


def table(rows) -> str:
    out = ["| library | models | first decision, forming included (median, max) | later "
           "decisions (median, max) | hypotheses left (median) | targets made once |",
           "|---|---|---|---|---|---|"]
    for r in rows:
        f, later = r["first_with_forming_s"], r["later_decision_s"]
        late = ("-" if later["n"] == 0 else
                f"{1e3 * later['median']:.0f}, {1e3 * later['max']:.0f} ms")
        out.append(f"| {r['library']} | {r['models']} | {1e3 * f['median']:.0f}, "
                   f"{1e3 * f['max']:.0f} ms | {late} | {r['hypotheses_left']['median']:.0f} "
                   f"| {r['sensable_s']:.2f} s |")
    return "\n".join(out)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="decision_benchmark",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="*", default=[9, 25, 50, 100])
    parser.add_argument("--heights", type=int, nargs="*", default=[4, 10, 20])
    parser.add_argument("--placements", type=int, default=10)
    parser.add_argument("--json", help="write the rows to this file")
    args = parser.parse_args(argv)
    rows = run(args.sizes, args.heights, args.placements)
    print(table(rows))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
