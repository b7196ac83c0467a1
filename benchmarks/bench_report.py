"""docs/benchmarks.md from the results of benchmarks/bench.py (``markdown(results)``)."""

import math


def _f(value, digits: int = 2, scale: float = 1.0) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—"
    return f"{value * scale:.{digits}f}"


def _head(columns: str) -> list:
    """A markdown table's header row ``columns`` and the rule under it."""
    return [columns, "|" + "---|" * (columns.count("|") - 1)]


def _met(flag) -> str:
    return "met" if flag else "**missed**"


def _dist(d: dict, digits: int = 2, scale: float = 1.0) -> str:
    """``median (p95), n``."""
    if not d or not d.get("n"):
        return "—"
    return f"{_f(d['median'], digits, scale)} ({_f(d['p95'], digits, scale)}), n {d['n']}"


def _control(t: dict) -> list:
    out = ["Range to correction: a sample of the six ranges published (one RangeSample), "
           "the correction stamped with it received (ms); the relay (a sample in, a zero "
           "twist out, no law) is the floor rclpy sets.", "",
           *_head("| where | executor | node | median | p99 | n | goal |")]
    goal = t["goals"]["p99_across_processes_ms"]
    for r in t["latency"]:
        mark = ""
        if r["where"] == "two processes" and r["executor"] == "events" \
                and r["node"] == "controller":
            mark = f"p99 < {goal:g} ms: {_met(r['p99_ms'] < goal)}"
        out.append(f"| {r['where']} | {r['executor']} | {r['node']} | {_f(r['median_ms'])} "
                   f"| {_f(r['p99_ms'])} | {r['n']} | {mark} |")
    out += ["", "The highest control rate held with no late correction (a correction late "
            "when it comes more than a period after its sample; the samples paced by a wall "
            "timer on the driver's executor), EventsExecutor; each rate probed first, the "
            "first that passes held for the whole time:", "",
            *_head("| where | node | held | tried (Hz: missed of n, over s) | goal |")]
    goals = {"one process": t["goals"]["rate_one_process_hz"],
             "two processes": t["goals"]["rate_across_processes_hz"]}
    for r in t["rates"]:
        tried = "; ".join(f"{x['hz']}: {x['missed']} of {x['n']} over {x['seconds']:g} s"
                          for x in r["tried"])
        held = (f"{r['held_hz']} Hz" if r["held_hz"] else
                f"none held for {max(x['seconds'] for x in r['tried']):g} s")
        goal = ""
        if r["node"] == "controller":
            hz = goals[r["where"]]
            goal = f"{hz} Hz: {_met((r['held_hz'] or 0) >= hz)}"
            late = t["wakeups"]["late"].get(f"{1e3 / hz:g}", 0)
            if (r["held_hz"] or 0) < hz and late:
                goal += (f"; out of reach here: the machine held a bare loop up more "
                         f"than {1e3 / hz:g} ms {late} times in {t['wakeups']['seconds']:g} s")
        out.append(f"| {r['where']} | {r['node']} | {held} | {tried} | {goal} |")
    w = t["wakeups"]
    out += ["", f"The machine's own floor, no ROS (a bare Python loop woken every "
            f"{1e3 / w['hz']:g} ms for {w['seconds']:g} s, as a driver's timer): late by "
            f"median {_f(w['median_ms'], 3)}, p99 {_f(w['p99_ms'], 3)}, p99.9 "
            f"{_f(w['p999_ms'], 3)}, at most {_f(w['max_ms'])} ms; later than "
            + ", ".join(f"{b} ms {c} times" for b, c in w["late"].items())
            + f" of {w['n']}. Such a stall during a round trip makes its correction late, "
            "whatever the middleware: a goal's rate is out of reach here when the machine "
            "stalls a bare loop longer than its period."]
    return out


