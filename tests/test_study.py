"""The study command (april_bringup.study) and its scenes (april_bringup.placements): the
arguments, the statistics, the rows and summaries of a tiny study on the sensing oracle,
its table, and the one-line refusals of bad files. The study runs without ROS."""

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from file_tools import edited_copy

from april_bringup import study
from april_bringup.active import CONFUSABLE, one_object_scene
from april_bringup.placements import REGION, load_study_scene
from april_description import models as models_module
from april_description.config_file import ConfigError, share_file
from april_description.models import load_models
from april_sim import scene as scenes

DEFAULT_SCENE = share_file("april_sim", scenes.__file__, "config", "scenes", "default.yaml")
THREE = share_file("april_bringup", study.__file__, "config", "scenes", "three_objects.yaml")
LOOKALIKES_FILE = share_file("april_description", models_module.__file__, "config",
                             "lookalikes.yaml")
LOOKALIKES = load_models(LOOKALIKES_FILE)
ANY_OBJECT = study.resolve_scene("any_object")
TINY = ["--models", "lookalikes", "--scene", "any_object", "--seeds", "4:6",
        "--choice", "information", "--choice", "fixed", "--oracle"]


# -- the arguments ----------------------------------------------------------------------------

def test_seeds_are_a_half_open_range_or_one_seed():
    assert study.parse_seeds("0:3") == range(0, 3)
    assert study.parse_seeds("7") == range(7, 8)
    assert list(study.parse_seeds("10:12")) == [10, 11]


@pytest.mark.parametrize("text, why", [
    ("3:3", "B must be greater than A"), ("5:2", "B must be greater than A"),
    ("a:4", "is not A:B"), ("1:2:3", "is not A:B"), ("", "is not A:B"),
    ("1.5:3", "is not A:B"), ("-2:3", "seeds are >= 0")])
def test_bad_seeds_are_refused_saying_why(text, why):
    with pytest.raises(argparse.ArgumentTypeError, match=why):
        study.parse_seeds(text)


def test_a_bad_seeds_argument_ends_the_command_with_a_usage_line(capsys):
    """Through the command line: argparse's exit 2, the line naming --seeds."""
    with pytest.raises(SystemExit) as end:
        study.main(["--models", "lookalikes", "--scene", "any_object", "--seeds", "4:1",
                    "--choice", "fixed"])
    assert end.value.code == 2
    assert "argument --seeds: '4:1': B must be greater than A" in capsys.readouterr().err


def test_choices_keep_their_order_once_each_and_jobs_exclude_a_scheduler(capsys):
    options = study.parse(["--models", "m.yaml", "--scene", "a.yaml", "b.yaml", "--seeds",
                           "2", "--choice", "random", "--choice", "information",
                           "--choice", "random"])
    assert options.choice == ["random", "information"] and options.scene == ["a.yaml",
                                                                              "b.yaml"]
    assert options.jobs == 1 and options.scheduler is None and not options.oracle
    for bad in (["--jobs", "0"], ["--jobs", "2", "--scheduler", "tcp://127.0.0.1:1"],
                ["--choice", "greedy"]):
        with pytest.raises(SystemExit):
            study.parse(["--models", "m", "--scene", "s", "--seeds", "1", "--choice",
                         "fixed", *bad])
    assert "not allowed with argument" in capsys.readouterr().err


def test_the_precision_asked_is_judged_as_the_study_says_in_every_trial(monkeypatch):
    """--precision-from reaches each recognition's settings (all by default), for a scene
    of one object and one of several."""
    from april_bringup import trials

    base = ["--models", "m", "--scene", "s", "--seeds", "1", "--choice", "fixed"]
    assert study.parse(base).precision_from == "all"
    assert study.parse([*base, "--precision-from", "features"]).precision_from == "features"
    seen = []

    def stand_in(*args, settings=None, **kwargs):
        seen.append(settings)
        raise LookupError("enough")

    monkeypatch.setattr(trials, "recognize_offline", stand_in)
    monkeypatch.setattr(trials, "recognize_scene_offline", stand_in)
    monkeypatch.setattr(trials, "setup_of", lambda models: None)
    trial = trials.RecognitionTrial("x", {}, 0, "fixed", None, False, "features")
    for run in (trials.recognition_trial, trials.scene_trial):
        with pytest.raises(LookupError):
            run(trial)
    assert seen == [{"precision_from": "features"}] * 2


