"""``make bench``: the figures that say how well the cell works, against its goals.

    python benchmarks/bench.py [--quick] [--jobs N | --scheduler tcp://HOST:PORT]
        [--tables control simulator ...] [--asked] [--merge] [--json benchmarks/results.json]
        [--markdown docs/benchmarks.md]

Runs every table (TABLES) and writes them, with the machine, the date and the command
that reruns each figure, to ``docs/benchmarks.md`` and ``benchmarks/results.json``. Each
figure is a distribution (median, p95 or p99, n) or a ratio measured in the same run;
each table has a goal column and says where the goal is missed. ``--quick`` runs the same
tables at smaller n (SIZES); ``--asked`` at the n the goals ask (ASKED: 200 Monte Carlo
trials per kind, 50 placements of each model of the active-recognition table, 60 s per
rate held), which on this 2-core machine takes over an hour, so it is meant for
``--scheduler``. ``--merge`` puts the tables run into the results already written, in
place of their last figures, and the report says which were measured again and how.

The independent trials (the sensing Monte Carlo, the recognition cases, the active
recognitions) run through a ``concurrent.futures.Executor``: a local process pool of
``--jobs`` workers by default, or a Dask cluster with ``--scheduler`` (the executor of a
``distributed.Client``); the same seeds give the same figures on either. The trial
functions are installed (april_bringup.trials), so that a Dask worker started on its own
(``dask worker tcp://HOST:PORT``, the workspace sourced) runs them. The ROS figures
(latency, rates, wall times over ROS) run one at a time in this process and the
processes it starts, each on a ROS_DOMAIN_ID of its own from APRIL_BENCH_DOMAIN (default
64), discovery on localhost; the processes it starts it ends, by their ids.
"""

import argparse
import concurrent.futures
import json
import os
import platform
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import yaml

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import closed_loop  # noqa: E402
import control_latency  # noqa: E402
import decision_benchmark  # noqa: E402
import faults  # noqa: E402
import identify_cell  # noqa: E402
import message_floor  # noqa: E402
import recognition_benchmark  # noqa: E402
import sensing_monte_carlo  # noqa: E402
import sim_speed  # noqa: E402

from april_bringup import trials  # noqa: E402
from april_cli import rosenv  # noqa: E402

#: Floors (the closed loop without ROS, each in a fresh process) per round of the sensing
#: table's goals over ROS.
FLOORS_PER_ROUND = 3

#: The n of each table, full and quick.
SIZES = {
    "full": {"latency_samples": 1000, "rate_probe_s": 3.0, "rate_hold_s": 60.0,
             "sim_steps": 2000, "goal_repeats": 2, "monte_carlo_trials": 40,
             "identify_samples": 3000, "cost_trials": 3, "rate_cases": 1000,
             "held_out_seeds": 5, "hundred_trials": 10, "placements": 3,
             "decision_placements": 10, "scenes": 100, "recognitions": 200,
             "fuzzed_goals": 1000, "fault_runs": 20},
    "quick": {"latency_samples": 80, "rate_probe_s": 0.5, "rate_hold_s": 2.0,
              "sim_steps": 300, "goal_repeats": 1, "monte_carlo_trials": 2,
              "identify_samples": 400, "cost_trials": 1, "rate_cases": 60,
              "held_out_seeds": 1, "hundred_trials": 2, "placements": 1,
              "decision_placements": 2, "scenes": 4, "recognitions": 6,
              "fuzzed_goals": 60, "fault_runs": 2},
}
#: The n the goals ask of the full run (docs/benchmarks.md says where a run used less).
ASKED = {"monte_carlo_trials": 200, "placements": 50, "rate_cases": 1000,
         "rate_hold_s": 60.0, "recognitions": 1000}
DOMAIN = int(os.environ.get("APRIL_BENCH_DOMAIN", "64"))


class Context:
    """What every table gets: the sizes, the executor of trials, the next free domain."""

    def __init__(self, quick: bool, executor: concurrent.futures.Executor, where: str,
                 asked: bool = False):
        self.quick = quick
        self.n = dict(SIZES["quick" if quick else "full"])
        if asked:                   # the n the goals ask: a run for a cluster
            self.n.update({k: max(v, self.n[k]) for k, v in ASKED.items()})
        self.executor = executor
        self.where = where
        self._domain = DOMAIN

    def domain(self, count: int = 1) -> int:
        first = self._domain
        self._domain += count
        return first

    def map(self, function, items) -> list:
        return list(self.executor.map(function, items))