def _core(t: dict, floor: float) -> list:
    """The floor's own calls without ROS and inside the one-process run: the floor as it
    runs beside rclpy, and that plus the messages only against the ratio goal."""
    core = t.get("core")
    if not core:
        return []
    alone, inside = sum(core["without ROS"].values()), sum(core["one process"].values())
    slowed = floor * inside / alone + t["messages_only"]["one process"]["ms_per_step"]
    limit = t["goals"]["over_floor"]["one process"]
    least = slowed / floor
    return ["", f"The floor's own code (CellSimulation.step and the goal runner, timed by "
                f"call, the {core['kind']} goal): {alone:.0f} µs a step without ROS, "
                f"{inside:.0f} µs inside the one-process run ({inside / alone:.2f}x: the "
                "same calls, beside rclpy and Fast DDS in one process). The floor so "
                f"slowed plus the messages only: {slowed:.3f} ms a step, {least:.2f}x the "
                f"floor: ≤ {limit:g}x "
                f"{'within reach' if least <= limit else 'out of reach with rclpy here'}."]


def _simulator(t: dict) -> list:
    out = ["One process, EventsExecutor; lockstep with a listener on each range, synchronous "
           "closed with the compliance controller and a stamped nominal twist per step. "
           "Simulation and publishing: medians of each call (µs).", "",
           *_head("| control rate | mode | real-time factor | ms per step | simulation µs | "
                  "publishing µs | steps | goal |")]
    for r in t["rows"]:
        goal = (f"≥ 1: {_met(r['real_time_factor'] >= 1.0)}" if r["rate_hz"] == 1000 else "")
        out.append(f"| {r['rate_hz']} Hz | {r['mode']} | {_f(r['real_time_factor'])} | "
                   f"{_f(r['ms_per_step'], 3)} | {_f(r['simulation_us'], 0)} | "
                   f"{_f(r['publishing_us'], 0)} | {r['steps']} | {goal} |")
    return out


