"""Monte Carlo of the sensing strategies on the simulated cell, and their cost.

    python benchmarks/sensing_monte_carlo.py [--trials 100] [--jobs 2] [--json FILE]

Each trial places the box (models.yaml) at a random pose on the default table, draws a
new simulator seed (sensor noise, robot positioning error), and senses its top face
(PLANE) and its -y top edge (EDGE) from hypotheses 1 cm and 3 deg off the truth in
random directions, with the sensing sequencer and the compliance law closing the loop on
the simulator without ROS (april_bringup.offline, the synchronous mode's timing). It reports:

- the mean NEES of each feature's bound components against the two-sided 95 % bounds of
  chi-square for that many trials (3 dof for a plane, 4 for an edge), and the fraction of
  trials whose NEES passes the one-trial 95 % quantile;
- the position error (along the bound position components) and the angle error of the
  estimate (rms), and their predicted standard deviations (rms);
- simulated time and wall time per feature (the wall time of the loop without ROS; the
  node graph adds its messaging: README, "Sensing").
"""

import argparse
import json
import multiprocessing
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml
from scipy.stats import chi2

import april_spmodel as sp
from april_bringup import offline
from april_description.cell import load_cell
from april_description.models import load_models
from april_sensing.planning import Settings
from april_sensing.runner import Sequencer
from april_sensing.strategies import check_goal
from april_sim import scene as scenes
from april_sim.scene import load_scene
from april_sim.settings import SimConfig
from april_sim.simulation import CellSimulation

DEFAULT_SCENE = load_scene(load_models())
FEATURES = {"plane": (sp.PLANE, 0.0), "edge": (sp.EDGE, 0.16)}


def scene_file(folder: Path, x: float, y: float, yaw: float) -> Path:
    data = {"table": {"centre": [0.65, 0.0], "size": [0.5, 0.7], "height": 0.20,
                      "reflectance": 0.35},
            "robot": {"initial_joints": DEFAULT_SCENE.initial_joints.tolist()},
            "objects": [{"name": "box_1", "model": "box", "x": x, "y": y, "yaw": yaw}]}
    path = folder / f"box_{x:.4f}_{y:.4f}_{yaw:.4f}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def truth_of(name: str, scene, library) -> np.ndarray:
    if name == "plane":
        return scenes.true_face(scene, library, "box_1", "face_1")
    return scenes.true_edge(scene, library, "box_1", 4, 5, "face_1")


def trial(index: int) -> dict:
    rng = np.random.default_rng(1000 + index)
    cell, library = load_cell(), load_models()
    settings = Settings.from_cell(cell)
    x, y = rng.uniform(0.58, 0.68), rng.uniform(-0.10, 0.0)
    yaw = rng.uniform(np.radians(-20), np.radians(60))
    out = {"index": index, "box": [x, y, yaw]}
    with tempfile.TemporaryDirectory() as folder:
        scene = load_scene(library, scene_file(Path(folder), x, y, yaw))
        for name, (kind, length) in FEATURES.items():
            sim = CellSimulation(cell, library, scene, SimConfig(seed=int(rng.integers(2**31))))
            truth = truth_of(name, scene, library)
            hypothesis = scenes.perturbed(truth, 0.01, np.radians(3.0), rng)
            position, quaternion, ros_cov = sp.to_pose_with_covariance(
                hypothesis, np.diag([0.01**2] * 3 + [np.radians(3.0)**2] * 3))
            goal = check_goal(kind, position, quaternion, ros_cov.ravel(), length, 0.05, 0.0,
                              0.0, settings)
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


def summarise(rows: list) -> dict:
    summary = {}
    for name, (kind, _) in FEATURES.items():
        dof = len(sp.BOUND_COMPONENTS[kind])
        done = [r[name] for r in rows if "nees" in r[name]]
        failed = [r[name]["error"] for r in rows if "error" in r[name]]
        n = len(done)
        nees = np.array([r["nees"] for r in done])
        errors = np.array([r["bound_error"] for r in done])
        stds = np.array([r["bound_std"] for r in done])
        position = [i for i, c in enumerate(sp.BOUND_COMPONENTS[kind]) if c < 3]
        angle = [i for i, c in enumerate(sp.BOUND_COMPONENTS[kind]) if c >= 3]
        summary[name] = {
            "trials": len(rows), "sensed": n, "failed": failed,
            "contacts": int(sum(r[name]["contacts"] for r in rows)),
            "mean_nees": float(nees.mean()) if n else None, "dof": dof,
            "nees_bounds_95": [chi2.ppf(0.025, n * dof) / n, chi2.ppf(0.975, n * dof) / n]
            if n else None,
            "within_one_trial_95": float(np.mean(nees <= chi2.ppf(0.95, dof))) if n else None,
            "components": [sp.BOUND_COMPONENTS[kind]],
            "rms_error": np.sqrt((errors**2).mean(axis=0)).tolist() if n else None,
            "mean_error": errors.mean(axis=0).tolist() if n else None,
            "rms_std": np.sqrt((stds**2).mean(axis=0)).tolist() if n else None,
            "position_rms_mm": float(np.sqrt((errors[:, position]**2).sum(axis=1).mean()) * 1e3)
            if n else None,
            "angle_rms_mrad": float(np.sqrt((errors[:, angle]**2).sum(axis=1).mean()) * 1e3)
            if n else None,
            "sim_time_s": float(np.mean([r[name]["sim_time"] for r in rows])),
            "wall_time_s": float(np.mean([r[name]["wall"] for r in rows])),
        }
    return summary


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", type=Path, help="write every trial and the summary here")
    args = parser.parse_args()
    with multiprocessing.Pool(args.jobs) as pool:
        rows = pool.map(trial, range(args.trials))
    summary = summarise(rows)
    labels = ("dpx", "dpy", "dpz", "dpsi", "dtheta", "dphi")
    for name, s in summary.items():
        print(f"\n{name}: {s['sensed']} of {s['trials']} sensed, {len(s['failed'])} failed, "
              f"{s['contacts']} contacts")
        for why in s["failed"]:
            print(f"  failed: {why}")
        if not s["sensed"]:
            continue
        lo, hi = s["nees_bounds_95"]
        inside = "inside" if lo <= s["mean_nees"] <= hi else "OUTSIDE"
        print(f"  mean NEES {s['mean_nees']:.3f} ({s['dof']} dof), 95% bounds for "
              f"{s['sensed']} trials [{lo:.3f}, {hi:.3f}]: {inside}; "
              f"{s['within_one_trial_95']:.0%} of trials under the one-trial 95% quantile")
        comps = [labels[c] for c in sp.BOUND_COMPONENTS[FEATURES[name][0]]]
        for c, rms, mean, std in zip(comps, s["rms_error"], s["mean_error"], s["rms_std"],
                                     strict=True):
            scale, unit = (1e3, "mm") if c in ("dpx", "dpy", "dpz") else (1e3, "mrad")
            print(f"  {c:>6}: rms error {rms * scale:7.3f} {unit}, mean {mean * scale:+7.3f}, "
                  f"predicted std (rms) {std * scale:7.3f} {unit}")
        print(f"  position error rms {s['position_rms_mm']:.2f} mm, angle error rms "
              f"{s['angle_rms_mrad']:.2f} mrad")
        print(f"  per {name}: {s['sim_time_s']:.1f} s simulated, {s['wall_time_s']:.2f} s wall "
              "(no ROS)")
    if args.json:
        args.json.write_text(json.dumps({"summary": summary, "trials": rows}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