def test_names_are_the_packaged_files_and_paths_stay_paths():
    assert study.resolve_models("lookalikes") == LOOKALIKES_FILE
    assert study.resolve_models("lib/mine.yaml") == Path("lib/mine.yaml")
    assert ANY_OBJECT.name == "any_object.yaml" and ANY_OBJECT.exists()
    assert study.resolve_scene("plane_far").name == "plane_far.yaml"       # april_sim's
    assert study.resolve_scene("scene.yaml") == Path("scene.yaml")


# -- the statistics ---------------------------------------------------------------------------

def test_the_mean_interval_is_students_t():
    """1, 2, 3: mean 2, standard deviation 1, t(0.975, 2 dof) = 4.3027: 2 +- 2.484."""
    m = study.mean_interval([1, 2, 3])
    assert m["mean"] == 2.0 and m["n"] == 3
    assert m["low"] == pytest.approx(2 - 2.4841, abs=1e-4)
    assert m["high"] == pytest.approx(2 + 2.4841, abs=1e-4)
    assert study.mean_interval([5.0]) == {"mean": 5.0, "low": None, "high": None, "n": 1}
    assert study.mean_interval([None]) == {"mean": None, "low": None, "high": None, "n": 0}
    assert study.mean_interval([4, 4, 4])["low"] == 4.0


def test_the_rate_interval_is_wilsons_score_interval():
    """8 of 10 at 95 %: [0.4902, 0.9433] (Wilson, 1927); 10 of 10 reaches 1 and not 0."""
    w = study.wilson_interval(8, 10)
    assert w["rate"] == 0.8 and w["n"] == 10
    assert (w["low"], w["high"]) == (pytest.approx(0.4902, abs=1e-4),
                                     pytest.approx(0.9433, abs=1e-4))
    every = study.wilson_interval(10, 10)
    assert every["high"] == 1.0 and every["low"] == pytest.approx(0.7225, abs=1e-4)
    assert study.wilson_interval(0, 0)["rate"] is None


def _row(choice, goals, right, sim_time=10.0, contacts=0):
    return {"choice": choice, "goals": goals, "right": right, "recognized": right,
            "sim_time": sim_time, "wall_time": 1.0, "contacts": contacts}


def test_a_summary_takes_its_choices_rows_only():
    rows = [_row("fixed", 4, True), _row("fixed", 6, False, contacts=1),
            _row("information", 1, True)]
    s = study.summarize(rows, "fixed")
    assert s["summary"] is True and s["choice"] == "fixed" and s["n"] == 2
    assert s["goals"]["mean"] == 5.0 and s["right"]["rate"] == 0.5
    assert s["contacts"] == 1 and s["sim_time"]["mean"] == 10.0
    assert "Student t" in s["intervals"] and "Wilson" in s["intervals"]
    assert study.summarize(rows, "random")["n"] == 0


# -- scenes -----------------------------------------------------------------------------------

def test_the_confusable_study_scene_draws_the_demos_placements():
    """The packaged `confusable` scene draws, seed by seed, the object the demo draws
    (april_bringup.active.one_object_scene)."""
    scene = load_study_scene(study.resolve_scene("confusable"), load_models(), range(3))
    assert scene.models == CONFUSABLE and scene.region == REGION
    for seed in (0, 1, 7):
        assert scene.placement(seed)["objects"] == one_object_scene(DEFAULT_SCENE,
                                                                    seed)["objects"]


def test_a_scene_that_gives_its_object_keeps_it_for_every_seed(tmp_path):
    data = yaml.safe_load(DEFAULT_SCENE.read_text())
    data["objects"] = [{"name": "s", "model": "step", "x": 0.6, "y": 0.0, "yaw": 0.2}]
    path = tmp_path / "one.yaml"
    path.write_text(yaml.safe_dump(data))
    scene = load_study_scene(path, LOOKALIKES, range(5))
    assert scene.models == () and scene.label == str(path)
    assert scene.placement(0) == scene.placement(4) == data


def test_a_drawn_object_is_one_of_its_models_within_its_ranges():
    scene = load_study_scene(ANY_OBJECT, LOOKALIKES, range(20))
    assert set(scene.models) == set(LOOKALIKES.names())
    drawn = [scene.placement(seed)["objects"][0] for seed in range(20)]
    assert len({o["model"] for o in drawn}) > 3
    assert all(0.56 <= o["x"] <= 0.68 and -0.10 <= o["y"] <= 0.10 for o in drawn)
    assert scene.placement(3) == scene.placement(3) != scene.placement(4)


DRAW = "draw:                   # per seed"