def stats(values) -> dict:
    """Median, p95, p99, mean and n of ``values`` (NaN-free)."""
    v = np.asarray([x for x in values if x is not None], dtype=float)
    if not len(v):
        return {"n": 0, "median": None, "p95": None, "p99": None, "mean": None}
    return {"n": int(len(v)), "median": float(np.median(v)),
            "p95": float(np.percentile(v, 95)), "p99": float(np.percentile(v, 99)),
            "mean": float(np.mean(v))}


# -- tables ----------------------------------------------------------------------------------

def control_table(ctx: Context) -> dict:
    """Range to correction latency and the highest rate held, controller and relay."""
    n = ctx.n
    latency = []
    for separate in (False, True):
        for executor in ("events", "single"):
            for relay in (False, True):
                r = control_latency.measure_latency(separate, executor,
                                                    n["latency_samples"], ctx.domain(), relay)
                latency.append({"where": "two processes" if separate else "one process",
                                "executor": executor, "node": "relay" if relay
                                else "controller", **r})
    rates = []
    for separate in (False, True):
        for relay in (False, True):
            held, tried = control_latency.search_rate(
                separate, "events", ctx.domain(), relay, n["rate_probe_s"], n["rate_hold_s"])
            rates.append({"where": "two processes" if separate else "one process",
                          "executor": "events", "node": "relay" if relay else "controller",
                          "held_hz": held, "tried": tried})
    goals = {
        "p99_across_processes_ms": 1.0, "rate_one_process_hz": 1000,
        "rate_across_processes_hz": 500}
    wakeups = control_latency.wakeups(goals["rate_one_process_hz"], n["rate_hold_s"])
    controller = {(r["where"], r["executor"]): r for r in latency if r["node"] == "controller"}
    held = {r["where"]: r["held_hz"] for r in rates if r["node"] == "controller"}
    return {"latency": latency, "rates": rates, "wakeups": wakeups, "goals": goals, "met": {
        "p99_across_processes": controller[("two processes", "events")]["p99_ms"]
        < goals["p99_across_processes_ms"],
        "rate_one_process": (held["one process"] or 0) >= goals["rate_one_process_hz"],
        "rate_across_processes": (held["two processes"] or 0)
        >= goals["rate_across_processes_hz"]},
        "command": "python benchmarks/control_latency.py latency|rate [--relay]|wakeups"}


def simulator_table(ctx: Context) -> dict:
    """Real-time factor in lockstep and in the synchronous closed loop; a step's cost."""
    rows = []
    for hz in (100, 1000):
        for mode in ("lockstep", "synchronous"):
            r = sim_speed.run(1.0 / hz, mode, ctx.n["sim_steps"], ctx.domain())
            rows.append({"rate_hz": hz, "mode": mode, **r})
    return {"rows": rows, "goals": {"real_time_factor_at_1khz": 1.0},
            "met": {"real_time_factor_at_1khz": all(
                r["real_time_factor"] >= 1.0 for r in rows if r["rate_hz"] == 1000)},
            "command": "python benchmarks/sim_speed.py --rate 100|1000 "
                       "--mode lockstep|synchronous"}


