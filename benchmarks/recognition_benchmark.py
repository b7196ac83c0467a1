"""Recognition's cost and its rates, on synthetic features (april_recognition.synthetic).

    python benchmarks/recognition_benchmark.py cost [--sizes 8 25 50 100]
        [--features 2 4 8 12] [--spurious 0 1 2] [--trials 10] [--jobs 2] [--json FILE]
    python benchmarks/recognition_benchmark.py rates [--cases 1000] [--jobs 2] [--json FILE]
    python benchmarks/recognition_benchmark.py held-out [--seeds 5] [--trials 10] [--jobs 2]
        [--json FILE]

``cost``: recognition time (wall, one core) and interpretation-tree nodes expanded
against the library's size and the number of sensed features, some of them spurious.
Libraries past the 9 models of models.yaml add generated variants of its shapes (each
scaled by a random factor of 0.7 to 1.4 along each axis). A case draws a model of the
library at a random pose on the table, senses ``features - spurious`` of its features
(faces but the base first, then edges, then vertices, in a random order) and adds
``spurious`` planes that belong to no model; the fixed vision's footprint and the table
are given, as in the cell. Median, p95 and largest over the trials.

``rates``: over ``cases`` cases on models.yaml, each a random model at a random pose with a
random number (1 to all) of its faces but the base and up to one spurious plane, the rate
at which the true model is the top hypothesis, is among the hypotheses, and is located
within 3 sigma (its location's NEES, the smallest over the model's symmetries, under the
99.7 % chi-square quantile of 6 dof), with the mean NEES against its 95 % bounds.

``held-out``: for each model of models.yaml, ``seeds`` held-out cases
(april_recognition.synthetic.held_out_case: every face but the base and three edges,
a spurious plane in every other case, the table's height, no footprint) through the
``recognize`` command's code path (the query written to a file, read with
april_recognition.files.load_query, recognized on the table): wall time (reading and
recognizing, one core) and nodes expanded, median and largest over the seeds, the true
model on top and within 3 sigma; and ``trials`` cases of the 100-model library with 12
features, 2 of them spurious, without the footprint (``cost``'s cases otherwise). Goals
(GOALS): each model's median under 1 s, and the 100 models' median under 1 s.

The cases are april_bringup.trials.cost_case, rates_case and held_out_trial, installed,
so that any worker runs them.
"""

import argparse
import concurrent.futures
import json
from pathlib import Path

import numpy as np
from scipy.stats import chi2

from april_bringup.trials import (
    cost_case,
    footprint_of,
    held_out_trial,
    library_file,
    library_recognizer,
    location_nees,
    rates_case,
    recognizer,
)

__all__ = ["GOALS", "cost_case", "footprint_of", "held_out_cases", "held_out_trial",
           "library_file", "location_nees", "rates_case", "recognizer", "summarise_cost",
           "summarise_held_out", "summarise_rates"]

#: The held-out cases' goals: each model's median and the 100 models' median (s).
GOALS = {"held_out_seconds": 1.0, "hundred_models_seconds": 1.0}


def summarise_cost(rows) -> list:
    out = []
    keys = sorted({(r["size"], r["features"], r["spurious"]) for r in rows})
    for size, features, spurious in keys:
        sel = [r for r in rows if (r["size"], r["features"], r["spurious"]) ==
               (size, features, spurious)]
        seconds = np.array([r["seconds"] for r in sel])
        nodes = np.array([r["nodes"] for r in sel])
        out.append({"models": size, "features": features, "spurious": spurious,
                    "trials": len(sel), "seconds_median": float(np.median(seconds)),
                    "seconds_p95": float(np.percentile(seconds, 95)),
                    "seconds_max": float(seconds.max()),
                    "nodes_median": float(np.median(nodes)),
                    "nodes_p95": float(np.percentile(nodes, 95)), "nodes_max": int(nodes.max()),
                    "top_rate": float(np.mean([r["top"] for r in sel]))})
    return out


def summarise_rates(rows) -> dict:
    n = len(rows)
    located = [r["top_nees"] for r in rows if r["top_nees"] is not None]
    quantile = chi2.ppf(0.997, 6)
    within = [v < quantile for v in located]
    # The mean NEES over the tops located in the right mode (within the 99.7 % quantile):
    # a top in the other mode of a half-turn the features leave open is counted above.
    right = [v for v in located if v < quantile]
    low, high = chi2.ppf([0.025, 0.975], 6 * len(right)) / max(len(right), 1)
    nearest = [r["nearest_nees"] for r in rows if r["nearest_nees"] is not None]
    every = [r["top"] for r in rows if r["all_faces"]]
    return {"cases": n, "top_rate": float(np.mean([r["top"] for r in rows])),
            "top_rate_with_every_face_but_the_base": float(np.mean(every)) if every else None,
            "cases_with_every_face_but_the_base": len(every),
            "survival_rate": float(np.mean([r["survives"] for r in rows])),
            "located_within_3_sigma": float(np.mean(within)) if within else None,
            "true_pose_among_the_true_models_hypotheses": float(np.mean(
                [v < quantile for v in nearest])) if nearest else None,
            "median_nees_of_the_top": float(np.median(located)) if located else None,
            "mean_nees_of_the_tops_within": float(np.mean(right)) if right else None,
            "nees_bounds_95": [float(low), float(high)],
            "by_model": {m: float(np.mean([r["top"] for r in rows if r["model"] == m]))
                         for m in sorted({r["model"] for r in rows})}}