@pytest.mark.parametrize("old, new, message", [
    (DRAW, "objects: [{name: a, model: box_4, x: 0.6, y: 0.0}]\n" + DRAW,
     r"any_object.yaml: objects: give the object \(objects\) or draw it"),
    ("  x: [0.56, 0.68]", "  models: [box_4, box_5]\n  x: [0.56, 0.68]",
     r"any_object.yaml: draw.models\[1\]: unknown model 'box_5'"),
    ("  x: [0.56, 0.68]", "  models: []\n  x: [0.56, 0.68]",
     "any_object.yaml: draw.models: expected at least one model"),
    ("  x: [0.56, 0.68]", "  x: [0.68, 0.56]",
     r"any_object.yaml: draw.x: expected \[low, high\] with low < high"),
    ("  y: [-0.10, 0.10]", "  y: [-0.10]", "any_object.yaml: draw.y: expected a list of 2"),
    ("  x: [0.56, 0.68]", "  x: [0.56, 0.68]\n  size: 2",
     r"any_object.yaml: draw: unknown field\(s\): size"),
    ("  x: [0.56, 0.68]", "  x: [0.91, 0.99]",      # the table ends at x 0.90: no redraw fits
     "any_object.yaml: draw: seed 0 draws .* at x 0.9.*: the object is not wholly on the "
     "table"),
    ("  height: 0.20", "  height: high", "any_object.yaml: table.height: expected a number"),
])
def test_bad_study_scenes_are_refused_naming_the_file_and_field(tmp_path, old, new, message):
    path = edited_copy(ANY_OBJECT, tmp_path, old, new)
    with pytest.raises(ConfigError, match=message):
        load_study_scene(path, LOOKALIKES, range(3))


def test_a_scene_of_several_objects_is_taken_and_one_of_none_refused(tmp_path):
    study_scene = load_study_scene(DEFAULT_SCENE, load_models(), range(1))
    assert len(study_scene.placement(0)["objects"]) == 3
    data = yaml.safe_load(DEFAULT_SCENE.read_text())
    data["objects"] = []
    empty = tmp_path / "empty.yaml"
    empty.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match="empty.yaml: objects: a study's scene holds "
                                          "objects .* this one none"):
        load_study_scene(empty, load_models(), range(1))


@pytest.mark.parametrize(("count", "message"), [
    (6, "many.yaml: draw.count: must be <= 5, got 6"),
    (2.5, "many.yaml: draw.count: expected a whole number of objects, got 2.5"),
])
def test_a_draw_of_too_many_objects_or_a_fraction_is_refused(tmp_path, count, message):
    data = yaml.safe_load(THREE.read_text())
    data["draw"]["count"] = count
    path = tmp_path / "many.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=message):
        load_study_scene(path, load_models(), range(1))


def test_a_draw_with_gaps_a_touching_pair_would_have_is_refused(tmp_path):
    data = yaml.safe_load(THREE.read_text())
    data["draw"]["gap"] = [-0.01, 0.06]
    path = tmp_path / "close.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=r"close.yaml: draw.gap: expected gaps over 0.008 "
                                          r"m \(closer is touching: touching:\), got "
                                          r"\[-0.01, 0.06\]"):
        load_study_scene(path, load_models(), range(1))


# -- the command ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def tiny_json():
    """The tiny study's JSON lines: two seeds, two choices, on the oracle."""
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = study.main([*TINY, "--json"])
    assert code == 0
    return [json.loads(line) for line in out.getvalue().splitlines()]


def test_a_tiny_study_gives_a_row_per_recognition_and_a_summary_per_choice(tiny_json):
    rows = [r for r in tiny_json if not r.get("summary")]
    summaries = [r for r in tiny_json if r.get("summary")]
    assert len(rows) == 4 and [s["choice"] for s in summaries] == ["information", "fixed"]
    required = {"scene", "seed", "choice", "true_model", "model", "recognized", "right",
                "goals", "features", "sim_time", "wall_time", "nees", "contacts"}
    assert all(required <= set(r) for r in rows)
    assert [(r["seed"], r["choice"]) for r in rows] == [
        (4, "information"), (4, "fixed"), (5, "information"), (5, "fixed")]
    assert all(r["scene"] == "any_object" and r["sim_time"] == 0.0 for r in rows)
    # each choice on the same placements
    assert rows[0]["true_model"] == rows[1]["true_model"]
    assert rows[2]["true_model"] == rows[3]["true_model"]
    for s in summaries:
        mine = [r for r in rows if r["choice"] == s["choice"]]
        assert s["n"] == 2
        assert s["goals"]["mean"] == pytest.approx(sum(r["goals"] for r in mine) / 2)
        assert s["right"]["rate"] == sum(r["right"] for r in mine) / 2
        assert 0.0 <= s["right"]["low"] <= s["right"]["rate"] <= s["right"]["high"] <= 1.0
        assert {"mean", "low", "high", "n"} <= set(s["sim_time"])
        assert s["contacts"] == 0