def sensing_table(ctx: Context) -> dict:
    """Wall and simulated time per feature over ROS and without; the Monte Carlo."""
    timing = []
    kinds = ("plane", "edge", "vertex")
    # Three processes for the plane and the edge (for the plane alone in QUICK): the
    # vertex, the longest goal, over ROS in one process.
    across = ("plane",) if ctx.quick else ("plane", "edge")
    for _ in range(ctx.n["goal_repeats"]):
        for kind in kinds:
            for where in ("without ROS", "one process", "three processes"):
                if where == "three processes" and kind not in across:
                    continue
                if where == "without ROS":     # cheap, and the noisiest: three a round
                    for _ in range(FLOORS_PER_ROUND):
                        timing.append({"kind": kind, "where": where,
                                       **closed_loop.floor_process(kind)})
                    continue
                if where == "one process":
                    r = closed_loop.one_process(kind, "events", ctx.domain())
                else:
                    r = closed_loop.three_processes(kind, "events", ctx.domain())
                timing.append({"kind": kind, "where": where, **r})
    summary = []
    for kind in kinds:
        for where in ("without ROS", "one process", "three processes"):
            mine = [r for r in timing if r["kind"] == kind and r["where"] == where]
            if mine:
                summary.append({"kind": kind, "where": where,
                                "wall_s": stats(r["wall_s"] for r in mine),
                                "sim_s": stats(r["steps"] * 0.01 for r in mine),
                                "ms_per_step": stats(r["ms_per_step"] for r in mine),
                                "ok": sum(r["ok"] for r in mine), "n": len(mine)})
    # The same messages with nothing behind them: the part of a step rclpy takes.
    messages_only = {"one process": message_floor.one_process(ctx.n["sim_steps"], "events",
                                                              ctx.domain()),
                     "three processes": message_floor.three_processes(
                         ctx.n["sim_steps"], "events", ctx.domain())}
    # The floor's own calls, timed without ROS and inside the one-process run.
    labels = [label for _, _, label in closed_loop.CORE]
    inside = closed_loop.split("edge", "events", ctx.domain())["us_per_step"]
    core = {"kind": "edge", "without ROS": closed_loop.core_floor_process("edge")["us_per_step"],
            "one process": {label: inside[label] for label in labels}}
    rounds = ctx.map(trials.sensing_trial, range(ctx.n["monte_carlo_trials"]))
    mc = sensing_monte_carlo.summarise(rounds)
    for name, s in mc.items():
        s["wall"] = stats(t[name]["wall"] for t in rounds)
        s["sim_time"] = stats(t[name]["sim_time"] for t in rounds)
        s["failures_by_cause"] = _causes(t[name].get("error") for t in rounds)
    one = {r["kind"]: r["wall_s"]["median"] for r in summary if r["where"] == "one process"}
    per_step = {(r["kind"], r["where"]): r["ms_per_step"]["median"] for r in summary}
    for r in summary:       # each configuration's ms per step over the floor's, same run
        r["over_floor"] = per_step[r["kind"], r["where"]] / per_step[r["kind"], "without ROS"]
    goals = {"plane_wall_s": 3.0, "edge_wall_s": 7.0, "contacts": 0, "floor_ms": 0.5,
             "over_floor": {"one process": 2.0, "three processes": 3.0}}
    over = {where: [r["over_floor"] for r in summary if r["where"] == where]
            for where in goals["over_floor"]}
    return {"timing": summary, "messages_only": messages_only, "core": core,
            "monte_carlo": mc,
            "goals": goals, "met": {
        "plane_wall": one["plane"] < goals["plane_wall_s"],
        "edge_wall": one["edge"] < goals["edge_wall_s"],
        "floor": all(per_step[k, "without ROS"] < goals["floor_ms"] for k in kinds),
        **{f"{where} over floor": all(v <= limit for v in over[where])
           for where, limit in goals["over_floor"].items()},
        "nees_inside_95": all(s["nees_bounds_95"] is not None and s["nees_bounds_95"][0]
                              <= s["mean_nees"] <= s["nees_bounds_95"][1]
                              for s in mc.values()),
        "no_contact": all(s["contacts"] == 0 for s in mc.values())},
        "command": "python benchmarks/closed_loop.py --kinds plane edge vertex; "
                   "python benchmarks/message_floor.py [--processes]; "
                   "python benchmarks/closed_loop.py --kinds edge --split; "
                   "python benchmarks/closed_loop.py --floor edge --core; "
                   "python benchmarks/sensing_monte_carlo.py --trials N"}


def _causes(errors) -> dict:
    out: dict = {}
    for e in errors:
        if e:
            cause = e.split(":")[0]
            out[cause] = out.get(cause, 0) + 1
    return out


def stability_table(ctx: Context) -> dict:
    """c1 and c2 limits: Table 1, the identified plant (LS and OE), the closed loop."""
    from april_control import stability as st

    rows = identify_cell.identify(ctx.n["identify_samples"], seed=1,
                                  steps=5 if ctx.quick else 8)
    paper = {loc: {axis: st.stability_limit(m, axis) for axis, m in axes.items()}
             for loc, axes in st.TABLE_1.items()}
    for r in rows:
        r["table_1"] = paper[r["location"]][r["axis"]]
        r["models"] = {fit: {k: [float(v) for v in getattr(m, k)]
                             for k in ("a", "b", "a_std", "b_std")}
                       for fit, m in r["models"].items()}
    for r in rows:
        inside, outside = r["observed_small"]
        r["observed_over_as_built"] = 0.5 * (inside + outside) / r["as_built"]
    tolerance = 0.25
    return {"rows": rows, "paper_c_far": st.PAPER_C_FAR, "goals": {
        "observed_over_as_built": f"the limit observed from a small step within "
                                  f"{tolerance:.0%} of the one the analysis predicts for "
                                  f"the plant as the simulator builds it"},
            "met": {f"{r['location']}_{r['gain']}": bool(
                abs(r["observed_over_as_built"] - 1.0) <= tolerance) for r in rows},
            "command": f"python benchmarks/identify_cell.py --samples "
                       f"{ctx.n['identify_samples']}"}