def summarise_held_out(rows, hundred) -> dict:
    """Per model, the held-out cases' wall time and nodes (median, largest) and how often
    the model was on top and within 3 sigma; the 100-model cases' time and nodes
    (``hundred``: cost_case's rows without the footprint); the goals, and whether each is
    met."""
    per_model = []
    for name in sorted({r["model"] for r in rows}):
        sel = [r for r in rows if r["model"] == name]
        seconds = np.array([r["seconds"] for r in sel])
        nodes = np.array([r["nodes"] for r in sel])
        per_model.append({"model": name, "cases": len(sel),
                          "features": int(max(r["features"] for r in sel)),
                          "seconds_median": float(np.median(seconds)),
                          "seconds_max": float(seconds.max()),
                          "nodes_median": float(np.median(nodes)),
                          "nodes_max": int(nodes.max()),
                          "top_rate": float(np.mean([r["top"] for r in sel])),
                          "within_rate": float(np.mean([r["within_3_sigma"] for r in sel]))})
    seconds = np.array([r["seconds"] for r in hundred])
    nodes = np.array([r["nodes"] for r in hundred])
    many = {"models": int(hundred[0]["size"]), "features": int(hundred[0]["features"]),
            "spurious": int(hundred[0]["spurious"]), "trials": len(hundred),
            "seconds_median": float(np.median(seconds)),
            "seconds_p95": float(np.percentile(seconds, 95)),
            "seconds_max": float(seconds.max()), "nodes_median": float(np.median(nodes)),
            "nodes_max": int(nodes.max()),
            "top_rate": float(np.mean([r["top"] for r in hundred]))}
    return {"rows": per_model, "hundred": many, "goals": dict(GOALS), "met": {
        "held_out_under_1_s": all(r["seconds_median"] < GOALS["held_out_seconds"]
                                  for r in per_model),
        "hundred_models_under_1_s": many["seconds_median"] < GOALS["hundred_models_seconds"]}}


def held_out_cases(seeds: int, trials: int) -> tuple:
    """The arguments of ``held_out_trial`` (every model of models.yaml, ``seeds`` each)
    and of ``cost_case`` for the 100 models without the footprint (``trials``)."""
    names = sorted(library_recognizer().models)
    return ([(name, seed) for name in names for seed in range(seeds)],
            [(100, 12, 2, 1_000_000 + t, False) for t in range(trials)])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="recognition_benchmark",
                                     description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    c = sub.add_parser("cost")
    c.add_argument("--sizes", type=int, nargs="+", default=[8, 25, 50, 100])
    c.add_argument("--features", type=int, nargs="+", default=[2, 4, 8, 12])
    c.add_argument("--spurious", type=int, nargs="+", default=[0, 1, 2])
    c.add_argument("--trials", type=int, default=10)
    r = sub.add_parser("rates")
    r.add_argument("--cases", type=int, default=1000)
    h = sub.add_parser("held-out")
    h.add_argument("--seeds", type=int, default=5)
    h.add_argument("--trials", type=int, default=10)
    for p in (c, r, h):
        p.add_argument("--jobs", type=int, default=2)
        p.add_argument("--json", help="also write the figures to this file")
    args = parser.parse_args(argv)
    with concurrent.futures.ProcessPoolExecutor(args.jobs) as pool:
        if args.what == "cost":
            cases = [(size, f, s, 1000 * size + 100 * f + 10 * s + t)
                     for size in args.sizes for f in args.features for s in args.spurious
                     if s < f for t in range(args.trials)]
            summary = summarise_cost(list(pool.map(cost_case, cases, chunksize=4)))
            print("models features spurious | seconds median p95 max | nodes median p95 "
                  "max | true model top")
            for row in summary:
                print(f"{row['models']:6d} {row['features']:8d} {row['spurious']:8d} | "
                      f"{row['seconds_median']:7.3f} {row['seconds_p95']:6.3f} "
                      f"{row['seconds_max']:6.3f} | {row['nodes_median']:8.0f} "
                      f"{row['nodes_p95']:8.0f} {row['nodes_max']:8d} | "
                      f"{row['top_rate']:.2f}")
        elif args.what == "rates":
            summary = summarise_rates(list(pool.map(rates_case, range(args.cases),
                                                    chunksize=8)))
            print(json.dumps(summary, indent=1))
        else:
            held, hundred = held_out_cases(args.seeds, args.trials)
            summary = summarise_held_out(list(pool.map(held_out_trial, held)),
                                         list(pool.map(cost_case, hundred)))
            print("model features | seconds median max | nodes median max | top within")
            for row in summary["rows"]:
                print(f"{row['model']:15s} {row['features']:3d} | {row['seconds_median']:6.3f} "
                      f"{row['seconds_max']:6.3f} | {row['nodes_median']:6.0f} "
                      f"{row['nodes_max']:6d} | {row['top_rate']:.2f} {row['within_rate']:.2f}")
            many = summary["hundred"]
            print(f"{many['models']} models, {many['features']} features, {many['spurious']} "
                  f"spurious, no footprint: seconds median {many['seconds_median']:.3f} p95 "
                  f"{many['seconds_p95']:.3f} max {many['seconds_max']:.3f}, nodes median "
                  f"{many['nodes_median']:.0f} max {many['nodes_max']}, true model top "
                  f"{many['top_rate']:.2f}")
            print("goals met:", summary["met"])
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