def _sensing(t: dict) -> list:
    goals = {"plane": t["goals"]["plane_wall_s"], "edge": t["goals"]["edge_wall_s"]}
    out = ["The same goal (the default scene's box, hypotheses 1 cm and 3 deg off, one "
           "seed): wall and simulated time (median (p95), n) and ms per simulated step "
           "(over ROS: its median over the floor's, without ROS, of the same run); one "
           "process and three processes on the EventsExecutor.", "",
           *_head("| feature | where | wall s | simulated s | ms per step | succeeded | goal |")]
    for r in t["timing"]:
        goal = []
        if r["where"] == "without ROS":
            floor = t["goals"]["floor_ms"]
            goal.append(f"< {floor:g} ms per step: "
                        f"{_met(r['ms_per_step']['median'] < floor)}")
        else:
            limit = t["goals"]["over_floor"][r["where"]]
            goal.append(f"≤ {limit:g}x the floor: {_met(r['over_floor'] <= limit)}")
        if r["where"] == "one process" and r["kind"] in goals:
            goal.append(f"< {goals[r['kind']]:g} s: "
                        f"{_met(r['wall_s']['median'] < goals[r['kind']])}")
        ratio = "" if r["where"] == "without ROS" else f" ({r['over_floor']:.1f}x)"
        out.append(f"| {r['kind']} | {r['where']} | {_dist(r['wall_s'])} | "
                   f"{_dist(r['sim_s'], 1)} | {_dist(r['ms_per_step'], 3)}{ratio} | "
                   f"{r['ok']}/{r['n']} | {'; '.join(goal)} |")
    floors = [r["ms_per_step"]["median"] for r in t["timing"] if r["where"] == "without ROS"]
    floor = sorted(floors)[len(floors) // 2]
    out += ["", "The same messages with no work behind them (benchmarks/message_floor.py: "
            "stand-ins of the three nodes with their topics, types and subscriptions, "
            "answering each other in the synchronous loop's order): what rclpy takes of a "
            "step here, which no faster simulation, law or sequencer takes away. The floor "
            "plus it against the ratio goal:", "",
            *_head("| where | messages only, ms per step | steps | floor + messages "
                   "| over the floor | goal |")]
    for where, m in t.get("messages_only", {}).items():
        limit = t["goals"]["over_floor"][where]
        least = (floor + m["ms_per_step"]) / floor
        out.append(f"| {where} | {m['ms_per_step']:.3f} | {m['steps']} | "
                   f"{floor + m['ms_per_step']:.3f} | {least:.1f}x | ≤ {limit:g}x: "
                   f"{'within reach' if least <= limit else 'out of reach with rclpy'} |")
    out += _core(t, floor)
    out += ["", "Monte Carlo without ROS (random box poses, hypotheses 1 cm and 3 deg off in "
            "random directions, a new simulator seed each): mean NEES of the bound "
            "components against the chi-square 95 % bounds for that many trials; errors "
            "(rms) beside the predicted standard deviations (rms).", "",
            *_head("| feature | trials | sensed | mean NEES (dof) | 95 % bounds | position "
                   "rms mm | angle rms mrad | predicted std (rms) | contacts | failures | "
                   "wall s | goal |")]
    for name, s in t["monte_carlo"].items():
        bounds = s["nees_bounds_95"]
        inside = bounds is not None and bounds[0] <= s["mean_nees"] <= bounds[1]
        std = ", ".join(_f(v, 2, 1e3) for v in (s["rms_std"] or []))
        fails = ", ".join(f"{k}: {v}" for k, v in s["failures_by_cause"].items()) or "none"
        out.append(f"| {name} | {s['trials']} | {s['sensed']} | {_f(s['mean_nees'])} "
                   f"({s['dof']}) | {_f(bounds[0]) if bounds else '—'}–"
                   f"{_f(bounds[1]) if bounds else '—'} | {_f(s['position_rms_mm'])} | "
                   f"{_f(s['angle_rms_mrad'])} | {std} (mm, mrad) | {s['contacts']} | "
                   f"{fails} | {_dist(s['wall'])} | NEES inside: {_met(inside)}; "
                   f"≥ 200 trials: {_met(s['trials'] >= 200)} |")
    return out


def _stability(t: dict) -> list:
    out = ["Signed gains (the stable ones are negative in this cell: docs/control.md). "
           "Predicted: from the paper's Table 1 models, from the plant identified on the "
           "simulated cell (least squares, the paper's method, and output error), and the "
           "plant as the simulator builds it; observed: closed-loop runs, the gain bisected "
           "between converging and diverging, from a large and a small setpoint step.", "",
           *_head("| location | gain | Table 1 | identified LS | identified OE | as built | "
                  "observed (large step) | observed (small step) | goal |")]
    for r in t["rows"]:
        met = t["met"][f"{r['location']}_{r['gain']}"]
        out.append(f"| {r['location']} | {r['gain']} | {_f(r['table_1'], 4)} | "
                   f"{_f(r['least_squares'], 4)} | {_f(r['output_error'], 4)} | "
                   f"{_f(r['as_built'], 4)} | {_f(r['observed_large'][0], 4)} to "
                   f"{_f(r['observed_large'][1], 4)} | {_f(r['observed_small'][0], 4)} to "
                   f"{_f(r['observed_small'][1], 4)} | "
                   f"{_f(r['observed_over_as_built'])} x as built: {_met(met)} |")
    out += ["", f"The paper's own limits (far): c1 {t['paper_c_far']['c1']}, c2 "
            f"{t['paper_c_far']['c2']} (its plant's sign convention). Goal: "
            f"{t['goals']['observed_over_as_built']}."]
    return out


def _recognition(t: dict) -> list:
    out = ["Cost against library size and sensed features (some spurious): one core, "
           "median (p95) over the trials.", "",
           *_head("| models | features | spurious | trials | seconds | nodes expanded | "
                  "true top |")]
    for r in t["cost"]:
        out.append(f"| {r['models']} | {r['features']} | {r['spurious']} | {r['trials']} | "
                   f"{_f(r['seconds_median'], 4)} ({_f(r['seconds_p95'], 4)}) | "
                   f"{_f(r['nodes_median'], 0)} ({_f(r['nodes_p95'], 0)}) | "
                   f"{_f(r['top_rate'])} |")
    r = t["rates"]
    g = t["goals"]
    out += ["", f"Over {r['cases']} synthetic cases (a random model of models.yaml at a "
            "random pose, 1 to all of its faces but the base, up to one spurious plane):", "",
            *_head("| figure | value | goal |"),
            f"| true model top | {_f(r['top_rate'], 3)} | |",
            f"| top, with every face but the base ({r['cases_with_every_face_but_the_base']}"
            f" cases) | {_f(r['top_rate_with_every_face_but_the_base'], 3)} | ≥ "
            f"{g['top_rate_with_every_face']}: {_met(t['met']['top_rate_with_every_face'])} |",
            f"| true model survives | {_f(r['survival_rate'], 3)} | |",
            f"| top located within 3 sigma | {_f(r['located_within_3_sigma'], 3)} | ≥ "
            f"{g['located_within_3_sigma']}: {_met(t['met']['located_within_3_sigma'])} |",
            f"| mean NEES of the tops located (6 dof) | "
            f"{_f(r['mean_nees_of_the_tops_within'])} (95 % bounds "
            f"{_f(r['nees_bounds_95'][0])}–{_f(r['nees_bounds_95'][1])}) | |"]
    h = t["held_out"]
    out += ["", "Held-out cases of each model of models.yaml without the footprint (every "
            "face but the base and three edges, a spurious plane in every other case, the "
            "table's height), through the recognize command's code path: one core, median "
            "(largest) over the seeds.", "",
            *_head("| model | features | cases | seconds | nodes expanded | true top | "
                   "within 3 sigma |")]
    for r in h["rows"]:
        out.append(f"| {r['model']} | {r['features']} | {r['cases']} | "
                   f"{_f(r['seconds_median'], 3)} ({_f(r['seconds_max'], 3)}) | "
                   f"{_f(r['nodes_median'], 0)} ({r['nodes_max']}) | {_f(r['top_rate'])} | "
                   f"{_f(r['within_rate'])} |")
    m = h["hundred"]
    out += ["", f"Each model's median under {h['goals']['held_out_seconds']:g} s: "
            f"{_met(h['met']['held_out_under_1_s'])}. {m['models']} models, "
            f"{m['features']} features ({m['spurious']} spurious), no footprint, "
            f"{m['trials']} trials: median {_f(m['seconds_median'], 3)} s (p95 "
            f"{_f(m['seconds_p95'], 3)}, largest {_f(m['seconds_max'], 3)}), nodes median "
            f"{_f(m['nodes_median'], 0)} (largest {m['nodes_max']}), true model top "
            f"{_f(m['top_rate'])}; median under {h['goals']['hundred_models_seconds']:g} s: "
            f"{_met(h['met']['hundred_models_under_1_s'])}."]
    if "decision" in t:
        d = t["decision"]
        g, met = d["goals"], d["met"]
        out += ["", "Decisions of active recognition (benchmarks/decision_benchmark.py: "
                "recognitions answered by the sensing oracle, one core, medians and "
                "largest): the hypotheses from the footprint and the first choice, each "
                "later decision (the goal's end taken as evidence, then the choice), "
                "against the library's size (models.yaml and scaled variants) and on "
                "look-alikes of one footprint (every model a hypothesis, in two places).",
                "", *_head("| library | models | first decision, forming included | later "
                           "decisions | hypotheses left (median) | targets made once |")]
        for r in d["rows"]:
            f, later = r["first_with_forming_s"], r["later_decision_s"]
            late = ("–" if later["n"] == 0 else
                    f"{1e3 * later['median']:.0f} ms ({1e3 * later['max']:.0f})")
            out.append(f"| {r['library']} | {r['models']} | {1e3 * f['median']:.0f} ms "
                       f"({1e3 * f['max']:.0f}) | {late} | "
                       f"{_f(r['hypotheses_left']['median'], 0)} | "
                       f"{_f(r['sensable_s'], 2)} s |")
        out += ["", f"First decision with the project's library under "
                f"{1e3 * g['first_decision_s']:.0f} ms: {_met(met['first_decision_s'])}; "
                f"with 100 models under {g['first_decision_100_models_s']:g} s: "
                f"{_met(met['first_decision_100_models_s'])}; every later decision's "
                f"median under {1e3 * g['later_decision_s']:.0f} ms: "
                f"{_met(met['later_decision_s'])}."]
    return out


#: The active-recognition table's libraries, in words.
LIBRARIES = {"lookalikes": "The ten look-alikes (april_description's lookalikes.yaml: one "
                           "footprint for all)",
             "confusable": "The four confusable models of models.yaml "
                           "(april_bringup.active.CONFUSABLE), the library's nine "
                           "recognized"}


def _interval(d: dict, key: str, digits: int = 2) -> str:
    """``mean [low, high]`` of a study summary's figure (april_bringup.study)."""
    if not d or d.get(key) is None:
        return "—"
    if d.get("low") is None:
        return _f(d[key], digits)
    return f"{_f(d[key], digits)} [{_f(d['low'], digits)}, {_f(d['high'], digits)}]"


def _percent(value) -> str:
    return "—" if value is None else f"{100 * value:.0f} %"


def _active(t: dict) -> list:
    out = ["Without ROS (april_bringup.trials.recognition_trial: april_bringup.active."
           "recognize_offline, the runner the Recognize server drives, on the simulated "
           "cell): each way of choosing the next feature on the same placements, each model "
           "placed at random in the demo's region at any yaw. Goals are the sensing goals "
           "sent; right, the true model recognized and located within 3 sigma. Means with "
           "their 95 % Student-t intervals, rates with their 95 % Wilson score intervals "
           "(april_bringup.study.summarize)."]
    met, goals = t["met"], t["goals"]
    for library, lib in t["libraries"].items():
        title = LIBRARIES.get(library, library)
        each = lib["placements"]
        out += ["", f"{title}, {each} placement{'s' if each != 1 else ''} of each:", "",
                *_head("| choice | recognitions | goals | right rate | simulated s | "
                       "wall s | contacts |")]
        for s in lib["summary"]:
            out.append(f"| {s['choice']} | {s['n']} | {_interval(s['goals'], 'mean')} | "
                       f"{_interval(s['right'], 'rate', 3)} | "
                       f"{_interval(s['sim_time'], 'mean', 0)} | "
                       f"{_interval(s['wall_time'], 'mean', 1)} | {s['contacts']} |")
        choices = [s["choice"] for s in lib["summary"]]
        out += ["", *_head("| model | " + " | ".join(f"{c}: right of n, mean goals"
                                                     for c in choices) + " |")]
        for model, by in lib["by_model"].items():
            cells = " | ".join(f"{by[c]['right']} of {by[c]['n']}, {_f(by[c]['goals'], 1)}"
                               for c in choices)
            out.append(f"| {model} | {cells} |")
        g, fewer = goals[library], lib["fewer_goals_than"]
        text = (f"Goals, information-driven against fixed order: {_percent(fewer['fixed'])} "
                f"fewer (goal: ")
        text += (f"≥ {_percent(g['fewer_goals_than_fixed'])}" if g["fewer_goals_than_fixed"]
                 else "fewer")
        text += (f": {_met(met[f'{library}: fewer goals than fixed'])}); against random: "
                 f"{_percent(fewer['random'])} fewer (goal: fewer: "
                 f"{_met(met[f'{library}: fewer goals than random'])})")
        if "right_rate" in g:
            rates = {s["choice"]: s["right"]["rate"] for s in lib["summary"]}
            text += (f"; the right rate ≥ {g['right_rate']} for each: " + ", ".join(
                f"{c} {_f(rates[c], 3)} ({_met(met[f'{library}: right rate {c}'])})"
                for c in choices))
        out += ["", text + "."]
    contacts = sum(r["contacts"] for r in t["rows"])
    out += ["", f"Contacts over the {len(t['rows'])} recognitions: {contacts} (goal "
                f"{goals['contacts']}: {_met(met['no contact'])})."]
    return out


def _scenes(t: dict) -> list:
    s, a, g, met = t["summary"], t["alone"], t["goals"], t["met"]
    merged = s["merged_right"]
    return [
        "Without ROS (april_bringup.trials.scene_trial: april_bringup.active."
        "recognize_scene_offline, the loop the RecognizeScene server drives, on the "
        "simulated cell): random scenes of three objects of models.yaml (april_bringup's "
        "three_objects study scene: each next object 3 to 6 cm from one before it, the "
        "first two touching in a third of the scenes), one row per true object; and each "
        "object alone on the same table from the same seed.", "",
        *_head("| | scenes | objects | right rate | goals a scene | contacts |"),
        f"| the scenes | {s['scenes']} | {s['n']} | {_interval(s['right'], 'rate', 3)} | "
        f"{_interval(s['scene_goals'], 'mean')} | "
        f"{t['contacts']} |",
        f"| each object alone | — | {a['n']} | {_interval(a['right'], 'rate', 3)} | "
        f"{_interval(a['goals'], 'mean')} an object | {a['contacts']} |", "",
        f"Every object right (model, within 3 sigma): {_f(s['right']['rate'], 3)} (goal ≥ "
        f"{g['right_rate']}: {_met(met['right rate'])}); the objects the vision saw merged "
        f"in a blob, split right: {_f(merged['rate'], 3)} of {merged['n']} (goal ≥ "
        f"{g['merged_right_rate']}: {_met(met['merged pairs split right'])}); the scene's "
        f"goals over its objects' goals each alone: {_f(t['goals_against_alone'], 2)} of "
        f"the means, {_interval(t['per_scene_ratio'], 'mean')} a scene (goal: fewer, "
        f"< 1: {_met(met['fewer goals than each alone'])}); contacts: goal 0: "
        f"{_met(met['no contact'])}."]


def _recognitions(t: dict) -> list:
    s = t["summary"]
    causes = ", ".join(f"{k} {v}" for k, v in sorted(t["halt_causes"].items())) or "none"
    wrong = {}
    for r in t["not_right"]:
        key = r["message"].split(":")[0]
        wrong[key] = wrong.get(key, 0) + 1
    return [
        f"{t['n']} recognitions on the simulated cell, each of one object of models.yaml "
        "drawn per seed at a random place and yaw (april_bringup's any_object study scene, "
        f"seeds 0 to {t['n'] - 1}, the information choice), {t['sim_time'] / 3600:.1f} h "
        f"simulated in {t['wall_time'] / 3600:.1f} h of trial time.", "",
        f"Contacts: {t['contacts']} (goal 0: {_met(t['met']['no contact'])}). Halts (a "
        f"goal that ended the recognition): {t['halts']}, by cause: {causes}. Right (model, "
        f"within 3 sigma): {_interval(s['right'], 'rate', 3)}, in "
        f"{_interval(s['goals'], 'mean')} goals; the others ended: "
        + (", ".join(f"{k} ({v})" for k, v in sorted(wrong.items(), key=lambda kv: -kv[1]))
           or "none") + "."]


def _faults(t: dict) -> list:
    f, d, met = t["fuzz"], t["controller_death"], t["met"]
    by = "; ".join(f"{a}: {v['named']} of {v['goals']}" for a, v in f["by_action"].items())
    return [*_fuzzed(t, f, met, by), "", *_process_faults(t, d, met), "",
            *_offline_faults(t, met)]


def _fuzzed(t: dict, f: dict, met: dict, by: str) -> list:
    return [
        f"Malformed goals over ROS (seed {f['seed']}: NaN and infinite fields, covariances "
        "not positive semi-definite or asymmetric, unknown kinds, quaternions off unit "
        "norm, negative lengths and timeouts, standoffs and openings out of range, frames "
        "beyond the robot's reach, priors half given, more footprints than a scene takes): "
        f"{f['named']} of {f['goals']} refused with their field named ({by}), in "
        f"{f['seconds']:.0f} s; a good sensing goal after them: "
        f"{'served' if f['good_goal_after'] else 'NOT served'} ({f['good_goal_message']}); "
        f"every node still spinning: {'yes' if f['spinning'] else 'NO'} (goal: all: "
        f"{_met(met['every malformed goal refused naming its field'])})."]


def _process_faults(t: dict, d: dict, met: dict) -> list:
    out = [
        "Faults of the processes (the simulator, the controller, the sensing server and, "
        "for a recognition, the Recognize server each in a process; random box "
        "placements; the robot stopped: its applied twist under 1 mm/s from then on):", "",
        f"- The compliance controller killed (SIGKILL) during a plane goal's guarded "
        f"approach, {d['runs']} runs: the robot stopped in {d['stopped']}, at most "
        f"{_f(d['stop_sim_s_max'], 2)} s simulated after the kill (goal ≤ "
        f"{t['goals']['stop_sim_s']}: "
        f"{_met(met['the robot stopped within 0.25 s after the controller died'])}), "
        f"{_f(d['stop_wall_s_max'], 2)} s of wall time; goals aborted naming the controller: "
        f"{d['aborted_naming_the_controller']}, the next goal served once a controller was "
        f"back: {d['next_goal_served']} "
        f"({_met(met['every goal aborted naming the controller, the next served'])}); "
        f"runs that could not be set up: {d['errors']}; contacts: {d['contacts']}."]
    stall, sensing = t.get("driver_stall"), t.get("sensing_death")
    if stall is None or sensing is None:          # results of a bench before them
        return [*out, "- The driver's stall and the sensing server's death: not measured "
                      "in this run."]
    stall_met = met["every goal through the driver's stall succeeded, the next served"]
    sensing_met = met["every recognition aborted naming the silent sensing server, the robot "
                      "stopped, the next served"]
    gaps = [r["stall_wall_gap_s"] for r in stall["rows"] if r.get("stall_wall_gap_s")]
    sims = [r["stall_sim_s"] for r in stall["rows"] if r.get("stall_sim_s") is not None]
    gap, gap_sim = max(gaps, default=None), max(sims, default=None)
    return [
        *out,
        f"- The simulator's process stopped (SIGSTOP) 0.5 s during the approach, "
        f"{stall['runs']} runs: goals succeeded {stall['succeeded']}, the next served "
        f"{stall['next_goal_served']} "
        f"({_met(stall_met)}); the longest gap between robot statuses {_f(gap, 2)} s of "
        f"wall time, over which simulated time moved at most {_f(gap_sim, 3)} s "
        "(the simulator is the robot: stalled, it moves nothing); runs that could not be "
        f"set up: {stall['errors']}; contacts: {stall['contacts']}.",
        f"- The sensing server killed (SIGKILL) while a Recognize goal's sensing goal moved "
        f"the robot, {sensing['runs']} runs: the robot stopped in {sensing['stopped']}, at "
        f"most {_f(sensing['stop_sim_s_max'], 2)} s simulated and "
        f"{_f(sensing['stop_wall_s_max'], 2)} s of wall time after the kill (its nominal "
        "twist stale); recognitions aborted naming the silent sensing server: "
        f"{sensing['aborted_naming_the_sensing_server']}, at most "
        f"{_f(sensing['abort_wall_s_max'], 1)} s of wall time after the kill; the next "
        f"recognition served once a sensing server was back: "
        f"{sensing['next_goal_served']} ({_met(sensing_met)}); runs that could not be set "
        f"up: {sensing['errors']}; contacts: "
        f"{sensing['contacts']}."]


def _offline_faults(t: dict, met: dict) -> list:
    without = t["offline"].get("without", {})
    return [
        *_head("| fault put in (ROS-free loop) | runs | right | aborted naming it | the "
               "others ended | right without it | lost to it | longest moving on after "
               "it (s) | contacts |"),
        *[f"| {kind}: {v['what']} | {v['runs']} | {v['right']} | {v.get('named', 0)} | "
          + (", ".join(f"{k} ({n})" for k, n in sorted(v["not_right"].items(),
                                                      key=lambda kv: -kv[1])) or "—")
          + f" | {v.get('right_without', '—')} | {v.get('lost', '—')} | "
          f"{_f(v['moved_on_s_max'], 2)} | {v['contacts']} |"
          for kind, v in t["offline"]["faults"].items()], "",
        "(\"The others ended\" counts every run not right, the named aborts among them; "
        "\"right without it\", of the same placements run without the fault; \"lost to "
        "it\", the runs neither right nor naming the fault whose placement ends right "
        "without it.)",
        "",
        *[f"Without a fault ({kind}): {v['runs']} runs, {v['right']} right, "
          f"{v['contacts']} contacts." for kind, v in without.items()],
        *([""] if without else []),
        f"Contacts in the campaign: goal 0: {_met(met['no contact'])}. Every fault put in "
        f"ends right or in a named abort: "
        f"{_met(met['every put-in fault ends right or in a named abort'])}."]


def _safety(t: dict) -> list:
    return [f"Over {t['trials']} trials behind these tables (the sensing Monte Carlo's "
            f"goals, the active recognitions, the scenes and their objects alone, the "
            f"randomized recognitions): "
            f"{t['contacts']} contacts (goal 0: "
            f"{_met(t['met']['no_contact'])}), {t['halts']} halts (goal 0: "
            f"{_met(t['met']['no_halt'])})."]


SECTIONS = (("control", "Control loop", _control), ("simulator", "Simulator", _simulator),
            ("sensing", "Sensing", _sensing), ("stability", "Stability", _stability),
            ("recognition", "Recognition", _recognition),
            ("active_recognition", "Active recognition", _active),
            ("scenes", "Several objects", _scenes),
            ("recognitions", "Randomized recognitions", _recognitions),
            ("faults", "Faults", _faults),
            ("safety", "Safety", _safety))


def markdown(results: dict) -> str:
    m = results["machine"]
    lines = ["# Benchmarks", "",
             f"Written by `{results['command']}` (benchmarks/bench.py) on {m['date']}, commit "
             f"{m['commit']}, in {results['total_seconds'] / 60:.1f} min: {m['cpu']}, "
             f"{m['cores']} cores, Python {m['python']}, rclpy {m['rclpy']}, pybullet "
             f"{m['pybullet']}, numpy {m['numpy']} ({m['system']}). The trials ran on a "
             f"{results['trials_on']}. The machines are shared: every figure is a "
             "distribution or a ratio taken in the same run. The figures, and every trial "
             "behind the tables, are in benchmarks/results.json.", ""]
    sizes, asked = results["sizes"], results["asked"]
    short = [f"{k} {sizes[k]:g} of {v:g}" for k, v in asked.items() if sizes[k] < v]
    if short:
        lines += [f"This run used smaller n than the goals ask ({'; '.join(short)}): "
                  "`make bench` keeps to 20 minutes on this 2-core machine; `BENCH_ARGS="
                  "\"--asked --scheduler tcp://HOST:PORT\"` runs them at the n asked, on a "
                  "Dask cluster.", ""]
    titles = {key: title for key, title, _ in SECTIONS}
    for key, again in results.get("remeasured", {}).items():
        lines += [f"The {titles.get(key, key).lower()} table was measured again later, "
                  f"alone (`{again['command']}`), on {again['date']}, commit "
                  f"{again['commit']}, at the {'quick' if again['quick'] else 'full'} n, "
                  f"its trials on a {again['trials_on']}; the safety table counts its trials "
                  "with the others'.", ""]
    tables = results["tables"]
    for key, title, render in SECTIONS:
        lines += [f"## {title}", ""]
        if key not in tables:
            lines += ["Not run in this bench (`--tables`).", ""]
            continue
        t = tables[key]
        if "error" in t:
            lines += [f"**Failed in this run**: {t['error']}", ""]
            continue
        lines += render(t)
        seconds = results["seconds"].get(key)
        lines += ["", f"Rerun: `{t['command']}`" + (f" ({seconds:.0f} s here)."
                                                   if seconds else "."), ""]
    return "\n".join(lines) + "\n"
