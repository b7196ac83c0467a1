"""Recognition's cost and its rates, on synthetic features (april_recognition.synthetic).

    python benchmarks/recognition_benchmark.py cost [--sizes 8 25 50 100]
        [--features 2 4 8 12] [--spurious 0 1 2] [--trials 10] [--jobs 2] [--json FILE]
    python benchmarks/recognition_benchmark.py rates [--cases 1000] [--jobs 2] [--json FILE]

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

The cases are april_bringup.trials.cost_case and rates_case, installed, so that any
worker runs them.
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
    library_file,
    location_nees,
    rates_case,
    recognizer,
)

__all__ = ["cost_case", "footprint_of", "library_file", "location_nees", "rates_case",
           "recognizer", "summarise_cost", "summarise_rates"]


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
    for p in (c, r):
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
        else:
            summary = summarise_rates(list(pool.map(rates_case, range(args.cases),
                                                    chunksize=8)))
            print(json.dumps(summary, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