def recognition_table(ctx: Context) -> dict:
    """Time and nodes against library size and features; the rates over synthetic cases;
    the held-out cases of every model without the footprint, and 100 models without it."""
    cases = [(size, f, s, 1000 * size + 100 * f + 10 * s + t)
             for size in (8, 25, 50, 100) for f in (2, 4, 8, 12) for s in (0, 1, 2)
             if s < f for t in range(ctx.n["cost_trials"])]
    cost = recognition_benchmark.summarise_cost(ctx.map(trials.cost_case, cases))
    rates = recognition_benchmark.summarise_rates(
        ctx.map(trials.rates_case, range(ctx.n["rate_cases"])))
    held, hundred = recognition_benchmark.held_out_cases(ctx.n["held_out_seeds"],
                                                         ctx.n["hundred_trials"])
    held_out = recognition_benchmark.summarise_held_out(ctx.map(trials.held_out_trial, held),
                                                        ctx.map(trials.cost_case, hundred))
    decision = decision_table(ctx.n["decision_placements"])
    goals = {"top_rate_with_every_face": 0.95, "located_within_3_sigma": 0.95,
             **held_out["goals"], **decision["goals"]}
    return {"cost": cost, "rates": rates, "held_out": held_out, "decision": decision,
            "goals": goals, "met": {
                "top_rate_with_every_face":
                    (rates["top_rate_with_every_face_but_the_base"] or 0)
                    >= goals["top_rate_with_every_face"],
                "located_within_3_sigma": (rates["located_within_3_sigma"] or 0)
                >= goals["located_within_3_sigma"], **held_out["met"], **decision["met"]},
            "command": "python benchmarks/recognition_benchmark.py cost|rates|held-out; "
                       "python benchmarks/decision_benchmark.py"}


#: The decisions' goals (s, medians): the hypotheses from a footprint and the first
#: choice with the project's library and with 100 models; each later decision.
DECISION_GOALS = {"first_decision_s": 0.1, "first_decision_100_models_s": 1.0,
                  "later_decision_s": 0.05}


def decision_table(placements: int) -> dict:
    """Decision times against library size and hypotheses left
    (benchmarks/decision_benchmark.py), in this process: they are times of one core."""
    rows = decision_benchmark.run((9, 25, 50, 100), (4, 10, 20), placements)
    ours = next(r for r in rows if r["library"] == "9 models")
    hundred = next(r for r in rows if r["library"] == "100 models")
    later = [r["later_decision_s"]["median"] for r in rows
             if r["later_decision_s"]["median"] is not None]
    g = DECISION_GOALS
    return {"rows": rows, "goals": dict(g), "met": {
        "first_decision_s": ours["first_with_forming_s"]["median"] < g["first_decision_s"],
        "first_decision_100_models_s":
            hundred["first_with_forming_s"]["median"] < g["first_decision_100_models_s"],
        "later_decision_s": bool(later) and max(later) < g["later_decision_s"]}}


#: The active-recognition table's libraries: the look-alikes (april_description's
#: lookalikes.yaml, all ten) and the four confusable models of models.yaml
#: (april_bringup.active.CONFUSABLE); each model placed SIZES["placements"] times.
ACTIVE_LIBRARIES = {"lookalikes": ("lookalikes.yaml", None),
                    "confusable": ("models.yaml", "CONFUSABLE")}
#: Where each library's placements' seeds start (a model's k-th placement: its index in
#: the library times 100, plus k, from here).
ACTIVE_SEEDS = {"lookalikes": 2000, "confusable": 1000}


def active_trials(n: int) -> dict:
    """The active-recognition table's recognitions, by library: ``n`` placements of each
    of its models (each drawn in the demo's region at any yaw, from its own seed) on
    april_sim's default table, each recognized with each choice on that placement
    (april_bringup.trials.RecognitionTrial, on the simulator)."""
    from april_bringup.active import CONFUSABLE
    from april_bringup.placements import draw_object
    from april_description import models as models_module
    from april_description.config_file import share_file
    from april_recognition.choice import CHOICES
    from april_sim import scene as scenes

    base = yaml.safe_load(Path(share_file("april_sim", scenes.__file__, "config", "scenes",
                                          "default.yaml")).read_text())
    out = {}
    for library, (file, subset) in ACTIVE_LIBRARIES.items():
        path = share_file("april_description", models_module.__file__, "config", file)
        text = Path(path).read_text()
        names = CONFUSABLE if subset else tuple(sorted(yaml.safe_load(text)["models"]))
        work = []
        for i, model in enumerate(names):
            for k in range(n):
                seed = ACTIVE_SEEDS[library] + 100 * i + k
                scene = {**base, "objects": [draw_object(seed, [model])]}
                work += [trials.RecognitionTrial(library, scene, seed, choice, text)
                         for choice in CHOICES]
        out[library] = (names, work)
    return out


