"""Mutation testing of the pure cores with mutmut: ``make mutation`` (not part of ``make test``).

Each module is mutated against its own fast test file, in a scratch copy where its package
sits at the top (mutmut derives module names from paths, and the tests would otherwise
import the ``install/`` copy); every other package comes from ``install/``. mutmut forks
its workers from a process that has imported the tests, so a value a test file computes
at import does not see the mutant: every survivor is therefore run again in a fresh
process, with the mutant applied to the scratch copy, and counts as killed if a test
fails there.

Usage (from the workspace, after ``make build``; ``make mutation`` does both):

    python scripts/mutation.py                    # every module of TARGETS
    python scripts/mutation.py april_control/compliance.py --max-children 2
    python scripts/mutation.py april_spmodel --sample 150 --seed 1

It prints, per module, the mutants, those killed and the score, lists the survivors, and
writes them all to ``artifacts/mutation/<package>_<module>.json`` (``mutmut show`` gives
each survivor's diff in ``artifacts/mutation/<package>_<module>/``).
"""

import argparse
import json
import os
import random
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRATCH = Path(os.environ.get("APRIL_MUTATION_DIR", "/tmp/april-mutation"))
OUT = ROOT / "artifacts" / "mutation"

#: module (package/file under src/<package>/) -> the fast test files that test it.
TARGETS = {
    "april_control/compliance.py": ["tests/test_control.py"],
    "april_sim/range_model.py": ["tests/test_sim_core.py"],
    "april_sim/robot_controller.py": ["tests/test_sim_core.py"],
    "april_sim/raycast.py": ["tests/test_sim_core.py"],
    "april_spmodel/validation.py": ["tests/test_spmodel.py"],
    "april_spmodel/rotations.py": ["tests/test_spmodel.py"],
    "april_spmodel/locations.py": ["tests/test_spmodel.py"],
    "april_spmodel/poses.py": ["tests/test_spmodel.py"],
    "april_spmodel/sensor.py": ["tests/test_spmodel.py"],
    "april_spmodel/features.py": ["tests/test_spmodel.py"],
    "april_spmodel/fusion.py": ["tests/test_spmodel.py"],
    "april_spmodel/constraints.py": ["tests/test_spmodel.py",
                                     "tests/test_spmodel_constraints.py"],
    "april_spmodel/chi2.py": ["tests/test_spmodel.py"],
    "april_description/parameters.py": ["tests/test_parameters.py"],
    "april_sensing/planning.py": ["tests/test_sensing_core.py"],
    "april_sensing/runner.py": ["tests/test_sensing_core.py"],
    "april_recognition/models.py": ["tests/test_recognition.py", "tests/test_active.py"],
    "april_recognition/sensed.py": ["tests/test_recognition.py"],
    "april_recognition/files.py": ["tests/test_recognition.py"],
    "april_recognition/location.py": ["tests/test_recognition.py"],
    "april_recognition/recognizer.py": ["tests/test_recognition.py"],
    "april_recognition/pruning.py": ["tests/test_recognition.py"],
    "april_recognition/sensable.py": ["tests/test_active.py"],
    "april_recognition/predictions.py": ["tests/test_active.py"],
    "april_recognition/active.py": ["tests/test_active.py"],
    "april_recognition/choice.py": ["tests/test_active.py"],
    "april_recognition/evidence.py": ["tests/test_active.py"],
    "april_recognition/loop.py": ["tests/test_active.py"],
    "april_recognition/wording.py": ["tests/test_active.py"],
}

CONFTEST = '"""Mutation runs: the fast test files need none of the node-test harness."""\n'


class MutationError(RuntimeError):
    """mutmut could not run a module's mutants; the message says where to look."""


def _prepare(module: str, tests: list) -> Path:
    package, name = module.split("/")
    work = SCRATCH / f"{package}_{Path(name).stem}"
    shutil.rmtree(work, ignore_errors=True)
    (work / "tests").mkdir(parents=True)
    shutil.copytree(ROOT / "src" / package / package, work / package,
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "docs", work / "docs")       # tests that hold docs to the code
    for helper in (ROOT / "tests").glob("*_tools.py"):
        shutil.copy2(helper, work / "tests" / helper.name)
    for test in tests:
        shutil.copy2(ROOT / test, work / test)
    (work / "tests" / "conftest.py").write_text(CONFTEST)
    selection = ", ".join(f'"{t}"' for t in tests)
    (work / "pyproject.toml").write_text(
        "[tool.mutmut]\n"
        f'source_paths = ["{package}"]\n'
        f'only_mutate = ["{module}"]\n'
        'also_copy = ["docs"]\n'
        f"pytest_add_cli_args_test_selection = [{selection}]\n"
        'pytest_add_cli_args = ["-p", "no:cacheprovider", "-p", "no:randomly", "-q"]\n'
        "\n[tool.pytest.ini_options]\n"
        'filterwarnings = ["ignore::DeprecationWarning"]\n')
    return work


def _env(work: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(work / "tests"), env.get("PYTHONPATH", "")])
    env.setdefault("PYTHONDONTWRITEBYTECODE", "1")
    return env


