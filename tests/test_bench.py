"""`make bench` (benchmarks/bench.py): its results keep every table's keys, its trials give
the same figures on a Dask cluster as on the local pool, and its report says where a goal
is missed."""

import json
import sys
from pathlib import Path

import pytest

from april_description.models import load_models

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))

import bench  # noqa: E402
import bench_report  # noqa: E402
import message_floor  # noqa: E402
import recognition_benchmark  # noqa: E402

RESULTS = BENCHMARKS / "results.json"


def test_every_table_has_its_keys_in_the_results_of_the_last_bench():
    """benchmarks/results.json, written by the last `make bench`, has every table the
    bench runs with the keys its report reads: a table dropped or renamed fails here."""
    assert set(bench.TABLE_KEYS) == set(bench.TABLES) | {"safety"}
    results = json.loads(RESULTS.read_text())
    assert {"machine", "sizes", "tables", "seconds", "command", "total_seconds"} <= set(results)
    assert {"cpu", "cores", "python", "rclpy", "pybullet", "date", "commit"} <= set(
        results["machine"])
    for table, keys in bench.TABLE_KEYS.items():
        assert table in results["tables"], f"results.json has no table {table!r}"
        missing = set(keys) - set(results["tables"][table])
        assert not missing, f"table {table!r} lacks {sorted(missing)}"
        assert all(isinstance(v, bool) for v in results["tables"][table]["met"].values())


def test_the_report_of_the_last_results_renders_every_table_and_names_misses():
    """docs/benchmarks.md is rendered from results.json: every section, its rerun command,
    and a goal missed said as missed (the results carry at least one: the floor)."""
    results = json.loads(RESULTS.read_text())
    text = bench_report.markdown(results)
    for _, title, _ in bench_report.SECTIONS:
        assert f"## {title}" in text
    assert text.count("Rerun: `") == len(bench_report.SECTIONS)
    missed = sum(not v for t in results["tables"].values() for v in t["met"].values())
    assert (text.count("**missed**") > 0) == (missed > 0)
    docs = Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md"
    assert docs.read_text() == text, "docs/benchmarks.md is not the report of results.json"


@pytest.mark.slow
def test_trials_on_a_local_dask_cluster_give_the_figures_of_this_process():
    """The recognition rates of four seeded cases, through the concurrent.futures interface
    of a Dask LocalCluster on loopback (its scheduler and worker in this process) and here,
    one after the other: the same figures. Waits are bounded: a worker that never comes
    fails the test, it does not hang it."""
    from distributed import Client, LocalCluster

    seeds = range(4)
    local = [recognition_benchmark.rates_case(seed) for seed in seeds]
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp://",
                      host="127.0.0.1", dashboard_address=None) as cluster, \
            Client(cluster) as client:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        client.wait_for_workers(1, timeout=30)
        remote = bench.Context(True, client.get_executor(), "dask").map(
            recognition_benchmark.rates_case, seeds)
    assert remote == local
    assert recognition_benchmark.summarise_rates(remote) == \
        recognition_benchmark.summarise_rates(local)