def _fewer(summaries: dict, than: str) -> float | None:
    """How many fewer goals the information-driven choice took than ``than``, as a
    fraction of ``than``'s mean."""
    mine, theirs = summaries["information"]["goals"]["mean"], summaries[than]["goals"]["mean"]
    return None if mine is None or not theirs else 1.0 - mine / theirs


def active_table(ctx: Context) -> dict:
    """Information-driven against fixed-order and random choice, on the same placements
    of the ten look-alikes and of the four confusable models, on the simulated cell."""
    from april_bringup.study import summarize
    from april_recognition.choice import CHOICES

    goals = {"lookalikes": {"fewer_goals_than_fixed": 0.4, "fewer_goals_than_random": 0.0,
                            "right_rate": 0.98},
             "confusable": {"fewer_goals_than_fixed": 0.0, "fewer_goals_than_random": 0.0},
             "contacts": 0}
    rows, libraries, met = [], {}, {}
    for library, (names, work) in active_trials(ctx.n["placements"]).items():
        mine = ctx.map(trials.recognition_trial, work)
        rows += mine
        summaries = {c: summarize(mine, c) for c in CHOICES}
        by_model = {m: {c: {"n": sum(r["true_model"] == m and r["choice"] == c
                                     for r in mine),
                            "right": sum(r["true_model"] == m and r["choice"] == c
                                         and r["right"] for r in mine),
                            "goals": float(np.mean([r["goals"] for r in mine
                                                    if r["true_model"] == m
                                                    and r["choice"] == c]))}
                        for c in CHOICES} for m in names}
        fewer = {than: _fewer(summaries, than) for than in ("fixed", "random")}
        libraries[library] = {"models": list(names), "placements": ctx.n["placements"],
                              "summary": list(summaries.values()), "by_model": by_model,
                              "fewer_goals_than": fewer}
        g = goals[library]
        for than in ("fixed", "random"):
            met[f"{library}: fewer goals than {than}"] = bool(
                fewer[than] is not None and fewer[than] > 0.0
                and fewer[than] >= g[f"fewer_goals_than_{than}"])
        if "right_rate" in g:
            for c in CHOICES:
                met[f"{library}: right rate {c}"] = bool(
                    (summaries[c]["right"]["rate"] or 0.0) >= g["right_rate"])
    met["no contact"] = sum(r["contacts"] for r in rows) == goals["contacts"]
    return {"rows": rows, "libraries": libraries, "goals": goals, "met": met,
            "command": "python benchmarks/bench.py --tables active_recognition; or "
                       "study --models lookalikes --scene any_object --seeds A:B "
                       "--choice information --choice fixed --choice random"}


def scene_trials(n: int) -> tuple:
    """The scenes table's recognitions: ``n`` scenes of april_bringup's three_objects study
    scene (seeds 0 to n - 1: three objects of models.yaml, each next one 3 to 6 cm from
    one before it, the first two touching in a third), each recognized as a scene, and
    each of its objects alone on the same table from the same seed
    (april_bringup.trials.RecognitionTrial, on the simulator, the information choice)."""
    from april_bringup.placements import load_study_scene
    from april_description import models as models_module
    from april_description.config_file import share_file

    path = share_file("april_bringup", trials.__file__, "config", "scenes",
                      "three_objects.yaml")
    library = share_file("april_description", models_module.__file__, "config",
                         "models.yaml")
    text = Path(library).read_text()
    study = load_study_scene(path, models_module.load_models(library), range(n))
    placed = [(seed, study.placement(seed)) for seed in range(n)]
    scenes_ = [trials.RecognitionTrial("three_objects", data, seed, "information", text)
               for seed, data in placed]
    alone = [trials.RecognitionTrial("three_objects, each alone", {**data, "objects": [o]},
                                     seed, "information", text)
             for seed, data in placed for o in data["objects"]]
    return scenes_, alone


def _per_scene(rows) -> dict:
    """``seed -> the scene's first row`` (a scene's rows share its goals, contacts and
    halts)."""
    out = {}
    for r in rows:
        out.setdefault(r["seed"], r)
    return out