def _results(work: Path, env: dict) -> dict:
    """``mutant name -> status`` from ``mutmut results --all true``."""
    out = subprocess.run(["mutmut", "results", "--all", "true"], cwd=work, env=env,
                         capture_output=True, text=True, check=True).stdout
    results = {}
    for line in out.splitlines():
        if ":" in line:
            name, status = line.strip().rsplit(":", 1)
            results[name.strip()] = status.strip()
    return results


def _killed_in_a_fresh_process(work: Path, env: dict, mutant: str, tests: list) -> bool:
    """Apply one mutant to a copy of the scratch package and run its tests anew."""
    fresh = work.parent / f"{work.name}-fresh"
    shutil.rmtree(fresh, ignore_errors=True)
    shutil.copytree(work, fresh, ignore=shutil.ignore_patterns("__pycache__"))
    subprocess.run(["mutmut", "apply", mutant], cwd=fresh, env=env, capture_output=True,
                   check=True)
    shutil.rmtree(fresh / "mutants")
    fresh_env = dict(env, PYTHONPATH=os.pathsep.join([str(fresh), str(fresh / "tests"),
                                                      os.environ.get("PYTHONPATH", "")]))
    run = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
                          *tests], cwd=fresh, env=fresh_env, capture_output=True, text=True,
                         timeout=600)
    shutil.rmtree(fresh, ignore_errors=True)
    return run.returncode != 0


def mutate(module: str, tests: list, max_children: int, sample: int, seed: int) -> dict:
    work = _prepare(module, tests)
    env = _env(work)
    started = time.monotonic()
    names = []
    if sample:
        subprocess.run(["mutmut", "run", "--max-children", "1", "no_such_mutant__mutmut_0"],
                       cwd=work, env=env, capture_output=True, text=True)
        names = sorted(_results(work, env))
        names = sorted(random.Random(seed).sample(names, min(sample, len(names))))
    run = subprocess.run(["mutmut", "run", "--max-children", str(max_children), *names],
                         cwd=work, env=env, capture_output=True, text=True)
    results = _results(work, env)
    if names:
        results = {n: results[n] for n in names}
    if run.returncode != 0 or not results or all(s == "not checked" for s in results.values()):
        tail = "\n".join((run.stdout + run.stderr).strip().splitlines()[-15:])
        raise MutationError(f"{module}: mutmut did not test the mutants (exit "
                            f"{run.returncode}; the clean run of {' '.join(tests)} in {work} "
                            f"may fail there). Its last lines:\n{tail}")
    survivors = [n for n, status in results.items() if status in ("survived", "no tests")]
    rechecked = [n for n in survivors if _killed_in_a_fresh_process(work, env, n, tests)]
    survivors = [n for n in survivors if n not in rechecked]
    killed = sum(1 for s in results.values() if s in ("killed", "timeout", "segfault"))
    killed += len(rechecked)
    report = {
        "module": module, "tests": tests, "mutants": len(results), "killed": killed,
        "score": killed / len(results) if results else 1.0,
        "killed_on_recheck": rechecked, "survivors": survivors,
        "statuses": sorted({s for s in results.values()}),
        "sampled": bool(names), "seconds": round(time.monotonic() - started, 1),
    }
    OUT.mkdir(parents=True, exist_ok=True)
    stem = f"{module.split('/')[0]}_{Path(module).stem}"
    (OUT / f"{stem}.json").write_text(json.dumps(report, indent=2) + "\n")
    diffs = OUT / stem
    shutil.rmtree(diffs, ignore_errors=True)
    diffs.mkdir()
    for name in survivors:
        shown = subprocess.run(["mutmut", "show", name], cwd=work, env=env,
                               capture_output=True, text=True).stdout
        (diffs / f"{name}.diff").write_text(shown)
    return report


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="mutation", description=__doc__.splitlines()[0])
    parser.add_argument("modules", nargs="*", help="modules (package/file.py) or packages; "
                                                  "default: every module of TARGETS")
    parser.add_argument("--max-children", type=int, default=os.cpu_count() or 2)
    parser.add_argument("--sample", type=int, default=0,
                        help="mutate a random sample of this many mutants per module")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    chosen = [m for m in TARGETS if not args.modules
              or any(m == a or m.split("/")[0] == a for a in args.modules)]
    unknown = [a for a in args.modules if not any(m == a or m.split("/")[0] == a
                                                  for m in TARGETS)]
    if unknown:
        print(f"mutation: error: no target {', '.join(unknown)} (known: "
              f"{', '.join(TARGETS)})", file=sys.stderr)
        return 1
    if shutil.which("mutmut") is None:
        print("mutation: error: mutmut is not installed (make venv installs it)",
              file=sys.stderr)
        return 1
    reports = []
    for module in chosen:
        try:
            report = mutate(module, TARGETS[module], args.max_children, args.sample, args.seed)
        except MutationError as error:
            print(f"mutation: error: {error}", file=sys.stderr)
            return 1
        reports.append(report)
        print(f"{module}: {report['killed']} of {report['mutants']} killed "
              f"({100 * report['score']:.1f} %), {len(report['survivors'])} survive "
              f"({report['seconds']:.0f} s)", flush=True)
        for name in report["survivors"]:
            print(f"    survived: {name}")
    total = sum(r["mutants"] for r in reports)
    killed = sum(r["killed"] for r in reports)
    if total:
        print(f"all: {killed} of {total} killed ({100 * killed / total:.1f} %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