def test_a_rate_search_holds_the_highest_rate_that_passes_its_probe_and_its_hold(monkeypatch):
    """control_latency.search_rate, the one search of the bench and of `control_latency.py
    rate`: rates highest first, each probed; the first that passes its probe is held for
    the whole time, and if that misses the next lower one is held without a probe; at most
    two holds, then no rate is held. One setup for the whole search, closed at its end."""
    import control_latency

    calls = []

    def fake_rate(setup, hz, seconds, misses_at=(1000, 500, (200, 60.0))):
        calls.append((hz, seconds))
        missed = 1 if hz in misses_at or (hz, seconds) in misses_at else 0
        return {"hz": hz, "missed": missed, "n": int(hz * seconds)}

    class NoSetup:
        made = closed = 0

        def __init__(self, *args):
            NoSetup.made += 1

        def close(self):
            NoSetup.closed += 1

    monkeypatch.setattr(control_latency, "measure_rate", fake_rate)
    monkeypatch.setattr(control_latency, "Setup", NoSetup)
    lines = []
    held, tried = control_latency.search_rate(False, "events", 0, False, 3.0, 60.0,
                                              report=lines.append)
    assert held == 100 and NoSetup.made == NoSetup.closed == 1
    assert calls == [(1000, 3.0), (500, 3.0), (200, 3.0), (200, 60.0), (100, 60.0)]
    assert [(t["hz"], t["missed"], t["seconds"]) for t in tried] == [
        (1000, 1, 3.0), (500, 1, 3.0), (200, 0, 3.0), (200, 1, 60.0), (100, 0, 60.0)]
    assert len(lines) == 5 and lines[-1].endswith("100 Hz: 0 missed of 6000 over 60 s")
    calls.clear()
    monkeypatch.setattr(control_latency, "measure_rate",
                        lambda setup, hz, seconds: fake_rate(setup, hz, seconds, (
                            1000, (500, 60.0), (200, 60.0))))
    held, tried = control_latency.search_rate(False, "events", 0, False, 3.0, 60.0)
    assert held is None and calls[-2:] == [(500, 60.0), (200, 60.0)] and len(tried) == 4
    assert NoSetup.closed == 2
    calls.clear()
    held, _ = control_latency.search_rate(False, "events", 0, False, 3.0, 60.0, rates=(1000,))
    assert held is None and calls == [(1000, 3.0)]


def test_a_stamp_is_complete_once_all_its_parts_came_whatever_their_order():
    """message_floor.Gather: complete once per stamp, on its last part, stamps apart."""
    gather = message_floor.Gather(("a", "b", "c"))
    assert [gather.add(1, "b"), gather.add(2, "a"), gather.add(1, "a"), gather.add(1, "b")] \
        == [False, False, False, False]
    assert gather.add(1, "c") and not gather.pending.get(1)
    assert not gather.add(2, "b") and gather.add(2, "c")


@pytest.mark.parametrize("where", ["one process", "three processes"])
def test_the_message_floor_steps_only_when_both_stand_ins_answer(where):
    """The driver stand-in makes a step only on the nominal twist and the correction of
    the last: 60 steps made means the sensing and controller stand-ins answered 60 times
    (a missing answer would stop it: ok False); ms per step from the steps' times."""
    from domain_coordinator import domain_id

    run = {"one process": message_floor.one_process,
           "three processes": message_floor.three_processes}[where]
    with domain_id() as domain:
        r = run(60, "events", domain)
    assert r["ok"] and r["steps"] == 60
    assert 0.0 < r["ms_per_step"] < 1000.0


def test_the_rate_pacer_counts_a_correction_later_than_a_period_or_none_as_missed():
    """control_latency.RatePacer: samples sent at each tick, up to its count (then the run
    is finished); one answered within a period is held, one a period and a bit late or
    never answered is missed."""
    import threading

    import control_latency

    class FakeDriver:
        def __init__(self):
            self.lock, self.sent, self.answered = threading.Lock(), {}, {}

        def send(self, k):
            self.sent[k] = 10.0 * k          # sent at 10 s a sample, stamped k
            return k

    driver = FakeDriver()
    pacer = control_latency.RatePacer(driver, 100, 4)       # a period of 10 ms
    for _ in range(5):
        pacer.tick()
    assert pacer.sent == 4 and pacer.stamps == [0, 1, 2, 3] and pacer.finished.is_set()
    driver.answered = {0: 0.0099, 1: 10.0101, 3: 30.0}      # 2 never answered
    assert pacer.missed_count() == 2
    driver.answered[2] = 20.01                              # exactly a period: held
    assert pacer.missed_count() == 1


def test_the_machines_wakeups_are_counted_from_their_deadlines():
    """control_latency.wakeups: one tick a period, never early (absolute deadlines), and
    the counts of late ones nested (later than 2 ms is later than 1 ms)."""
    import control_latency

    r = control_latency.wakeups(1000, 0.05)
    assert r["n"] == 50 and r["hz"] == 1000
    assert 0.0 <= r["median_ms"] <= r["p99_ms"] <= r["p999_ms"] <= r["max_ms"]
    late = r["late"]
    assert list(late) == ["0.5", "1", "2"] and late["0.5"] >= late["1"] >= late["2"] >= 0