def scenes_table(ctx: Context) -> dict:
    """Scenes of three objects recognized with one belief, against each object alone."""
    from april_bringup.study import mean_interval, summarize

    goals = {"right_rate": 0.95, "merged_right_rate": 0.9, "contacts": 0,
             "goals_against_alone": 1.0}
    work, alone_work = scene_trials(ctx.n["scenes"])
    rows = [r for rs in ctx.map(trials.study_trial, work) for r in rs]
    alone = [r for rs in ctx.map(trials.study_trial, alone_work) for r in rs]
    summary, alone_summary = summarize(rows, "information"), summarize(alone, "information")
    scenes_ = _per_scene(rows)
    alone_goals = {}
    for r in alone:
        alone_goals[r["seed"]] = alone_goals.get(r["seed"], 0) + r["goals"]
    ratios = [scenes_[s]["scene_goals"] / alone_goals[s] for s in scenes_
              if alone_goals.get(s)]
    against = (float(np.mean([r["scene_goals"] for r in scenes_.values()]))
               / float(np.mean(list(alone_goals.values()))))
    contacts = sum(r["contacts"] for r in scenes_.values())
    met = {"right rate": bool((summary["right"]["rate"] or 0.0) >= goals["right_rate"]),
           "merged pairs split right": bool((summary["merged_right"]["rate"] or 0.0)
                                            >= goals["merged_right_rate"]),
           "no contact": contacts + sum(r["contacts"] for r in alone) == goals["contacts"],
           "fewer goals than each alone": bool(against < goals["goals_against_alone"])}
    return {"rows": rows, "alone_rows": alone, "summary": summary, "alone": alone_summary,
            "contacts": contacts, "goals_against_alone": against,
            "per_scene_ratio": mean_interval(ratios), "goals": goals, "met": met,
            "command": "python benchmarks/bench.py --tables scenes; or study --models "
                       "models --scene three_objects --seeds 0:100 --choice information"}


def recognitions_table(ctx: Context) -> dict:
    """Randomized recognitions on the simulated cell, for safety: april_bringup's
    any_object study scene (a model of models.yaml drawn per seed, at a random place and
    yaw in the demo's region), seeds 0 to n - 1, the information choice; their contacts
    (goal: none), the halts (a goal that ended the recognition) with their causes, and
    what the recognitions answered."""
    from april_bringup.placements import load_study_scene
    from april_bringup.study import summarize
    from april_description import models as models_module
    from april_description.config_file import share_file

    n = ctx.n["recognitions"]
    path = share_file("april_bringup", trials.__file__, "config", "scenes", "any_object.yaml")
    library = share_file("april_description", models_module.__file__, "config",
                         "models.yaml")
    study = load_study_scene(path, models_module.load_models(library), range(n))
    text = Path(library).read_text()
    work = [trials.RecognitionTrial("any_object", study.placement(seed), seed,
                                    "information", text) for seed in range(n)]
    rows = ctx.map(trials.recognition_trial, work)
    contacts = sum(r["contacts"] for r in rows)
    halted = [{"seed": r["seed"], "true_model": r["true_model"], "causes": r["halt_causes"]}
              for r in rows if r["halts"]]
    wrong = [{k: r[k] for k in ("seed", "true_model", "model", "nees", "message")}
             for r in rows if not r["right"]]
    causes = {}
    for h in halted:
        for cause in h["causes"]:
            key = cause.split(":")[0]
            causes[key] = causes.get(key, 0) + 1
    return {"n": n, "summary": summarize(rows, "information"), "contacts": contacts,
            "halts": sum(r["halts"] for r in rows), "halted": halted,
            "halt_causes": causes, "not_right": wrong,
            "sim_time": float(sum(r["sim_time"] for r in rows)),
            "wall_time": float(sum(r["wall_time"] for r in rows)),
            "goals": {"contacts": 0}, "met": {"no contact": contacts == 0},
            "command": "python benchmarks/bench.py --tables recognitions; or study --models "
                       "models --scene any_object --seeds 0:1000 --choice information "
                       "[--scheduler tcp://HOST:PORT]"}