def test_a_tiny_study_without_json_is_a_table(tiny_json, capsys):
    assert study.main(TINY) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[:4] == ["scene", "seed", "choice", "true"]
    assert "right" in lines[0] and "goals" in lines[0] and "NEES" in lines[0]
    rows = [r for r in tiny_json if not r.get("summary")]
    for line, row in zip(lines[1:5], rows, strict=True):
        assert line.split()[:5] == ["any_object", str(row["seed"]), row["choice"],
                                    row["true_model"], row["model"]]
    assert lines[5] == "" and lines[6].startswith("choice")
    assert "[95 % Wilson]" in lines[6] and "[95 % t]" in lines[6]
    summary = lines[7].split()
    assert summary[:2] == ["information", "2"]


def test_bad_files_end_the_study_with_one_line_naming_the_file_and_field(tmp_path, capsys):
    bad_models = edited_copy(LOOKALIKES_FILE, tmp_path, "      - [4, 8, 9, 7]",
                             "      - [4, 8, 7]")
    assert study.main(["--models", str(bad_models), *TINY[2:]]) == 1
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"study: error: {bad_models}: models.ridge.")
    bad_scene = edited_copy(ANY_OBJECT, tmp_path, "  y: [-0.10, 0.10]", "  y: wide")
    assert study.main(["--models", "lookalikes", "--scene", str(bad_scene),
                       *TINY[4:]]) == 1
    err = capsys.readouterr().err.splitlines()
    assert err == [f"study: error: {bad_scene}: draw.y: expected a list of 2 numbers, got "
                   "the string 'wide'"]
    assert study.main(["--models", "lookalikes", "--scene", str(tmp_path / "none.yaml"),
                       *TINY[4:]]) == 1
    assert "none.yaml: cannot read" in capsys.readouterr().err


def test_the_study_runs_without_ros():
    """One seed on the oracle in a process of its own: exit 0, JSON lines, and rclpy
    never imported."""
    argv = [*TINY[:4], "--seeds", "2", "--choice", "random", "--oracle", "--json"]
    code = ("import sys; from april_bringup.study import main; "
            f"code = main({argv!r}); print('rclpy' in sys.modules); sys.exit(code)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60, check=False)
    assert done.returncode == 0, done.stderr
    *lines, rclpy = done.stdout.splitlines()
    assert rclpy == "False"
    assert [json.loads(line).get("summary", False) for line in lines] == [False, True]


def test_the_study_is_an_executable_of_april_bringup():
    """`ros2 run april_bringup study` runs lib/april_bringup/study of the install."""
    from ament_index_python.packages import get_package_prefix

    program = Path(get_package_prefix("april_bringup"), "lib", "april_bringup", "study")
    done = subprocess.run([sys.executable, str(program), "--help"], capture_output=True,
                          text=True, timeout=60, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("usage: study [-h] --models MODELS --scene FILE")
    text = " ".join(done.stdout.split())
    assert "--oracle" in text and "a fast mode for comparing choices" in text
    assert "draw: models: [box_8, step]" in text


def test_a_drawn_object_off_the_table_is_drawn_again_and_one_on_it_kept():
    """any_object over models.yaml: seed 354's first draw (a T block) overhangs the
    table, so it is drawn again, onto it, and the study scene loads with it; a seed whose
    first draw fits keeps it (every earlier figure stands)."""
    from april_bringup.placements import _outline, _top, draw_object, draw_on_table

    path = study.resolve_scene("any_object")
    library = load_models()
    data = yaml.safe_load(Path(path).read_text())
    table = (data["table"]["centre"], data["table"]["size"])
    names = tuple(library.names())
    top = _top(table)
    first = draw_object(354, names)
    assert not top.covers(_outline(library, first["model"], first["x"], first["y"],
                                   first["yaw"]))
    again = draw_on_table(354, names, library, table)
    assert again != first
    assert top.covers(_outline(library, again["model"], again["x"], again["y"], again["yaw"]))
    assert draw_on_table(0, names, library, table) == draw_object(0, names)
    assert load_study_scene(path, library, [354]).placement(354)["objects"] == [again]