def test_timed_calls_sum_each_labels_calls_and_put_the_methods_back():
    """closed_loop.timed_calls: the run's result, the wall time of every call summed by
    label (a call that sleeps 10 ms twice: about 20 ms), and the class as it was after."""
    import time

    import closed_loop

    class Worker:
        def slow(self):
            time.sleep(0.01)
            return "slow"

        def quick(self):
            return "quick"

    original = Worker.slow
    worker = Worker()
    result, spent = closed_loop.timed_calls(
        ((Worker, "slow", "s"), (Worker, "quick", "q")),
        lambda: [worker.slow(), worker.slow(), worker.quick()])
    assert result == ["slow", "slow", "quick"]
    assert 0.02 <= spent["s"] < 0.2 and 0.0 <= spent["q"] < spent["s"]
    assert Worker.slow is original


def test_the_read_costs_cover_each_message_of_a_step_and_the_nine_it_replaced():
    """message_floor.read_costs: every message a step sends, serialized and read back
    (positive times, its size in bytes), and the nine the sensing server read before."""
    costs = message_floor.read_costs(repeats=5)
    assert set(costs) == {"RangeSample", "DriverState", "Range", "JointState",
                          "PoseWithCovarianceStamped", "RobotStatus", "Clock",
                          "the nine (six Range, joints, pose, status), read"}
    for name, (written, read, size) in costs.items():
        assert read > 0
        if not name.startswith("the nine"):
            assert written > 0 and size > 0
    assert costs["RangeSample"][2] < costs["DriverState"][2]      # it holds a RangeSample


def test_the_local_pool_spawns_its_workers():
    """A worker forked after rclpy's and DDS's threads started can inherit a lock one of
    them held: the bench's local pool (april_bringup.trials') spawns them (none is started
    here)."""
    pool = bench.local_pool(2)
    try:
        assert pool._mp_context.get_start_method() == "spawn"
        assert pool._max_workers == 2
    finally:
        pool.shutdown()


def test_the_decision_benchmark_times_each_decision_of_a_recognition(tmp_path):
    """One oracle-answered recognition on three look-alikes of one footprint: the first
    decision and each later one timed, with the hypotheses they were taken among (three
    at first: three heights, a box's half turn being itself), and the table says them in
    ms."""
    import decision_benchmark

    path = decision_benchmark.heights_file(3, tmp_path)
    assert len(load_models(path).models) == 3
    row = decision_benchmark.library_case("three", path, 1, seed=4)
    assert row["models"] == 3 and row["first_decision_s"]["n"] == 1
    assert 0.0 < row["first_decision_s"]["median"] <= row["first_with_forming_s"]["median"]
    assert row["hypotheses_left"]["max"] == 3
    assert sum(b["n"] for b in row["by_hypotheses"]) == 1 + row["later_decision_s"]["n"]
    lines = decision_benchmark.table([row]).splitlines()
    assert lines[2].startswith("| three | 3 | ") and " ms |" in lines[2]


def test_the_active_table_places_each_model_alike_for_every_choice():
    """The active-recognition table's trials: n placements of each model of both
    libraries (the ten look-alikes, the four confusable models), each drawn from a seed
    of its own and recognized with each choice on that very placement, on the simulator,
    from the library's own text."""
    from april_bringup.active import CONFUSABLE
    from april_recognition.choice import CHOICES

    libraries = bench.active_trials(2)
    assert set(libraries) == {"lookalikes", "confusable"}
    names, work = libraries["confusable"]
    assert names == CONFUSABLE and len(work) == 2 * len(CONFUSABLE) * len(CHOICES)
    names, work = libraries["lookalikes"]
    assert len(names) == 10 and len(work) == 2 * 10 * len(CHOICES)
    assert all(not t.oracle and t.models and t.label == "lookalikes" for t in work)
    by_seed = {}
    for t in work:
        by_seed.setdefault(t.seed, []).append(t)
    assert len(by_seed) == 20
    for same in by_seed.values():
        assert [t.choice for t in same] == list(CHOICES)
        assert all(t.scene == same[0].scene for t in same)
    assert {t.scene["objects"][0]["model"] for t in work} == set(names)