def faults_table(ctx: Context) -> dict:
    """The fault campaign (benchmarks/faults.py): malformed goals fuzzed over ROS; the
    compliance controller's process killed mid-goal, the simulator's stalled 0.5 s, the
    sensing server's killed mid-recognition; faults put into the ROS-free loop."""
    fuzz = faults.fuzz(ctx.n["fuzzed_goals"], 0, ctx.domain())
    runs = ctx.n["fault_runs"]
    death = faults.controller_death(runs, 0, ctx.domain(runs))
    stall = faults.driver_stall(runs, 0, ctx.domain(runs))
    sensing = faults.sensing_death(runs, 0, ctx.domain(runs))
    offline = faults.offline_faults(runs, 0, map_=ctx.map)
    goals = {"named": 1.0, "stop_sim_s": 0.25, "contacts": 0}
    met = {"every malformed goal refused naming its field":
           fuzz["named"] == fuzz["goals"] and fuzz["good_goal_after"] and fuzz["spinning"],
           "the robot stopped within 0.25 s after the controller died":
           death["stopped"] == runs and death["stop_sim_s_max"] is not None
           and death["stop_sim_s_max"] <= goals["stop_sim_s"],
           "every goal aborted naming the controller, the next served":
           death["aborted_naming_the_controller"] == runs
           and death["next_goal_served"] == runs,
           "every goal through the driver's stall succeeded, the next served":
           stall["succeeded"] == runs and stall["next_goal_served"] == runs,
           "every recognition aborted naming the silent sensing server, the robot stopped, "
           "the next served":
           sensing["aborted_naming_the_sensing_server"] == runs and sensing["stopped"] == runs
           and sensing["next_goal_served"] == runs,
           "no contact": death["contacts"] + stall["contacts"] + sensing["contacts"] + sum(
               f["contacts"] for f in [*offline["faults"].values(),
                                       *offline["without"].values()]) == goals["contacts"],
           "every put-in fault ends right or in a named abort": all(
               f["right"] + f["named"] == f["runs"] for f in offline["faults"].values())}
    return {"fuzz": fuzz, "controller_death": death, "driver_stall": stall,
            "sensing_death": sensing, "offline": offline, "goals": goals,
            "met": {k: bool(v) for k, v in met.items()},
            "command": "python benchmarks/bench.py --tables faults; or python "
                       "benchmarks/faults.py fuzz --goals 1000, faults.py controller-death "
                       "--runs 20, faults.py driver-stall --runs 20, faults.py sensing-death "
                       "--runs 20 and faults.py offline --runs 20 --jobs 2"}


#: The faults table's campaigns of the nodes in processes.
PROCESS_FAULTS = ("controller_death", "driver_stall", "sensing_death")


def safety_table(ctx: Context | None, results: dict) -> dict:
    """Contacts and halts over every trial of ``results`` (the tables by name)."""
    contacts, halts, trials = 0, 0, 0
    mc = results.get("sensing", {}).get("monte_carlo", {})
    for s in mc.values():
        contacts += s["contacts"]
        halts += sum(1 for f in s["failed"] if "stopped" in f)
        trials += s["trials"]
    for process in PROCESS_FAULTS:
        death = results.get("faults", {}).get(process, {})
        if "runs" in death:
            contacts += death["contacts"]
            trials += death["runs"]
    offline = results.get("faults", {}).get("offline", {})
    for fault in [*offline.get("faults", {}).values(), *offline.get("without", {}).values()]:
        contacts += fault["contacts"]
        trials += fault["runs"]
    recognitions = results.get("recognitions", {})
    if "n" in recognitions:
        contacts += recognitions["contacts"]
        halts += recognitions["halts"]
        trials += recognitions["n"]
    scenes_ = results.get("scenes", {})
    for r in (results.get("active_recognition", {}).get("rows", [])
              + list(_per_scene(scenes_.get("rows", [])).values())
              + scenes_.get("alone_rows", [])):
        contacts += r["contacts"]
        halts += r["halts"]
        trials += 1
    return {"trials": trials, "contacts": contacts, "halts": halts,
            "goals": {"contacts": 0, "halts": 0},
            "met": {"no_contact": contacts == 0, "no_halt": halts == 0},
            "command": "the sensing, active recognition, scenes, recognitions and faults "
                       "tables' trials"}


TABLES = {
    "control": control_table, "simulator": simulator_table, "sensing": sensing_table,
    "stability": stability_table, "recognition": recognition_table,
    "active_recognition": active_table, "scenes": scenes_table,
    "recognitions": recognitions_table, "faults": faults_table,
}
#: The keys each table of results.json has (tests/test_bench.py checks them).
TABLE_KEYS = {
    "control": ("latency", "rates", "wakeups", "goals", "met", "command"),
    "simulator": ("rows", "goals", "met", "command"),
    "sensing": ("timing", "messages_only", "core", "monte_carlo", "goals", "met",
                "command"),
    "stability": ("rows", "paper_c_far", "goals", "met", "command"),
    "recognition": ("cost", "rates", "held_out", "decision", "goals", "met", "command"),
    "active_recognition": ("rows", "libraries", "goals", "met", "command"),
    "scenes": ("rows", "alone_rows", "summary", "alone", "contacts", "goals_against_alone",
               "per_scene_ratio", "goals", "met", "command"),
    "recognitions": ("n", "summary", "contacts", "halts", "halted", "halt_causes",
                     "not_right", "sim_time", "wall_time", "goals", "met", "command"),
    "faults": ("fuzz", "controller_death", "driver_stall", "sensing_death", "offline",
               "goals", "met", "command"),
    "safety": ("trials", "contacts", "halts", "goals", "met", "command"),
}


def machine() -> dict:
    """The machine and the versions the figures were taken with."""
    from importlib.metadata import version

    cpu = next((line.split(":", 1)[1].strip() for line in
                Path("/proc/cpuinfo").read_text().splitlines()
                if line.startswith("model name")), platform.processor())
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE,
                            capture_output=True, text=True, check=False).stdout.strip()
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "rclpy": version("ros-jazzy-rclpy") if _has("ros-jazzy-rclpy") else "system",
            "pybullet": version("pybullet"), "numpy": np.__version__,
            "system": platform.platform(), "commit": commit,
            "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")}


def _has(distribution: str) -> bool:
    from importlib.metadata import PackageNotFoundError, version
    try:
        version(distribution)
        return True
    except PackageNotFoundError:
        return False


def trial_executor(jobs: int, scheduler: str | None):
    """The executor of the independent trials: a Dask cluster's, or a local pool's."""
    if scheduler:
        from distributed import Client

        client = Client(scheduler)
        return client.get_executor(), client, f"Dask cluster {scheduler}"
    return local_pool(jobs), None, f"local process pool of {jobs}"


#: The trials' local pool: spawned processes (april_bringup.trials.local_pool).
local_pool = trials.local_pool


def run(tables, quick: bool, executor, where: str, report=print, asked: bool = False) -> dict:
    """Every table of ``tables`` (names of TABLES; safety always), timed."""
    ctx = Context(quick, executor, where, asked)
    results: dict = {}
    timings = {}
    for name in tables:
        start = time.perf_counter()
        report(f"bench: {name} ...")
        try:
            results[name] = TABLES[name](ctx)
        except Exception as error:  # noqa: BLE001  (one table's failure loses no other)
            results[name] = {"error": f"{type(error).__name__}: {error}"}
            report(f"bench: {name} FAILED: {results[name]['error']}")
        timings[name] = time.perf_counter() - start
        report(f"bench: {name} done in {timings[name]:.0f} s")
    results["safety"] = safety_table(ctx, results)
    return {"machine": machine(), "quick": quick, "sizes": ctx.n, "asked": ASKED,
            "trials_on": where, "seconds": timings, "tables": results}


def merged(old: dict, new: dict, tables, command: str) -> dict:
    """The results ``old`` with the tables ``tables`` of ``new`` in place of theirs, and
    the safety table counted again over the merged trials; ``remeasured`` says, per table,
    when, at which n, on which commit, with which command, and where its trials ran."""
    out = dict(old)
    out["tables"] = {**old["tables"], **{name: new["tables"][name] for name in tables}}
    out["seconds"] = {**old["seconds"], **{name: new["seconds"][name] for name in tables}}
    out["remeasured"] = {**old.get("remeasured", {}), **{name: {
        "date": new["machine"]["date"], "commit": new["machine"]["commit"],
        "quick": new["quick"], "sizes": new["sizes"], "trials_on": new["trials_on"],
        "command": command} for name in tables}}
    out["tables"]["safety"] = safety_table(None, out["tables"])
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="bench", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the same tables, smaller n")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--scheduler", help="a Dask scheduler, tcp://HOST:PORT")
    parser.add_argument("--tables", nargs="+", choices=tuple(TABLES), default=list(TABLES))
    parser.add_argument("--asked", action="store_true",
                        help="the n the goals ask (ASKED): hours on 2 cores, for a cluster")
    parser.add_argument("--json", type=Path, default=HERE / "results.json")
    parser.add_argument("--markdown", type=Path, default=HERE.parent / "docs" / "benchmarks.md")
    parser.add_argument("--merge", action="store_true",
                        help="put the tables run into the results already in --json, in "
                             "place of their last figures (the others kept; the report "
                             "says which were measured again, when and at which n)")
    args = parser.parse_args(argv)
    rosenv.apply(os.environ)
    executor, client, where = trial_executor(args.jobs, args.scheduler)
    started = time.perf_counter()
    try:
        results = run(args.tables, args.quick, executor, where,
                      report=lambda text: print(text, flush=True), asked=args.asked)
    finally:
        executor.shutdown()
        if client is not None:
            client.close()
    results["total_seconds"] = seconds = time.perf_counter() - started
    results["command"] = "make bench" + (" QUICK=1" if args.quick else "") + (
        ' BENCH_ARGS="--asked"' if args.asked else "")
    if args.merge:
        results = merged(json.loads(args.json.read_text()), results, args.tables,
                         " ".join(["python benchmarks/bench.py", *(argv or sys.argv[1:])]))
    args.json.write_text(json.dumps(results, indent=1, default=float) + "\n")
    import bench_report

    args.markdown.write_text(bench_report.markdown(results))
    print(f"bench: wrote {args.json} and {args.markdown} in {seconds / 60:.1f} min")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