def test_a_merge_replaces_the_tables_run_and_counts_safety_again():
    """bench.merged: the tables run in place of theirs, the others and their seconds
    kept, the safety table counted over the merged trials, and the report says which
    table was measured again, when and how."""
    old = json.loads(RESULTS.read_text())
    rows = [{"contacts": 1, "halts": 0}, {"contacts": 0, "halts": 2}]
    new = {"machine": {**old["machine"], "date": "2030-01-01 00:00 UTC", "commit": "abc"},
           "quick": True, "sizes": {**old["sizes"], "placements": 1},
           "trials_on": "local process pool of 2", "seconds": {"active_recognition": 5.0},
           "tables": {"active_recognition": {**old["tables"]["active_recognition"],
                                             "rows": rows}}}
    out = bench.merged(old, new, ["active_recognition"], "python benchmarks/bench.py x")
    assert out["tables"]["sensing"] == old["tables"]["sensing"]
    assert out["tables"]["active_recognition"]["rows"] == rows
    assert out["seconds"]["active_recognition"] == 5.0
    assert out["seconds"]["sensing"] == old["seconds"]["sensing"]
    mc = old["tables"]["sensing"]["monte_carlo"]
    scenes = old["tables"]["scenes"]
    faults = old["tables"]["faults"]
    assert out["tables"]["safety"]["trials"] == (
        sum(s["trials"] for s in mc.values()) + 2
        + len({r["seed"] for r in scenes["rows"]}) + len(scenes["alone_rows"])
        + old["tables"]["recognitions"]["n"]
        + sum(faults[p]["runs"] for p in bench.PROCESS_FAULTS)
        + sum(f["runs"] for f in faults["offline"]["faults"].values())
        + sum(f["runs"] for f in faults["offline"].get("without", {}).values()))
    assert out["tables"]["safety"]["halts"] >= 2 and not out["tables"]["safety"]["met"][
        "no_halt"]
    again = out["remeasured"]["active_recognition"]
    assert again["quick"] and again["commit"] == "abc" and again["command"].endswith(" x")
    text = bench_report.markdown(out)
    assert ("The active recognition table was measured again later, alone (`python "
            "benchmarks/bench.py x`), on 2030-01-01 00:00 UTC, commit abc, at the quick n"
            ) in text


def test_a_footprint_fault_is_named_by_an_abort_that_blames_the_footprint_alone():
    """names_the_fault for the footprint off: an abort saying the footprint disagrees
    with the sensed features, or with the goals (the hypothesis it placed contradicted),
    names it; the same words in an answer, an abort blaming nothing, or a contradicted
    hypothesis of the footprint's null branch, do not; a sensor fault is named only by
    its own sensor."""
    import faults

    from april_recognition import wording

    def row(kind, message, recognized=False, sensor="lf"):
        return {"kind": kind, "message": message, "recognized": recognized,
                "sensor": sensor}

    features = "x; the vision's footprint disagrees with the sensed features: a gross error"
    goals = "x" + wording.contradicted("box", 6, 6, 1e-5, trusted=True)
    not_placed = "x" + wording.contradicted("box", 6, 6, 1e-5, trusted=False)
    for kind in ("footprint off 3 cm", "footprint off 3 cm, precision from the features"):
        assert faults.names_the_fault(row(kind, features))
        assert faults.names_the_fault(row(kind, goals))
        assert not faults.names_the_fault(row(kind, goals, recognized=True))
        assert not faults.names_the_fault(row(kind, "feature budget spent (6 goals): ..."))
        assert not faults.names_the_fault(row(kind, not_placed))
    assert faults.names_the_fault(row("stuck sensor", "sensor fault: lf is stuck at 0.05"))
    assert not faults.names_the_fault(row("stuck sensor", "sensor fault: rf is stuck at 0"))
    assert not faults.names_the_fault(row("object moved 1 cm", goals))
